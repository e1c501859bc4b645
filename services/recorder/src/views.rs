//! The views the recorder derives for Foxglove from the stack's messages, each on a channel
//! of its own: from `plant/truth` the body pose (`/tf`), the rotor spins and thrust arrows;
//! from `guidance/plan` and `commander/reference` their paths.

use ipc_types::{Plan, Reference, Truth};
use serde::Serialize;

/// A derived channel: another message computed from each recorded one, written as JSON into
/// the buffer (false: none for this one).
pub(crate) type Derive<T> = Box<dyn Fn(&T, &mut Vec<u8>) -> bool>;

/// `derive` as a [`Derive`]: its message, typed, serialized straight into the buffer.
fn json_view<T, V: Serialize>(derive: impl Fn(&T) -> Option<V> + 'static) -> Derive<T> {
    Box::new(move |m, buf| {
        derive(m).is_some_and(|v| {
            buf.clear();
            serde_json::to_writer(&mut *buf, &v).is_ok()
        })
    })
}

/// Foxglove's `Time`.
#[derive(Serialize)]
struct Time {
    sec: u64,
    nsec: u64,
}

impl Time {
    fn of(ns: u64) -> Self {
        Self {
            sec: ns / 1_000_000_000,
            nsec: ns % 1_000_000_000,
        }
    }
}

#[derive(Serialize)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Serialize)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

/// Foxglove's `FrameTransform`.
#[derive(Serialize)]
struct FrameTransform {
    timestamp: Time,
    parent_frame_id: &'static str,
    child_frame_id: &'static str,
    translation: Vector3,
    rotation: Quaternion,
}

/// `foxglove.FrameTransform` of the body in the world frame, at 100 Hz of simulated time.
fn frame_transform(t: &Truth) -> Option<FrameTransform> {
    let ns = t.header.sim_time_ns;
    if !ns.is_multiple_of(10_000_000) {
        return None;
    }
    let (p, q) = (t.pos_g_m, t.quat_gb);
    Some(FrameTransform {
        timestamp: Time::of(ns),
        parent_frame_id: "world",
        child_frame_id: "base_link",
        translation: Vector3 {
            x: p[0],
            y: p[1],
            z: p[2],
        },
        rotation: Quaternion {
            x: q[1],
            y: q[2],
            z: q[3],
            w: q[0],
        },
    })
}

/// The rotors' spin rates and thrusts with their bounds, for a plot (JSON, 100 Hz).
#[derive(Serialize)]
struct RotorSpin {
    timestamp: Time,
    spin_radps: [f64; 4],
    spin_min_radps: f64,
    spin_max_radps: f64,
    thrust_n: [f64; 4],
    thrust_min_n: f64,
    thrust_max_n: f64,
}

fn rotor_spin(v: &scenario::VehicleConfig, t: &Truth) -> Option<RotorSpin> {
    let ns = t.header.sim_time_ns;
    if !ns.is_multiple_of(10_000_000) {
        return None;
    }
    let l = v.rotor_limits();
    Some(RotorSpin {
        timestamp: Time::of(ns),
        spin_radps: t.spin_radps,
        spin_min_radps: l.spin_radps.0,
        spin_max_radps: l.spin_radps.1,
        thrust_n: t.rotor_thrust_n,
        thrust_min_n: l.thrust_n.0,
        thrust_max_n: l.thrust_n.1,
    })
}

/// A derived channel: topic, schema name, schema, function.
pub(crate) type Derived<T> = (&'static str, &'static str, serde_json::Value, Derive<T>);

/// The 3D views derived from `plant/truth`: the body pose (`/tf`), and when the vehicle is
/// known, the rotor thrust vectors (`/rotors`).
pub(crate) fn truth_views(vehicle: Option<scenario::VehicleConfig>) -> Vec<Derived<Truth>> {
    let mut v: Vec<Derived<Truth>> = vec![(
        "/tf",
        "foxglove.FrameTransform",
        crate::schema::frame_transform_schema(),
        json_view(frame_transform),
    )];
    if let Some(p) = vehicle {
        v.push((
            "/rotors/spin",
            "flightstack.RotorSpin",
            crate::schema::rotor_spin_schema(),
            json_view(move |t: &Truth| rotor_spin(&p, t)),
        ));
        v.push((
            "/rotors",
            "foxglove.SceneUpdate",
            crate::schema::scene_update_schema(),
            json_view(move |t: &Truth| rotor_arrows(&p, t)),
        ));
    }
    v
}

#[derive(Serialize)]
struct Pose {
    position: Vector3,
    orientation: Quaternion,
}

#[derive(Serialize)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

/// Foxglove's `ArrowPrimitive`.
#[derive(Serialize)]
struct Arrow {
    pose: Pose,
    shaft_length: f64,
    shaft_diameter: f64,
    head_length: f64,
    head_diameter: f64,
    color: Color,
}

/// Foxglove's `SceneEntity`, with arrows only (the other primitive lists empty).
#[derive(Serialize)]
struct SceneEntity {
    timestamp: Time,
    frame_id: &'static str,
    id: &'static str,
    lifetime: Time,
    frame_locked: bool,
    metadata: [(); 0],
    arrows: Vec<Arrow>,
    cubes: [(); 0],
    spheres: [(); 0],
    cylinders: [(); 0],
    lines: Vec<Line>,
    triangles: [(); 0],
    texts: [(); 0],
    models: [(); 0],
}

/// Foxglove's `Point3`.
#[derive(Serialize)]
struct Point3 {
    x: f64,
    y: f64,
    z: f64,
}

/// Foxglove's `LinePrimitive`, a line strip (type 0) with one colour.
#[derive(Serialize)]
struct Line {
    r#type: u32,
    pose: Pose,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<Point3>,
    color: Color,
    colors: [(); 0],
    indices: [(); 0],
}

/// Foxglove's `SceneUpdate`.
#[derive(Serialize)]
struct SceneUpdate {
    deletions: [(); 0],
    entities: [SceneEntity; 1],
}

/// `foxglove.SceneUpdate` with one arrow per rotor in the body frame, at 100 Hz: from the arm
/// tip along the thrust, 0.3 m long at hover thrust.
fn rotor_arrows(v: &scenario::VehicleConfig, t: &Truth) -> Option<SceneUpdate> {
    let ns = t.header.sim_time_ns;
    if !ns.is_multiple_of(10_000_000) {
        return None;
    }
    let hover = v.hover_thrust_per_rotor_n();
    let arrows = v
        .rotor_thrusts(t)
        .into_iter()
        .map(|r| {
            let f = vehicle::Vector3::from(r.force_n);
            let at = r.at_m;
            let q = nalgebra::UnitQuaternion::rotation_between(&vehicle::Vector3::x(), &f)
                .unwrap_or_else(|| {
                    nalgebra::UnitQuaternion::from_axis_angle(
                        &vehicle::Vector3::z_axis(),
                        std::f64::consts::PI,
                    )
                });
            Arrow {
                pose: Pose {
                    position: Vector3 {
                        x: at[0],
                        y: at[1],
                        z: at[2],
                    },
                    orientation: Quaternion {
                        x: q.i,
                        y: q.j,
                        z: q.k,
                        w: q.w,
                    },
                },
                shaft_length: 0.3 * f.norm() / hover,
                shaft_diameter: 0.015,
                head_length: 0.04,
                head_diameter: 0.035,
                color: Color {
                    r: 1.0,
                    g: 0.4,
                    b: 0.0,
                    a: 1.0,
                },
            }
        })
        .collect();
    Some(SceneUpdate {
        deletions: [],
        entities: [SceneEntity {
            timestamp: Time::of(ns),
            frame_id: "base_link",
            id: "rotor-thrust",
            lifetime: Time { sec: 0, nsec: 0 },
            frame_locked: true,
            metadata: [],
            arrows,
            cubes: [],
            spheres: [],
            cylinders: [],
            lines: Vec::new(),
            triangles: [],
            texts: [],
            models: [],
        }],
    })
}

/// One entity of a `foxglove.SceneUpdate` in the world frame: a line strip through
/// `points`, in `color`.
fn world_path(ns: u64, id: &'static str, points: Vec<Point3>, color: Color) -> SceneUpdate {
    let identity = Pose {
        position: Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        },
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
    };
    SceneUpdate {
        deletions: [],
        entities: [SceneEntity {
            timestamp: Time::of(ns),
            frame_id: "world",
            id,
            lifetime: Time { sec: 0, nsec: 0 },
            frame_locked: false,
            metadata: [],
            arrows: Vec::new(),
            cubes: [],
            spheres: [],
            cylinders: [],
            lines: vec![Line {
                r#type: 0,
                pose: identity,
                thickness: 0.02,
                scale_invariant: false,
                points,
                color,
                colors: [],
                indices: [],
            }],
            triangles: [],
            texts: [],
            models: [],
        }],
    }
}

/// The plan's predicted positions r_j (x_pred rows 0-2) as a path, at each plan.
fn plan_path(p: &Plan) -> Option<SceneUpdate> {
    let n = (p.horizon as usize).min(p.x_pred.len());
    if n == 0 {
        return None;
    }
    let points = p.x_pred[..n]
        .iter()
        .map(|x| Point3 {
            x: x[0],
            y: x[1],
            z: x[2],
        })
        .collect();
    let green = Color {
        r: 0.1,
        g: 0.8,
        b: 0.2,
        a: 1.0,
    };
    Some(world_path(p.header.sim_time_ns, "plan", points, green))
}

/// The reference position (seed 002's trajectories) as a short path: from where it is to
/// where its velocity takes it in 0.2 s, at 100 Hz.
fn reference_path(r: &Reference) -> Option<SceneUpdate> {
    let ns = r.header.sim_time_ns;
    if !ns.is_multiple_of(10_000_000) {
        return None;
    }
    let (p, v) = (r.pos_g_m, r.vel_g_mps);
    let points = [0.0, 0.2]
        .into_iter()
        .map(|dt| Point3 {
            x: p[0] + v[0] * dt,
            y: p[1] + v[1] * dt,
            z: p[2] + v[2] * dt,
        })
        .collect();
    let blue = Color {
        r: 0.2,
        g: 0.4,
        b: 1.0,
        a: 1.0,
    };
    Some(world_path(ns, "reference", points, blue))
}

/// The views derived from the other topics: the plan's path, the reference's.
pub(crate) struct OtherViews {
    pub(crate) plan: Option<Vec<Derived<Plan>>>,
    pub(crate) reference: Option<Vec<Derived<Reference>>>,
}

impl OtherViews {
    pub(crate) fn new() -> Self {
        let scene = || crate::schema::scene_update_schema();
        Self {
            plan: Some(vec![(
                "/plan/path",
                "foxglove.SceneUpdate",
                scene(),
                json_view(plan_path),
            )]),
            reference: Some(vec![(
                "/reference/path",
                "foxglove.SceneUpdate",
                scene(),
                json_view(reference_path),
            )]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At hover every arrow starts at its arm tip, points straight up, 0.3 m long.
    #[test]
    fn rotor_arrows_at_hover_point_up() {
        let p = vehicle::tilt_quad::VehicleParams::paper();
        let v = scenario::VehicleConfig::TiltQuad(scenario::TiltQuadConfig {
            params: p,
            actuator_limits: true,
        });
        let w = p.hover_spin_radps();
        let t = Truth {
            spin_radps: [w; 4],
            ..Truth::default()
        };
        let scene =
            serde_json::to_value(rotor_arrows(&v, &t).expect("at a 10 ms instant")).expect("JSON");
        let arrows = scene["entities"][0]["arrows"].as_array().expect("arrows");
        assert_eq!(arrows.len(), 4);
        for (k, a) in arrows.iter().enumerate() {
            let o = &a["pose"]["orientation"];
            let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                o["w"].as_f64().unwrap_or(0.0),
                o["x"].as_f64().unwrap_or(0.0),
                o["y"].as_f64().unwrap_or(0.0),
                o["z"].as_f64().unwrap_or(0.0),
            ));
            assert!(
                (q * vehicle::Vector3::x() - vehicle::Vector3::z()).norm() < 1e-9,
                "arrow {k}"
            );
            assert!((a["shaft_length"].as_f64().unwrap_or(0.0) - 0.3).abs() < 1e-9);
            let tip = vehicle::tilt_quad::rotor::arm_vector(&p, k + 1);
            assert!((a["pose"]["position"]["x"].as_f64().unwrap_or(9.0) - tip[0]).abs() < 1e-12);
        }
        let off = Truth {
            header: ipc_types::Header {
                sim_time_ns: 1_000_000,
                ..Default::default()
            },
            ..t
        };
        assert!(rotor_arrows(&v, &off).is_none(), "100 Hz only");
    }
}

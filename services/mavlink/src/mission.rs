//! MAVLink's mission items as the commander's: which MAV_CMD flies which
//! [`mission_action`], and a position of each frame a ground station writes (latitude and
//! longitude about the origin, relative or absolute altitude, local NED or ENU) in the
//! stack's ground frame.

use crate::ned;
use ipc_types::mission_action;
use std::f64::consts::FRAC_PI_2;

/// MAV_FRAME numbers of the items the endpoint takes.
pub mod frame {
    /// Latitude, longitude, altitude above mean sea level.
    pub const GLOBAL: u32 = 0;
    /// North, east, down (m) from the ground frame's origin.
    pub const LOCAL_NED: u32 = 1;
    /// No position (a DO_ command).
    pub const MISSION: u32 = 2;
    /// Latitude, longitude, altitude above the home position.
    pub const GLOBAL_RELATIVE_ALT: u32 = 3;
    /// East, north, up (m): the stack's own ground frame.
    pub const LOCAL_ENU: u32 = 4;
    /// [`GLOBAL`], the integer form (now its synonym).
    pub const GLOBAL_INT: u32 = 5;
    /// [`GLOBAL_RELATIVE_ALT`], the integer form.
    pub const GLOBAL_RELATIVE_ALT_INT: u32 = 6;
}

/// MAV_CMD numbers of the items the endpoint flies.
pub mod item_cmd {
    /// MAV_CMD_NAV_WAYPOINT.
    pub const WAYPOINT: u16 = 16;
    /// MAV_CMD_NAV_LOITER_TIME.
    pub const LOITER_TIME: u16 = 19;
    /// MAV_CMD_NAV_RETURN_TO_LAUNCH.
    pub const RETURN_TO_LAUNCH: u16 = 20;
    /// MAV_CMD_NAV_LAND.
    pub const LAND: u16 = 21;
    /// MAV_CMD_NAV_TAKEOFF.
    pub const TAKEOFF: u16 = 22;
    /// MAV_CMD_DO_CHANGE_SPEED.
    pub const DO_CHANGE_SPEED: u16 = 178;
}

/// A mission item as it came: MISSION_ITEM_INT's fields, with MISSION_ITEM's float
/// latitude and longitude in the integer form (deg * 1e7; local positions m * 1e4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawItem {
    /// MAV_CMD.
    pub command: u16,
    /// MAV_FRAME.
    pub frame: u32,
    /// PARAM1 to PARAM4.
    pub params: [f32; 4],
    /// PARAM5, latitude (deg * 1e7) or local x (m * 1e4).
    pub x: i32,
    /// PARAM6, longitude or local y.
    pub y: i32,
    /// PARAM7, altitude (m) or local z.
    pub z: f32,
}

/// Where the ground frame lies: its origin on the Earth (`[lat deg, lon deg, alt m AMSL]`)
/// and the home position in it (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Place {
    /// The ground frame's origin.
    pub origin: [f64; 3],
    /// The home position, ground frame.
    pub home_g: [f64; 3],
}

/// Why an item is refused: MAV_MISSION_RESULT's number and what is wrong.
pub type Refused = (u32, String);

/// MAV_MISSION_RESULT numbers.
pub mod result {
    /// Accepted.
    pub const ACCEPTED: u32 = 0;
    /// MAV_MISSION_UNSUPPORTED_FRAME.
    pub const UNSUPPORTED_FRAME: u32 = 2;
    /// MAV_MISSION_UNSUPPORTED.
    pub const UNSUPPORTED: u32 = 3;
    /// MAV_MISSION_NO_SPACE.
    pub const NO_SPACE: u32 = 4;
    /// MAV_MISSION_INVALID_PARAM1.
    pub const INVALID_PARAM1: u32 = 6;
    /// MAV_MISSION_INVALID_PARAM2.
    pub const INVALID_PARAM2: u32 = 7;
    /// MAV_MISSION_INVALID_PARAM4.
    pub const INVALID_PARAM4: u32 = 9;
    /// MAV_MISSION_INVALID_PARAM5_X.
    pub const INVALID_X: u32 = 10;
    /// MAV_MISSION_INVALID_PARAM7.
    pub const INVALID_Z: u32 = 12;
    /// MAV_MISSION_INVALID_SEQUENCE.
    pub const INVALID_SEQUENCE: u32 = 13;
    /// MAV_MISSION_DENIED.
    pub const DENIED: u32 = 14;
    /// MAV_MISSION_OPERATION_CANCELLED.
    pub const CANCELLED: u32 = 15;
}

/// The position of an item in the ground frame (m); `None` for latitude and longitude 0
/// (a take-off's or landing's "where the vehicle is"), horizontally and vertically apart.
fn position(it: &RawItem, at: &Place) -> Result<([Option<f64>; 2], f64), Refused> {
    let z = it.z as f64;
    if !z.is_finite() {
        return Err((result::INVALID_Z, format!("altitude {z} is not finite")));
    }
    match it.frame {
        frame::GLOBAL
        | frame::GLOBAL_INT
        | frame::GLOBAL_RELATIVE_ALT
        | frame::GLOBAL_RELATIVE_ALT_INT => {
            let (lat, lon) = (it.x as f64 * 1e-7, it.y as f64 * 1e-7);
            if !(-90.0..=90.0).contains(&lat) || !(-180.0..=180.0).contains(&lon) {
                return Err((
                    result::INVALID_X,
                    format!("latitude {lat} or longitude {lon} is off the Earth"),
                ));
            }
            let up = match it.frame {
                frame::GLOBAL | frame::GLOBAL_INT => z - at.origin[2],
                _ => at.home_g[2] + z,
            };
            if it.x == 0 && it.y == 0 {
                return Ok(([None, None], up));
            }
            let (north, east) = ned::project(at.origin[0], at.origin[1], lat, lon);
            Ok(([Some(east), Some(north)], up))
        }
        frame::LOCAL_NED => {
            let (n, e) = (it.x as f64 * 1e-4, it.y as f64 * 1e-4);
            Ok(([Some(e), Some(n)], -z))
        }
        frame::LOCAL_ENU => Ok(([Some(it.x as f64 * 1e-4), Some(it.y as f64 * 1e-4)], z)),
        f => Err((
            result::UNSUPPORTED_FRAME,
            format!(
                "frame {f} is not flown (GLOBAL, GLOBAL_RELATIVE_ALT, their _INT forms, LOCAL_NED, LOCAL_ENU are)"
            ),
        )),
    }
}

/// Why an item of command `c` is refused: it is none the commander flies.
pub fn not_flown(c: u16) -> Refused {
    (
        result::UNSUPPORTED,
        format!(
            "command {c} is not flown (NAV_WAYPOINT, NAV_LOITER_TIME, NAV_TAKEOFF, NAV_LAND, NAV_RETURN_TO_LAUNCH, DO_CHANGE_SPEED are)"
        ),
    )
}

/// The commander's MISSION_ITEM parameters of item `index`: `[index, action, x, y, z, yaw,
/// speed or hold]` (ground frame, NaN where none; a waypoint's hold time, param 1, in s);
/// `cruise_mps` is a DO_CHANGE_SPEED's "no change" (-1).
pub fn commander_item(
    index: u16,
    it: &RawItem,
    at: &Place,
    cruise_mps: f64,
) -> Result<[f64; 7], Refused> {
    use mission_action as A;
    let n = f64::NAN;
    let p = it.params.map(f64::from);
    let action = match it.command {
        item_cmd::WAYPOINT | item_cmd::LOITER_TIME => A::WAYPOINT,
        item_cmd::TAKEOFF => A::TAKEOFF,
        item_cmd::LAND => A::LAND,
        item_cmd::RETURN_TO_LAUNCH => A::RETURN,
        item_cmd::DO_CHANGE_SPEED => {
            let speed = match p[1] {
                -1.0 => cruise_mps,
                s if s.is_finite() && s > 0.0 && s <= 50.0 => s,
                s => {
                    return Err((
                        result::INVALID_PARAM2,
                        format!("DO_CHANGE_SPEED: speed {s} m/s is not in (0, 50] or -1"),
                    ));
                }
            };
            return Ok([index as f64, A::SPEED as f64, n, n, n, n, speed]);
        }
        c => return Err(not_flown(c)),
    };
    // The heading: MAVLink's yaw (deg, clockwise from north; NaN keeps the one flown).
    // (A loiter's param 4 is its cross-track rule, no heading.)
    let yaw = match (action, p[3]) {
        _ if it.command == item_cmd::LOITER_TIME => n,
        (A::WAYPOINT | A::TAKEOFF | A::LAND, y) if y.is_finite() => FRAC_PI_2 - y.to_radians(),
        (_, y) if y.is_nan() || action == A::RETURN => n,
        (_, y) => return Err((result::INVALID_PARAM4, format!("yaw {y} is not finite"))),
    };
    if action == A::RETURN {
        return Ok([index as f64, A::RETURN as f64, n, n, n, n, n]);
    }
    let ([x, y], z) = position(it, at)?;
    let (x, y) = (x.unwrap_or(n), y.unwrap_or(n));
    Ok(match action {
        // A loiter at latitude and longitude 0 holds its altitude where the vehicle is: an
        // altitude item (the "+" quad's, which has no position loop).
        A::WAYPOINT if x.is_nan() && it.command == item_cmd::WAYPOINT => {
            return Err((
                result::INVALID_X,
                "a waypoint at latitude and longitude 0".into(),
            ));
        }
        A::TAKEOFF => [index as f64, action as f64, n, n, z, yaw, n],
        A::LAND => [index as f64, action as f64, x, y, n, yaw, n],
        _ => {
            // The hold time at the waypoint (s), at most an hour.
            let hold = match p[0] {
                h if h.is_finite() && (0.0..=3600.0).contains(&h) => h,
                h => {
                    return Err((
                        result::INVALID_PARAM1,
                        format!("hold time {h} s is not in [0, 3600]"),
                    ));
                }
            };
            [index as f64, action as f64, x, y, z, yaw, hold]
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const PLACE: Place = Place {
        origin: [47.397742, 8.545594, 488.0],
        home_g: [0.5, -0.5, 0.0],
    };

    fn item(command: u16, frame: u32, x: i32, y: i32, z: f32, yaw: f32) -> RawItem {
        RawItem {
            command,
            frame,
            params: [0.0, 0.0, 0.0, yaw],
            x,
            y,
            z,
        }
    }

    /// A waypoint 1e-5 deg north of the origin (1.112 m on a sphere of 6371 km) at 2 m above
    /// home, facing east: x 0, y 1.112 m, z 2 m, heading 0; the same in AMSL, NED and ENU.
    #[test]
    fn a_waypoint_of_every_frame_lands_in_the_ground_frame() {
        let lat = (47.397742e7_f64).round() as i32 + 100;
        let lon = (8.545594e7_f64).round() as i32;
        let rel = item(
            item_cmd::WAYPOINT,
            frame::GLOBAL_RELATIVE_ALT_INT,
            lat,
            lon,
            2.0,
            90.0,
        );
        let p = commander_item(3, &rel, &PLACE, 1.0).expect("valid");
        let north = 1e-5_f64.to_radians() * ned::EARTH_RADIUS_M;
        // The origin's lat/lon went through f64 and i32: within a millimetre.
        assert!((p[3] - north).abs() < 2e-3 && p[2].abs() < 2e-3, "{p:?}");
        assert_eq!(
            (p[0], p[1], p[4]),
            (3.0, mission_action::WAYPOINT as f64, 2.0)
        );
        assert!(p[5].abs() < 1e-12, "east is heading 0: {}", p[5]);
        let amsl = item(item_cmd::WAYPOINT, frame::GLOBAL_INT, lat, lon, 490.0, 90.0);
        assert_eq!(
            commander_item(3, &amsl, &PLACE, 1.0).expect("valid")[4],
            2.0
        );
        let ned = item(
            item_cmd::WAYPOINT,
            frame::LOCAL_NED,
            20_000,
            10_000,
            -3.0,
            0.0,
        );
        let q = commander_item(0, &ned, &PLACE, 1.0).expect("valid");
        assert_eq!([q[2], q[3], q[4]], [1.0, 2.0, 3.0]);
        assert!((q[5] - FRAC_PI_2).abs() < 1e-12, "north is heading pi/2");
        let enu = item(
            item_cmd::WAYPOINT,
            frame::LOCAL_ENU,
            10_000,
            20_000,
            3.0,
            f32::NAN,
        );
        let r = commander_item(0, &enu, &PLACE, 1.0).expect("valid");
        assert_eq!([r[2], r[3], r[4]], [1.0, 2.0, 3.0]);
        assert!(r[5].is_nan());
    }

    /// A take-off's altitude is above home; a landing at lat/lon 0 lands where the vehicle
    /// is; a speed of -1 is the cruise speed; unknown commands, frames, NaN refused.
    #[test]
    fn take_off_land_speed_and_refusals() {
        let t = item(
            item_cmd::TAKEOFF,
            frame::GLOBAL_RELATIVE_ALT_INT,
            0,
            0,
            1.5,
            f32::NAN,
        );
        let p = commander_item(0, &t, &PLACE, 1.0).expect("valid");
        assert_eq!((p[1], p[4]), (mission_action::TAKEOFF as f64, 1.5));
        let l = item(
            item_cmd::LAND,
            frame::GLOBAL_RELATIVE_ALT_INT,
            0,
            0,
            0.0,
            f32::NAN,
        );
        let q = commander_item(1, &l, &PLACE, 1.0).expect("valid");
        assert!(q[2].is_nan() && q[3].is_nan());
        let mut s = item(item_cmd::DO_CHANGE_SPEED, frame::MISSION, 0, 0, 0.0, 0.0);
        s.params[1] = -1.0;
        assert_eq!(commander_item(2, &s, &PLACE, 1.25).expect("valid")[6], 1.25);
        s.params[1] = 0.0;
        assert_eq!(
            commander_item(2, &s, &PLACE, 1.0).map_err(|e| e.0),
            Err(result::INVALID_PARAM2)
        );
        // A waypoint's hold time (param 1, s): to the commander as its last parameter.
        let mut w = item(item_cmd::WAYPOINT, frame::LOCAL_NED, 0, 0, -1.0, 0.0);
        assert_eq!(commander_item(3, &w, &PLACE, 1.0).expect("valid")[6], 0.0);
        w.params[0] = 2.5;
        assert_eq!(commander_item(3, &w, &PLACE, 1.0).expect("valid")[6], 2.5);
        for bad in [-1.0, f32::NAN, 4000.0] {
            w.params[0] = bad;
            assert_eq!(
                commander_item(3, &w, &PLACE, 1.0).map_err(|e| e.0),
                Err(result::INVALID_PARAM1),
                "{bad}"
            );
        }
        let cam = item(2000, frame::MISSION, 0, 0, 0.0, 0.0);
        assert_eq!(
            commander_item(0, &cam, &PLACE, 1.0).map_err(|e| e.0),
            Err(result::UNSUPPORTED)
        );
        let body = item(item_cmd::WAYPOINT, 12, 0, 0, 0.0, 0.0);
        assert_eq!(
            commander_item(0, &body, &PLACE, 1.0).map_err(|e| e.0),
            Err(result::UNSUPPORTED_FRAME)
        );
        let nan = item(item_cmd::WAYPOINT, frame::LOCAL_NED, 0, 0, f32::NAN, 0.0);
        assert_eq!(
            commander_item(0, &nan, &PLACE, 1.0).map_err(|e| e.0),
            Err(result::INVALID_Z)
        );
        let zero = item(item_cmd::WAYPOINT, frame::GLOBAL_INT, 0, 0, 500.0, 0.0);
        assert_eq!(
            commander_item(0, &zero, &PLACE, 1.0).map_err(|e| e.0),
            Err(result::INVALID_X)
        );
        // A loiter at lat/lon 0: an altitude item held param 1 s where the vehicle is; at
        // a place, a waypoint held as long.
        let mut here = item(
            item_cmd::LOITER_TIME,
            frame::GLOBAL_RELATIVE_ALT_INT,
            0,
            0,
            0.75,
            f32::NAN,
        );
        here.params[0] = 2.0;
        let a = commander_item(4, &here, &PLACE, 1.0).expect("valid");
        assert_eq!(
            (a[1], a[4], a[6]),
            (mission_action::WAYPOINT as f64, 0.75, 2.0)
        );
        assert!(a[2].is_nan() && a[3].is_nan() && a[5].is_nan(), "{a:?}");
        let mut there = item(
            item_cmd::LOITER_TIME,
            frame::LOCAL_NED,
            10_000,
            0,
            -1.0,
            1.0,
        );
        there.params[0] = 1.0;
        let b = commander_item(5, &there, &PLACE, 1.0).expect("valid");
        assert_eq!([b[2], b[3], b[4], b[6]], [0.0, 1.0, 1.0, 1.0]);
        assert!(b[5].is_nan(), "param 4 is no heading: {}", b[5]);
    }
}

//! Where the flight goes and when it ends: the wayset, the guidance's waypoints and the
//! progress along them, the end condition the plant and the launcher judge by.

use crate::units;
use serde::Deserialize;

/// The wayset W of seed 000 section 2.3: a box centred on the waypoint w.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wayset {
    /// The waypoint w as x of eq. (14).
    pub center: [f64; 12],
    /// Half-widths per component of x (all positive).
    pub half_width: [f64; 12],
}

impl Wayset {
    /// Whether a state x lies inside the wayset (the attitude difference is wrapped).
    pub fn contains(&self, x: &[f64; 12]) -> bool {
        (0..12).all(|k| {
            let mut d = x[k] - self.center[k];
            if (3..6).contains(&k) {
                d = vehicle::rotation::wrap_angle(d);
            }
            d.abs() <= self.half_width[k]
        })
    }
}

/// `[[guidance.waypoints]]`: one wayset of a route. Half-widths left out are `[wayset]`'s.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct WaypointItem {
    /// Centre position (m).
    pub center_position_m: [f64; 3],
    /// Centre attitude (rad). Default level.
    #[serde(default)]
    pub center_euler_rad: [f64; 3],
    /// Half-widths of the position (m).
    pub half_width_position_m: Option<[f64; 3]>,
    /// Half-widths of the attitude (rad).
    pub half_width_euler_rad: Option<[f64; 3]>,
    /// Half-widths of the velocity (m/s).
    pub half_width_velocity_mps: Option<[f64; 3]>,
    /// Half-widths of the body rates (rad/s).
    pub half_width_body_rates_radps: Option<[f64; 3]>,
    /// Time to stay inside before the next waypoint (`hold-s`). Default 0.
    #[serde(default, rename = "hold-s", with = "units::seconds")]
    pub hold_ns: u64,
    /// Fly through: reached when the position is inside its half-widths, whatever the
    /// velocity and attitude. Default false.
    #[serde(default)]
    pub pass: bool,
}

/// One wayset of the route the guidance flies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// The wayset.
    pub wayset: Wayset,
    /// Time to stay inside before the next one.
    pub hold_ns: u64,
    /// Reached on its position alone.
    pub pass: bool,
}

/// Progress along a route of waypoints, by the one rule the guidance (at its samples, on
/// the estimate) and the launcher (every tick, on the truth) both apply: past each waypoint
/// but the last once the state has reached it ([`Waypoint::reached`]) and stayed for its
/// hold time. The last is the end condition, judged apart.
#[derive(Debug, Clone)]
pub struct RouteProgress {
    route: Vec<Waypoint>,
    index: usize,
    /// Since when the state has been at the current waypoint.
    since_ns: Option<u64>,
}

impl RouteProgress {
    /// At the start of `route` (at least one waypoint: [`crate::Scenario::route`]).
    pub fn new(route: Vec<Waypoint>) -> Self {
        assert!(!route.is_empty(), "a route ends in the wayset");
        Self {
            route,
            index: 0,
            since_ns: None,
        }
    }

    /// The waypoints, in order.
    pub fn waypoints(&self) -> &[Waypoint] {
        &self.route
    }

    /// The index of the waypoint flown to.
    pub fn index(&self) -> usize {
        self.index
    }

    /// The waypoint flown to.
    pub fn current(&self) -> &Waypoint {
        &self.route[self.index]
    }

    /// Whether only the last waypoint (the end condition) is left.
    pub fn at_last(&self) -> bool {
        self.index + 1 == self.route.len()
    }

    /// Moves on from state `x` at `t_ns`; the waypoints passed, each with the time the state
    /// reached it.
    pub fn advance(&mut self, t_ns: u64, x: &[f64; 12]) -> Vec<(usize, u64)> {
        let mut passed = Vec::new();
        while !self.at_last() {
            let wp = &self.route[self.index];
            if !wp.reached(x) {
                self.since_ns = None;
                break;
            }
            let since = *self.since_ns.get_or_insert(t_ns);
            if t_ns - since < wp.hold_ns {
                break;
            }
            passed.push((self.index, since));
            self.index += 1;
            self.since_ns = None;
        }
        passed
    }
}

/// The end of a flight, judged tick by tick on the true state: the route's waypoints in
/// order ([`RouteProgress`]), then the wayset held for `[end] hold-s` (a quad-x trajectory's
/// only once its window is over), or the time limit. One rule for the plant, which in lockstep
/// holds after the tick it is met at, so every run of a scenario ends on the same tick and
/// its recording with it, and for the launcher, which judges the flight by it.
#[derive(Debug, Clone)]
pub struct EndCondition {
    /// The route, the wayset last.
    pub route: RouteProgress,
    wayset: Wayset,
    hold_ns: u64,
    time_limit_ns: u64,
    /// A trajectory is scored over its window: the wayset counts only after it.
    window_end_ns: u64,
    /// Since when the state has been in the wayset (the route done), while it is.
    pub entered_ns: Option<u64>,
    /// The wayset was held for the hold time.
    pub reached: bool,
}

/// What one tick did to an [`EndCondition`].
#[derive(Debug, Default, PartialEq)]
pub struct EndTick {
    /// The waypoints passed at this tick, each with the time the state reached it.
    pub passed: Vec<(usize, u64)>,
    /// Once the route is done (and a trajectory's window over): whether the state is in the
    /// wayset; `None` before.
    pub in_wayset: Option<bool>,
    /// The flight ends at this tick: the wayset held, or the time limit.
    pub done: bool,
}

impl EndCondition {
    /// The end condition of a flight along `route` (its last waypoint the wayset), which
    /// holds `wayset` for `hold_ns` once a trajectory's window (to `window_end_ns`; 0: none)
    /// is over, or stops at `time_limit_ns`; at the start of the flight.
    /// [`crate::Scenario::end_condition`] gives a scenario's.
    pub fn new(
        route: Vec<Waypoint>,
        wayset: Wayset,
        hold_ns: u64,
        time_limit_ns: u64,
        window_end_ns: u64,
    ) -> Self {
        Self {
            route: RouteProgress::new(route),
            wayset,
            hold_ns,
            time_limit_ns,
            window_end_ns,
            entered_ns: None,
            reached: false,
        }
    }

    /// The true state `x` at `t_ns`.
    pub fn tick(&mut self, t_ns: u64, x: &[f64; 12]) -> EndTick {
        let mut out = EndTick {
            done: t_ns >= self.time_limit_ns || self.reached,
            ..EndTick::default()
        };
        if self.reached || t_ns < self.window_end_ns {
            return out;
        }
        out.passed = self.route.advance(t_ns, x);
        if !self.route.at_last() {
            return out;
        }
        out.in_wayset = Some(self.wayset.contains(x));
        if self.wayset.contains(x) {
            let entered = *self.entered_ns.get_or_insert(t_ns);
            if t_ns - entered >= self.hold_ns {
                self.reached = true;
                out.done = true;
            }
        } else {
            self.entered_ns = None;
        }
        out
    }
}

impl Waypoint {
    /// Whether state `x` has reached this waypoint.
    pub fn reached(&self, x: &[f64; 12]) -> bool {
        if self.pass {
            (0..3).all(|k| (x[k] - self.wayset.center[k]).abs() <= self.wayset.half_width[k])
        } else {
            self.wayset.contains(x)
        }
    }
}

/// The state 12-vector x of seed 000 eq. (14) from its four parts: position, attitude,
/// velocity, body rates.
pub(crate) fn cat4(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> [f64; 12] {
    [
        a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2], d[0], d[1], d[2],
    ]
}

//! The estimator's core: the three kinds of estimator (`[estimator] mode`) behind one type
//! that takes samples and returns estimates, with no transport. The node
//! ([`crate::node`]) drains the topics into it, calls it once per trigger sample and
//! publishes what it returns.
//!
//! - `filter` ([`crate::filter`]): triggered by the IMU; motion capture and range are queued
//!   and fused once the IMU sample of their tick (or a later one) has been taken. A core that
//!   joins a running system (its first IMU sample is not the first tick: a restart) waits
//!   for a motion-capture fix and starts there, at rest, with the filter's wide initial
//!   covariance; until then it returns nothing.
//! - `complementary` ([`crate::complementary`]): triggered by the IMU; the attitude and the
//!   altitude, the position and velocity across the ground zero with an unbounded variance.
//! - `truth`: triggered by the truth; the estimate is the truth, and a truth message that
//!   cannot be used gives the last valid estimate again, flagged `INPUT_REJECTED`.

use crate::{estimate_from_truth, valid};
use ipc_types::{EstimatedState, Imu, Mocap, Range, Truth, estimate_health, estimator_mode};
use scenario::EstimatorMode;
use std::collections::VecDeque;

/// The sample that triggers an estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trigger {
    /// `plant/imu`.
    Imu,
    /// `plant/truth`.
    Truth,
}

impl Trigger {
    /// What triggers the estimates of `mode` (what a replay of the estimator feeds it).
    pub fn of(mode: EstimatorMode) -> Self {
        match mode {
            EstimatorMode::Truth => Self::Truth,
            EstimatorMode::Filter | EstimatorMode::Complementary => Self::Imu,
        }
    }

    /// Its topic.
    pub fn topic(self) -> ipc_types::Topic {
        match self {
            Self::Imu => ipc_types::Topic::PlantImu,
            Self::Truth => ipc_types::Topic::PlantTruth,
        }
    }
}

/// One estimate, as the node publishes it on `estimator/state`.
#[derive(Debug, Clone, Copy)]
pub struct Output {
    /// The estimate.
    pub state: EstimatedState,
    /// The simulation time of the sample the estimate is of (the header's `sim_time_ns`).
    pub t_ns: u64,
    /// The time of the plant's tick it goes back to (`source_sim_time_ns`).
    pub source_t_ns: u64,
    /// A sensor is silent: the service reports itself degraded.
    pub degraded: bool,
}

enum Kind {
    Filter(Box<FilterKind>),
    Complementary(ComplementaryKind),
    Truth(TruthKind),
}

struct FilterKind {
    f: crate::filter::Filter,
    params: FilterParams,
    /// `None` until the first IMU sample; then whether the core is still waiting for a
    /// motion-capture fix to join a running system from.
    joining: Option<bool>,
    /// Samples that arrived ahead of the IMU sample being processed (realtime, behind).
    mocap_due: VecDeque<Mocap>,
    range_due: VecDeque<Range>,
}

/// What a filter started anew (on joining) is made of.
#[derive(Clone, Copy)]
struct FilterParams {
    config: scenario::sensors::FilterConfig,
    sensors: scenario::sensors::SensorConfig,
    gravity_mps2: f64,
}

struct ComplementaryKind {
    f: crate::complementary::Complementary,
    last_t: Option<u64>,
    /// Range samples taken after the next IMU sample's step.
    range_due: Vec<Range>,
    rejected: u64,
    calibration: crate::calibration::Calibration,
}

struct TruthKind {
    last: Option<EstimatedState>,
    rejected: u64,
}

/// The estimator of a scenario: see the module's documentation.
pub struct EstimatorCore {
    kind: Kind,
}

impl EstimatorCore {
    /// The estimator `sc` names, at its initial state.
    pub fn new(sc: &scenario::Scenario) -> Self {
        let kind = match sc.estimator {
            EstimatorMode::Filter => {
                let params = FilterParams {
                    config: sc.filter,
                    sensors: sc.sensors,
                    gravity_mps2: sc.model.gravity_mps2(),
                };
                Kind::Filter(Box::new(FilterKind {
                    f: params.filter(&sc.initial, 0),
                    params,
                    joining: None,
                    mocap_due: VecDeque::new(),
                    range_due: VecDeque::new(),
                }))
            }
            EstimatorMode::Complementary => {
                let x0 = &sc.initial;
                Kind::Complementary(ComplementaryKind {
                    f: crate::complementary::Complementary::new(
                        sc.complementary_tau_s,
                        vehicle::rotation::zyx_of_123(&vehicle::Vector3::new(x0[3], x0[4], x0[5])),
                        x0[2],
                    ),
                    last_t: None,
                    range_due: Vec::new(),
                    rejected: 0,
                    calibration: crate::calibration::Calibration::new(
                        sc.calibration_ns,
                        sc.model.gravity_mps2(),
                    ),
                })
            }
            EstimatorMode::Truth => Kind::Truth(TruthKind {
                last: None,
                rejected: 0,
            }),
        };
        Self { kind }
    }

    /// The topic whose samples trigger an estimate.
    pub fn trigger(&self) -> Trigger {
        match self.kind {
            Kind::Truth(_) => Trigger::Truth,
            _ => Trigger::Imu,
        }
    }

    /// Whether the core takes motion capture ([`Self::mocap`]).
    pub fn uses_mocap(&self) -> bool {
        matches!(self.kind, Kind::Filter(_))
    }

    /// Whether the core takes the range sensor ([`Self::range`]).
    pub fn uses_range(&self) -> bool {
        !matches!(self.kind, Kind::Truth(_))
    }

    /// A motion-capture sample, as it arrived; fused with the IMU sample of its arrival tick.
    pub fn mocap(&mut self, m: Mocap) {
        if let Kind::Filter(k) = &mut self.kind {
            k.mocap_due.push_back(m);
        }
    }

    /// A range sample, as it arrived; taken after the next IMU sample's step.
    pub fn range(&mut self, r: Range) {
        match &mut self.kind {
            Kind::Filter(k) => k.range_due.push_back(r),
            Kind::Complementary(k) => k.range_due.push(r),
            Kind::Truth(_) => {}
        }
    }

    /// An IMU sample: the estimate of its tick, or nothing (a sample the complementary
    /// filter rejects, a filter still waiting for a fix to join from, a truth core).
    pub fn imu(&mut self, m: &Imu) -> Option<Output> {
        match &mut self.kind {
            Kind::Filter(k) => k.imu(m),
            Kind::Complementary(k) => k.imu(m),
            Kind::Truth(_) => None,
        }
    }

    /// A truth sample: the estimate of its tick (a truth core), or nothing.
    pub fn truth(&mut self, t: &Truth) -> Option<Output> {
        match &mut self.kind {
            Kind::Truth(k) => k.truth(t),
            _ => None,
        }
    }

    /// Samples refused so far (not finite, out of bounds, out of order, gated).
    pub fn rejected_inputs(&self) -> u64 {
        match &self.kind {
            Kind::Filter(k) => {
                let c = k.f.counters;
                c.imu_rejected + c.mocap_rejected + c.range_rejected
            }
            Kind::Complementary(k) => k.rejected,
            Kind::Truth(k) => k.rejected,
        }
    }

    /// Motion-capture samples fused so far (the service's `extra` counter).
    pub fn mocap_fused(&self) -> u64 {
        match &self.kind {
            Kind::Filter(k) => k.f.counters.mocap_fused,
            _ => 0,
        }
    }
}

impl FilterParams {
    fn filter(&self, x0: &[f64; 12], t_ns: u64) -> crate::filter::Filter {
        crate::filter::Filter::new(self.config, self.sensors, self.gravity_mps2, x0, t_ns)
    }
}

impl FilterKind {
    fn imu(&mut self, m: &Imu) -> Option<Output> {
        let t = m.header.sim_time_ns;
        if *self.joining.get_or_insert(t > 0) && !self.join(t) {
            return None;
        }
        let f = &mut self.f;
        f.imu(t, m.gyro_radps, m.accel_mps2);
        while self
            .mocap_due
            .front()
            .is_some_and(|s| s.header.sim_time_ns <= t)
        {
            if let Some(s) = self.mocap_due.pop_front() {
                f.mocap(s.header.source_sim_time_ns, s.pos_g_m, s.quat_gb);
            }
        }
        while self
            .range_due
            .front()
            .is_some_and(|s| s.header.sim_time_ns <= t)
        {
            if let Some(s) = self.range_due.pop_front()
                && s.header.sim_time_ns == t
            {
                f.range(t, (s.valid == 1).then_some(s.distance_m));
            }
        }
        let e = f.estimate();
        let stale = estimate_health::MOCAP_STALE | estimate_health::RANGE_STALE;
        Some(Output {
            state: EstimatedState {
                x: e.x,
                quat_gb: e.quat_gb,
                variance: e.variance,
                health: e.health,
                mode: estimator_mode::FILTER,
                ..EstimatedState::default()
            },
            t_ns: t,
            source_t_ns: t,
            degraded: e.health & stale != 0,
        })
    }

    /// Starts the filter at the newest finite motion-capture fix taken by `t`, at rest;
    /// false while there is none.
    fn join(&mut self, t: u64) -> bool {
        let fix = self.mocap_due.iter().rev().find(|s| {
            s.header.sim_time_ns <= t
                && s.pos_g_m
                    .iter()
                    .chain(s.quat_gb.iter())
                    .all(|v| v.is_finite())
        });
        let Some(fix) = fix else {
            return false;
        };
        let e =
            vehicle::rotation::euler_from_quat(&vehicle::rotation::quat_from_array(fix.quat_gb));
        let p = fix.pos_g_m;
        let x0 = [
            p[0], p[1], p[2], e.x, e.y, e.z, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        ];
        self.f = self.params.filter(&x0, t);
        self.mocap_due.retain(|s| s.header.sim_time_ns > t);
        self.joining = Some(false);
        tracing::info!(
            "joined the running system at t = {:.3} s from a motion-capture fix",
            t as f64 * 1e-9
        );
        true
    }
}

impl ComplementaryKind {
    fn imu(&mut self, m: &Imu) -> Option<Output> {
        let t = m.header.sim_time_ns;
        let ok = m
            .gyro_radps
            .iter()
            .chain(&m.accel_mps2)
            .all(|v| v.is_finite() && v.abs() < 1e3);
        if !ok {
            self.rejected += 1;
            return None;
        }
        let dt = self
            .last_t
            .map_or(0.0, |l| t.saturating_sub(l) as f64 * 1e-9);
        self.last_t = Some(t);
        let (gyro, accel) = (
            vehicle::Vector3::from(m.gyro_radps),
            vehicle::Vector3::from(m.accel_mps2),
        );
        let f = &mut self.f;
        let (gyro, accel) = match self.calibration.sample(t, &gyro, &accel) {
            crate::calibration::Step::Averaging => (gyro, accel),
            crate::calibration::Step::Done => {
                // The offsets are known: the attitude integrated on the raw gyro so far is
                // dropped for the accelerometer's (level at rest) and the yaw it started at.
                let (g, a) = self.calibration.correct(&gyro, &accel);
                f.euler[0] = 0.0;
                f.euler[1] = 0.0;
                f.euler[2] = f.start_yaw;
                (g, a)
            }
            crate::calibration::Step::Calibrated => self.calibration.correct(&gyro, &accel),
        };
        f.imu(&gyro, &accel, dt);
        for r in self.range_due.drain(..) {
            if r.distance_m.is_finite() {
                f.range(r.header.sim_time_ns, (r.valid == 1).then_some(r.distance_m));
            }
        }
        // The filter's Z-Y-X angles as the wire's rotation and 1-2-3 angles.
        let q = vehicle::rotation::quat_from_euler_zyx(&f.euler);
        let e = vehicle::rotation::euler_from_quat(&q);
        let free = f64::MAX;
        Some(Output {
            state: EstimatedState {
                x: [
                    0.0, 0.0, f.z, e[0], e[1], e[2], 0.0, 0.0, f.vz, f.rates[0], f.rates[1],
                    f.rates[2],
                ],
                quat_gb: vehicle::rotation::quat_to_array(&q),
                variance: [
                    free, free, 0.0, 0.0, 0.0, 0.0, free, free, 0.0, 0.0, 0.0, 0.0,
                ],
                health: estimate_health::OK,
                mode: estimator_mode::COMPLEMENTARY,
                ..EstimatedState::default()
            },
            t_ns: t,
            source_t_ns: t,
            degraded: false,
        })
    }
}

impl TruthKind {
    fn truth(&mut self, t: &Truth) -> Option<Output> {
        let state = if valid(t) {
            let mut est = EstimatedState::default();
            estimate_from_truth(t, &mut est);
            self.last = Some(est);
            est
        } else {
            self.rejected += 1;
            // Nothing valid has ever come: there is nothing to estimate from.
            EstimatedState {
                health: estimate_health::INPUT_REJECTED,
                ..self.last?
            }
        };
        Some(Output {
            state,
            t_ns: t.header.sim_time_ns,
            source_t_ns: t.header.source_sim_time_ns,
            degraded: false,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::Header;
    use std::path::Path;

    fn core_of(file: &str) -> (EstimatorCore, scenario::Scenario) {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenarios")
            .join(file);
        let sc = scenario::Scenario::load(&path).expect("a shipped scenario");
        (EstimatorCore::new(&sc), sc)
    }

    fn header(t_ns: u64) -> Header {
        Header {
            sim_time_ns: t_ns,
            source_sim_time_ns: t_ns,
            ..Header::default()
        }
    }

    /// The IMU of a vehicle at rest: no rotation, the specific force straight up.
    fn at_rest(t_ns: u64, g: f64) -> Imu {
        Imu {
            header: header(t_ns),
            gyro_radps: [0.0; 3],
            accel_mps2: [0.0, 0.0, g],
        }
    }

    #[test]
    fn each_mode_is_triggered_by_its_topic_and_takes_its_sensors() {
        let (truth, _) = core_of("paper-a.toml");
        assert_eq!(
            (truth.trigger(), truth.uses_mocap(), truth.uses_range()),
            (Trigger::Truth, false, false)
        );
        let (filter, _) = core_of("paper-a-sensors.toml");
        assert_eq!(
            (filter.trigger(), filter.uses_mocap(), filter.uses_range()),
            (Trigger::Imu, true, true)
        );
        let (comp, _) = core_of("quad-plus-hover-complementary.toml");
        assert_eq!(
            (comp.trigger(), comp.uses_mocap(), comp.uses_range()),
            (Trigger::Imu, false, true)
        );
        // What a replay feeds each mode is what its core is triggered by.
        for file in [
            "paper-a.toml",
            "paper-a-sensors.toml",
            "quad-plus-hover-complementary.toml",
        ] {
            let (core, sc) = core_of(file);
            assert_eq!(Trigger::of(sc.estimator), core.trigger(), "{file}");
        }
        assert_eq!(Trigger::Imu.topic(), ipc_types::Topic::PlantImu);
        assert_eq!(Trigger::Truth.topic(), ipc_types::Topic::PlantTruth);
    }

    #[test]
    fn truth_is_copied_and_a_bad_message_repeats_the_last_flagged() {
        let (mut core, _) = core_of("paper-a.toml");
        let t = Truth {
            header: Header {
                sim_time_ns: 5_000_000,
                source_sim_time_ns: 4_000_000,
                ..Header::default()
            },
            pos_g_m: [1.0, 2.0, 3.0],
            quat_gb: [1.0, 0.0, 0.0, 0.0],
            ..Truth::default()
        };
        let mut bad = t;
        bad.pos_g_m[0] = f64::NAN;
        // Nothing valid yet: nothing to publish, one rejection.
        assert!(core.truth(&bad).is_none());
        assert_eq!(core.rejected_inputs(), 1);
        let out = core.truth(&t).expect("an estimate");
        assert_eq!((out.t_ns, out.source_t_ns), (5_000_000, 4_000_000));
        assert_eq!(out.state.x[..3], [1.0, 2.0, 3.0]);
        assert_eq!(out.state.health, estimate_health::OK);
        bad.header.sim_time_ns = 6_000_000;
        let again = core.truth(&bad).expect("the last again");
        assert_eq!(again.state.x[..3], [1.0, 2.0, 3.0]);
        assert_eq!(again.state.health, estimate_health::INPUT_REJECTED);
        assert_eq!(again.t_ns, 6_000_000);
        assert_eq!(core.rejected_inputs(), 2);
        // An IMU sample means nothing to a truth core.
        assert!(core.imu(&at_rest(0, 9.81)).is_none());
    }

    #[test]
    fn the_complementary_core_refuses_a_bad_imu_sample_and_reads_the_range_after_the_step() {
        let (mut core, sc) = core_of("quad-plus-hover-complementary.toml");
        let g = sc.model.gravity_mps2();
        let z0 = sc.initial[2];
        let mut bad = at_rest(0, g);
        bad.gyro_radps[1] = f64::INFINITY;
        assert!(core.imu(&bad).is_none());
        assert_eq!(core.rejected_inputs(), 1);
        let out = core.imu(&at_rest(0, g)).expect("an estimate");
        assert_eq!(out.state.mode, estimator_mode::COMPLEMENTARY);
        assert_eq!(out.state.variance[0], f64::MAX);
        assert!((out.state.x[2] - z0).abs() < 1e-12, "{:?}", out.state.x);
        // A range sample 0.5 m above the estimate pulls the altitude up at the next step,
        // not before it.
        core.range(Range {
            header: header(1_000_000),
            distance_m: z0 + 0.5,
            valid: 1,
            reserved: 0,
        });
        let out = core.imu(&at_rest(1_000_000, g)).expect("an estimate");
        assert!(out.state.x[2] > z0, "{:?}", out.state.x);
    }

    #[test]
    fn a_filter_that_joins_late_waits_for_a_fix_and_starts_there() {
        let (mut core, sc) = core_of("paper-a-sensors.toml");
        let g = sc.model.gravity_mps2();
        let t = 2_000_000_000;
        assert!(core.imu(&at_rest(t, g)).is_none(), "no fix yet");
        let fix = |t_ns: u64, x: f64| Mocap {
            header: header(t_ns),
            pos_g_m: [x, 0.5, 1.5],
            quat_gb: [1.0, 0.0, 0.0, 0.0],
        };
        // A fix from after the IMU sample cannot start it; a non-finite one neither.
        core.mocap(fix(t + 2_000_000, 7.0));
        let mut nan = fix(t, 0.0);
        nan.pos_g_m[0] = f64::NAN;
        core.mocap(nan);
        assert!(core.imu(&at_rest(t + 1_000_000, g)).is_none());
        core.mocap(fix(t + 1_000_000, 0.25));
        let out = core
            .imu(&at_rest(t + 2_000_000, g))
            .expect("joined at the fix");
        assert!((out.state.x[0] - 0.25).abs() < 0.05, "{:?}", out.state.x);
        assert!((out.state.x[2] - 1.5).abs() < 0.05, "{:?}", out.state.x);
        assert_eq!(out.state.mode, estimator_mode::FILTER);
    }

    #[test]
    fn a_filter_from_the_first_tick_estimates_at_once_and_degrades_without_motion_capture() {
        let (mut core, sc) = core_of("paper-a-sensors.toml");
        let g = sc.model.gravity_mps2();
        let first = core.imu(&at_rest(0, g)).expect("an estimate at t = 0");
        assert!(!first.degraded);
        let mut last = first;
        for k in 1..=200u64 {
            last = core.imu(&at_rest(k * 1_000_000, g)).expect("an estimate");
        }
        // 200 ms without motion capture or range: both stale.
        assert!(last.degraded);
        let stale = estimate_health::MOCAP_STALE | estimate_health::RANGE_STALE;
        assert_eq!(last.state.health & stale, stale);
    }
}

//! What the launcher reads of a trajectory flight: the true position and attitude against
//! the reference over the scoring window, the battery's lowest voltage. The reference is
//! computed here from the scenario, independently of the controller's.

use crate::summary::Tracking;
use ipc_types::Truth;
use scenario::quad_x::TrajectoryConfig;
use vehicle::Vector3;
use vehicle::quad_x::QuadXParams;
use vehicle::quad_x::flatness::reference_inputs;

/// Sums over the scoring window.
pub struct TrackingWatch {
    cfg: TrajectoryConfig,
    params: QuadXParams,
    n: u64,
    pos2: f64,
    max: f64,
    att2: f64,
    end_altitude: f64,
    /// The lowest battery voltage measured.
    pub battery_min_v: Option<f64>,
    /// Commands whose demand left the rotors' range.
    pub saturated_ticks: u64,
}

impl TrackingWatch {
    /// The watch of a trajectory flown by a vehicle.
    pub fn new(cfg: TrajectoryConfig, params: QuadXParams) -> Self {
        Self {
            cfg,
            params,
            n: 0,
            pos2: 0.0,
            max: 0.0,
            att2: 0.0,
            end_altitude: 0.0,
            battery_min_v: None,
            saturated_ticks: 0,
        }
    }

    /// One tick of the truth.
    pub fn truth(&mut self, t: &Truth) {
        let ns = t.header.sim_time_ns;
        let (from, to) = self.cfg.scoring_ns;
        if ns < from || ns > to {
            return;
        }
        let r = self.cfg.sample(ns);
        let e = Vector3::from(t.pos_g_m) - r.pos;
        self.n += 1;
        self.pos2 += e.norm_squared();
        self.max = self.max.max(e.norm());
        self.end_altitude = e[2];
        let p = &self.params;
        let ri = reference_inputs(&r, p.drag.d, p.drag.k_h, p.gravity_mps2, None);
        let q_ref = vehicle::rotation::quat_of_matrix(&ri.rot);
        let q = t.quat_gb;
        let dot = (q_ref[0] * q[0] + q_ref[1] * q[1] + q_ref[2] * q[2] + q_ref[3] * q[3]).abs();
        let angle = 2.0 * dot.min(1.0).acos();
        self.att2 += angle * angle;
    }

    /// A battery measurement.
    pub fn battery(&mut self, v: f64) {
        self.battery_min_v = Some(self.battery_min_v.map_or(v, |m| m.min(v)));
    }

    /// The figures.
    pub fn figures(&self) -> (Tracking, f64) {
        let n = self.n.max(1) as f64;
        let (from, to) = self.cfg.scoring_ns;
        (
            Tracking {
                window_s: [from as f64 * 1e-9, to as f64 * 1e-9],
                samples: self.n,
                position_rms_m: (self.pos2 / n).sqrt(),
                position_max_m: self.max,
                end_altitude_error_m: self.end_altitude,
            },
            (self.att2 / n).sqrt(),
        )
    }
}

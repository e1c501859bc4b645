//! The `quad-x` allocation (seed 002): the iterative thrust mixing of section 4.2.3,
//! saturation by Algorithm 1 or clipping, the motor inputs from inverting the thrust map (3),
//! and the battery-voltage compensation of section 4.4 from the measured voltage.
//!
//! The compensation scales each rotor's thrust command by the ratio k1v v + k0v before the
//! map is inverted: for the collective thrust this is (65) exactly, and the torques are
//! compensated with it (seed 002 scales c_cmd alone, its torques then come out off by the
//! same ratio). The thrust range Algorithm 1 works in is the one the rotors produce at the
//! measured voltage.

use crate::allocation::Allocation;
use ipc_types::{alloc_method, saturation};
use scenario::quad_x::QuadXMixing;
use vehicle::Vector3;
use vehicle::quad_x::QuadXParams;
use vehicle::quad_x::rotor::{Saturation, mix};
use vehicle::tilt_quad::rotor::Wrench6;

/// The allocator of a quad-x.
#[derive(Debug, Clone)]
pub struct QuadXMixer {
    params: QuadXParams,
    options: QuadXMixing,
    /// The newest measured battery voltage (V).
    voltage_v: Option<f64>,
}

impl QuadXMixer {
    /// The allocator of a vehicle with the scenario's options.
    pub fn new(params: QuadXParams, options: QuadXMixing) -> Self {
        Self {
            params,
            options,
            voltage_v: None,
        }
    }

    /// A battery measurement; false when it is refused (not finite, or outside twice the
    /// pack's range).
    pub fn battery(&mut self, v: f64) -> bool {
        let ok = self
            .params
            .battery
            .is_some_and(|b| v.is_finite() && v > 0.5 * b.empty_v && v < 2.0 * b.full_v);
        if ok {
            self.voltage_v = Some(v);
        }
        ok
    }

    /// The ratio of commanded to produced thrust the commands are scaled by: 1 without
    /// compensation or before the first measurement.
    pub fn ratio(&self) -> f64 {
        match (
            self.options.battery_compensation,
            self.params.battery,
            self.voltage_v,
        ) {
            (true, Some(b), Some(v)) => b.thrust_ratio(v),
            _ => 1.0,
        }
    }

    /// The weight (N).
    pub fn weight_n(&self) -> f64 {
        self.params.weight_n()
    }

    /// Allocates a body wrench: its z force is m c_cmd, its torque eta_des.
    pub fn allocate(&self, u: &Wrench6) -> Allocation {
        let p = &self.params;
        let c = u[2] / p.mass_kg;
        let eta = Vector3::new(u[3], u[4], u[5]);
        let ratio = self.ratio();
        let [lo, hi] = p.thrust_range_n();
        let range = [lo / ratio, hi / ratio];
        let m = mix(
            p,
            &eta,
            c,
            range,
            self.options.saturation,
            self.options.eta_z_assured_nm,
        );
        let mut flags = 0;
        for k in 0..4 {
            let f = m.demand_n[k];
            if f < range[0] - 1e-12 || f > range[1] + 1e-12 {
                flags |= saturation::rotor_bit(k + 1, 0);
            }
        }
        let method = if !m.saturated {
            alloc_method::MIXED
        } else if m.clipped {
            alloc_method::CLIPPED
        } else {
            alloc_method::SATURATION_PRIORITIES
        };
        if m.saturated {
            flags |= saturation::WRENCH_NOT_ACHIEVED;
        }
        let (eta_a, c_a) = p.wrench_of_thrusts(&m.thrust_n);
        let mut achieved = Wrench6::zeros();
        achieved[2] = c_a * p.mass_kg;
        achieved.fixed_rows_mut::<3>(3).copy_from(&eta_a);
        let _ = Saturation::Priorities;
        Allocation {
            motor_input: m.thrust_n.map(|f| p.input_of_thrust(ratio * f)),
            thrust_n: m.thrust_n,
            demand_thrust_n: m.demand_n,
            achieved,
            saturation: flags,
            method,
            qp_solves: m.iterations,
            ..Allocation::default()
        }
    }

    /// Every motor at its lowest input.
    pub fn motors_off(&self) -> Allocation {
        let [lo, _] = self.params.input_range;
        let f = self.params.thrust_of_input(lo);
        Allocation {
            motor_input: [lo; 4],
            thrust_n: [f; 4],
            demand_thrust_n: [f; 4],
            ..Allocation::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vehicle::quad_x::dynamics::Battery;

    /// The battery compensation: at any voltage of the pack's range, the
    /// thrust the plant's rotors produce for the hover command equals the demand within 1 %
    /// (the voltage measured with the plant's 5 mV noise at its worst, 3 sigma).
    #[test]
    fn battery_compensation_holds_the_hover_thrust() {
        let p = QuadXParams::reference();
        let b = p.battery.expect("the reference vehicle has a battery");
        let options = QuadXMixing {
            saturation: Saturation::Priorities,
            eta_z_assured_nm: 0.0,
            battery_compensation: true,
        };
        let hover = Wrench6::from_column_slice(&[0.0, 0.0, p.weight_n(), 0.0, 0.0, 0.0]);
        for k in 0..=36 {
            let v = b.empty_v + (b.full_v - b.empty_v) * k as f64 / 36.0;
            let mut battery = Battery::new(b);
            battery.voltage_v = v;
            for noise in [-0.015, 0.0, 0.015] {
                let mut m = QuadXMixer::new(p, options);
                assert!(m.battery(v + noise));
                let a = m.allocate(&hover);
                let produced: f64 = a
                    .motor_input
                    .iter()
                    .map(|&u| battery.produced(p.thrust_of_input(u)))
                    .sum();
                assert!(
                    (produced / p.weight_n() - 1.0).abs() < 0.01,
                    "at {v} V ({noise:+} V): {produced} N for {} N",
                    p.weight_n()
                );
            }
            // Without compensation the same command produces k1v v + k0v less.
            let mut m = QuadXMixer::new(
                p,
                QuadXMixing {
                    battery_compensation: false,
                    ..options
                },
            );
            m.battery(v);
            let a = m.allocate(&hover);
            let produced: f64 = a
                .motor_input
                .iter()
                .map(|&u| battery.produced(p.thrust_of_input(u)))
                .sum();
            assert!((produced * b.thrust_ratio(v) / p.weight_n() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn mixing_meets_the_demand_in_range_and_flags_saturation() {
        let p = QuadXParams::reference();
        let options = QuadXMixing {
            saturation: Saturation::Priorities,
            eta_z_assured_nm: 0.0,
            battery_compensation: false,
        };
        let m = QuadXMixer::new(p, options);
        let u = Wrench6::from_column_slice(&[0.0, 0.0, 9.0, 0.05, -0.02, 0.01]);
        let a = m.allocate(&u);
        assert_eq!(a.method, alloc_method::MIXED);
        assert!((a.achieved - u).norm() < 1e-9, "{}", a.achieved);
        // A yaw demand beyond the rotors at high thrust: Algorithm 1 gives up yaw only.
        let u = Wrench6::from_column_slice(&[0.0, 0.0, 26.0, 0.1, 0.0, 0.2]);
        let a = m.allocate(&u);
        assert_eq!(a.method, alloc_method::SATURATION_PRIORITIES);
        assert!(a.saturation & saturation::WRENCH_NOT_ACHIEVED != 0);
        assert!(
            (a.achieved[2] - 26.0).abs() < 1e-9 && (a.achieved[3] - 0.1).abs() < 1e-9,
            "{a:?}"
        );
        assert!(a.achieved[5] < 0.2);
    }
}

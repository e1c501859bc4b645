//! The `quad-plus` allocation (seed 003 Fig. 6, "control mixing"): the motor speeds of the
//! collective thrust and the body torque through (3) and (9) (the allocation and its
//! saturation are [`vehicle::quad_plus::model::allocate`]), then each motor's 0-100 throttle
//! from the Throttle2AV map's inverse.

use crate::allocation::Allocation;
use ipc_types::{alloc_method, saturation};
use vehicle::Vector3;
use vehicle::quad_plus::QuadPlusParams;
use vehicle::quad_plus::model::{allocate, wrench_of_speeds};
use vehicle::tilt_quad::rotor::{RotorState, Wrench6};

/// The allocator of a quad-plus.
#[derive(Debug, Clone, Copy)]
pub struct QuadPlusMixer {
    params: QuadPlusParams,
}

impl QuadPlusMixer {
    /// The allocator of a vehicle.
    pub fn new(params: QuadPlusParams) -> Self {
        Self { params }
    }

    /// The weight (N).
    pub fn weight_n(&self) -> f64 {
        self.params.weight_n()
    }

    /// Allocates a body wrench: its z force is the collective thrust, its torque the
    /// attitude PIDs' output.
    pub fn allocate(&self, u: &Wrench6) -> Allocation {
        let p = &self.params;
        let tau = Vector3::new(u[3], u[4], u[5]);
        let (w, met) = allocate(p, u[2], &tau);
        let (t, tq) = wrench_of_speeds(p, &w);
        let mut achieved = Wrench6::zeros();
        achieved[2] = t;
        achieved.fixed_rows_mut::<3>(3).copy_from(&tq);
        let spin = |s: f64| RotorState {
            spin_radps: s,
            eps_rad: 0.0,
            eta_rad: 0.0,
        };
        Allocation {
            rotors: w.map(spin),
            demand: w.map(spin),
            achieved,
            saturation: if met {
                0
            } else {
                saturation::WRENCH_NOT_ACHIEVED
            },
            method: if met {
                alloc_method::MIXED
            } else {
                alloc_method::SATURATION_PRIORITIES
            },
            motor_input: w.map(|s| p.throttle_of_speed(s)),
            thrust_n: w.map(|s| p.k * s * s),
            demand_thrust_n: w.map(|s| p.k * s * s),
            ..Allocation::default()
        }
    }

    /// Every motor at throttle 0 (the paper's connection check).
    pub fn motors_off(&self) -> Allocation {
        Allocation::default()
    }
}

//! Allocation cost by case: `cargo bench -p mixer --bench allocation`.
//!
//! Prints the median and the 99th percentile wall time of one `Allocator::allocate` for a
//! wrench in each regime: closed form (no limit active), one SOCP (achievable, a limit
//! active) and the prioritised cascade (not achievable, as in the scenario-B step).

use mixer::allocation::Allocator;
use std::time::Instant;
use vehicle::tilt_quad::VehicleParams;
use vehicle::tilt_quad::rotor::Wrench6;

fn measure(name: &str, u: Wrench6, n: usize) {
    let p = VehicleParams::paper();
    let mut a = Allocator::new(p, true);
    let mut t = Vec::with_capacity(n);
    let mut method = 0;
    for _ in 0..n {
        let t0 = Instant::now();
        let out = a.allocate(&u);
        t.push(t0.elapsed().as_secs_f64() * 1e6);
        method = out.method;
    }
    t.sort_by(f64::total_cmp);
    println!(
        "{name:<28} method {method}  p50 {:>8.1} us  p99 {:>8.1} us",
        t[n / 2],
        t[n * 99 / 100]
    );
}

fn main() {
    let w = VehicleParams::paper().weight_n();
    measure(
        "closed form (hover+)",
        Wrench6::from_column_slice(&[0.5, -0.3, w, 0.1, -0.05, 0.02]),
        20_000,
    );
    // Near the thrust limit with some roll torque: the first such wrench on a grid whose
    // minimum-norm solution overspins a rotor but that one SOCP still achieves.
    let p = VehicleParams::paper();
    let one_socp = (0..40)
        .flat_map(|i| {
            (1..20).map(move |j| {
                Wrench6::from_column_slice(&[
                    0.0,
                    0.0,
                    45.0 + 0.3 * i as f64,
                    0.2 * j as f64,
                    0.0,
                    0.0,
                ])
            })
        })
        .find(|u| Allocator::new(p, true).allocate(u).method == ipc_types::alloc_method::QP);
    match one_socp {
        Some(u) => measure(
            &format!("one SOCP (f_z {:.1}, tau_x {:.1})", u[2], u[3]),
            u,
            500,
        ),
        None => println!("one SOCP: no wrench of the grid needs exactly one SOCP"),
    }
    measure(
        "cascade (scenario-B step)",
        Wrench6::from_column_slice(&[2.132 * 225.0, 0.0, w, 0.0, 0.0, 0.0]),
        500,
    );
}

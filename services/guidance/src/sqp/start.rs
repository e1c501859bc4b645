//! Where a solve starts: a cold start (a braking roll-out inside the rotor sets), the previous
//! plan shifted by a sample, or rebased on a new state.

use super::problem::*;
use crate::model::{Command, State};
use vehicle::tilt_quad::rotor::{Thrusts12, rotor_of};

impl Nlp {
    /// A cold start from x_0: a feasible rollout that brakes to a hold of the current
    /// position and heading, level: at each stage the thrusts that command gives by (26)
    /// (the allocation nearest z_ref), or where those leave the rotor sets (a start in
    /// motion, far from the hold), the farthest point from z_ref toward them that stays
    /// inside (the sets are convex and hold z_ref); states simulated forward; the terminal
    /// slacks take what the wayset misses. Every stage meets (25) and (27) exactly.
    pub fn cold_start(&self, x0: &State) -> Iterate {
        let l = self.layout;
        let mut w = vec![0.0; l.len()];
        let hold = Command::from_column_slice(&[x0[0], x0[1], x0[2], 0.0, 0.0, x0[5]]);
        let mut x = *x0;
        for j in 0..l.n {
            let z = self.toward_inside(&x, &hold);
            w[l.z(j)..l.z(j) + 12].copy_from_slice(z.as_slice());
            x = self.model.thrust_step(&x, &z);
            w[l.x(j + 1)..l.x(j + 1) + 12].copy_from_slice(x.as_slice());
        }
        let mut it = Iterate { x0: *x0, w };
        self.fit_slacks(&mut it);
        it
    }

    /// The allocation nearest z_ref of command `y` at state `x` when it lies inside the
    /// rotor sets; otherwise the point z_ref + s (z - z_ref) with the largest s in [0, 1]
    /// inside them (bisection, to 2^-30).
    pub(super) fn toward_inside(&self, x: &State, y: &Command) -> Thrusts12 {
        let u = self.model.control(x, y);
        let z = self.z_ref + self.gamma_pinv * (u - self.model.gamma * self.z_ref);
        let inside = |z: &Thrusts12| (0..4).all(|r| self.set.violation(&rotor_of(z, r)) == 0.0);
        if inside(&z) || !z.iter().all(|v| v.is_finite()) {
            return if inside(&z) { z } else { self.z_ref };
        }
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..30 {
            let mid = 0.5 * (lo + hi);
            if inside(&(self.z_ref + (z - self.z_ref) * mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        self.z_ref + (z - self.z_ref) * lo
    }

    /// The thrusts nearest the effort reference that meet (26) for command `y` at state `x`,
    /// z = z_cost + Gamma^+ (h(x, y) - Gamma z_cost) (the minimiser of their cost term), when
    /// they lie inside the rotor sets (z carries no slack).
    pub(super) fn allocation_nearest_ref(&self, x: &State, y: &Command) -> Option<Thrusts12> {
        let u = self.model.control(x, y);
        let z = self.z_cost + self.gamma_pinv * (u - self.model.gamma * self.z_cost);
        (0..4)
            .all(|r| self.set.violation(&rotor_of(&z, r)) == 0.0)
            .then_some(z)
    }

    /// The previous solution shifted by one sample, from the new x_0: stage j takes stage
    /// j + 1; the last stage repeats its command y_bar, its state simulated forward.
    pub fn shifted(&self, prev: &Iterate, x0: &State) -> Iterate {
        let l = self.layout;
        let last = l.n - 1;
        let y = self.command(prev, last);
        let mut w = prev.w.clone();
        w.copy_within(STAGE..STAGE * l.n, 0);
        let mut it = Iterate { x0: *x0, w };
        let x_last = self.state(&it, last);
        // The last stage's thrusts give that command at its new state by (26), or else it
        // keeps its thrusts.
        if let Some(z) = self.allocation_nearest_ref(&x_last, &y) {
            it.w[l.z(last)..l.z(last) + 12].copy_from_slice(z.as_slice());
        }
        let x_next = self.model.thrust_step(&x_last, &self.thrusts(&it.w, last));
        it.w[l.x(l.n)..l.x(l.n) + 12].copy_from_slice(x_next.as_slice());
        self.fit_slacks(&mut it);
        it
    }

    /// A plan of the same instant from a new x_0 (a plan solved before the start from the
    /// scenario's initial state, used at the first sample): the thrusts kept, the states
    /// rolled out from the new x_0, so (25) holds and the rotor sets are untouched.
    pub fn rebased(&self, prev: &Iterate, x0: &State) -> Iterate {
        self.rolled_out(&Iterate {
            x0: *x0,
            w: prev.w.clone(),
        })
    }

    /// The states rolled out from x_0 under the thrusts of `it`: (25) met exactly, the
    /// rotor sets untouched. Used as the second-order correction of a full step, whose move
    /// is of the order of the linearisation error, so a step near a solution keeps its fast
    /// convergence.
    pub(super) fn rolled_out(&self, it: &Iterate) -> Iterate {
        let l = self.layout;
        let mut it = it.clone();
        let mut x = it.x0;
        for j in 0..l.n {
            x = self.model.thrust_step(&x, &self.thrusts(&it.w, j));
            it.w[l.x(j + 1)..l.x(j + 1) + 12].copy_from_slice(x.as_slice());
        }
        self.fit_slacks(&mut it);
        it
    }

    /// Sets the terminal slacks to the smallest values that make the iterate feasible for the
    /// slackened wayset.
    pub(super) fn fit_slacks(&self, it: &mut Iterate) {
        let l = self.layout;
        let xn = self.state(it, l.n);
        for i in 0..12 {
            it.w[l.st() + i] = ((xn[i] - self.center[i]).abs() - self.half_width[i]).max(0.0);
        }
    }
}

//! Digests of message sequences: equal digests mean identical sequences, bit for bit.

use ipc_types::Truth;

/// FNV-1a, 64 bit: a stable digest with no dependency (not for security).
#[derive(Debug, Clone, Copy)]
pub struct Fnv(u64);

impl Default for Fnv {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv {
    /// Feeds bytes.
    pub fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= u64::from(x);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    /// Feeds floats by their bits.
    pub fn floats(&mut self, v: &[f64]) {
        for x in v {
            self.bytes(&x.to_bits().to_le_bytes());
        }
    }

    /// The digest.
    pub fn finish(&self) -> u64 {
        self.0
    }
}

/// Feeds one `plant/truth` message into a digest: its sequence number, simulated time and
/// every state and actuator value, but not the wall-clock stamp (which differs run to run).
pub fn feed_truth(d: &mut Fnv, t: &Truth) {
    d.bytes(&t.header.seq.to_le_bytes());
    d.bytes(&t.header.sim_time_ns.to_le_bytes());
    for v in [
        &t.pos_g_m[..],
        &t.euler_rad,
        &t.vel_g_mps,
        &t.omega_b_radps,
        &t.quat_gb,
        &t.spin_radps,
        &t.tilt_eps_rad,
        &t.tilt_eta_rad,
    ] {
        d.floats(v);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv_matches_the_reference_vectors() {
        for (input, want) in [
            (&b""[..], 0xcbf29ce484222325u64),
            (b"a", 0xaf63dc4c8601ec8c),
            (b"foobar", 0x85944171f73967e8),
        ] {
            let mut h = Fnv::default();
            h.bytes(input);
            assert_eq!(h.finish(), want);
        }
    }
}

//! Wire types, topic names and quality of service of the flight stack.
//!
//! This crate is the contract between the processes: every payload is a fixed-size
//! `#[repr(C)]` struct with an explicit, versioned iceoryx2 type name, pinned in size
//! by a compile-time assertion. It holds no logic.
//!
//! # Conventions (fixed once, for every process)
//!
//! - Ground frame `g`: z up, gravity `-g e3` (seed 000 eq. 16). Body frame `b`: at the
//!   centre of mass, x forward, y left, z up.
//! - Attitude: Euler angles 1-2-3 `(phi, theta, psi)` of seed 000, with the
//!   ground-to-body attitude matrix `D^{b/g} = R3(psi) R2(theta) R1(phi)` (elementary
//!   *attitude* rotations, `v_b = D^{b/g} v_g`). Quaternions are Hamilton, `[w, x, y, z]`,
//!   and rotate body vectors into the ground frame: `v_g = q (x) v_b (x) q*`, so their
//!   rotation matrix is `(D^{b/g})^T`.
//! - Rotors of the x-shaped vehicle are numbered counter-clockwise seen from above,
//!   rotor 1 at +45 deg (front left), rotor 2 at +135 deg, 3 at -135 deg, 4 at -45 deg;
//!   rotor `i` spins with sign `(-1)^(i+1)` (seed 000 eq. 2). Arrays over rotors are
//!   indexed `i - 1`.
//! - Units are SI and appear in field names: `_m`, `_mps`, `_rad`, `_radps`, `_n`, `_nm`.
//! - Times: simulated time in integer nanoseconds (`_ns`), so 1 kHz ticks never drift.
//!
//! # Where things are
//!
//! Every name is at the crate's root; each file holds one topic's types or one idea:
//! `header.rs` ([`Header`]), `plant.rs` ([`Truth`], [`Imu`], [`Mocap`], [`Range`], [`Esc`],
//! [`Battery`], [`Hops`]), `estimate.rs` ([`EstimatedState`]), `commander.rs` ([`Setpoint`],
//! [`Reference`], [`Check`], [`Request`], [`Decision`], [`Target`], [`Param`]), `control.rs` ([`Wrench`]), `actuators.rs` ([`Actuators`]),
//! `plan.rs` ([`Plan`]), `health.rs` ([`Health`]), `run_control.rs` ([`RunControl`]),
//! `event.rs` ([`Event`]), `mavlink.rs` ([`MavlinkFrame`]), `topic.rs` ([`Topic`], [`ServiceId`], [`Payload`], the table of
//! [`visit_topics`]), `run_id.rs` (run ids and config prefixes), [`corrupt`] (the bytes a
//! corruption fault writes), `byte_array.rs` (the serde of long byte arrays).

// The wire types' bytes are their little-endian CDR (`Payload::wire_bytes`).
#[cfg(not(target_endian = "little"))]
compile_error!(
    "the wire types' bytes are their little-endian CDR: a big-endian target needs a byte swap in the recorder"
);

/// Nanoseconds of simulated time per plant tick (1 kHz).
pub const TICK_NS: u64 = 1_000_000;

/// The commander's connection check, `commander/check`: one every 5 data sets of its 10 ms
/// telemetry (seed 003: the GUI checks the link every 5 data sets), 50 ms of simulated time.
pub const CHECK_PERIOD_NS: u64 = 50_000_000;

mod actuators;
mod byte_array;
mod commander;
mod control;
pub mod corrupt;
mod estimate;
mod event;
mod header;
mod health;
mod mavlink;
mod plan;
mod plant;
mod run_control;
mod run_id;
mod topic;

pub use actuators::*;
pub use commander::*;
pub use control::*;
pub use estimate::*;
pub use event::*;
pub use header::*;
pub use health::*;
pub use mavlink::*;
pub use plan::*;
pub use plant::*;
pub use run_control::*;
pub use run_id::*;
pub use topic::*;

/// Access to the common header of a message, for the transport layer.
pub trait Stamped {
    /// The header.
    fn header(&self) -> &Header;
    /// The header, to stamp.
    fn header_mut(&mut self) -> &mut Header;
}

macro_rules! stamped {
    ($($t:ty),*) => {$(
        impl Stamped for $t {
            fn header(&self) -> &Header { &self.header }
            fn header_mut(&mut self) -> &mut Header { &mut self.header }
        }
    )*};
}
stamped!(
    Truth,
    Imu,
    Mocap,
    Range,
    Hops,
    EstimatedState,
    Setpoint,
    Wrench,
    Actuators,
    Health,
    RunControl,
    Plan,
    Event,
    Esc,
    Battery,
    Reference,
    Check,
    Request,
    Decision,
    Target,
    Param,
    MavlinkFrame,
    LoadCell
);

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::ZeroCopySend;

    #[test]
    fn service_names_are_namespaced() {
        assert_eq!(
            Topic::PlantTruth.service_name("r1"),
            "flightstack/r1/plant/truth"
        );
        assert_eq!(
            Topic::Health(ServiceId::Mixer).service_name("a-b"),
            "flightstack/a-b/health/mixer"
        );
        assert_ne!(
            Topic::PlantTruth.service_name("r1"),
            Topic::PlantTruth.service_name("r2")
        );
    }

    #[test]
    fn run_ids_are_checked() {
        assert!(validate_run_id("paper-b-0001").is_ok());
        assert!(validate_run_id("").is_err());
        assert!(validate_run_id("A").is_err());
        assert!(validate_run_id("a/b").is_err());
        assert_eq!(config_prefix("a-b"), "fs_a-b_");
        assert!(
            !config_prefix("a-b").starts_with(&config_prefix("a"))
                && !config_prefix("a").starts_with(&config_prefix("a-b"))
        );
        assert_eq!(
            run_id_of_file("fs_paper-b-12_3fa9.service"),
            Some("paper-b-12")
        );
        assert_eq!(run_id_of_file("iox2_3fa9.service"), None);
    }

    #[test]
    fn type_names_are_explicit_and_versioned() {
        // SAFETY: type_name only returns a static string.
        let names = unsafe {
            [
                <Truth as ZeroCopySend>::type_name(),
                <Imu as ZeroCopySend>::type_name(),
                <Mocap as ZeroCopySend>::type_name(),
                <Range as ZeroCopySend>::type_name(),
                <Hops as ZeroCopySend>::type_name(),
                <EstimatedState as ZeroCopySend>::type_name(),
                <Setpoint as ZeroCopySend>::type_name(),
                <Wrench as ZeroCopySend>::type_name(),
                <Actuators as ZeroCopySend>::type_name(),
                <Health as ZeroCopySend>::type_name(),
                <RunControl as ZeroCopySend>::type_name(),
                <Plan as ZeroCopySend>::type_name(),
                <Event as ZeroCopySend>::type_name(),
                <Esc as ZeroCopySend>::type_name(),
                <Battery as ZeroCopySend>::type_name(),
                <Reference as ZeroCopySend>::type_name(),
                <Check as ZeroCopySend>::type_name(),
                <Request as ZeroCopySend>::type_name(),
                <Decision as ZeroCopySend>::type_name(),
                <Target as ZeroCopySend>::type_name(),
                <Param as ZeroCopySend>::type_name(),
                <LoadCell as ZeroCopySend>::type_name(),
            ]
        };
        for n in names {
            let version = n.rsplit_once(".v").map(|(_, v)| v);
            assert!(
                n.starts_with("fs.")
                    && version
                        .is_some_and(|v| !v.is_empty() && v.bytes().all(|b| b.is_ascii_digit())),
                "{n}"
            );
        }
    }

    /// The table names every topic once (the health topics of every service), each with a
    /// versioned payload type, and every path reads back as its topic.
    #[test]
    fn the_topic_table_covers_every_topic_once() {
        struct All(Vec<(Topic, &'static str)>);
        impl TopicVisitor for All {
            type Error = ();
            fn visit<T: Payload>(&mut self, topic: Topic) -> Result<(), ()> {
                self.0.push((topic, T::wire_name()));
                Ok(())
            }
        }
        let mut all = All(Vec::new());
        visit_topics(&mut all).expect("visit");
        let expected: Vec<Topic> = Topic::ALL
            .into_iter()
            .chain(ServiceId::ALL.map(Topic::Health))
            .collect();
        assert_eq!(all.0.len(), expected.len());
        for t in expected {
            assert_eq!(all.0.iter().filter(|(u, _)| *u == t).count(), 1, "{t:?}");
            assert_eq!(Topic::from_path(&t.path()), Some(t));
            assert!(t.payload_name().starts_with("fs."), "{t:?}");
        }
        assert_eq!(all.0[0].0, Topic::PlantTruth);
        assert_eq!(Topic::PlantTruth.payload_name(), Truth::wire_name());
        assert_eq!(
            Topic::Health(ServiceId::Mixer).payload_name(),
            Health::wire_name()
        );
        assert_eq!(Topic::from_path("plant/lidar"), None);
    }

    #[test]
    fn service_names_round_trip() {
        for s in ServiceId::ALL {
            assert_eq!(ServiceId::from_name(s.name()), Some(s));
            let b = s.name_bytes();
            let end = b.iter().position(|&c| c == 0).unwrap_or(16);
            assert_eq!(&b[..end], s.name().as_bytes());
        }
    }

    #[test]
    fn truth_x_is_the_layout_of_eq_14() {
        let t = Truth {
            pos_g_m: [1.0, 2.0, 3.0],
            euler_rad: [4.0, 5.0, 6.0],
            vel_g_mps: [7.0, 8.0, 9.0],
            omega_b_radps: [10.0, 11.0, 12.0],
            ..Truth::default()
        };
        assert_eq!(t.x(), std::array::from_fn(|k| (k + 1) as f64));
    }

    /// Every wire type's bytes in memory are, after the encapsulation header, what an
    /// independent CDR implementation (the `cdr` crate, from the serde shape) writes for it,
    /// and what it reads back from them: recording a message is a header and a copy.
    #[test]
    fn every_wire_type_is_its_little_endian_cdr() {
        struct Check(u64, usize);
        impl TopicVisitor for Check {
            type Error = String;
            fn visit<T: Payload>(&mut self, topic: Topic) -> Result<(), String> {
                let mut v = T::zeroed();
                // Every byte set, from a generator: distinct values in every field.
                for b in bytemuck::bytes_of_mut(&mut v) {
                    self.0 = self
                        .0
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    *b = (self.0 >> 56) as u8;
                }
                let cdr = cdr::serialize::<_, _, cdr::CdrLe>(&v, cdr::Infinite)
                    .map_err(|e| format!("{topic:?}: {e}"))?;
                let mut want = CDR_LE_HEADER.to_vec();
                want.extend_from_slice(v.wire_bytes());
                if cdr != want {
                    let at = cdr.iter().zip(&want).position(|(a, b)| a != b);
                    return Err(format!(
                        "{topic:?} ({}): CDR of {} bytes differs from the header and payload of {} at byte {at:?}",
                        T::wire_name(),
                        cdr.len(),
                        want.len()
                    ));
                }
                let back: T = cdr::deserialize(&cdr).map_err(|e| format!("{topic:?}: {e}"))?;
                if back.wire_bytes() != v.wire_bytes() {
                    return Err(format!("{topic:?}: CDR read back differs"));
                }
                assert_eq!(
                    T::from_wire_bytes(&want[4..]).map(|t| t.wire_bytes().to_vec()),
                    Some(v.wire_bytes().to_vec())
                );
                assert!(T::from_wire_bytes(&want[3..]).is_none());
                self.1 += 1;
                Ok(())
            }
        }
        let mut c = Check(1, 0);
        visit_topics(&mut c).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(c.1, Topic::ALL.len() + ServiceId::ALL.len());
    }

    /// A recording's JSON keeps an event's text readable.
    #[test]
    fn event_text_is_a_string_in_json_and_bytes_in_cdr() {
        let mut e = Event::default();
        e.set_detail("rotor 2 failed");
        let j = serde_json::to_value(e).expect("json");
        assert_eq!(j["detail"], "rotor 2 failed");
        let back: Event = serde_json::from_value(j).expect("back");
        assert_eq!(back, e);
    }

    #[test]
    fn saturation_bits_are_distinct() {
        let mut all = 0u32;
        for r in 1..=4 {
            for k in 0..3 {
                let b = saturation::rotor_bit(r, k);
                assert_eq!(all & b, 0);
                all |= b;
            }
        }
        assert_eq!(all & saturation::WRENCH_NOT_ACHIEVED, 0);
    }
}

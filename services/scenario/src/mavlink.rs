//! `[mavlink]`: the run's MAVLink endpoint (the `mavlink` service): where it listens and
//! sends, who it is, where the ground frame lies on the Earth, and how often it streams
//! each telemetry message.

use crate::ScenarioError;
use crate::check::Checker;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::net::SocketAddr;

/// The telemetry the endpoint streams, by MAVLink name, with its default rate (Hz) and its
/// message id; a ground station changes a rate with `SET_MESSAGE_INTERVAL`, the scenario
/// with `[mavlink.rates-hz]`. The rates are those a ground station expects of an autopilot
/// on a UDP link (PX4's `normal` mode streams attitude and position at 10-50 Hz, status at
/// 1 Hz, the home position at 0.5 Hz).
pub const STREAMS: [(&str, u32, f64); 10] = [
    ("HEARTBEAT", 0, 1.0),
    ("SYS_STATUS", 1, 1.0),
    ("BATTERY_STATUS", 147, 1.0),
    ("ATTITUDE", 30, 20.0),
    ("ATTITUDE_QUATERNION", 31, 20.0),
    ("LOCAL_POSITION_NED", 32, 20.0),
    ("GLOBAL_POSITION_INT", 33, 20.0),
    ("HOME_POSITION", 242, 0.5),
    ("EXTENDED_SYS_STATE", 245, 2.0),
    ("MISSION_CURRENT", 42, 1.0),
];

/// `[mavlink]` as written.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawMavlink {
    /// The UDP address the endpoint receives on (and sends from). Default
    /// `127.0.0.1:14580`, PX4's offboard port; port 0 takes any free one.
    pub bind: Option<String>,
    /// The ground stations' UDP addresses telemetry goes to before they speak. Default
    /// `["127.0.0.1:14550"]` (QGroundControl's port); a peer that sends to `bind` is
    /// answered at its own address as well.
    pub gcs: Option<Vec<String>>,
    /// The vehicle's MAVLink system id, 1 to 255. Default 1.
    pub system_id: Option<u32>,
    /// Its component id, 1 to 255. Default 1 (the autopilot).
    pub component_id: Option<u32>,
    /// Where the ground frame's origin lies: `[latitude deg, longitude deg, altitude m
    /// above mean sea level]`. Default PX4's simulated home, `[47.397742, 8.545594, 488.0]`.
    pub origin: Option<[f64; 3]>,
    /// Telemetry rates (Hz) by message name (`ATTITUDE = 50.0`); 0 stops a stream.
    #[serde(default)]
    pub rates_hz: BTreeMap<String, f64>,
    /// MAVLink 2 signing: a file holding the 32-byte secret key as 64 hexadecimal digits
    /// (relative to the scenario file). With it every frame sent is signed and a frame not
    /// signed with the key is refused.
    pub signing_key_file: Option<String>,
}

/// `[mavlink]` checked.
#[derive(Debug, Clone, PartialEq)]
pub struct MavlinkConfig {
    /// Where the endpoint receives.
    pub bind: SocketAddr,
    /// Where telemetry goes before a ground station speaks.
    pub gcs: Vec<SocketAddr>,
    /// System id.
    pub system_id: u8,
    /// Component id.
    pub component_id: u8,
    /// Latitude (deg), longitude (deg), altitude above mean sea level (m) of the ground
    /// frame's origin.
    pub origin: [f64; 3],
    /// The rate of each stream of [`STREAMS`] (Hz), in its order.
    pub rates_hz: [f64; STREAMS.len()],
    /// The signing key, when the link signs.
    pub signing_key: Option<[u8; 32]>,
}

impl Default for MavlinkConfig {
    fn default() -> Self {
        Self {
            bind: SocketAddr::from(([127, 0, 0, 1], 14580)),
            gcs: vec![SocketAddr::from(([127, 0, 0, 1], 14550))],
            system_id: 1,
            component_id: 1,
            origin: [47.397742, 8.545594, 488.0],
            rates_hz: STREAMS.map(|s| s.2),
            signing_key: None,
        }
    }
}

/// The fastest stream rate (Hz): one message a simulated millisecond.
pub const MAX_RATE_HZ: f64 = 1000.0;

/// An address of `key`: `host:port` with a numeric IPv4 or IPv6 host.
fn address(c: &Checker, key: &str, text: &str) -> Result<SocketAddr, ScenarioError> {
    text.parse().map_err(|_| {
        c.fail(
            key,
            format!("'{text}' is no UDP address (\"127.0.0.1:14550\", \"[::1]:14550\")"),
        )
    })
}

/// The secret key in the file at `path`: 64 hexadecimal digits (surrounding whitespace
/// ignored).
fn signing_key(c: &Checker, path: &str) -> Result<[u8; 32], ScenarioError> {
    let key = "mavlink.signing-key-file";
    let text = std::fs::read_to_string(path)
        .map_err(|e| c.fail(key, format!("'{path}' cannot be read: {e}")))?;
    let hex = text.trim();
    let bad = || {
        c.fail(
            key,
            format!("'{path}' holds no key: 64 hexadecimal digits (32 bytes) are one"),
        )
    };
    if hex.len() != 64 || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(bad());
    }
    let mut k = [0u8; 32];
    for (i, b) in k.iter_mut().enumerate() {
        *b = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).map_err(|_| bad())?;
    }
    Ok(k)
}

/// Checks `[mavlink]`.
pub(crate) fn validate(c: &Checker, r: RawMavlink) -> Result<MavlinkConfig, ScenarioError> {
    let mut m = MavlinkConfig::default();
    if let Some(b) = &r.bind {
        m.bind = address(c, "mavlink.bind", b)?;
    }
    if let Some(g) = &r.gcs {
        m.gcs = g
            .iter()
            .enumerate()
            .map(|(i, a)| address(c, &format!("mavlink.gcs[{i}]"), a))
            .collect::<Result<_, _>>()?;
        if let Some(i) = m.gcs.iter().position(|a| a.port() == 0) {
            return Err(c.fail(
                &format!("mavlink.gcs[{i}]"),
                "port 0 is no address to send to",
            ));
        }
    }
    if let Some(id) = r.system_id {
        c.count("mavlink.system-id", id, 1, 255)?;
        m.system_id = id as u8;
    }
    if let Some(id) = r.component_id {
        c.count("mavlink.component-id", id, 1, 255)?;
        m.component_id = id as u8;
    }
    if let Some(o) = r.origin {
        c.within("mavlink.origin[0]", &o[..1], -90.0, 90.0)?;
        c.within("mavlink.origin[1]", &o[1..2], -180.0, 180.0)?;
        c.within("mavlink.origin[2]", &o[2..], -500.0, 9000.0)?;
        m.origin = o;
    }
    if let Some(path) = &r.signing_key_file {
        m.signing_key = Some(signing_key(c, path)?);
    }
    for (name, hz) in &r.rates_hz {
        let key = format!("mavlink.rates-hz.{name}");
        let Some(i) = STREAMS.iter().position(|s| s.0 == name) else {
            return Err(c.fail(
                &key,
                format!(
                    "'{name}' is no stream of the endpoint (one of: {})",
                    STREAMS.map(|s| s.0).join(", ")
                ),
            ));
        };
        c.non_negative(&key, *hz, MAX_RATE_HZ)?;
        m.rates_hz[i] = *hz;
    }
    Ok(m)
}

impl MavlinkConfig {
    /// Every address the endpoint may use is on this host.
    pub fn is_loopback(&self) -> bool {
        self.bind.ip().is_loopback() && self.gcs.iter().all(|a| a.ip().is_loopback())
    }
}

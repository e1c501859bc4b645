//! A datagram split into MAVLink frames, each with its verdict: parsed, or why not. The
//! splitting is written here (the crate's readers resynchronise silently) so that every
//! byte received is accounted for under one outcome of [`ipc_types::frame_outcome`].

use ipc_types::frame_outcome as outcome;
use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message};

/// MAVLink 2's start marker.
pub const STX_V2: u8 = 0xFD;
/// MAVLink 1's.
pub const STX_V1: u8 = 0xFE;
/// The incompatibility flag of a signed frame.
const SIGNED: u8 = 0x01;
/// The signature's length.
const SIGNATURE_LEN: usize = 13;

/// One span of a datagram.
#[derive(Debug)]
pub struct Span<'a> {
    /// Its bytes.
    pub bytes: &'a [u8],
    /// The message id, when the header was whole.
    pub msg_id: u32,
    /// What it is: [`outcome::ACCEPTED`] for a parsed message (its handler may still refuse
    /// or ignore it), or why it is not one.
    pub outcome: u32,
    /// The message and its sender, when parsed.
    pub message: Option<(MavHeader, MavMessage)>,
    /// Signed (MAVLink 2 incompatibility flag 0x01).
    pub signed: bool,
}

/// Splits `d` into spans: frames, and the bytes between them that start none.
pub fn split(d: &[u8]) -> Vec<Span<'_>> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < d.len() {
        if d[i] != STX_V2 && d[i] != STX_V1 {
            let j = d[i..]
                .iter()
                .position(|&b| b == STX_V2 || b == STX_V1)
                .map_or(d.len(), |k| i + k);
            out.push(span(&d[i..j], 0, outcome::NOT_A_FRAME));
            i = j;
            continue;
        }
        let (s, n) = frame(&d[i..]);
        out.push(s);
        i += n;
    }
    out
}

fn span(bytes: &[u8], msg_id: u32, outcome: u32) -> Span<'_> {
    Span {
        bytes,
        msg_id,
        outcome,
        message: None,
        signed: false,
    }
}

/// The frame at the start of `d` (which starts with a marker), and its length.
fn frame(d: &[u8]) -> (Span<'_>, usize) {
    let v2 = d[0] == STX_V2;
    let header_len = if v2 { 10 } else { 6 };
    if d.len() < header_len {
        return (span(d, 0, outcome::TRUNCATED), d.len());
    }
    let payload_len = d[1] as usize;
    let (flags, msg_id, seq, sys, comp) = match v2 {
        true => (
            d[2],
            u32::from_le_bytes([d[7], d[8], d[9], 0]),
            d[4],
            d[5],
            d[6],
        ),
        false => (0, d[5] as u32, d[2], d[3], d[4]),
    };
    let signed = v2 && flags & SIGNED != 0;
    let total = header_len + payload_len + 2 + if signed { SIGNATURE_LEN } else { 0 };
    if d.len() < total {
        return (span(d, msg_id, outcome::TRUNCATED), d.len());
    }
    let bytes = &d[..total];
    let mut s = span(bytes, msg_id, outcome::ACCEPTED);
    s.signed = signed;
    if flags & !SIGNED != 0 {
        s.outcome = outcome::UNSUPPORTED_FLAGS;
        return (s, total);
    }
    if MavMessage::default_message_from_id(msg_id).is_none() {
        s.outcome = outcome::UNKNOWN_ID;
        return (s, total);
    }
    let crc_at = header_len + payload_len;
    let crc = u16::from_le_bytes([bytes[crc_at], bytes[crc_at + 1]]);
    if mavlink::calculate_crc(&bytes[1..crc_at], MavMessage::extra_crc(msg_id)) != crc {
        s.outcome = outcome::BAD_CRC;
        return (s, total);
    }
    let version = if v2 {
        MavlinkVersion::V2
    } else {
        MavlinkVersion::V1
    };
    match MavMessage::parse(version, msg_id, &bytes[header_len..crc_at]) {
        Ok(m) => {
            let h = MavHeader {
                system_id: sys.into(),
                component_id: comp,
                sequence: seq,
            };
            s.message = Some((h, m));
        }
        Err(_) => s.outcome = outcome::BAD_PAYLOAD,
    }
    (s, total)
}

/// The bytes of a MAVLink 2 frame of `m` from `header`.
pub fn encode(header: MavHeader, m: &MavMessage) -> Vec<u8> {
    encode_with(header, m, &[], None)
}

/// The bytes of a MAVLink 2 frame of `m` from `header`, the payload's first bytes replaced
/// by `patch` (a value the dialect cannot hold, its checksum computed again), signed when
/// `signing` is given.
pub fn encode_with(
    header: MavHeader,
    m: &MavMessage,
    patch: &[u8],
    signing: Option<&Signing>,
) -> Vec<u8> {
    let mut raw = mavlink::MAVLinkV2MessageRaw::new();
    match signing {
        Some(_) => raw.serialize_message_for_signing(header, m),
        None => raw.serialize_message(header, m),
    }
    if !patch.is_empty() {
        let b = raw.as_mut_slice();
        let end = 10 + b[1] as usize;
        b[10..10 + patch.len()].copy_from_slice(patch);
        let crc = mavlink::calculate_crc(&b[1..end], MavMessage::extra_crc(m.message_id()));
        b[end..end + 2].copy_from_slice(&crc.to_le_bytes());
    }
    if let Some(s) = signing {
        s.0.sign_message(&mut raw);
    }
    raw.raw_bytes().to_vec()
}

/// MAVLink 2 message signing of a link (<https://mavlink.io/en/guide/message_signing.html>):
/// frames out signed with the secret key, frames in checked against it, each stream's
/// timestamps only forward (a replayed frame fails).
pub struct Signing(mavlink::SigningData);

impl Signing {
    /// Signing with `key`: every frame sent signed (link id 0), no unsigned frame taken.
    pub fn new(key: [u8; 32]) -> Self {
        Self(mavlink::SigningData::from_config(
            mavlink::SigningConfig::new(key, 0, true, false),
        ))
    }

    /// Whether `frame` (a whole MAVLink 2 frame) is signed with the key, newer than the
    /// newest of its stream.
    pub fn verify(&self, frame: &[u8]) -> bool {
        let mut raw = mavlink::MAVLinkV2MessageRaw::new();
        let buf = raw.as_mut_slice();
        if frame.first() != Some(&STX_V2) || frame.len() > buf.len() {
            return false;
        }
        buf[..frame.len()].copy_from_slice(frame);
        self.0.verify_signature(&raw)
    }
}

/// The command id of a COMMAND_LONG (76) or COMMAND_INT (75) payload that the dialect could
/// not decode (a command it does not know), so it can still be answered: MAVLink 2 cuts
/// trailing zero bytes, which read as zeros.
pub fn command_of_payload(msg_id: u32, frame: &[u8]) -> Option<u16> {
    if frame.first() != Some(&STX_V2) || frame.len() < 12 {
        return None;
    }
    // Both put their u16 command after 28 bytes of wider fields (MAVLink orders a
    // payload's fields by size).
    let at = match msg_id {
        75 | 76 => 28,
        _ => return None,
    };
    let payload = &frame[10..10 + frame[1] as usize];
    let b = |k: usize| payload.get(k).copied().unwrap_or(0);
    Some(u16::from_le_bytes([b(at), b(at + 1)]))
}

/// The item number and MAV_CMD of a MISSION_ITEM (39) or MISSION_ITEM_INT (73) whose
/// payload did not parse (a command the dialect does not know), read from its bytes.
pub fn mission_item_of_payload(msg_id: u32, frame: &[u8]) -> Option<(u16, u16)> {
    if frame.first() != Some(&STX_V2) || frame.len() < 12 || !matches!(msg_id, 39 | 73) {
        return None;
    }
    // Both put their u16 seq and command after 28 bytes of wider fields.
    let payload = &frame[10..(10 + frame[1] as usize).min(frame.len())];
    let b = |k: usize| payload.get(k).copied().unwrap_or(0);
    Some((
        u16::from_le_bytes([b(28), b(29)]),
        u16::from_le_bytes([b(30), b(31)]),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{ATTITUDE_DATA, HEARTBEAT_DATA};

    fn header() -> MavHeader {
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 7,
        }
    }

    fn attitude() -> Vec<u8> {
        encode(
            header(),
            &MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: 1234,
                roll: 0.1,
                pitch: -0.2,
                yaw: 1.5,
                ..Default::default()
            }),
        )
    }

    #[test]
    fn a_frame_the_crate_writes_parses_back() {
        let f = attitude();
        let s = split(&f);
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].outcome, outcome::ACCEPTED);
        assert_eq!(s[0].msg_id, 30);
        let (h, m) = s[0].message.as_ref().expect("parsed");
        assert_eq!((h.system_id, h.component_id, h.sequence), (255, 190, 7));
        match m {
            MavMessage::ATTITUDE(a) => assert_eq!((a.time_boot_ms, a.yaw), (1234, 1.5)),
            m => panic!("{m:?}"),
        }
    }

    #[test]
    fn every_byte_of_a_bad_datagram_lands_in_one_span() {
        let good = attitude();
        let mut bad_crc = good.clone();
        let last = bad_crc.len() - 1;
        bad_crc[last] ^= 0x55;
        let mut unknown = good.clone();
        unknown[7] = 0xEE;
        unknown[8] = 0xEE;
        let mut flags = good.clone();
        flags[2] = 0x80;
        let mut d = vec![1u8, 2, 3];
        for f in [&good, &bad_crc, &unknown, &flags] {
            d.extend_from_slice(f);
        }
        d.extend_from_slice(&good[..good.len() - 3]);
        let s = split(&d);
        let outcomes: Vec<u32> = s.iter().map(|s| s.outcome).collect();
        assert_eq!(
            outcomes,
            [
                outcome::NOT_A_FRAME,
                outcome::ACCEPTED,
                outcome::BAD_CRC,
                outcome::UNKNOWN_ID,
                outcome::UNSUPPORTED_FLAGS,
                outcome::TRUNCATED
            ]
        );
        assert_eq!(s.iter().map(|s| s.bytes.len()).sum::<usize>(), d.len());
    }

    #[test]
    fn a_mavlink_1_frame_and_a_short_header_are_told_apart() {
        let mut raw = mavlink::MAVLinkV1MessageRaw::new();
        raw.serialize_message(header(), &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()));
        let s = split(raw.raw_bytes());
        assert_eq!(s[0].outcome, outcome::ACCEPTED);
        assert!(matches!(s[0].message, Some((_, MavMessage::HEARTBEAT(_)))));
        let s = split(&[STX_V2, 9, 0]);
        assert_eq!((s.len(), s[0].outcome), (1, outcome::TRUNCATED));
    }

    #[test]
    fn an_unknown_command_is_still_read_from_its_payload() {
        let f = encode(
            header(),
            &MavMessage::COMMAND_LONG(mavlink::dialects::common::COMMAND_LONG_DATA {
                command: mavlink::dialects::common::MavCmd::MAV_CMD_REQUEST_MESSAGE,
                param1: 148.0,
                ..Default::default()
            }),
        );
        assert_eq!(command_of_payload(76, &f), Some(512));
    }

    /// A mission item's number and command read from its bytes, as the dialect wrote them
    /// (with its trailing zero bytes cut, as MAVLink 2 does).
    #[test]
    fn a_mission_item_s_number_and_command_are_read_from_its_payload() {
        use mavlink::dialects::common::{MISSION_ITEM_INT_DATA, MavCmd};
        let f = encode(
            header(),
            &MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
                seq: 513,
                command: MavCmd::MAV_CMD_DO_SET_CAM_TRIGG_DIST,
                ..Default::default()
            }),
        );
        assert_eq!(mission_item_of_payload(73, &f), Some((513, 206)));
        assert_eq!(mission_item_of_payload(76, &f), None);
    }
}

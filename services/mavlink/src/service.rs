//! The `mavlink` service: a UDP socket, the run's topics, the telemetry streams, the
//! answers to what ground stations send, and every frame recorded on `mavlink/frames`.
//!
//! Health: `steps` counts the frames received and accepted, `rejected_inputs` the spans
//! refused (every outcome but accepted, ignored and not-for-us: those are well-formed),
//! `extra` the frames sent.

use crate::command::{self, Ask};
use crate::frames::{self, Span};
use crate::mission::{self, Place, RawItem};
use crate::report::Report;
use crate::telemetry::{BatteryModel, Streams, Telemetry, VehicleView, status_texts};
use anyhow::{Context, Result};
use ipc_types::{
    Battery, Decision, EstimatedState, Event, MavlinkFrame, Request, ServiceId, Topic, Truth,
    command_source, event_kind, frame_direction, frame_outcome, refusal, request_kind,
    service_state,
};
use mavlink::MavHeader;
use mavlink::dialects::common::*;
use num_traits::FromPrimitive;
use runtime::{Bus, Pub, ServiceArgs, StopFlag, Sub, WaitMode};
use scenario::commander::ParamType;
use scenario::params::Params;
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// What the launcher tells the endpoint beyond the run's arguments.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Ground stations to send to, in place of the scenario's `gcs` (`launcher start
    /// --mavlink ADDR`).
    pub gcs: Vec<SocketAddr>,
    /// The report's file.
    pub report: Option<PathBuf>,
}

/// Peers answered at their own address, at most.
const MAX_PEERS: usize = 16;
/// How long the socket is waited on before the topics are read again.
const POLL_MS: i32 = 1;
/// How often the health is sent, in wall time (simulated time stands still before the
/// start and after the end).
const HEALTH_PERIOD: Duration = Duration::from_millis(100);
/// And in simulated time (the supervisor's heartbeat clock).
const HEALTH_PERIOD_NS: u64 = 100_000_000;

/// How long a command waits for the commander's decision (wall time) before its ACK says
/// FAILED.
const DECISION_WAIT: Duration = Duration::from_secs(2);
/// PX4's rule: offboard needs a setpoint this fresh, a manual mode sticks (simulated time,
/// ns).
const FRESH_NS: u64 = 500_000_000;

/// How a request sent to the commander is answered once decided.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Answer {
    /// A COMMAND_ACK of this command.
    Ack(u16),
    /// A PARAM_SET of this parameter to this value: PARAM_VALUE.
    Param(usize, f64),
    /// A MISSION_CLEAR_ALL: MISSION_ACK.
    Cleared,
    /// A MISSION_SET_CURRENT: MISSION_CURRENT (sent on the change), a STATUSTEXT if
    /// refused.
    SetCurrent,
    /// Item `i` of an uploaded mission handed to the commander (`None`: the clear before
    /// them): the next one sent, MISSION_ACK after the last.
    Commit(Option<usize>),
}

/// A request sent to the commander, waiting for its decision.
struct Pending {
    seq: u32,
    answer: Answer,
    from: (u8, u8),
    since: Instant,
    /// What an acceptance lets the endpoint stream to the commander.
    grant: Grant,
}

/// What a command's acceptance lets the endpoint stream to the commander.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Grant {
    /// Nothing.
    None,
    /// Offboard: each new position setpoint.
    Offboard,
    /// A manual mode (0 manual, 1 single-axis): each new MANUAL_CONTROL.
    Manual(f64),
}

/// A mission upload from a ground station (MAVLink's mission protocol): the items come one
/// at a time, each asked for by its number.
struct Upload {
    count: u16,
    /// The items so far, as received and as the commander's.
    items: Vec<(RawItem, [f64; 7])>,
    from: (u8, u8),
    /// When the newest item was asked for, and how often it has been.
    asked: Instant,
    tries: u32,
}

/// How long an upload waits for an item before asking again, and how often.
const ITEM_WAIT: Duration = Duration::from_millis(250);
const ITEM_TRIES: u32 = 5;

/// The endpoint's state.
struct Endpoint {
    socket: UdpSocket,
    telemetry: Telemetry,
    streams: Streams,
    view: VehicleView,
    /// Where telemetry goes: the configured ground stations, then the peers heard.
    dest: Vec<SocketAddr>,
    frames: Pub<MavlinkFrame>,
    sequence: u8,
    /// The newest simulated time seen (ns).
    clock_ns: u64,
    report: Report,
    /// STATUSTEXT ids of chunked texts.
    text_id: u16,
    /// The answers to the frame being handled, sent once it is recorded (so the recording
    /// has each request before its answers).
    answers: Option<Vec<(Vec<u8>, u32, &'static str)>>,
    requests: Pub<Request>,
    request_seq: u32,
    pending: Vec<Pending>,
    /// The newest offboard position setpoint (ENU position, heading) and when it came
    /// (simulated ns).
    setpoint: Option<([f64; 4], u64)>,
    /// In offboard: each new setpoint goes to the commander.
    offboard: bool,
    /// The newest MANUAL_CONTROL sticks (pitch, roll, thrust, yaw) and when they came
    /// (simulated time, ns).
    sticks: Option<([f64; 4], u64)>,
    /// In a manual mode (0 manual, 1 single-axis): each change of the sticks goes to the
    /// commander.
    manual: Option<f64>,
    /// The sticks last sent to the commander.
    sent_sticks: Option<[f64; 4]>,
    /// MAVLink 2 signing, when the scenario gives a key.
    signing: Option<frames::Signing>,
    /// The setpoint sent to the commander last.
    sent_setpoint: Option<[f64; 4]>,
    /// The commander's parameters as this endpoint last heard them set.
    params: Params,
    /// The uploaded mission as it came (what a download returns), once the commander took
    /// it.
    mission: Vec<RawItem>,
    /// An upload in progress.
    upload: Option<Upload>,
    /// An upload being handed to the commander, item by item.
    commit: Option<Vec<(RawItem, [f64; 7])>>,
    /// The commander's mission state last told (MISSION_CURRENT on a change, one
    /// MISSION_ITEM_REACHED for each item reached).
    told: (u32, u32, u32, bool),
}

/// Runs the endpoint of a run until SIGTERM (the launcher stops it after the flight).
pub fn serve(args: &ServiceArgs, o: &Options) -> Result<()> {
    let sc = args.load_scenario()?;
    let mut config = sc.mavlink.clone().unwrap_or_default();
    if !o.gcs.is_empty() {
        config.gcs = o.gcs.clone();
    }
    let signing = config.signing_key.map(frames::Signing::new);
    let stop = StopFlag::install()?;
    let bus = Bus::new(
        &args.run_id,
        ServiceId::Mavlink.name(),
        WaitMode::BlockTimed,
    )?;
    let mut health = bus.health(ServiceId::Mavlink)?;
    let socket = UdpSocket::bind(config.bind)
        .with_context(|| format!("mavlink: binding UDP {}", config.bind))?;
    socket.set_nonblocking(true)?;
    let bound = socket.local_addr()?;
    let estimate: Sub<EstimatedState> = bus.subscriber_unwoken(Topic::EstimatorState)?;
    let truth: Sub<Truth> = bus.subscriber_unwoken(Topic::PlantTruth)?;
    let battery: Option<Sub<Battery>> = match sc.model.has_topic(Topic::PlantBattery) {
        true => Some(bus.subscriber_unwoken(Topic::PlantBattery)?),
        false => None,
    };
    let events: Sub<Event> = bus.subscriber_unwoken(Topic::LauncherEvents)?;
    let frames =
        bus.publisher::<MavlinkFrame>(Topic::MavlinkFrames, runtime::delivery_for(sc.mode))?;
    // Best effort: a ground station beats before simulated time starts and after it ends,
    // when the commander does not drain its requests; a full queue drops one (its command
    // then answered FAILED) instead of stopping the endpoint.
    let requests =
        bus.publisher::<Request>(Topic::CommanderRequest, runtime::Delivery::BestEffort)?;
    let decisions: Sub<Decision> = bus.subscriber_unwoken(Topic::CommanderDecision)?;
    let battery_model = match &sc.model {
        scenario::VehicleConfig::QuadX(q) => q.params.battery.map(|b| BatteryModel {
            capacity_ah: b.capacity_ah,
        }),
        _ => None,
    };
    let mut ep = Endpoint {
        telemetry: Telemetry {
            uid: {
                let mut d = runtime::digest::Fnv::default();
                d.bytes(args.run_id.as_bytes());
                d.finish()
            },
            config: config.clone(),
        },
        streams: Streams::new(&config.rates_hz),
        view: VehicleView {
            battery_model,
            ..VehicleView::default()
        },
        dest: config.gcs.clone(),
        frames,
        sequence: 0,
        clock_ns: 0,
        report: Report {
            bind: bound.to_string(),
            gcs: config.gcs.iter().map(|a| a.to_string()).collect(),
            ..Report::default()
        },
        text_id: 0,
        answers: None,
        requests,
        request_seq: 0,
        pending: Vec::new(),
        setpoint: None,
        offboard: false,
        sticks: None,
        manual: None,
        sent_sticks: None,
        signing,
        sent_setpoint: None,
        params: Params::of(&sc),
        mission: Vec::new(),
        upload: None,
        commit: None,
        told: (0, 0, 0, false),
        socket,
    };
    if !config.is_loopback() {
        tracing::warn!(
            "mavlink: an address off this host: {} -> {:?}",
            bound,
            config.gcs
        );
    }
    tracing::info!(
        "mavlink: system {} component {}, listening on udp {bound}, telemetry to {:?}",
        config.system_id,
        config.component_id,
        config.gcs
    );
    health.set_state(service_state::READY)?;
    let t0 = Instant::now();
    let mut last_report = Instant::now();
    let mut last_sent_ns = 0u64;
    let mut running = false;
    let mut buf = vec![0u8; 65536];
    while !stop.is_set() {
        wait_readable(&ep.socket, POLL_MS);
        loop {
            match ep.socket.recv_from(&mut buf) {
                Ok((n, peer)) => ep.datagram(&buf[..n], peer)?,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                // ICMP errors of earlier sends (a ground station gone) surface here.
                Err(_) => break,
            }
        }
        while let Some(t) = truth.try_recv()? {
            ep.clock_ns = ep.clock_ns.max(t.header.sim_time_ns);
            ep.view.on_ground = t.ground_contact != 0;
            ep.view.armed = t.spin_radps.iter().any(|w| w.abs() > 1e-6);
        }
        if let Some(b) = &battery {
            while let Some(m) = b.try_recv()? {
                ep.view.battery = Some(m);
            }
        }
        while let Some(ev) = events.try_recv()? {
            ep.event(&ev)?;
        }
        while let Some(d) = decisions.try_recv()? {
            ep.decision(&d)?;
        }
        ep.expire()?;
        // The streams of simulated time are due at an estimate's instant and carry that
        // estimate: what is streamed is a function of the estimates, however late the
        // endpoint reads them.
        let wall_ns = t0.elapsed().as_nanos() as u64;
        let mut estimated = false;
        while let Some(e) = estimate.try_recv()? {
            ep.clock_ns = ep.clock_ns.max(e.header.sim_time_ns);
            ep.view.take_estimate(e);
            ep.stream(e.header.sim_time_ns, wall_ns)?;
            estimated = true;
        }
        if !estimated {
            ep.stream(ep.clock_ns, wall_ns)?;
        }
        let t = ep.clock_ns;
        if t >= last_sent_ns + HEALTH_PERIOD_NS || last_report.elapsed() >= HEALTH_PERIOD {
            last_sent_ns = t;
            ep.count_into(health.counters());
            health.counters().header.sim_time_ns = t;
            if !running && t > 0 {
                running = true;
                health.set_state_at(service_state::RUNNING, t)?;
            }
            health.send()?;
            last_report = Instant::now();
        }
    }
    ep.count_into(health.counters());
    health.finish()?;
    if let Some(path) = &o.report {
        std::fs::write(path, serde_json::to_string_pretty(&ep.report)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// The name of a PARAM_* message's `param_id`.
fn param_name(id: &mavlink::types::CharArray<16>) -> Option<&str> {
    Some(id.to_str().ok()?.trim_end_matches('\0'))
}

/// A PARAM_SET's value: an integer parameter's sent bytewise (PX4, MAVSDK) or as a number
/// (pymavlink scripts, ArduPilot's habit): a float that is not a small whole number is read
/// bytewise.
fn param_in(kind: ParamType, v: f32) -> f64 {
    match kind {
        ParamType::Real32 => v as f64,
        ParamType::Int32 if v.fract() == 0.0 && v.abs() < 1e6 && (v == 0.0 || v.abs() >= 1.0) => {
            v as f64
        }
        ParamType::Int32 => v.to_bits() as i32 as f64,
    }
}

/// A GOTO request's parameters of an ENU setpoint `[x, y, z, heading]`.
fn goto_params(p: [f64; 4]) -> [f64; 7] {
    [p[0], p[1], p[2], p[3], f64::NAN, f64::NAN, f64::NAN]
}

/// Whether a span of this outcome was refused: everything but a frame accepted, ignored (of
/// a message not handled) or addressed to another system, which are well-formed.
fn rejected(outcome: u32) -> bool {
    !matches!(
        outcome,
        frame_outcome::ACCEPTED | frame_outcome::IGNORED | frame_outcome::NOT_FOR_US
    )
}

/// Waits up to `ms` for the socket to have a datagram.
fn wait_readable(socket: &UdpSocket, ms: i32) {
    let mut p = libc::pollfd {
        fd: socket.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd for the duration of the call.
    unsafe {
        libc::poll(&mut p, 1, ms);
    }
}

/// A COMMAND_LONG or COMMAND_INT, in the long form (COMMAND_INT's x, y, z as params 5-7).
struct Command {
    command: u16,
    params: [f64; 7],
    target: (u8, u8),
}

impl Endpoint {
    /// Sends the streams due at `sim_ns` (HEARTBEAT at `wall_ns`).
    fn stream(&mut self, sim_ns: u64, wall_ns: u64) -> Result<()> {
        for id in self.streams.due(sim_ns, wall_ns) {
            if let Some(m) = self.telemetry.message(id, &self.view) {
                self.send(&m)?;
            }
        }
        Ok(())
    }

    /// The header of the next frame sent.
    fn header(&mut self) -> MavHeader {
        let h = MavHeader {
            system_id: self.telemetry.config.system_id.into(),
            component_id: self.telemetry.config.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        h
    }

    /// Sends `m` to every destination and records it.
    fn send(&mut self, m: &MavMessage) -> Result<()> {
        let h = self.header();
        let bytes = frames::encode_with(h, m, &[], self.signing.as_ref());
        self.send_bytes(
            &bytes,
            mavlink::Message::message_id(m),
            mavlink::Message::message_name(m),
        )
    }

    fn send_bytes(&mut self, bytes: &[u8], id: u32, name: &'static str) -> Result<()> {
        if let Some(a) = &mut self.answers {
            a.push((bytes.to_vec(), id, name));
            return Ok(());
        }
        for d in &self.dest {
            if self.socket.send_to(bytes, d).is_err() {
                self.report.send_errors += 1;
            }
        }
        self.report.frames_out += 1;
        *self
            .report
            .messages_out
            .entry(name.to_string())
            .or_default() += 1;
        self.record(frame_direction::OUT, frame_outcome::ACCEPTED, id, bytes)
    }

    fn record(&mut self, direction: u32, outcome: u32, id: u32, bytes: &[u8]) -> Result<()> {
        let f = MavlinkFrame::of(direction, outcome, id, bytes);
        let t = self.clock_ns;
        self.frames.publish(t, t, |m| *m = f)?;
        Ok(())
    }

    /// A datagram from `peer`: each of its spans handled, counted and recorded.
    fn datagram(&mut self, d: &[u8], peer: SocketAddr) -> Result<()> {
        self.report.datagrams_in += 1;
        self.report.bytes_in += d.len() as u64;
        if !self.dest.contains(&peer)
            && self.dest.len() < self.telemetry.config.gcs.len() + MAX_PEERS
        {
            self.dest.push(peer);
            self.report.peers.push(peer.to_string());
        }
        for span in frames::split(d) {
            self.answers = Some(Vec::new());
            // On a signing link only a frame signed with the key, and newer than its
            // stream's newest, is read.
            let verdict = match (&self.signing, span.outcome) {
                (Some(s), frame_outcome::ACCEPTED | frame_outcome::BAD_PAYLOAD) => {
                    match (span.signed, span.signed && s.verify(span.bytes)) {
                        (false, _) => Some(frame_outcome::UNSIGNED),
                        (true, false) => Some(frame_outcome::BAD_SIGNATURE),
                        (true, true) => None,
                    }
                }
                _ => None,
            };
            let handled = match verdict {
                Some(o) => Ok(o),
                None => self.handle(&span),
            };
            let answers = self.answers.take().unwrap_or_default();
            let outcome = handled?;
            self.view.refused += rejected(outcome) as u64;
            *self
                .report
                .frames_in
                .entry(frame_outcome::NAMES[outcome as usize].to_string())
                .or_default() += 1;
            self.record(frame_direction::IN, outcome, span.msg_id, span.bytes)?;
            for (bytes, id, name) in answers {
                self.send_bytes(&bytes, id, name)?;
            }
        }
        Ok(())
    }

    /// What a span does, and its outcome.
    fn handle(&mut self, span: &Span) -> Result<u32> {
        let Some((h, m)) = &span.message else {
            // A command the dialect does not know is still answered.
            if span.outcome == frame_outcome::BAD_PAYLOAD
                && let Some(cmd) = frames::command_of_payload(span.msg_id, span.bytes)
            {
                let to = (span.bytes[5], span.bytes[6]);
                self.ack(cmd, MavResult::MAV_RESULT_UNSUPPORTED, to)?;
                return Ok(frame_outcome::REFUSED);
            }
            // An upload's item of a command the dialect does not know: the upload refused.
            if span.outcome == frame_outcome::BAD_PAYLOAD
                && let Some((seq, cmd)) = frames::mission_item_of_payload(span.msg_id, span.bytes)
                && let Some(up) = &self.upload
                && up.from == (span.bytes[5], span.bytes[6])
            {
                let from = up.from;
                self.upload = None;
                let (result, why) = mission::not_flown(cmd);
                self.mission_ack(result, MavMissionType::MAV_MISSION_TYPE_MISSION, from)?;
                self.text(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("refused: mission item {seq}: {why}"),
                )?;
                return Ok(frame_outcome::REFUSED);
            }
            return Ok(span.outcome);
        };
        let from = (h.system_id as u8, h.component_id);
        if let Some(to) = mission_target(m)
            && !self.for_us(to)
        {
            return Ok(frame_outcome::NOT_FOR_US);
        }
        match m {
            MavMessage::HEARTBEAT(hb) => {
                if hb.mavtype == MavType::MAV_TYPE_GCS {
                    self.report.gcs_heartbeats += 1;
                    // The ground station is there: the commander's connection check.
                    self.ask(request_kind::LINK_ALIVE, [f64::NAN; 7])?;
                }
                Ok(frame_outcome::ACCEPTED)
            }
            MavMessage::PARAM_REQUEST_LIST(p) => {
                if !self.for_us((p.target_system, p.target_component)) {
                    return Ok(frame_outcome::NOT_FOR_US);
                }
                for i in 0..self.params.len() {
                    self.param_value(i)?;
                }
                Ok(frame_outcome::ACCEPTED)
            }
            MavMessage::PARAM_REQUEST_READ(p) => {
                if !self.for_us((p.target_system, p.target_component)) {
                    return Ok(frame_outcome::NOT_FOR_US);
                }
                let i = match p.param_index {
                    -1 => param_name(&p.param_id).and_then(|n| self.params.index(n)),
                    i => usize::try_from(i).ok().filter(|&i| i < self.params.len()),
                };
                match i {
                    Some(i) => {
                        self.param_value(i)?;
                        Ok(frame_outcome::ACCEPTED)
                    }
                    None => Ok(frame_outcome::REFUSED),
                }
            }
            MavMessage::PARAM_SET(p) => {
                if !self.for_us((p.target_system, p.target_component)) {
                    return Ok(frame_outcome::NOT_FOR_US);
                }
                let Some(i) = param_name(&p.param_id).and_then(|n| self.params.index(n)) else {
                    let name = p.param_id.to_str().unwrap_or("?").to_string();
                    self.text(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        &format!("refused: PARAM_SET: no parameter {name}"),
                    )?;
                    return Ok(frame_outcome::REFUSED);
                };
                let kind = self.params.def(i).map_or(ParamType::Real32, |d| d.1);
                let v = param_in(kind, p.param_value);
                let seq = self.ask(
                    request_kind::SET_PARAM,
                    [
                        i as f64,
                        v,
                        f64::NAN,
                        f64::NAN,
                        f64::NAN,
                        f64::NAN,
                        f64::NAN,
                    ],
                )?;
                self.wait_for(seq, Answer::Param(i, v), from, Grant::None);
                Ok(frame_outcome::ACCEPTED)
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                if !self.for_us((sp.target_system, sp.target_component)) {
                    return Ok(frame_outcome::NOT_FOR_US);
                }
                match command::setpoint_enu(
                    sp.coordinate_frame as u32,
                    sp.type_mask.bits(),
                    [sp.x, sp.y, sp.z],
                    sp.yaw,
                ) {
                    Ok(p) => {
                        self.setpoint = Some((p, self.clock_ns));
                        self.stream_setpoint()?;
                        Ok(frame_outcome::ACCEPTED)
                    }
                    Err(reason) => {
                        self.report.setpoints_refused += 1;
                        // Said once per burst, not at the setpoints' rate.
                        if self.report.setpoints_refused.is_power_of_two() {
                            self.text(
                                MavSeverity::MAV_SEVERITY_WARNING,
                                &format!("refused: {reason}"),
                            )?;
                        }
                        Ok(frame_outcome::REFUSED)
                    }
                }
            }
            MavMessage::MANUAL_CONTROL(m) => {
                if !self.for_us((m.target, 0)) {
                    return Ok(frame_outcome::NOT_FOR_US);
                }
                let sticks = [m.x, m.y, m.z, m.r].map(f64::from);
                if !sticks.iter().all(|v| (-1000.0..=1000.0).contains(v)) {
                    self.report.setpoints_refused += 1;
                    if self.report.setpoints_refused.is_power_of_two() {
                        self.text(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            "refused: MANUAL_CONTROL: an axis outside -1000 to 1000 (or invalid)",
                        )?;
                    }
                    return Ok(frame_outcome::REFUSED);
                }
                self.sticks = Some((sticks, self.clock_ns));
                self.stream_sticks()?;
                Ok(frame_outcome::ACCEPTED)
            }
            MavMessage::COMMAND_LONG(c) => self.command(
                Command {
                    command: c.command as u16,
                    params: [
                        c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                    ]
                    .map(f64::from),
                    target: (c.target_system, c.target_component),
                },
                from,
            ),
            MavMessage::COMMAND_INT(c) => self.command(
                Command {
                    command: c.command as u16,
                    params: [
                        c.param1 as f64,
                        c.param2 as f64,
                        c.param3 as f64,
                        c.param4 as f64,
                        c.x as f64,
                        c.y as f64,
                        c.z as f64,
                    ],
                    target: (c.target_system, c.target_component),
                },
                from,
            ),
            MavMessage::MISSION_COUNT(m) => self.mission_count(m.count, m.mission_type, from),
            MavMessage::MISSION_ITEM_INT(m) => {
                let it = RawItem {
                    command: m.command as u16,
                    frame: m.frame as u32,
                    params: [m.param1, m.param2, m.param3, m.param4],
                    x: m.x,
                    y: m.y,
                    z: m.z,
                };
                self.mission_item(m.seq, it, m.mission_type, from)
            }
            MavMessage::MISSION_REQUEST_LIST(m) => {
                let count = match m.mission_type {
                    MavMissionType::MAV_MISSION_TYPE_MISSION => self.mission.len() as u16,
                    _ => 0,
                };
                self.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                    count,
                    target_system: from.0,
                    target_component: from.1,
                    mission_type: m.mission_type,
                    opaque_id: 0,
                }))?;
                Ok(frame_outcome::ACCEPTED)
            }
            MavMessage::MISSION_REQUEST_INT(m) => self.send_item(m.seq, m.mission_type, from),
            MavMessage::MISSION_ACK(m) => {
                // The end of a download (or a ground station cancelling an upload).
                if m.mavtype != MavMissionResult::MAV_MISSION_ACCEPTED {
                    self.upload = None;
                }
                Ok(frame_outcome::ACCEPTED)
            }
            MavMessage::MISSION_CLEAR_ALL(m) => {
                match m.mission_type {
                    MavMissionType::MAV_MISSION_TYPE_MISSION
                    | MavMissionType::MAV_MISSION_TYPE_ALL => {
                        let seq = self.ask(request_kind::MISSION_CLEAR, [f64::NAN; 7])?;
                        self.wait_for(seq, Answer::Cleared, from, Grant::None);
                    }
                    // No fence or rally points are kept: nothing to clear.
                    t => self.mission_ack(mission::result::ACCEPTED, t, from)?,
                }
                Ok(frame_outcome::ACCEPTED)
            }
            other => self.legacy(other, from),
        }
    }

    /// The mission protocol's messages MAVLink has deprecated that ground stations still
    /// send (MISSION_ITEM with float coordinates, MISSION_REQUEST, MISSION_SET_CURRENT),
    /// answered as their successors are.
    #[allow(deprecated)]
    fn legacy(&mut self, m: &MavMessage, from: (u8, u8)) -> Result<u32> {
        match m {
            MavMessage::MISSION_ITEM(m) => {
                let global = matches!(
                    m.frame as u32,
                    mission::frame::GLOBAL
                        | mission::frame::GLOBAL_INT
                        | mission::frame::GLOBAL_RELATIVE_ALT
                        | mission::frame::GLOBAL_RELATIVE_ALT_INT
                );
                let scale = if global { 1e7 } else { 1e4 };
                let int = |v: f32| {
                    (v as f64 * scale)
                        .round()
                        .clamp(i32::MIN as f64, i32::MAX as f64) as i32
                };
                let it = RawItem {
                    command: m.command as u16,
                    frame: m.frame as u32,
                    params: [m.param1, m.param2, m.param3, m.param4],
                    x: int(m.x),
                    y: int(m.y),
                    z: m.z,
                };
                self.mission_item(m.seq, it, m.mission_type, from)
            }
            MavMessage::MISSION_REQUEST(m) => self.send_item(m.seq, m.mission_type, from),
            MavMessage::MISSION_SET_CURRENT(m) => {
                let mut q = [f64::NAN; 7];
                q[0] = m.seq as f64;
                q[1] = 0.0;
                let seq = self.ask(request_kind::MISSION_START, q)?;
                self.wait_for(seq, Answer::SetCurrent, from, Grant::None);
                Ok(frame_outcome::ACCEPTED)
            }
            _ => Ok(frame_outcome::IGNORED),
        }
    }

    /// MISSION_COUNT: an upload begins (of the mission; no fence or rally points are kept,
    /// so an empty one of those is accepted and any other refused).
    fn mission_count(&mut self, count: u16, ty: MavMissionType, from: (u8, u8)) -> Result<u32> {
        use mission::result as R;
        if ty != MavMissionType::MAV_MISSION_TYPE_MISSION {
            let r = if count == 0 {
                R::ACCEPTED
            } else {
                R::UNSUPPORTED
            };
            self.mission_ack(r, ty, from)?;
            return Ok(if count == 0 {
                frame_outcome::ACCEPTED
            } else {
                frame_outcome::REFUSED
            });
        }
        let most = ipc_types::MAX_MISSION_ITEMS;
        if count as usize > most {
            self.mission_ack(R::NO_SPACE, ty, from)?;
            self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("refused: a mission of {count} items (at most {most})"),
            )?;
            return Ok(frame_outcome::REFUSED);
        }
        self.upload = Some(Upload {
            count,
            items: Vec::new(),
            from,
            asked: Instant::now(),
            tries: 1,
        });
        if count == 0 {
            // An empty mission: the commander's cleared.
            self.upload = None;
            self.commit = Some(Vec::new());
            let seq = self.ask(request_kind::MISSION_CLEAR, [f64::NAN; 7])?;
            self.wait_for(seq, Answer::Commit(None), from, Grant::None);
            return Ok(frame_outcome::ACCEPTED);
        }
        self.request_item(0, from)?;
        Ok(frame_outcome::ACCEPTED)
    }

    /// A mission item of an upload: checked and converted, the next asked for; after the
    /// last, the mission handed to the commander.
    fn mission_item(
        &mut self,
        seq: u16,
        it: RawItem,
        ty: MavMissionType,
        from: (u8, u8),
    ) -> Result<u32> {
        let Some(up) = &mut self.upload else {
            // No upload: a late repeat of the last item, or a stray one.
            return Ok(frame_outcome::IGNORED);
        };
        let next = up.items.len() as u16;
        if ty != MavMissionType::MAV_MISSION_TYPE_MISSION || seq > next {
            self.upload = None;
            self.mission_ack(mission::result::INVALID_SEQUENCE, ty, from)?;
            return Ok(frame_outcome::REFUSED);
        }
        if seq < next {
            // A repeat (the ground station missed the request): ask again for the next.
            self.request_item(next, from)?;
            return Ok(frame_outcome::ACCEPTED);
        }
        let place = Place {
            origin: self.telemetry.config.origin,
            home_g: self.view.home_g.unwrap_or([0.0; 3]),
        };
        match mission::commander_item(seq, &it, &place, self.params.commander.speed_mps) {
            Err((result, why)) => {
                self.upload = None;
                self.mission_ack(result, ty, from)?;
                self.text(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("refused: mission item {seq}: {why}"),
                )?;
                Ok(frame_outcome::REFUSED)
            }
            Ok(c) => {
                up.items.push((it, c));
                up.tries = 1;
                up.asked = Instant::now();
                if up.items.len() < up.count as usize {
                    let n = up.items.len() as u16;
                    self.request_item(n, from)?;
                } else {
                    let items = self.upload.take().map(|u| u.items).unwrap_or_default();
                    self.commit = Some(items);
                    let seq = self.ask(request_kind::MISSION_CLEAR, [f64::NAN; 7])?;
                    self.wait_for(seq, Answer::Commit(None), from, Grant::None);
                }
                Ok(frame_outcome::ACCEPTED)
            }
        }
    }

    fn request_item(&mut self, seq: u16, to: (u8, u8)) -> Result<()> {
        self.send(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system: to.0,
            target_component: to.1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        }))
    }

    fn mission_ack(&mut self, result: u32, ty: MavMissionType, to: (u8, u8)) -> Result<()> {
        let mavtype = <MavMissionResult as FromPrimitive>::from_u32(result)
            .unwrap_or(MavMissionResult::MAV_MISSION_ERROR);
        *self
            .report
            .mission_acks
            .entry(format!("{mavtype:?}"))
            .or_default() += 1;
        self.send(&MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: to.0,
            target_component: to.1,
            mavtype,
            mission_type: ty,
            opaque_id: 0,
        }))
    }

    /// A download's item `seq`, as it was uploaded.
    fn send_item(&mut self, seq: u16, ty: MavMissionType, to: (u8, u8)) -> Result<u32> {
        let item = self.mission.get(seq as usize).copied();
        let (Some(it), MavMissionType::MAV_MISSION_TYPE_MISSION) = (item, ty) else {
            self.mission_ack(mission::result::INVALID_SEQUENCE, ty, to)?;
            return Ok(frame_outcome::REFUSED);
        };
        let current = self.view.commander.map_or(0, |d| d.mission_current);
        self.send(&MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
            param1: it.params[0],
            param2: it.params[1],
            param3: it.params[2],
            param4: it.params[3],
            x: it.x,
            y: it.y,
            z: it.z,
            seq,
            command: <MavCmd as FromPrimitive>::from_u16(it.command)
                .unwrap_or(MavCmd::MAV_CMD_NAV_WAYPOINT),
            target_system: to.0,
            target_component: to.1,
            frame: <MavFrame as FromPrimitive>::from_u32(it.frame)
                .unwrap_or(MavFrame::MAV_FRAME_GLOBAL),
            current: u8::from(seq as u32 == current),
            autocontinue: 1,
            mission_type: ty,
        }))?;
        Ok(frame_outcome::ACCEPTED)
    }

    /// Whether a message addressed to `(system, component)` is for this endpoint (0 is
    /// everyone).
    fn for_us(&self, target: (u8, u8)) -> bool {
        let c = &self.telemetry.config;
        (target.0 == 0 || target.0 == c.system_id) && (target.1 == 0 || target.1 == c.component_id)
    }

    /// A command: answered with a COMMAND_ACK, refused with its reason.
    fn command(&mut self, c: Command, from: (u8, u8)) -> Result<u32> {
        if !self.for_us(c.target) {
            return Ok(frame_outcome::NOT_FOR_US);
        }
        const SET_MESSAGE_INTERVAL: u16 = MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL as u16;
        // Superseded by REQUEST_MESSAGE, and still sent by ground stations and MAVSDK.
        const GET_MESSAGE_INTERVAL: u16 = 510;
        const REQUEST_MESSAGE: u16 = MavCmd::MAV_CMD_REQUEST_MESSAGE as u16;
        const REQUEST_CAPABILITIES: u16 = 520;
        let id_param =
            |x: f64| ((0.0..=16_777_215.0).contains(&x) && x.fract() == 0.0).then_some(x as u32);
        match c.command {
            SET_MESSAGE_INTERVAL => {
                let result = match id_param(c.params[0]) {
                    None => Err(format!(
                        "SET_MESSAGE_INTERVAL: message id {} is no message id",
                        c.params[0]
                    )),
                    Some(id) => self
                        .streams
                        .set(id, c.params[1])
                        .map_err(|e| format!("SET_MESSAGE_INTERVAL: {e}")),
                };
                self.answer(c.command, result, from)
            }
            GET_MESSAGE_INTERVAL => {
                let Some(id) = id_param(c.params[0]) else {
                    return self.answer(
                        c.command,
                        Err(format!(
                            "GET_MESSAGE_INTERVAL: message id {} is no message id",
                            c.params[0]
                        )),
                        from,
                    );
                };
                self.ack(c.command, MavResult::MAV_RESULT_ACCEPTED, from)?;
                self.send(&MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
                    message_id: id.min(u16::MAX as u32) as u16,
                    interval_us: self.streams.interval_us(id),
                }))?;
                Ok(frame_outcome::ACCEPTED)
            }
            REQUEST_MESSAGE | REQUEST_CAPABILITIES => {
                let id = match c.command {
                    REQUEST_CAPABILITIES => Some(148),
                    _ => id_param(c.params[0]),
                };
                match id.and_then(|id| self.telemetry.message(id, &self.view)) {
                    Some(m) => {
                        self.ack(c.command, MavResult::MAV_RESULT_ACCEPTED, from)?;
                        self.send(&m)?;
                        Ok(frame_outcome::ACCEPTED)
                    }
                    // Not a message this endpoint sends (or not yet: no estimate).
                    None => {
                        self.ack(c.command, MavResult::MAV_RESULT_DENIED, from)?;
                        Ok(frame_outcome::REFUSED)
                    }
                }
            }
            c2 if command::flies(c2) => {
                let home_amsl =
                    self.telemetry.config.origin[2] + self.view.home_g.map_or(0.0, |h| h[2]);
                match command::ask(c2, c.params, home_amsl) {
                    Err(reason) => self.answer(c2, Err(reason), from),
                    Ok(Ask::Offboard) => {
                        let Some(p) = self.fresh(self.setpoint) else {
                            return self.answer(
                                c2,
                                Err("OFFBOARD: no position setpoint in the last 0.5 s (stream SET_POSITION_TARGET_LOCAL_NED first)".into()),
                                from,
                            );
                        };
                        let seq = self.ask(request_kind::GOTO, goto_params(p))?;
                        self.sent_setpoint = Some(p);
                        self.wait_for(seq, Answer::Ack(c2), from, Grant::Offboard);
                        Ok(frame_outcome::ACCEPTED)
                    }
                    Ok(Ask::Manual(m)) => {
                        // PX4's rule: a manual mode needs the sticks first.
                        let Some(sticks) = self.fresh(self.sticks) else {
                            return self.answer(
                                c2,
                                Err("MANUAL: no MANUAL_CONTROL in the last 0.5 s (send the sticks first)".into()),
                                from,
                            );
                        };
                        let seq = self.ask(request_kind::MANUAL, manual_params(m, sticks))?;
                        self.sent_sticks = Some(sticks);
                        // The new mode's sticks from now on: one that changes before the
                        // decision must not ask for the mode being left. Granted again on
                        // the acceptance (a decision between may have ended the stream).
                        self.manual = Some(m);
                        self.wait_for(seq, Answer::Ack(c2), from, Grant::Manual(m));
                        Ok(frame_outcome::ACCEPTED)
                    }
                    Ok(Ask::Mission) => {
                        // AUTO.MISSION: the uploaded mission flown from its current item.
                        let mut q = [f64::NAN; 7];
                        q[0] = self.view.commander.map_or(0, |d| d.mission_current) as f64;
                        q[1] = 1.0;
                        let seq = self.ask(request_kind::MISSION_START, q)?;
                        self.wait_for(seq, Answer::Ack(c2), from, Grant::None);
                        Ok(frame_outcome::ACCEPTED)
                    }
                    Ok(Ask::Request(kind, params)) => {
                        let seq = self.ask(kind, params)?;
                        self.wait_for(seq, Answer::Ack(c2), from, Grant::None);
                        Ok(frame_outcome::ACCEPTED)
                    }
                }
            }
            other => {
                self.ack(other, MavResult::MAV_RESULT_UNSUPPORTED, from)?;
                Ok(frame_outcome::REFUSED)
            }
        }
    }

    /// Sends the commander a request; its seq.
    fn ask(&mut self, kind: u32, params: [f64; 7]) -> Result<u32> {
        self.request_seq += 1;
        let seq = self.request_seq;
        let t = self.clock_ns;
        self.requests.publish(t, t, |r| {
            r.source = command_source::MAVLINK;
            r.seq = seq;
            r.kind = kind;
            r.params = params;
        })?;
        Ok(seq)
    }

    fn wait_for(&mut self, seq: u32, answer: Answer, from: (u8, u8), grant: Grant) {
        self.pending.push(Pending {
            seq,
            answer,
            from,
            since: Instant::now(),
            grant,
        });
    }

    /// PARAM_VALUE of parameter `i` (an integer bytewise in the float, as PX4 sends it).
    fn param_value(&mut self, i: usize) -> Result<()> {
        let Some((name, kind)) = self.params.def(i) else {
            return Ok(());
        };
        let v = self.params.get(i).unwrap_or(f64::NAN);
        let (param_value, param_type) = match kind {
            ParamType::Real32 => (v as f32, MavParamType::MAV_PARAM_TYPE_REAL32),
            ParamType::Int32 => (
                f32::from_bits(v as i32 as u32),
                MavParamType::MAV_PARAM_TYPE_INT32,
            ),
        };
        self.send(&MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value,
            param_count: self.params.len() as u16,
            param_index: i as u16,
            param_id: name.into(),
            param_type,
        }))
    }

    /// A streamed input (a setpoint, the sticks) if it came within [`FRESH_NS`].
    fn fresh<T>(&self, v: Option<(T, u64)>) -> Option<T> {
        v.filter(|(_, t)| self.clock_ns <= t + FRESH_NS)
            .map(|(x, _)| x)
    }

    /// In a manual mode, sticks that differ from the ones sent go to the commander.
    fn stream_sticks(&mut self) -> Result<()> {
        let (Some(m), Some((sticks, _))) = (self.manual, self.sticks) else {
            return Ok(());
        };
        if self.sent_sticks != Some(sticks) {
            self.ask(request_kind::MANUAL, manual_params(m, sticks))?;
            self.sent_sticks = Some(sticks);
        }
        Ok(())
    }

    /// In offboard, a setpoint that differs from the one sent goes to the commander.
    fn stream_setpoint(&mut self) -> Result<()> {
        let Some((p, _)) = self.setpoint else {
            return Ok(());
        };
        let same = self.sent_setpoint.is_some_and(|s| {
            s.iter()
                .zip(&p)
                .all(|(a, b)| a == b || (a.is_nan() && b.is_nan()))
        });
        if self.offboard && !same {
            self.ask(request_kind::GOTO, goto_params(p))?;
            self.sent_setpoint = Some(p);
        }
        Ok(())
    }

    /// A decision of the commander: the state it reports, the mission's progress, and the
    /// answer to what asked for it (a refusal with its reason in a STATUSTEXT).
    fn decision(&mut self, d: &Decision) -> Result<()> {
        self.view.commander = Some(*d);
        if d.mode != ipc_types::command_mode::GOTO {
            self.offboard = false;
        }
        if !matches!(
            d.mode,
            ipc_types::command_mode::MANUAL | ipc_types::command_mode::ATTITUDE
        ) {
            self.manual = None;
        }
        self.mission_progress(d)?;
        if d.source != command_source::MAVLINK {
            return Ok(());
        }
        let Some(i) = self.pending.iter().position(|p| p.seq == d.seq) else {
            // A setpoint's (no ACK), or a command's whose ACK went out as FAILED.
            if d.refusal != refusal::NONE && d.kind == request_kind::GOTO {
                self.offboard = false;
            }
            if d.refusal != refusal::NONE && d.kind == request_kind::MANUAL {
                self.manual = None;
            }
            return Ok(());
        };
        let p = self.pending.remove(i);
        let accepted = d.refusal == refusal::NONE;
        let why = refusal::TEXTS
            .get(d.refusal as usize)
            .copied()
            .unwrap_or("refused");
        let what = request_kind::NAMES
            .get(d.kind as usize)
            .copied()
            .unwrap_or("?");
        let warn = MavSeverity::MAV_SEVERITY_WARNING;
        let ty = MavMissionType::MAV_MISSION_TYPE_MISSION;
        match p.answer {
            Answer::Param(k, v) => {
                // PARAM_SET is answered with the parameter's value: the new one, or the one
                // it kept.
                if accepted {
                    // The commander took it: the same check passes here.
                    let _ = self.params.set(k, v);
                } else {
                    self.text(
                        warn,
                        &format!(
                            "refused: PARAM_SET {}: out of range",
                            self.params.def(k).map_or("?", |d| d.0)
                        ),
                    )?;
                }
                self.param_value(k)
            }
            Answer::Ack(command) if accepted => {
                match p.grant {
                    Grant::Offboard => self.offboard = true,
                    Grant::Manual(m) => self.manual = Some(m),
                    Grant::None => {}
                }
                self.ack(command, MavResult::MAV_RESULT_ACCEPTED, p.from)
            }
            Answer::Ack(command) => {
                if matches!(p.grant, Grant::Manual(_)) {
                    self.manual = None;
                }
                self.ack(command, MavResult::MAV_RESULT_DENIED, p.from)?;
                self.text(warn, &format!("refused: {what}: {why}"))
            }
            Answer::Cleared => {
                if accepted {
                    self.mission.clear();
                }
                let r = match accepted {
                    true => mission::result::ACCEPTED,
                    false => mission::result::DENIED,
                };
                self.mission_ack(r, ty, p.from)
            }
            Answer::SetCurrent if accepted => Ok(()),
            Answer::SetCurrent => self.text(warn, &format!("refused: {what}: {why}")),
            Answer::Commit(i) if accepted => {
                let n = i.map_or(0, |i| i + 1);
                let items = self.commit.as_ref().map_or(0, |c| c.len());
                if n < items {
                    let params = self.commit.as_ref().map(|c| c[n].1).unwrap_or_default();
                    let seq = self.ask(request_kind::MISSION_ITEM, params)?;
                    self.wait_for(seq, Answer::Commit(Some(n)), p.from, Grant::None);
                    return Ok(());
                }
                self.mission = self
                    .commit
                    .take()
                    .unwrap_or_default()
                    .into_iter()
                    .map(|(it, _)| it)
                    .collect();
                self.mission_ack(mission::result::ACCEPTED, ty, p.from)
            }
            Answer::Commit(i) => {
                // The commander refused an item (a geofence, no position loop): the upload
                // fails and the commander's part of it is cleared.
                self.commit = None;
                self.mission.clear();
                self.ask(request_kind::MISSION_CLEAR, [f64::NAN; 7])?;
                let r = match d.refusal {
                    refusal::OUTSIDE_GEOFENCE | refusal::NO_POSITION_LOOP => {
                        mission::result::DENIED
                    }
                    _ => mission::result::INVALID_X,
                };
                self.mission_ack(r, ty, p.from)?;
                let item = i.map_or("the mission".to_string(), |i| format!("mission item {i}"));
                self.text(warn, &format!("refused: {item}: {why}"))
            }
        }
    }

    /// The commander's mission state told: MISSION_CURRENT when it changed, a
    /// MISSION_ITEM_REACHED for each item reached since the last told.
    fn mission_progress(&mut self, d: &Decision) -> Result<()> {
        let auto = d.mode == ipc_types::command_mode::AUTO;
        let now = (d.mission_count, d.mission_current, d.mission_reached, auto);
        let (_, _, reached_told, _) = self.told;
        if now == self.told {
            return Ok(());
        }
        if d.mission_reached < reached_told {
            // A new start, or a new mission: counted again from none.
            self.told.2 = 0;
        }
        for r in self.told.2..d.mission_reached {
            self.send(&MavMessage::MISSION_ITEM_REACHED(
                MISSION_ITEM_REACHED_DATA { seq: r as u16 },
            ))?;
        }
        self.told = now;
        if let Some(m) = self.telemetry.message(42, &self.view) {
            self.send(&m)?;
        }
        Ok(())
    }

    /// Requests the commander has not answered in time: FAILED (an upload's MISSION_ACK an
    /// error); an upload's item not come: asked again, or the upload given up.
    fn expire(&mut self) -> Result<()> {
        let (late, keep): (Vec<Pending>, Vec<Pending>) = std::mem::take(&mut self.pending)
            .into_iter()
            .partition(|p| p.since.elapsed() > DECISION_WAIT);
        self.pending = keep;
        for p in late {
            let ty = MavMissionType::MAV_MISSION_TYPE_MISSION;
            match p.answer {
                Answer::Ack(command) => self.ack(command, MavResult::MAV_RESULT_FAILED, p.from)?,
                Answer::Commit(_) => {
                    self.commit = None;
                    self.mission_ack(mission::result::CANCELLED, ty, p.from)?;
                }
                Answer::Cleared => self.mission_ack(mission::result::CANCELLED, ty, p.from)?,
                Answer::Param(..) | Answer::SetCurrent => {}
            }
            self.text(
                MavSeverity::MAV_SEVERITY_ERROR,
                "failed: the commander did not answer",
            )?;
        }
        if let Some(up) = &mut self.upload
            && up.asked.elapsed() > ITEM_WAIT
        {
            let (next, from) = (up.items.len() as u16, up.from);
            if up.tries >= ITEM_TRIES {
                self.upload = None;
                self.mission_ack(
                    mission::result::CANCELLED,
                    MavMissionType::MAV_MISSION_TYPE_MISSION,
                    from,
                )?;
                self.text(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("failed: mission upload: item {next} never came"),
                )?;
            } else {
                up.tries += 1;
                up.asked = Instant::now();
                self.request_item(next, from)?;
            }
        }
        Ok(())
    }

    /// The ACK of a command that did what it asked or was refused for a reason, which a
    /// STATUSTEXT carries.
    fn answer(&mut self, command: u16, result: Result<(), String>, from: (u8, u8)) -> Result<u32> {
        match result {
            Ok(()) => {
                self.ack(command, MavResult::MAV_RESULT_ACCEPTED, from)?;
                Ok(frame_outcome::ACCEPTED)
            }
            Err(reason) => {
                self.ack(command, MavResult::MAV_RESULT_DENIED, from)?;
                self.text(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("refused: {reason}"),
                )?;
                Ok(frame_outcome::REFUSED)
            }
        }
    }

    /// A COMMAND_ACK of `command` (any id: one the dialect does not know is written into
    /// the frame's bytes, its checksum computed again).
    fn ack(&mut self, command: u16, result: MavResult, to: (u8, u8)) -> Result<()> {
        *self
            .report
            .commands
            .entry(command.to_string())
            .or_default()
            .entry(format!("{result:?}"))
            .or_default() += 1;
        let m = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: MavCmd::MAV_CMD_REQUEST_MESSAGE,
            result,
            progress: 0,
            result_param2: 0,
            target_system: to.0,
            target_component: to.1,
        });
        let h = self.header();
        // The payload's first two bytes are the command (MAVLink orders fields by size).
        let bytes = frames::encode_with(h, &m, &command.to_le_bytes(), self.signing.as_ref());
        self.send_bytes(&bytes, 77, "COMMAND_ACK")
    }

    /// A STATUSTEXT (in chunks when longer than 50 bytes).
    fn text(&mut self, severity: MavSeverity, text: &str) -> Result<()> {
        self.text_id = self.text_id.wrapping_add(1).max(1);
        for t in status_texts(severity, text, self.text_id) {
            self.send(&MavMessage::STATUSTEXT(t))?;
        }
        Ok(())
    }

    /// An event of the run, as a STATUSTEXT; failsafes also change the state HEARTBEAT
    /// reports.
    fn event(&mut self, ev: &Event) -> Result<()> {
        use MavSeverity as S;
        let severity = match ev.kind {
            event_kind::MIXER_FAILSAFE | event_kind::ROTOR_FAILED => {
                self.view.failsafe = true;
                S::MAV_SEVERITY_CRITICAL
            }
            event_kind::PROCESS_EXITED
            | event_kind::DEADLINE_MISSED
            | event_kind::HEARTBEAT_LOST => S::MAV_SEVERITY_ERROR,
            event_kind::FAULT_INJECTED => S::MAV_SEVERITY_WARNING,
            _ => S::MAV_SEVERITY_INFO,
        };
        let service = ev.service_text();
        let text = match service.is_empty() {
            true => ev.detail_text(),
            false => format!("{service}: {}", ev.detail_text()),
        };
        self.text(severity, &text)
    }

    /// The spans received with outcome `o`.
    fn spans(&self, o: u32) -> u64 {
        self.report
            .frames_in
            .get(frame_outcome::NAMES[o as usize])
            .copied()
            .unwrap_or(0)
    }

    fn count_into(&self, h: &mut ipc_types::Health) {
        h.steps = self.spans(frame_outcome::ACCEPTED);
        h.rejected_inputs = (0..frame_outcome::COUNT as u32)
            .filter(|&o| rejected(o))
            .map(|o| self.spans(o))
            .sum();
        h.extra = self.report.frames_out;
    }
}

/// The commander's MANUAL parameters of mode `m` and the sticks.
fn manual_params(m: f64, sticks: [f64; 4]) -> [f64; 7] {
    let mut q = [f64::NAN; 7];
    q[0] = m;
    q[1..5].copy_from_slice(&sticks);
    q
}

/// Whom a message of the mission protocol is for.
#[allow(deprecated)]
fn mission_target(m: &MavMessage) -> Option<(u8, u8)> {
    Some(match m {
        MavMessage::MISSION_COUNT(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_ITEM_INT(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_ITEM(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_REQUEST_LIST(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_REQUEST_INT(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_REQUEST(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_ACK(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_CLEAR_ALL(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_SET_CURRENT(m) => (m.target_system, m.target_component),
        _ => return None,
    })
}

//! The `mavlink` service: a UDP socket, the run's topics, the telemetry streams, the
//! answers to what ground stations send, and every frame recorded on `mavlink/frames`.
//!
//! Health: `steps` counts the frames received and accepted, `rejected_inputs` the spans
//! refused (every outcome but accepted, ignored and not-for-us: those are well-formed),
//! `extra` the frames sent.

use crate::frames::{self, Span};
use crate::report::Report;
use crate::telemetry::{BatteryModel, Streams, Telemetry, VehicleView, status_texts};
use anyhow::{Context, Result};
use ipc_types::{
    Battery, EstimatedState, Event, MavlinkFrame, ServiceId, Topic, Truth, event_kind,
    frame_direction, frame_outcome, service_state,
};
use mavlink::MavHeader;
use mavlink::dialects::common::*;
use runtime::{Bus, Pub, ServiceArgs, StopFlag, Sub, WaitMode};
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
}

/// Runs the endpoint of a run until SIGTERM (the launcher stops it after the flight).
pub fn serve(args: &ServiceArgs, o: &Options) -> Result<()> {
    let sc = args.load_scenario()?;
    let mut config = sc.mavlink.clone().unwrap_or_default();
    if !o.gcs.is_empty() {
        config.gcs = o.gcs.clone();
    }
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
    let battery: Option<Sub<Battery>> = match sc.vehicle.has_topic(Topic::PlantBattery) {
        true => Some(bus.subscriber_unwoken(Topic::PlantBattery)?),
        false => None,
    };
    let events: Sub<Event> = bus.subscriber_unwoken(Topic::LauncherEvents)?;
    let frames =
        bus.publisher::<MavlinkFrame>(Topic::MavlinkFrames, runtime::delivery_for(sc.mode))?;
    let battery_model = match &sc.vehicle {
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
        let bytes = frames::encode(h, m);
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
            let handled = self.handle(&span);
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
            return Ok(span.outcome);
        };
        let from = (h.system_id as u8, h.component_id);
        match m {
            MavMessage::HEARTBEAT(hb) => {
                if hb.mavtype == MavType::MAV_TYPE_GCS {
                    self.report.gcs_heartbeats += 1;
                }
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
            _ => Ok(frame_outcome::IGNORED),
        }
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
            other => {
                self.ack(other, MavResult::MAV_RESULT_UNSUPPORTED, from)?;
                Ok(frame_outcome::REFUSED)
            }
        }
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
        let mut bytes = frames::encode(h, &m);
        // The payload's first two bytes are the command (MAVLink orders fields by size):
        // written in, the checksum again over the changed bytes.
        bytes[10..12].copy_from_slice(&command.to_le_bytes());
        let end = 10 + bytes[1] as usize;
        let crc = mavlink::calculate_crc(
            &bytes[1..end],
            <MavMessage as mavlink::Message>::extra_crc(77),
        );
        bytes[end..end + 2].copy_from_slice(&crc.to_le_bytes());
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

    fn count_into(&self, h: &mut ipc_types::Health) {
        let n = |o: u32| {
            let name = frame_outcome::NAMES[o as usize];
            self.report.frames_in.get(name).copied().unwrap_or(0)
        };
        h.steps = n(frame_outcome::ACCEPTED);
        h.rejected_inputs = (0..frame_outcome::COUNT as u32)
            .filter(|&o| rejected(o))
            .map(n)
            .sum();
        h.extra = self.report.frames_out;
    }
}

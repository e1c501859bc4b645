//! The telemetry: what the endpoint knows of the vehicle ([`VehicleView`]), each streamed
//! message built from it in MAVLink's frames, and when each stream is due ([`Streams`]).

use crate::ned;
use ipc_types::{Battery, EstimatedState, estimate_health};
use mavlink::dialects::common::*;
use scenario::mavlink::{MavlinkConfig, STREAMS};

/// PX4's custom mode of AUTO.MISSION (main mode 4 in bits 16-23, sub mode 4 in 24-31): a
/// run flying its scenario's mission presents itself as a PX4 vehicle flying a mission, so
/// ground stations and MAVSDK read its modes with PX4's encoding.
pub const PX4_AUTO_MISSION: u32 = (4 << 16) | (4 << 24);

/// The battery's parameters the telemetry needs (the quad-X's model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryModel {
    /// Capacity (A h).
    pub capacity_ah: f64,
}

/// What the endpoint knows of the vehicle, from the run's topics.
#[derive(Debug, Clone, Default)]
pub struct VehicleView {
    /// The newest estimate.
    pub estimate: Option<EstimatedState>,
    /// Touching the ground (`plant/truth`'s contact: the landing detector).
    pub on_ground: bool,
    /// A rotor turning: the motors are armed.
    pub armed: bool,
    /// The newest battery sample (vehicles with a battery).
    pub battery: Option<Battery>,
    /// The battery's model.
    pub battery_model: Option<BatteryModel>,
    /// Where the flight started (ground frame, m): the home position.
    pub home_g: Option<[f64; 3]>,
    /// A failsafe holds (the mixer's motors off, a rotor failed).
    pub failsafe: bool,
    /// Frames refused since the start, for SYS_STATUS's `errors_comm`.
    pub refused: u64,
    /// The commander's newest state (`commander/decision`), when it has said one: the
    /// armed state and mode HEARTBEAT reports.
    pub commander: Option<ipc_types::Decision>,
}

impl VehicleView {
    /// Armed: as the commander says, else while a rotor turns.
    pub fn is_armed(&self) -> bool {
        self.commander.map_or(self.armed, |d| d.armed != 0)
    }
}

impl VehicleView {
    /// Takes an estimate; the first fixes the home position.
    pub fn take_estimate(&mut self, e: EstimatedState) {
        if self.home_g.is_none() {
            self.home_g = Some([e.x[0], e.x[1], e.x[2]]);
        }
        self.estimate = Some(e);
    }
}

/// The endpoint's identity and the ground frame's place on the Earth.
#[derive(Debug, Clone)]
pub struct Telemetry {
    /// The scenario's `[mavlink]`.
    pub config: MavlinkConfig,
    /// A unique id of the run (AUTOPILOT_VERSION's `uid`).
    pub uid: u64,
}

fn time_boot_ms(e: &EstimatedState) -> u32 {
    (e.header.sim_time_ns / 1_000_000) as u32
}

/// A rounded value saturated into `i16`.
fn sat_i16(x: f64) -> i16 {
    x.round().clamp(i16::MIN as f64, i16::MAX as f64) as i16
}

/// A rounded value saturated into `i32`.
fn sat_i32(x: f64) -> i32 {
    x.round().clamp(i32::MIN as f64, i32::MAX as f64) as i32
}

impl Telemetry {
    /// The message of id `id` now, when the endpoint streams it and has what it needs.
    pub fn message(&self, id: u32, v: &VehicleView) -> Option<MavMessage> {
        let e = v.estimate.as_ref();
        Some(match id {
            0 => MavMessage::HEARTBEAT(self.heartbeat(v)),
            1 => MavMessage::SYS_STATUS(self.sys_status(v)),
            147 => MavMessage::BATTERY_STATUS(battery_status(v)),
            30 => MavMessage::ATTITUDE(attitude(e?)),
            31 => MavMessage::ATTITUDE_QUATERNION(attitude_quaternion(e?)),
            32 => MavMessage::LOCAL_POSITION_NED(local_position(e?)),
            33 => MavMessage::GLOBAL_POSITION_INT(self.global_position(e?, v.home_g?)),
            242 => MavMessage::HOME_POSITION(self.home_position(e?, v.home_g?)),
            245 => MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                landed_state: match (v.on_ground, v.commander.map(|d| d.mode)) {
                    (true, _) => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
                    (false, Some(ipc_types::command_mode::TAKEOFF)) => {
                        MavLandedState::MAV_LANDED_STATE_TAKEOFF
                    }
                    (false, Some(ipc_types::command_mode::LAND)) => {
                        MavLandedState::MAV_LANDED_STATE_LANDING
                    }
                    (false, _) => MavLandedState::MAV_LANDED_STATE_IN_AIR,
                },
            }),
            148 => MavMessage::AUTOPILOT_VERSION(self.autopilot_version()),
            42 => MavMessage::MISSION_CURRENT(mission_current(v.commander.as_ref()?)),
            _ => return None,
        })
    }

    /// HEARTBEAT: a quadrotor (every kind of the stack has four rotors; the tilt-quad's
    /// tilting is no MAVLink vehicle type a ground station flies), PX4's autopilot type and
    /// mode encoding, armed while a rotor turns.
    pub fn heartbeat(&self, v: &VehicleView) -> HEARTBEAT_DATA {
        let mut mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED;
        let armed = v.is_armed();
        if armed {
            mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        HEARTBEAT_DATA {
            custom_mode: v
                .commander
                .map_or(PX4_AUTO_MISSION, |d| crate::command::custom_mode(d.mode)),
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: mode,
            system_status: match (v.failsafe, armed) {
                (true, _) => MavState::MAV_STATE_CRITICAL,
                (false, true) => MavState::MAV_STATE_ACTIVE,
                (false, false) => MavState::MAV_STATE_STANDBY,
            },
            mavlink_version: 3,
        }
    }

    /// SYS_STATUS: the sensors and loops of the stack, their health from the estimate's
    /// flags, the battery, the frames refused.
    pub fn sys_status(&self, v: &VehicleView) -> SYS_STATUS_DATA {
        use MavSysStatusSensor as S;
        let mut present = S::MAV_SYS_STATUS_SENSOR_3D_GYRO
            | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | S::MAV_SYS_STATUS_SENSOR_VISION_POSITION
            | S::MAV_SYS_STATUS_SENSOR_LASER_POSITION
            | S::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
            | S::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
            | S::MAV_SYS_STATUS_SENSOR_YAW_POSITION
            | S::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
            | S::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
            | S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
            | S::MAV_SYS_STATUS_AHRS;
        if v.battery_model.is_some() {
            present |= S::MAV_SYS_STATUS_SENSOR_BATTERY;
        }
        if v.commander.is_some() {
            // Commanded from here: the pre-arm checks (MAVSDK's `is_armable`) pass on the
            // ground with a healthy estimate, as the commander's do.
            present |= S::MAV_SYS_STATUS_PREARM_CHECK;
        }
        let mut health = present;
        let fresh = |e: &EstimatedState| {
            e.health & (estimate_health::MOCAP_STALE | estimate_health::IMU_GAP) == 0
        };
        if !(v.on_ground && v.estimate.is_some_and(|e| fresh(&e))) {
            health.remove(S::MAV_SYS_STATUS_PREARM_CHECK);
        }
        if let Some(e) = &v.estimate {
            if e.health & estimate_health::MOCAP_STALE != 0 {
                health.remove(S::MAV_SYS_STATUS_SENSOR_VISION_POSITION);
            }
            if e.health & estimate_health::RANGE_STALE != 0 {
                health.remove(S::MAV_SYS_STATUS_SENSOR_LASER_POSITION);
            }
            if e.health & estimate_health::IMU_GAP != 0 {
                health.remove(S::MAV_SYS_STATUS_SENSOR_3D_GYRO | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL);
            }
        } else {
            health.remove(S::MAV_SYS_STATUS_AHRS);
        }
        if v.failsafe {
            health.remove(S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS);
        }
        let (voltage, current, remaining) = battery_figures(v);
        SYS_STATUS_DATA {
            onboard_control_sensors_present: present,
            onboard_control_sensors_enabled: present,
            onboard_control_sensors_health: health,
            load: 0,
            voltage_battery: voltage,
            current_battery: current,
            battery_remaining: remaining,
            drop_rate_comm: 0,
            errors_comm: v.refused.min(u16::MAX as u64) as u16,
            ..Default::default()
        }
    }

    /// GLOBAL_POSITION_INT: the estimate about the configured origin; `relative_alt` above
    /// the home position, as PX4 gives it.
    pub fn global_position(
        &self,
        e: &EstimatedState,
        home_g: [f64; 3],
    ) -> GLOBAL_POSITION_INT_DATA {
        let [lat0, lon0, alt0] = self.config.origin;
        let [n, ea, d] = ned::ned([e.x[0], e.x[1], e.x[2]]);
        let (lat, lon) = ned::reproject(lat0, lon0, n, ea);
        let [vn, ve, vd] = ned::ned([e.x[6], e.x[7], e.x[8]]);
        let yaw = ned::euler_zyx(ned::attitude_ned(e.quat_gb))[2];
        GLOBAL_POSITION_INT_DATA {
            time_boot_ms: time_boot_ms(e),
            lat: sat_i32(lat * 1e7),
            lon: sat_i32(lon * 1e7),
            alt: sat_i32((alt0 - d) * 1e3),
            relative_alt: sat_i32((-d - home_g[2]) * 1e3),
            vx: sat_i16(vn * 100.0),
            vy: sat_i16(ve * 100.0),
            vz: sat_i16(vd * 100.0),
            hdg: heading_cdeg(yaw),
        }
    }

    /// HOME_POSITION: where the flight started, level, no approach.
    pub fn home_position(&self, e: &EstimatedState, home_g: [f64; 3]) -> HOME_POSITION_DATA {
        let [lat0, lon0, alt0] = self.config.origin;
        let [n, ea, d] = ned::ned(home_g);
        let (lat, lon) = ned::reproject(lat0, lon0, n, ea);
        HOME_POSITION_DATA {
            latitude: sat_i32(lat * 1e7),
            longitude: sat_i32(lon * 1e7),
            altitude: sat_i32((alt0 - d) * 1e3),
            x: n as f32,
            y: ea as f32,
            z: d as f32,
            q: [1.0, 0.0, 0.0, 0.0],
            approach_x: 0.0,
            approach_y: 0.0,
            approach_z: 0.0,
            time_usec: e.header.sim_time_ns / 1000,
        }
    }

    /// AUTOPILOT_VERSION: MAVLink 2 and COMMAND_INT; the release of the workspace.
    pub fn autopilot_version(&self) -> AUTOPILOT_VERSION_DATA {
        let v: Vec<u32> = env!("CARGO_PKG_VERSION")
            .split('.')
            .map(|p| p.parse().unwrap_or(0))
            .collect();
        let part = |k: usize| v.get(k).copied().unwrap_or(0).min(255);
        AUTOPILOT_VERSION_DATA {
            capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT,
            // (major) (minor) (patch) (type: 0 development).
            flight_sw_version: (part(0) << 24) | (part(1) << 16) | (part(2) << 8),
            uid: self.uid,
            ..Default::default()
        }
    }
}

/// A heading (rad, NED yaw) in centidegrees, 0 to 35999.
pub fn heading_cdeg(yaw: f64) -> u16 {
    ((yaw.to_degrees().rem_euclid(360.0) * 100.0).round() as u32 % 36000) as u16
}

/// SYS_STATUS's battery fields: voltage (mV), current (cA), remaining (%); the "not sent"
/// values (`UINT16_MAX`, -1, -1) for a vehicle without a battery model.
fn battery_figures(v: &VehicleView) -> (u16, i16, i8) {
    match (&v.battery, &v.battery_model) {
        (Some(b), Some(m)) => (
            (b.voltage_v * 1e3)
                .round()
                .clamp(0.0, (u16::MAX - 1) as f64) as u16,
            sat_i16(b.current_a * 100.0),
            remaining_pct(b, m),
        ),
        _ => (u16::MAX, -1, -1),
    }
}

/// The charge left, percent of the capacity.
fn remaining_pct(b: &Battery, m: &BatteryModel) -> i8 {
    (100.0 * (1.0 - b.used_ah / m.capacity_ah))
        .round()
        .clamp(0.0, 100.0) as i8
}

/// BATTERY_STATUS: the quad-X's pack (its total voltage in cell 0, as the message says for
/// a pack without cell voltages); for a vehicle without a battery model, the values the
/// message defines for "not measured".
fn battery_status(v: &VehicleView) -> BATTERY_STATUS_DATA {
    let mut voltages = [u16::MAX; 10];
    let mut out = BATTERY_STATUS_DATA {
        id: 0,
        battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
        mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
        temperature: i16::MAX,
        current_battery: -1,
        current_consumed: -1,
        energy_consumed: -1,
        battery_remaining: -1,
        ..Default::default()
    };
    if let (Some(b), Some(m)) = (&v.battery, &v.battery_model) {
        voltages[0] = (b.voltage_v * 1e3)
            .round()
            .clamp(0.0, (u16::MAX - 1) as f64) as u16;
        out.current_battery = sat_i16(b.current_a * 100.0);
        out.current_consumed = sat_i32(b.used_ah * 1e3);
        out.battery_remaining = remaining_pct(b, m);
        out.charge_state = match out.battery_remaining {
            r if r < 5 => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_CRITICAL,
            r if r < 15 => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_LOW,
            _ => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
        };
    }
    out.voltages = voltages;
    out
}

/// ATTITUDE: FRD to NED, Z-Y-X angles, FRD body rates.
pub fn attitude(e: &EstimatedState) -> ATTITUDE_DATA {
    let [roll, pitch, yaw] = ned::euler_zyx(ned::attitude_ned(e.quat_gb));
    let [p, q, r] = ned::rates_frd([e.x[9], e.x[10], e.x[11]]);
    ATTITUDE_DATA {
        time_boot_ms: time_boot_ms(e),
        roll: roll as f32,
        pitch: pitch as f32,
        yaw: yaw as f32,
        rollspeed: p as f32,
        pitchspeed: q as f32,
        yawspeed: r as f32,
    }
}

/// ATTITUDE_QUATERNION: FRD to NED, `[w, x, y, z]`, FRD body rates.
pub fn attitude_quaternion(e: &EstimatedState) -> ATTITUDE_QUATERNION_DATA {
    let q = ned::attitude_ned(e.quat_gb);
    let [p, qr, r] = ned::rates_frd([e.x[9], e.x[10], e.x[11]]);
    ATTITUDE_QUATERNION_DATA {
        time_boot_ms: time_boot_ms(e),
        q1: q[0] as f32,
        q2: q[1] as f32,
        q3: q[2] as f32,
        q4: q[3] as f32,
        rollspeed: p as f32,
        pitchspeed: qr as f32,
        yawspeed: r as f32,
        repr_offset_q: [0.0; 4],
    }
}

/// MISSION_CURRENT of the commander's state: the uploaded mission's current item, its
/// length (`u16::MAX` for none, as MAVLink says) and state.
pub fn mission_current(d: &ipc_types::Decision) -> MISSION_CURRENT_DATA {
    let auto = d.mode == ipc_types::command_mode::AUTO;
    let count = d.mission_count;
    MISSION_CURRENT_DATA {
        seq: d.mission_current.min(u16::MAX as u32) as u16,
        total: if count == 0 {
            u16::MAX
        } else {
            count.min(u16::MAX as u32 - 1) as u16
        },
        mission_state: match () {
            _ if count == 0 => MissionState::MISSION_STATE_NO_MISSION,
            _ if d.mission_reached >= count => MissionState::MISSION_STATE_COMPLETE,
            _ if auto => MissionState::MISSION_STATE_ACTIVE,
            _ if d.mission_reached > 0 => MissionState::MISSION_STATE_PAUSED,
            _ => MissionState::MISSION_STATE_NOT_STARTED,
        },
        mission_mode: if auto { 1 } else { 2 },
        ..MISSION_CURRENT_DATA::default()
    }
}

/// LOCAL_POSITION_NED: about the ground frame's origin.
pub fn local_position(e: &EstimatedState) -> LOCAL_POSITION_NED_DATA {
    let [x, y, z] = ned::ned([e.x[0], e.x[1], e.x[2]]);
    let [vx, vy, vz] = ned::ned([e.x[6], e.x[7], e.x[8]]);
    LOCAL_POSITION_NED_DATA {
        time_boot_ms: time_boot_ms(e),
        x: x as f32,
        y: y as f32,
        z: z as f32,
        vx: vx as f32,
        vy: vy as f32,
        vz: vz as f32,
    }
}

/// When each stream of [`STREAMS`] is next due. HEARTBEAT keeps wall time (the link's
/// liveness, before simulated time starts and after it ends); the others keep simulated
/// time: the service asks at each estimate's instant, so what is streamed is a function of
/// the estimates.
#[derive(Debug, Clone)]
pub struct Streams {
    /// Each stream's interval (ns); `None` when stopped.
    interval_ns: [Option<u64>; STREAMS.len()],
    /// Each stream's next instant (ns of its clock).
    next_ns: [u64; STREAMS.len()],
    /// The configured intervals, to go back to (`SET_MESSAGE_INTERVAL` with 0).
    default_ns: [Option<u64>; STREAMS.len()],
}

/// The interval of a rate (Hz); `None` for 0.
fn interval_of(hz: f64) -> Option<u64> {
    (hz > 0.0).then(|| (1e9 / hz).round() as u64)
}

/// Why a `SET_MESSAGE_INTERVAL` is refused.
#[derive(Debug, Clone, PartialEq)]
pub enum IntervalRefusal {
    /// The endpoint does not stream that message.
    NotStreamed(u32),
    /// The interval is below one simulated millisecond, or not a whole microsecond count.
    OutOfRange(f64),
}

impl std::fmt::Display for IntervalRefusal {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            Self::NotStreamed(id) => write!(
                f,
                "message {id} is not streamed (streams: {})",
                STREAMS.map(|s| s.0).join(", ")
            ),
            Self::OutOfRange(us) => write!(
                f,
                "interval {us} us is out of range (-1, 0, or 1000 us to 100 s)"
            ),
        }
    }
}

/// The stream's index of a message id.
pub fn stream_of(id: u32) -> Option<usize> {
    STREAMS.iter().position(|s| s.1 == id)
}

impl Streams {
    /// The scenario's rates.
    pub fn new(rates_hz: &[f64; STREAMS.len()]) -> Self {
        let d = rates_hz.map(interval_of);
        Self {
            interval_ns: d,
            next_ns: [0; STREAMS.len()],
            default_ns: d,
        }
    }

    /// The messages due at `sim_ns` (and `wall_ns` for HEARTBEAT), each moved on to its next
    /// multiple of its interval.
    pub fn due(&mut self, sim_ns: u64, wall_ns: u64) -> Vec<u32> {
        let mut out = Vec::new();
        for (i, s) in STREAMS.iter().enumerate() {
            let Some(iv) = self.interval_ns[i] else {
                continue;
            };
            let t = if i == 0 { wall_ns } else { sim_ns };
            if t >= self.next_ns[i] {
                out.push(s.1);
                self.next_ns[i] = (t / iv + 1) * iv;
            }
        }
        out
    }

    /// `SET_MESSAGE_INTERVAL`'s `interval_us`: -1 stops, 0 restores the default, else the
    /// interval.
    pub fn set(&mut self, id: u32, interval_us: f64) -> Result<(), IntervalRefusal> {
        let i = stream_of(id).ok_or(IntervalRefusal::NotStreamed(id))?;
        self.interval_ns[i] = match interval_us {
            -1.0 => None,
            0.0 => self.default_ns[i],
            x if (1000.0..=1e8).contains(&x) && x.fract() == 0.0 => Some(x as u64 * 1000),
            x => return Err(IntervalRefusal::OutOfRange(x)),
        };
        Ok(())
    }

    /// The interval of a message (us) as MESSAGE_INTERVAL gives it: -1 stopped, 0 not
    /// streamed.
    pub fn interval_us(&self, id: u32) -> i32 {
        match stream_of(id) {
            None => 0,
            Some(i) => self.interval_ns[i].map_or(-1, |ns| (ns / 1000) as i32),
        }
    }
}

/// STATUSTEXT of `text`, in chunks of 50 bytes sharing `id` when it is longer (cut at
/// character boundaries).
pub fn status_texts(severity: MavSeverity, text: &str, id: u16) -> Vec<STATUSTEXT_DATA> {
    let mut chunks: Vec<&str> = Vec::new();
    let mut rest = text;
    while !rest.is_empty() {
        let mut n = rest.len().min(50);
        while !rest.is_char_boundary(n) {
            n -= 1;
        }
        chunks.push(&rest[..n]);
        rest = &rest[n..];
    }
    let many = chunks.len() > 1;
    chunks
        .iter()
        .enumerate()
        .map(|(k, c)| STATUSTEXT_DATA {
            severity,
            text: (*c).into(),
            id: if many { id } else { 0 },
            chunk_seq: k as u8,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_come_at_their_rates_and_change_on_request() {
        let mut rates = STREAMS.map(|_| 0.0);
        rates[3] = 20.0; // ATTITUDE
        let mut s = Streams::new(&rates);
        let mut n = 0;
        for t in (0..1_000_000_000u64).step_by(1_000_000) {
            n += s.due(t, 0).iter().filter(|&&id| id == 30).count();
        }
        assert_eq!(n, 20);
        s.set(30, 10_000.0).expect("a valid interval");
        let mut n = 0;
        for t in (1_000_000_000..2_000_000_000u64).step_by(1_000_000) {
            n += s.due(t, 0).len();
        }
        assert_eq!(n, 100);
        assert_eq!(s.interval_us(30), 10_000);
        assert!(s.set(30, f64::NAN).is_err());
        assert!(s.set(30, 10.0).is_err());
        assert_eq!(s.set(999, 1e4), Err(IntervalRefusal::NotStreamed(999)));
        s.set(30, -1.0).expect("stop");
        assert_eq!(s.interval_us(30), -1);
        s.set(30, 0.0).expect("the default");
        assert_eq!(s.interval_us(30), 50_000);
    }

    #[test]
    fn long_texts_go_in_chunks_of_one_id() {
        let t = "x".repeat(120);
        let c = status_texts(MavSeverity::MAV_SEVERITY_INFO, &t, 9);
        assert_eq!(c.len(), 3);
        assert!(c.iter().all(|c| c.id == 9));
        assert_eq!(c.iter().map(|c| c.chunk_seq).collect::<Vec<_>>(), [0, 1, 2]);
        let one = status_texts(MavSeverity::MAV_SEVERITY_INFO, "short", 9);
        assert_eq!((one.len(), one[0].id), (1, 0));
    }

    #[test]
    fn headings_wrap_into_0_to_35999() {
        assert_eq!(heading_cdeg(0.0), 0);
        assert_eq!(heading_cdeg(-std::f64::consts::FRAC_PI_2), 27000);
        assert_eq!(heading_cdeg(std::f64::consts::PI), 18000);
        assert_eq!(heading_cdeg(-1e-9), 0);
    }
}

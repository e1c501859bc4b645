//! MAVLink's commands and setpoints as the commander's requests: which command asks what,
//! PX4's custom modes both ways, and an offboard position setpoint in the stack's frames.

use ipc_types::{command_mode, request_kind};
use std::f64::consts::FRAC_PI_2;

/// PX4's main modes (bits 16-23 of HEARTBEAT's `custom_mode`) and AUTO's sub modes (bits
/// 24-31), as PX4's `px4_custom_mode.h` numbers them.
pub mod px4 {
    /// Main mode MANUAL: seed 003's manual throttles.
    pub const MANUAL: u32 = 1;
    /// Main mode ALTCTL: seed 003's single-axis references, the altitude held.
    pub const ALTCTL: u32 = 2;
    /// Main mode AUTO.
    pub const AUTO: u32 = 4;
    /// Main mode OFFBOARD.
    pub const OFFBOARD: u32 = 6;
    /// AUTO sub modes.
    pub const TAKEOFF: u32 = 2;
    /// Hold (PX4's LOITER).
    pub const LOITER: u32 = 3;
    /// Mission.
    pub const MISSION: u32 = 4;
    /// Return to launch.
    pub const RTL: u32 = 5;
    /// Land.
    pub const LAND: u32 = 6;

    /// The `custom_mode` of a main and sub mode.
    pub const fn custom(main: u32, sub: u32) -> u32 {
        (main << 16) | (sub << 24)
    }
}

/// The PX4 `custom_mode` a commander mode presents as.
pub fn custom_mode(mode: u32) -> u32 {
    use px4::*;
    match mode {
        command_mode::TAKEOFF => custom(AUTO, TAKEOFF),
        command_mode::LAND => custom(AUTO, LAND),
        command_mode::RETURN => custom(AUTO, RTL),
        command_mode::GOTO => custom(OFFBOARD, 0),
        command_mode::MISSION | command_mode::AUTO => custom(AUTO, MISSION),
        command_mode::MANUAL => custom(MANUAL, 0),
        command_mode::ATTITUDE => custom(ALTCTL, 0),
        // Disarmed, armed on the ground, holding: PX4's hold.
        _ => custom(AUTO, LOITER),
    }
}

/// What a command asks of the endpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ask {
    /// A request of the commander: its kind and parameters.
    Request(u32, [f64; 7]),
    /// Offboard mode: the newest position setpoint flown (PX4's rule: setpoints stream
    /// before and during offboard).
    Offboard,
    /// AUTO.MISSION: the uploaded mission flown from its current item.
    Mission,
    /// MANUAL (0) or ALTCTL (1): seed 003's manual modes flown by the newest sticks (PX4's
    /// rule: MANUAL_CONTROL streams before and during them).
    Manual(f64),
}

/// MAV_CMD numbers the endpoint flies.
pub mod cmd {
    /// MAV_CMD_NAV_LOITER_UNLIM: hold.
    pub const LOITER_UNLIM: u16 = 17;
    /// MAV_CMD_NAV_RETURN_TO_LAUNCH.
    pub const RETURN_TO_LAUNCH: u16 = 20;
    /// MAV_CMD_NAV_LAND.
    pub const LAND: u16 = 21;
    /// MAV_CMD_NAV_TAKEOFF.
    pub const TAKEOFF: u16 = 22;
    /// MAV_CMD_DO_SET_MODE.
    pub const DO_SET_MODE: u16 = 176;
    /// MAV_CMD_DO_SET_MISSION_CURRENT.
    pub const DO_SET_MISSION_CURRENT: u16 = 224;
    /// MAV_CMD_MISSION_START.
    pub const MISSION_START: u16 = 300;
    /// MAV_CMD_COMPONENT_ARM_DISARM.
    pub const ARM_DISARM: u16 = 400;
    /// Every one, for [`super::flies`].
    pub const ALL: [u16; 8] = [
        LOITER_UNLIM,
        RETURN_TO_LAUNCH,
        LAND,
        TAKEOFF,
        DO_SET_MODE,
        DO_SET_MISSION_CURRENT,
        MISSION_START,
        ARM_DISARM,
    ];
}

/// Whether the endpoint flies command `c` (asks the commander).
pub fn flies(c: u16) -> bool {
    cmd::ALL.contains(&c)
}

/// What command `c` with parameters `p` asks; `home_amsl_m` is the home position's altitude
/// above mean sea level (a take-off's altitude is AMSL, as PX4 reads it). Err names what is
/// wrong.
pub fn ask(c: u16, p: [f64; 7], home_amsl_m: f64) -> Result<Ask, String> {
    use request_kind as K;
    let none = [f64::NAN; 7];
    let with = |x: f64| {
        let mut q = none;
        q[0] = x;
        q
    };
    Ok(match c {
        cmd::ARM_DISARM => match p[0] {
            1.0 => Ask::Request(K::ARM, none),
            0.0 => Ask::Request(K::DISARM, with(p[1])),
            x => {
                return Err(format!(
                    "ARM_DISARM: param1 is {x}, not 1 (arm) or 0 (disarm)"
                ));
            }
        },
        cmd::TAKEOFF => match p[6] {
            a if a.is_nan() => Ask::Request(K::TAKEOFF, none),
            a if a.is_finite() => Ask::Request(K::TAKEOFF, with(a - home_amsl_m)),
            a => return Err(format!("TAKEOFF: altitude {a} is not finite")),
        },
        cmd::LAND => Ask::Request(K::LAND, none),
        cmd::RETURN_TO_LAUNCH => Ask::Request(K::RETURN, none),
        cmd::LOITER_UNLIM => Ask::Request(K::HOLD, none),
        cmd::MISSION_START | cmd::DO_SET_MISSION_CURRENT => {
            let i = p[0];
            if !(i >= 0.0 && i.fract() == 0.0 && i < 65536.0) {
                return Err(format!("command {c}: item {i} is no item number"));
            }
            let mut q = with(i);
            // MISSION_START flies; DO_SET_MISSION_CURRENT moves the current item (and the
            // flight to it, in a mission).
            q[1] = f64::from(c == cmd::MISSION_START);
            Ask::Request(K::MISSION_START, q)
        }
        cmd::DO_SET_MODE => {
            if (p[0] as u32) & 1 == 0 {
                return Err("DO_SET_MODE: only PX4's custom modes (base mode bit 0)".into());
            }
            match (p[1] as u32, p[2] as u32) {
                (px4::OFFBOARD, _) => Ask::Offboard,
                (px4::AUTO, px4::LOITER) => Ask::Request(K::HOLD, none),
                (px4::AUTO, px4::RTL) => Ask::Request(K::RETURN, none),
                (px4::AUTO, px4::LAND) => Ask::Request(K::LAND, none),
                (px4::AUTO, px4::TAKEOFF) => Ask::Request(K::TAKEOFF, none),
                (px4::AUTO, px4::MISSION) => Ask::Mission,
                (px4::MANUAL, _) => Ask::Manual(0.0),
                (px4::ALTCTL, _) => Ask::Manual(1.0),
                (main, sub) => {
                    return Err(format!(
                        "DO_SET_MODE: PX4 mode {main}.{sub} is not flown (AUTO.LOITER, AUTO.RTL, AUTO.LAND, AUTO.TAKEOFF, AUTO.MISSION, OFFBOARD, MANUAL, ALTCTL are)"
                    ));
                }
            }
        }
        other => return Err(format!("command {other} is not flown")),
    })
}

/// An offboard setpoint of SET_POSITION_TARGET_LOCAL_NED (positions only): the position
/// in the stack's ground frame (ENU) and the heading (rad, ENU; NaN when ignored).
pub fn setpoint_enu(
    frame: u32,
    type_mask: u16,
    ned: [f32; 3],
    yaw_ned: f32,
) -> Result<[f64; 4], String> {
    const LOCAL_NED: u32 = 1;
    const POSITION_IGNORED: u16 = 0b111;
    const YAW_IGNORED: u16 = 1024;
    if frame != LOCAL_NED {
        return Err(format!(
            "SET_POSITION_TARGET_LOCAL_NED: frame {frame} is not MAV_FRAME_LOCAL_NED (1)"
        ));
    }
    if type_mask & POSITION_IGNORED != 0 {
        return Err(
            "SET_POSITION_TARGET_LOCAL_NED: positions only (x, y, z must not be ignored)".into(),
        );
    }
    let [n, e, d] = ned.map(f64::from);
    if ![n, e, d].iter().all(|v| v.is_finite() && v.abs() < 1e4) {
        return Err(format!(
            "SET_POSITION_TARGET_LOCAL_NED: position [{n}, {e}, {d}] is not finite or beyond 10 km"
        ));
    }
    let yaw = match type_mask & YAW_IGNORED {
        0 if (yaw_ned as f64).is_finite() => FRAC_PI_2 - yaw_ned as f64,
        0 => {
            return Err(format!(
                "SET_POSITION_TARGET_LOCAL_NED: yaw {yaw_ned} is not finite"
            ));
        }
        _ => f64::NAN,
    };
    Ok([e, n, -d, yaw])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A setpoint 2 m north, 1 m east, 3 m up, facing east (NED yaw pi/2): in ENU 1 m x,
    /// 2 m y, 3 m z, heading 0.
    #[test]
    fn a_ned_setpoint_lands_in_enu() {
        let [x, y, z, yaw] = setpoint_enu(
            1,
            0b1011_1111_1000,
            [2.0, 1.0, -3.0],
            std::f32::consts::FRAC_PI_2,
        )
        .expect("valid");
        assert_eq!([x, y, z], [1.0, 2.0, 3.0]);
        assert!(yaw.abs() < 1e-7, "{yaw}");
        let [.., yaw] = setpoint_enu(1, 1024 | 0b11_1111_1000, [0.0; 3], 0.0).expect("valid");
        assert!(yaw.is_nan());
        assert!(setpoint_enu(8, 0, [0.0; 3], 0.0).is_err());
        assert!(setpoint_enu(1, 0b111, [0.0; 3], 0.0).is_err());
        assert!(setpoint_enu(1, 0, [f32::NAN, 0.0, 0.0], 0.0).is_err());
        assert!(setpoint_enu(1, 0, [0.0, 0.0, 2e4], 0.0).is_err());
    }

    #[test]
    fn commands_ask_their_requests_and_modes_round_trip() {
        let p = |a: f64, b: f64, c: f64| [a, b, c, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(
            ask(cmd::ARM_DISARM, p(1.0, 0.0, 0.0), 0.0).map(|a| match a {
                Ask::Request(k, _) => k,
                Ask::Offboard | Ask::Mission | Ask::Manual(_) => 99,
            }),
            Ok(request_kind::ARM)
        );
        assert!(ask(cmd::ARM_DISARM, p(2.0, 0.0, 0.0), 0.0).is_err());
        // A take-off to 489 m AMSL from a home at 488 m: 1 m.
        let mut t = [0.0; 7];
        t[6] = 489.0;
        match ask(cmd::TAKEOFF, t, 488.0) {
            Ok(Ask::Request(k, q)) => assert_eq!((k, q[0]), (request_kind::TAKEOFF, 1.0)),
            other => panic!("{other:?}"),
        }
        assert_eq!(
            ask(cmd::DO_SET_MODE, p(1.0, 6.0, 0.0), 0.0),
            Ok(Ask::Offboard)
        );
        // MANUAL and ALTCTL: seed 003's manual and single-axis modes; POSCTL is not flown.
        assert_eq!(
            ask(cmd::DO_SET_MODE, p(1.0, 1.0, 0.0), 0.0),
            Ok(Ask::Manual(0.0))
        );
        assert_eq!(
            ask(cmd::DO_SET_MODE, p(1.0, 2.0, 0.0), 0.0),
            Ok(Ask::Manual(1.0))
        );
        assert_eq!(
            custom_mode(command_mode::MANUAL),
            px4::custom(px4::MANUAL, 0)
        );
        assert_eq!(
            custom_mode(command_mode::ATTITUDE),
            px4::custom(px4::ALTCTL, 0)
        );
        assert!(ask(cmd::DO_SET_MODE, p(1.0, 3.0, 0.0), 0.0).is_err());
        assert!(ask(cmd::DO_SET_MODE, p(0.0, 4.0, 3.0), 0.0).is_err());
        // The mode each request's mode presents as asks that request again.
        for (mode, kind) in [
            (command_mode::HOLD, request_kind::HOLD),
            (command_mode::LAND, request_kind::LAND),
            (command_mode::RETURN, request_kind::RETURN),
            (command_mode::TAKEOFF, request_kind::TAKEOFF),
        ] {
            let c = custom_mode(mode);
            let (main, sub) = ((c >> 16) & 0xFF, c >> 24);
            match ask(cmd::DO_SET_MODE, p(1.0, main as f64, sub as f64), 0.0) {
                Ok(Ask::Request(k, _)) => assert_eq!(k, kind, "mode {mode}"),
                other => panic!("mode {mode}: {other:?}"),
            }
        }
        assert_eq!(
            custom_mode(command_mode::MISSION),
            super::super::telemetry::PX4_AUTO_MISSION
        );
    }
}

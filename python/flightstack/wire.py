"""The flightstack wire types as ctypes structures, and the topic table.

Generated from the Rust types of `ipc-types` by `launcher python-types`: do not edit.
Each structure has the memory layout of its Rust type (`#[repr(C)]`, no padding), so
its bytes are a message's shared-memory bytes, and a recording's CDR payload after
the 4-byte encapsulation header.
"""

import ctypes


class Header(ctypes.Structure):
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("sim_time_ns", ctypes.c_uint64),
        ("source_sim_time_ns", ctypes.c_uint64),
        ("wall_publish_ns", ctypes.c_uint64),
    ]

class Truth(ctypes.Structure):
    """`fs.plant.Truth.v2`, 360 bytes."""

    _fields_ = [
        ("header", Header),
        ("pos_g_m", (ctypes.c_double) * 3),
        ("euler_rad", (ctypes.c_double) * 3),
        ("vel_g_mps", (ctypes.c_double) * 3),
        ("omega_b_radps", (ctypes.c_double) * 3),
        ("quat_gb", (ctypes.c_double) * 4),
        ("spin_radps", (ctypes.c_double) * 4),
        ("tilt_eps_rad", (ctypes.c_double) * 4),
        ("tilt_eta_rad", (ctypes.c_double) * 4),
        ("force_b_n", (ctypes.c_double) * 3),
        ("torque_b_nm", (ctypes.c_double) * 3),
        ("clamp_count", ctypes.c_uint64),
        ("late_commands", ctypes.c_uint64),
        ("clamped_mask", ctypes.c_uint32),
        ("ground_contact", ctypes.c_uint32),
        ("rotor_thrust_n", (ctypes.c_double) * 4),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.plant.Truth.v2"

class Imu(ctypes.Structure):
    """`fs.plant.Imu.v1`, 80 bytes."""

    _fields_ = [
        ("header", Header),
        ("gyro_radps", (ctypes.c_double) * 3),
        ("accel_mps2", (ctypes.c_double) * 3),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.plant.Imu.v1"

class Mocap(ctypes.Structure):
    """`fs.plant.Mocap.v1`, 88 bytes."""

    _fields_ = [
        ("header", Header),
        ("pos_g_m", (ctypes.c_double) * 3),
        ("quat_gb", (ctypes.c_double) * 4),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.plant.Mocap.v1"

class Range(ctypes.Structure):
    """`fs.plant.Range.v1`, 48 bytes."""

    _fields_ = [
        ("header", Header),
        ("distance_m", ctypes.c_double),
        ("valid", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.plant.Range.v1"

class Esc(ctypes.Structure):
    """`fs.plant.Esc.v2`, 160 bytes."""

    _fields_ = [
        ("header", Header),
        ("spin_radps", (ctypes.c_double) * 4),
        ("tilt_eps_rad", (ctypes.c_double) * 4),
        ("tilt_eta_rad", (ctypes.c_double) * 4),
        ("thrust_n", (ctypes.c_double) * 4),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.plant.Esc.v2"

class Hops(ctypes.Structure):
    """`fs.estimator.Hops.v1`, 296 bytes."""

    _fields_ = [
        ("header", Header),
        ("iceoryx2_count", ctypes.c_uint32),
        ("uds_count", ctypes.c_uint32),
        ("iceoryx2_ns", (ctypes.c_uint32) * 32),
        ("uds_ns", (ctypes.c_uint32) * 32),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.estimator.Hops.v1"

class EstimatedState(ctypes.Structure):
    """`fs.estimator.State.v2`, 264 bytes."""

    _fields_ = [
        ("header", Header),
        ("x", (ctypes.c_double) * 12),
        ("quat_gb", (ctypes.c_double) * 4),
        ("variance", (ctypes.c_double) * 12),
        ("health", ctypes.c_uint32),
        ("mode", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.estimator.State.v2"

class Setpoint(ctypes.Structure):
    """`fs.commander.Setpoint.v1`, 96 bytes."""

    _fields_ = [
        ("header", Header),
        ("valid_from_ns", ctypes.c_uint64),
        ("pos_g_m", (ctypes.c_double) * 3),
        ("euler_rad", (ctypes.c_double) * 3),
        ("index", ctypes.c_uint32),
        ("count", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.commander.Setpoint.v1"

class Wrench(ctypes.Structure):
    """`fs.controller.Wrench.v1`, 88 bytes."""

    _fields_ = [
        ("header", Header),
        ("force_b_n", (ctypes.c_double) * 3),
        ("torque_b_nm", (ctypes.c_double) * 3),
        ("setpoint_index", ctypes.c_uint32),
        ("mode", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.controller.Wrench.v1"

class Actuators(ctypes.Structure):
    """`fs.mixer.Actuators.v3`, 432 bytes."""

    _fields_ = [
        ("header", Header),
        ("spin_radps", (ctypes.c_double) * 4),
        ("tilt_eps_rad", (ctypes.c_double) * 4),
        ("tilt_eta_rad", (ctypes.c_double) * 4),
        ("demand_spin_radps", (ctypes.c_double) * 4),
        ("demand_eps_rad", (ctypes.c_double) * 4),
        ("demand_eta_rad", (ctypes.c_double) * 4),
        ("force_b_n", (ctypes.c_double) * 3),
        ("torque_b_nm", (ctypes.c_double) * 3),
        ("demand_force_b_n", (ctypes.c_double) * 3),
        ("demand_torque_b_nm", (ctypes.c_double) * 3),
        ("saturation", ctypes.c_uint32),
        ("alloc_method", ctypes.c_uint32),
        ("qp_solves", ctypes.c_uint32),
        ("failsafe", ctypes.c_uint32),
        ("motor_input", (ctypes.c_double) * 4),
        ("thrust_n", (ctypes.c_double) * 4),
        ("demand_thrust_n", (ctypes.c_double) * 4),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.mixer.Actuators.v3"

class RunControl(ctypes.Structure):
    """`fs.launcher.RunControl.v1`, 40 bytes."""

    _fields_ = [
        ("header", Header),
        ("command", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.launcher.RunControl.v1"

class Plan(ctypes.Structure):
    """`fs.guidance.Plan.v3`, 7808 bytes."""

    _fields_ = [
        ("header", Header),
        ("start_ns", ctypes.c_uint64),
        ("sample_ns", ctypes.c_uint64),
        ("solve_ns", ctypes.c_uint64),
        ("prepare_ns", ctypes.c_uint64),
        ("cost", ctypes.c_double),
        ("kkt", ctypes.c_double),
        ("violation", ctypes.c_double),
        ("intersample_spin_radps", ctypes.c_double),
        ("horizon", ctypes.c_uint32),
        ("status", ctypes.c_uint32),
        ("iterations", ctypes.c_uint32),
        ("qp_iterations", ctypes.c_uint32),
        ("method", ctypes.c_uint32),
        ("deadline_missed", ctypes.c_uint32),
        ("target", ctypes.c_uint32),
        ("reason", ctypes.c_uint32),
        ("y_bar", ((ctypes.c_double) * 6) * 32),
        ("x_pred", ((ctypes.c_double) * 12) * 32),
        ("spin_radps", ((ctypes.c_double) * 4) * 32),
        ("eps_rad", ((ctypes.c_double) * 4) * 32),
        ("eta_rad", ((ctypes.c_double) * 4) * 32),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.guidance.Plan.v3"

class Event(ctypes.Structure):
    """`fs.launcher.Event.v1`, 152 bytes."""

    _fields_ = [
        ("header", Header),
        ("kind", ctypes.c_uint32),
        ("value", ctypes.c_uint32),
        ("service", (ctypes.c_uint8) * 16),
        ("detail", (ctypes.c_uint8) * 96),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.launcher.Event.v1"

class Battery(ctypes.Structure):
    """`fs.plant.Battery.v1`, 64 bytes."""

    _fields_ = [
        ("header", Header),
        ("voltage_v", ctypes.c_double),
        ("current_a", ctypes.c_double),
        ("used_ah", ctypes.c_double),
        ("open_circuit_v", ctypes.c_double),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.plant.Battery.v1"

class Reference(ctypes.Structure):
    """`fs.commander.Reference.v1`, 272 bytes."""

    _fields_ = [
        ("header", Header),
        ("pos_g_m", (ctypes.c_double) * 3),
        ("vel_g_mps", (ctypes.c_double) * 3),
        ("acc_g_mps2", (ctypes.c_double) * 3),
        ("jerk_g_mps3", (ctypes.c_double) * 3),
        ("snap_g_mps4", (ctypes.c_double) * 3),
        ("heading", (ctypes.c_double) * 3),
        ("quat_gb", (ctypes.c_double) * 4),
        ("omega_b_radps", (ctypes.c_double) * 3),
        ("omega_dot_b_radps2", (ctypes.c_double) * 3),
        ("thrust_mps2", ctypes.c_double),
        ("thrust_cmd_mps2", ctypes.c_double),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.commander.Reference.v1"

class Check(ctypes.Structure):
    """`fs.commander.Check.v1`, 48 bytes."""

    _fields_ = [
        ("header", Header),
        ("count", ctypes.c_uint64),
        ("sent", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.commander.Check.v1"

class MavlinkFrame(ctypes.Structure):
    """`fs.mavlink.Frame.v1`, 328 bytes."""

    _fields_ = [
        ("header", Header),
        ("direction", ctypes.c_uint32),
        ("outcome", ctypes.c_uint32),
        ("msg_id", ctypes.c_uint32),
        ("len", ctypes.c_uint32),
        ("bytes", (ctypes.c_uint8) * 280),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.mavlink.Frame.v1"

class Request(ctypes.Structure):
    """`fs.commander.Request.v1`, 104 bytes."""

    _fields_ = [
        ("header", Header),
        ("source", ctypes.c_uint32),
        ("seq", ctypes.c_uint32),
        ("kind", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("params", (ctypes.c_double) * 7),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.commander.Request.v1"

class Decision(ctypes.Structure):
    """`fs.commander.Decision.v2`, 88 bytes."""

    _fields_ = [
        ("header", Header),
        ("source", ctypes.c_uint32),
        ("seq", ctypes.c_uint32),
        ("kind", ctypes.c_uint32),
        ("refusal", ctypes.c_uint32),
        ("valid_from_ns", ctypes.c_uint64),
        ("holder", ctypes.c_uint32),
        ("armed", ctypes.c_uint32),
        ("mode", ctypes.c_uint32),
        ("target_seq", ctypes.c_uint32),
        ("mission_count", ctypes.c_uint32),
        ("mission_current", ctypes.c_uint32),
        ("mission_reached", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.commander.Decision.v2"

class Target(ctypes.Structure):
    """`fs.commander.Target.v2`, 136 bytes."""

    _fields_ = [
        ("header", Header),
        ("valid_from_ns", ctypes.c_uint64),
        ("pos_g_m", (ctypes.c_double) * 3),
        ("yaw_rad", ctypes.c_double),
        ("speed_mps", ctypes.c_double),
        ("kind", ctypes.c_uint32),
        ("seq", ctypes.c_uint32),
        ("roll_rad", ctypes.c_double),
        ("pitch_rad", ctypes.c_double),
        ("throttle_pct", (ctypes.c_double) * 4),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.commander.Target.v2"

class Param(ctypes.Structure):
    """`fs.commander.Param.v1`, 56 bytes."""

    _fields_ = [
        ("header", Header),
        ("valid_from_ns", ctypes.c_uint64),
        ("value", ctypes.c_double),
        ("gain", ctypes.c_uint32),
        ("seq", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.commander.Param.v1"

class LoadCell(ctypes.Structure):
    """`fs.plant.LoadCell.v1`, 96 bytes."""

    _fields_ = [
        ("header", Header),
        ("force_n", (ctypes.c_double) * 3),
        ("torque_nm", (ctypes.c_double) * 3),
        ("supply_v", ctypes.c_double),
        ("rotor", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.plant.LoadCell.v1"

class Health(ctypes.Structure):
    """`fs.health.Health.v2`, 128 bytes."""

    _fields_ = [
        ("header", Header),
        ("state", ctypes.c_uint32),
        ("pid", ctypes.c_uint32),
        ("steps", ctypes.c_uint64),
        ("rejected_inputs", ctypes.c_uint64),
        ("deadline_misses", ctypes.c_uint64),
        ("limit_events", ctypes.c_uint64),
        ("step_wall_ns_total", ctypes.c_uint64),
        ("step_wall_ns_max", ctypes.c_uint64),
        ("extra", ctypes.c_uint64),
        ("inputs_connected", ctypes.c_uint32),
        ("inputs_expected", ctypes.c_uint32),
        ("reason", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("service", (ctypes.c_uint8) * 16),
    ]

    @staticmethod
    def type_name():
        """The iceoryx2 type name, as every process of the stack gives it."""
        return "fs.health.Health.v2"


# The wire types by iceoryx2 type name, with their sizes in bytes.
TYPES = {
    "fs.plant.Truth.v2": (Truth, 360),
    "fs.plant.Imu.v1": (Imu, 80),
    "fs.plant.Mocap.v1": (Mocap, 88),
    "fs.plant.Range.v1": (Range, 48),
    "fs.plant.Esc.v2": (Esc, 160),
    "fs.estimator.Hops.v1": (Hops, 296),
    "fs.estimator.State.v2": (EstimatedState, 264),
    "fs.commander.Setpoint.v1": (Setpoint, 96),
    "fs.controller.Wrench.v1": (Wrench, 88),
    "fs.mixer.Actuators.v3": (Actuators, 432),
    "fs.launcher.RunControl.v1": (RunControl, 40),
    "fs.guidance.Plan.v3": (Plan, 7808),
    "fs.launcher.Event.v1": (Event, 152),
    "fs.plant.Battery.v1": (Battery, 64),
    "fs.commander.Reference.v1": (Reference, 272),
    "fs.commander.Check.v1": (Check, 48),
    "fs.mavlink.Frame.v1": (MavlinkFrame, 328),
    "fs.commander.Request.v1": (Request, 104),
    "fs.commander.Decision.v2": (Decision, 88),
    "fs.commander.Target.v2": (Target, 136),
    "fs.commander.Param.v1": (Param, 56),
    "fs.plant.LoadCell.v1": (LoadCell, 96),
    "fs.health.Health.v2": (Health, 128),
}

# The topics of a run (`ipc_types::visit_topics`): path -> iceoryx2 type name.
# Service `flightstack/<run-id>/<path>`, config prefix `fs_<run-id>_`.
TOPICS = {
    "plant/truth": "fs.plant.Truth.v2",
    "plant/imu": "fs.plant.Imu.v1",
    "plant/mocap": "fs.plant.Mocap.v1",
    "plant/range": "fs.plant.Range.v1",
    "plant/esc": "fs.plant.Esc.v2",
    "estimator/hops": "fs.estimator.Hops.v1",
    "estimator/state": "fs.estimator.State.v2",
    "commander/setpoint": "fs.commander.Setpoint.v1",
    "controller/wrench": "fs.controller.Wrench.v1",
    "mixer/actuators": "fs.mixer.Actuators.v3",
    "launcher/control": "fs.launcher.RunControl.v1",
    "guidance/plan": "fs.guidance.Plan.v3",
    "launcher/events": "fs.launcher.Event.v1",
    "plant/battery": "fs.plant.Battery.v1",
    "commander/reference": "fs.commander.Reference.v1",
    "commander/check": "fs.commander.Check.v1",
    "mavlink/frames": "fs.mavlink.Frame.v1",
    "commander/request": "fs.commander.Request.v1",
    "commander/decision": "fs.commander.Decision.v2",
    "commander/target": "fs.commander.Target.v2",
    "commander/param": "fs.commander.Param.v1",
    "plant/load-cell": "fs.plant.LoadCell.v1",
    "health/plant": "fs.health.Health.v2",
    "health/estimator": "fs.health.Health.v2",
    "health/guidance": "fs.health.Health.v2",
    "health/controller": "fs.health.Health.v2",
    "health/mixer": "fs.health.Health.v2",
    "health/mavlink": "fs.health.Health.v2",
    "health/bridge": "fs.health.Health.v2",
    "health/recorder": "fs.health.Health.v2",
}

# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
float64[3] force_b_n
float64[3] torque_b_nm
uint32 setpoint_index
uint32 mode

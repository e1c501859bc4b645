# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
float64[3] force_n
float64[3] torque_nm
float64 supply_v
uint32 rotor
uint32 reserved

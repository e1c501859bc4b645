# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
float64[4] spin_radps
float64[4] tilt_eps_rad
float64[4] tilt_eta_rad
float64[4] demand_spin_radps
float64[4] demand_eps_rad
float64[4] demand_eta_rad
float64[3] force_b_n
float64[3] torque_b_nm
float64[3] demand_force_b_n
float64[3] demand_torque_b_nm
uint32 saturation
uint32 alloc_method
uint32 qp_solves
uint32 failsafe
float64[4] motor_input
float64[4] thrust_n
float64[4] demand_thrust_n

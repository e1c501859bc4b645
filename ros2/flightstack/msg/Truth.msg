# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
float64[3] pos_g_m
float64[3] euler_rad
float64[3] vel_g_mps
float64[3] omega_b_radps
float64[4] quat_gb
float64[4] spin_radps
float64[4] tilt_eps_rad
float64[4] tilt_eta_rad
float64[3] force_b_n
float64[3] torque_b_nm
uint64 clamp_count
uint64 late_commands
uint32 clamped_mask
uint32 ground_contact
float64[4] rotor_thrust_n

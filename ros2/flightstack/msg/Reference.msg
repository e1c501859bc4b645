# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
float64[3] pos_g_m
float64[3] vel_g_mps
float64[3] acc_g_mps2
float64[3] jerk_g_mps3
float64[3] snap_g_mps4
float64[3] heading
float64[4] quat_gb
float64[3] omega_b_radps
float64[3] omega_dot_b_radps2
float64 thrust_mps2
float64 thrust_cmd_mps2

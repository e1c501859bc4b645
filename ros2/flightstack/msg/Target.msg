# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
uint64 valid_from_ns
float64[3] pos_g_m
float64 yaw_rad
float64 speed_mps
uint32 kind
uint32 seq
float64 roll_rad
float64 pitch_rad
float64[4] throttle_pct

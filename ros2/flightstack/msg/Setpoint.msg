# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
uint64 valid_from_ns
float64[3] pos_g_m
float64[3] euler_rad
uint32 index
uint32 count

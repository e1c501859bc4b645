# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
float64[3] pos_g_m
float64[4] quat_gb

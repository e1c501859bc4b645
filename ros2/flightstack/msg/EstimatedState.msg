# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
float64[12] x
float64[4] quat_gb
float64[12] variance
uint32 health
uint32 mode

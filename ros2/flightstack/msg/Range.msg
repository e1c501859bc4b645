# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
float64 distance_m
uint32 valid
uint32 reserved

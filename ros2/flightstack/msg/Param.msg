# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
uint64 valid_from_ns
float64 value
uint32 gain
uint32 seq

# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
uint32 source
uint32 seq
uint32 kind
uint32 reserved
float64[7] params

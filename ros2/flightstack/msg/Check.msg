# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
uint64 count
uint32 sent
uint32 reserved

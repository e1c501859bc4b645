# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
uint32 command
uint32 reserved

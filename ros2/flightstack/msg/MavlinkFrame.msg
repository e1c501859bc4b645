# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
uint32 direction
uint32 outcome
uint32 msg_id
uint32 len
uint8[280] bytes

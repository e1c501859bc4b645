# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
uint32 kind
uint32 value
uint8[16] service
uint8[96] detail

# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
uint32 source
uint32 seq
uint32 kind
uint32 refusal
uint64 valid_from_ns
uint32 holder
uint32 armed
uint32 mode
uint32 target_seq
uint32 mission_count
uint32 mission_current
uint32 mission_reached
uint32 reserved

# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
uint32 state
uint32 pid
uint64 steps
uint64 rejected_inputs
uint64 deadline_misses
uint64 limit_events
uint64 step_wall_ns_total
uint64 step_wall_ns_max
uint64 extra
uint32 inputs_connected
uint32 inputs_expected
uint32 reason
uint32 reserved
uint8[16] service

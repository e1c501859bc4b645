# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
uint32 iceoryx2_count
uint32 uds_count
uint32[32] iceoryx2_ns
uint32[32] uds_ns

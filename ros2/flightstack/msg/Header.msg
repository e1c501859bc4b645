# Generated from ipc-types by `launcher ros2-package`: do not edit.

uint64 seq
uint64 sim_time_ns
uint64 source_sim_time_ns
uint64 wall_publish_ns

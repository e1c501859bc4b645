# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
float64 voltage_v
float64 current_a
float64 used_ah
float64 open_circuit_v

# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
float64[3] gyro_radps
float64[3] accel_mps2

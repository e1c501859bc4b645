# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
float64[4] spin_radps
float64[4] tilt_eps_rad
float64[4] tilt_eta_rad
float64[4] thrust_n

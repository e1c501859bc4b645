# Generated from ipc-types by `launcher ros2-package`: do not edit.

flightstack/Header header
uint64 start_ns
uint64 sample_ns
uint64 solve_ns
uint64 prepare_ns
float64 cost
float64 kkt
float64 violation
float64 intersample_spin_radps
uint32 horizon
uint32 status
uint32 iterations
uint32 qp_iterations
uint32 method
uint32 deadline_missed
uint32 target
uint32 reason
# y_bar: [32][6], row-major
float64[192] y_bar
# x_pred: [32][12], row-major
float64[384] x_pred
# spin_radps: [32][4], row-major
float64[128] spin_radps
# eps_rad: [32][4], row-major
float64[128] eps_rad
# eta_rad: [32][4], row-major
float64[128] eta_rad

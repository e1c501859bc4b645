"""Seed 003's complementary filter as a Python service, in place of the stack's estimator:
roll and pitch blended from the gyro's integration and the accelerometer's angles, yaw by
the gyro alone, altitude from the range sensor, on the "+" quadcopter.

    [external.estimator]
    command = ["python3", "../python/examples/complementary.py"]

phi <- a (phi + phi_dot dt) + (1 - a) phi_acc,   a = tau / (tau + dt)
phi_acc = atan2(f_y, f_z),   theta_acc = atan2(-f_x, sqrt(f_y^2 + f_z^2))
(phi_dot, theta_dot, psi_dot) = W^-1 omega,   z = d cos(phi) cos(theta)

The angles are the paper's Z-Y-X; the estimate carries the stack's 1-2-3 angles of the same
rotation and its quaternion. One estimate per IMU sample, so a lockstep run stays
deterministic.
"""

import math

import numpy as np

import flightstack

svc = flightstack.Service("estimator")
sc = svc.scenario
if sc["estimator"]["mode"] != "complementary":
    raise SystemExit("complementary.py is the estimator of [estimator] mode = \"complementary\"")
tau = sc["estimator"]["complementary_tau_s"]
g = sc["vehicle"]["gravity_mps2"]
calibrate_until = sc["estimator"]["calibration_ns"]

imu = svc.subscribe("plant/imu")
ranges = svc.subscribe("plant/range")
state = svc.publisher("estimator/state")
# The timing probe's topic: every estimator has it (a recorder waits for each of a run's
# topics); this one sends nothing on it.
hops = svc.publisher("estimator/hops")


def matrix_123(phi, theta, psi):
    """The body-to-ground rotation of the 1-2-3 angles (the transpose of D^{b/g})."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    d = np.array(
        [
            [ct * cp, cf * sp + sf * st * cp, sf * sp - cf * st * cp],
            [-ct * sp, cf * cp - sf * st * sp, sf * cp + cf * st * sp],
            [st, -sf * ct, cf * ct],
        ]
    )
    return d.T


def zyx_of(r):
    """The Z-Y-X angles of rotation r = R_z(psi) R_y(theta) R_x(phi)."""
    return np.array(
        [
            math.atan2(r[2, 1], r[2, 2]),
            math.asin(max(-1.0, min(1.0, -r[2, 0]))),
            math.atan2(r[1, 0], r[0, 0]),
        ]
    )


def matrix_zyx(phi, theta, psi):
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    return np.array(
        [
            [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
            [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
            [-st, ct * sf, ct * cf],
        ]
    )


def angles_123(r):
    """The 1-2-3 angles of a body-to-ground rotation r (D^{b/g} = r^T)."""
    d = r.T
    return (
        math.atan2(-d[2, 1], d[2, 2]),
        math.asin(max(-1.0, min(1.0, d[2, 0]))),
        math.atan2(-d[1, 0], d[0, 0]),
    )


def quaternion(r):
    """The unit quaternion (w, x, y, z) of rotation r, w >= 0."""
    w = math.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1.0 + r[0, 0] - r[1, 1] - r[2, 2])) / 2, r[2, 1] - r[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - r[0, 0] + r[1, 1] - r[2, 2])) / 2, r[0, 2] - r[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - r[0, 0] - r[1, 1] + r[2, 2])) / 2, r[1, 0] - r[0, 1])
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


def wrap(a):
    w = math.fmod(a, 2 * math.pi)
    return w - 2 * math.pi if w > math.pi else w + 2 * math.pi if w <= -math.pi else w


x0 = sc["initial"]
euler = zyx_of(matrix_123(*x0[3:6]))  # Z-Y-X
start_yaw = euler[2]
z, vz = x0[2], 0.0
last_t, last_range = None, None
gyro_sum, accel_sum, samples, offsets = np.zeros(3), np.zeros(3), 0, None
FREE = np.finfo(float).max

for m in svc.each(imu):
    t = int(m.header.sim_time_ns)
    gyro, accel = np.array(m.gyro_radps), np.array(m.accel_mps2)
    if not (np.all(np.isfinite(gyro)) and np.all(np.isfinite(accel))
            and np.all(np.abs(gyro) < 1e3) and np.all(np.abs(accel) < 1e3)):
        svc.rejected()
        continue
    dt = 0.0 if last_t is None else (t - last_t) * 1e-9
    last_t = t
    # Seed 003's calibration at rest: the IMU's mean taken off every later sample.
    if calibrate_until and offsets is None:
        if t < calibrate_until:
            gyro_sum, accel_sum, samples = gyro_sum + gyro, accel_sum + accel, samples + 1
        else:
            n = max(samples, 1)
            offsets = (gyro_sum / n, accel_sum / n - np.array([0.0, 0.0, g]))
            euler = np.array([0.0, 0.0, start_yaw])
    if offsets is not None:
        gyro, accel = gyro - offsets[0], accel - offsets[1]
    # The blend.
    sf, cf = math.sin(euler[0]), math.cos(euler[0])
    tt, ct = math.tan(euler[1]), math.cos(euler[1])
    w_inv = np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])
    predicted = euler + (w_inv @ gyro) * dt
    a = tau / (tau + dt)
    fx, fy, fz = accel
    if np.linalg.norm(accel) > 1e-3:
        euler[0] = a * predicted[0] + (1 - a) * math.atan2(fy, fz)
        euler[1] = a * predicted[1] + (1 - a) * math.atan2(-fx, math.hypot(fy, fz))
    else:
        euler[0], euler[1] = predicted[0], predicted[1]
    euler[2] = wrap(predicted[2])
    # Altitude from the range samples of this tick, its rate by a 0.1 s filtered difference.
    for r in ranges.take_all():
        if not math.isfinite(r.distance_m) or r.valid != 1:
            continue
        tr = int(r.header.sim_time_ns)
        zr = r.distance_m * math.cos(euler[0]) * math.cos(euler[1])
        if last_range is not None and tr > last_range[0]:
            dtr = (tr - last_range[0]) * 1e-9
            vz += dtr / (0.1 + dtr) * ((zr - last_range[1]) / dtr - vz)
        last_range, z = (tr, zr), zr
    rot = matrix_zyx(*euler)
    e = angles_123(rot)
    out = state.message()
    out.x = [0.0, 0.0, z, e[0], e[1], e[2], 0.0, 0.0, vz, *gyro]
    out.quat_gb = quaternion(rot)
    out.variance = [FREE, FREE, 0, 0, 0, 0, FREE, FREE, 0, 0, 0, 0]
    out.mode = 2  # ipc_types::estimator_mode::COMPLEMENTARY
    state.send(out, t, t)

"""Seed 000's PD flight control (29)-(30) as a Python service, in place of the stack's
controller: the tilt-quad's wrench from each estimate, toward the mission's setpoint or,
with the guidance, the plan in force.

    [external.controller]
    command = ["python3", "../python/examples/pd_controller.py"]

(29)  tau   = J [k1 (alpha_bar - alpha) - k2 omega] + omega x (J omega)
(30)  f_g   = m [k3 (r_bar - r) - k4 v + g e3],   f_b = D^{b/g}(alpha) f_g

alpha = (phi, theta, psi) are the Euler angles 1-2-3 of the paper; D^{b/g} the attitude
matrix of its (3). In lockstep each tick waits for the plan of the sample due (as the Rust
controller does), so the flight is the same on every run.
"""

import math

import numpy as np

import flightstack

svc = flightstack.Service("controller")
sc = svc.scenario
v = sc["vehicle"]
if v["kind"] != "tilt-quad":
    raise SystemExit(f"pd_controller.py flies seed 000's tilt-quad, not a {v['kind']}")
mass, g = v["mass_kg"], v["gravity_mps2"]
J = np.array(v["inertia_kgm2"])
k1, k2, k3, k4 = (sc["gains"][k] for k in ("k1", "k2", "k3", "k4"))
guidance = sc["guidance"]
G = np.array([0.0, 0.0, g])

state = svc.subscribe("estimator/state")
setpoints = svc.subscribe("commander/setpoint")
plans = svc.subscribe("guidance/plan") if guidance else None
wrench = svc.publisher("controller/wrench")
NO_PLAN = flightstack._native.PLAN_NO_PLAN


def wrap(a):
    """An angle in (-pi, pi], as the Rust `wrap_angle`."""
    w = math.fmod(a, 2 * math.pi)
    if w > math.pi:
        w -= 2 * math.pi
    elif w <= -math.pi:
        w += 2 * math.pi
    return w


def attitude_matrix(phi, theta, psi):
    """D^{b/g} of the angles 1-2-3, eq. (3)."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    return np.array(
        [
            [ct * cp, cf * sp + sf * st * cp, sf * sp - cf * st * cp],
            [-ct * sp, cf * cp - sf * st * sp, sf * cp + cf * st * sp],
            [st, -sf * ct, cf * ct],
        ]
    )


def pd(x, pos_bar, euler_bar):
    """(29)-(30): body force and torque."""
    r, e, vel, w = x[0:3], x[3:6], x[6:9], x[9:12]
    d_e = euler_bar - e
    att_err = np.array([wrap(d_e[0]), wrap(d_e[1]), wrap(d_e[2])])
    jw = J * w
    # omega x (J omega), written out (np.cross costs 20 us on 3-vectors).
    gyro = np.array(
        [w[1] * jw[2] - w[2] * jw[1], w[2] * jw[0] - w[0] * jw[2], w[0] * jw[1] - w[1] * jw[0]]
    )
    torque = (att_err * k1 - w * k2) * J + gyro
    f_g = ((pos_bar - r) * k3 - vel * k4 + G) * mass
    d = attitude_matrix(e[0], e[1], e[2])
    f_b = d[:, 0] * f_g[0] + d[:, 1] * f_g[1] + d[:, 2] * f_g[2]
    return f_b, torque


mission = {}  # index -> (valid from, position, angles)
follower = []  # the newest plans, oldest first
plan_hold = None  # a plan's hold: its last commanded position, level
hold = None  # before any setpoint: the first estimated position, level
skipped = -1  # the newest sample whose plan came and was refused


def take_plans():
    global skipped
    for p in plans.take_all():
        n = int(p.horizon)
        ok = p.status != NO_PLAN and 1 <= n and p.sample_ns > 0
        ok = ok and bool(np.all(np.isfinite(p.y_bar[:n]) & (np.abs(p.y_bar[:n]) < 1e6)))
        if ok:
            follower.append(p)
            follower.sort(key=lambda q: int(q.header.sim_time_ns))
            del follower[:-4]
        else:
            skipped = max(skipped, int(p.header.sim_time_ns))


def has_sample(t_k):
    return (follower and int(follower[-1].header.sim_time_ns) >= t_k) or skipped >= t_k


def plan_command(t):
    """The plan in force at t: (mode, position, angles), or None before any."""
    global plan_hold
    p = next((q for q in reversed(follower) if int(q.start_ns) <= t), None)
    if p is None:
        return None
    j = (t - int(p.header.sim_time_ns)) // int(p.sample_ns)
    n = int(p.horizon)
    if j < n:
        y = p.y_bar[j]
        plan_hold = (np.array(y[0:3]), np.array([0.0, 0.0, y[5]]))
        mode = flightstack._native.MODE_NOMINAL if j <= 1 else flightstack._native.MODE_STALE_PLAN
        return mode, np.array(y[0:3]), np.array(y[3:6])
    if plan_hold is None:
        y = p.y_bar[n - 1]
        plan_hold = (np.array(y[0:3]), np.array([0.0, 0.0, y[5]]))
    return flightstack._native.MODE_HOLD, plan_hold[0], plan_hold[1]


# The hot path reads and writes fields by key (m["x"]): a record's attribute (m.x) is
# slower by microseconds, which a 1 kHz loop in Python feels.
for s in svc.each(state):
    t = state.sim_time_ns
    x = np.array(s["x"])
    for sp in setpoints.take_all():
        mission[int(sp["index"])] = (
            int(sp["valid_from_ns"]),
            np.array(sp["pos_g_m"]),
            np.array(sp["euler_rad"]),
        )
    if not (np.all(np.isfinite(x)) and abs(x[4]) < 1.4):
        svc.rejected()
        continue
    command = None
    if plans is not None:
        # Lockstep: the plan of the latest sample due must be in before this tick.
        due = None
        if svc.lockstep and t >= guidance["delay_ns"]:
            due = (t - guidance["delay_ns"]) // guidance["sample_time_ns"] * guidance["sample_time_ns"]
        take_plans()
        while due is not None and not has_sample(due) and not svc.stopping():
            if plans.publishers() == 0:
                break
            plans.wait(0.01)
            take_plans()
        command = plan_command(t)
    index = 0xFFFFFFFF
    if command is None:
        due_items = [(tf, i) for i, (tf, _, _) in mission.items() if tf <= t]
        if due_items:
            _, index = max(due_items)
            _, pos_bar, euler_bar = mission[index]
            command = (flightstack._native.MODE_NOMINAL, pos_bar, euler_bar)
        else:
            if hold is None:
                hold = (x[0:3].copy(), np.array([0.0, 0.0, x[5]]))
            command = (flightstack._native.MODE_HOLD, hold[0], hold[1])
    mode, pos_bar, euler_bar = command
    f_b, torque = pd(x, pos_bar, euler_bar)
    w = wrench.message()
    w["force_b_n"] = f_b
    w["torque_b_nm"] = torque
    w["setpoint_index"] = index
    w["mode"] = mode
    wrench.send(w, t, int(s["header"]["source_sim_time_ns"]))

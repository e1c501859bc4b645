"""A ground station written with pymavlink that flies the vehicle, as a user would: it
beats at 2 Hz, asks for a take-off before arming (refused), arms, takes off to 1 m, flies an
offboard square of 1 m sides by SET_POSITION_TARGET_LOCAL_NED, lands, and waits for the
vehicle to disarm itself on the ground. It prints one JSON line: each step's ACK, the
refusal's STATUSTEXT, and the time each step took.

With `--mission` it flies a mission instead, by MAVLink's mission protocol: an upload with
an item the vehicle does not fly (refused), then a take-off, a waypoint 1 m north held for
1.5 s, a speed,
a waypoint at north 1 m east 1 m (local NED), and a landing 1 m east; the mission downloaded
again, armed, started, each item's MISSION_ITEM_REACHED and the landing awaited.

With `--altitudes` it flies seed 003's "+" quad (no position loop) through a mission of
altitude items: a take-off to 0.6 m, a loiter (NAV_LOITER_TIME at latitude and longitude 0:
where the vehicle is) at 1.0 m for 2 s, one at 0.5 m for 1 s, a landing; a waypoint with a
position refused.

With `--gains` it retunes seed 000's PD law in flight by the parameter protocol: taken off
to 1 m, the list read (every gain under its name), the cruise speed raised so a setpoint is
a step, PD_K3 = PD_K4 = 4 set (a critically damped 2 rad/s position loop), an offboard step
0.5 m north held 4 s, the paper's gains set back, the step back, a landing.

With `--manual` it flies seed 003's "+" quad as the paper's GUI did, by MANUAL_CONTROL
sticks streamed at 20 Hz: MANUAL refused before any sticks, armed, MANUAL at 40 % throttle
(it stays on the ground), at 47 % (it climbs), ALTCTL at the middle of the thrust stick
(the altitude held), a half roll stick (a 10 degree roll reference, the seed's Fig. 8), the
stick back, and a landing.

    python mavlink_fly.py PORT [--stop-beating-after-takeoff | --mission | --altitudes | --gains | --manual]
"""

import json
import math
import os
import sys
import threading
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

port = int(sys.argv[1])
stop_beating = "--stop-beating-after-takeoff" in sys.argv
fly_mission = "--mission" in sys.argv
fly_manual = "--manual" in sys.argv
fly_gains = "--gains" in sys.argv
fly_altitudes = "--altitudes" in sys.argv
conn = mavutil.mavlink_connection(
    f"udpin:127.0.0.1:{port}", dialect="common", source_system=255, source_component=190
)
mav = conn.mav
print("listening", file=sys.stderr, flush=True)
hb = conn.wait_heartbeat(timeout=60)
assert hb is not None, "no heartbeat from the vehicle"
conn.target_system, conn.target_component = hb.get_srcSystem(), hb.get_srcComponent()
out = {"steps": {}, "texts": []}
state = {"pos": None, "armed": False, "landed": None, "home_alt": None, "home": None}
# The mission protocol: the items an upload sends, what a download got, the answers.
upload = []
mission = {"acks": [], "count": None, "items": {}, "reached": [], "current": []}
lock = threading.Lock()
beating = threading.Event()
beating.set()
done = threading.Event()
acks = {}
params = {}


def beat():
    while not done.is_set():
        if beating.is_set():
            with lock:
                mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        time.sleep(0.5)


def read():
    while not done.is_set():
        m = conn.recv_match(blocking=True, timeout=0.2)
        if m is None:
            continue
        t = m.get_type()
        if t == "LOCAL_POSITION_NED":
            state["pos"] = (m.x, m.y, m.z)
        elif t == "ATTITUDE":
            state["roll"] = m.roll
        elif t == "HEARTBEAT" and m.get_srcSystem() == conn.target_system:
            state["armed"] = bool(m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            state["custom_mode"] = m.custom_mode
        elif t == "EXTENDED_SYS_STATE":
            state["landed"] = m.landed_state
        elif t == "HOME_POSITION":
            state["home_alt"] = m.altitude / 1e3
            state["home"] = (m.latitude, m.longitude)
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if m.seq < len(upload):
                with lock:
                    mav.send(upload[m.seq](m.seq))
        elif t == "MISSION_ACK":
            mission["acks"].append(m.type)
        elif t == "MISSION_COUNT":
            mission["count"] = m.count
        elif t == "MISSION_ITEM_INT":
            mission["items"][m.seq] = [m.command, m.frame, m.x, m.y, round(m.z, 3)]
        elif t == "MISSION_ITEM_REACHED":
            mission["reached"].append(m.seq)
        elif t == "MISSION_CURRENT":
            if not mission["current"] or mission["current"][-1] != m.seq:
                mission["current"].append(m.seq)
        elif t == "COMMAND_ACK":
            acks.setdefault(m.command, []).append(m.result)
        elif t == "STATUSTEXT":
            out["texts"].append(m.text)
        elif t == "PARAM_VALUE":
            params[m.param_id] = m.param_value


threading.Thread(target=beat, daemon=True).start()
threading.Thread(target=read, daemon=True).start()


def command(cmd, *params):
    p = list(params) + [0.0] * (7 - len(params))
    n = len(acks.get(cmd, []))
    with lock:
        mav.command_long_send(conn.target_system, conn.target_component, cmd, 0, *p)
    t0 = time.time()
    while time.time() - t0 < 5:
        if len(acks.get(cmd, [])) > n:
            return acks[cmd][n]
        time.sleep(0.01)
    return None


def until(cond, timeout, what):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if cond():
            return round(time.time() - t0, 3)
        time.sleep(0.02)
    raise SystemExit(f"timed out: {what}: {state} {out} {acks}")


def near(n, e, d, tol=0.1):
    p = state["pos"]
    return p is not None and math.dist(p, (n, e, d)) < tol


until(lambda: state["pos"] is not None and state["home_alt"] is not None, 30, "position")
C = mavutil.mavlink


def item(cmd, frame, x, y, z, p1=0.0, p2=0.0, p3=0.0, p4=math.nan):
    def msg(seq):
        return mav.mission_item_int_encode(
            conn.target_system, conn.target_component, seq, frame, cmd, 0, 1, p1, p2, p3, p4, x, y, z
        )

    return msg


def upload_mission(items, acks_before):
    upload[:] = items
    with lock:
        mav.mission_count_send(conn.target_system, conn.target_component, len(items))
    until(lambda: len(mission["acks"]) > acks_before, 15, "the upload's MISSION_ACK")
    return mission["acks"][acks_before]


if fly_manual:
    # MAVLink's sticks: pitch, roll, thrust (0-1000), yaw; streamed from when they are set.
    sticks = {"xyzr": None, "jitter": False}

    def stream_sticks():
        k = 0
        while not done.is_set():
            if sticks["xyzr"] is not None:
                x, y, z, r = sticks["xyzr"]
                # A hand on the sticks: the yaw stick off by one every other message, so
                # every message is a change (the mode switch must not lose to one).
                k += 1
                r += k % 2 if sticks["jitter"] else 0
                with lock:
                    mav.manual_control_send(conn.target_system, x, y, z, r, 0)
            time.sleep(0.05)

    def mode(main):
        return command(C.MAV_CMD_DO_SET_MODE, C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, 0)

    threading.Thread(target=stream_sticks, daemon=True).start()
    out["steps"]["manual_no_sticks"] = mode(1)
    out["steps"]["arm"] = command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    until(lambda: state["armed"], 5, "armed")
    sticks["xyzr"] = (0, 0, 400, 0)
    time.sleep(0.3)
    out["steps"]["manual"] = mode(1)
    time.sleep(1.5)
    out["ground_40"] = state["pos"][2]
    sticks["xyzr"] = (0, 0, 470, 0)
    out["climb_s"] = until(lambda: state["pos"][2] < -0.4, 15, "climbing at 47 %")
    sticks["xyzr"] = (0, 0, 500, 0)
    sticks["jitter"] = True
    time.sleep(0.2)
    # ALTCTL with a stick change right behind it, before the commander can decide.
    n = len(acks.get(C.MAV_CMD_DO_SET_MODE, []))
    with lock:
        mav.command_long_send(conn.target_system, conn.target_component, C.MAV_CMD_DO_SET_MODE, 0, C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 2, 0, 0, 0, 0, 0)
        mav.manual_control_send(conn.target_system, 0, 0, 500, 7, 0)
    until(lambda: len(acks.get(C.MAV_CMD_DO_SET_MODE, [])) > n, 5, "ALTCTL's ACK")
    out["steps"]["altctl"] = acks[C.MAV_CMD_DO_SET_MODE][n]
    time.sleep(1.0)
    sticks["jitter"] = False
    time.sleep(2.0)
    out["held_at"] = state["pos"][2]
    sticks["xyzr"] = (0, 500, 500, 0)
    time.sleep(3.0)
    out["rolled"] = state["roll"]
    sticks["xyzr"] = (0, 0, 500, 0)
    time.sleep(1.5)
    out["steps"]["land"] = command(C.MAV_CMD_NAV_LAND)
    out["landed_s"] = until(lambda: not state["armed"] and state["landed"] == 1, 30, "landed and disarmed")
    done.set()
    print(json.dumps(out), flush=True)
    sys.exit(0)

def fly_uploaded(count):
    """Arms, starts the uploaded mission of `count` items, waits for every item reached and
    the vehicle landed and disarmed, and prints the answer."""
    out["steps"]["arm"] = command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    until(lambda: state["armed"], 5, "armed")
    out["steps"]["start"] = command(C.MAV_CMD_MISSION_START, 0, 0)
    out["mission_s"] = until(lambda: not state["armed"] and state["landed"] == 1, 40, "the mission flown and landed")
    until(lambda: len(mission["reached"]) >= count, 2, "the landing reached")
    out["mission"] = mission
    done.set()
    print(json.dumps(out), flush=True)
    sys.exit(0)


if fly_altitudes:
    REL = C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    lat0, lon0 = state["home"]
    out["bad_upload"] = upload_mission([item(C.MAV_CMD_NAV_WAYPOINT, REL, lat0, lon0, 1.0)], 0)
    items = [
        item(C.MAV_CMD_NAV_TAKEOFF, REL, 0, 0, 0.6),
        item(C.MAV_CMD_NAV_LOITER_TIME, REL, 0, 0, 1.0, p1=2.0, p4=0.0),
        item(C.MAV_CMD_NAV_LOITER_TIME, REL, 0, 0, 0.5, p1=1.0, p4=0.0),
        item(C.MAV_CMD_NAV_LAND, REL, 0, 0, 0.0),
    ]
    out["upload"] = upload_mission(items, len(mission["acks"]))
    fly_uploaded(len(items))

if fly_mission:
    # 1 m north and east of home as latitude and longitude (deg * 1e7; a sphere of 6371 km).
    lat0, lon0 = state["home"]
    north = round(math.degrees(1.0 / 6371000.0) * 1e7)
    east = round(math.degrees(1.0 / (6371000.0 * math.cos(math.radians(lat0 / 1e7)))) * 1e7)
    REL = C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    bad = [item(C.MAV_CMD_NAV_TAKEOFF, REL, 0, 0, 1.0), item(C.MAV_CMD_DO_SET_CAM_TRIGG_DIST, C.MAV_FRAME_MISSION, 0, 0, 0.0, p1=1.0)]
    out["bad_upload"] = upload_mission(bad, 0)
    items = [
        item(C.MAV_CMD_NAV_TAKEOFF, REL, 0, 0, 1.0),
        item(C.MAV_CMD_NAV_WAYPOINT, REL, lat0 + north, lon0, 1.0, p1=1.5),
        item(C.MAV_CMD_DO_CHANGE_SPEED, C.MAV_FRAME_MISSION, 0, 0, 0.0, p1=1.0, p2=0.5, p3=-1.0),
        item(C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_LOCAL_NED, 10000, 10000, -1.0),
        item(C.MAV_CMD_NAV_LAND, REL, lat0, lon0 + east, 0.0),
    ]
    out["upload"] = upload_mission(items, len(mission["acks"]))
    out["uploaded"] = [[m.command, m.frame, m.x, m.y, round(m.z, 3)] for m in (f(i) for i, f in enumerate(items))]
    # Downloaded again: the count, then each item asked for.
    with lock:
        mav.mission_request_list_send(conn.target_system, conn.target_component)
    until(lambda: mission["count"] is not None, 10, "the download's MISSION_COUNT")
    for i in range(mission["count"]):
        with lock:
            mav.mission_request_int_send(conn.target_system, conn.target_component, i)
        until(lambda: i in mission["items"], 5, f"downloaded item {i}")
    with lock:
        mav.mission_ack_send(conn.target_system, conn.target_component, C.MAV_MISSION_ACCEPTED)
    out["downloaded"] = [mission["items"][i] for i in range(mission["count"])]
    out["steps"]["start_unarmed"] = command(C.MAV_CMD_MISSION_START, 0, 0)
    fly_uploaded(len(items))
out["steps"]["takeoff_unarmed"] = command(C.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, state["home_alt"] + 1.0)
out["steps"]["arm"] = command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
until(lambda: state["armed"], 5, "armed")
out["steps"]["arm_again"] = command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
out["steps"]["takeoff"] = command(C.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, state["home_alt"] + 1.0)
out["takeoff_s"] = until(lambda: near(0, 0, -1.0), 15, "at 1 m")
if stop_beating:
    beating.clear()
    out["lost_at"] = time.time()
    out["landed_s"] = until(lambda: not state["armed"], 30, "disarmed by the failsafe")
    done.set()
    print(json.dumps(out), flush=True)
    sys.exit(0)
out["steps"]["disarm_in_air"] = command(C.MAV_CMD_COMPONENT_ARM_DISARM, 0)


def set_param(name, value):
    """PARAM_SET, answered by PARAM_VALUE: the value the vehicle holds after it."""
    params.pop(name, None)
    with lock:
        mav.param_set_send(conn.target_system, conn.target_component, name.encode(), value, C.MAV_PARAM_TYPE_REAL32)
    until(lambda: name in params, 5, f"PARAM_VALUE of {name}")
    return params[name]

if fly_gains:
    with lock:
        mav.param_request_list_send(conn.target_system, conn.target_component)
    until(lambda: "PD_K4" in params, 5, "the parameter list")
    out["listed"] = dict(params)
    out["set"] = {"cruise": set_param("MPC_XY_CRUISE", 50.0), "bad": set_param("PD_K3", -1.0)}
    out["set"]["k3"] = set_param("PD_K3", 4.0)
    out["set"]["k4"] = set_param("PD_K4", 4.0)
    target = {"ne": (0.0, 0.0)}

    def stream_step():
        while not done.is_set():
            n, e = target["ne"]
            with lock:
                mav.set_position_target_local_ned_send(0, conn.target_system, conn.target_component, C.MAV_FRAME_LOCAL_NED, 0b0000_1111_1111_1000, n, e, -1.0, 0, 0, 0, 0, 0, 0, 0, 0)
            time.sleep(0.1)

    threading.Thread(target=stream_step, daemon=True).start()
    time.sleep(1.0)
    out["steps"]["offboard"] = command(C.MAV_CMD_DO_SET_MODE, 1, 6, 0)
    target["ne"] = (0.5, 0.0)
    time.sleep(4.0)
    out["set"]["k3_back"] = set_param("PD_K3", 225.0)
    out["set"]["k4_back"] = set_param("PD_K4", 30.0)
    time.sleep(0.5)
    target["ne"] = (0.0, 0.0)
    time.sleep(2.0)
    out["steps"]["land"] = command(C.MAV_CMD_NAV_LAND)
    out["landed_s"] = until(lambda: not state["armed"] and state["landed"] == 1, 30, "landed and disarmed")
    done.set()
    print(json.dumps(out), flush=True)
    sys.exit(0)

corners = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.0, 0.0)]
target = {"ne": corners[0]}
MASK = 0b0000_1111_1111_1000  # positions only, yaw and yaw rate ignored


def stream():
    while not done.is_set():
        n, e = target["ne"]
        with lock:
            mav.set_position_target_local_ned_send(0, conn.target_system, conn.target_component, C.MAV_FRAME_LOCAL_NED, MASK, n, e, -1.0, 0, 0, 0, 0, 0, 0, 0, 0)
        time.sleep(0.1)


threading.Thread(target=stream, daemon=True).start()
time.sleep(0.5)
out["steps"]["offboard"] = command(C.MAV_CMD_DO_SET_MODE, 1, 6, 0)
out["corners_s"] = []
for c in corners[1:]:
    target["ne"] = c
    out["corners_s"].append(until(lambda: near(c[0], c[1], -1.0), 15, f"corner {c}"))
out["steps"]["land"] = command(C.MAV_CMD_NAV_LAND)
out["landed_s"] = until(lambda: not state["armed"] and state["landed"] == 1, 30, "landed and disarmed")
out["steps"]["takeoff_disarmed"] = command(C.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
done.set()
print(json.dumps(out), flush=True)

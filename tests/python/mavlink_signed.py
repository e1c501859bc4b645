"""MAVLink 2 signing from outside, with pymavlink's own implementation: a ground station
with the key (it takes only frames signed with it, so the vehicle's heartbeat proves the
vehicle signs), and beside it a station without signing and one with another key, each
asking to arm three times; then the keyed station arms and disarms, and its arm frame is
sent again as it was (a replay). It prints one JSON line: what each was answered, whether
the vehicle ever armed but by the keyed station's request.

    python mavlink_signed.py PORT KEY_HEX
"""

import json
import os
import sys
import threading
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

port, key = int(sys.argv[1]), bytes.fromhex(sys.argv[2])
good = mavutil.mavlink_connection(
    f"udpin:127.0.0.1:{port}", dialect="common", source_system=255, source_component=190
)
good.setup_signing(key, sign_outgoing=True)
print("listening", file=sys.stderr, flush=True)
hb = good.wait_heartbeat(timeout=60)
assert hb is not None, "no signed heartbeat from the vehicle"
vehicle = next(iter(good.clients))  # the address the vehicle sends from
C = mavutil.mavlink
out = {"signed_heartbeat": hb.get_signed(), "acks": {}, "armed_by": []}
done = threading.Event()
# The keyed station's sends, one at a time: each takes the next signing timestamp, and two
# at once could send them out of order (the later refused as a replay).
lock = threading.Lock()


def station(name, system, signing_key):
    """A station that sends to the vehicle's address, and collects what answers it."""
    c = mavutil.mavlink_connection(
        f"udpout:{vehicle[0]}:{vehicle[1]}", dialect="common", source_system=system, source_component=190
    )
    if signing_key is not None:
        c.setup_signing(signing_key, sign_outgoing=True)
    out["acks"][name] = []

    def read():
        while not done.is_set():
            m = c.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
            # The vehicle sends to every peer: only an ACK addressed to this one answers it.
            if m is not None and m.target_system == system:
                out["acks"][name].append([m.command, m.result])

    threading.Thread(target=read, daemon=True).start()
    return c


def watch():
    while not done.is_set():
        m = good.recv_match(blocking=True, timeout=0.2)
        if m is None:
            continue
        if m.get_type() == "SYS_STATUS":
            if m.onboard_control_sensors_health & C.MAV_SYS_STATUS_PREARM_CHECK:
                armable.set()
        elif m.get_type() == "HEARTBEAT" and m.base_mode & C.MAV_MODE_FLAG_SAFETY_ARMED:
            if not out["armed_by"] or out["armed_by"][-1] != phase["now"]:
                out["armed_by"].append(phase["now"])
        elif m.get_type() == "COMMAND_ACK":
            if m.target_system == 255:
                out["acks"].setdefault("keyed", []).append([m.command, m.result])


def beat():
    # The keyed station's heartbeat, 2 Hz: the connection check of the station in command.
    while not done.is_set():
        with lock:
            good.mav.heartbeat_send(C.MAV_TYPE_GCS, C.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        time.sleep(0.5)


phase = {"now": "before"}
armable = threading.Event()
threading.Thread(target=watch, daemon=True).start()
threading.Thread(target=beat, daemon=True).start()
assert armable.wait(30), "the vehicle never armable"
intruders = {"unsigned": station("unsigned", 254, None), "wrong-key": station("wrong-key", 253, bytes(32))}
for name, c in intruders.items():
    phase["now"] = name
    for _ in range(3):
        c.mav.command_long_send(1, 1, C.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        time.sleep(0.3)
time.sleep(1.5)

phase["now"] = "keyed"
arm = good.mav.command_long_encode(1, 1, C.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
with lock:
    good.mav.send(arm)
replayed = arm.get_msgbuf()
deadline = time.time() + 5
while time.time() < deadline and not out["acks"].get("keyed"):
    time.sleep(0.05)
time.sleep(2.5)
with lock:
    good.mav.command_long_send(1, 1, C.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
time.sleep(1.5)

phase["now"] = "replay"
with lock:
    good.write(replayed)
time.sleep(2.0)
done.set()
out["replay_signed"] = len(replayed) > 12 and replayed[2] & 1 == 1
print(json.dumps(out), flush=True)

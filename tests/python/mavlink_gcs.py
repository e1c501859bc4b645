"""A ground station written with pymavlink, as a user would: it listens for the vehicle on
UDP, answers with its own heartbeat, asks for ATTITUDE at 50 Hz and for AUTOPILOT_VERSION,
sends three commands the vehicle must refuse, and keeps every message it receives (decoded
by pymavlink, with the frame's bytes) and every frame it sends, as JSON, until the vehicle
falls silent.

    python mavlink_gcs.py PORT OUT.json
"""

import json
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

port, out_path = int(sys.argv[1]), sys.argv[2]
conn = mavutil.mavlink_connection(
    f"udpin:127.0.0.1:{port}", dialect="common", source_system=255, source_component=190
)
mav = conn.mav
print("listening", flush=True)

received = []
sent = []


def send(msg):
    mav.send(msg)
    sent.append(msg.get_msgbuf().hex())


def take(timeout):
    m = conn.recv_match(blocking=True, timeout=timeout)
    if m is not None and m.get_type() != "BAD_DATA":
        d = m.to_dict()
        d["_bytes"] = m.get_msgbuf().hex()
        d["_sys"] = m.get_srcSystem()
        d["_comp"] = m.get_srcComponent()
        received.append(d)
    return m


def wait_for(kind, timeout, test=lambda m: True):
    t0 = time.time()
    while time.time() - t0 < timeout:
        m = take(0.5)
        if m is not None and m.get_type() == kind and test(m):
            return m
    raise SystemExit(f"no {kind} within {timeout} s")


L = mavutil.mavlink
wait_for("HEARTBEAT", 60)
send(mav.heartbeat_encode(L.MAV_TYPE_GCS, L.MAV_AUTOPILOT_INVALID, 0, 0, L.MAV_STATE_ACTIVE))
# ATTITUDE (30) every 20 ms.
send(mav.command_long_encode(1, 1, L.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 30, 20000, 0, 0, 0, 0, 0))
wait_for("COMMAND_ACK", 10, lambda m: m.command == L.MAV_CMD_SET_MESSAGE_INTERVAL)
send(mav.command_long_encode(1, 1, L.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0))
wait_for("AUTOPILOT_VERSION", 10)
# Refused: a NaN interval, a command no dialect has, and one for another system.
send(mav.command_long_encode(1, 1, L.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 31, float("nan"), 0, 0, 0, 0, 0))
wait_for("STATUSTEXT", 10, lambda m: m.text.startswith("refused"))
send(mav.command_long_encode(1, 1, 31999, 0, 0, 0, 0, 0, 0, 0, 0))
wait_for("COMMAND_ACK", 10, lambda m: m.command == 31999)
send(mav.command_long_encode(7, 1, L.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0))
last = time.time()
beat = time.time()
while time.time() - last < 3.0:
    if time.time() - beat > 1.0:
        send(mav.heartbeat_encode(L.MAV_TYPE_GCS, L.MAV_AUTOPILOT_INVALID, 0, 0, L.MAV_STATE_ACTIVE))
        beat = time.time()
    if take(0.2) is not None:
        last = time.time()
with open(out_path, "w") as f:
    json.dump({"received": received, "sent": sent}, f)

"""A ROS 2 node that follows simulated time, as one with `use_sim_time` does: zenoh-ros2-sdk
as a client of the bridge's router, subscribed to /clock and the run's truth odometry, until
neither has said anything for 3 s. It prints one JSON line: every /clock value and every
odometry stamp, in the order they came.

    python ros2_follow.py PORT NAMESPACE
"""

import json
import os
import sys
import tempfile
import threading
import time

port, ns = int(sys.argv[1]), sys.argv[2]
os.environ["ZENOH_CONFIG_OVERRIDE"] = 'mode="client"'

from rosbags.typesys import Stores, get_typestore  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
from ros2_peer_msgs import write_msgs  # noqa: E402

store = get_typestore(Stores.ROS2_JAZZY)
msgs = tempfile.mkdtemp(prefix="ros2-msgs-")
done = set()
for t in ["nav_msgs/msg/Odometry", "rosgraph_msgs/msg/Clock"]:
    write_msgs(store, msgs, t, done)

import zenoh_ros2_sdk as sdk  # noqa: E402

sdk.get_registry(msgs)
out = {"clock": [], "odom": []}
lock = threading.Lock()
last = [time.monotonic()]


def on_clock(m):
    with lock:
        out["clock"].append(m.clock.sec * 1_000_000_000 + m.clock.nanosec)
        last[0] = time.monotonic()


def on_odom(m):
    with lock:
        out["odom"].append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
        last[0] = time.monotonic()


# The bridge's router comes up with the run: try until it answers.
t0 = time.monotonic()
while True:
    try:
        sdk.ZenohSession.get_instance("127.0.0.1", port)
        break
    except Exception:
        if time.monotonic() - t0 > 60:
            raise
        time.sleep(0.2)
# The odometry first, the clock last: the run starts once /clock has a subscriber.
odom = sdk.ROS2Subscriber(f"{ns}/truth/odom", "nav_msgs/msg/Odometry", on_odom, router_port=port)
clock = sdk.ROS2Subscriber("/clock", "rosgraph_msgs/msg/Clock", on_clock, router_port=port)
print("subscribed", file=sys.stderr, flush=True)
t0 = time.monotonic()
while time.monotonic() - t0 < 120:
    time.sleep(0.2)
    with lock:
        if out["clock"] and time.monotonic() - last[0] > 3.0:
            break
clock.close()
odom.close()
print(json.dumps(out), flush=True)

"""A ROS 2 peer without ROS: zenoh-ros2-sdk (rmw_zenoh's protocol in pure Python) as a
client of the run's bridge, the ROS 2 graph's router. It lists the graph's topics and types
(`ros2 topic list -t`), subscribes to the run's odometry (estimate and truth), IMU, /tf and
/clock for a while, then sends goals on the run's goal_pose: three it must refuse (a NaN, one
below the ground, one in a frame it does not know), one of another type (a
std_msgs/String), and one it flies, and stays on the graph for a while so the vehicle gets
there under ROS 2's command; then a path of two waypoints on the run's waypoints (flown as a
mission), and it stays again. It prints one JSON line of what it saw.

The message definitions it needs are written from rosbags' typestore of Jazzy (no network,
no ROS install): the SDK computes each type's hash from them on its own.

    python ros2_peer.py PORT NAMESPACE LISTEN_S STAY_S GOAL_X GOAL_Y GOAL_Z [WX WY WZ]...
"""

import json
import math
import os
import sys
import tempfile
import threading
import time

port, ns = int(sys.argv[1]), sys.argv[2]
listen_s, stay_s = float(sys.argv[3]), float(sys.argv[4])
goal = [float(v) for v in sys.argv[5:8]]
rest = [float(v) for v in sys.argv[8:]]
waypoints = [rest[i : i + 3] for i in range(0, len(rest) - 2, 3)]
# A client of the bridge's router (rmw_zenoh's nodes are peers of theirs).
os.environ["ZENOH_CONFIG_OVERRIDE"] = 'mode="client"'

from rosbags.typesys import Stores, get_typestore  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
from ros2_peer_msgs import write_msgs  # noqa: E402

store = get_typestore(Stores.ROS2_JAZZY)


msgs = tempfile.mkdtemp(prefix="ros2-msgs-")
done = set()
for t in [
    "nav_msgs/msg/Odometry",
    "sensor_msgs/msg/Imu",
    "tf2_msgs/msg/TFMessage",
    "rosgraph_msgs/msg/Clock",
    "geometry_msgs/msg/PoseStamped",
    "nav_msgs/msg/Path",
    "std_msgs/msg/String",
]:
    write_msgs(store, msgs, t, done)

import zenoh_ros2_sdk as sdk  # noqa: E402

sdk.get_registry(msgs)
out = {"topics": {}, "odom": [], "truth_odom": [], "imu": [], "tf": [], "clock": []}

# The graph: the run's topics with their types, as `ros2 topic list -t` shows them.
t0 = time.monotonic()
while time.monotonic() - t0 < 15:
    topics = dict(sdk.get_topic_names_and_types(router_port=port))
    if f"{ns}/odom" in topics and "/clock" in topics:
        break
    time.sleep(0.2)
out["topics"] = topics

lock = threading.Lock()


def stamp(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def on_odom(key):
    def cb(m):
        p, q, v = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist.linear
        with lock:
            out[key].append(
                [stamp(m.header), m.header.frame_id, m.child_frame_id, p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z]
            )

    return cb


def on_imu(m):
    g, a = m.angular_velocity, m.linear_acceleration
    with lock:
        out["imu"].append([stamp(m.header), g.x, g.y, g.z, a.x, a.y, a.z, m.orientation_covariance[0]])


def on_tf(m):
    with lock:
        for t in m.transforms:
            tr = t.transform.translation
            out["tf"].append([stamp(t.header), t.header.frame_id, t.child_frame_id, tr.x, tr.y, tr.z])


def on_clock(m):
    with lock:
        out["clock"].append(m.clock.sec * 1_000_000_000 + m.clock.nanosec)


subs = [
    sdk.ROS2Subscriber(f"{ns}/odom", "nav_msgs/msg/Odometry", on_odom("odom"), router_port=port),
    sdk.ROS2Subscriber(f"{ns}/truth/odom", "nav_msgs/msg/Odometry", on_odom("truth_odom"), router_port=port),
    sdk.ROS2Subscriber(f"{ns}/imu", "sensor_msgs/msg/Imu", on_imu, router_port=port),
    sdk.ROS2Subscriber("/tf", "tf2_msgs/msg/TFMessage", on_tf, router_port=port),
    sdk.ROS2Subscriber("/clock", "rosgraph_msgs/msg/Clock", on_clock, router_port=port),
]
out["hashes"] = {s.msg_type: s.type_hash for s in subs}
time.sleep(listen_s)
for s in subs:
    s.close()

# Goals.
pub = sdk.ROS2Publisher(f"{ns}/goal_pose", "geometry_msgs/msg/PoseStamped", router_port=port)
wrong = sdk.ROS2Publisher(f"{ns}/goal_pose", "std_msgs/msg/String", router_port=port)
T = store.types
time.sleep(1.0)  # the routes of the new publishers reach the router


def header(frame):
    now = time.time()
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=int(now), nanosec=int((now % 1) * 1e9)), frame_id=frame
    )


def pose(x, y, z, yaw=0.0):
    return T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=x, y=y, z=z),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
    )


def send(frame, x, y, z, yaw=0.0):
    pub.publish(header=header(frame), pose=pose(x, y, z, yaw))
    time.sleep(0.3)


send("map", math.nan, 0.0, 1.0)
send("map", 0.0, 0.0, -1.0)
send("odom", 0.5, 0.0, 1.0)
wrong.publish(data="fly to the moon")
time.sleep(0.3)
send("map", *goal)
out["goal_sent_wall"] = time.time()
time.sleep(stay_s)
if waypoints:
    path = sdk.ROS2Publisher(f"{ns}/waypoints", "nav_msgs/msg/Path", router_port=port)
    time.sleep(1.0)
    poses = [T["geometry_msgs/msg/PoseStamped"](header=header("map"), pose=pose(*w)) for w in waypoints]
    path.publish(header=header("map"), poses=poses)
    out["path_sent_wall"] = time.time()
    time.sleep(stay_s)
    path.close()
pub.close()
wrong.close()
print(json.dumps(out), flush=True)

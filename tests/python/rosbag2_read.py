"""Reads a ROS 2 bag with the rosbags package (pure Python, an implementation of its own of
rosbag2, CDR and RIHS01): every message of every topic decoded, each topic's count, each
type's hash as rosbags computes it from the bag's own definitions beside the one the bag's
metadata names, and the last /clock, odometry and path (its poses and its ends). Prints one JSON line.

With the message package's directory (`ros2/flightstack`) too, each of its msg files is
read as a ROS 2 build would, and the hash of every `flightstack/msg/*` type computed from
them (`package`).

    python rosbag2_read.py BAG_DIR [PACKAGE_DIR]
"""

import json
import sys
from collections import Counter
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

SEP = "\n" + "=" * 80 + "\n"


def hash_of(conn):
    """The RIHS01 hash rosbags computes from the definition the bag stores."""
    store = get_typestore(Stores.EMPTY)
    first, *rest = conn.msgdef.data.split(SEP)
    types = get_types_from_msg(first, conn.msgtype)
    for section in rest:
        head, _, body = section.partition("\n")
        pkg, name = head.removeprefix("MSG: ").split("/")
        types.update(get_types_from_msg(body, f"{pkg}/msg/{name}"))
    store.register(types)
    return store.hash_rihs01(conn.msgtype)


out = {"counts": {}, "listed": {}, "types": {}, "hashes": {}, "last": {}, "package": {}}
if len(sys.argv) > 2:
    pkg = get_typestore(Stores.EMPTY)
    types = {}
    for f in sorted(Path(sys.argv[2], "msg").glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"flightstack/msg/{f.stem}"))
    pkg.register(types)
    for name in types:
        out["package"][name] = pkg.hash_rihs01(name)
counts = Counter()
with AnyReader([Path(sys.argv[1])], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
    for c in r.connections:
        out["listed"][c.topic] = c.msgcount
        out["types"][c.topic] = c.msgtype
        out["hashes"][c.topic] = [hash_of(c), c.digest]
    for c, _, raw in r.messages():
        m = r.deserialize(raw, c.msgtype)
        counts[c.topic] += 1
        if c.msgtype == "rosgraph_msgs/msg/Clock":
            out["last"][c.topic] = m.clock.sec * 1_000_000_000 + m.clock.nanosec
        elif c.msgtype == "nav_msgs/msg/Odometry":
            p = m.pose.pose.position
            out["last"][c.topic] = [p.x, p.y, p.z]
        elif c.msgtype == "nav_msgs/msg/Path" and m.poses:
            ends = [m.poses[0].pose.position, m.poses[-1].pose.position]
            out["last"][c.topic] = [len(m.poses), [[p.x, p.y, p.z] for p in ends]]
out["counts"] = dict(counts)
print(json.dumps(out))

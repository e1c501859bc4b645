"""The .msg files zenoh-ros2-sdk reads its types (and computes their hashes) from, written
from rosbags' typestore: no network, no ROS install."""

import os

from rosbags.interfaces import Nodetype


def spec(s):
    """A field's type as a .msg file writes it (`float64[36]`, `std_msgs/Header`)."""
    kind, rest = s
    if kind == Nodetype.BASE:
        return rest[0]
    if kind == Nodetype.NAME:
        pkg, _, name = rest.split("/")
        return f"{pkg}/{name}"
    inner, n = rest
    return f"{spec(inner)}[{n if kind == Nodetype.ARRAY else ''}]"


def write_msgs(store, root, name, done):
    """`root/<pkg>/msg/<Name>.msg` of `name` and of every type it refers to."""
    if name in done:
        return
    done.add(name)
    _, fields = store.fielddefs[name]
    path = os.path.join(root, *name.split("/")) + ".msg"
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        for fname, fspec in fields:
            f.write(f"{spec(fspec)} {fname}\n")

    def refs(s):
        kind, rest = s
        if kind == Nodetype.NAME:
            yield rest
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            yield from refs(rest[0])

    for _, fspec in fields:
        for r in refs(fspec):
            write_msgs(store, root, r, done)

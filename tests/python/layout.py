"""Prints the layout of every structure of a generated `wire.py` as one JSON object:
{type_name: {"size": n, "leaves": [[path, offset], ...]}}, every scalar with its byte offset,
computed by ctypes itself (the test compares it with the Rust types' own memory).

Usage: python layout.py PATH/TO/wire.py
"""

import ctypes
import importlib.util
import json
import sys


def leaves(t, path, base, out):
    if isinstance(t, type) and issubclass(t, ctypes.Structure):
        for name, ft in t._fields_:
            f = getattr(t, name)
            leaves(ft, f"{path}.{name}" if path else name, base + f.offset, out)
    elif isinstance(t, type) and issubclass(t, ctypes.Array):
        size = ctypes.sizeof(t._type_)
        for k in range(t._length_):
            leaves(t._type_, f"{path}[{k}]", base + k * size, out)
    else:
        out.append([path, base])


def main():
    spec = importlib.util.spec_from_file_location("wire", sys.argv[1])
    wire = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(wire)
    out = {}
    for name, (t, size) in wire.TYPES.items():
        assert t.type_name() == name, (t.type_name(), name)
        ls = []
        leaves(t, "", 0, ls)
        out[name] = {"size": ctypes.sizeof(t), "declared": size, "leaves": ls}
    print(json.dumps(out))


if __name__ == "__main__":
    main()

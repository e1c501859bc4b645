"""Attaches to a running system with the installed `flightstack` package and writes the
first N messages of a topic it reads, one per line: `<seq> <hex of the message's bytes>`.

Usage: python attach_read.py RUN-ID TOPIC N OUT
"""

import sys
import time

import flightstack


def main():
    run_id, topic, n, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    deadline = time.monotonic() + 30
    while run_id not in flightstack.runs():
        if time.monotonic() > deadline:
            raise SystemExit(f"run {run_id} never appeared")
        time.sleep(0.02)
    run = flightstack.attach(run_id)
    got = []
    for m in run.iterate(topic, timeout_s=5.0):
        got.append(f"{m.header.seq} {m.tobytes().hex()}")
        if len(got) == n:
            break
    with open(out, "w") as f:
        f.write("\n".join(got) + "\n")


if __name__ == "__main__":
    main()

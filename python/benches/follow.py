"""Follows a live run's topic for DURATION seconds and prints one JSON line: messages, gaps,
CPU share of this process, and the delay from each message's publication (its header's
wall clock, CLOCK_MONOTONIC) to its taking, p50/p99 in microseconds.

    python follow.py RUN-ID native|polling DURATION [TOPIC]

native: `flightstack` (its native module: woken by the topic's event). polling: the stock
`iceoryx2` package (pip install iceoryx2==0.10.0), which cannot be woken by the stack's
events, every 1 ms as the package did before its native module.
"""

import ctypes
import json
import sys
import time

import numpy as np


def native(run_id, topic, duration):
    import flightstack

    run = flightstack.Run(run_id)
    sub = run.subscribe(topic)
    delays, seqs = [], []
    clock = (time.process_time(), time.monotonic())
    end = time.monotonic() + duration
    while time.monotonic() < end:
        m = sub.take()
        if m is None:
            sub.wait(0.1)
            continue
        h = m["header"]
        delays.append(time.monotonic_ns() - int(h["wall_publish_ns"]))
        seqs.append(int(h["seq"]))
    return delays, seqs, clock


def polling(run_id, topic, duration):
    import iceoryx2 as iox2

    from flightstack import wire

    config = iox2.config.default()
    config.global_cfg.prefix = iox2.FileName.new(f"fs_{run_id}_")
    # The stack's root path (ipc_types::IOX_ROOT), not iceoryx2's default /tmp/iceoryx2/.
    config.global_cfg.root_path = iox2.Path.new("/dev/shm/flightstack/")
    node = iox2.NodeBuilder.new().config(config).create(iox2.ServiceType.Ipc)
    payload = wire.TYPES[wire.TOPICS[topic]][0]
    name = iox2.ServiceName.new(f"flightstack/{run_id}/{topic}")
    service = node.service_builder(name).publish_subscribe(payload).open()
    sub = service.subscriber_builder().buffer_size(1024).create()
    size = ctypes.sizeof(payload)
    delays, seqs = [], []
    clock = (time.process_time(), time.monotonic())
    end = time.monotonic() + duration
    while time.monotonic() < end:
        got = False
        while True:
            sample = sub.receive()
            if sample is None:
                break
            m = payload()
            ctypes.memmove(ctypes.byref(m), sample.payload_ptr, size)
            sample.delete()
            delays.append(time.monotonic_ns() - m.header.wall_publish_ns)
            seqs.append(m.header.seq)
            got = True
        if not got:
            time.sleep(0.001)
    return delays, seqs, clock


def main():
    run_id, how, duration = sys.argv[1], sys.argv[2], float(sys.argv[3])
    topic = sys.argv[4] if len(sys.argv) > 4 else "plant/truth"
    delays, seqs, (cpu0, wall0) = {"native": native, "polling": polling}[how](run_id, topic, duration)
    cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
    d = np.array(delays, dtype=float) * 1e-3
    gaps = int(sum(b - a - 1 for a, b in zip(seqs, seqs[1:]) if b > a + 1))
    print(json.dumps({
        "how": how,
        "messages": len(seqs),
        "gaps": gaps,
        "cpu_share": cpu / wall,
        "delay_us": {
            "p50": float(np.percentile(d, 50)) if len(d) else None,
            "p99": float(np.percentile(d, 99)) if len(d) else None,
        },
    }))


if __name__ == "__main__":
    main()

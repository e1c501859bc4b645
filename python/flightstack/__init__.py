"""flightstack from Python: the topics of a running system, live, and recordings as numpy
arrays.

    import flightstack

    run = flightstack.attach()               # the one running system (or attach("run-id"))
    print(run.topics())                      # the topics it has: ["plant/truth", ...]
    for truth in run.iterate("plant/truth"):  # each message, a ctypes structure (a copy)
        print(truth.header.sim_time_ns, list(truth.pos_g_m))

    data = flightstack.read("logs/paper-a-....mcap")
    data["plant/truth"]["pos_g_m"]           # an (n, 3) array, one row per message

A live run is reached through the stock `iceoryx2` package (0.10) with the run's own config
prefix (`fs_<run-id>_`) and its service names (`flightstack/<run-id>/<topic>`), as
`recorder attach` finds them. The wire types are ctypes structures generated from the Rust
types (`flightstack.wire`, by `launcher python-types`).

How it waits: a subscriber of the stock package cannot be woken by the stack's event
services (they use the stack's own semaphore-based service type), so `iterate` polls: every
`poll_s` (default 1 ms) it takes everything queued (each subscriber queues up to 1024
messages, a second of a 1 kHz topic), then sleeps. Nothing is lost while the loop keeps up.
"""

import ctypes
import os
import re
import time

from . import wire

__all__ = ["attach", "read", "runs", "Run", "wire"]

_RUN_ID = re.compile(r"^[A-Za-z0-9-]{1,64}$")


def runs():
    """The ids of the systems running on this machine (their iceoryx2 files), sorted."""
    ids = set()
    for d in ("/dev/shm", "/tmp/iceoryx2/services"):
        try:
            names = os.listdir(d)
        except OSError:
            continue
        for name in names:
            if not name.startswith("fs_"):
                continue
            rest = name[3:]
            end = rest.find("_")
            if end > 0 and _RUN_ID.match(rest[:end]):
                ids.add(rest[:end])
    return sorted(ids)


def attach(run_id=None):
    """The running system `run_id`, or the only one running; a `Run`."""
    present = runs()
    if run_id is None:
        if not present:
            raise LookupError("no running system found")
        if len(present) > 1:
            raise LookupError(
                "several systems are running, choose one: " + ", ".join(present)
            )
        run_id = present[0]
    elif run_id not in present:
        raise LookupError(
            f"no running system '{run_id}' (running: {', '.join(present) or 'none'})"
        )
    return Run(run_id)


class Run:
    """One running system, reached over its shared memory."""

    def __init__(self, run_id):
        # A node is files in the run's namespace: made for a run that is not there, it would
        # make `runs()` list one.
        present = runs()
        if run_id not in present:
            raise LookupError(
                f"no running system '{run_id}' (running: {', '.join(present) or 'none'})"
            )
        import iceoryx2 as iox2

        self._iox2 = iox2
        self.id = run_id
        config = iox2.config.default()
        config.global_cfg.prefix = iox2.FileName.new(f"fs_{run_id}_")
        self._node = iox2.NodeBuilder.new().config(config).create(iox2.ServiceType.Ipc)
        self._services = {}

    def service_name(self, topic):
        """The iceoryx2 service name of `topic`."""
        return f"flightstack/{self.id}/{topic}"

    def _service(self, topic):
        if topic not in wire.TOPICS:
            raise KeyError(f"no topic '{topic}' in the stack (topics: {', '.join(wire.TOPICS)})")
        if topic not in self._services:
            payload = wire.TYPES[wire.TOPICS[topic]][0]
            name = self._iox2.ServiceName.new(self.service_name(topic))
            self._services[topic] = (
                self._node.service_builder(name).publish_subscribe(payload).open(),
                payload,
            )
        return self._services[topic]

    def topics(self):
        """The topics this run has (of the stack's topic table, those whose service exists)."""
        present = []
        for topic in wire.TOPICS:
            try:
                self._service(topic)
            except Exception:  # the service does not exist in this run
                continue
            present.append(topic)
        return present

    def subscribe(self, topic, buffer=1024, wait_s=5.0):
        """A `Subscriber` of `topic`: `take()` returns every message queued since. Waits up
        to `wait_s` for the topic to exist (a run that is still starting)."""
        deadline = time.monotonic() + wait_s
        while True:
            try:
                service, payload = self._service(topic)
                break
            except KeyError:
                raise
            except Exception:
                if time.monotonic() > deadline:
                    raise LookupError(
                        f"run {self.id} has no topic {topic} (its service "
                        f"{self.service_name(topic)} does not exist)"
                    ) from None
                time.sleep(0.02)
        sub = service.subscriber_builder().buffer_size(buffer).create()
        return Subscriber(sub, payload)

    def iterate(self, topic, poll_s=0.001, timeout_s=None, wait_s=5.0):
        """Every message of `topic` from now on, each a ctypes structure (a copy), polling
        every `poll_s`; ends after `timeout_s` without a message (never when None). Waits up
        to `wait_s` for the topic to exist."""
        sub = self.subscribe(topic, wait_s=wait_s)
        last = time.monotonic()
        while True:
            got = sub.take()
            if got:
                last = time.monotonic()
                yield from got
            elif timeout_s is not None and time.monotonic() - last > timeout_s:
                return
            else:
                time.sleep(poll_s)


class Subscriber:
    """A subscriber of one topic of a run."""

    def __init__(self, sub, payload):
        self._sub = sub
        self.payload = payload
        self._size = ctypes.sizeof(payload)

    def take(self):
        """Every message queued, oldest first, as copies (the samples are given back)."""
        out = []
        while True:
            sample = self._sub.receive()
            if sample is None:
                return out
            m = self.payload()
            ctypes.memmove(ctypes.byref(m), sample.payload_ptr, self._size)
            sample.delete()
            out.append(m)


def dtype(payload):
    """The numpy structured dtype of a wire type (its memory layout)."""
    import numpy as np

    return np.dtype(payload)


def read(path, topics=None):
    """A recording's topics as numpy arrays: `{topic: array}` with one element per message,
    in log-time order. The stack's own CDR channels become structured arrays of their wire
    type (`data["plant/truth"]["pos_g_m"]` is an (n, 3) array); JSON channels (a JSON
    recording, the derived `/tf` and `/rotors`) become arrays of decoded objects. Topics are
    named without their leading slash; `topics` limits what is read."""
    import json

    import numpy as np
    from mcap.reader import make_reader

    chunks = {}
    kinds = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        wanted = None if topics is None else ["/" + t.lstrip("/") for t in topics]
        # Every channel, those without a message too.
        summary = reader.get_summary()
        for channel in summary.channels.values() if summary else []:
            if wanted is None or channel.topic in wanted:
                topic = channel.topic.lstrip("/")
                chunks.setdefault(topic, [])
                type_name = channel.metadata.get("iceoryx2.type_name")
                cdr = channel.message_encoding == "cdr" and type_name in wire.TYPES
                kinds[topic] = wire.TYPES[type_name][0] if cdr else None
        for schema, channel, message in reader.iter_messages(topics=wanted, log_time_order=True):
            topic = channel.topic.lstrip("/")
            type_name = channel.metadata.get("iceoryx2.type_name")
            if channel.message_encoding == "cdr" and type_name in wire.TYPES:
                payload, size = wire.TYPES[type_name]
                if len(message.data) != 4 + size:
                    raise ValueError(
                        f"{channel.topic}: a message of {len(message.data)} bytes, "
                        f"not the 4 + {size} of {type_name}"
                    )
                kinds[topic] = payload
                chunks.setdefault(topic, []).append(message.data[4:])
            elif channel.message_encoding == "json":
                kinds[topic] = None
                chunks.setdefault(topic, []).append(json.loads(message.data))
            else:
                raise ValueError(
                    f"{channel.topic}: encoding {channel.message_encoding} of "
                    f"{type_name or schema.name if schema else '?'} is not one this "
                    "flightstack package knows (a newer recording?)"
                )
    out = {}
    for topic, parts in chunks.items():
        payload = kinds[topic]
        if payload is None:
            arr = np.empty(len(parts), dtype=object)
            arr[:] = parts
            out[topic] = arr
        else:
            out[topic] = np.frombuffer(b"".join(parts), dtype=dtype(payload))
    return out

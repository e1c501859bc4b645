"""A running system's topics from Python, through the stack's own runtime
(`flightstack._native`, the Rust `runtime` crate): a subscriber waits on its topic's event
(blocked in the kernel, no polling) and takes each message as a numpy record (a copy), or
holds it where it lies in shared memory (a read-only view, inside a `with` block); a
publisher stamps the header as a Rust one does and wakes the subscribers.
"""

import struct
import time

import numpy as np

from . import _native, wire

__all__ = ["attach", "runs", "Run", "Subscriber", "Publisher", "dtype", "message"]


def dtype(topic):
    """The numpy record dtype of `topic`'s wire type (its memory layout): fields by
    attribute (`m.header.sim_time_ns`, `m.pos_g_m`) or by key (`m["pos_g_m"]`)."""
    if topic not in wire.TOPICS:
        raise KeyError(f"no topic '{topic}' in the stack (topics: {', '.join(wire.TOPICS)})")
    return np.dtype((np.record, np.dtype(wire.TYPES[wire.TOPICS[topic]][0])))


def message(topic):
    """A zeroed, writable message of `topic`'s type, to fill and send."""
    return np.zeros(1, dtype=dtype(topic))[0]


def runs():
    """The ids of the systems running on this machine (their iceoryx2 files), sorted."""
    return _native.runs()


def attach(run_id=None, name=None):
    """The running system `run_id`, or the only one running; a `Run`."""
    present = runs()
    if run_id is None:
        if not present:
            raise LookupError("no running system found")
        if len(present) > 1:
            raise LookupError("several systems are running, choose one: " + ", ".join(present))
        run_id = present[0]
    return Run(run_id, name=name)


class Run:
    """One running system, reached over its shared memory as one more node of it.

    `waits`: how its subscribers wait: "block" (the default: blocked until the event),
    "poll" (iceoryx2's timed wait, a lockstep service's fastest wakeup) or "block-timed"."""

    def __init__(self, run_id, name=None, waits="block"):
        # A node is files in the run's namespace: made for a run that is not there, it would
        # make `runs()` list one.
        present = runs()
        if run_id not in present:
            raise LookupError(
                f"no running system '{run_id}' (running: {', '.join(present) or 'none'})"
            )
        self.id = run_id
        self._node = _native.Node(run_id, name or f"python-{_pid()}", waits)

    def topics(self):
        """The topics this run has: those with a publisher now."""
        present = []
        for topic, _, _ in _native.topics():
            sub = self._node.subscriber(topic, woken=False)
            if sub.publishers() > 0:
                present.append(topic)
        return present

    def subscribe(self, topic):
        """A `Subscriber` of `topic`, woken by its event."""
        return Subscriber(self._node.subscriber(topic), topic)

    def publisher(self, topic, reliable=True):
        """A `Publisher` of `topic`: `reliable` waits for room in a full subscriber queue
        (lockstep), else that subscriber misses the message (realtime)."""
        return Publisher(self._node.publisher(topic, reliable), topic)

    def iterate(self, topic, timeout_s=None):
        """Every message of `topic` from now on, each a numpy record (a copy), as its event
        wakes this process; ends after `timeout_s` without a message (never when None).
        `Subscriber.iterate` is the same on a subscriber of one's own, whose `gaps` then
        counts what was missed."""
        return self.subscribe(topic).iterate(timeout_s)

    def close(self):
        """Removes this node from the run (its subscribers and publishers stay usable)."""
        self._node.close()


class Subscriber:
    """A subscriber of one topic, woken by its event."""

    def __init__(self, native, topic):
        self._sub = native
        self.topic = topic
        self.dtype = dtype(topic)
        # Messages missed: gaps in the publisher's sequence numbers.
        self.gaps = 0
        self._next_seq = None
        # The simulated time of the message taken last (ns).
        self.sim_time_ns = None

    def wait(self, timeout_s=1.0):
        """Blocks until a message is published or `timeout_s` passes; whether one came."""
        return self._sub.wait(timeout_s)

    def _count(self, seq):
        if self._next_seq is not None and seq > self._next_seq:
            self.gaps += seq - self._next_seq
        self._next_seq = seq + 1

    def take(self):
        """The next message, a writable numpy record (a copy), or None."""
        b = self._sub.take()
        if b is None:
            return None
        # The header's sequence number and simulated time from the bytes (a record's nested
        # attribute costs microseconds): `Header` is seq, sim_time_ns, ... (u64 each).
        seq, self.sim_time_ns = _SEQ_SIM.unpack_from(b, 0)
        self._count(seq)
        return np.frombuffer(bytearray(b), dtype=self.dtype)[0]

    def take_all(self):
        """Every message queued, oldest first."""
        out = []
        while True:
            m = self.take()
            if m is None:
                return out
            out.append(m)

    def iterate(self, timeout_s=None):
        """Every message from now on, each a numpy record (a copy), as the topic's event
        wakes this process; ends after `timeout_s` without a message (never when None).

        Nothing is lost while the loop keeps up: the subscriber queues 1,024 messages (a
        second of a 1 kHz topic). Past that a realtime publisher drops what does not fit
        and `gaps` counts the messages missed (the gaps in the sequence numbers); in
        lockstep the publisher waits for room."""
        last = time.monotonic()
        while True:
            got = self.take_all()
            if got:
                last = time.monotonic()
                yield from got
                continue
            left = None if timeout_s is None else timeout_s - (time.monotonic() - last)
            if left is not None and left <= 0:
                return
            self.wait(0.1 if left is None else min(left, 0.1))

    def view(self):
        """The next message where it lies in shared memory, or None: a `Held`, to use in a
        `with` block, whose record is read-only (no copy). The sample goes back to the
        publisher when the block ends and nothing refers to its record any more (the
        block's `as` name does until it is rebound, as in a loop, or deleted), or when the
        `Held` is dropped. A subscriber holds at most `MAX_HELD_SAMPLES` (4) at once; one
        more raises RuntimeError naming the limit, it never waits."""
        v = self._sub.view()
        if v is None:
            return None
        return Held(v, self.dtype, self)

    def publishers(self):
        """Publishers the topic has now."""
        return self._sub.publishers()


MAX_HELD_SAMPLES = _native.MAX_HELD_SAMPLES
_SEQ_SIM = struct.Struct("<QQ")


class Held:
    """A message held in shared memory: `with sub.view() as m:` gives its read-only
    record."""

    def __init__(self, native, dt, sub):
        self._view = native
        with memoryview(native) as raw:
            seq, sub.sim_time_ns = _SEQ_SIM.unpack_from(raw, 0)
        sub._count(seq)
        self.message = np.frombuffer(native, dtype=dt)[0]

    def __enter__(self):
        return self.message

    def __exit__(self, *exc):
        self.release()
        return False

    def release(self):
        """Gives the sample back (once no array of it is left)."""
        self.message = None
        self._view.release()

    @property
    def held(self):
        """Whether the sample is still held."""
        return self._view.held


class Publisher:
    """A publisher of one topic."""

    def __init__(self, native, topic):
        self._pub = native
        self.topic = topic
        self.dtype = dtype(topic)

    def message(self):
        """A zeroed, writable message of the topic's type."""
        return np.zeros(1, dtype=self.dtype)[0]

    def send(self, msg, sim_time_ns, source_sim_time_ns=None):
        """Publishes `msg` (a record of the topic's type, or its bytes) at simulated time
        `sim_time_ns` and wakes the subscribers; its header (sequence number, stamps) is
        filled here. Returns the sequence number sent."""
        data = msg if isinstance(msg, (bytes, bytearray, memoryview)) else msg.tobytes()
        src = sim_time_ns if source_sim_time_ns is None else source_sim_time_ns
        return self._pub.send(data, int(sim_time_ns), int(src))

    def sent(self):
        """Messages sent so far."""
        return self._pub.sent()


def _pid():
    import os

    return os.getpid()

"""flightstack from Python: services in the loop, the topics of a running system, and
recordings as numpy arrays.

    import flightstack

    run = flightstack.attach()               # the one running system (or attach("run-id"))
    print(run.topics())                      # the topics it has: ["plant/truth", ...]
    for truth in run.iterate("plant/truth"):  # each message, a numpy record (a copy)
        print(truth.header.sim_time_ns, truth.pos_g_m)

    data = flightstack.read("logs/paper-a-....mcap")
    data["plant/truth"]["pos_g_m"]           # an (n, 3) array, one row per message

A live run is reached through the stack's own runtime (`flightstack._native`, built from
the workspace's `python/native` crate with PyO3): the same ports, event services and wire
types as every Rust service, so a subscriber is woken by its topic's event and a
`flightstack.Service` plays a role of the run (see `service.py`). The wire types are
generated from the Rust types (`flightstack.wire`, by `launcher python-types`).
"""

from . import wire
from .live import (
    MAX_HELD_SAMPLES,
    Held,
    Publisher,
    Run,
    Subscriber,
    attach,
    dtype,
    message,
    runs,
)
from .recording import read
from .service import Service

__all__ = [
    "attach",
    "dtype",
    "message",
    "read",
    "runs",
    "Held",
    "MAX_HELD_SAMPLES",
    "Publisher",
    "Run",
    "Service",
    "Subscriber",
    "wire",
]

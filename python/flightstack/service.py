"""`Service`: a process of a run written in Python, playing one of its roles (estimator,
controller, guidance, mixer) in place of the Rust service. The scenario names it
(`[external.<role>] command = [...]`) and the launcher starts, supervises, restarts and
stops it like any service, with the command line every service takes (`--run-id`,
`--scenario`, `--mode`, and `--successor`, `--lockstep-blocks` when they apply).

    import flightstack

    svc = flightstack.Service("controller")
    state = svc.subscribe("estimator/state")
    wrench = svc.publisher("controller/wrench")
    for s in svc.each(state):                 # each estimate, until SIGTERM
        w = wrench.message()
        w.force_b_n = ...
        wrench.send(w, s.header.sim_time_ns, s.header.source_sim_time_ns)

In lockstep it takes each tick's input and publishes that tick's output before the next,
so the run stays deterministic; in real time it blocks on its input's event.
"""

import argparse
import json
import sys
import time

from . import _native
from .live import Publisher, Subscriber

__all__ = ["Service"]

ROLES = ("estimator", "controller", "guidance", "mixer")


class Service:
    """One role of a run. Reads the launcher's command line (`argv`, default
    `sys.argv[1:]`); `scenario` is the run's scenario as every service sees it (validated,
    `extends` resolved, defaults applied, the launcher's mode), `table` its resolved TOML."""

    def __init__(self, role, argv=None):
        if role not in ROLES:
            raise ValueError(f"a Python service plays one of {', '.join(ROLES)}, not '{role}'")
        p = argparse.ArgumentParser(prog=f"flightstack {role}")
        p.add_argument("--run-id", required=True)
        p.add_argument("--scenario", required=True)
        p.add_argument("--mode", choices=("lockstep", "realtime"))
        p.add_argument("--successor", action="store_true")
        p.add_argument("--lockstep-blocks", action="store_true")
        p.add_argument("--deadline-spin-us", type=int)
        a, _ = p.parse_known_args(sys.argv[1:] if argv is None else argv)
        self.role = role
        self.run_id = a.run_id
        self.successor = a.successor
        self.scenario = json.loads(_native.scenario_json(a.scenario, a.mode))
        import tomllib

        self.table = tomllib.loads(_native.scenario_text(a.scenario))
        self.mode = self.scenario["mode"]
        self.lockstep = self.mode == "lockstep"
        _native.install_stop()
        if not self.lockstep:
            waits = "block"
        elif a.lockstep_blocks:
            waits = "block-timed"
        else:
            waits = "poll"
        self._node = _native.Node(self.run_id, role, waits)
        self._node.arm_faults(a.scenario)
        self._health = self._node.health(role)
        self._ready = False
        self._state = None

    def subscribe(self, topic):
        """A `Subscriber` of `topic`, woken by its event (make them all before `ready`)."""
        return Subscriber(self._node.subscriber(topic), topic)

    def publisher(self, topic):
        """A `Publisher` of `topic`: reliable in lockstep (nothing is lost, a slow consumer
        paces the run), best effort in real time, as the Rust services' 1 kHz topics."""
        return Publisher(self._node.publisher(topic, self.lockstep), topic)

    def ready(self):
        """Reports READY: every port is made, the clock may start."""
        if not self._ready:
            self._health.set_state(_native.READY, 0)
            self._ready = True

    def stopping(self):
        """Whether SIGTERM (or SIGINT) asked the service to stop."""
        return _native.stop_requested()

    def each(self, sub, timeout_s=0.1):
        """Every message of `sub`, oldest first, until the service is asked to stop; READY
        is reported first. Each message's handling (from its taking to the next one's) is
        reported as one step on `health/<role>`. Ends with the final health report."""
        self.ready()
        try:
            while not self.stopping():
                m = sub.take()
                if m is None:
                    sub.wait(timeout_s)
                    continue
                t_in = time.monotonic_ns()
                t = sub.sim_time_ns
                yield m
                self.step(t, time.monotonic_ns() - t_in)
        finally:
            self.finish()

    def step(self, sim_ns, wall_ns=0, degraded=False):
        """Reports one step computed at simulated time `sim_ns` that took `wall_ns`."""
        state = _native.DEGRADED if degraded else _native.RUNNING
        if state != self._state:
            self._health.set_state(state, int(sim_ns))
            self._state = state
        self._health.step(int(sim_ns), int(wall_ns))

    def rejected(self, n=1):
        """Counts `n` inputs refused (not finite, out of range)."""
        self._health.rejected(n)

    def finish(self):
        """The final health report (STOPPING); the node is removed."""
        if self._node is not None:
            self._health.finish()
            self._node.close()
            self._node = None

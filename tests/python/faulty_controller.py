"""python/examples/pd_controller.py with a bug from simulated time AT on: the tests' Python
service that fails as a Rust one can.

Usage (as an [external.controller] command): faulty_controller.py KIND AT-S [service args]
KIND: raise (an exception: the process exits 1), hang (stops publishing, deaf to SIGTERM),
nan (NaN forces for 20 ms). A successor (--successor, after a restart) has no bug.
"""

import pathlib
import runpy
import sys
import time

import flightstack

kind, at_ns = sys.argv.pop(1), int(float(sys.argv.pop(1)) * 1e9)
if kind not in ("raise", "hang", "nan"):
    raise SystemExit(f"faulty_controller.py: KIND is raise, hang or nan, not {kind}")
buggy = "--successor" not in sys.argv
send = flightstack.Publisher.send


def faulty_send(self, msg, sim_time_ns, source_sim_time_ns=None):
    if buggy and self.topic == "controller/wrench" and sim_time_ns >= at_ns:
        if kind == "raise":
            raise RuntimeError(f"a bug in the controller at t = {sim_time_ns / 1e9:.3f} s")
        if kind == "hang":
            while True:
                time.sleep(3600)
        if kind == "nan" and sim_time_ns < at_ns + 20_000_000:
            msg.force_b_n[:] = float("nan")
    return send(self, msg, sim_time_ns, source_sim_time_ns)


flightstack.Publisher.send = faulty_send
example = pathlib.Path(__file__).resolve().parents[2] / "python/examples/pd_controller.py"
runpy.run_path(str(example), run_name="__main__")

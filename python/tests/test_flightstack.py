"""The flightstack package's own tests, against real runs of the stack's release binaries
(`cargo build --release` first; `FS_BIN_DIR` names another directory of them).

    python -m pytest python/tests
"""

import os
import pathlib
import subprocess
import time

import numpy as np
import pytest

import flightstack

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = pathlib.Path(os.environ.get("FS_BIN_DIR", ROOT / "target" / "release"))


def launcher(*args, timeout=120):
    """`launcher ARGS` run to its end; its completed process."""
    exe = BIN / "launcher"
    if not exe.exists():
        pytest.fail(f"{exe} is missing: build the stack first (cargo build --release)")
    return subprocess.run(
        [str(exe), *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )


def fly(tmp_path, scenario, run_id, *extra):
    """A lockstep flight of `scenario`, recorded into `tmp_path`; its recording's path."""
    out = launcher(
        "start", f"scenarios/{scenario}", "--run-id", run_id, "--output-dir", str(tmp_path), *extra
    )
    assert out.returncode == 0, out.stdout + out.stderr
    return tmp_path / f"{run_id}.mcap"


def test_attach_without_a_run_names_what_is_missing():
    with pytest.raises(LookupError, match="no running system 'py-none-"):
        flightstack.attach(f"py-none-{os.getpid()}")
    # Nor does a Run of a missing system make one appear.
    with pytest.raises(LookupError, match="no running system 'py-ghost-"):
        flightstack.Run(f"py-ghost-{os.getpid()}")
    assert f"py-ghost-{os.getpid()}" not in flightstack.runs()
    if not flightstack.runs():
        with pytest.raises(LookupError, match="no running system found"):
            flightstack.attach()


def test_read_gives_the_cdr_and_the_json_recording_of_one_flight_alike(tmp_path):
    """One lockstep flight recorded in CDR and in JSON: the same topics, the same number of
    messages each, and the same values (CDR: structured arrays; JSON: decoded objects)."""
    pid = os.getpid()
    cdr = flightstack.read(fly(tmp_path, "quad-plus-roll-step.toml", f"py-cdr-{pid}"))
    js = flightstack.read(
        fly(tmp_path, "quad-plus-roll-step.toml", f"py-json-{pid}", "--encoding", "json")
    )
    assert set(cdr) == set(js)
    truth = cdr["plant/truth"]
    assert truth.dtype.names is not None and "pos_g_m" in truth.dtype.names
    assert truth["pos_g_m"].shape == (len(truth), 3)
    assert list(truth["header"]["seq"][:3]) == [0, 1, 2]
    # JSON channels: arrays of decoded objects, the derived views too.
    assert js["plant/truth"].dtype == object
    assert cdr["tf"].dtype == object and len(cdr["tf"]) > 0
    for topic in ("plant/truth", "controller/wrench", "mixer/actuators", "commander/setpoint"):
        assert len(cdr[topic]) == len(js[topic]) > 0, topic
    # The values agree, to the bit (JSON keeps every digit of a double).
    for k in (0, len(truth) // 2, len(truth) - 1):
        got = np.array(js["plant/truth"][k]["pos_g_m"], dtype=float)
        assert np.array_equal(got, truth["pos_g_m"][k]), k
    # `topics` limits what is read.
    only = flightstack.read(
        tmp_path / f"py-cdr-{pid}.mcap", topics=["plant/truth", "/mixer/actuators"]
    )
    assert set(only) == {"plant/truth", "mixer/actuators"}


def test_a_live_run_is_found_without_its_id_and_lists_its_topics():
    run_id = f"py-live-{os.getpid()}"
    proc = subprocess.Popen(
        [
            str(BIN / "launcher"),
            "start",
            "scenarios/paper-a.toml",
            "--mode",
            "realtime",
            "--no-record",
            "--run-id",
            run_id,
        ],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        t0 = time.monotonic()
        while run_id not in flightstack.runs():
            assert proc.poll() is None, "the run ended before it appeared"
            assert time.monotonic() - t0 < 30, "the run never appeared"
            time.sleep(0.01)
        # The only one running: attach() finds it without its id.
        run = flightstack.attach()
        assert run.id == run_id
        # The services appear as the processes start: all of the flight's within 10 s.
        want = {"plant/truth", "estimator/state", "controller/wrench", "mixer/actuators",
                "guidance/plan"}
        t0 = time.monotonic()
        topics = []
        while not want <= set(topics) and time.monotonic() - t0 < 10:
            topics = run.topics()
            time.sleep(0.01)
        assert want <= set(topics), topics
        assert "plant/battery" not in topics, "a tilt-quad has no battery topic"
        # A topic the stack has not: a KeyError naming the ones it has.
        with pytest.raises(KeyError, match="plant/truth"):
            run.subscribe("no/such/topic")
        seqs = []
        for truth in run.iterate("plant/truth", timeout_s=10):
            seqs.append(truth.header.seq)
            if len(seqs) == 200:
                break
        assert len(seqs) == 200
        assert seqs == list(range(seqs[0], seqs[0] + 200)), "a gap in the live truth"
    finally:
        proc.terminate()
        proc.wait(timeout=30)


@pytest.fixture
def live_run():
    """A realtime paper-a run held at its wayset for a minute, unrecorded, until the test ends;
    its `Run`."""
    run_id = f"py-nat-{os.getpid()}"
    proc = subprocess.Popen(
        [str(BIN / "launcher"), "start", "scenarios/paper-a.toml", "--mode", "realtime",
         "--no-record", "--run-id", run_id, "--set", "end.hold-s=60",
         "--set", "end.time-limit-s=70"],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    try:
        t0 = time.monotonic()
        while run_id not in flightstack.runs():
            assert proc.poll() is None, "the run ended before it appeared"
            assert time.monotonic() - t0 < 30, "the run never appeared"
            time.sleep(0.01)
        run = flightstack.Run(run_id)
        yield run
        run.close()
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_a_wait_is_woken_by_the_topic_s_event_and_takes_every_message(live_run):
    sub = live_run.subscribe("plant/truth")
    assert sub.wait(10.0), "no plant/truth within 10 s"
    seqs, cpu0, t0 = [], time.process_time(), time.monotonic()
    while len(seqs) < 500:
        assert sub.wait(1.0) or sub.take() is not None
        seqs.extend(int(m.header.seq) for m in sub.take_all())
    cpu = time.process_time() - cpu0
    wall = time.monotonic() - t0
    # Every message, in order, and copies that can be changed.
    assert seqs[:500] == list(range(seqs[0], seqs[0] + 500)), "a gap"
    assert sub.gaps == 0
    # Blocked in the kernel between messages: far less CPU than wall time.
    assert cpu < 0.5 * wall, (cpu, wall)


def test_a_view_is_read_only_and_its_sample_goes_back_when_the_block_ends(live_run):
    sub = live_run.subscribe("plant/truth")
    held = 0
    t0 = time.monotonic()
    # Far more views than the publisher has samples: each goes back at the end of its block.
    while held < 3000:
        assert time.monotonic() - t0 < 30, f"only {held} views in 30 s"
        v = sub.view()
        if v is None:
            sub.wait(1.0)
            continue
        with v as m:
            assert m.header.sim_time_ns >= 0
            with pytest.raises(ValueError, match="read-only"):
                m.pos_g_m[0] = 1.0
        # The block's name still refers to the record: the sample waits for it.
        assert v.held
        del m
        assert not v.held
        held += 1
    assert sub.gaps == 0
    # Holding: at most MAX_HELD_SAMPLES at once; one more is an error naming the limit.
    views = []
    while len(views) < flightstack.MAX_HELD_SAMPLES:
        v = sub.view()
        if v is None:
            sub.wait(1.0)
            continue
        views.append(v)
    # A message queued, which the subscriber may not hold.
    assert sub.wait(5.0)
    with pytest.raises(RuntimeError, match="MAX_HELD_SAMPLES"):
        sub.view()
    # An array of a released view keeps its sample until the array goes.
    kept = views[0].message
    views[0].release()
    assert views[0].held, "a live array of it holds the sample"
    del kept
    assert not views[0].held
    for v in views[1:]:
        v.release()


def test_a_publisher_stamps_the_header_and_wakes_its_subscribers(live_run):
    # A topic nobody else publishes on a tilt-quad run.
    pub = live_run.publisher("commander/reference", reliable=False)
    sub = live_run.subscribe("commander/reference")
    m = pub.message()
    m.pos_g_m = [1.0, 2.0, 3.0]
    m.header.seq = 999  # stamped over
    assert pub.send(m, 5_000_000, 4_000_000) == 0
    assert pub.send(m, 6_000_000) == 1
    assert sub.wait(5.0)
    got = sub.take_all()
    assert [int(g.header.seq) for g in got] == [0, 1]
    assert [int(g.header.sim_time_ns) for g in got] == [5_000_000, 6_000_000]
    assert [int(g.header.source_sim_time_ns) for g in got] == [4_000_000, 6_000_000]
    assert all(int(g.header.wall_publish_ns) > 0 for g in got)
    assert list(got[0].pos_g_m) == [1.0, 2.0, 3.0]
    with pytest.raises(ValueError, match="88 bytes"):
        live_run.publisher("controller/wrench", reliable=False).send(b"short", 0)


def test_the_native_module_names_what_is_wrong():
    from flightstack import _native

    with pytest.raises(KeyError, match="no topic 'no/such'"):
        flightstack.dtype("no/such")
    with pytest.raises(ValueError, match="waits must be"):
        _native.Node("py-x", "n", "spin")
    with pytest.raises(ValueError, match="mode must be"):
        _native.scenario_json(str(ROOT / "scenarios/paper-b.toml"), "fast")
    with pytest.raises(ValueError, match="paper-zz"):
        _native.scenario_json(str(ROOT / "scenarios/paper-zz.toml"))
    sc = __import__("json").loads(_native.scenario_json(str(ROOT / "scenarios/paper-b.toml")))
    assert sc["gains"]["k1"] == 225.0 and sc["vehicle"]["mass_kg"] == 2.132
    assert [t for t, _, _ in _native.topics()][:2] == ["plant/truth", "plant/imu"]

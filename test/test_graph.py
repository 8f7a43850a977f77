"""Launch tests: the real multi-process node graph over DDS (loopback only).

Each test starts the node processes with its own ROS_DOMAIN_ID, checks topics, values and
shutdown, and ends exactly the processes it started (by PID) within a time bound.  No test
asserts a wall-clock time: where speed matters, a figure is compared with another of the
same run (a death is seen before the lockstep timeout would have fired, and so on).
"""
import os
import random
import signal
import subprocess
import sys
import threading
import time

import pytest

from graphkit import (DOMAIN, OVERRIDES, PLANT, SHORT, SHORT_60, SHORT_60_TICKS, SHORT_TICKS,  # noqa: I100
                      PlantGraph, Probe, batch, hostile_messages)

from flywheel_hybrid.params import default_config_files, load_params
from flywheel_hybrid.ros import contract
from flywheel_hybrid.ros.graph import graph_env, log_tail
from flywheel_hybrid.ros.shm import shm_clean
from flywheel_hybrid.ros.launcher import run_graph
from flywheel_hybrid.ros.nodes.lifetime import TEARDOWN_CUT_MARK

pytestmark = pytest.mark.timeout(300)
CONTROL = ("driver", "pedal_translation", "steering_management", "component_controllers")


@pytest.fixture
def short_cycle(tmp_path):
    path = tmp_path / "short.csv"
    path.write_text(SHORT)
    return str(path)


@pytest.fixture
def long_cycle(tmp_path):
    """For a fault at a random tick of a lockstep run: still running when it comes (``SHORT_60``)."""
    path = tmp_path / "long.csv"
    path.write_text(SHORT_60)
    return str(path)


def _read_mcap(path, topic):
    from mcap_ros2.reader import read_ros2_messages
    return [m.ros_msg for m in read_ros2_messages(path, topics=[topic])]


def test_lockstep_graph_with_the_public_executor_equals_batch(short_cycle, tmp_path):
    """``spin_mode: executor``: every node waits through rclpy's public SingleThreadedExecutor
    instead of the wait set; the run is the batch run to the bit (the speed of both is
    compared by scripts/bench_chain.py, not here)."""
    g = run_graph("hybrid", short_cycle, False, default_config_files(), dict(OVERRIDES, spin_mode="executor"),
                  str(tmp_path / "rec"), DOMAIN + 37, 240.0)
    assert g["outcome"] == "done" and g["exit_code"] == 0, g["reason"]
    ref = batch("hybrid", short_cycle)
    assert g["plant"]["results"]["fuel_g"] == ref["fuel_g"] and g["plant"]["results"]["energy_kj"] == ref["energy_kj"]
    assert g["plant"]["applied_commands"] == {"fresh": SHORT_TICKS, "late": 0, "safe": 0}
    logs = tmp_path / "rec" / "logs" / "hybrid"
    for node in CONTROL + ("plant_simulator",):
        assert "'spin_mode': 'executor'" in (logs / f"{node}.log").read_text(), node


def test_lockstep_control_nodes_take_each_tick_in_one_wake_up(short_cycle, tmp_path):
    """``lockstep_wake: upstream`` (shipped): a control node with an upstream input wakes on it and
    takes the tick's measurement in the same batch, and the recorder takes what has arrived every
    ``recorder_take_period_s``; ``every_input``/0 wakes them on every arrival.  Both runs are the
    batch run to the bit, with a complete recording; the wake-ups are counted by the nodes
    themselves (``input_batches``), their speed is compared by scripts/bench_chain.py."""
    ref = batch("hybrid", short_cycle)
    batches = {}
    for i, (wake, period) in enumerate((("upstream", 0.01), ("every_input", 0.0))):
        g = run_graph("hybrid", short_cycle, False, default_config_files(),
                      dict(OVERRIDES, lockstep_wake=wake, recorder_take_period_s=period),
                      str(tmp_path / wake), DOMAIN + 40 + i, 240.0)
        assert g["outcome"] == "done" and g["exit_code"] == 0, g["reason"]
        res = g["plant"]["results"]
        assert res["fuel_g"] == ref["fuel_g"] and res["energy_kj"] == ref["energy_kj"]
        assert g["plant"]["applied_commands"] == {"fresh": SHORT_TICKS, "late": 0, "safe": 0}
        assert g["recording"]["missing_total"] == 0, g["recording"]
        batches[wake] = {n: h["input_batches"] for n, h in g["health"].items() if n in CONTROL + ("recorder",)}
        assert all(h["input_cpu_s"] > 0.0 for h in g["health"].values()), g["health"]   # CPU while input flowed
    for node in ("pedal_translation", "steering_management", "component_controllers"):
        # one wake-up a tick, and a few for /diagnostics (every node's health once a second)
        assert SHORT_TICKS <= batches["upstream"][node] <= 1.1 * SHORT_TICKS, batches
        assert batches["every_input"][node] > batches["upstream"][node], batches
    # the recorder: 14 messages a tick, at most one batch per take period (the run is longer than 1 s)
    assert batches["upstream"]["recorder"] < batches["every_input"]["recorder"] / 3, batches


def _sched_fifo_allowed() -> bool:
    """Whether this host lets a process take SCHED_FIFO at the shipped ``realtime_priority``
    (asked in a child, which then ends)."""
    prio = load_params().realtime_priority
    probe = f"import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param({prio}))"
    return subprocess.run([sys.executable, "-c", probe], stderr=subprocess.DEVNULL, timeout=60).returncode == 0


def test_lockstep_in_the_realtime_mode_equals_batch(short_cycle, tmp_path):
    """``lockstep_realtime``: the nodes take the real-time mode in lockstep too (where the OS lets
    them) and the run is still the batch run to the bit, with a complete recording; its speed is
    compared by scripts/bench_chain.py."""
    g = run_graph("hybrid", short_cycle, False, default_config_files(), dict(OVERRIDES, lockstep_realtime=True),
                  str(tmp_path / "rec"), DOMAIN + 42, 240.0)
    assert g["outcome"] == "done" and g["exit_code"] == 0, g["reason"]
    ref = batch("hybrid", short_cycle)
    res = g["plant"]["results"]
    assert res["fuel_g"] == ref["fuel_g"] and res["energy_kj"] == ref["energy_kj"]
    assert g["plant"]["applied_commands"] == {"fresh": SHORT_TICKS, "late": 0, "safe": 0}
    assert g["recording"]["missing_total"] == 0, g["recording"]
    fifo = _sched_fifo_allowed()
    for node in CONTROL + ("plant_simulator",):
        rt = g["health"][node]["realtime"]
        assert rt["sched_fifo"] is fifo and rt["gc_frozen"] is True, (node, rt)
    # off the chain, yet it must keep pace with it: its own thread at the lowest SCHED_FIFO priority
    # (a loaded soak run lost 717 messages when it stayed on the normal scheduler)
    rec = g["health"]["recorder"]["realtime"]
    assert rec["sched_fifo"] is fifo and rec.get("sched_fifo_priority") == 1 and rec["gc_frozen"] is False, rec


@pytest.mark.parametrize("driveline,plant,k", [("hybrid", "sim", 1), ("direct", "sim", 2), ("hybrid", "bus", 17)])
def test_lockstep_graph_equals_batch_and_records(short_cycle, tmp_path, driveline, plant, k):
    """Both plant choices: the simulator node, or the bridge + bus-side vehicle over a host-local CAN bus."""
    rec = tmp_path / "rec"
    g = run_graph(driveline, short_cycle, False, default_config_files(), OVERRIDES, str(rec), DOMAIN + k, 240.0,
                  plant=plant)
    assert g["outcome"] == "done" and g["exit_code"] == 0, g["reason"]
    assert all(n["exit_code"] == 0 for n in g["nodes"]), (g["nodes"], g["killed_at_stop"], g["failed_at_stop"])
    assert len({n["pid"] for n in g["nodes"]}) == len(PLANT[plant].nodes)
    assert g["shm_segments_left"] == 0, g["shm_left"]         # this run's own files only
    res = g["plant"]["results"]
    ref = batch(driveline, short_cycle, plant)
    assert res["fuel_g"] == ref["fuel_g"]                       # same stepping path: to the bit
    assert res["engine_starts"] == ref["engine_starts"] >= 1
    assert res["energy_kj"] == ref["energy_kj"]
    # one run monitor for both: trace, window, engine speed and drive quality agree to the bit too
    for key in ("trace_miss_s", "flywheel_speed_min_rad_s", "flywheel_speed_max_rad_s", "flywheel_window_violation_s",
                "engine_speed_max_rad_s", "drive_quality", "fuel_l_per_100km"):
        assert res[key] == ref[key], key
    assert g["plant"]["ticks"] == SHORT_TICKS
    assert g["plant"]["applied_commands"] == {"fresh": SHORT_TICKS, "late": 0, "safe": 0}
    assert not any(PLANT[plant].drops(g["plant"]).values()), g["plant"]["bus"]
    recd = g["recording"]
    assert recd["missing_total"] == 0
    assert all(recd["counts"][t.name] == SHORT_TICKS for t in contract.CONTROL_TOPICS), recd["counts"]
    for t in contract.CONTROL_TOPICS:
        assert len(_read_mcap(recd["mcap"], "/" + t.name)) == SHORT_TICKS
    assert len(_read_mcap(recd["mcap"], "/clock")) == SHORT_TICKS      # transient local: every tick's clock
    lines = open(recd["csv"]).read().splitlines()
    assert len(lines) == SHORT_TICKS + 1 and lines[0].startswith("tick,t_s,")
    # every node reported ready before tick 0 and ended cleanly; no refusals on the happy path
    assert all(g["health"][n]["state"] == "stopped" for n in CONTROL + ("recorder",)), g["health"]
    assert all(not g["health"][n]["refused"] for n in CONTROL), g["health"]
    # the plant's from its results file: its statuses can all come before the supervisor's graph names
    # their writer (CI, stop 20: a 2.4 s lockstep run); held, they are taken when it does
    assert g["plant"]["refused"] == {}, g["plant"]
    # each node's spin health is in the JSON: its longest wait for input, at a time within the run
    for n in CONTROL + ("recorder",):
        h = g["health"][n]
        assert h["max_input_gap_ms"] > 0.0 and 0.0 <= h["max_input_gap_at_s"] < 600.0, (n, h)


def test_start_up_waits_for_a_late_node(short_cycle, tmp_path):
    """The plant starts only when every edge is matched: the controllers come 8 s late."""
    probe = Probe(DOMAIN + 3)
    late = "component_controllers"
    try:
        with PlantGraph(tmp_path, DOMAIN + 3, short_cycle, nodes=tuple(n for n in PLANT["sim"].nodes
                                                                       if n != late)) as run:
            assert probe.spin_until(lambda: probe.state("plant_simulator") == "waiting"
                                    and probe.state("recorder") is not None, 120.0)
            probe.spin_until(lambda: False, 8.0)
            assert probe.tick == -1, "the plant started without the controllers"
            run.graph.start(late)
            assert probe.spin_until(run.plant_ended, 240.0)
    finally:
        probe.close()
    assert run.codes["plant_simulator"] == 0, run.codes
    assert run.results()["results"]["fuel_g"] == batch("hybrid", short_cycle)["fuel_g"]
    log = run.log("plant_simulator")
    assert "waiting for the graph" in log and "actuator_command <- component_controllers" in log


@pytest.mark.parametrize("plant,k", [("sim", 4), ("bus", 20)])
def test_hostile_inputs_are_refused_counted_and_change_nothing(short_cycle, tmp_path, plant, k):
    """Bad ticks (NaN, +-inf, 1e12, -1, 0.5), wrong lengths and NaN fields on every input topic,
    from impersonators of each legitimate publisher and from a foreign node: every process
    stays alive, every message is refused and counted, and the run is the batch run to the bit."""
    probe = Probe(DOMAIN + k, impersonate=contract.CONTROL_TOPICS)
    facts = PLANT[plant]
    sent = {}
    try:
        with PlantGraph(tmp_path, DOMAIN + k, short_cycle, plant) as run:
            # every writer of the probe matched by every reader of its topic (and, for the
            # measurement, by the probe's own listener), else a message sent now is not theirs to refuse;
            # not a fixed wait, and early: a fast host ran the whole lockstep cycle in 2.4 s, the probe's
            # own view of the tick lags (it takes the measurements one by one), and a CI run that waited
            # for tick 300 and 1 s more sent into a plant that had ended 1 s before
            want = {t.name: len(contract.expected_subscribers(t, facts.nodes)) + (t is contract.MEASUREMENT)
                    for t in contract.CONTROL_TOPICS}
            assert probe.spin_until(lambda: probe.tick >= 10 and all(
                probe.readers(name) >= n and probe.readers(name, fake=True) >= n for name, n in want.items()),
                120.0), ("graph did not start", probe.tick,
                         {n: (probe.readers(n), probe.readers(n, True)) for n in want})
            tick = probe.tick + 3
            for topic in contract.CONTROL_TOPICS:
                msgs = hostile_messages(topic, tick)
                for data in msgs:
                    probe.send(topic.name, data, fake=True)
                    probe.send(topic.name, data)
                sent[topic.name] = len(msgs)
            assert not run.plant_ended(), "the run ended before the hostile messages were sent: nothing tested"
            assert probe.spin_until(run.plant_ended, 240.0)
            alive = {n: p.poll() is None for n, p in run.procs.items() if n != facts.node}
        probe.spin_until(lambda: all(probe.state(n) == "stopped" for n in CONTROL + ("recorder",)), 20.0)
    finally:
        probe.close()
    assert all(alive.values()), alive
    assert all(c == 0 for c in run.codes.values()), (run.codes, run.graph.stop_report())
    doc = run.results()
    ref = batch("hybrid", short_cycle, plant)
    assert doc["results"]["fuel_g"] == ref["fuel_g"] and doc["results"]["energy_kj"] == ref["energy_kj"]
    final = {n: probe.health[n]["stopped"] for n in CONTROL + (facts.node,)}
    for topic in contract.CONTROL_TOPICS:
        for node in contract.expected_subscribers(topic, facts.nodes):
            if node == "recorder":
                continue
            # each hostile message twice: once impersonated (decode path / tick window), once foreign
            assert final[node]["refused"].get(topic.name) == 2 * sent[topic.name], (node, topic.name, final[node])
    # DDS keeps order per writer, not across the two: the last refusal is the last hostile message
    # (NaN fields) from one of them, refused for its sender (foreign) or its fields (impersonated);
    # a CI run of 945d1d6 saw the impersonated copy last
    reason = final[facts.node]["last_reason"]["actuator_command"]
    foreign = ": sender " in reason and " is not component_controllers in namespace " in reason
    assert reason.startswith("actuator_command: ") and (foreign or reason.endswith(": not finite (nan)")), reason
    # the in-range command for tick 1e12 was refused by the tick window, never applied
    assert doc["applied_commands"] == {"fresh": SHORT_TICKS, "late": 0, "safe": 0}
    assert not any(facts.drops(doc).values()), doc["bus"]


def test_flood_does_not_stall_lockstep(short_cycle, tmp_path):
    """Seconds of wrong-length and stale messages at full rate on every topic (impersonated
    and foreign): the lockstep run still completes, equal to batch."""
    probe = Probe(DOMAIN + 5, impersonate=contract.CONTROL_TOPICS)
    n_sent = 0
    try:
        with PlantGraph(tmp_path, DOMAIN + 5, short_cycle) as run:
            assert probe.spin_until(lambda: probe.tick >= 100, 120.0)
            t_end = time.monotonic() + 3.0
            while time.monotonic() < t_end:
                for topic in contract.CONTROL_TOPICS:
                    probe.send(topic.name, [1.0, 2.0], fake=True)
                    probe.send(topic.name, [0.0] * topic.size)        # tick 0: stale, and foreign
                    n_sent += 2
            assert probe.spin_until(run.plant_ended, 240.0)
    finally:
        probe.close()
    assert run.codes["plant_simulator"] == 0, run.codes
    doc = run.results()
    assert doc["state"] == "done" and doc["results"]["fuel_g"] == batch("hybrid", short_cycle)["fuel_g"]
    assert n_sent > 1000


def _kill_at_random_tick(probe, graph, name, rng, lo=150, hi=1500):
    kill_tick = rng.randint(lo, hi)
    assert probe.spin_until(lambda: probe.tick >= kill_tick, 180.0), "graph did not reach the tick"
    graph.procs[name].send_signal(signal.SIGKILL)
    return probe.tick


def _in_background(fn, domain):
    """``on_start`` hook: run ``fn(probe, graph)`` in a thread with its own probe in ``domain``."""
    def start(graph):
        def body():
            probe = Probe(domain)
            try:
                fn(probe, graph)
            finally:
                probe.close()
        threading.Thread(target=body, daemon=True).start()
    return start


@pytest.mark.parametrize("plant,k", [("sim", 6), ("bus", 18)])
def test_lockstep_death_without_respawn_fails_fast_and_safe(long_cycle, tmp_path, plant, k):
    rec = tmp_path / "rec"
    # a lockstep timeout far longer than the run: the death must be seen by the supervisor
    over = dict(OVERRIDES, lockstep_timeout_s=600.0)
    result = {}

    def kill(probe, graph):
        result["killed_at"] = _kill_at_random_tick(probe, graph, "steering_management", random.Random(k))

    try:
        g = run_graph("hybrid", long_cycle, False, default_config_files(), over, str(rec), DOMAIN + k, 240.0,
                      on_start=_in_background(kill, DOMAIN + k), plant=plant)
    finally:
        shm_clean()
    assert g["outcome"] == "failed" and g["exit_code"] == 3, g
    assert "steering_management" in g["reason"] and "died" in g["reason"], g["reason"]
    doc = g["plant"]
    assert result["killed_at"] - 5 <= doc["ticks"] < SHORT_60_TICKS
    entry = doc["safe_entries"][0]
    assert entry["tick"] - entry["death_seen_at_tick"] <= 3
    codes = {n["name"]: n["exit_code"] for n in g["nodes"]}
    assert codes["steering_management"] == -signal.SIGKILL
    others = {n: c for n, c in codes.items() if n not in ("steering_management", PLANT[plant].node)}
    assert all(c == 0 for c in others.values()), (codes, g["killed_at_stop"], g["failed_at_stop"])


@pytest.mark.parametrize("plant,k", [("sim", 31), ("bus", 32)])
def test_a_node_dead_before_the_graph_is_ready_fails_the_run_at_once(short_cycle, tmp_path, plant, k):
    """A control node that dies during start-up (here SIGKILLed as soon as it is started; a CI run
    saw one end with SIGSEGV) ends the run as failed with that reason, without --respawn.  The
    graph's start-up timeout is longer than the launcher's, so waiting it out would end the run
    as a launcher timeout instead: the outcome alone shows the plant did not wait."""
    over = dict(OVERRIDES, graph_start_timeout_s=3600.0)

    def kill(graph):
        graph.procs["component_controllers"].send_signal(signal.SIGKILL)

    try:
        g = run_graph("hybrid", short_cycle, False, default_config_files(), over, str(tmp_path / "rec"),
                      DOMAIN + k, 120.0, on_start=kill, plant=plant)
    finally:
        shm_clean()
    assert g["outcome"] == "failed" and g["exit_code"] == 3, (g["outcome"], g["reason"])
    assert g["reason"] == "node(s) ['component_controllers'] died before the graph was ready (no --respawn)"
    assert g["plant"]["ticks"] == 0
    codes = {n["name"]: n["exit_code"] for n in g["nodes"]}
    assert codes["component_controllers"] == -signal.SIGKILL
    others = {n: c for n, c in codes.items() if n not in ("component_controllers", PLANT[plant].node)}
    assert all(c == 0 for c in others.values()), (codes, g["killed_at_stop"], g["failed_at_stop"])


RESPAWN_CASES = [(plant, n, k0 + i) for plant, k0 in (("sim", 7), ("bus", 21)) for i, n in enumerate(CONTROL)]


@pytest.mark.parametrize("plant,victim,k", RESPAWN_CASES)
def test_lockstep_respawn_equals_batch(tmp_path, plant, victim, k):
    """Each control node SIGKILLed at a random tick and restarted: the run is the batch run to the bit."""
    rec = tmp_path / "rec"
    facts = PLANT[plant]
    cycle = tmp_path / "respawn.csv"
    cycle.write_text(facts.respawn_cycle)

    killed = {}

    def kill(probe, graph):
        _kill_at_random_tick(probe, graph, victim, random.Random(k), *facts.respawn_kill_ticks)
        killed["at_s"] = time.monotonic()       # the kill came before this (CLOCK_MONOTONIC, host-wide)

    try:
        g = run_graph("hybrid", str(cycle), False, default_config_files(),
                      dict(OVERRIDES, **dict(facts.respawn_overrides)), str(rec), DOMAIN + k, 240.0,
                      respawn=True, on_start=_in_background(kill, DOMAIN + k), plant=plant)
    finally:
        shm_clean()
    assert g["outcome"] == "done", g["reason"]
    assert g["respawns"] == {victim: 1}, g["events"]
    ref = batch("hybrid", str(cycle), plant)
    assert g["plant"]["results"]["fuel_g"] == ref["fuel_g"]
    assert g["plant"]["results"]["energy_kj"] == ref["energy_kj"]
    assert g["plant"]["applied_commands"]["safe"] == 0
    assert any(e.get("back") for e in g["events"]), g["events"]
    # the kill came before the plant published its last measurement, so the old process could not
    # answer the last tick: the restarted one did (a kill after the run's end gives a run equal to
    # batch, and a back, too: CI of stop 19).  One clock for every process of the host, no duration.
    assert killed["at_s"] < g["plant"]["last_measurement_monotonic_s"], (killed, g["plant"]["wall_s"])


@pytest.mark.parametrize("plant,k", [("sim", 11), ("bus", 25)])
def test_realtime_death_goes_safe_within_3_ticks_and_recovers_with_respawn(short_cycle, tmp_path, plant, k):
    rec = tmp_path / "rec"

    def kill(probe, graph):
        _kill_at_random_tick(probe, graph, "steering_management", random.Random(11), 300, 700)

    try:
        g = run_graph("hybrid", short_cycle, True, default_config_files(), OVERRIDES, str(rec), DOMAIN + k, 240.0,
                      respawn=True, on_start=_in_background(kill, DOMAIN + k), plant=plant)
    finally:
        shm_clean()
    assert g["outcome"] == "done", g["reason"]
    doc = g["plant"]
    deaths = [e for e in doc["safe_entries"] if e["death_seen_at_tick"] is not None
              and e["tick"] >= e["death_seen_at_tick"]]
    assert deaths, doc["safe_entries"]
    assert deaths[0]["tick"] - deaths[0]["death_seen_at_tick"] <= 3
    # the safe state ends within 1 s (100 ticks of 10 ms) of the node's return (the supervisor's 'back')
    assert any(e.get("back") for e in g["events"]), g["events"]
    left = deaths[0]
    assert left.get("left_at_tick") is not None and left["back_seen_at_tick"] is not None, doc["safe_entries"]
    plant_log = log_tail(str(rec / "logs" / "hybrid" / f"{PLANT[plant].node}.log"))
    assert left["left_at_tick"] - left["back_seen_at_tick"] <= 100, (doc["safe_entries"], g["events"], plant_log)
    assert doc["applied_commands"]["fresh"] > 0
    cmds = [list(m.data) for m in _read_mcap(g["recording"]["mcap"], "/actuator_command")]
    assert cmds, "nothing recorded"


def test_forged_and_malformed_health_cannot_end_or_crash_the_run(long_cycle, tmp_path):
    """A participant claims to be the plant ('done'), sends a broken supervisor report and junk
    values: the launcher and the nodes ignore them; the run completes equal to batch."""
    rec = tmp_path / "rec"
    forged = {}

    def forge(probe, graph):
        probe.spin_until(lambda: probe.tick >= 200, 180.0)
        for _ in range(20):
            probe.forge_status("plant_simulator", "done", results="null", ticks="1")
            probe.forge_status(contract.SUPERVISOR, "running", dead='["steering_management"]', respawn="true")
            probe.forge_status("driver", None, refused="{not json")
            probe.spin_until(lambda: False, 0.05)
        forged["plant_running_after"] = graph.procs["plant_simulator"].poll() is None

    g = run_graph("hybrid", long_cycle, False, default_config_files(), OVERRIDES, str(rec), DOMAIN + 12, 240.0,
                  on_start=_in_background(forge, DOMAIN + 12))
    assert forged == {"plant_running_after": True}, "the forgeries did not all come during the run"
    assert g["outcome"] == "done", g["reason"]
    assert g["plant"]["ticks"] == SHORT_60_TICKS
    assert g["plant"]["results"]["fuel_g"] == batch("hybrid", long_cycle)["fuel_g"]
    assert g["plant"]["applied_commands"]["safe"] == 0


def test_dead_recorder_leaves_the_run_going_degraded(long_cycle, tmp_path):
    """SIGKILL of the recorder mid-run: the control run completes equal to batch, says it is
    degraded, and the killed recording is still readable after recovery."""
    rec = tmp_path / "rec"

    def kill(probe, graph):
        _kill_at_random_tick(probe, graph, "recorder", random.Random(19), 300, 1200)

    try:
        g = run_graph("hybrid", long_cycle, False, default_config_files(), OVERRIDES, str(rec), DOMAIN + 19, 240.0,
                      on_start=_in_background(kill, DOMAIN + 19))
    finally:
        shm_clean()
    assert g["outcome"] == "done" and g["exit_code"] == 0, g["reason"]
    assert g["degraded"] and "recorder" in g["degraded"][0], g["degraded"]
    assert g["plant"]["results"]["fuel_g"] == batch("hybrid", long_cycle)["fuel_g"]
    from flywheel_hybrid.ros.mcap_recover import recover_recording
    reports = recover_recording(str(rec / "hybrid_long"))
    assert reports and reports[0].messages > 0, reports


@pytest.mark.parametrize("arg,needle", [("vehicle_mass_kg:=-5.0", "vehicle_mass_kg"),
                                        ("vehicle_mass_kg:=heavy", "vehicle_mass_kg"),
                                        ("driveline:=electric", "driveline")])
def test_node_refuses_bad_parameter(arg, needle):
    env = graph_env(DOMAIN + 13)
    r = subprocess.run([sys.executable, "-m", "flywheel_hybrid.ros.nodes.driver", "--ros-args", "-p", arg],
                       env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    assert needle in r.stderr and "parameter error" in r.stderr, r.stderr


def test_colcon_build_installs_where_ros2_run_looks(tmp_path):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    colcon = os.path.join(os.path.dirname(sys.executable), "colcon")
    r = subprocess.run([colcon, "--log-base", str(tmp_path / "log"), "build", "--base-paths", root,
                        "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install")],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    inst = tmp_path / "install"
    for n in contract.GRAPH_NODES:
        exe = inst / "flywheel_hybrid" / "lib" / "flywheel_hybrid" / n
        assert exe.is_file() and os.access(exe, os.X_OK), exe
    share = inst / "flywheel_hybrid" / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / "flywheel_hybrid").is_file()
    for f in ("package.xml", "config/driveline.yaml", "config/engine_map.yaml", "config/cvt_efficiency.yaml",
              "launch/flywheel_hybrid.launch.py", "msg_defs/contract.yaml"):
        assert (share / "flywheel_hybrid" / f).is_file(), f
    r = subprocess.run(["colcon", "--log-base", str(tmp_path / "log"), "list", "--base-paths", root],
                       cwd=tmp_path, capture_output=True, text=True,
                       env=dict(os.environ, PATH=os.path.dirname(sys.executable) + os.pathsep + os.environ["PATH"]))
    assert "(ros.ament_python)" in r.stdout, r.stdout


def _run_node_with_hung_teardown(last_words_raise: bool) -> subprocess.CompletedProcess:
    """A real node whose loop returns 5 and whose destroy_node hangs in a C call that keeps the GIL
    (as the hung DDS teardown did); with ``last_words_raise`` its on_shutdown raises first."""
    raising = ("    def on_shutdown(self):\n"
               "        raise RuntimeError('last words failed')\n") if last_words_raise else ""
    code = ("import ctypes\n"
            "from flywheel_hybrid.ros.nodes.lifetime import run_node\n"
            "from flywheel_hybrid.ros.nodes.pedal_translation import PedalTranslationNode\n"
            "class Hung(PedalTranslationNode):\n"
            + raising +
            "    def destroy_node(self):\n"
            "        ctypes.PyDLL(None).sleep(30)\n"
            "raise SystemExit(run_node(Hung, loop=lambda node, spinner: 5))\n")
    cmd = [sys.executable, "-c", code, "--ros-args", "--params-file", default_config_files()[0]]
    return subprocess.run(cmd, env=graph_env(DOMAIN + 14), capture_output=True, text=True, timeout=60)


def test_teardown_watchdog_leaves_with_the_nodes_own_exit_code():
    """A DDS teardown that hangs in a C call holding the GIL (no Python thread can run) is cut
    after TEARDOWN_LIMIT_S: the stacks are logged and the process ends with the node's own code."""
    r = _run_node_with_hung_teardown(last_words_raise=False)
    assert r.returncode == 5, r.stderr[-3000:]          # the node's own code; not 1, not -9: the sleep was cut
    assert TEARDOWN_CUT_MARK in r.stderr and "most recent call first" in r.stderr   # the stacks
    assert "destroy_node" in r.stderr                    # ... show where it hung


def test_a_teardown_that_raises_fails_the_node_even_when_the_watchdog_ends_it():
    """on_shutdown raises, then destroy_node hangs: the watchdog's exit keeps the failure (1), not the loop's 5."""
    r = _run_node_with_hung_teardown(last_words_raise=True)
    assert r.returncode == 1, r.stderr[-3000:]
    assert TEARDOWN_CUT_MARK in r.stderr

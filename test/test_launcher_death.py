"""A SIGKILLed launcher leaves no node behind: its children end cleanly by themselves.

A small launcher process starts the graph in real time (``graphkit.PlantGraph``, which uses
``ros.graph.Graph``) and is SIGKILLed
once every node runs.  Each child asked the kernel for SIGTERM when its launcher goes
(``bus.supervised``): every one of them must be gone within the bound, through its clean
stop path (its log ends with the spin-health line a clean stop writes).
"""
import json
import os
import signal
import subprocess
import sys
import time

from graphkit import DOMAIN, SHORT  # noqa: I100

from flywheel_hybrid.ros.graph import graph_env
from flywheel_hybrid.ros.shm import shm_clean

LAUNCHER = """
import json, pathlib, sys, time
sys.path.insert(0, {test_dir!r})
from graphkit import PlantGraph
g = PlantGraph(pathlib.Path({tmp!r}), {domain}, {cycle!r}, "sim", lockstep=False)
print(json.dumps({{n: p.pid for n, p in g.procs.items()}}), flush=True)
time.sleep(600)
"""


def _gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")     # a zombie has ended
    except OSError:
        return True


def test_killed_launcher_leaves_no_node_behind(tmp_path):
    domain = DOMAIN + 35
    cycle = tmp_path / "short.csv"
    cycle.write_text(SHORT)
    logs = tmp_path / "logs"
    code = LAUNCHER.format(test_dir=os.path.dirname(os.path.abspath(__file__)), tmp=str(tmp_path), domain=domain,
                           cycle=str(cycle))
    launcher = subprocess.Popen([sys.executable, "-c", code], env=graph_env(domain), stdout=subprocess.PIPE, text=True)
    pids = {}
    try:
        pids = json.loads(launcher.stdout.readline())
        assert set(pids) >= {"driver", "plant_simulator", "recorder"}, pids
        deadline = time.monotonic() + 120.0          # every node up and the run going (the plant's log says so)
        while "starting tick 0" not in (logs / "plant_simulator.log").read_text():
            assert time.monotonic() < deadline, "the graph did not start"
            assert launcher.poll() is None
            time.sleep(0.2)
        launcher.send_signal(signal.SIGKILL)
        launcher.wait(timeout=10)
        deadline = time.monotonic() + 60.0
        while not all(_gone(p) for p in pids.values()) and time.monotonic() < deadline:
            time.sleep(0.2)
        left = {n: p for n, p in pids.items() if not _gone(p)}
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait(timeout=10)
        for pid in pids.values():                     # only the PIDs this test started
            if not _gone(pid):
                os.kill(pid, signal.SIGKILL)
        shm_clean()
    assert not left, f"still running after their launcher was killed: {left}"
    for name in pids:
        log = (logs / f"{name}.log").read_text()
        assert "spin health" in log, f"{name} did not take its clean stop path:\n{log[-2000:]}"

"""Soak: run the test suite again and again, quiet and with both cores kept busy, and count.

    python scripts/soak.py --runs 20 --loaded-runs 5 [--pytest-args "-x -q test/test_graph.py"]
    python scripts/soak.py --runs 20 --loaded-runs 5 --make-test     # the README's own test command
    python scripts/soak.py --runs 0 --loaded-runs 4 --load-processes 8 \
        --pytest-args "-q -p no:cacheprovider -m launch test/test_graph.py -k realtime_mode"

Each run is a fresh ``python -m pytest`` process (or ``make test``); a loaded run starts one
busy-looping process per core (or ``--load-processes``) for its whole length (a load generator that only burns CPU,
no I/O, no network) and ends them afterwards.  Prints, and writes with ``--json``, the pass
and fail counts per phase, each failing run's last lines, and each run's wall time; nothing
here is asserted (not part of CI: a soak is a measurement).
"""
from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import shlex
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _burn(stop_at: float) -> None:
    x = 0
    while time.time() < stop_at:
        x = (x * 1103515245 + 12345) & 0xFFFFFFFF


def cpu_steal_s() -> float:
    """CPU time the hypervisor gave to others while this machine's CPUs wanted to run [s, all CPUs]
    (``steal`` of ``/proc/stat``; 0 on bare metal): a real-time miss during steal is not the graph's."""
    with open("/proc/stat", encoding="ascii") as f:
        fields = f.readline().split()
    return int(fields[8]) / os.sysconf("SC_CLK_TCK") if len(fields) > 8 else 0.0


class Load:
    """``n`` busy processes while the ``with`` block runs."""

    def __init__(self, n: int):
        self.n = n
        self.procs: list[multiprocessing.Process] = []

    def __enter__(self):
        for _ in range(self.n):
            p = multiprocessing.Process(target=_burn, args=(time.time() + 24 * 3600,), daemon=True)
            p.start()
            self.procs.append(p)
        return self

    def __exit__(self, *exc):
        for p in self.procs:
            p.terminate()
        for p in self.procs:
            p.join(10)


def one_run(cmd: list[str], log_path: str) -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    t0 = time.monotonic()
    with open(log_path, "w", encoding="utf-8") as log:
        rc = subprocess.run(cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT).returncode
    wall = time.monotonic() - t0
    with open(log_path, encoding="utf-8", errors="replace") as f:
        tail = f.read().splitlines()[-15:]
    return {"rc": rc, "wall_s": round(wall, 1), "log": log_path, "tail": tail if rc else tail[-1:]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python scripts/soak.py", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=20, help="quiet runs")
    ap.add_argument("--loaded-runs", type=int, default=5, help="runs with every core kept busy")
    ap.add_argument("--load-processes", type=int, default=os.cpu_count() or 1,
                    help="busy processes of a loaded run (default: one per core)")
    ap.add_argument("--make-test", action="store_true", help="run `make test` instead of pytest")
    ap.add_argument("--pytest-args", default="-q -p no:cacheprovider test", help="arguments of each pytest run")
    ap.add_argument("--out", default=os.path.join("out", "soak"), help="folder for the run logs")
    ap.add_argument("--json", help="write the counts here")
    a = ap.parse_args(argv)
    cmd = ["make", "test"] if a.make_test else [sys.executable, "-m", "pytest", *shlex.split(a.pytest_args)]
    os.makedirs(os.path.join(ROOT, a.out), exist_ok=True)
    doc = {"command": cmd, "cores": os.cpu_count(), "load_processes": a.load_processes, "phases": {}}
    for phase, n in (("quiet", a.runs), ("loaded", a.loaded_runs)):
        runs = []
        for i in range(n):
            log = os.path.join(ROOT, a.out, f"{phase}_{i:02d}.log")
            if phase == "loaded":
                with Load(a.load_processes):
                    r = one_run(cmd, log)
            else:
                r = one_run(cmd, log)
            runs.append(r)
            print(f"{phase} run {i + 1}/{n}: {'pass' if r['rc'] == 0 else 'FAIL rc ' + str(r['rc'])}"
                  f" in {r['wall_s']} s ({r['tail'][-1] if r['tail'] else ''})", flush=True)
        doc["phases"][phase] = {"runs": n, "passed": sum(r["rc"] == 0 for r in runs),
                                "failed": sum(r["rc"] != 0 for r in runs), "detail": runs}
    for phase, d in doc["phases"].items():
        print(f"{phase}: {d['passed']} passed, {d['failed']} failed of {d['runs']}")
    if a.json:
        with open(a.json, "w", encoding="utf-8") as f:
            json.dump(doc, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())

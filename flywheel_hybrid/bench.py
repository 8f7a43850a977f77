"""Benchmarks that print numbers (not timed tests).

    python -m flywheel_hybrid.bench batch --json out/bench_batch.json
    python -m flywheel_hybrid.bench graph --json out/bench_graph.json [--realtime-cycle ece15]

``batch``: median wall time of one full ECE-15 run (building the loop included) at the
nodes' control period, for each driveline, and the real-time factor.  The engine map's
derived line is shared between runs with the same map (``EngineMap.shared``), so the median
is a run of a sweep; the very first run of the process, which derives it, is reported too
(``ece15_first_run_s``), as is the interpreter (the speed depends on how it was built).
``graph``: the distributed lockstep ECE-15 run for both drivelines (wall time, real-time
factor), then a real-time run at 100 Hz (period jitter p99, pedal-to-setpoint latency p99).
The ``graph`` part imports rclpy (through the launcher) only when it runs.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

from flywheel_hybrid.model.cycles import load_cycle
from flywheel_hybrid.model.sim import run
from flywheel_hybrid.params import load_params


def bench_batch(repeats: int = 7) -> dict:
    cycle = load_cycle("ece15")
    out = {"control_period_s": load_params().control_period_s, "repeats": repeats,
           "python": platform.python_version(), "python_executable": os.path.realpath(sys.executable),
           "cpu_count": os.cpu_count()}
    for dl in ("hybrid", "direct"):
        p = load_params(overrides={"driveline": dl})
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            run(p, cycle, history=False)
            times.append(time.perf_counter() - t)
        if dl == "hybrid":
            out["ece15_first_run_s"] = times[0]
        out[f"ece15_{dl}_run_s"] = statistics.median(times)
    out["realtime_factor"] = cycle.duration_s / out["ece15_hybrid_run_s"]
    return out


def bench_graph(realtime_cycle: str, record_dir: str) -> dict:
    from flywheel_hybrid.launcher import graph_summary, run_graph, run_timing
    from flywheel_hybrid.params import default_config_files

    files = default_config_files()
    out = {}
    base = 10 + os.getpid() % 80
    for n, dl in enumerate(("hybrid", "direct")):
        g = run_graph(dl, "ece15", False, files, {}, record_dir, base + n, 900.0)
        r = graph_summary({dl: g})["runs"][dl]
        keep = ("outcome", "ticks", "wall_s", "realtime_factor", "recorder_missing")
        out[f"lockstep_ece15_{dl}"] = {k: r[k] for k in keep}
        out[f"lockstep_ece15_{dl}"]["fuel_g"] = ((g["plant"] or {}).get("results") or {}).get("fuel_g")
    g = run_graph("hybrid", realtime_cycle, True, files, {}, record_dir, base + 2, 900.0)
    pl = g["plant"] or {}
    out[f"realtime_{realtime_cycle}_hybrid"] = dict({"outcome": g["outcome"], "ticks": pl.get("ticks"),
                                                     "wall_s": pl.get("wall_s")}, **run_timing(g))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m flywheel_hybrid.bench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=("batch", "graph"))
    ap.add_argument("--json", help="write the numbers here")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--realtime-cycle", default="ece15")
    ap.add_argument("--record-dir", default=os.path.join("out", "bench_recordings"))
    a = ap.parse_args(argv)
    res = bench_batch(a.repeats) if a.what == "batch" else bench_graph(a.realtime_cycle, a.record_dir)
    print(json.dumps(res, indent=2))
    if a.json:
        os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
        with open(a.json, "w", encoding="utf-8") as f:
            json.dump(res, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())

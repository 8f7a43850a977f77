"""Benchmarks that print numbers (not timed tests).

    python scripts/bench.py batch --json out/bench_batch.json
    python scripts/bench.py graph --json out/bench_graph.json [--realtime-cycle ece15]

``batch``: median wall time of one full ECE-15 run (building the loop included) at the
nodes' control period, for each driveline, and the real-time factor.  The engine map's
derived line is shared between runs with the same map (``EngineMap.shared``), so the median
is a run of a sweep; the very first run of the process, which derives it, is reported too
(``ece15_first_run_s``), as is the interpreter (the speed depends on how it was built).
``graph``: the distributed lockstep ECE-15 run for both drivelines (wall time, real-time
factor), then a real-time run at 100 Hz (period jitter p99, pedal-to-setpoint latency p99).
The ``graph`` part imports rclpy (through the launcher) only when it runs.

    python scripts/bench.py realtime-load --json out/bench_realtime_load.json

``realtime-load``: the real-time hybrid run with both cores kept busy by the load generator of
``scripts/soak.py`` (one busy process per core), once with SCHED_FIFO (``realtime_priority``
20) and once with the normal scheduler (0): period jitter, late and safe-state ticks, latency, and
the CPU time the hypervisor stole during each run (``cpu_steal_s``, from ``/proc/stat``); for each
missed tick (up to 50), when each link of the chain published it after its measurement, read from
the run's recording (``chain_ms_of_missed_ticks``), beside the median over every tick.

    python scripts/bench.py cores [--rounds 3] [--pypy PATH] [--work-dir out/bench_cores] --json out/bench_cores.json

``cores``: the interpreted and the compiled core side by side (``flywheel_hybrid/model/compiled.py``):
two copies of this tree's package are made under ``--work-dir`` (one built by mypyc, which needs
a C compiler: ``make compiler``), and each runs ``batch`` in its own process, in turn in each of
``--rounds`` rounds (and the PyPy interpreter ``--pypy`` names, on the interpreted copy).  Printed:
each core's ECE-15 run time per round, their medians, the ratios, and which modules each ran compiled.

Where the batch time goes (profiling aids that print numbers, for work on the core):

    python scripts/bench.py opcodes [--driveline hybrid]
    python scripts/bench.py interleave [--driveline hybrid]

``opcodes``: bytecodes executed per control tick in each function of the model core, counted
with an opcode trace over one ECE-15 run (deterministic; time per bytecode is not uniform).
``interleave``: one ECE-15 run's component inputs are recorded, then the same steps are
timed three ways: the live closed loop, the recorded inputs replayed tick by tick (all six
components in turn, as in the loop) and replayed component by component; the last two do
identical work, so their difference is what interleaving the components costs.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

from flywheel_hybrid.model.compiled import status as compiled_status
from flywheel_hybrid.model.cycles import load_cycle
from flywheel_hybrid.model.sim import run
from flywheel_hybrid.params import load_params
from flywheel_hybrid.studies.report import write_json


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
    out["core"] = compiled_status()
    return out


def bench_cores(rounds: int, repeats: int, pypy: str | None, work_dir: str) -> dict:
    import subprocess
    import tempfile

    from flywheel_hybrid.model import compiled

    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    os.makedirs(work_dir, exist_ok=True)
    t = time.perf_counter()
    copies = {"interpreted": compiled.build_copy(os.path.join(work_dir, "interpreted"), repo, compiled=False)}
    copies["compiled"] = compiled.build_copy(os.path.join(work_dir, "compiled"), repo, compiled=True)
    out: dict = {"build_s": time.perf_counter() - t, "rounds": rounds, "repeats_per_round": repeats,
                 "cores": {}}
    runs = [("interpreted", sys.executable, copies["interpreted"]), ("compiled", sys.executable, copies["compiled"])]
    if pypy:
        runs.append(("pypy", pypy, copies["interpreted"]))
    script = os.path.join(repo, "scripts", "bench.py")
    for _ in range(rounds):
        for name, python, copy_dir in runs:
            with tempfile.NamedTemporaryFile(suffix=".json") as tmp:
                env = dict(os.environ, PYTHONPATH=copy_dir)
                env.pop("FLYWHEEL_HYBRID_COMPILE", None)
                subprocess.run([python, script, "batch", "--repeats", str(repeats), "--json", tmp.name],
                               cwd=copy_dir, env=env, check=True, stdout=subprocess.DEVNULL)
                with open(tmp.name, encoding="utf-8") as f:
                    res = json.load(f)
            want = "interpreted" if name == "pypy" else name
            if res["core"]["core"] != want:                 # the copy must run the core it is named for
                raise RuntimeError(f"{name}: ran the {res['core']['core']} core ({copy_dir})")
            c = out["cores"].setdefault(name, {"python": res["python"], "core": res.get("core"),
                                               "ece15_hybrid_run_s": [], "ece15_direct_run_s": []})
            c["ece15_hybrid_run_s"].append(res["ece15_hybrid_run_s"])
            c["ece15_direct_run_s"].append(res["ece15_direct_run_s"])
    for c in out["cores"].values():
        for k in ("ece15_hybrid_run_s", "ece15_direct_run_s"):
            c[k + "_median"] = statistics.median(c[k])
    base = out["cores"]["interpreted"]["ece15_hybrid_run_s_median"]
    out["speedup_vs_interpreted"] = {n: base / c["ece15_hybrid_run_s_median"] for n, c in out["cores"].items()}
    return out


def _loop(p, cycle):
    from flywheel_hybrid.model.sim import Loop
    return Loop(p, cycle)


def bench_opcodes(driveline: str) -> dict:
    from collections import Counter

    from flywheel_hybrid.model.sim import n_ticks

    p = load_params(overrides={"driveline": driveline})
    cycle = load_cycle("ece15")
    core = os.path.dirname(os.path.abspath(run.__code__.co_filename))
    counts: Counter = Counter()

    def tracer(frame, event, arg):
        code = frame.f_code
        if not (code.co_filename.startswith(core) or code.co_filename == "<string>"):
            return None                  # (generated signal __init__ methods are "<string>")
        frame.f_trace_opcodes = True
        frame.f_trace_lines = False
        key = f"{os.path.basename(code.co_filename)}:{code.co_name}"

        def local(frame, event, arg):
            if event == "opcode":
                counts[key] += 1
            return local
        return local

    sys.settrace(tracer)
    try:
        run(p, cycle, history=False)
    finally:
        sys.settrace(None)
    ticks = n_ticks(cycle, p.control_period_s)
    per_tick = {k: round(v / ticks, 1) for k, v in counts.most_common() if v / ticks >= 0.05}
    return {"driveline": driveline, "ticks": ticks, "bytecodes_per_tick": round(sum(counts.values()) / ticks, 1),
            "by_function": per_tick}


def bench_interleave(driveline: str, repeats: int) -> dict:
    from flywheel_hybrid.model.sim import n_ticks

    p = load_params(overrides={"driveline": driveline})
    cycle = load_cycle("ece15")
    dt = p.control_period_s
    lp = _loop(p, cycle)
    rec = []
    for _ in range(n_ticks(cycle, dt)):
        m = lp.plant.measure()
        ped = lp.driver.step(m.t_s, m.vehicle_speed_m_s)
        dem = lp.pedal_map.step(ped, m.vehicle_speed_m_s)
        sp = lp.steering.step(dem, m, dt)
        cmd = lp.controllers.step(sp, m, dt)
        lp.plant.step(cmd, dt)
        rec.append((m, ped, dem, sp, cmd))

    def steps():
        lq = _loop(p, cycle)
        return (lq.plant.measure, lq.driver.step, lq.pedal_map.step, lq.steering.step, lq.controllers.step,
                lq.plant.step)

    def live():
        ms, ds, pm, ss, cs, ps = steps()
        for _ in rec:
            m = ms()
            v = m.vehicle_speed_m_s
            ped = ds(m.t_s, v)
            dem = pm(ped, v)
            sp = ss(dem, m, dt)
            ps(cs(sp, m, dt), dt)

    def interleaved():
        ms, ds, pm, ss, cs, ps = steps()
        for m, ped, dem, sp, cmd in rec:
            ms()
            ds(m.t_s, m.vehicle_speed_m_s)
            pm(ped, m.vehicle_speed_m_s)
            ss(dem, m, dt)
            cs(sp, m, dt)
            ps(cmd, dt)

    def separate():
        ms, ds, pm, ss, cs, ps = steps()
        for m, ped, dem, sp, cmd in rec:
            ds(m.t_s, m.vehicle_speed_m_s)
        for m, ped, dem, sp, cmd in rec:
            pm(ped, m.vehicle_speed_m_s)
        for m, ped, dem, sp, cmd in rec:
            ss(dem, m, dt)
        for m, ped, dem, sp, cmd in rec:
            cs(sp, m, dt)
        for m, ped, dem, sp, cmd in rec:
            ms()
            ps(cmd, dt)

    out = {"driveline": driveline, "repeats": repeats, "python": platform.python_version()}
    for name, f in (("live_loop_s", live), ("replay_interleaved_s", interleaved),
                    ("replay_component_by_component_s", separate)):
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            f()
            times.append(time.perf_counter() - t)
        out[name] = min(times)
    out["interleaving_cost_fraction"] = out["replay_interleaved_s"] / out["replay_component_by_component_s"] - 1.0
    return out


def bench_graph(realtime_cycle: str, record_dir: str) -> dict:
    from flywheel_hybrid.ros.launcher import graph_summary, run_graph, run_timing
    from flywheel_hybrid.params import default_config_files

    files = default_config_files()
    out = {}
    base = 150 + os.getpid() % 60              # above the test suite's domains (61-94)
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


def bench_realtime_load(realtime_cycle: str, record_dir: str) -> dict:
    """Real time with both cores kept busy (the soak's load generator, one busy process per
    core): the hybrid at 100 Hz with SCHED_FIFO (``realtime_priority`` 20) and without (0)."""
    from soak import Load, cpu_steal_s

    from flywheel_hybrid.params import default_config_files
    from flywheel_hybrid.ros.launcher import run_graph, run_timing
    from flywheel_hybrid.ros.spinner import SPIN_HEALTH_KEYS

    out = {"load_processes": os.cpu_count()}
    base = 150 + os.getpid() % 60
    for n, prio in enumerate((20, 0)):
        with Load(os.cpu_count() or 2):
            time.sleep(1.0)
            load1 = os.getloadavg()[0]
            steal0 = cpu_steal_s()
            g = run_graph("hybrid", realtime_cycle, True, default_config_files(), {"realtime_priority": prio},
                          record_dir, base + n, 900.0)
            steal = cpu_steal_s() - steal0
        pl = g["plant"] or {}
        chain = _chain_of_missed_ticks(g)
        out[f"realtime_{realtime_cycle}_priority_{prio}"] = dict(
            {"outcome": g["outcome"], "ticks": pl.get("ticks"), "wall_s": pl.get("wall_s"),
             "applied_commands": pl.get("applied_commands"), "load_average_1min_at_start": load1,
             "cpu_steal_s": round(steal, 2),
             # which node waited longest for its input (a stalled node shows here; the wait before
             # tick 0 counts too, see max_input_gap_at_s)
             "spin_health": {n: {k: h[k] for k in SPIN_HEALTH_KEYS if k in h}
                             for n, h in (g.get("health") or {}).items()}},
            **run_timing(g), **chain)
    return out


def _chain_of_missed_ticks(g: dict) -> dict:
    """Where the time of each missed tick went, hop by hop, from the run's recording: when each link
    of the chain published it, in ms after its measurement (``bag_reader.chain_times_ms``), beside the
    median of every tick of the run."""
    from flywheel_hybrid.ros.bag_reader import CHAIN, chain_times_ms, read_frames

    bag = (g.get("recording") or {}).get("bag")
    missed = ((g.get("plant") or {}).get("timing") or {}).get("first_missed_ticks") or []
    if not bag or not os.path.exists(bag):
        return {}
    frames = read_frames(bag, topics=CHAIN)
    every = chain_times_ms(frames, frames["measurement"].index) if "measurement" in frames else {}
    median = {name: statistics.median(t[name] for t in every.values() if name in t) for name in CHAIN
              if any(name in t for t in every.values())}
    return {"chain_ms_median": median, "chain_ms_of_missed_ticks": chain_times_ms(frames, missed)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python scripts/bench.py", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=("batch", "cores", "graph", "realtime-load", "opcodes", "interleave"))
    ap.add_argument("--driveline", choices=("hybrid", "direct"), default="hybrid",
                    help="opcodes / interleave: which driveline")
    ap.add_argument("--json", help="write the numbers here")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--rounds", type=int, default=3, help="cores: rounds of the cores in turn")
    ap.add_argument("--pypy", help="cores: a PyPy interpreter to run beside them (the interpreted copy)")
    ap.add_argument("--work-dir", default=os.path.join("out", "bench_cores"), help="cores: where the copies go")
    ap.add_argument("--realtime-cycle", default="ece15")
    ap.add_argument("--record-dir", default=os.path.join("out", "bench_recordings"))
    a = ap.parse_args(argv)
    if a.what == "batch":
        res = bench_batch(a.repeats)
    elif a.what == "cores":
        res = bench_cores(a.rounds, a.repeats, a.pypy, a.work_dir)
    elif a.what == "graph":
        res = bench_graph(a.realtime_cycle, a.record_dir)
    elif a.what == "realtime-load":
        res = bench_realtime_load(a.realtime_cycle, a.record_dir)
    elif a.what == "opcodes":
        res = bench_opcodes(a.driveline)
    else:
        res = bench_interleave(a.driveline, a.repeats)
    print(json.dumps(res, indent=2))
    if a.json:
        write_json(a.json, res)
    return 0


if __name__ == "__main__":
    sys.exit(main())

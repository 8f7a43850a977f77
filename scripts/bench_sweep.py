"""Sweep throughput, side by side in one run: serial, 1-worker and 2-worker Dask LocalCluster, FASTSim.

    python scripts/bench_sweep.py [--variants 24] [--repeats 3] [--json out/bench_sweep.json]
                                  [--fastsim-python /path/to/venv/bin/python]
    PYTHONPATH=out/bench_cores/compiled python scripts/bench_sweep.py ...    # on the compiled core

The model core it runs (``core``, and ``worker_cores`` of the Dask workers) is printed: the one this
tree imports (``make compiled`` builds the compiled core in place), or the copy ``PYTHONPATH`` names.

The same sweep (``--variants`` flywheel-inertia variants of the hybrid on ECE-15) runs
serially in this process, on a LocalCluster (127.0.0.1, dashboard off) of one and on one of two
worker processes, the three in turn in each of ``--repeats`` rounds; cluster start-up and one
warm-up batch per worker (the engine map each process derives once) are outside the timed part.
Printed: runs/s of each at its best round and at its median round, every wall time (the machine
is shared), the ratios of both, and whether every table equals the serial one.  Beside them, in the
same rounds, the sweep split over one and over two plain worker processes without Dask
(``concurrent.futures``, spawned and warmed up the same way): how far this machine itself scales two
busy processes, the reference for the Dask ratio.

FASTSim (an optional benchmark extra, never a dependency of the package) runs when it is
importable here or in the interpreter ``--fastsim-python`` names: one ECE-15 run of its
2012 Ford Fusion at the cycle's 1 Hz (vehicle built outside the timing), and a sweep of as
many vehicle-mass variants (each vehicle built from its dict inside the timing, as a variant
of a sweep is); its time and rate are printed beside the project's, with the ratios.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ECE15_CSV = os.path.join(ROOT, "flywheel_hybrid", "data", "cycles", "ece15.csv")


def fastsim_bench(variants: int, repeats: int) -> dict:
    """FASTSim's ECE-15 run time and its sweep rate (needs only ``fastsim``, not this package)."""
    import fastsim as fsim

    with open(ECE15_CSV, encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    t = [float(r["t_s"]) for r in rows]
    v = [float(r["v_mps"]) for r in rows]
    cyc = fsim.Cycle.from_pydict({"time_seconds": t, "speed_meters_per_second": v}, skip_init=False)
    veh0 = fsim.Vehicle.from_resource("2012_Ford_Fusion.yaml")
    vd = veh0.to_pydict()
    one = []
    for _ in range(max(5, repeats)):
        t0 = time.perf_counter()
        fsim.SimDrive(veh0, cyc).run()
        one.append(time.perf_counter() - t0)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for i in range(variants):
            d = dict(vd, mass_kilograms=vd["mass_kilograms"] * (0.8 + 0.4 * i / max(1, variants - 1)))
            fsim.SimDrive(fsim.Vehicle.from_pydict(d, skip_init=False), cyc).run()
        rates.append(variants / (time.perf_counter() - t0))
    return {"fastsim_version": getattr(fsim, "__version__", "?"), "ece15_run_s": statistics.median(one),
            "sweep_runs_per_s": max(rates), "sweep_runs_per_s_all": rates, "step_s": t[1] - t[0]}


def fastsim_anywhere(variants: int, repeats: int, python: str | None) -> dict | None:
    """FASTSim's figures from this interpreter, else from ``python`` (a separate venv), else None."""
    try:
        import fastsim  # noqa: F401
        return fastsim_bench(variants, repeats)
    except ImportError:
        pass
    if not python:
        return None
    out = subprocess.run([python, "-W", "ignore", os.path.abspath(__file__), "--fastsim-only",
                          "--variants", str(variants), "--repeats", str(repeats)],
                         capture_output=True, text=True, timeout=600)
    if out.returncode != 0:
        print(f"FASTSim part failed: {out.stderr.strip()[-400:]}", file=sys.stderr)
        return None
    return json.loads(out.stdout.strip().splitlines()[-1])


def _core() -> str:
    from flywheel_hybrid.model import compiled
    return compiled.status()["core"]


def _plain_processes(pool, values: dict, vs: list[dict], cycles: dict, n: int) -> float:
    """Wall time of the sweep split into ``n`` equal parts on ``n`` plain pool processes (no Dask),
    each part one task of the sweep's own ``run_batch`` on the same base values."""
    from flywheel_hybrid.studies.sweep import make_jobs, run_batch

    parts = [make_jobs(vs[i::n], ["ece15"], ["hybrid"]) for i in range(n)]
    t0 = time.perf_counter()
    done = sum(len(f.result()) for f in [pool.submit(run_batch, values, part, cycles) for part in parts])
    wall = time.perf_counter() - t0
    if done != len(vs):
        raise RuntimeError(f"plain processes ran {done} of {len(vs)} runs")
    return wall


def project_bench(variants: int, repeats: int) -> dict:
    """runs/s of the same sweep serial, on 1 and on 2 LocalCluster workers (tables compared), and on
    1 and 2 plain processes without Dask (the machine's own scaling of two busy processes)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from flywheel_hybrid.params import load_params
    from flywheel_hybrid.studies.executors import DaskExecutor
    from flywheel_hybrid.studies.sweep import Axis, grid_variants, load_cycles, sweep

    base = load_params(overrides={"driveline": "hybrid"})
    vs = grid_variants([Axis("flywheel_inertia_kg_m2", 0.6, 2.4, variants)])
    sweep(base, vs[:1], ["ece15"], ["hybrid"], progress=False)           # engine map of this process
    out = {"variants": variants, "cycle": "ece15", "cpu_count": os.cpu_count(), "core": _core()}
    # the three run in turn in every repeat (the machine's speed drifts: a block of serial repeats
    # followed by a block of Dask repeats would put that drift into the ratios)
    walls: dict[str, list[float]] = {"serial": [], "dask_1": [], "dask_2": [], "processes_1": [], "processes_2": []}
    same = {"dask_1": True, "dask_2": True}
    serial_rows = None
    spawn = multiprocessing.get_context("spawn")
    with DaskExecutor(workers=1, host="127.0.0.1") as ex1, DaskExecutor(workers=2, host="127.0.0.1") as ex2, \
            ProcessPoolExecutor(1, mp_context=spawn) as pool1, ProcessPoolExecutor(2, mp_context=spawn) as pool2:
        executors = {"dask_1": ex1, "dask_2": ex2}
        for n, ex in ((1, ex1), (2, ex2)):
            sweep(base, vs[:n], ["ece15"], ["hybrid"], ex, batch_size=1, progress=False)     # warm-up
        pools = {1: pool1, 2: pool2}
        values, cycles = dict(base), load_cycles(["ece15"])
        for n, pool in pools.items():
            _plain_processes(pool, values, vs[:n], cycles, n)                               # warm-up
        # the model core each worker imports (the compiled one when this tree has it built, or when
        # PYTHONPATH names a compiled copy: scripts/bench.py cores makes one under out/bench_cores)
        out["worker_cores"] = sorted(set(ex1.client.run(_core).values()) | set(ex2.client.run(_core).values()))
        for _ in range(repeats):
            serial_rows, wall = sweep(base, vs, ["ece15"], ["hybrid"], progress=False)
            walls["serial"].append(wall)
            for name, ex in executors.items():
                rows, wall = sweep(base, vs, ["ece15"], ["hybrid"], ex, progress=False)
                walls[name].append(wall)
                same[name] = same[name] and rows == serial_rows
            for n, pool in pools.items():
                walls[f"processes_{n}"].append(_plain_processes(pool, values, vs, cycles, n))
    for name, w in walls.items():
        out[name] = {"runs_per_s": variants / min(w), "runs_per_s_median": variants / statistics.median(w),
                     "wall_s_all": w}
        if name in same:
            out[name]["equals_serial"] = same[name]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--variants", type=int, default=24)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", metavar="OUT.json")
    ap.add_argument("--fastsim-python", default=os.environ.get("FASTSIM_PYTHON"),
                    help="interpreter that has fastsim (default: $FASTSIM_PYTHON)")
    ap.add_argument("--fastsim-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.fastsim_only:
        print(json.dumps(fastsim_bench(args.variants, args.repeats)))
        return 0
    doc = project_bench(args.variants, args.repeats)
    fs = fastsim_anywhere(args.variants, args.repeats, args.fastsim_python)
    s, d1, d2 = doc["serial"]["runs_per_s"], doc["dask_1"]["runs_per_s"], doc["dask_2"]["runs_per_s"]
    print(f"sweep of {args.variants} ECE-15 hybrid variants (best of {args.repeats}), {os.cpu_count()} cores:")
    print(f"  serial           {s:8.2f} runs/s  (walls {', '.join(f'{w:.2f}' for w in doc['serial']['wall_s_all'])} s)")
    for n, r in ((1, d1), (2, d2)):
        d = doc[f"dask_{n}"]
        print(f"  dask {n} worker(s) {r:8.2f} runs/s  (walls {', '.join(f'{w:.2f}' for w in d['wall_s_all'])} s)"
              f"  table equals serial: {d['equals_serial']}")
    print(f"  ratios: dask-2 / dask-1 = {d2 / d1:.2f}, dask-2 / serial = {d2 / s:.2f}, dask-1 / serial = {d1 / s:.2f}")
    p1, p2 = doc["processes_1"]["runs_per_s"], doc["processes_2"]["runs_per_s"]
    print(f"  plain processes, no Dask: 1 {p1:8.2f} runs/s, 2 {p2:8.2f} runs/s; 2 / 1 = {p2 / p1:.2f} "
          f"(how this machine scales two busy processes without Dask, for reference)")
    m = {k: doc[k]["runs_per_s_median"] for k in ("serial", "dask_1", "dask_2")}
    print(f"  ratios of the median rounds: dask-2 / dask-1 = {m['dask_2'] / m['dask_1']:.2f}, "
          f"dask-2 / serial = {m['dask_2'] / m['serial']:.2f}, dask-1 / serial = {m['dask_1'] / m['serial']:.2f}")
    if fs:
        doc["fastsim"] = fs
        one = fs["ece15_run_s"]
        print(f"FASTSim {fs['fastsim_version']} (2012 Ford Fusion, {fs['step_s']:g} s step): ECE-15 run "
              f"{1000 * one:.2f} ms, sweep {fs['sweep_runs_per_s']:.1f} runs/s")
        print(f"  ratios: FASTSim sweep / project serial = {fs['sweep_runs_per_s'] / s:.1f}, "
              f"/ project dask-2 = {fs['sweep_runs_per_s'] / d2:.1f}; project serial run = "
              f"{1 / s / one:.1f} x FASTSim's run")
    else:
        print("FASTSim: not importable (optional; --fastsim-python PATH to use a separate venv)")
    if args.json:
        from flywheel_hybrid.studies.report import write_json
        write_json(args.json, doc)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Design sweeps: many parameter variants x cycles x drivelines, run serially or on Dask.

The parameter set is loaded once; each variant is ``base.replace(**variant)`` (validated
again, a refused variant becomes a ``failed`` row with the reason).  Runs are grouped into
batches (one task each) so the per-task overhead of a distributed engine is amortised; the
engine map is shared per process (``EngineMap.shared``).  Whatever executes the batches, the
rows are the same values in the same order (ordered by job index), so a sweep on a cluster
equals the serial one value for value.

Outputs of :func:`write_outputs`: ``results.csv`` (tidy, one row per variant x cycle x
driveline), ``results.parquet`` when pyarrow is importable, ``summary.json`` and the plots
of :mod:`flywheel_hybrid.studies.sweep_plots`.
"""
from __future__ import annotations

import csv
import itertools
import json
import math
import os
import sys
import time
from dataclasses import dataclass

import numpy as np

from flywheel_hybrid.model import compiled
from flywheel_hybrid.model.cycles import Cycle, load_cycle
from flywheel_hybrid.model.sim import run
from flywheel_hybrid.params import SPECS, ParameterError, Params
from flywheel_hybrid.studies.sweep_plots import FUEL_KEYS, MISS_KEY, fuel_key, groups, plot_all  # noqa: F401

#: columns every row has before the swept parameters and the result keys
ID_COLUMNS = ("variant", "cycle", "driveline", "status", "error")


@dataclass(frozen=True)
class Axis:
    """One swept parameter: ``n`` values from ``start`` to ``stop`` (both included).

    For ``optimize`` (``name=lo:hi``) ``n`` is 0: a continuous range."""

    name: str
    start: float
    stop: float
    n: int = 0

    def values(self) -> list[float]:
        """The grid values (``numpy.linspace``, as Python floats)."""
        return [float(v) for v in np.linspace(self.start, self.stop, self.n)]


def parse_axis(text: str, with_n: bool = True) -> Axis:
    """Parse ``name=start:stop:n`` (``with_n``) or ``name=lo:hi`` into an :class:`Axis`.

    Raises
    ------
    ParameterError
        Unknown or non-numeric parameter, malformed text, n < 1 (a value outside the
        parameter's valid range is not refused here: its runs become ``failed`` rows).
    """
    form = "name=start:stop:n" if with_n else "name=lo:hi"
    name, sep, rng = text.partition("=")
    name = name.strip()
    parts = rng.split(":")
    if not sep or len(parts) != (3 if with_n else 2):
        raise ParameterError(f"{text!r}: expected {form}")
    if name not in SPECS:
        raise ParameterError(f"{text!r}: unknown parameter '{name}'")
    spec = SPECS[name]
    if spec.kind != "double":
        raise ParameterError(f"{text!r}: '{name}' is a {spec.kind} parameter; only double ones can be swept")
    try:
        lo, hi = float(parts[0]), float(parts[1])
        n = int(parts[2]) if with_n else 0
    except ValueError:
        raise ParameterError(f"{text!r}: expected {form} with numbers") from None
    if with_n and n < 1:
        raise ParameterError(f"{text!r}: n must be at least 1")
    if not with_n and not lo < hi:
        raise ParameterError(f"{text!r}: lo must be below hi")
    return Axis(name, lo, hi, n)


def grid_variants(axes: list[Axis]) -> list[dict]:
    """Every combination of the axes' values (the first axis varies slowest)."""
    names = [a.name for a in axes]
    return [dict(zip(names, combo)) for combo in itertools.product(*(a.values() for a in axes))]


def random_variants(axes: list[Axis], n: int, seed: int) -> list[dict]:
    """``n`` points drawn uniformly inside the axes' bounds (``numpy`` generator seeded by ``seed``)."""
    rng = np.random.default_rng(seed)
    lo = np.array([min(a.start, a.stop) for a in axes])
    hi = np.array([max(a.start, a.stop) for a in axes])
    pts = rng.uniform(lo, hi, size=(n, len(axes)))
    return [{a.name: float(v) for a, v in zip(axes, row)} for row in pts]


def flatten(results: dict, prefix: str = "") -> dict:
    """Scalar result keys of a ``run()`` result; nested dicts as dotted names, other values dropped."""
    out = {}
    for k, v in results.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        elif isinstance(v, (bool, int, float, str, np.floating, np.integer, np.bool_)):
            out[prefix + k] = v.item() if isinstance(v, np.generic) else v
    return out


def run_job(base: Params, job: tuple, cycles: dict[str, Cycle]) -> dict:
    """One row: ``job = (index, variant, cycle_name, driveline)`` run on ``base`` with the variant."""
    index, variant, cycle_name, driveline = job
    row = {"variant": index, "cycle": cycle_name, "driveline": driveline, "status": "ok", "error": ""}
    row.update(variant)
    try:
        p = base.replace(driveline=driveline, **variant)
    except ParameterError as e:
        row.update(status="failed", error=f"refused: {e}")
        return row
    try:
        res = run(p, cycles[cycle_name], history=False)
    except Exception as e:  # noqa: BLE001 - a crashing variant is a reported row, not a lost sweep
        row.update(status="failed", error=f"{type(e).__name__}: {e}")
        return row
    for k, v in flatten(res).items():
        if k not in row:
            row[k] = v
    return row


def run_batch(values: dict, jobs: list[tuple], cycles: dict[str, Cycle]) -> list[dict]:
    """Rows of a batch of jobs (the task of an executor).

    ``values`` are the base parameter values (``dict(params)``: a plain mapping travels to any
    worker); the set is validated once per batch."""
    base = Params(values)
    return [run_job(base, job, cycles) for job in jobs]


def make_jobs(variants: list[dict], cycle_names: list[str], drivelines: list[str]) -> list[tuple]:
    """``(index, variant, cycle, driveline)`` for every variant x cycle x driveline, variant-major."""
    return [(i, v, c, d) for i, v in enumerate(variants) for c in cycle_names for d in drivelines]


def batches(jobs: list, size: int) -> list[list]:
    """Consecutive slices of ``size`` jobs."""
    return [jobs[i:i + size] for i in range(0, len(jobs), size)]


def default_batch_size(n_jobs: int, workers: int) -> int:
    """About four tasks per worker (load balance), at most 16 runs a task (progress, retries)."""
    return max(1, min(16, math.ceil(n_jobs / (4 * max(1, workers)))))


class Progress:
    """A progress line with rate and ETA on stderr (rewritten in place on a terminal)."""

    def __init__(self, total: int, label: str = "sweep", stream=None):
        self.total, self.label, self.done = total, label, 0
        self.stream = stream or sys.stderr
        self.t0 = self.t_shown = time.monotonic()

    def update(self, n: int) -> None:
        """Count ``n`` more finished runs."""
        self.done += n
        now = time.monotonic()
        if now - self.t_shown >= 0.5 or self.done >= self.total:
            self.t_shown = now
            rate = self.done / max(now - self.t0, 1e-9)
            eta = (self.total - self.done) / rate if rate > 0 else float("inf")
            end = "\n" if self.done >= self.total else ("\r" if self.stream.isatty() else "\n")
            self.stream.write(f"{self.label}: {self.done}/{self.total} runs  {rate:.1f} runs/s  "
                              f"elapsed {now - self.t0:.0f} s  ETA {eta:.0f} s{end}")
            self.stream.flush()


def execute(base: Params, jobs: list[tuple], cycles: dict[str, Cycle], executor=None,
            batch_size: int | None = None, progress: Progress | None = None) -> list[dict]:
    """All rows of ``jobs`` in job order, on ``executor`` (default: serial in this process).

    A batch the executor reports lost (after its retries) yields a ``failed`` row per job."""
    from flywheel_hybrid.studies.executors import SerialExecutor

    executor = executor or SerialExecutor()
    size = batch_size or default_batch_size(len(jobs), executor.workers)
    parts = batches(jobs, size)
    values = dict(base)
    rows: list[dict | None] = [None] * len(jobs)
    for k, result in executor.map_batches(run_batch, values, parts, cycles):
        start = k * size
        if isinstance(result, BaseException):
            result = [{"variant": j[0], "cycle": j[2], "driveline": j[3], "status": "failed",
                       "error": f"task lost: {type(result).__name__}: {result}", **j[1]} for j in parts[k]]
        rows[start:start + len(result)] = result
        if progress is not None:
            progress.update(len(result))
    missing = [i for i, r in enumerate(rows) if r is None]
    if missing:
        raise RuntimeError(f"executor returned no rows for jobs {missing[:10]}")
    return rows


def load_cycles(names: list[str]) -> dict[str, Cycle]:
    """Cycles by the names given (shipped names or CSV paths), loaded once, shipped with the tasks."""
    return {n: load_cycle(n) for n in names}


def columns(rows: list[dict], param_names: list[str]) -> list[str]:
    """Column order: ids, swept parameters, then every result key in first-seen order."""
    cols = list(ID_COLUMNS) + [n for n in param_names if n not in ID_COLUMNS]
    seen = set(cols)
    for r in rows:
        for k in r:
            if k not in seen:
                seen.add(k)
                cols.append(k)
    return cols


def write_table(out_dir: str, rows: list[dict], cols: list[str]) -> list[str]:
    """``results.csv`` (and ``results.parquet`` when pyarrow is importable); the paths written."""
    path = os.path.join(out_dir, "results.csv")
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=cols, restval="", lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    written = [path]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    table = pa.table({c: [r.get(c) for r in rows] for c in cols})
    pq.write_table(table, os.path.join(out_dir, "results.parquet"))
    return written + [os.path.join(out_dir, "results.parquet")]


def best_rows(rows: list[dict], param_names: list[str]) -> list[dict]:
    """Per cycle x driveline: the ``ok`` row with the least fuel (its variant and figures)."""
    out = []
    for (cyc, dl), rs in groups(rows).items():
        key = fuel_key(rs)
        ok = [r for r in rs if r["status"] == "ok"]
        if key is None or not ok:
            out.append({"cycle": cyc, "driveline": dl, "best": None})
            continue
        b = min(ok, key=lambda r: r[key])
        out.append({"cycle": cyc, "driveline": dl, "fuel_key": key, "fuel": b[key], "variant": b["variant"],
                    "params": {n: b[n] for n in param_names}, MISS_KEY: b.get(MISS_KEY)})
    return out


def summarise_sweep(rows: list[dict], param_names: list[str], design: dict, wall_s: float,
                    workers: int) -> dict:
    """``summary.json``: the design, counts, every failure, wall time, runs/s, best per cycle."""
    failed = [r for r in rows if r["status"] != "ok"]
    return {"design": design, "parameters": param_names,
            "counts": {"variants": len({r["variant"] for r in rows}), "runs": len(rows),
                       "ok": len(rows) - len(failed), "failed": len(failed)},
            "failures": [{k: r[k] for k in ID_COLUMNS} | {n: r.get(n) for n in param_names} for r in failed],
            "wall_s": wall_s, "runs_per_s": len(rows) / wall_s if wall_s > 0 else None, "workers": workers,
            # the model core of this process (a LocalCluster's workers import the same package)
            "core": compiled.status(),
            "best": best_rows(rows, param_names)}


def write_outputs(out_dir: str, rows: list[dict], param_names: list[str], summary: dict,
                  plots: bool = True) -> list[str]:
    """Table, summary and plots into ``out_dir``; the paths written."""
    os.makedirs(out_dir, exist_ok=True)
    written = write_table(out_dir, rows, columns(rows, param_names))
    path = os.path.join(out_dir, "summary.json")
    with open(path, "w", encoding="utf-8") as f:
        json.dump(summary, f, indent=2, default=str)
        f.write("\n")
    written.append(path)
    if plots:
        written += plot_all(out_dir, rows, param_names)
    return written


def base_params(args) -> Params:
    """The parameter set of a sweep, loaded once: shipped config, ``--params`` files, ``--set``."""
    from flywheel_hybrid.params import default_config_files, load_params, parse_override

    return load_params(default_config_files() + list(args.params), dict(parse_override(s) for s in args.set))


def sweep(base: Params, variants: list[dict], cycle_names: list[str], drivelines: list[str],
          executor=None, batch_size: int | None = None, progress: bool = True) -> tuple[list[dict], float]:
    """Rows of every variant x cycle x driveline and the wall time [s] it took."""
    cycles = load_cycles(cycle_names)
    jobs = make_jobs(variants, cycle_names, drivelines)
    t0 = time.perf_counter()
    rows = execute(base, jobs, cycles, executor, batch_size, Progress(len(jobs)) if progress else None)
    return rows, time.perf_counter() - t0


def report_best(summary: dict) -> None:
    """Print the counts and the best variant of each cycle x driveline."""
    c = summary["counts"]
    print(f"{c['runs']} runs ({c['variants']} variants), {c['ok']} ok, {c['failed']} failed, "
          f"{summary['wall_s']:.1f} s, {summary['runs_per_s']:.1f} runs/s on {summary['workers']} worker(s), "
          f"{summary['core']['core']} model core")
    if summary["core"]["core"] != "compiled":
        print("  (`make compiled` builds the compiled core: the same results, several times faster)")
    for b in summary["best"]:
        if b.get("fuel") is None:
            print(f"  {b['cycle']} {b['driveline']}: no successful run")
            continue
        ps = ", ".join(f"{k}={v:g}" for k, v in b["params"].items())
        print(f"  {b['cycle']} {b['driveline']}: best {b['fuel_key']} = {b['fuel']:.4f} at {ps}")


def main_sweep(args) -> int:
    """``flywheel-hybrid sweep``: exit 0 when at least one run succeeded, 1 otherwise."""
    from flywheel_hybrid.params import drivelines
    from flywheel_hybrid.studies.executors import make_executor

    base = base_params(args)
    axes = [parse_axis(g) for g in args.grid]
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise ParameterError(f"--grid names a parameter twice: {names}")
    if args.random:
        variants = random_variants(axes, args.random, args.seed)
        design = {"kind": "random", "n": args.random, "seed": args.seed}
    else:
        variants = grid_variants(axes)
        design = {"kind": "grid"}
    design.update(axes=[a.__dict__ for a in axes], cycles=args.cycles, drivelines=drivelines(args.driveline))
    with make_executor(args.scheduler, args.workers, args.retries) as ex:
        rows, wall = sweep(base, variants, args.cycles, design["drivelines"], ex, args.batch_size)
        summary = summarise_sweep(rows, names, design, wall, ex.workers)
    for path in write_outputs(args.out, rows, names, summary, plots=not args.no_plots):
        print(f"wrote {path}")
    report_best(summary)
    return 0 if summary["counts"]["ok"] else 1

"""``flywheel-hybrid`` command line: simulate (batch), launch (distributed graph), calibrate, ablation,
the design studies cycles and period, the fuel optimum, design sweeps and searches, recover (a killed
recording) and export (a recording as tables)."""
from __future__ import annotations

import argparse
import os
import sys

from flywheel_hybrid.model.cycles import CycleError, load_cycle
from flywheel_hybrid.params import ParameterError, drivelines, load_from_args
from flywheel_hybrid.studies import report


def _common(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--cycle", default="ece15", help="shipped cycle name or CSV path (t_s,v_mps)")
    ap.add_argument("--params", action="append", default=[], metavar="FILE",
                    help="extra parameter YAML loaded after the shipped config/ (repeatable)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override one parameter (repeatable)")
    ap.add_argument("--json", metavar="OUT.json", help="write the results document")


#: exit code of ``simulate`` when a run's drive quality is outside tolerance (and no --allow-trace-miss)
EXIT_DRIVE_QUALITY = 3


def cmd_simulate(args) -> int:
    from flywheel_hybrid.model.sim import run
    from flywheel_hybrid.studies.charge import with_charge_sustaining

    cycle = load_cycle(args.cycle)
    runs, params = {}, {}
    for dl in drivelines(args.driveline):
        p = load_from_args(args, dl)
        runs[dl] = run(p, cycle, history=bool(args.plot))
        if dl == "hybrid":
            with_charge_sustaining(runs[dl], p, cycle)
        params = p.to_dict()
    params.pop("driveline", None)
    doc = report.document(cycle, runs, params, {"derived": report.derived_info(load_from_args(args))})
    print(report.table({k: v for k, v in runs.items()}, f"batch simulation, cycle {cycle.name} "
                       f"({cycle.duration_s:.0f} s, {cycle.distance_m:.1f} m)"))
    if "hybrid" in runs:
        print(report.charge_sustaining_line(runs["hybrid"]))
    if doc.get("saving_fraction") is not None:
        print(f"saving (charge-sustaining hybrid vs direct): {100 * doc['saving_fraction']:.1f} %")
    print("\n".join(report.drive_quality_lines(runs)))
    print(report.energy_table(runs))
    if args.json:
        report.write_json(args.json, doc)
        print(f"wrote {args.json}")
    if args.plot:
        report.plot_fig6(args.plot, runs, f"{cycle.name}: flywheel hybrid vs direct CVT driveline (batch)")
        print(f"wrote {args.plot}")
    if not doc["drive_quality_within_tolerance"]:
        bad = ", ".join(k for k, r in runs.items() if not r["drive_quality"]["within_tolerance"])
        if args.allow_trace_miss:
            print(f"flywheel-hybrid: warning: drive quality outside tolerance ({bad}); accepted by --allow-trace-miss",
                  file=sys.stderr)
        else:
            print(f"flywheel-hybrid: drive quality outside tolerance ({bad}): the fuel figures are not those of the"
                  f" cycle (exit {EXIT_DRIVE_QUALITY}; --allow-trace-miss accepts the run)", file=sys.stderr)
            return EXIT_DRIVE_QUALITY
    return 0


def cmd_launch(args) -> int:
    from flywheel_hybrid.ros.launcher import main_launch
    return main_launch(args)


def cmd_calibrate(args) -> int:
    from flywheel_hybrid.studies.calibration import main_calibrate
    return main_calibrate(args)


def cmd_ablation(args) -> int:
    from flywheel_hybrid.studies.calibration import main_ablation
    return main_ablation(args)


def cmd_cycles(args) -> int:
    from flywheel_hybrid.studies.design import main_cycles
    return main_cycles(args)


def cmd_period(args) -> int:
    from flywheel_hybrid.studies.design import main_period
    return main_period(args)


def cmd_recover(args) -> int:
    from flywheel_hybrid.ros.mcap_recover import recover_recording
    try:
        reports = recover_recording(args.path, args.output)
    except (OSError, ValueError) as e:
        print(f"flywheel-hybrid recover: {e}", file=sys.stderr)
        return 1
    for r in reports:
        print(f"wrote {r.output}: {r.messages} messages {r.per_topic}; read {r.bytes_used} of {r.bytes_total} "
              f"bytes ({r.stop_reason}); damaged records skipped: {r.damaged_records}")
    if os.path.isdir(args.path):
        print(f"wrote {os.path.join(args.path, 'metadata.yaml')}")
    return 0


def cmd_export(args) -> int:
    from flywheel_hybrid.ros.bag_reader import export_frames
    fmt, out_dir = ("parquet", args.parquet) if args.parquet else ("csv", args.csv)
    try:
        written = export_frames(args.recording, out_dir, fmt)
    except (OSError, ValueError) as e:
        print(f"flywheel-hybrid export: {e}", file=sys.stderr)
        return 1
    print("wrote " + ", ".join(written))
    return 0


def cmd_optimum(args) -> int:
    from flywheel_hybrid.studies.optimum_report import main_optimum
    return main_optimum(args)


def cmd_sweep(args) -> int:
    from flywheel_hybrid.studies.sweep import main_sweep
    return main_sweep(args)


def cmd_optimize(args) -> int:
    from flywheel_hybrid.studies.optimize import main_optimize
    return main_optimize(args)


def _design(ap: argparse.ArgumentParser) -> None:
    """Options that ``sweep`` and ``optimize`` share: cycles, parameters, executor, output."""
    ap.add_argument("--cycles", nargs="+", default=["ece15"], metavar="CYCLE", help="cycle names or CSV paths")
    ap.add_argument("--params", action="append", default=[], metavar="FILE",
                    help="extra parameter YAML loaded after the shipped config/ (repeatable)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override one parameter of the base set (repeatable)")
    ap.add_argument("--out", required=True, metavar="DIR", help="results.csv/.parquet, summary.json, plots")
    ap.add_argument("--scheduler", metavar="tcp://HOST:8786", help="run on this Dask cluster")
    ap.add_argument("--workers", type=int, default=None,
                    help="local Dask cluster of N worker processes (default: all cores; 0 = serial)")
    ap.add_argument("--retries", type=int, default=2, help="re-runs of a failed or lost task")
    ap.add_argument("--batch-size", type=int, default=None, help="runs per task (default: about 4 tasks a worker)")
    ap.add_argument("--no-plots", action="store_true", help="table and summary only")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="flywheel-hybrid", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="batch run of the model core")
    _common(s)
    s.add_argument("--driveline", choices=("hybrid", "direct", "both"), default="both")
    s.add_argument("--plot", metavar="OUT.png", help="write the Fig. 6 plot")
    s.add_argument("--allow-trace-miss", action="store_true",
                   help=f"exit 0 even when a run's drive quality is outside tolerance (else exit {EXIT_DRIVE_QUALITY})")
    s.set_defaults(func=cmd_simulate)
    la = sub.add_parser("launch", help="run the distributed node graph (one OS process per node)")
    _common(la)
    la.add_argument("--driveline", choices=("hybrid", "direct", "both"), default="hybrid")
    la.add_argument("--realtime", action="store_true", help="wall-clock 100 Hz instead of lockstep")
    la.add_argument("--record", metavar="DIR", help="write the MCAP recording and CSV here")
    la.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: a free-ish one)")
    la.add_argument("--compare-batch", action="store_true",
                    help="also run the batch model and print both side by side")
    la.add_argument("--timeout-s", type=float, default=600.0, help="wall-time limit of the run")
    la.add_argument("--respawn", action="store_true",
                    help="restart a control node that dies (lockstep: the run still equals batch)")
    la.add_argument("--namespace", default="", help="ROS namespace of the graph (e.g. /car2)")
    la.add_argument("--plant", choices=("sim", "bus"), default="sim",
                    help="sim: plant_simulator; bus: vehicle_bus_bridge + the bus-side vehicle on a host-local CAN bus")
    la.set_defaults(func=cmd_launch)
    c = sub.add_parser("calibrate", help="fit fuel_map_scale to the direct driveline's 6.7 l/100 km")
    _common(c)
    c.add_argument("--target", type=float, default=6.7, help="direct-driveline target [l/100 km]")
    c.add_argument("--write", action="store_true", help="write the value into config/driveline.yaml")
    c.set_defaults(func=cmd_calibrate)
    ab = sub.add_parser("ablation", help="hybrid vs direct with model parts switched off")
    _common(ab)
    ab.add_argument("--markdown", metavar="OUT.md", help="also write the table as Markdown")
    ab.set_defaults(func=cmd_ablation)
    cy = sub.add_parser("cycles", help="both drivelines on every shipped cycle (or --cycles ...), one table")
    _common(cy)
    cy.add_argument("--cycles", nargs="+", metavar="CYCLE", help="cycle names or CSV paths (default: all shipped)")
    cy.add_argument("--markdown", metavar="OUT.md", help="also write the table as Markdown")
    cy.add_argument("--strategies", nargs="+", choices=("seed", "ecms"), default=["seed", "ecms"],
                    metavar="STRATEGY", help="hybrid strategies, one row each (default: seed ecms)")
    cy.add_argument("--optimum", action="store_true",
                    help="add each cycle's charge-sustaining DP optimum and the column strategy / optimum"
                         " (ECE-15 about 10 s, WLTC several minutes)")
    cy.set_defaults(func=cmd_cycles)
    pe = sub.add_parser("period", help="both drivelines at several control periods: convergence and wall time")
    _common(pe)
    pe.add_argument("--periods", nargs="+", type=float, default=[0.005, 0.01, 0.02, 0.04], metavar="S",
                    help="control periods [s] (default 0.005 0.01 0.02 0.04)")
    pe.add_argument("--markdown", metavar="OUT.md", help="also write the table as Markdown")
    pe.set_defaults(func=cmd_period)
    rc = sub.add_parser("recover", help="complete a killed recording: a rosbag2 folder or a truncated MCAP file")
    rc.add_argument("path", help="bag folder (every *.mcap.part recovered, metadata.yaml written) or MCAP file")
    rc.add_argument("-o", "--output", help="output MCAP for a file (default: without .part, else .recovered.mcap)")
    rc.set_defaults(func=cmd_recover)
    ex = sub.add_parser("export", help="a recording as one table per topic (columns named by the contract)")
    ex.add_argument("recording", help="bag folder, MCAP file or .mcap.part")
    fmt = ex.add_mutually_exclusive_group(required=True)
    fmt.add_argument("--csv", metavar="DIR", help="write DIR/<topic>.csv")
    fmt.add_argument("--parquet", metavar="DIR", help="write DIR/<topic>.parquet")
    ex.set_defaults(func=cmd_export)

    op = sub.add_parser("optimum", help="dynamic-programming fuel optimum of both drivelines vs the seed strategy")
    _common(op)
    op.add_argument("--plot", metavar="OUT.png", help="optimal flywheel speed and engine use vs the strategy run")
    op.add_argument("--grid", type=int, metavar="N", help="flywheel grid points, fine (default 201; coarse: half)")
    op.add_argument("--time-step", type=float, default=1.0, metavar="S", help="step of the programme [s]")
    op.add_argument("--start-speed", type=float, metavar="RAD_S", help="like-for-like start (default: the run's)")
    op.add_argument("--end-speed", type=float, metavar="RAD_S", help="like-for-like least end (default: the run's)")
    op.set_defaults(func=cmd_optimum)
    sw = sub.add_parser("sweep", help="grid or random design sweep (serial or on Dask): table, summary, plots")
    _design(sw)
    sw.add_argument("--grid", action="append", required=True, metavar="NAME=START:STOP:N",
                    help="swept parameter (repeatable; the full grid of all of them)")
    sw.add_argument("--random", type=int, default=0, metavar="N", help="N random points inside the grid's bounds")
    sw.add_argument("--seed", type=int, default=0, help="seed of --random")
    sw.add_argument("--driveline", choices=("hybrid", "direct", "both"), default="hybrid")
    sw.set_defaults(func=cmd_sweep)
    op = sub.add_parser("optimize", help="search a design space with Optuna (TPE, seeded): table, summary, plots")
    _design(op)
    op.add_argument("--space", action="append", required=True, metavar="NAME=LO:HI", help="searched parameter")
    op.add_argument("--trials", type=int, default=50, help="number of trials")
    op.add_argument("--objective", default="fuel_l_per_100km_charge_sustaining",
                    help="result key minimised (mean over the cycles; falls back to the next fuel figure)")
    op.add_argument("--seed", type=int, default=0, help="seed of the TPE sampler")
    op.add_argument("--parallel-trials", type=int, default=4,
                    help="trials asked and evaluated together (the result depends on it, not on the executor)")
    op.add_argument("--driveline", choices=("hybrid", "direct"), default="hybrid")
    op.set_defaults(func=cmd_optimize)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ParameterError, CycleError) as e:
        print(f"flywheel-hybrid: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

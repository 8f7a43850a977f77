"""``flywheel-hybrid launch``: start every node as its own OS process and run a cycle.

For each driveline: pick a ROS domain, start driver, pedal_translation,
steering_management, component_controllers, recorder and plant_simulator as separate
processes (:class:`flywheel_hybrid.ros.graph.Graph`), supervise them
(:class:`~flywheel_hybrid.ros.supervisor.Supervisor`: a dead control node is reported on ``/diagnostics`` within
milliseconds, and restarted with ``--respawn``; a dead recorder leaves the run going,
degraded), wait for the plant's own exit (0 = done, 3 = failed: its results document is
read from the file it writes, never from a DDS message), end every other process with
SIGINT (SIGKILL after 10 s), check that none is left and count this run's own Fast DDS
shared-memory files left behind, and write the results document.

Run outcome and exit code: ``done`` 0; ``failed`` 3 (a node died without ``--respawn``, a
lockstep timeout, a graph that never got ready); ``crashed`` 4 (the plant itself died);
``timeout`` 5; a parameter refused by the plant 2; ``stopped`` 130 (Ctrl-C / SIGTERM to the
launcher: the graph is ended cleanly).
"""
from __future__ import annotations

import json
import os
import signal
import threading
import time

from flywheel_hybrid.bus.transport import run_channel
from flywheel_hybrid.model.cycles import load_cycle
from flywheel_hybrid.params import default_config_files, drivelines, load_from_args, load_params, parse_override
from flywheel_hybrid.ros.graph import CONTROL_NODES, ECU, NODES, PLANTS, ExitWatch, Graph
from flywheel_hybrid.ros.recording import recording_stem
from flywheel_hybrid.ros.shm import shm_clean, shm_drop_unlocked_ports, shm_orphans, shm_segments
from flywheel_hybrid.ros.spinner import SPIN_HEALTH_KEYS
from flywheel_hybrid.ros.supervisor import Supervisor
from flywheel_hybrid.studies import report

EXIT_CODES = {"done": 0, "parameter error": 2, "failed": 3, "crashed": 4, "timeout": 5, "stopped": 130}
MAX_RESPAWNS = 3            # per node and run: a node that keeps dying is not restarted again
POLL_S = 0.002              # how often the supervisor looks at its processes where it cannot wait for their exits
WAIT_S = 0.05               # its longest wait otherwise: a process exit (ExitWatch) or a health message ends it
REPORT_PERIOD_S = 0.5       # the supervisor repeats its report of dead / gone / degraded nodes this often


def run_graph(driveline: str, cycle_name: str, realtime: bool, param_files: list[str], overrides: dict,
              record_dir: str, domain_id: int, timeout_s: float, log=print, respawn: bool = False,
              namespace: str = "", nodes: tuple[str, ...] | None = None, on_start=None, plant: str = "sim") -> dict:
    """Run one driveline over a cycle on the distributed graph; the run's document.

    ``plant``: ``sim`` (plant_simulator) or ``bus`` (vehicle_bus_bridge + the bus-side vehicle
    ``vehicle_ecu_sim`` on a host-local CAN bus; every other node unchanged).

    ``on_start(graph)``, when given, is called once the processes are started (fault
    injection in the launch tests)."""
    record_dir = os.path.abspath(record_dir)
    log_dir = os.path.join(record_dir, "logs", driveline)
    results_file = os.path.join(log_dir, "plant_results.json")
    os.makedirs(log_dir, exist_ok=True)
    if os.path.exists(results_file):
        os.remove(results_file)
    plant_node = PLANTS[plant][0]
    if nodes is None:
        nodes = tuple(n for n in NODES if n != "plant_simulator") + PLANTS[plant]
    params = dict(overrides)
    params.update({"driveline": driveline, "cycle": cycle_name, "lockstep": not realtime,
                   "graph_nodes": ",".join(n for n in nodes if n != ECU), "record_dir": record_dir,
                   "results_file": results_file})
    if plant == "bus":      # the run's own host-local bus (port and group of its domain)
        interface = params.get("bus_interface") or load_params(param_files).bus_interface
        params.setdefault("bus_channel", run_channel(interface, domain_id))
    stale = {"before": len(shm_drop_unlocked_ports(domain_id))}   # an earlier run's, never adopted by this one
    sup = Supervisor(domain_id, namespace)
    t_start = time.monotonic()
    graph = Graph(domain_id, param_files, params, log_dir, nodes, namespace)
    watch = ExitWatch(graph, sup.wakeup.trigger)
    wait_s = WAIT_S if watch.active else POLL_S
    if on_start is not None:
        on_start(graph)
    outcome, reason, plant_code = None, None, None
    dead: dict[str, float] = {}             # control node -> when its death was seen
    respawns: dict[str, int] = {}
    restarted: dict[str, int] = {}          # node -> pid of the restarted process, until it is back
    degraded: list[str] = []
    gone: set[str] = set()                  # nodes that exited and are not restarted (not waited for)
    events: list[dict] = []
    handled: set[int] = set()
    shm_noted = False
    last_report = -1e9
    interrupted = []
    previous = {}

    def note_back(now: float, late: bool = False) -> bool:
        """Restarted nodes seen ready since (``late``: only in the words collected after the run)."""
        back = [(name, pid) for name, pid in restarted.items() if sup.back(name, pid)]
        for name, pid in back:
            del restarted[name]
            dead.pop(name, None)
            events.append({"t_s": round(now, 3), "node": name, "pid": pid, "back": True, "after_the_run": late})
            log(f"[{driveline}] {name} is back (pid {pid}) at {now:.2f} s{' (seen after the run)' if late else ''}")
        return bool(back)
    if threading.current_thread() is threading.main_thread():       # signals reach the main thread only
        previous = {s: signal.signal(s, lambda signum, frame: interrupted.append(signum))
                    for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        while outcome is None:
            if interrupted:
                outcome, reason = "stopped", f"signal {interrupted[0]} to the launcher: the graph was ended"
                break
            sup.spin(wait_s)
            now = time.monotonic() - t_start
            if not shm_noted and sup.health.get(plant_node, {}).get("state") == "running":
                graph.note_shm()
                shm_noted = True
            changed = False
            for name, code in graph.dead().items():
                pid = graph.procs[name].pid
                if name in (plant_node, ECU) or pid in handled:
                    continue
                handled.add(pid)
                events.append({"t_s": round(now, 3), "node": name, "pid": pid, "exit_code": code})
                if name == "recorder" or name not in CONTROL_NODES:
                    gone.add(name)
                    degraded.append(f"{name} exited with code {code} at {now:.2f} s; the run goes on without it")
                    log(f"[{driveline}] {degraded[-1]}")
                    changed = True
                    continue
                dead[name] = now
                changed = True
                log(f"[{driveline}] {name} (pid {pid}) exited with code {code}{_signal_name(code)} at {now:.2f} s")
                if respawn and respawns.get(name, 0) < MAX_RESPAWNS:
                    respawns[name] = respawns.get(name, 0) + 1
                    restarted[name] = graph.start(name).pid
                    events[-1]["respawned_pid"] = restarted[name]
            changed = note_back(now) or changed
            # on a change, and again while there is anything to report: a node that has not named the
            # supervisor yet when the report arrives (a late joiner's history) ignores it, and takes the next
            if changed or ((dead or gone or degraded) and now - last_report >= REPORT_PERIOD_S):
                sup.report(sorted(dead), sorted(gone), respawn, respawns, degraded)
                last_report = now
            plant_proc = graph.procs[plant_node]
            ecu = graph.procs.get(ECU)
            if ecu is not None and ecu.poll() is not None and plant_proc.poll() is None and ecu.returncode != 0:
                outcome, reason = "crashed", f"{ECU} exited with code {ecu.returncode}"
            elif plant_proc.poll() is not None:
                plant_code = plant_proc.returncode
                outcome = {0: "done", 2: "parameter error", 3: "failed"}.get(plant_code, "crashed")
            elif now > timeout_s:
                outcome, reason = "timeout", f"no result within {timeout_s} s"
    finally:
        watch.close()
        for s, h in previous.items():
            signal.signal(s, h)
        codes = graph.stop()
        t_end = time.monotonic() + 1.0          # the nodes' last words (delivered before they exited)
        while time.monotonic() < t_end and any(sup.health.get(n, {}).get("state") != "stopped"
                                               for n in graph.procs):
            sup.spin(0.02)
        note_back(time.monotonic() - t_start, late=True)
        unnamed = sup.unnamed()
        sup.close()
    plant_doc = _read_json(results_file) or {}
    if outcome == "crashed" and reason is None:
        reason = f"{plant_node} exited with code {plant_code}"
    elif outcome in ("failed", "parameter error"):
        reason = plant_doc.get("reason") or f"{plant_node} exited with code {plant_code}"
    if plant_doc and plant_doc.get("state") != "done" and outcome == "done":
        outcome, reason = "failed", f"plant results say {plant_doc.get('state')!r}"
    time.sleep(0.2)
    cut = graph.teardown_cut()
    own_at_exit = shm_orphans(graph.shm_own)
    if own_at_exit:
        # SIGKILLed or watchdog-ended nodes leave theirs; and Fast DDS itself can leave a port file
        # of the run's domain when its participants exit together (seen once in CI after a clean
        # run, mapped by no process).  The clean removes only files no live process owns; what it
        # removed stays counted in shm_segments_at_exit.
        shm_clean()
    stale["after"] = len(shm_drop_unlocked_ports(domain_id))     # what the clean cannot find (ros/shm.py)
    own_left = shm_orphans(graph.shm_own)
    recording = _read_json(os.path.join(record_dir, recording_stem(driveline, cycle_name, namespace)
                                        + ".summary.json"))
    doc = {"outcome": outcome, "exit_code": EXIT_CODES.get(outcome, 1), "reason": reason, "domain_id": domain_id,
           "plant": plant_doc or None, "plant_choice": plant,
           "namespace": namespace, "nodes": [{"name": n, "pid": p.pid, "exit_code": codes[n]}
                                             for n, p in graph.procs.items()],
           "processes": graph.history, "events": events, "respawns": respawns, "degraded": degraded,
           "shm_segments_left": len(own_left), "shm_left": own_left, "shm_segments_at_exit": len(own_at_exit),
           "shm_unlocked_ports_removed": stale,
           "shm_segments_other": len(shm_segments() - graph.shm_own), "teardown_cut": cut,
           "killed_at_stop": graph.killed,
           "failed_at_stop": graph.failed_at_stop, "stop_deferred_s": graph.stop_deferred, "recording": recording,
           "health_unnamed": unnamed,
           "health": {n: {"state": h.get("state"), "refused": h.get("refused"),
                          **{k: h.get(k) for k in ("realtime",) + SPIN_HEALTH_KEYS if k in h}}
                      for n, h in sup.health.items()}}
    if outcome != "done":
        log(f"[{driveline}] graph run {outcome}: {reason}; logs in {log_dir}")
    elif degraded:
        log(f"[{driveline}] graph run done, degraded: {'; '.join(degraded)}")
    return doc


def _signal_name(code: int | None) -> str:
    """`` (SIGSEGV)`` for an exit code that is a signal, else nothing."""
    if code is None or code >= 0:
        return ""
    try:
        return f" ({signal.Signals(-code).name})"
    except ValueError:
        return ""


def _read_json(path: str):
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def main_launch(args) -> int:
    cycle = load_cycle(args.cycle)
    files = default_config_files() + [os.path.abspath(f) for f in args.params]
    overrides = dict(parse_override(s) for s in args.set)
    record_dir = args.record or os.path.join("out", "recordings")
    base_domain = args.domain_id if args.domain_id is not None else 150 + os.getpid() % 60   # above the tests (61-94)
    runs, graphs, batch = {}, {}, {}
    code = 0
    for n, dl in enumerate(drivelines(args.driveline)):
        g = run_graph(dl, args.cycle, args.realtime, files, overrides, record_dir, base_domain + n,
                      args.timeout_s, respawn=args.respawn, namespace=args.namespace, plant=args.plant)
        graphs[dl] = g
        if g["outcome"] != "done":
            code = code or g["exit_code"]
            continue
        runs[dl] = g["plant"]["results"]
        if args.compare_batch:
            from flywheel_hybrid.model.sim import run
            interface = None
            if args.plant == "bus":                 # the batch run of the same quantised interface
                from flywheel_hybrid.bus.codec import Codec
                interface = Codec()
            batch[dl] = run(load_from_args(args, dl), cycle, history=False, interface=interface)
    p = load_from_args(args)
    params = p.to_dict()
    params.pop("driveline", None)
    graph_doc = graph_summary(graphs)
    extra = {"graph": graph_doc, "mode": "realtime" if args.realtime else "lockstep",
             "recording": {dl: (g["recording"] or {}).get("mcap") for dl, g in graphs.items()},
             "recording_summary": {dl: g["recording"] for dl, g in graphs.items()}}
    timing = {dl: t for dl, t in ((dl, run_timing(g)) for dl, g in graphs.items()) if t}
    if timing:
        extra["timing"] = timing[next(iter(timing))] if len(timing) == 1 else {"runs": timing}
        if len(timing) > 1:
            for key in ("period_jitter_p99_ms", "pedal_to_setpoint_latency_p99_ms"):
                vals = [t[key] for t in timing.values() if key in t]
                if vals:
                    extra["timing"][key] = max(vals)
    if batch:
        extra["batch"] = {dl: {k: v for k, v in r.items()} for dl, r in batch.items()}
        extra["batch_vs_distributed_fuel_rel_diff"] = {
            dl: _rel(runs[dl]["fuel_g"], batch[dl]["fuel_g"]) for dl in batch}
    doc = report.document(cycle, runs, params, extra) if runs else {"graph": graph_doc, **extra}
    mode = "real time" if args.realtime else "lockstep"
    if runs:
        cols = {}
        for dl in runs:
            if dl in batch:
                cols[f"{dl} batch"] = batch[dl]
            cols[f"{dl} graph"] = runs[dl]
        print(report.table(cols, f"distributed run ({mode}, {len(NODES)} processes per driveline), "
                                 f"cycle {cycle.name}"))
        if doc.get("saving_fraction_charge_corrected") is not None:     # charge-sustaining: `simulate` (batch)
            print(f"saving (charge-corrected hybrid vs direct, distributed):"
                  f" {100 * doc['saving_fraction_charge_corrected']:.1f} %")
        for dl, d in extra.get("batch_vs_distributed_fuel_rel_diff", {}).items():
            print(f"{dl}: |distributed - batch| / batch fuel = {d:.2e}")
        for dl, r in graph_doc["runs"].items():
            print(f"{dl}: {r['ticks']} ticks in {r['wall_s']:.2f} s wall = {r['realtime_factor']:.2f} x real time;"
                  f" recorder missing messages: {r['recorder_missing']}; shm segments left: {r['shm_segments_left']}")
        if timing:
            for dl, t in timing.items():
                print(f"{dl}: timing " + ", ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}"
                                                   for k, v in t.items()))
    for dl, g in graphs.items():
        extra_txt = "".join([f"; respawns {g['respawns']}" if g["respawns"] else "",
                             f"; degraded: {'; '.join(g['degraded'])}" if g["degraded"] else ""])
        print(f"{dl}: outcome {g['outcome']} (exit code {g['exit_code']})"
              + (f": {g['reason']}" if g["reason"] else "") + extra_txt)
    if args.json:
        report.write_json(args.json, doc)
        print(f"wrote {args.json}")
    return code


def run_timing(g: dict) -> dict:
    """Timing of one graph run: the plant's period figures and the recorder's pedal-to-setpoint
    latency (empty for a lockstep run without latency data)."""
    t = dict((g.get("plant") or {}).get("timing") or {})
    lat = (g.get("recording") or {}).get("pedal_to_setpoint_latency_ms") or {}
    if lat:
        t["pedal_to_setpoint_latency_p99_ms"] = lat["p99"]
        t["pedal_to_setpoint_latency_p50_ms"] = lat["p50"]
    return t


def _rel(a: float, b: float) -> float:
    """|a - b| / b, or |a - b| where b is 0 (a cycle the flywheel covers alone)."""
    return abs(a - b) / b if b > 0.0 else abs(a - b)


def graph_summary(graphs: dict) -> dict:
    """Aggregate and per-driveline summary (nodes, ticks, wall and sim time, speed) of graph runs."""
    runs = {}
    nodes = []
    for dl, g in graphs.items():
        pl = g.get("plant") or {}
        ticks = pl.get("ticks", 0)
        wall = pl.get("wall_s", 0.0)
        sim = pl.get("sim_s", 0.0)
        runs[dl] = {"outcome": g["outcome"], "exit_code": g["exit_code"], "reason": g["reason"],
                    "respawns": g["respawns"], "degraded": g["degraded"], "events": g["events"],
                    "domain_id": g["domain_id"], "nodes": g["nodes"], "ticks": ticks,
                    "wall_s": wall, "sim_s": sim, "realtime_factor": sim / wall if wall else 0.0,
                    "shm_segments_left": g["shm_segments_left"],
                    "recorder_missing": (g.get("recording") or {}).get("missing_total"),
                    "plant_choice": g.get("plant_choice"), "bus": pl.get("bus")}
        nodes += [dict(n, driveline=dl) for n in g["nodes"]]
    ticks = sum(r["ticks"] for r in runs.values())
    wall = sum(r["wall_s"] for r in runs.values())
    sim = sum(r["sim_s"] for r in runs.values())
    return {"nodes": nodes, "ticks": ticks, "wall_s": wall, "sim_s": sim,
            "realtime_factor": sim / wall if wall else 0.0, "runs": runs}

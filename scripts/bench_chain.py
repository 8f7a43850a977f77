"""Lockstep limit, side by side in one run: the bare 5-hop rclpy chain and the project's lockstep graph.

    python scripts/bench_chain.py [--ticks 2000] [--repeats 3] [--json out/bench_chain.json]

Bare chain: 5 processes; hop i takes one ``Float64MultiArray`` on ``chain_i`` and publishes it
on ``chain_{i+1}``; the last hop answers the first, which then sends the next tick (lockstep).
Each hop waits on an rcl wait set; QoS is the project's control QoS
(``flywheel_hybrid.ros.nodes.common.control_qos``: RELIABLE, TRANSIENT_LOCAL, the contract's
depth).  50 warm-up ticks (discovery) are not timed.
Graph: ``flywheel_hybrid.ros.launcher.run_graph`` (hybrid, lockstep) on a synthetic cycle of
the same number of ticks, as shipped; woken by every input (``lockstep_wake: every_input``,
``recorder_take_period_s: 0``: each node wakes on the measurement and again on its upstream
input, the recorder on every message); with the public ``SingleThreadedExecutor`` in every
node instead of the wait set (``spin_mode: executor``, ``ros/spinner.py``); in the real-time
mode (``lockstep_realtime: true``), beside the bare chain in the same mode (``chain_realtime``:
each hop calls ``bus.realtime.apply_realtime`` as the graph's nodes do); and as shipped without
the recorder (``nodes=``).  ms per tick is the plant's own loop wall time / ticks, and
every graph variant's results document must equal the others to the bit (else exit 1).
Each node of the graph also counts, from its first input once it is ready, its wake-ups (batches
of input) and its process's CPU time (every thread; ``ros/spinner.py`` ``input_batches``,
``input_cpu_s``): printed per tick, the median over the runs of each variant.
Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a domain of the block from
FLYWHEEL_TEST_DOMAIN_BASE (default 160).  The runs alternate (chain, then each graph variant)
``--repeats`` times; median, min and max are printed (the machine is shared), and the ratios of
the medians.

Beside the ratios, the cost per delivery: a tick of the chain delivers ``HOPS`` messages; a tick of
the graph delivers each control topic's message (and ``/clock``) to every subscriber the contract
names in that graph (``deliveries_per_tick``, from ``flywheel_hybrid.ros.contract``: the
measurement to five readers, the others to their next node and the recorder).  Median ms per tick
divided by deliveries per tick is the cost of one delivery in each set-up.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

from flywheel_hybrid.ros.dds_profile import use_shipped_profile

HOPS = 5
WARMUP = 50
MSG_SIZE = 16


def hop(index: int, ticks: int, size: int, realtime: bool) -> int:
    """One process of the bare chain (index 0 is the head that times the loop); ``realtime``: the
    graph's real-time mode (``bus.realtime.apply_realtime`` at the shipped priority), as the graph's
    nodes take it with ``lockstep_realtime``."""
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from std_msgs.msg import Float64MultiArray

    from flywheel_hybrid.ros.nodes.common import control_qos

    rclpy.init()
    node = rclpy.create_node(f"chain_hop_{index}")
    got: list = []
    sub = node.create_subscription(Float64MultiArray, f"chain_{index}", got.append, control_qos())
    pub = node.create_publisher(Float64MultiArray, f"chain_{(index + 1) % HOPS}", control_qos())
    ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
    if realtime:
        from flywheel_hybrid.bus.realtime import apply_realtime
        from flywheel_hybrid.params import load_params

        p = load_params()
        apply_realtime(p.realtime_priority, p.realtime_lock_memory, lambda line: print(line, file=sys.stderr))

    def take(timeout_s: float) -> list:
        ws.clear_entities()
        ws.add_subscription(sub.handle)
        ws.wait(int(timeout_s * 1e9))
        out = []
        if ws.get_ready_entities("subscription"):
            while (r := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                out.append(r[0])
        return out

    msg = Float64MultiArray()
    deadline = time.monotonic() + 60.0
    t0, result = None, {}
    if index == 0:
        while pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1:
            take(0.01)
            if time.monotonic() > deadline:
                raise SystemExit("chain did not connect within 60 s")
        for k in range(WARMUP + ticks):
            if k == WARMUP:
                t0 = time.perf_counter()
            msg.data = [float(k)] * size
            pub.publish(msg)
            while not any(m.data[0] == k for m in take(5.0)):
                if time.monotonic() > deadline + 600:
                    raise SystemExit(f"tick {k} never came back")
        result = {"ticks": ticks, "wall_s": time.perf_counter() - t0}
        msg.data = [-1.0] * size
        pub.publish(msg)
        take(5.0)
    else:
        done = False
        while not done:
            for m in take(1.0):
                pub.publish(m)
                done = done or m.data[0] < 0
            if time.monotonic() > deadline + 600:
                break
        time.sleep(0.2)               # the stop message delivered before this process goes
    node.destroy_node()
    rclpy.shutdown()
    if result:
        print(json.dumps(result))
    return 0


def chain(ticks: int, domain_id: int, size: int, realtime: bool = False) -> float:
    """ms per tick of one bare-chain run."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    use_shipped_profile(env)          # the graph's Fast DDS profile: the two differ only in what runs on it
    cmd = ([sys.executable, os.path.abspath(__file__), "--ticks", str(ticks), "--size", str(size)]
           + ["--realtime"] * realtime + ["--hop"])
    procs = [subprocess.Popen(cmd + [str(i)], env=env, stdout=subprocess.PIPE, text=True)
             for i in range(HOPS - 1, -1, -1)]
    try:
        out, _ = procs[-1].communicate(timeout=900)
        for p in procs[:-1]:
            p.wait(timeout=30)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    doc = json.loads(out.strip().splitlines()[-1])
    return 1000.0 * doc["wall_s"] / doc["ticks"]


def synthetic_cycle(path: str, duration_s: float) -> None:
    """A short trace: up to 8 m/s and back to a stop, over ``duration_s``."""
    n = int(duration_s)
    with open(path, "w", encoding="utf-8") as f:
        f.write("t_s,v_mps\n")
        for i in range(n + 1):
            f.write(f"{i},{8.0 * min(i, n - i) / (n / 2):.6f}\n")


RESULTS: dict[str, str] = {}      # graph variant -> its results document (the variants must agree to the bit)
# graph variant -> node -> [(wake-ups a tick, CPU ms a tick of the whole process)] per run
NODE_FIGURES: dict[str, dict[str, list[tuple[float, float]]]] = {}


def graph_nodes(recorder: bool) -> tuple[str, ...]:
    """The launcher's nodes, with or without the recorder."""
    from flywheel_hybrid.ros.launcher import NODES

    return NODES if recorder else tuple(n for n in NODES if n != "recorder")


#: the graph's variants beside the shipped one (parameter overrides), each also run with the recorder
VARIANTS = {
    "graph": {},
    # every node woken by every arrival, the recorder at once too (this round's wake-ups per tick before)
    "graph_every_input": {"lockstep_wake": "every_input", "recorder_take_period_s": 0.0},
    # the public executor instead of the wait set
    "graph_executor": {"spin_mode": "executor"},
    # the real-time mode in lockstep too (each hop preempts the work off the chain)
    "graph_realtime": {"lockstep_realtime": True},
}


def graph(cycle_csv: str, domain_id: int, record_dir: str, recorder: bool, overrides: dict, variant: str) -> float:
    """ms per tick of one lockstep graph run (the plant's loop wall time / ticks)."""
    from flywheel_hybrid.params import default_config_files
    from flywheel_hybrid.ros.launcher import run_graph

    nodes = graph_nodes(recorder)
    g = run_graph("hybrid", cycle_csv, False, default_config_files(), overrides, record_dir,
                  domain_id, 900.0, log=lambda *a: None, nodes=nodes)
    if g["outcome"] != "done":
        raise RuntimeError(f"graph run {g['outcome']}: {g['reason']}")
    if recorder:
        rec = g.get("recording") or {}
        if rec.get("missing_total", 1):           # a benchmark of a recorder that loses messages is no figure
            raise RuntimeError(f"graph run: the recording is incomplete: {rec.get('missing')}")
    RESULTS[f"{json.dumps(overrides)}, recorder {recorder}"] = json.dumps(g["plant"]["results"], sort_keys=True)
    ticks = g["plant"]["ticks"]
    for node, h in g["health"].items():      # the nodes' own counts, from the first batch once ready
        if h.get("input_batches") is not None and h.get("input_cpu_s") is not None:
            NODE_FIGURES.setdefault(variant, {}).setdefault(node, []).append(
                (h["input_batches"] / ticks, 1000.0 * h["input_cpu_s"] / ticks))
    return 1000.0 * g["plant"]["wall_s"] / g["plant"]["ticks"]


def deliveries_per_tick(nodes: tuple[str, ...]) -> int:
    """Messages a lockstep tick of the graph of ``nodes`` delivers: each control topic and ``/clock``
    to every subscriber the contract names in that graph (``/diagnostics`` is periodic, not per tick)."""
    from flywheel_hybrid.ros import contract

    return sum(len(contract.expected_subscribers(t, nodes)) for t in contract.CONTROL_TOPICS + (contract.CLOCK,))


def _stats(xs: list[float]) -> str:
    return f"median {statistics.median(xs):6.3f}  min {min(xs):6.3f}  max {max(xs):6.3f}  ({len(xs)} runs)"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--size", type=int, default=MSG_SIZE, help="doubles per chain message")
    ap.add_argument("--json", metavar="OUT.json")
    ap.add_argument("--hop", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--realtime", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.hop is not None:
        return hop(args.hop, args.ticks, args.size, args.realtime)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    from flywheel_hybrid.params import load_params

    base = int(os.environ.get("FLYWHEEL_TEST_DOMAIN_BASE", "160"))
    dt = load_params().control_period_s
    # the bare chains (name -> its real-time mode), then the graph variants (name, overrides, recorder)
    chains = {"chain": False, "chain_realtime": True}
    runs = ([(name, None, True) for name in chains] + [(k, o, True) for k, o in VARIANTS.items()]
            + [("graph_no_recorder", {}, False)])
    res: dict[str, list[float]] = {name: [] for name, _, _ in runs}
    with tempfile.TemporaryDirectory(prefix="bench_chain_") as tmp:
        cyc = os.path.join(tmp, "bench_chain_cycle.csv")
        synthetic_cycle(cyc, args.ticks * dt)
        for r in range(args.repeats):
            for i, (name, overrides, recorder) in enumerate(runs):
                dom = base + (len(runs) * r + i) % 15
                res[name].append(chain(args.ticks, dom, args.size, chains[name]) if name in chains else
                                 graph(cyc, dom, os.path.join(tmp, f"{name}{r}"), recorder, overrides, name))
            print(f"repeat {r + 1}: " + ", ".join(f"{k} {v[-1]:.3f} ms" for k, v in res.items()), flush=True)
    med = {k: statistics.median(v) for k, v in res.items()}
    print(f"lockstep ms per tick, {args.ticks} ticks, {os.cpu_count()} cores:")
    for k, v in res.items():
        print(f"  {k:18s} {_stats(v)}")

    def ratio(a: str, b: str) -> str:
        return (f"{med[a] / med[b]:.2f} (per repeat {', '.join(f'{x / y:.2f}' for x, y in zip(res[a], res[b]))})")
    print(f"  ratio graph / chain = {ratio('graph', 'chain')}; without recorder {ratio('graph_no_recorder', 'chain')}")
    print(f"  ratio graph woken by every input / chain = {ratio('graph_every_input', 'chain')}")
    print(f"  ratio executor / wait set (spin_mode) = {ratio('graph_executor', 'graph')}")
    print(f"  ratio graph in the real-time mode / chain in the real-time mode = "
          f"{ratio('graph_realtime', 'chain_realtime')}; / chain = {ratio('graph_realtime', 'chain')}")
    deliveries = {"chain": HOPS, "graph": deliveries_per_tick(graph_nodes(True)),
                  "graph_no_recorder": deliveries_per_tick(graph_nodes(False))}
    per_delivery = {k: med[k] / n for k, n in deliveries.items()}
    print("  ms per delivery (median ms per tick / deliveries per tick): "
          + ", ".join(f"{k} {per_delivery[k]:.3f} ({n} a tick)" for k, n in deliveries.items()))
    print("  per node, median over the runs: wake-ups a tick / CPU ms a tick (the process, every thread, "
          "from its first input once ready):")
    cpu_total = {}
    for variant, nodes in NODE_FIGURES.items():
        cells = {n: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for n, v in nodes.items()}
        cpu_total[variant] = sum(c for _, c in cells.values())
        print(f"    {variant:18s} " + ", ".join(f"{n} {w:.2f}/{c:.3f}" for n, (w, c) in sorted(cells.items()))
              + f"; CPU total {cpu_total[variant]:.3f} ms a tick")
    equal = len(set(RESULTS.values())) == 1
    print(f"  results documents of the {len(RESULTS)} graph variants equal to the bit: {equal}")
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"ticks": args.ticks, "ms_per_tick": res, "median": med, "results_equal": equal,
                       "node_wakeups_and_cpu_ms_per_tick": NODE_FIGURES, "cpu_ms_per_tick_total": cpu_total,
                       "deliveries_per_tick": deliveries, "ms_per_delivery": per_delivery}, f, indent=2)
    return 0 if equal else 1


if __name__ == "__main__":
    sys.exit(main())

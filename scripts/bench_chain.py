"""Lockstep limit, side by side in one run: the bare 5-hop rclpy chain and the project's lockstep graph.

    python scripts/bench_chain.py [--ticks 2000] [--repeats 3] [--json out/bench_chain.json]

Bare chain: 5 processes; hop i takes one ``Float64MultiArray`` on ``chain_i`` and publishes it
on ``chain_{i+1}``; the last hop answers the first, which then sends the next tick (lockstep).
Each hop waits on an rcl wait set; QoS is the project's control QoS
(``flywheel_hybrid.ros.nodes.common.control_qos``: RELIABLE, TRANSIENT_LOCAL, the contract's
depth).  50 warm-up ticks (discovery) are not timed.
Graph: ``flywheel_hybrid.ros.launcher.run_graph`` (hybrid, lockstep) on a synthetic cycle of
the same number of ticks, with the recorder and without it (``nodes=``), and with the public
``SingleThreadedExecutor`` in every node instead of the wait set (``spin_mode: executor``,
``ros/spinner.py``); ms per tick is the
plant's own loop wall time / ticks.  Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=
LOCALHOST and a domain of the block from FLYWHEEL_TEST_DOMAIN_BASE (default 160).  The runs
alternate (chain, graph, graph without recorder, graph with executor) ``--repeats`` times; median, min and max
are printed (the machine is shared), and the ratios of the medians.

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


def hop(index: int, ticks: int, size: int) -> int:
    """One process of the bare chain (index 0 is the head that times the loop)."""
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


def chain(ticks: int, domain_id: int, size: int) -> float:
    """ms per tick of one bare-chain run."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    use_shipped_profile(env)          # the graph's Fast DDS profile: the two differ only in what runs on it
    cmd = [sys.executable, os.path.abspath(__file__), "--ticks", str(ticks), "--size", str(size), "--hop"]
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


FUEL_G: dict[str, float] = {}      # graph variant -> fuel of its runs (the variants must agree to the bit)


def graph_nodes(recorder: bool) -> tuple[str, ...]:
    """The launcher's nodes, with or without the recorder."""
    from flywheel_hybrid.ros.launcher import NODES

    return NODES if recorder else tuple(n for n in NODES if n != "recorder")


def graph(cycle_csv: str, domain_id: int, record_dir: str, recorder: bool, spin_mode: str = "waitset") -> float:
    """ms per tick of one lockstep graph run (the plant's loop wall time / ticks)."""
    from flywheel_hybrid.params import default_config_files
    from flywheel_hybrid.ros.launcher import run_graph

    nodes = graph_nodes(recorder)
    g = run_graph("hybrid", cycle_csv, False, default_config_files(), {"spin_mode": spin_mode}, record_dir,
                  domain_id, 900.0, log=lambda *a: None, nodes=nodes)
    if g["outcome"] != "done":
        raise RuntimeError(f"graph run {g['outcome']}: {g['reason']}")
    if recorder:
        rec = g.get("recording") or {}
        if rec.get("missing_total", 1):           # a benchmark of a recorder that loses messages is no figure
            raise RuntimeError(f"graph run: the recording is incomplete: {rec.get('missing')}")
    FUEL_G[f"{spin_mode}, recorder {recorder}"] = g["plant"]["results"]["fuel_g"]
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
    args = ap.parse_args(argv)
    if args.hop is not None:
        return hop(args.hop, args.ticks, args.size)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    from flywheel_hybrid.params import load_params

    base = int(os.environ.get("FLYWHEEL_TEST_DOMAIN_BASE", "160"))
    dt = load_params().control_period_s
    res: dict[str, list[float]] = {"chain": [], "graph": [], "graph_no_recorder": [], "graph_executor": []}
    with tempfile.TemporaryDirectory(prefix="bench_chain_") as tmp:
        cyc = os.path.join(tmp, "bench_chain_cycle.csv")
        synthetic_cycle(cyc, args.ticks * dt)
        for r in range(args.repeats):
            dom = [base + (4 * r + i) % 12 for i in range(4)]
            res["chain"].append(chain(args.ticks, dom[0], args.size))
            res["graph"].append(graph(cyc, dom[1], os.path.join(tmp, f"rec{r}"), True))
            res["graph_no_recorder"].append(graph(cyc, dom[2], os.path.join(tmp, f"norec{r}"), False))
            res["graph_executor"].append(graph(cyc, dom[3], os.path.join(tmp, f"exec{r}"), True, "executor"))
            print(f"repeat {r + 1}: " + ", ".join(f"{k} {v[-1]:.3f} ms" for k, v in res.items()), flush=True)
    med = {k: statistics.median(v) for k, v in res.items()}
    print(f"lockstep ms per tick, {args.ticks} ticks, {os.cpu_count()} cores:")
    for k, v in res.items():
        print(f"  {k:18s} {_stats(v)}")
    print(f"  ratio graph / chain = {med['graph'] / med['chain']:.2f} "
          f"(per repeat {', '.join(f'{g / c:.2f}' for g, c in zip(res['graph'], res['chain']))}); "
          f"without recorder {med['graph_no_recorder'] / med['chain']:.2f}")
    print(f"  ratio executor / wait set (spin_mode) = {med['graph_executor'] / med['graph']:.2f} "
          f"(per repeat {', '.join(f'{e / g:.2f}' for e, g in zip(res['graph_executor'], res['graph']))})")
    deliveries = {"chain": HOPS, "graph": deliveries_per_tick(graph_nodes(True)),
                  "graph_no_recorder": deliveries_per_tick(graph_nodes(False))}
    per_delivery = {k: med[k] / n for k, n in deliveries.items()}
    print("  ms per delivery (median ms per tick / deliveries per tick): "
          + ", ".join(f"{k} {per_delivery[k]:.3f} ({n} a tick)" for k, n in deliveries.items()))
    print(f"  fuel [g] per variant (equal to the bit when the spin mode changes nothing): {FUEL_G}")
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"ticks": args.ticks, "ms_per_tick": res, "median": med, "fuel_g": FUEL_G,
                       "deliveries_per_tick": deliveries, "ms_per_delivery": per_delivery}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Real time over the vehicle bus, measured: pedal-to-setpoint latency of the graph with ``--plant bus``.

    python scripts/bench_bus.py --cycle ece15 --repeats 3 --domain-id 225 [--plant bus|sim] [--json OUT]
        [--interface remote,udp_multicast]    # each repeat runs every interface named, side by side

Each repeat is one real-time (100 Hz wall clock) run of the hybrid graph (``run_graph(...,
realtime=True, plant=...)``, domain ``--domain-id + repeat``).  Beside it this process is a
listener on both sides, and every figure is a difference of two timestamps that do not depend
on when the listener itself gets to run:

- ``t_pedals(k)``, ``t_setpoints(k)``, ``t_command(k)``: the DDS source timestamps
  (CLOCK_REALTIME, taken by the publisher when it published) of tick k's ``pedals`` (driver),
  ``setpoints`` (steering_management) and ``actuator_command`` (component_controllers);
- ``t_bus(k)`` (``--plant bus``): the time the last command frame of tick k (``FH_Cmd3``, the
  one that completes the set at the ECU) was put on the bus.  On ``remote`` the loopback hub's
  python-can ``virtual`` bus stamps every frame with CLOCK_REALTIME as it takes it, and this
  listener, a client of the same hub, reads that stamp (it asks the hub for the two command
  frames it times only, ``open_port(..., ids=...)``, so the hub sends it 2 of the 8 frames of a
  tick: the benchmark's own share of the machine it measures stays small).  On
  ``udp_multicast`` the listener is a member of the group, and the stamp is the kernel's
  (``SO_TIMESTAMPNS``, CLOCK_REALTIME) as the datagram was queued to the listener's socket,
  which on loopback happens within the sender's ``sendto``.

Printed per run and over all runs: ``pedal_to_bus_frame_ms`` = t_bus - t_pedals (**the
pedal-to-setpoint latency over the bus**: from the driver's pedal message of tick k to the
frame that carries tick k's command on the bus; the 5 ms target), and its parts
``pedal_to_setpoints_ms`` (t_setpoints - t_pedals), ``setpoints_to_command_ms`` and
``command_to_bus_frame_ms`` (the bridge: DDS in, encode, E2E, hub hop), each as p50/p90/p99/
p99.9/max; ticks the ECU held the previous command (``late_ticks``: no complete set in its
cycle) and ran the safe command (``safe_ticks``); the recorder's own pedal-to-setpoint figure
(arrival times at the recorder); and the load average before and after each run (the machine
is shared: the spread between repeats is reported as the min/max of each run's p99).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import threading

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

import can  # noqa: E402
from can_remote.websocket import WebsocketClosed  # noqa: E402

from flywheel_hybrid.bus.codec import Codec  # noqa: E402
from flywheel_hybrid.bus.realtime import apply_receive_realtime  # noqa: E402
from flywheel_hybrid.bus.transport import open_port, run_channel  # noqa: E402
from flywheel_hybrid.ros.dds_profile import use_shipped_profile  # noqa: E402
from flywheel_hybrid.params import default_config_files, load_params  # noqa: E402
from flywheel_hybrid.ros import contract  # noqa: E402
from flywheel_hybrid.ros.launcher import run_graph, run_timing  # noqa: E402
from soak import cpu_steal_s  # noqa: E402 - scripts/, beside this one

TIMED = (contract.PEDALS, contract.SETPOINTS, contract.ACTUATOR_COMMAND)


def percentiles(values: list[float]) -> dict:
    """p50/p90/p99/p99.9/max and n of ``values`` (nearest rank, as the recorder's figure)."""
    if not values:
        return {"n": 0}
    v = sorted(values)

    def at(q):
        return round(v[int(q * (len(v) - 1))], 3)
    return {"p50": at(0.5), "p90": at(0.9), "p99": at(0.99), "p99.9": at(0.999), "max": round(v[-1], 3),
            "n": len(v)}


class Listener:
    """DDS source timestamps of the timed topics, and (bus) the hub's stamp of each tick's last command frame."""

    def __init__(self, domain: int, channel: str | None, interface: str = "remote"):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from std_msgs.msg import Float64MultiArray

        from flywheel_hybrid.ros.nodes.common import control_qos

        self.rclpy = rclpy
        self.interface = interface
        self.ctx = rclpy.Context()
        use_shipped_profile()            # the graph's Fast DDS profile
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = Node("bench_listener", context=self.ctx)
        self.stamps: dict[str, dict[int, int]] = {t.name: {} for t in TIMED}
        self.bus_ns: dict[int, int] = {}
        self.first_meas = threading.Event()
        for topic in TIMED:
            self.node.create_subscription(Float64MultiArray, topic.name, self._timed(topic.name), control_qos())
        self.node.create_subscription(Float64MultiArray, contract.MEASUREMENT.name,
                                      lambda m: self.first_meas.set(), control_qos())
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        # its receive threads at the control priority, as the recorder's: a reader on the normal
        # scheduler can hold the lock the timed publishers take to hand it a message
        self.realtime = apply_receive_realtime(load_params().realtime_priority,
                                               lambda line: print(f"[bench_bus] {line}", file=sys.stderr))
        self.stop = threading.Event()
        self.threads = [threading.Thread(target=self._spin, daemon=True)]
        if channel is not None:
            self.threads.append(threading.Thread(target=self._bus, args=(channel,), daemon=True))
        for t in self.threads:
            t.start()

    def _timed(self, name):
        book = self.stamps[name]

        def cb(msg, info):
            if msg.data and 0.0 <= msg.data[0] < 1e9:
                book[int(msg.data[0])] = int(info["source_timestamp"])
        return cb

    def _spin(self):
        while not self.stop.is_set():
            self.ex.spin_once(timeout_sec=0.05)

    def _bus(self, channel: str):
        # join the hub only once the bridge has relayed tick 0: the ECU starts with its first peer
        while not self.first_meas.wait(0.1):
            if self.stop.is_set():
                return
        cmd = Codec().command
        first, last = cmd.messages[0].frame_id, cmd.messages[-1].frame_id
        # only the two frames it times: the hub sends this extra client nothing else (it is the
        # benchmark's own load on the machine it measures)
        port = open_port(self.interface, channel, 500000, ids=(first, last))
        tick = None
        try:
            while not self.stop.is_set():
                try:
                    msg = port.recv(0.1)
                except (WebsocketClosed, can.CanOperationError):   # the hub ends with the ECU, after its results
                    break
                if msg is None:
                    continue
                if msg.arbitration_id == first:
                    tick = cmd.tick_of(bytes(msg.data))
                elif msg.arbitration_id == last and tick is not None and msg.data[1] == tick & 0xFF:
                    self.bus_ns.setdefault(tick, int(round(msg.timestamp * 1e9)))
        finally:
            port.close()

    def close(self):
        self.stop.set()
        for t in self.threads:
            t.join(5.0)
        self.ex.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)

    def latencies(self) -> dict:
        """The latency figures [ms] over the ticks seen at both ends of each."""
        ped, sp, cmd = (self.stamps[t.name] for t in TIMED)

        def diff(a, b):
            return [(b[k] - a[k]) * 1e-6 for k in a if k in b]
        out = {"pedal_to_setpoints_ms": percentiles(diff(ped, sp)),
               "setpoints_to_command_ms": percentiles(diff(sp, cmd)),
               "pedal_to_command_ms": percentiles(diff(ped, cmd))}
        if self.bus_ns:
            out["command_to_bus_frame_ms"] = percentiles(diff(cmd, self.bus_ns))
            out["pedal_to_bus_frame_ms"] = percentiles(diff(ped, self.bus_ns))
        return out, {"pedal": diff(ped, self.bus_ns or cmd)}


def one_run(cycle: str, plant: str, domain: int, record_dir: str, interface: str) -> tuple[dict, list[float]]:
    """One real-time run with the listener beside it: its figures and the raw headline latencies."""
    channel = run_channel(interface, domain) if plant == "bus" else None
    load0, steal0 = os.getloadavg(), cpu_steal_s()
    listener = Listener(domain, channel, interface)
    overrides = {"bus_interface": interface, "bus_channel": channel} if plant == "bus" else {}
    try:
        g = run_graph("hybrid", cycle, True, default_config_files(), overrides, record_dir, domain, 900.0,
                      log=lambda *a, **k: None, plant=plant)
    finally:
        listener.close()
    lat, raw = listener.latencies()
    pl = g.get("plant") or {}
    timing = pl.get("timing") or {}
    out = {"plant": plant, "interface": interface if plant == "bus" else None, "domain_id": domain,
           "outcome": g["outcome"], "ticks": pl.get("ticks"),
           "wall_s": pl.get("wall_s"), "loadavg_before": [round(x, 2) for x in load0],
           "loadavg_after": [round(x, 2) for x in os.getloadavg()],
           "cpu_steal_s": round(cpu_steal_s() - steal0, 2), **lat,
           "late_ticks": timing.get("held_command_ticks", (pl.get("applied_commands") or {}).get("late")),
           "safe_ticks": timing.get("safe_command_ticks", (pl.get("applied_commands") or {}).get("safe")),
           "recorder": {k: v for k, v in run_timing(g).items() if "latency" in k},
           # a run that did not follow the trace (a latched safe state) is not a latency figure of the loop
           "trace_miss_s": (pl.get("results") or {}).get("trace_miss_s"),
           "fuel_l_per_100km": (pl.get("results") or {}).get("fuel_l_per_100km")}
    if plant == "bus":
        out["bus"] = {k: (pl.get("bus") or {}).get(k) for k in ("frames_tx", "frames_rx", "dropped_crc",
                                                                "dropped_counter", "dropped_stale",
                                                                "max_frame_age_ms", "losses")}
    return out, raw["pedal"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python scripts/bench_bus.py", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cycle", default="ece15")
    ap.add_argument("--plant", choices=("bus", "sim"), default="bus")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--domain-id", type=int, required=True, help="first ROS domain (one per repeat)")
    ap.add_argument("--record-dir", default=os.path.join("out", "bench_bus"))
    ap.add_argument("--json", help="write the numbers here")
    ap.add_argument("--interface", default=None,
                    help="bus_interface(s) of --plant bus, comma-separated (default: the shipped config's); "
                         "each repeat runs them one after the other, so they share the machine's hour")
    a = ap.parse_args(argv)
    interfaces = (a.interface or load_params().bus_interface).split(",") if a.plant == "bus" else ["-"]
    runs, pooled = [], {i: [] for i in interfaces}
    headline = "pedal_to_bus_frame_ms" if a.plant == "bus" else "pedal_to_command_ms"
    for i in range(a.repeats):
        for j, interface in enumerate(interfaces):
            n = i * len(interfaces) + j
            res, raw = one_run(a.cycle, a.plant, a.domain_id + n, os.path.join(a.record_dir, f"run{n}"), interface)
            runs.append(res)
            pooled[interface] += raw
            print(json.dumps(res), flush=True)

    def summarise(rs, raw):
        p99s = [r[headline].get("p99") for r in rs if r[headline].get("n")]
        return {"pooled": percentiles(raw), "p99_per_run": p99s, "p99_per_run_min": min(p99s, default=None),
                "p99_per_run_max": max(p99s, default=None),
                "late_ticks": [r["late_ticks"] for r in rs], "safe_ticks": [r["safe_ticks"] for r in rs],
                "outcomes": [r["outcome"] for r in rs], "trace_miss_s": [r["trace_miss_s"] for r in rs],
                "cpu_steal_s": [r["cpu_steal_s"] for r in rs]}
    by = {i: summarise([r for r in runs if (r["interface"] or "-") == i], pooled[i]) for i in interfaces}
    summary = {"cycle": a.cycle, "plant": a.plant, "repeats": a.repeats, "headline": headline,
               **(by[interfaces[0]] if len(interfaces) == 1 else {"by_interface": by}), "runs": runs}
    print(json.dumps({k: v for k, v in summary.items() if k != "runs"}, indent=2))
    if a.json:
        os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
        with open(a.json, "w", encoding="utf-8") as f:
            json.dump(summary, f, indent=2)
    return 0 if all(r["outcome"] == "done" for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())

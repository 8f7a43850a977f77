"""What the launch tests share: the short cycle, a probe node, the batch reference, and the
two plant choices (``PLANT``: what differs between them, in one table; ``PlantGraph``: a graph
of either started process by process).

The probe is an in-test rclpy participant in the graph's domain: it reads ``/diagnostics``
(every node's health) and ``measurement``, and injects messages - as a foreign node, or as
impersonators that carry a legitimate publisher's node name (so that their messages pass
the sender check and meet the decode path and the tick window).
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from flywheel_hybrid.model.cycles import load_cycle  # noqa: E402
from flywheel_hybrid.model.sim import run  # noqa: E402
from flywheel_hybrid.params import default_config_files, load_params  # noqa: E402
from flywheel_hybrid.ros import contract  # noqa: E402
from flywheel_hybrid.bus.transport import run_channel  # noqa: E402
from flywheel_hybrid.ros.graph import ECU, NODES, PLANTS, Graph  # noqa: E402
from flywheel_hybrid.ros.nodes.common import (control_qos, diagnostics_qos, node_of_status,  # noqa: E402
                                              status_values)

SHORT = "t_s,v_mps\n0,0\n2,0\n6,4.2\n9,4.2\n13,8\n16,8\n19,0\n22,0\n"
SHORT_TICKS = 2200
# the sim's lockstep respawn cycle: SHORT twice and more, so the run is still going when a victim
# dies at its random tick (a fast host steps SHORT in 2.4 s, and the killer's view of the tick lags)
SHORT_60 = SHORT.rstrip("\n") + "\n26,4.2\n29,4.2\n33,8\n36,8\n39,0\n42,0\n46,4.2\n49,8\n56,0\n60,0\n"
SHORT_60_TICKS = 6000
SHORT_13 = "t_s,v_mps\n0,0\n2,0\n6,4.2\n9,4.2\n13,0\n"     # 1300 ticks
OVERRIDES = {"flywheel_initial_speed_rad_s": 420.0}       # the engine starts within the run
# every graph test has its own ROS domain: DOMAIN + k; FLYWHEEL_TEST_DOMAIN_BASE moves the whole block.
# Taken (keep them apart: a leftover of one test must never reach another): test_graph 1-25 and 37,
# test_ros_install 15, test_recorder_process 26-27, test_live_view 28, test_node_params 29,
# test_bus_bridge / test_bus_ecu 31-33 (the ECU tests use hub ports only), test_launcher_death 35, test_realtime 38-39,
# test_graph 40-41.
# (suites running side by side on one machine must not share domains)
DOMAIN = int(os.environ.get("FLYWHEEL_TEST_DOMAIN_BASE", "60"))
NAN, INF = math.nan, math.inf


def batch(driveline, cycle, plant="sim", **extra):
    """The batch run the graph must equal (over the bus: the batch run of the same quantised interface)."""
    p = load_params(overrides=dict(OVERRIDES, driveline=driveline, cycle=cycle, **extra))
    interface = None
    if plant == "bus":
        from flywheel_hybrid.bus.codec import Codec
        interface = Codec()
    return run(p, load_cycle(cycle), history=False, interface=interface)


@dataclass(frozen=True)
class Plant:
    """One plant choice as the launch tests see it; everything else is the same for both."""

    choice: str                      # ``--plant``: "sim" | "bus"
    processes: tuple[str, ...]       # what it adds to the graph (the bus: the bridge and the ECU)
    # lockstep respawn: plant_simulator holds the tick while the supervisor reports the node dead;
    # the ECU cannot see the supervisor and waits lockstep_timeout_s for the tick's command set
    respawn_overrides: tuple[tuple[str, float], ...] = ()
    # lockstep respawn: the cycle and the ticks a victim is killed between (the bus's is shorter:
    # each bus tick costs two bus hops more, and the restart, not the cycle, is what is tested)
    respawn_cycle: str = ""
    respawn_kill_ticks: tuple[int, int] = (150, 1500)

    @property
    def node(self) -> str:
        """The ROS node holding the plant's two contract topics (its status carries the results)."""
        return self.processes[0]

    @property
    def nodes(self) -> tuple[str, ...]:
        """Every process of a graph with this plant."""
        return tuple(n for n in NODES if n not in PLANTS["sim"]) + self.processes

    def drops(self, doc: dict) -> dict:
        """Frames lost or refused between the graph and the vehicle: all must be 0 on a clean run."""
        bus = doc.get("bus")
        if bus is None:
            return {}
        keys = ("dropped_crc", "dropped_counter", "dropped_stale")
        return dict({k: bus[k] for k in keys}, **{"ecu_" + k: bus["ecu"][k] for k in keys})

    def params(self, domain: int) -> dict:
        """Plant parameters of a graph in ``domain`` (the bus: its own host-local bus)."""
        return {"bus_channel": run_channel(load_params().bus_interface, domain)} if self.choice == "bus" else {}


PLANT = {"sim": Plant("sim", PLANTS["sim"], respawn_cycle=SHORT_60),
         "bus": Plant("bus", PLANTS["bus"], respawn_overrides=(("lockstep_timeout_s", 120.0),),
                      respawn_cycle=SHORT_13, respawn_kill_ticks=(150, 900))}


class PlantGraph:
    """A graph started process by process with ``Graph`` (``run_graph`` does this for whole runs);
    a context manager that ends exactly its PIDs.

    Parameters
    ----------
    tmp_path : pathlib.Path
        ``rec/`` (recording, ``plant_results.json``) and ``logs/`` go here.
    domain : int
        ROS domain id (the bus hub's port follows it).
    nodes : tuple of str, optional
        The processes to start (default: the whole graph of the plant choice).
    overrides : dict
        Parameters below ``extra`` (default ``OVERRIDES``).
    """

    def __init__(self, tmp_path, domain, cycle, plant="sim", driveline="hybrid", lockstep=True, nodes=None,
                 overrides=None, **extra):
        self.plant = PLANT[plant]
        self.rec = tmp_path / "rec"
        self.log_dir = tmp_path / "logs"
        self.results_file = self.rec / "plant_results.json"
        params = dict(OVERRIDES if overrides is None else overrides, driveline=driveline, cycle=cycle,
                      lockstep=lockstep, record_dir=str(self.rec), results_file=str(self.results_file),
                      graph_nodes=",".join(n for n in self.plant.nodes if n != ECU), **self.plant.params(domain))
        params.update(extra)
        self.codes = None
        self.graph = Graph(domain, default_config_files(), params, str(self.log_dir),
                           self.plant.nodes if nodes is None else nodes)
        self.procs = self.graph.procs

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
        return False

    def plant_ended(self) -> bool:
        """The plant node has exited (end of the run)."""
        return self.procs[self.plant.node].poll() is not None

    def stop(self) -> dict:
        """End every process (once); their exit codes."""
        if self.codes is None:
            self.codes = self.graph.stop()
        return self.codes

    def results(self) -> dict:
        """The plant's results document."""
        with open(self.results_file, encoding="utf-8") as f:
            return json.load(f)

    def log(self, name: str) -> str:
        """A process's log so far."""
        return (self.log_dir / f"{name}.log").read_text()


class Probe:
    """An in-test rclpy participant: health and measurement listener, injector."""

    def __init__(self, domain, name="probe", impersonate=()):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = Node(name, context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.health: dict[str, dict] = {}          # node -> state -> values
        self.last: dict[str, dict] = {}            # node -> newest values
        self.tick = -1
        self.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS.name, self._on_diag, diagnostics_qos())
        self.node.create_subscription(Float64MultiArray, "measurement", self._on_meas, control_qos())
        self.pubs = {t.name: self.node.create_publisher(Float64MultiArray, t.name, control_qos())
                     for t in contract.CONTROL_TOPICS}
        # impersonators: a node carrying the name of each topic's legitimate publisher
        self.fake = {}
        for topic in impersonate:
            n = Node(contract.allowed_publishers(topic)[0], context=self.ctx)
            self.ex.add_node(n)
            self.fake[topic.name] = n.create_publisher(Float64MultiArray, topic.name, control_qos())
        self.diag_pub = self.node.create_publisher(DiagnosticArray, contract.DIAGNOSTICS.name, diagnostics_qos())

    def _on_diag(self, msg):
        for st in msg.status:
            node = node_of_status(st)
            if node:
                v = status_values(st)
                self.last[node] = v
                self.health.setdefault(node, {})[v.get("state")] = v

    def _on_meas(self, msg):
        try:                                       # the probe's own injections are on this topic too
            tick, _ = contract.decode(contract.MEASUREMENT, msg.data)
        except contract.ContractError:
            return
        if tick < 10 ** 9:
            self.tick = max(self.tick, tick)

    def state(self, node):
        return (self.last.get(node) or {}).get("state")

    def spin_until(self, cond, timeout_s):
        t0 = time.monotonic()
        while not cond():
            if time.monotonic() - t0 > timeout_s:
                return False
            self.ex.spin_once(timeout_sec=0.01)
        return True

    def send(self, topic, data, fake=False):
        m = Float64MultiArray()
        m.data = [float(x) for x in data]
        (self.fake[topic] if fake else self.pubs[topic]).publish(m)

    def readers(self, topic, fake=False) -> int:
        """Subscriptions matched by the probe's (or its impersonator's) writer of ``topic``."""
        return (self.fake[topic] if fake else self.pubs[topic]).get_subscription_count()

    def forge_status(self, node, state, **values):
        """A DiagnosticStatus that claims to be ``node``'s (sent by the probe's own node)."""
        st = DiagnosticStatus(level=0, name=f"{contract.DIAGNOSTICS_PREFIX}/{node}", message=str(state))
        st.values = [KeyValue(key="state", value=str(state))] + [KeyValue(key=k, value=str(v))
                                                                 for k, v in values.items()]
        self.diag_pub.publish(DiagnosticArray(status=[st]))

    def close(self):
        nodes = list(self.ex.get_nodes())        # before shutdown, which empties the executor's list:
        self.ex.shutdown()                       # the impersonators (and their transient-local history
        for n in set(nodes) | {self.node}:       # of hostile messages) must go with the probe
            try:
                n.destroy_node()
            except Exception:  # noqa: BLE001 - a node already destroyed
                pass
        rclpy.shutdown(context=self.ctx)


def hostile_messages(topic: contract.Topic, tick: int) -> list[list[float]]:
    """Messages every node must refuse: bad ticks (NaN, +-inf, 1e12, negative, fractional) on
    otherwise valid data, wrong lengths, and a non-finite field."""
    good = [float(tick)] + [max(0.0, f.lo) if math.isfinite(f.lo) else 0.0 for f in topic.signal.FIELDS]
    if topic is contract.ACTUATOR_COMMAND or topic is contract.SETPOINTS:
        good[1 + [f.name for f in topic.signal.FIELDS].index("cvt_ratio")] = 1.0
    out = [[t] + good[1:] for t in (NAN, INF, -INF, 1e12, -1.0, tick + 0.5)]
    out += [good[:-1], good + [0.0], [float(tick)], good[:1] + [NAN] * (topic.size - 1)]
    return out

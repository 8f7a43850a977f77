"""What every node of the graph shares: parameters, hostile-input-proof contract I/O,
readiness and health on ``/diagnostics`` (spinning and teardown: ``lifetime``).

Nodes stay thin: a node declares the parameters of the components it runs
(``parameters.NODE_COMPONENTS``) with descriptors (unit, range, source; read-only), builds the
ROS-free core object from them, wires the contract topics, converts arrays <-> signals, and
steps the core.

Input defence, in this order, for every control message (``contract_sub``):

1. the sender: only the contract's publisher of the topic (``contract.allowed_publishers``)
   in this node's namespace is read; anything else is refused unread (a flood from another
   participant costs one take and a dictionary look-up per message);
2. the bytes: ``contract.decode`` returns a valid tick and signal or a refusal;
3. the tick: the node's handler refuses a tick other than the ones it is stepping
   (``flywheel_hybrid.ros.ticks``), so no message can be kept as "newest" by its tick alone.

Every refusal is counted per topic with its reason, logged at most once a second and
reported on ``/diagnostics``.

Readiness: a node is ready once every one of its control subscriptions has matched its
publisher and every one of its control publishers has matched all the subscribers the
contract names in this graph (``graph_nodes``), recorder included; it then reports state
``ready``.  The plant starts tick 0 only when its own edges are matched and every node of
the graph has reported ``ready`` - no fixed sleeps, and every wait is logged.
"""
from __future__ import annotations

import os
import threading
import time
from collections import Counter

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from flywheel_hybrid.bus import realtime
from flywheel_hybrid.params import Params
from flywheel_hybrid.ros import contract
from flywheel_hybrid.ros.cdr import CdrError, Float64MultiArrayEncoder, decode_float64_multiarray_cdr, encode_clock_cdr
from flywheel_hybrid.ros.nodes import parameters as node_parameters
# health and the sender check live in their modules; these names stay importable from here
from flywheel_hybrid.ros.nodes.health import (HEALTH_PERIOD_S, LEVEL, _text, diagnostics_qos,  # noqa: F401
                                              node_of_status, outcome_line, status_values, write_results)
from flywheel_hybrid.ros.nodes.senders import SENDER_RESOLVE_S, HeldPerWriter, Senders
# the process lifetime lives in ``lifetime``; these names stay importable from here
from flywheel_hybrid.ros.nodes.lifetime import Stop, run_node  # noqa: F401


def control_qos() -> QoSProfile:
    """QoS of every control topic: RELIABLE, TRANSIENT_LOCAL, KEEP_LAST(contract.QOS_DEPTH)."""
    return QoSProfile(depth=contract.QOS_DEPTH, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def decode_raw(topic: contract.Topic, raw: bytes):
    """(tick, signal) from the serialized bytes of a contract message, or ContractError -
    whatever the bytes are (the one decode path of a node's input, the recorder's CDR walk:
    ``flywheel_hybrid.ros.cdr``; no message object is built)."""
    try:
        data = decode_float64_multiarray_cdr(raw)
    except CdrError as e:
        raise contract.ContractError(f"{topic.name}: undecodable message ({e})") from None
    return contract.decode(topic, data)


def graph_nodes_of(p: Params) -> tuple[str, ...]:
    """The node names of this run's graph (parameter ``graph_nodes``, comma separated)."""
    return tuple(n.strip() for n in p.graph_nodes.split(",") if n.strip())


class GraphNode(Node):
    """Base of the graph's nodes: parameters, contract publishers/subscribers, refusals, health."""

    def __init__(self, name: str):
        super().__init__(name)
        self.stop_requested = False
        self.refused = Counter()
        self.last_reason: dict[str, str] = {}
        self._last_warn = 0.0
        components = node_parameters.components_of(name)
        self._declared = node_parameters.declare(self, components, {})
        self.p = node_parameters.full_params(self._declared).view(components, f"node '{name}'")
        self.dt = self.p.control_period_s
        self.graph_nodes = graph_nodes_of(self.p)
        self.state = "starting"
        self.ready = False
        self.last_input_s = None
        self._health_extra: dict = {}
        # the bridge reports from its bus thread too: a periodic status must not put back the state
        # another thread has just changed (it would report "running" while the ECU is lost)
        self._status_lock = threading.Lock()
        self._diag_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS.name, diagnostics_qos())
        self._pubs: list[tuple[contract.Topic, object]] = []
        self._subs: list[tuple[contract.Topic, object]] = []
        self._held: list[HeldPerWriter] = []
        self.senders = Senders(self)
        self.gone: set[str] = set()          # nodes the supervisor reports exited for good (not waited for)
        self.dead: set[str] = set()          # control nodes the supervisor reports dead
        self.respawn = False
        self.peers: dict[str, str] = {}      # other nodes -> their last state on /diagnostics
        # judged at once, not held for the sender's name as control input is: statuses repeat, and a
        # flood from a writer the graph never names must not delay the supervisor's death report
        self.diag_sub = self.create_subscription(DiagnosticArray, contract.DIAGNOSTICS.name, self._on_diagnostics,
                                                 diagnostics_qos())

    # -------------------------------------------------------------- parameters
    def full_params(self) -> Params:
        """The whole parameter set (the rest of the model declared now): what a control node needs
        to step the batch loop when it joins a lockstep run late."""
        return node_parameters.full_params(node_parameters.declare(self, node_parameters.MODEL, self._declared))

    # -------------------------------------------------------------- contract I/O
    def contract_pub(self, topic: contract.Topic):
        """Publisher of a contract topic; returns ``publish(tick, signal)``."""
        pub = self.create_publisher(Float64MultiArray, topic.name, control_qos())
        # the CDR bytes of the Float64MultiArray (layout: one dimension named after the signal),
        # written directly and published as they are (``ros.cdr``: no message object per tick)
        encoder = Float64MultiArrayEncoder([(topic.signal.__name__, topic.size, topic.size)])

        def publish(tick: int, sig) -> None:
            pub.publish(encoder.encode(contract.encode(tick, sig)))

        publish.pub = pub
        self._pubs.append((topic, pub))
        return publish

    def measurement_pub(self):
        """The plant side's publishers (``plant_simulator``, ``vehicle_bus_bridge``): returns
        ``publish(tick, measurement)``, which puts the measurement on the wire, then the tick's
        ``/clock`` (its CDR bytes, ``ros.cdr.encode_clock_cdr``).  The measurement goes first: in
        lockstep the chain of the tick starts with it, and only the recorder reads ``/clock``.
        ``/clock`` keeps its history like the control topics (reliable, transient local), so the
        recorder has tick 0 however late it matched; a standard sim-time subscriber (best effort,
        volatile) is compatible with it."""
        measurement = self.contract_pub(contract.MEASUREMENT)
        clock = self.create_publisher(Clock, contract.CLOCK.name, control_qos())
        dt = self.dt

        def publish(tick: int, m) -> None:
            measurement(tick, m)
            clock.publish(encode_clock_cdr(tick * dt))

        return publish

    def contract_sub(self, topic: contract.Topic, handler, check=None):
        """Subscribe to a contract topic; ``handler(tick, signal)`` gets only valid input.

        ``check(signal)`` may add node-specific refusals by returning a reason string, and so
        may ``handler`` (a tick it is not stepping).  A refused message never reaches the core.
        """
        names = contract.allowed_publishers(topic)

        def take(raw: bytes) -> None:
            try:
                tick, sig = decode_raw(topic, raw)
                reason = check(sig) if check else None
            except contract.ContractError as e:
                self.refuse(topic.name, str(e))
                return
            if not reason:
                reason = handler(tick, sig)
            if reason:
                self.refuse(topic.name, f"{topic.name}: {reason}")

        def sort_out(raw: bytes, info: dict, name: str | None) -> None:
            if name in names:
                take(raw)
            else:
                who = "an unknown writer" if name is None else f"'{name}'"
                self.refuse(topic.name, f"{topic.name}: sender {who} is not {'/'.join(names)} in "
                                        f"namespace '{self.get_namespace()}'")

        sub = self.held_sub(topic.name, sort_out)
        self._subs.append((topic, sub))
        return sub

    def held_sub(self, topic_name: str, deliver, on_arrival=None):
        """A raw control-QoS subscription whose messages reach ``deliver(raw, info, writer's node
        name | None)``, each writer's in arrival order, each once the graph names its writer
        (``senders.HeldPerWriter``; the spin loop flushes, ``flush_held(final=True)`` ends the wait).
        ``on_arrival(raw, info)``, if given, sees every message at once, before it is held."""
        hold = HeldPerWriter(self.senders, deliver, discovering=lambda: not self.ready, wait_s=SENDER_RESOLVE_S)

        def cb(raw: bytes, info: dict) -> None:
            self.last_input_s = time.monotonic()
            if on_arrival is not None:
                on_arrival(raw, info)
            hold(raw, info)

        hold.sub = self.create_subscription(Float64MultiArray, topic_name, cb, control_qos(), raw=True)
        self._held.append(hold)
        return hold.sub

    #: the spin loop begins a batch of input at most this often [s] (0: as soon as input is in)
    take_period_s = 0.0

    def wait_on(self, subscriptions: list) -> list | None:
        """The subscriptions whose arrivals wake the spin loop (None: every one); when it wakes it
        takes from those and from every subscription it does not wait on (``ros.spinner``)."""
        return None

    def flush_held(self, final: bool = False) -> None:
        """Hand on the messages held for their writer's name (all of them when ``final``)."""
        for hold in self._held:
            hold.flush(final)

    def check_ratio(self, sig) -> str | None:
        """Refusal reason when a signal's ``cvt_ratio`` lies outside the CVT's ratio range."""
        p = self.p
        if not p.cvt_ratio_min <= sig.cvt_ratio <= p.cvt_ratio_max:
            return f"cvt_ratio {sig.cvt_ratio} outside [{p.cvt_ratio_min}, {p.cvt_ratio_max}]"
        return None

    def refuse(self, topic: str, reason: str) -> None:
        """Count and report a refused input."""
        self.refused[topic] += 1
        self.last_reason[topic] = reason
        now = time.monotonic()
        if now - self._last_warn > 1.0:
            self._last_warn = now
            self.get_logger().warning(f"refused input: {reason} (refused so far: {dict(self.refused)})")
            self.status()

    def _on_diagnostics(self, msg, info) -> None:
        """Health of the others: a status is taken only from the node it names (never raises)."""
        sender = self.senders.name_of(self.diag_sub, info)
        for st in msg.status:
            node = node_of_status(st)
            if node is None or node != sender or node == self.get_name():
                continue
            values = status_values(st)
            if node == contract.SUPERVISOR:
                dead, gone = values.get("dead"), values.get("gone")
                if isinstance(dead, list):
                    self.on_dead({d for d in dead if isinstance(d, str) and d in self.graph_nodes})
                if isinstance(gone, list):
                    self.gone = {g for g in gone if isinstance(g, str) and g in self.graph_nodes}
                self.respawn = values.get("respawn") is True
            elif node in self.graph_nodes and isinstance(values.get("state"), str):
                self.on_peer(node, values)

    def on_dead(self, dead: set[str]) -> None:
        """Hook: the supervisor's set of dead control nodes changed (the plant goes safe)."""
        self.dead = dead

    def on_peer(self, node: str, values: dict) -> None:
        """Another node of the graph reported its health (its state is kept in ``peers``)."""
        self.peers[node] = values["state"]

    def wait_for_graph(self, spinner) -> bool:
        """The plant's start (simulator or bus bridge): wait until this node's edges are matched
        and every other node of the graph has reported ready; logged every 2 s. False when the
        graph is not ready within ``graph_start_timeout_s``, when the supervisor reports a control
        node dead and no respawn is coming (at once: a node that crashed at start-up ends the run
        with that reason, not with a timeout), or when the node is stopped; ``self.start_failure``
        then says why."""
        others = [n for n in self.graph_nodes if n != self.get_name()]
        t0 = time.monotonic()
        logged = -1e9
        self.start_failure = "stopped before the graph was ready"
        while not self.stop_requested:
            spinner.once(0.02)
            self.health_tick()
            waiting = [n for n in others if self.peers.get(n) not in ("ready", "running") and n not in self.gone]
            if self.ready and not waiting:
                self.get_logger().info(f"graph ready after {time.monotonic() - t0:.2f} s: starting tick 0")
                return True
            if self.dead and not self.respawn:
                self.start_failure = f"node(s) {sorted(self.dead)} died before the graph was ready (no --respawn)"
                self.get_logger().error(self.start_failure)
                return False
            if time.monotonic() - logged > 2.0:
                logged = time.monotonic()
                self.get_logger().info(f"waiting for the graph: nodes not ready {waiting}; "
                                       f"own edges missing {self.missing_edges()}")
            if time.monotonic() - t0 > self.p.graph_start_timeout_s:
                graph_wait = {"nodes_not_ready": waiting, "edges_missing": self.missing_edges()}
                self.start_failure = f"graph not ready after {self.p.graph_start_timeout_s} s: {graph_wait}"
                return False
        return False

    # -------------------------------------------------------------- readiness
    def missing_edges(self) -> list[str]:
        """The edges of this node that are not matched yet (empty once the node is ready)."""
        missing = []
        ns = self.get_namespace()
        for sub in self.subscriptions:
            topic = contract.BY_NAME.get(sub.topic_name.rsplit("/", 1)[-1])
            if topic is None or topic not in contract.CONTROL_TOPICS:
                continue
            names = contract.allowed_publishers(topic)
            if all(n in self.gone for n in names):
                continue
            present = [i for i in self.get_publishers_info_by_topic(sub.topic_name)
                       if i.node_name in names and i.node_namespace == ns]
            if not present or sub.get_publisher_count() < 1:
                missing.append(f"{topic.name} <- {'/'.join(names)}")
        for topic, pub in self._pubs:
            want = [n for n in contract.expected_subscribers(topic, self.graph_nodes) if n not in self.gone]
            have = {i.node_name for i in self.get_subscriptions_info_by_topic(pub.topic_name)
                    if i.node_namespace == ns}
            lacking = [n for n in want if n not in have]
            if lacking or pub.get_subscription_count() < len(want):
                missing.append(f"{topic.name} -> {', '.join(lacking) or 'match pending'}")
        return missing

    def check_ready(self) -> bool:
        """Report ``ready`` once every edge is matched (checked by the spin loop until then)."""
        if self.ready:
            return True
        missing = self.missing_edges()
        if not missing:
            self.ready = True
            self.get_logger().info("ready: every edge of this node is matched")
            self.status("ready")
        elif self.state != "waiting" or time.monotonic() - self._waiting_logged > 2.0:
            self._waiting_logged = time.monotonic()
            self.get_logger().info(f"waiting for the graph: {'; '.join(missing)}")
            self.status("waiting", missing=missing)
        return self.ready

    _waiting_logged = 0.0

    # -------------------------------------------------------------- health
    def status(self, state: str | None = None, flush: bool = False, **extra) -> None:
        """Publish this node's health on ``/diagnostics`` (``flush`` waits up to 1 s for delivery);
        ``state`` None repeats the current one.  Safe to call from several threads."""
        with self._status_lock:
            self._status(self.state if state is None else state, extra)
        if flush:
            self._diag_pub.wait_for_all_acked(Duration(seconds=1.0))

    def _status(self, state: str, extra: dict) -> None:
        self.state = state
        self._health_extra.update(extra)
        st = DiagnosticStatus(level=LEVEL.get(state, DiagnosticStatus.WARN),
                              name=f"{contract.DIAGNOSTICS_PREFIX}/{self.get_name()}",
                              hardware_id=contract.DIAGNOSTICS_PREFIX, message=state)
        values = {"state": state, "node": self.get_name(), "namespace": self.get_namespace(), "pid": os.getpid(),
                  "refused": dict(self.refused), "refused_total": sum(self.refused.values()),
                  "last_reason": self.last_reason,
                  "input_age_ms": None if self.last_input_s is None
                  else round(1000.0 * (time.monotonic() - self.last_input_s), 1)}
        spinner = getattr(self, "spinner", None)
        if spinner is not None:
            values.update(spinner.health())
        values.update(self._health_extra)
        st.values = [KeyValue(key=k, value=_text(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(arr)
        self._last_health = time.monotonic()

    _last_health = 0.0

    def health_tick(self) -> None:
        """Called by the spin loop: held messages, readiness until ready, then periodic health."""
        self.flush_held()
        if not self.ready:
            self.check_ready()
        elif time.monotonic() - self._last_health > HEALTH_PERIOD_S:
            self.status()

    # -------------------------------------------------------------- real time
    REALTIME_CRITICAL = True       # the recorder is off the critical path and says False

    def apply_realtime(self) -> dict:
        """Real-time mode (``bus.realtime.apply_realtime``, shared with the bus-side vehicle) unless
        lockstep without ``lockstep_realtime``; a node off the critical path gets SCHED_FIFO for
        its middleware receive threads only (``bus.realtime.apply_receive_realtime``: the control
        nodes' publishers share a lock with them), and in lockstep its own thread the lowest
        SCHED_FIFO priority too (``bus.realtime.apply_background_realtime``: the chain does not wait
        for it).  Returns what was applied (also reported in the node's health)."""
        if self.p.lockstep and not self.p.lockstep_realtime:
            return realtime.nothing_applied()
        if not self.REALTIME_CRITICAL:
            done = realtime.apply_receive_realtime(self.p.realtime_priority, self.get_logger().warning)
            if self.p.lockstep and self.p.realtime_priority > 0:
                done["sched_fifo"] = realtime.apply_background_realtime(self.get_logger().warning)
                done["sched_fifo_priority"] = realtime.BACKGROUND_PRIORITY
        else:
            done = realtime.apply_realtime(self.p.realtime_priority, self.p.realtime_lock_memory,
                                           self.get_logger().warning)
        self._health_extra["realtime"] = done
        return done

    # -------------------------------------------------------------- lifetime
    def on_shutdown(self) -> None:
        """Hook: a node's last words (recorder closes its file here)."""

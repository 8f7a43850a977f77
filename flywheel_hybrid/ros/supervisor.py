"""The launcher's ROS node ``graph_supervisor``: deaths and returns out on ``/diagnostics``, the
nodes' health in.

A status counts only from the node it names (the writer's node name, as the ROS graph says).
Discovery can deliver a node's statuses before the graph knows the name of their writer: a
late-matched writer's transient-local history arrives at once, and in CI the supervisor got a
whole fast lockstep plant's statuses (2.4 s of ticks) that way, dropped each as unnamed, and the
run's document had no health of the plant at all.  Such statuses are held per writer until the
graph names it (:class:`~flywheel_hybrid.ros.nodes.senders.HeldPerWriter`): a flood from an
unnamed writer delays no other node's statuses.  What is never named is counted
(``unnamed``), never taken.

rclpy is imported when a supervisor is made, not with this module: the launcher's CLI parses
its arguments without ROS.
"""
from __future__ import annotations

import json

from flywheel_hybrid.ros import contract


class Supervisor:
    """The launcher's ROS node: process deaths and returns on ``/diagnostics``, nodes' health in."""

    def __init__(self, domain_id: int, namespace: str = ""):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions

        from flywheel_hybrid.ros.dds_profile import use_shipped_profile
        from flywheel_hybrid.ros.nodes.health import diagnostics_qos
        from flywheel_hybrid.ros.nodes.senders import HeldPerWriter, Senders

        use_shipped_profile()          # the nodes' Fast DDS profile here too (config/fastdds.xml)
        self.ctx = rclpy.Context()
        # Ctrl-C is the launcher's own (it ends the graph), not rclpy's
        rclpy.init(context=self.ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node(contract.SUPERVISOR, namespace=namespace or None, context=self.ctx)
        self.pub = self.node.create_publisher(DiagnosticArray, contract.DIAGNOSTICS.name, diagnostics_qos())
        self.health: dict[str, dict] = {}     # node -> its last validated values
        self.seen: dict[str, dict] = {}       # node -> state -> values (every state it reported)
        self.hold = HeldPerWriter(Senders(self.node), self._take)
        self.sub = self.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS.name, self.hold,
                                                 diagnostics_qos())
        self.hold.sub = self.sub
        self.wakeup = self.node.create_guard_condition(lambda: None)   # ends a wait: a process exited
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)

    def _take(self, msg, info, sender: str | None) -> None:
        from flywheel_hybrid.ros.nodes.health import node_of_status, status_values

        for st in msg.status:
            node = node_of_status(st)
            if node is None or node != sender or node == contract.SUPERVISOR:
                continue
            values = status_values(st)
            state = values.get("state")
            if isinstance(state, str):
                self.health[node] = values
                self.seen.setdefault(node, {})[state] = values

    def report(self, dead: list[str], gone: list[str], respawn: bool, respawns: dict, degraded: list[str]) -> None:
        """Publish the graph's state: dead control nodes (the plant goes safe), respawn policy."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        level = DiagnosticStatus.ERROR if dead else (DiagnosticStatus.WARN if degraded else DiagnosticStatus.OK)
        st = DiagnosticStatus(level=level, name=f"{contract.DIAGNOSTICS_PREFIX}/{contract.SUPERVISOR}",
                              hardware_id=contract.DIAGNOSTICS_PREFIX,
                              message=f"dead: {dead}" if dead else ("degraded" if degraded else "all alive"))
        values = {"state": "running", "dead": dead, "gone": gone, "respawn": respawn, "respawns": respawns,
                  "degraded": degraded}
        st.values = [KeyValue(key=k, value=json.dumps(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.node.get_clock().now().to_msg()
        self.pub.publish(arr)

    def back(self, name: str, pid: int) -> bool:
        """Has the restarted ``name`` (process ``pid``) reported ready (or running since)?"""
        return any((self.seen.get(name) or {}).get(state, {}).get("pid") == pid for state in ("ready", "running"))

    def spin(self, timeout_s: float) -> None:
        self.ex.spin_once(timeout_sec=timeout_s)
        self.hold.flush()

    def unnamed(self) -> int:
        """Diagnostics messages whose writer the graph never named (held now, or dropped from a full hold)."""
        self.hold.flush(final=True)
        return self.hold.held_count() + self.hold.dropped

    def close(self) -> None:
        import rclpy

        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)

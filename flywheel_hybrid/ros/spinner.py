"""How a graph node waits for its input and runs its callbacks.

The graph is event driven: a node answers the inputs of a tick as soon as they are in.
:class:`Spinner` waits on an rcl wait set holding the node's subscriptions and takes every
message that is ready, the pattern ``rclpy.wait_for_message`` itself uses (rclpy exposes
the wait set only through its implementation module; ``SingleThreadedExecutor`` is the
fallback where a build lacks it, or with the parameter ``spin_mode: executor``;
``scripts/bench_chain.py`` measures both side by side).  The wait returns at its timeout, so a node sees SIGINT
promptly, and the plant can interleave its clock with input.

Order: in each batch the ``measurement`` subscription is taken first, so a node has opened
a tick before it sees the other inputs of that tick.  Each callback gets the message info
when it asks for it (two parameters), as with an rclpy executor.

Spin health: the longest wait between two batches of input and the longest callback, with
their times since the first input; a stall of either beyond ``STALL_WARN_S`` is logged when
it happens (at most one line a second) and both go into the node's health.
"""
from __future__ import annotations

import time

from rclpy.node import Node
from rclpy.subscription import Subscription

try:   # the wait-set interface rclpy itself uses in wait_for_message
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    _HAVE_WAITSET = hasattr(_rclpy, "WaitSet")
except ImportError:  # pragma: no cover - depends on the rclpy build
    _rclpy = None
    _HAVE_WAITSET = False

#: the figures :meth:`Spinner.health` reports on the wait-set path (the launcher keeps them in the
#: run's JSON, so a node that stalled in a real-time run shows there)
SPIN_HEALTH_KEYS = ("max_input_gap_ms", "max_input_gap_at_s", "max_callback_ms", "max_callback_at_s")
STALL_WARN_S = 0.05        # a wait for input or a callback longer than this is logged as a stall
MEASUREMENT_FIRST = "measurement"


class Spinner:
    """Runs a node's subscription callbacks, fast (wait set) or via the executor."""

    def __init__(self, node: Node):
        self.node = node
        subs = list(node.subscriptions)
        subs.sort(key=lambda s: 0 if s.topic_name.rsplit("/", 1)[-1] == MEASUREMENT_FIRST else 1)
        self.subs = subs
        self.with_info = [s._callback_type is Subscription.CallbackType.WithMessageInfo for s in subs]
        self.executor = None
        self.max_gap_s = self.max_cb_s = 0.0
        self.max_gap_at_s = self.max_cb_at_s = None
        self._t_first = self._t_last_input = None
        self._last_stall_log = -1e9
        if _HAVE_WAITSET and node.p.spin_mode == "waitset":
            self.ws = _rclpy.WaitSet(len(self.subs), 0, 0, 0, 0, 0, node.context.handle)
        else:       # spin_mode executor, or an rclpy build without the wait-set interface
            from rclpy.executors import SingleThreadedExecutor
            self.executor = SingleThreadedExecutor(context=node.context)
            self.executor.add_node(node)

    def close(self) -> None:
        """Shut the executor down (before the node is destroyed)."""
        if self.executor is not None:
            self.executor.shutdown()

    def once(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for input and run the callbacks of what arrived."""
        if self.executor is not None:
            self.executor.spin_once(timeout_sec=timeout_s)
            return
        ws = self.ws
        ws.clear_entities()
        for s in self.subs:
            ws.add_subscription(s.handle)
        ws.wait(int(max(0.0, timeout_s) * 1e9))
        ready = ws.get_ready_entities("subscription")
        if not ready:
            return
        now = time.monotonic()
        if self._t_last_input is None:
            self._t_first = now
        else:
            gap = now - self._t_last_input
            if gap > self.max_gap_s:
                self.max_gap_s, self.max_gap_at_s = gap, now - self._t_first
            self._stall("no input", gap, now)
        for s, with_info in zip(self.subs, self.with_info):
            if s.handle.pointer in ready:
                while True:
                    r = s.handle.take_message(s.msg_type, s.raw)
                    if r is None:
                        break
                    t0 = time.monotonic()
                    if with_info:
                        s.callback(r[0], r[1])
                    else:
                        s.callback(r[0])
                    d = time.monotonic() - t0
                    if d > self.max_cb_s:
                        self.max_cb_s, self.max_cb_at_s = d, t0 - self._t_first
                    self._stall(f"callback on {s.topic_name}", d, t0)
        self._t_last_input = time.monotonic()

    def _stall(self, what: str, seconds: float, now: float) -> None:
        """Log a wait or callback longer than STALL_WARN_S (at most one line a second)."""
        if seconds > STALL_WARN_S and now - self._last_stall_log > 1.0:
            self._last_stall_log = now
            self.node.get_logger().warning(f"spin stall: {what} for {1000 * seconds:.0f} ms, "
                                           f"{now - self._t_first:.2f} s after the first input")

    def health(self) -> dict:
        """Spin-health figures for the node's health (the figures on the wait-set path only)."""
        if self.executor is not None:
            return {"spin_mode": "executor"}
        figures = (round(1000 * self.max_gap_s, 2), self.max_gap_at_s, round(1000 * self.max_cb_s, 2),
                   self.max_cb_at_s)
        return {"spin_mode": "waitset", **dict(zip(SPIN_HEALTH_KEYS, figures))}

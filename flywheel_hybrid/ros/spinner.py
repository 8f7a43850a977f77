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

Wake-ups: the node says which subscriptions wake it (``node.wait_on(subscriptions)``, None:
all of them); a batch takes from those that are ready and from every one it does not wait on,
so a message on one of those waits for the next batch, in order, and is not lost.  A node with
``take_period_s`` > 0 (the recorder) begins a batch at most that often.  Each wake-up costs a
context switch in the node's process, and in lockstep the nodes' wake-ups are on the chain of
the tick: ``lockstep_wake: upstream`` (``tick_node.TickNode.wait_on``) takes a control node's
tick in one batch instead of two (``scripts/bench_chain.py`` measures both).

Spin health: the longest wait between two batches of input and the longest callback, with
their times since the first input; a stall of either beyond ``STALL_WARN_S`` is logged when
it happens (at most one line a second) and both go into the node's health, with the number
of batches (``input_batches``) and the CPU time of the whole process, every thread, over them
(``input_cpu_s``), both from the first batch once the node is ready (start-up left out).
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
SPIN_HEALTH_KEYS = ("max_input_gap_ms", "max_input_gap_at_s", "max_callback_ms", "max_callback_at_s", "input_batches",
                    "input_cpu_s")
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
        # the shortest time between two batches [s]: 0 = each batch as soon as input is in
        self.pace_s = node.take_period_s
        self.batches = 0            # wake-ups that took input, from the first once ready (per tick: / ticks)
        # counted from the first batch once the node is ready (its edges matched: start-up left out)
        self._cpu_first: float | None = None       # process CPU time then [s]
        self._cpu_last = 0.0                        # ... and at the latest batch [s]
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
        if self.pace_s > 0.0 and self._t_last_input is not None:
            rest = self._t_last_input + self.pace_s - time.monotonic()
            if rest > 0.0:              # a paced node takes at most once per pace_s (the recorder)
                time.sleep(min(rest, max(0.0, timeout_s)))
                timeout_s = max(0.0, timeout_s - rest)
        wait_on = self.node.wait_on(self.subs)
        ws.clear_entities()
        for s in self.subs if wait_on is None else wait_on:
            ws.add_subscription(s.handle)
        ws.wait(int(max(0.0, timeout_s) * 1e9))
        ready = ws.get_ready_entities("subscription")
        if not ready:
            return
        if wait_on is not None:         # woken by one it waits on: take from those it does not wait on too
            ready = set(ready).union(s.handle.pointer for s in self.subs if s not in wait_on)
        if self._cpu_first is None and self.node.ready:
            self._cpu_first = time.process_time()
        if self._cpu_first is not None:
            self.batches += 1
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
                    if d > STALL_WARN_S:        # (the topic's name is a call into rclpy: only for a stall)
                        self._stall(f"callback on {s.topic_name}", d, t0)
        self._t_last_input = time.monotonic()
        self._cpu_last = time.process_time()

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
                   self.max_cb_at_s, self.batches,
                   None if self._cpu_first is None else round(max(0.0, self._cpu_last - self._cpu_first), 3))
        return {"spin_mode": "waitset", **dict(zip(SPIN_HEALTH_KEYS, figures))}

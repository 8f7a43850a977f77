"""The base of the four control nodes: answer tick k once the node's inputs for tick k are in.

A control node subscribes to ``measurement`` (input 0, it opens a tick) and at most one
upstream output of the same tick, joins them by tick (``flywheel_hybrid.ros.ticks``), steps
its ROS-free core once and publishes its output for that tick.  An input for a tick the
node is not stepping is refused with the reason.

Joining late in lockstep (a node restarted by ``flywheel-hybrid launch --respawn``): the
lockstep run is deterministic - it is the batch run to the bit - so a node whose first
measurement has tick j > 0 restores its core's state by stepping the batch loop
(``flywheel_hybrid.model.sim.Loop``) j ticks from the same parameters (the node declares
the rest of the model's parameters for it then, ``GraphNode.full_params``), and then answers
tick j and every tick after it exactly as the node it replaces would have.  In real time
the core starts fresh at the tick it joins (its state cannot be known).
"""
from __future__ import annotations

from flywheel_hybrid.model.cycles import load_cycle
from flywheel_hybrid.model.sim import Loop
from flywheel_hybrid.ros import contract
from flywheel_hybrid.ros.nodes.common import GraphNode
from flywheel_hybrid.ros.ticks import TickJoin


class TickNode(GraphNode):
    """A node that answers each tick of ``measurement`` (+ ``upstream``) on ``output``.

    Subclasses set ``core`` and implement :meth:`step`; ``LOOP_COMPONENT`` names the
    attribute of :class:`~flywheel_hybrid.model.sim.Loop` that is the same core object.
    """

    LOOP_COMPONENT = ""

    def __init__(self, name: str, output: contract.Topic, upstream: contract.Topic | None = None,
                 upstream_check=None):
        super().__init__(name)
        inputs = (contract.MEASUREMENT,) + ((upstream,) if upstream is not None else ())
        ahead = 1 if self.p.lockstep else contract.QOS_DEPTH
        self.join = TickJoin(len(inputs), ahead=ahead, lead=contract.QOS_DEPTH, capacity=contract.QOS_DEPTH)
        self.out = self.contract_pub(output)
        self.tick = -1
        self.joined_at_tick = None
        self.measurement_sub = self.contract_sub(contract.MEASUREMENT, lambda k, s: self.on_input(0, k, s))
        self.wake_on_upstream = upstream is not None and self.p.lockstep and self.p.lockstep_wake == "upstream"
        if upstream is not None:
            self.contract_sub(upstream, lambda k, s: self.on_input(1, k, s), upstream_check)

    def wait_on(self, subscriptions: list) -> list | None:
        """Lockstep (``lockstep_wake: upstream``): once the graph is ready, the node wakes on its
        upstream input (and its other subscriptions), not on the measurement: the plant published
        tick k's measurement before any node answered tick k, so it is in when the upstream output
        of tick k is, and the spin loop takes both in one batch, measurement first - one wake-up
        per tick instead of two.  While the node holds an upstream input whose measurement has
        not arrived it waits on the measurement too."""
        if not (self.wake_on_upstream and self.ready):
            return None
        measured, upstream = self.join.slots
        if any(t not in measured for t in upstream):
            return None
        return [s for s in subscriptions if s is not self.measurement_sub]

    def on_input(self, i: int, tick: int, sig) -> str | None:
        """Offer one input; returns a refusal reason, or None."""
        if i == 0 and self.joined_at_tick is None:
            self.join_run(tick)
        reason, inputs = self.join.put(i, tick, sig)
        if reason:
            return reason
        if inputs is not None:
            self.tick = tick
            self.out(tick, self.step(*inputs))
        return None

    def join_run(self, tick: int) -> None:
        """First measurement: in lockstep, restore the core's state at ``tick`` (see module doc)."""
        self.joined_at_tick = tick
        if tick > 0 and self.p.lockstep and self.LOOP_COMPONENT:
            loop = Loop(self.full_params(), load_cycle(self.p.cycle)).advance(tick, self.dt)
            self.restore(getattr(loop, self.LOOP_COMPONENT))
            self.get_logger().warning(f"joined the lockstep run at tick {tick}: state restored by stepping "
                                      f"the deterministic batch loop {tick} ticks")
        elif tick > 0:
            self.get_logger().warning(f"joined the real-time run at tick {tick} with a fresh state")
        self.status(joined_at_tick=tick)

    def restore(self, core) -> None:
        """Adopt ``core`` (the same component, stepped to the tick this node joins at)."""
        self.core = core

    def step(self, m, *upstream):
        """The core's output for one tick (``m`` = measurement, then the upstream signal)."""
        raise NotImplementedError

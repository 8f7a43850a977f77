"""Which node wrote a message: the graph's names of a topic's DDS writers (the sender check)."""
from __future__ import annotations

import time
from collections import deque

from rclpy.node import Node

# rmw's names for an endpoint whose participant has not told the graph its nodes yet (rmw_dds_common)
UNKNOWN_NODE, UNKNOWN_NAMESPACE = "_NODE_NAME_UNKNOWN_", "_NODE_NAMESPACE_UNKNOWN_"
REFRESH_MIN_S = 0.1            # the writers' node names are re-read from the graph at most this often
# a control message whose writer the graph cannot name within this (counted from the writer's first
# held message, from the node's readiness at the earliest) is handed on unnamed (and refused)
SENDER_RESOLVE_S = 10.0
PENDING_MAX = 1000             # control input: messages held per unnamed writer (beyond, its oldest goes on unnamed)
HOLD_PER_WRITER = 50           # statuses: messages held per unnamed writer (beyond, its oldest is dropped)
HOLD_WRITERS = 64              # unnamed writers held at once (beyond, a new one's go on unnamed / are dropped)


class Senders:
    """Which node each DDS writer of a topic belongs to, as the graph says (a node of another
    namespace by its full name).

    The graph is re-read for a writer not seen before when the topic's publisher count
    changed, or at most every ``REFRESH_MIN_S``: a flood from an unknown writer costs a
    dictionary look-up per message, and a new legitimate writer is known at its first message.
    """

    def __init__(self, node: Node):
        self.node = node
        # per subscription (the object, not its topic name: reading that is a call into rclpy)
        self.by_sub: dict[object, tuple[dict[bytes, str], float, int]] = {}

    @staticmethod
    def writer(info: dict) -> bytes:
        """The DDS writer (its gid) of the message with ``info``."""
        return _gid(info)

    def name_of(self, sub, info: dict, fresh: bool = False) -> str | None:
        """Node name of the writer of the message with ``info`` on ``sub`` (its full name if the
        node is in another namespace), or None if the graph does not know the writer yet
        (``fresh``: re-read the graph for an unknown writer now, whenever it was last read)."""
        gid = _gid(info)
        entry = self.by_sub.get(sub)
        if entry is not None and gid in entry[0]:
            return entry[0][gid]
        now = time.monotonic()
        count = sub.get_publisher_count()
        if not fresh and entry is not None and count == entry[2] and now - entry[1] < REFRESH_MIN_S:
            return None
        ns = self.node.get_namespace()
        # a writer of another namespace gets its full name, which no contract publisher has: refused
        # at once, not held.  One that rmw cannot place in a node yet (its participant's node list has
        # not arrived: rmw says UNKNOWN) is left out, so it is asked for again: a name once given
        # is kept for good (a loaded test run of a first version of the per-writer hold cached the
        # controllers' "ready" as an unknown node's, and the plant waited for it until its start timed out)
        names = {bytes(i.endpoint_gid): i.node_name if i.node_namespace == ns
                 else f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                 for i in self.node.get_publishers_info_by_topic(sub.topic_name)
                 if i.node_name != UNKNOWN_NODE and i.node_namespace != UNKNOWN_NAMESPACE}
        self.by_sub[sub] = (names, now, count)
        return names.get(gid)


class HeldPerWriter:
    """A subscription's callback that hands every message on with its writer's node name, each
    writer's messages in their order, each once the graph names that writer.

    The graph learns a writer's node name through discovery, possibly after the writer's first data
    has arrived (a late joiner gets the transient-local history at once, and a start-up race can
    beat the name by a few milliseconds).  Such a message is held, not refused, with the later
    messages of the same writer, so that writer's order is kept; another writer's messages pass
    beside it (DDS orders each writer's messages, never two writers' against each other), so an
    unnamed flood delays nobody else.  ``flush`` (called by the node's spin loop or the
    supervisor's) hands the held messages on as their writers are named.

    ``wait_s`` says what becomes of a writer the graph does not name:

    * a number (every node's control input, ``GraphNode.held_sub``): while ``discovering()`` is
      true (the node is not ready: discovery has not matched its edges, so the graph may not know
      its writers yet) a held message waits for its name however long that takes.  From the
      readiness on, a writer's held messages are handed on with ``None`` for the name (the
      node refuses and counts them) once the graph has not named it within ``wait_s`` of its
      first held message (or of the readiness, if that came later); beyond ``PENDING_MAX`` held
      messages of one writer or ``HOLD_WRITERS`` unnamed writers at once, the oldest (or the new
      writer's message) is handed on unnamed at once; and everything on ``flush(final=True)`` (the
      node closing).  Nothing stays held for ever, nothing is dropped unseen.
    * ``None`` (the launcher's supervisor, judging each node's statuses): nothing is handed on
      unnamed; what is never named stays held (``held_count``) or, beyond ``HOLD_PER_WRITER`` per
      writer or ``HOLD_WRITERS`` writers, is dropped and counted (``dropped``).

    The wait is long (``SENDER_RESOLVE_S``): a soak run of ``make test`` restarted
    ``steering_management`` into a lockstep run on a loaded machine, and its one setpoint of the
    tick came to the controllers more than 1 s (the wait then) before the graph named its
    writer; refused as unnamed, it was never sent again and the run stalled.  A writer of another
    namespace is named at once by its full name (``Senders.name_of``) and refused by the node, so
    ``None`` means "not placed in a node yet": not discovered, or a participant that is no ROS node.
    """

    def __init__(self, senders: Senders, deliver, discovering=lambda: False, wait_s: float | None = None):
        self.senders = senders
        self.deliver = deliver          # deliver(msg, info, name | None)
        self.discovering = discovering  # () -> True while the node's edges are not all matched
        self.wait_s = wait_s
        self.sub = None                 # set once the subscription exists
        # writer gid -> [first held at (monotonic s), deque of (msg, info)], oldest first
        self.held: dict[bytes, list] = {}
        self.dropped = 0
        self.settled_at: float | None = None    # when discovering() was first seen false

    def __call__(self, msg, info) -> None:
        gid = self.senders.writer(info)
        entry = self.held.get(gid)
        if entry is None:
            name = self.senders.name_of(self.sub, info)
            if name is not None:
                self.deliver(msg, info, name)
                return
            if len(self.held) >= HOLD_WRITERS:
                self._overflow(msg, info)
                return
            self.held[gid] = [time.monotonic(), deque([(msg, info)])]
            return                      # the graph was just asked: nothing to hand on yet
        queue = entry[1]
        if len(queue) >= (HOLD_PER_WRITER if self.wait_s is None else PENDING_MAX):
            self._overflow(*queue.popleft())
        queue.append((msg, info))
        self._flush_writer(gid)         # this writer only: a flood costs no look-up of the others

    def flush(self, final: bool = False) -> None:
        """Hand on, in order, the held messages of each writer the graph names now (or that waited
        long enough); ``final`` re-reads the graph at once and hands on everything."""
        for gid in list(self.held):
            self._flush_writer(gid, final)

    def _flush_writer(self, gid: bytes, final: bool = False) -> None:
        first_held, queue = self.held[gid]
        name = self.senders.name_of(self.sub, queue[0][1], fresh=final)
        if name is None and (self.wait_s is None or not (final or self._waited_out(first_held))):
            return
        del self.held[gid]
        for msg, info in queue:
            self.deliver(msg, info, name)

    def _overflow(self, msg, info) -> None:
        if self.wait_s is None:
            self.dropped += 1
        else:
            self.deliver(msg, info, None)

    def _waited_out(self, first_held: float) -> bool:
        """Has a writer held since ``first_held`` waited its time for a name?"""
        if self.settled_at is None:
            if self.discovering():
                return False
            self.settled_at = time.monotonic()
        return time.monotonic() - max(first_held, self.settled_at) >= self.wait_s

    def held_count(self) -> int:
        return sum(len(queue) for _, queue in self.held.values())


def _gid(info: dict) -> bytes:
    gid = info.get("publisher_gid") if isinstance(info, dict) else None
    return bytes(gid["data"]) if gid else b""

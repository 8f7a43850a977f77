"""Which node wrote a message: the graph's names of a topic's DDS writers (the sender check)."""
from __future__ import annotations

import time
from collections import deque

from rclpy.node import Node

REFRESH_MIN_S = 0.1            # the writers' node names are re-read from the graph at most this often
# a message whose writer the graph cannot name within this (counted from the node's readiness at the
# earliest) is delivered unnamed
SENDER_RESOLVE_S = 1.0
PENDING_MAX = 1000             # messages held per subscription while their writers' names are unknown
HOLD_PER_WRITER = 50           # HeldPerWriter: messages held per unnamed writer (beyond, its oldest is dropped)
HOLD_WRITERS = 64              # HeldPerWriter: unnamed writers held at once (beyond, a new one's are dropped)


class Senders:
    """Which node each DDS writer of a topic belongs to (this namespace only), as the graph says.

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
        """Node name of the writer of the message with ``info`` on ``sub``, or None if unknown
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
        names = {bytes(i.endpoint_gid): i.node_name for i in self.node.get_publishers_info_by_topic(sub.topic_name)
                 if i.node_namespace == ns}
        self.by_sub[sub] = (names, now, count)
        return names.get(gid)


class HeldForSender:
    """A subscription's callback that hands every message on with its writer's node name, in arrival order.

    The graph learns a writer's node name through discovery, possibly after the writer's first data
    has arrived (a late joiner gets the transient-local history at once, and a start-up race can
    beat the name by a few milliseconds).  Such a message is held, not refused, and so is
    everything after it on the subscription, so order is kept; ``flush`` (called by the node's
    spin loop) hands the held messages on as their names become known.

    While ``discovering()`` is true (the node is not ready: discovery has not matched all its
    edges, so the graph may not know the names of its writers yet) a held message waits for its
    name however long that takes: a node restarted into a lockstep run (a soak of ``make test``)
    got the plant's measurement 2.7 s before its edges were all matched, refused it as unnamed
    after 1 s, and a lockstep measurement is never sent again (the run timed out).  From the
    node's readiness on, a message is handed on with ``None`` for its name once the graph could
    not name its writer within ``SENDER_RESOLVE_S`` (of its arrival, or of the readiness if it
    came before); and always when more than ``PENDING_MAX`` are held, or on
    ``flush(final=True)`` (the node closing), so nothing stays held for ever and nothing is
    dropped unseen.
    """

    def __init__(self, senders: Senders, deliver, discovering=lambda: False):
        self.senders = senders
        self.deliver = deliver          # deliver(raw, info, name | None)
        self.discovering = discovering  # () -> True while the node's edges are not all matched
        self.sub = None                 # set once the subscription exists
        self.held: deque = deque()      # (raw, info, arrival time [s, monotonic])
        self.settled_at: float | None = None    # when discovering() was first seen false

    def __call__(self, raw, info) -> None:
        if not self.held:
            name = self.senders.name_of(self.sub, info)
            if name is not None:
                self.deliver(raw, info, name)
                return
        self.held.append((raw, info, time.monotonic()))
        self.flush()

    def flush(self, final: bool = False) -> None:
        """Hand on the held messages whose writer is named now (or that waited long enough), in order."""
        while self.held:
            raw, info, t_in = self.held[0]
            name = self.senders.name_of(self.sub, info, fresh=final)
            if name is None and not final and len(self.held) <= PENDING_MAX and self._may_wait(t_in):
                return
            self.held.popleft()
            self.deliver(raw, info, name)

    def _may_wait(self, t_in: float) -> bool:
        """May a message that arrived at ``t_in`` wait on for its writer's name?"""
        if self.settled_at is None:
            if self.discovering():
                return True
            self.settled_at = time.monotonic()
        return time.monotonic() - max(t_in, self.settled_at) < SENDER_RESOLVE_S


class HeldPerWriter:
    """A subscription's callback for a reader that judges each writer on its own (the launcher's
    supervisor: each node's statuses): a message whose writer the graph cannot name yet is held
    with that writer's others, in their order, until the graph names it.

    Unlike :class:`HeldForSender` nothing waits behind another writer's message, so an unnamed
    flood delays nobody else; and nothing is handed on unnamed: what is never named stays held
    (``held_count``) or, beyond ``HOLD_PER_WRITER`` per writer or ``HOLD_WRITERS`` writers, is
    dropped and counted (``dropped``).  ``flush`` (called after each spin) hands on the messages of
    every writer named since; ``flush(final=True)`` re-reads the graph at once.
    """

    def __init__(self, senders: Senders, deliver):
        self.senders = senders
        self.deliver = deliver          # deliver(msg, info, name)
        self.sub = None                 # set once the subscription exists
        self.held: dict[bytes, deque] = {}      # writer gid -> (msg, info), oldest first
        self.dropped = 0

    def __call__(self, msg, info) -> None:
        gid = self.senders.writer(info)
        queue = self.held.get(gid)
        if queue is None:
            name = self.senders.name_of(self.sub, info)
            if name is not None:
                self.deliver(msg, info, name)
                return
            if len(self.held) >= HOLD_WRITERS:
                self.dropped += 1
                return
            queue = self.held[gid] = deque()
        if len(queue) >= HOLD_PER_WRITER:
            queue.popleft()
            self.dropped += 1
        queue.append((msg, info))
        self._flush_writer(gid)         # this writer only: a flood costs no look-up of the others

    def flush(self, final: bool = False) -> None:
        """Hand on, in order, the held messages of each writer the graph names now."""
        for gid in list(self.held):
            self._flush_writer(gid, final)

    def _flush_writer(self, gid: bytes, final: bool = False) -> None:
        queue = self.held[gid]
        name = self.senders.name_of(self.sub, queue[0][1], fresh=final)
        if name is None:
            return
        del self.held[gid]
        for msg, info in queue:
            self.deliver(msg, info, name)

    def held_count(self) -> int:
        return sum(len(q) for q in self.held.values())


def _gid(info: dict) -> bytes:
    gid = info.get("publisher_gid") if isinstance(info, dict) else None
    return bytes(gid["data"]) if gid else b""

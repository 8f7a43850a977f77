"""The sender check's hold (``senders.HeldForSender``): a message whose writer the graph cannot
name yet waits, in order, until the name is known, the wait runs out, or the node closes.

The CI run of stop 13 failed on this race: the recorder judged a pedal_translation message before
discovery had named its writer and refused it.  The graph's naming is replaced here by a table the
test fills in, so each ordering is reproduced exactly; the real graph runs in
``test_recorder_process`` and the graph tests.
"""
import time

from flywheel_hybrid.ros.nodes import senders
from flywheel_hybrid.ros.nodes.senders import HeldForSender


class NameTable:
    """What the graph knows: writer gid -> node name (filled in by the test as discovery would)."""

    def __init__(self):
        self.names = {}
        self.fresh_calls = 0

    @staticmethod
    def writer(info):
        return info["gid"]

    def name_of(self, sub, info, fresh=False):
        self.fresh_calls += fresh
        return self.names.get(info["gid"])


def _hold(discovering=lambda: False):
    table, got = NameTable(), []
    hold = HeldForSender(table, lambda raw, info, name: got.append((raw, name)), discovering=discovering)
    return hold, table, got


def test_a_named_writer_is_handed_on_at_once():
    hold, table, got = _hold()
    table.names[b"a"] = "pedal_translation"
    hold(b"m0", {"gid": b"a"})
    assert got == [(b"m0", "pedal_translation")] and not hold.held


def test_a_message_before_its_writers_name_waits_and_keeps_the_order():
    hold, table, got = _hold()
    table.names[b"b"] = "other"
    hold(b"m0", {"gid": b"a"})                     # name not known yet: held
    hold(b"m1", {"gid": b"b"})                     # known, but behind a held one: held too
    hold.flush()
    assert got == [] and len(hold.held) == 2
    table.names[b"a"] = "pedal_translation"        # discovery names the writer
    hold.flush()
    assert got == [(b"m0", "pedal_translation"), (b"m1", "other")] and not hold.held


def test_an_unnamed_writer_is_handed_on_unnamed_after_the_wait(monkeypatch):
    monkeypatch.setattr(senders, "SENDER_RESOLVE_S", 0.05)
    hold, table, got = _hold()
    hold(b"m0", {"gid": b"x"})
    hold.flush()
    assert got == []
    time.sleep(0.06)
    hold.flush()
    assert got == [(b"m0", None)]


def test_while_the_node_discovers_its_edges_an_unnamed_writer_waits_however_long(monkeypatch):
    # a restarted node: the transient-local history arrives before discovery names the plant, and
    # on a loaded machine that took longer than SENDER_RESOLVE_S (a soak run failed so)
    monkeypatch.setattr(senders, "SENDER_RESOLVE_S", 0.05)
    discovering = [True]
    hold, table, got = _hold(lambda: discovering[0])
    hold(b"m0", {"gid": b"p"})
    time.sleep(0.08)                               # longer than the wait, still discovering: held
    hold.flush()
    assert got == [] and len(hold.held) == 1
    table.names[b"p"] = "plant_simulator"          # discovery names the writer ...
    discovering[0] = False                         # ... and the node's edges are all matched
    hold.flush()
    assert got == [(b"m0", "plant_simulator")] and not hold.held


def test_after_discovery_the_wait_for_a_name_counts_from_the_readiness(monkeypatch):
    monkeypatch.setattr(senders, "SENDER_RESOLVE_S", 0.05)
    discovering = [True]
    hold, table, got = _hold(lambda: discovering[0])
    hold(b"m0", {"gid": b"x"})                     # a writer the graph never names
    time.sleep(0.08)
    discovering[0] = False
    hold.flush()                                   # ready now: the wait starts now, not at the arrival
    assert got == []
    time.sleep(0.06)
    hold.flush()
    assert got == [(b"m0", None)]
    hold(b"m1", {"gid": b"x"})                     # after readiness a message gets the plain wait
    hold.flush()
    assert got == [(b"m0", None)]
    time.sleep(0.06)
    hold.flush()
    assert got == [(b"m0", None), (b"m1", None)]


def test_a_flood_from_an_unnamed_writer_is_bounded(monkeypatch):
    monkeypatch.setattr(senders, "PENDING_MAX", 10)
    hold, table, got = _hold()
    for k in range(25):
        hold(b"m%d" % k, {"gid": b"x"})
    assert len(hold.held) <= 10
    assert [raw for raw, _ in got] == [b"m%d" % k for k in range(len(got))]     # oldest first
    assert all(name is None for _, name in got)


def test_the_final_flush_asks_the_graph_afresh_and_hands_on_everything():
    hold, table, got = _hold()
    hold(b"m0", {"gid": b"a"})
    hold(b"m1", {"gid": b"x"})
    table.names[b"a"] = "pedal_translation"
    hold.flush(final=True)
    assert got == [(b"m0", "pedal_translation"), (b"m1", None)] and not hold.held
    assert table.fresh_calls == 2


def _per_writer():
    from flywheel_hybrid.ros.nodes.senders import HeldPerWriter
    table, got = NameTable(), []
    hold = HeldPerWriter(table, lambda msg, info, name: got.append((msg, name)))
    return hold, table, got


def test_per_writer_a_named_writer_is_taken_at_once_beside_an_unnamed_one():
    """The supervisor's hold: a writer the graph cannot name yet delays nobody else's statuses."""
    hold, table, got = _per_writer()
    table.names[b"b"] = "driver"
    hold("s0", {"gid": b"a"})
    hold("s1", {"gid": b"b"})
    assert got == [("s1", "driver")] and hold.held_count() == 1


def test_per_writer_keeps_each_writers_order_until_it_is_named():
    """CI (stop 20): every status of a fast plant came before the graph named its writer and was
    dropped; held, they are all taken, in order, once the name is known."""
    hold, table, got = _per_writer()
    for k in range(3):
        hold(f"s{k}", {"gid": b"a"})
    hold.flush()
    assert got == [] and hold.held_count() == 3
    table.names[b"a"] = "plant_simulator"
    hold("s3", {"gid": b"a"})                   # named now, but behind its own held ones
    assert got == [(f"s{k}", "plant_simulator") for k in range(4)] and hold.held_count() == 0


def test_per_writer_never_hands_on_unnamed_and_bounds_the_hold(monkeypatch):
    monkeypatch.setattr(senders, "HOLD_PER_WRITER", 3)
    monkeypatch.setattr(senders, "HOLD_WRITERS", 2)
    hold, table, got = _per_writer()
    for k in range(5):
        hold(f"f{k}", {"gid": b"flood"})        # its oldest two go
    hold("x", {"gid": b"other"})
    hold("y", {"gid": b"third"})                # a third unnamed writer: dropped
    hold.flush(final=True)
    assert got == [] and table.fresh_calls == 2
    assert hold.held_count() == 4 and hold.dropped == 3
    table.names[b"flood"] = "driver"
    hold.flush()
    assert got == [("f2", "driver"), ("f3", "driver"), ("f4", "driver")]

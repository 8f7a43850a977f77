"""The sender check's hold (``senders.HeldPerWriter``): a message whose writer the graph cannot
name yet waits, in its writer's order, until the name is known, the wait runs out, or the node
closes; another writer's messages pass beside it.

The CI run of stop 13 failed on this race: the recorder judged a pedal_translation message before
discovery had named its writer and refused it.  The graph's naming is replaced here by a table the
test fills in, so each ordering is reproduced exactly; the real graph runs in
``test_recorder_process`` and the graph tests.
"""
import time

from flywheel_hybrid.ros.nodes import senders
from flywheel_hybrid.ros.nodes.senders import HeldPerWriter

WAIT_S = 0.05                                      # the hold's wait for a name, short for the test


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
    hold = HeldPerWriter(table, lambda raw, info, name: got.append((raw, name)), discovering=discovering,
                         wait_s=WAIT_S)
    return hold, table, got


def test_a_named_writer_is_handed_on_at_once():
    hold, table, got = _hold()
    table.names[b"a"] = "pedal_translation"
    hold(b"m0", {"gid": b"a"})
    assert got == [(b"m0", "pedal_translation")] and not hold.held


def test_a_message_before_its_writers_name_waits_and_keeps_its_writers_order():
    hold, table, got = _hold()
    table.names[b"b"] = "other"
    hold(b"m0", {"gid": b"a"})                     # name not known yet: held
    hold(b"m1", {"gid": b"a"})                     # the same writer: held behind it
    hold(b"n0", {"gid": b"b"})                     # another writer, named: not delayed by a's
    hold.flush()
    assert got == [(b"n0", "other")] and hold.held_count() == 2
    table.names[b"a"] = "pedal_translation"        # discovery names the writer
    hold.flush()
    assert got == [(b"n0", "other"), (b"m0", "pedal_translation"), (b"m1", "pedal_translation")]
    assert hold.held_count() == 0


def test_a_legitimate_writer_named_late_is_not_refused_within_the_shipped_wait():
    """Soak (stop 21): a restarted steering_management's only setpoint of a lockstep tick reached
    the controllers before the graph named its writer and was refused as unnamed after 1 s;
    the run stalled.  The shipped wait is at least twice the lockstep timeout."""
    from flywheel_hybrid.params import load_params
    assert senders.SENDER_RESOLVE_S >= 2 * load_params().lockstep_timeout_s
    table, got = NameTable(), []
    hold = HeldPerWriter(table, lambda raw, info, name: got.append((raw, name)), wait_s=senders.SENDER_RESOLVE_S)
    hold(b"s0", {"gid": b"new"})
    time.sleep(1.1)                                # longer than the old wait
    hold.flush()
    assert got == []
    table.names[b"new"] = "steering_management"
    hold.flush()
    assert got == [(b"s0", "steering_management")]


def test_an_unnamed_writer_is_handed_on_unnamed_after_the_wait():
    hold, table, got = _hold()
    hold(b"m0", {"gid": b"x"})
    hold.flush()
    assert got == []
    time.sleep(0.06)
    hold.flush()
    assert got == [(b"m0", None)]


def test_while_the_node_discovers_its_edges_an_unnamed_writer_waits_however_long():
    # a restarted node: the transient-local history arrives before discovery names the plant, and
    # on a loaded machine that took longer than the wait (a soak run failed so)
    discovering = [True]
    hold, table, got = _hold(lambda: discovering[0])
    hold(b"m0", {"gid": b"p"})
    time.sleep(0.08)                               # longer than the wait, still discovering: held
    hold.flush()
    assert got == [] and hold.held_count() == 1
    table.names[b"p"] = "plant_simulator"          # discovery names the writer ...
    discovering[0] = False                         # ... and the node's edges are all matched
    hold.flush()
    assert got == [(b"m0", "plant_simulator")] and hold.held_count() == 0


def test_after_discovery_the_wait_for_a_name_counts_from_the_readiness():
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
    assert hold.held_count() == 10 and len(got) == 15                             # none lost
    assert [raw for raw, _ in got] == [b"m%d" % k for k in range(len(got))]     # oldest first
    assert all(name is None for _, name in got)


def test_too_many_unnamed_writers_are_handed_on_unnamed_not_held(monkeypatch):
    monkeypatch.setattr(senders, "HOLD_WRITERS", 2)
    hold, table, got = _hold()
    table.names[b"ok"] = "driver"
    for gid in (b"x", b"y", b"z"):
        hold(b"m-" + gid, {"gid": gid})
    hold(b"n0", {"gid": b"ok"})
    assert got == [(b"m-z", None), (b"n0", "driver")] and hold.held_count() == 2


def test_the_final_flush_asks_the_graph_afresh_and_hands_on_everything():
    hold, table, got = _hold()
    hold(b"m0", {"gid": b"a"})
    hold(b"m1", {"gid": b"x"})
    table.names[b"a"] = "pedal_translation"
    hold.flush(final=True)
    assert got == [(b"m0", "pedal_translation"), (b"m1", None)] and hold.held_count() == 0
    assert table.fresh_calls == 2


def _per_writer():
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


class FakeGraph:
    """A node's view of the ROS graph: the topic's writers as rmw lists them (``TopicEndpointInfo``'s
    fields that ``Senders`` reads)."""

    def __init__(self, namespace="/"):
        self.namespace = namespace
        self.writers = []               # (gid, node name, node namespace)
        self.topic_name = "/setpoints"

    def get_namespace(self):
        return self.namespace

    def get_publishers_info_by_topic(self, topic):
        from types import SimpleNamespace
        return [SimpleNamespace(endpoint_gid=list(g), node_name=n, node_namespace=ns) for g, n, ns in self.writers]

    def get_publisher_count(self):
        return len(self.writers)


def test_a_writer_rmw_cannot_place_yet_is_asked_for_again_not_cached_as_unknown():
    """A loaded test run of a first version of the per-writer hold: the plant cached the
    controllers' writer under rmw's UNKNOWN node name (its participant's node list had not
    arrived) and never took their "ready": the start timed out."""
    graph = FakeGraph()
    names = senders.Senders(graph)
    info = {"publisher_gid": {"data": b"w1"}}
    graph.writers = [(b"w1", senders.UNKNOWN_NODE, senders.UNKNOWN_NAMESPACE)]
    assert names.name_of(graph, info, fresh=True) is None
    graph.writers = [(b"w1", "component_controllers", "/")]          # the node list arrives
    assert names.name_of(graph, info, fresh=True) == "component_controllers"


def test_a_writer_of_another_namespace_is_named_by_its_full_name_at_once():
    graph = FakeGraph("/car_a")
    names = senders.Senders(graph)
    graph.writers = [(b"w1", "steering_management", "/car_b"), (b"w2", "steering_management", "/car_a")]
    assert names.name_of(graph, {"publisher_gid": {"data": b"w1"}}) == "/car_b/steering_management"
    assert names.name_of(graph, {"publisher_gid": {"data": b"w2"}}) == "steering_management"

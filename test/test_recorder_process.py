"""The recorder as a real process, fed by a real publisher in this process (own ROS domains).

Crash safety: SIGKILL at a random moment; every message published more than 1 s before the
kill must be in the file (as written, when it is readable, and always after recovery) and
decode to what was published.  Hostile input: ticks -inf/+inf/NaN/1e12/-1/0.5, wrong lengths
and bytes that are no CDR at all leave the recorder alive, each one counted as refused.
"""
import json
import math
import os
import random
import signal
import sys
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.reader import read_ros2_messages  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from flywheel_hybrid.ros import contract  # noqa: E402
from flywheel_hybrid.ros.bag_reader import read_frames  # noqa: E402
from flywheel_hybrid.ros.mcap_recover import recover_recording  # noqa: E402
from flywheel_hybrid.ros.nodes.common import (control_qos, diagnostics_qos, node_of_status,  # noqa: E402
                                              status_values)
from nodekit import node_under_test  # noqa: E402,I100

DOMAIN = int(os.environ.get("FLYWHEEL_TEST_DOMAIN_BASE", "60")) + 26       # and + 27
RATE_HZ = 200.0
AGE_S = 1.0                                  # what must survive: everything older than this at the kill


def _values(topic, k):
    return [float(k)] + [k * 0.25 + i for i in range(1, topic.size)]


def _recorder(tmp_path, domain, probe):
    params = {"driveline": "hybrid", "cycle": "ece15", "record_dir": str(tmp_path / "rec")}
    return node_under_test("recorder", params, domain, tmp_path / "recorder.log", probe)


def _publishers(node, proc):
    """One publisher per control topic, each on a node that carries the topic's publisher's name
    (the recorder's books take only the contract's publishers; anything else is recorded, refused)."""
    pubs = {}
    for t in contract.CONTROL_TOPICS:
        n = Node(contract.allowed_publishers(t)[0], context=node.context)
        pubs[t] = n.create_publisher(Float64MultiArray, t.name, control_qos())
    t_end = time.monotonic() + 60.0
    while not all(p.get_subscription_count() for p in pubs.values()):
        assert time.monotonic() < t_end and proc.poll() is None, "recorder did not subscribe"
        time.sleep(0.05)
    return pubs


def _part_files(record_dir):
    out = []
    for base, _, files in os.walk(record_dir):
        out += [os.path.join(base, f) for f in files if f.endswith(".mcap.part")]
    return out


def _control_messages(path):
    """(topic, tick) -> the recorded control message (mcap_ros2's, with its publish and log times)."""
    control = ["/" + t.name for t in contract.CONTROL_TOPICS]
    return {(m.channel.topic[1:], int(m.ros_msg.data[0])): m for m in read_ros2_messages(path, topics=control)}


def _data(messages):
    return {key: list(m.ros_msg.data) for key, m in messages.items()}


def _read(path):
    return _data(_control_messages(path))


def _missing(got, published, t_kill):
    return [key for key, (t_pub, vals) in published.items()
            if t_pub < t_kill - AGE_S and got.get(key) != vals]


def test_sigkilled_recorder_leaves_everything_older_than_1s(tmp_path):
    seed = int(time.time() * 1000) % 100000
    rnd = random.Random(seed)
    run_s = rnd.uniform(1.5, 4.0)
    record_dir = tmp_path / "rec"
    published = {}
    with _recorder(tmp_path, DOMAIN, "crash_probe") as (proc, node):
        pubs = _publishers(node, proc)
        t_stop = time.monotonic() + run_s
        k = 0
        while time.monotonic() < t_stop:
            for t, p in pubs.items():
                vals = _values(t, k)
                published[(t.name, k)] = (time.time(), vals)
                p.publish(Float64MultiArray(data=vals))
            k += 1
            time.sleep(1.0 / RATE_HZ)
        t_kill = time.time()
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    old = sum(1 for t_pub, _ in published.values() if t_pub < t_kill - AGE_S)
    assert old >= 5 * RATE_HZ * 0.3, (seed, old)            # the test exercised something
    parts = _part_files(record_dir)
    assert len(parts) == 1, parts
    part = parts[0]
    try:
        as_written = _read(part)
    except Exception as e:         # cut inside a write: then recovery must say the file was cut
        as_written = e
    bag_dir = os.path.dirname(part)
    assert os.path.basename(part) == os.path.basename(bag_dir) + "_0.mcap.part"     # a rosbag2 folder
    assert not os.path.exists(os.path.join(bag_dir, "metadata.yaml"))
    [report] = recover_recording(bag_dir)
    out = part[:-len(".part")]
    assert os.path.isfile(os.path.join(bag_dir, "metadata.yaml"))
    if isinstance(as_written, Exception):
        assert report.stop_reason != "data end", (seed, as_written, report)
    else:
        assert not _missing(as_written, published, t_kill), (seed, run_s)
    recorded = _control_messages(out)
    got = _data(recorded)
    missing = _missing(got, published, t_kill)
    assert not missing, (seed, run_s, len(missing), missing[:5], report)
    assert report.messages >= old
    assert report.damaged_records == 0 and report.orphan_messages == 0, report
    # publish time: the writer's stamp (after this process read its clock, before the recorder got it);
    # log time: when the recorder's middleware received it
    stamps = {key: (m.publish_time_ns, m.log_time_ns) for key, m in recorded.items()}
    wrong = [(key, t_pub, stamps[key]) for key, (t_pub, _) in published.items()
             if key in stamps and not int(t_pub * 1e9) - 1_000_000 <= stamps[key][0] < stamps[key][1]]
    assert not wrong, (len(wrong), wrong[:3])


HOSTILE_TICKS = (-math.inf, math.inf, math.nan, 1e12, -1.0, 0.5, 2.0 ** 64)


def test_hostile_input_is_refused_counted_and_recorded(tmp_path):
    domain = DOMAIN + 1
    with _recorder(tmp_path, domain, "hostile_probe") as (proc, node):
        status = {}

        def on_diag(msg):
            for st in msg.status:
                if node_of_status(st) == "recorder":
                    v = status_values(st)
                    status[v["state"]] = v
        node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS.name, on_diag, diagnostics_qos())
        sent_bad = {t.name: 0 for t in contract.CONTROL_TOPICS}
        ex = SingleThreadedExecutor(context=node.context)
        ex.add_node(node)
        try:
            pubs = _publishers(node, proc)
            for t, p in pubs.items():
                good = [0.0] + [f.lo for f in t.signal.FIELDS]
                for tick in HOSTILE_TICKS:
                    p.publish(Float64MultiArray(data=[tick] + good[1:]))
                p.publish(Float64MultiArray(data=good + [1.0]))                    # one element too many
                p.publish(Float64MultiArray(data=[]))
                p.publish(b"\x00\x01\x00\x00\xff\xff\xff\xff")                         # raw bytes, no CDR array
                p.publish(b"\x07")
                sent_bad[t.name] += len(HOSTILE_TICKS) + 4
                p.publish(Float64MultiArray(data=good))                             # and a valid tick 0
            summary = tmp_path / "rec" / "hybrid_ece15.summary.json"
            for p in pubs.values():             # in the recorder's reader queue; it drains them before closing
                assert p.wait_for_all_acked(Duration(seconds=20.0))
            assert proc.poll() is None, "recorder died on hostile input"
            proc.send_signal(signal.SIGINT)
            t_end = time.monotonic() + 30.0
            while "stopped" not in status and time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.05)
            code = proc.wait(30)
        finally:
            ex.shutdown()
    assert code == 0
    assert status["stopped"]["refused"] == sent_bad, status["stopped"]["last_reason"]
    doc = json.loads(summary.read_text())
    assert doc["counts"] == {t.name: 1 for t in contract.CONTROL_TOPICS}
    assert doc["expected_per_topic"] == 1 and doc["missing_total"] == 0
    # everything that arrived is in the recording, hostile input included
    per_topic = {}
    assert doc["bag"] == os.path.dirname(doc["mcap"]) and os.path.isfile(os.path.join(doc["bag"], "metadata.yaml"))
    with open(doc["mcap"], "rb") as fh:
        for _, channel, _ in make_reader(fh).iter_messages():
            per_topic[channel.topic] = per_topic.get(channel.topic, 0) + 1
    assert all(per_topic["/" + n] == k + 1 for n, k in sent_bad.items()), per_topic
    # the offline reader, on its own decode path, leaves out and counts exactly the same messages
    frames = read_frames(doc["bag"])
    for t in contract.CONTROL_TOPICS:
        assert list(frames[t.name].index) == [0] and frames[t.name].attrs["refused"] == sent_bad[t.name]

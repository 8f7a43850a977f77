"""recorder node: logs every contract topic to a rosbag2 folder (MCAP) and fuel and speeds to CSV.

Writes into ``record_dir`` (layout: ``flywheel_hybrid.ros.bag``):

- ``<run>/<run>_0.mcap`` and ``<run>/metadata.yaml``: a rosbag2 bag (``ros2 bag info`` and
  ``ros2 bag play`` take the folder) with every control topic, ``/clock`` and ``/diagnostics`` as
  rosbag2 records them (profile ``ros2``, schema ``ros2msg``, encoding ``cdr``, channel
  metadata with the offered QoS and type hash; readable by ``mcap_ros2.reader`` and
  Foxglove).  The MCAP is written as ``.part`` and renamed on SIGINT/SIGTERM, then the
  metadata is written; after a SIGKILL the ``.part`` holds all but the last 0.5 s and is
  readable as it is, and ``flywheel-hybrid recover <run>`` completes the folder (see
  ``flywheel_hybrid.ros.recording``).  A metadata record ``flywheel_hybrid.ros.recording`` in
  the MCAP holds the message counts and the messages it expected but did not get;
- ``<run>.csv``: one row per measurement tick (time, speeds, ratio, fuel rate and total);
- ``<run>.summary.json``: ``mcap``, ``csv``, ``bag`` (paths), counts, missing messages and,
  in real-time mode, the latency from a tick's pedals to its setpoints (p50/p99, publish times).

Expected messages: one per control topic per measurement tick seen (tick 0 .. newest).
Every message keeps two times from its message info, so neither depends on when the recorder, on
the normal scheduler, got to run: the MCAP's log time is when this process's middleware received it
(``received_timestamp``), its publish time when the publisher wrote it (``source_timestamp``, the
writer's CLOCK_REALTIME: one clock on one machine; across machines only as good as their clock
sync).  The latency figure is a difference of publish times (steering_management writing tick k's
setpoints minus the driver writing tick k's pedals): the recorder's own receive threads run on the
normal scheduler, and a difference of its arrival times was measured 1 ms too short at p50 (it
wakes late and takes pedals and setpoints together; source stamps of the same run gave 1.1-1.5 ms
where arrival times gave 0.1-0.5 ms).  Every message is written to the MCAP; the books
(counts, CSV, latency) take only what ``flywheel_hybrid.ros.record_book.RecordBook.take``
accepts from the topic's contract publisher, and every refusal is counted (``refused`` in the
recorder's status).  A message that arrives before discovery names its writer waits for the name,
in its writer's order, as in every node (``GraphNode.held_sub``); it is in the MCAP at once.
"""
import csv
import json
import os
import time

from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock

from flywheel_hybrid.ros import contract
from flywheel_hybrid.model.cycles import load_cycle
from flywheel_hybrid.model.signals import Measurement
from flywheel_hybrid.model.sim import n_ticks
from flywheel_hybrid.ros.nodes.common import GraphNode, control_qos, diagnostics_qos
from flywheel_hybrid.ros.nodes.lifetime import run_node
from flywheel_hybrid.ros.bag import (RUN_METADATA, bag_paths, channel_metadata, qos_profile, recording_stem,
                                     type_description_hash, write_metadata)
from flywheel_hybrid.ros.record_book import RecordBook
from flywheel_hybrid.ros.recording import McapRecorder

CSV_FIELDS = ("tick",) + tuple(Measurement.labels())


class RecorderNode(GraphNode):
    # off the control path: normal GC, receive threads FIFO; its own thread on the normal scheduler but in
    # lockstep_realtime (then FIFO priority 1, below the chain: ``GraphNode.apply_realtime``)
    REALTIME_CRITICAL = False

    def __init__(self):
        super().__init__("recorder")
        self.paths = bag_paths(self.p.record_dir,
                               recording_stem(self.p.driveline, self.p.cycle, self.get_namespace()))
        os.makedirs(self.paths.bag_dir, exist_ok=True)
        if os.path.exists(self.paths.metadata):          # a former run's: the folder is being rewritten
            os.remove(self.paths.metadata)
        self.book = RecordBook(n_ticks(load_cycle(self.p.cycle), self.p.control_period_s))
        self.mcap = McapRecorder(self.paths.mcap)
        # line buffered: every row reaches the OS at once, so a SIGKILL loses no complete row
        self.csv_file = open(self.paths.csv, "w", newline="", encoding="utf-8", buffering=1)
        self.csv = csv.writer(self.csv_file)
        self.csv.writerow(CSV_FIELDS)
        self.closed = False
        # it takes what has arrived at most this often: a wake-up per message would be a context
        # switch per message on the machine the lockstep chain runs on (the log time is the
        # middleware's receive time either way)
        self.take_period_s = self.p.recorder_take_period_s
        for t in contract.CONTROL_TOPICS:
            name = self.resolve_topic_name(t.name)
            self._add_topic(name, t.msg_type, control_qos())
            self.held_sub(t.name, self._take(t, name), on_arrival=self._raw_cb(name))
        clock_name = contract.CLOCK.name
        self._add_topic(clock_name, contract.CLOCK_TYPE, control_qos())
        self.create_subscription(Clock, clock_name, self._raw_cb(clock_name), control_qos(), raw=True)
        diag_name = contract.DIAGNOSTICS.name
        self._add_topic(diag_name, contract.DIAGNOSTICS_TYPE, diagnostics_qos())
        self.create_subscription(DiagnosticArray, diag_name, self._raw_cb(diag_name), diagnostics_qos(), raw=True)
        self.mcap.write_metadata(RUN_METADATA, {"n_ticks": self.book.n_ticks, "driveline": self.p.driveline,
                                                "cycle": self.p.cycle, "control_period_s": self.p.control_period_s})

    def _add_topic(self, name, type_name, qos):
        """An MCAP channel with rosbag2's metadata: the publishers' QoS (the contract's) and type hash."""
        offered = qos_profile(qos.reliability.name.lower(), qos.durability.name.lower(), qos.depth,
                              qos.history.name.lower())
        self.mcap.add_topic(name, type_name, channel_metadata([offered], type_description_hash(type_name)))

    def _raw_cb(self, name):
        def cb(data, info):
            if not self.closed:
                self.mcap.write(name, data, received_ns(info), published_ns(info))
        return cb

    def _take(self, topic, name):
        """The books' side of a control message (it is in the MCAP already): only the contract's
        publisher's messages count, once the graph names their writer (``GraphNode.held_sub``)."""
        is_meas = topic is contract.MEASUREMENT
        senders = contract.allowed_publishers(topic)

        def take(data, info, sender):
            if self.closed:
                return
            if sender not in senders:
                self.refuse(topic.name, f"{topic.name}: sender is not {'/'.join(senders)} (recorded, not counted)")
                return
            try:
                _, values = self.book.take(topic, data, published_ns(info))
            except contract.ContractError as e:
                self.refuse(topic.name, str(e))
                return
            if is_meas:
                self.csv.writerow(values)
        return take

    def summary(self):
        return {"mcap": self.paths.mcap, "csv": self.paths.csv, "bag": self.paths.bag_dir, **self.book.summary()}

    def drain(self, idle_s: float = 0.3, limit_s: float = 5.0) -> None:
        """Take what is still queued (the recorder lags the loop) before the file closes: until
        every expected message is in, or nothing (valid or not) arrived for ``idle_s``."""
        spinner = getattr(self, "spinner", None)
        if spinner is None:
            return
        t_end = time.monotonic() + limit_s
        last_n, last_change = -1, time.monotonic()
        while time.monotonic() < t_end and not (self.book.expected() and self.book.complete()):
            spinner.once(0.05)
            self.flush_held()
            n = sum(self.mcap.counts.values())
            if n != last_n:
                last_n, last_change = n, time.monotonic()
            elif time.monotonic() - last_change > idle_s:
                break

    def on_shutdown(self):
        if self.closed:
            return
        self.drain()
        self.flush_held(final=True)          # a message still waiting for its writer's name is sorted out now
        self.closed = True
        s = self.summary()
        self.mcap.write_metadata("flywheel_hybrid.ros.recording",
                                 {k: json.dumps(v) for k, v in s.items()})
        self.mcap.close()
        self.csv_file.close()
        write_metadata(self.paths.bag_dir, [os.path.basename(self.paths.mcap)],
                       {"flywheel_hybrid.driveline": self.p.driveline, "flywheel_hybrid.cycle": self.p.cycle})
        with open(self.paths.summary, "w", encoding="utf-8") as f:
            json.dump(s, f, indent=2)
        self.status("recorded", recording=s)


def received_ns(info) -> int:
    """When the middleware received the message [ns, CLOCK_REALTIME] (its message info), or now where
    the middleware leaves it unset."""
    t = info.get("received_timestamp", 0) if info else 0
    return t if t > 0 else time.time_ns()


def published_ns(info) -> int:
    """When the publisher wrote the message [ns, its CLOCK_REALTIME] (``source_timestamp`` of the
    message info), else when it was received."""
    t = info.get("source_timestamp", 0) if info else 0
    return t if t > 0 else received_ns(info)


def main(args=None):
    raise SystemExit(run_node(RecorderNode, args))


if __name__ == "__main__":
    main()

"""A recording as pandas DataFrames, one per topic (ROS-free).

:func:`read_frames` takes a rosbag2 folder written by the recorder (its ``metadata.yaml``
lists the MCAP files), one MCAP file, or a killed recorder's ``.mcap.part`` (read as it is)::

    from flywheel_hybrid.ros.bag_reader import read_frames
    frames = read_frames("out/recordings/hybrid_ece15")
    frames["measurement"]["fuel_used_g"].iloc[-1]

Control topics become frames indexed by ``tick`` whose columns are the contract labels
(``flywheel_hybrid.ros.contract``, the signal's fields in contract order) followed by
``log_time_ns`` (when the recorder received the message) and ``publish_time_ns`` (when its
writer published it: the DDS source timestamp, CLOCK_REALTIME).  :func:`chain_times_ms` gives,
per tick, when each link of the control chain published, after the tick's measurement.  The recording holds every
message that arrived, refused ones included; a frame keeps only those the contract accepts
(right length, an integer tick inside the run's window, every field valid), the first one of a tick, and
says in ``frame.attrs`` how many it left out (``refused``, ``duplicates``); the control topics
go through the recorder's own decode path (``record_book.decode_control``), ``/clock`` and
``status`` are decoded by ``mcap_ros2``.  ``clock`` has
``clock_s`` and ``log_time_ns``; ``status`` has ``node``, ``state``, ``doc`` (the JSON text)
and ``log_time_ns``.  Frames are keyed by the recorded topic name without its leading ``/``.
"""
from __future__ import annotations

import json
import os
from typing import Dict, Iterable, List, Optional

import pandas as pd
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from flywheel_hybrid.ros import contract
from flywheel_hybrid.ros.bag import METADATA_FILE, RUN_METADATA
from flywheel_hybrid.ros.record_book import decode_control

__all__ = ["CHAIN", "chain_times_ms", "export_frames", "mcap_files", "read_frames"]

#: the control chain of one tick, in order: the plant's measurement, then each node's answer
CHAIN = ("measurement", "pedals", "wheel_demand", "setpoints", "actuator_command")


def mcap_files(path: str) -> List[str]:
    """The MCAP files of a recording.

    Parameters
    ----------
    path : str
        A bag folder (files from ``metadata.yaml``; without it every ``*.mcap``, else every
        ``*.mcap.part``, sorted) or a single MCAP file.

    Returns
    -------
    list of str
        Paths of the files, in order.

    Raises
    ------
    FileNotFoundError
        If the path does not exist or a folder holds no MCAP file.
    """
    if not os.path.isdir(path):
        if not os.path.isfile(path):
            raise FileNotFoundError(path)
        return [path]
    meta = os.path.join(path, METADATA_FILE)
    if os.path.isfile(meta):
        with open(meta, encoding="utf-8") as f:
            rel = yaml.safe_load(f)["rosbag2_bagfile_information"]["relative_file_paths"]
        return [os.path.join(path, r) for r in rel]
    names = os.listdir(path)
    found = sorted(n for n in names if n.endswith(".mcap")) or sorted(n for n in names if n.endswith(".mcap.part"))
    if not found:
        raise FileNotFoundError(f"{path}: no MCAP file in the folder")
    return [os.path.join(path, n) for n in found]


_MAX_TICKS = 2 ** 53             # without the run's window: ticks a float64 holds exactly


def _run_ticks(files: List[str]) -> int:
    """The run's tick window from the recorder's first metadata record (else ``_MAX_TICKS``)."""
    n = _MAX_TICKS
    for file in files:
        with open(file, "rb") as f:
            for m in make_reader(f).iter_metadata():
                if m.name == RUN_METADATA:
                    try:
                        n = min(n, int(m.metadata["n_ticks"]))
                    except (KeyError, ValueError):
                        pass
    return n


class _Table:
    def __init__(self, topic: Optional[contract.Topic], n_ticks: int):
        self.topic = topic
        self.n_ticks = n_ticks
        self.rows: list = []
        self.index: list = []
        self.seen: set = set()
        self.refused = 0
        self.duplicates = 0

    def add_control(self, data, log_time_ns: int, publish_time_ns: int) -> None:
        try:
            tick, values = decode_control(self.topic, data, self.n_ticks)
        except contract.ContractError:
            self.refused += 1
            return
        if tick in self.seen:
            self.duplicates += 1
            return
        self.seen.add(tick)
        self.index.append(tick)
        self.rows.append(values[1:] + [log_time_ns, publish_time_ns])

    def add(self, ros_msg, log_time_ns: int) -> None:
        t = self.topic
        if t is contract.CLOCK:
            self.rows.append([ros_msg.clock.sec + 1e-9 * ros_msg.clock.nanosec, log_time_ns])
        elif t is contract.DIAGNOSTICS:
            for st in ros_msg.status:            # one row per node status; the values as JSON text
                prefix = contract.DIAGNOSTICS_PREFIX + "/"
                node = st.name[len(prefix):] if st.name.startswith(prefix) else None
                values = {kv.key: kv.value for kv in st.values}
                level = st.level[0] if isinstance(st.level, (bytes, bytearray)) else int(st.level)
                self.rows.append([node, st.message, level, json.dumps(values), log_time_ns])

    def frame(self) -> pd.DataFrame:
        t = self.topic
        if t is contract.CLOCK:
            df = pd.DataFrame(self.rows, columns=["clock_s", "log_time_ns"])
        elif t is contract.DIAGNOSTICS:
            df = pd.DataFrame(self.rows, columns=["node", "state", "level", "values", "log_time_ns"])
        else:
            df = pd.DataFrame(self.rows, columns=t.labels[1:] + ["log_time_ns", "publish_time_ns"],
                              index=pd.Index(self.index, dtype="int64", name="tick"))
            df = df.sort_index()
            df["publish_time_ns"] = df["publish_time_ns"].astype("int64")
        df.attrs.update(refused=self.refused, duplicates=self.duplicates)
        df["log_time_ns"] = df["log_time_ns"].astype("int64")
        return df


def read_frames(path: str, topics: Optional[Iterable[str]] = None,
                n_ticks: Optional[int] = None) -> Dict[str, pd.DataFrame]:
    """Read a recording into one DataFrame per contract topic (see the module docstring).

    Parameters
    ----------
    path : str
        Bag folder, MCAP file or ``.mcap.part``.
    topics : iterable of str, optional
        Frame names to read (e.g. ``["measurement"]``); default all.
    n_ticks : int, optional
        Ticks of the run: a row with a tick outside ``0 .. n_ticks - 1`` is refused.  Default:
        what the recorder wrote in its ``flywheel_hybrid.ros.run`` metadata record, else 2**53.

    Returns
    -------
    dict of str to pandas.DataFrame
        Frames keyed by topic name without the leading ``/`` (``measurement``,
        ``car2/measurement``, ``clock``, ``status``).
    """
    wanted = None if topics is None else {t.lstrip("/") for t in topics}
    tables: Dict[str, _Table] = {}
    factory = DecoderFactory()
    files = mcap_files(path)
    window = _run_ticks(files) if n_ticks is None else int(n_ticks)
    for file in files:
        decoders: dict = {}
        with open(file, "rb") as f:
            for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
                name = channel.topic.lstrip("/")
                if (wanted is not None and name not in wanted) or schema is None:
                    continue
                if name not in tables:
                    topic = ({contract.CLOCK.name: contract.CLOCK, contract.DIAGNOSTICS.name: contract.DIAGNOSTICS}
                             .get(channel.topic) or contract.BY_NAME.get(name.rsplit("/", 1)[-1]))
                    if topic is None:
                        continue
                    tables[name] = _Table(topic, window)
                if tables[name].topic in contract.CONTROL_TOPICS:
                    tables[name].add_control(message.data, message.log_time, message.publish_time)
                    continue
                if channel.id not in decoders:
                    decoders[channel.id] = factory.decoder_for(channel.message_encoding, schema)
                try:
                    ros_msg = decoders[channel.id](message.data)
                except Exception:       # noqa: BLE001 - recorded hostile bytes raise anything
                    tables[name].refused += 1
                    continue
                tables[name].add(ros_msg, message.log_time)
    return {name: t.frame() for name, t in tables.items()}


def chain_times_ms(frames: Dict[str, pd.DataFrame], ticks: Iterable[int]) -> Dict[int, Dict[str, float]]:
    """When each link of the control chain (:data:`CHAIN`) published tick k, in ms after the
    plant published measurement k (the writers' source timestamps): where a real-time tick's
    time went, hop by hop.  A tick or a link the recording lacks is left out.

    Parameters
    ----------
    frames : dict of str to pandas.DataFrame
        :func:`read_frames` of a recording.
    ticks : iterable of int
        The ticks to look at.
    """
    if "measurement" not in frames:
        return {}
    t0 = frames["measurement"]["publish_time_ns"]
    wanted = pd.Index(sorted({int(k) for k in ticks}), dtype="int64").intersection(t0.index)
    out: Dict[int, Dict[str, float]] = {int(k): {} for k in wanted}
    for name in CHAIN:
        df = frames.get(name)
        if df is None:
            continue
        common = wanted.intersection(df.index)
        # int64 differences first (the stamps are ~1.8e18 ns: as floats they would lose 256 ns)
        ms = (df.loc[common, "publish_time_ns"] - t0.loc[common]) / 1e6
        for k, v in ms.items():
            out[int(k)][name] = round(float(v), 3)
    return out


def export_frames(path: str, out_dir: str, fmt: str) -> List[str]:
    """Write every frame of a recording as ``<out_dir>/<topic>.csv`` or ``.parquet``.

    Parameters
    ----------
    path : str
        Bag folder, MCAP file or ``.mcap.part``.
    out_dir : str
        Output folder (created); a namespaced topic ``car2/measurement`` becomes
        ``car2_measurement``.
    fmt : {"csv", "parquet"}
        File format (parquet needs ``pyarrow``).

    Returns
    -------
    list of str
        The files written.
    """
    if fmt not in ("csv", "parquet"):
        raise ValueError(f"export format must be csv or parquet, got {fmt!r}")
    os.makedirs(out_dir, exist_ok=True)
    written = []
    for name, df in sorted(read_frames(path).items()):
        out = os.path.join(out_dir, name.replace("/", "_") + "." + fmt)
        keep_index = df.index.name == "tick"
        if fmt == "csv":
            df.to_csv(out, index=keep_index)
        else:
            df.to_parquet(out, index=keep_index)
        written.append(out)
    return written

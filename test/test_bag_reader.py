"""The recording reader: DataFrames per topic named by the contract, hostile rows left out and counted."""
import json
import math
import os

import pandas as pd
import pytest
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Float64MultiArray

from flywheel_hybrid.cli import main
from flywheel_hybrid.ros import contract
from flywheel_hybrid.ros.bag import RUN_METADATA, bag_paths, write_metadata
from flywheel_hybrid.ros.bag_reader import CHAIN, chain_times_ms, export_frames, mcap_files, read_frames
from flywheel_hybrid.ros.recording import McapRecorder

N = 12
PUBLISHED_NS = 1_797_000_000_000_000_000     # the writers' source timestamps of tick 0 (CLOCK_REALTIME)
BAD_PER_TOPIC = 5          # -inf tick, tick 1e12, wrong length, an out-of-range field, bytes that are no CDR array


def _valid(topic, k):
    """Tick k of a topic: every field inside its range, different per tick."""
    return [float(k)] + [f.lo + (f.hi - f.lo) * ((k + i) % 5) / 7.0 if math.isfinite(f.hi) else f.lo + k + i
                         for i, f in enumerate(topic.signal.FIELDS)]


@pytest.fixture
def recording(tmp_path):
    paths = bag_paths(str(tmp_path), "hybrid_test")
    os.makedirs(paths.bag_dir)
    rec = McapRecorder(paths.mcap, flush_period_s=None)
    for t in contract.CONTROL_TOPICS:
        rec.add_topic("/" + t.name, t.msg_type)
    rec.add_topic("/clock", contract.CLOCK_TYPE)
    rec.add_topic("/diagnostics", contract.DIAGNOSTICS_TYPE)
    rec.write_metadata(RUN_METADATA, {"n_ticks": N, "driveline": "hybrid"})        # as the recorder does
    now = 1_000_000
    for k in range(N):
        for i, t in enumerate(contract.CONTROL_TOPICS):
            now += 1000
            published = PUBLISHED_NS + k * 10_000_000 + i * 500_000 + (k == 3) * i * 2_000_000    # tick 3 slow
            rec.write("/" + t.name, serialize_message(Float64MultiArray(data=_valid(t, k))), now, published)
        c = Clock()
        c.clock.sec, c.clock.nanosec = k // 100, (k % 100) * 10_000_000
        rec.write("/clock", serialize_message(c), now)
    for t in contract.CONTROL_TOPICS:             # hostile input, as the recorder keeps it
        good = _valid(t, 3)
        out_of_range = list(good)
        out_of_range[1] = t.signal.FIELDS[0].lo - 1.0
        for values in ([-math.inf] + good[1:], [1e12] + good[1:], good + [0.0], out_of_range):
            rec.write("/" + t.name, serialize_message(Float64MultiArray(data=values)), now + 1)
        rec.write("/" + t.name, b"\x00\x01\x00\x00\x05", now + 2)
        rec.write("/" + t.name, serialize_message(Float64MultiArray(data=_valid(t, 5))), now + 3)   # a duplicate
    done = DiagnosticStatus(name="flywheel_hybrid/plant_simulator", message="done",
                            values=[KeyValue(key="state", value=json.dumps("done"))])
    other = DiagnosticStatus(name="another_package/thing", message="not ours")
    rec.write("/diagnostics", serialize_message(DiagnosticArray(status=[done, other])), now)
    rec.write("/diagnostics", b"\x07", now + 1)                                 # hostile bytes: refused
    rec.close()
    write_metadata(paths.bag_dir)
    return paths


def test_chain_times_are_each_links_publish_time_after_the_measurement(recording):
    frames = read_frames(recording.bag_dir)
    assert frames["pedals"].at[4, "publish_time_ns"] == PUBLISHED_NS + 40_000_000 + 500_000
    times = chain_times_ms(frames, [2, 3, N + 5])
    assert list(times) == [2, 3]                                        # a tick the recording lacks: left out
    assert times[2] == dict(zip(CHAIN, (0.0, 0.5, 1.0, 1.5, 2.0)))
    assert times[3] == dict(zip(CHAIN, (0.0, 2.5, 5.0, 7.5, 10.0)))     # the slow tick, hop by hop
    assert chain_times_ms({k: v for k, v in frames.items() if k != "measurement"}, [2]) == {}
    partial = chain_times_ms({k: frames[k] for k in ("measurement", "setpoints")}, [2])
    assert partial == {2: {"measurement": 0.0, "setpoints": 1.5}}


def test_frames_named_by_the_contract_indexed_by_tick(recording):
    frames = read_frames(recording.bag_dir)
    assert set(frames) == {t.name for t in contract.CONTROL_TOPICS} | {"clock", "diagnostics"}
    for t in contract.CONTROL_TOPICS:
        df = frames[t.name]
        assert list(df.columns) == t.labels[1:] + ["log_time_ns", "publish_time_ns"]
        assert df.index.name == "tick" and list(df.index) == list(range(N))
        assert df.index.dtype == "int64" and df["log_time_ns"].dtype == "int64"
        for k in (0, 5, N - 1):
            assert list(df.loc[k, t.labels[1:]]) == _valid(t, k)[1:]            # the first of tick 5 kept
        assert df.attrs == {"refused": BAD_PER_TOPIC, "duplicates": 1}
    short = read_frames(recording.bag_dir, ["pedals"], n_ticks=6)["pedals"]          # an explicit window
    assert list(short.index) == list(range(6)) and short.attrs["refused"] == BAD_PER_TOPIC + N - 6
    clock = frames["clock"]
    assert list(clock.columns) == ["clock_s", "log_time_ns"] and len(clock) == N
    assert clock["clock_s"].iloc[-1] == pytest.approx((N - 1) * 0.01)
    diag = frames["diagnostics"]
    assert diag["node"].iloc[0] == "plant_simulator" and diag["state"].iloc[0] == "done"
    assert json.loads(diag["values"].iloc[0]) == {"state": '"done"'}
    assert diag["node"].isna().iloc[1] and diag["state"].iloc[1] == "not ours"        # another package's
    assert diag.attrs["refused"] == 1


def test_sources_folder_file_part_and_topic_filter(recording, tmp_path):
    assert mcap_files(recording.bag_dir) == [recording.mcap]
    os.remove(recording.metadata)
    assert mcap_files(recording.bag_dir) == [recording.mcap]              # without metadata: the *.mcap
    only = read_frames(recording.mcap, topics=["/measurement", "pedals"])
    assert set(only) == {"measurement", "pedals"}
    # a killed recorder's .part, read as it is
    rec = McapRecorder(str(tmp_path / "k" / "k_0.mcap"), flush_period_s=None)
    rec.add_topic("/car2/measurement", contract.MSG_TYPE)
    rec.write("/car2/measurement", serialize_message(Float64MultiArray(data=_valid(contract.MEASUREMENT, 7))), 5)
    rec.flush()
    assert mcap_files(str(tmp_path / "k")) == [rec.part_path]
    df = read_frames(str(tmp_path / "k"))["car2/measurement"]
    assert list(df.index) == [7]
    rec.close()
    with pytest.raises(FileNotFoundError):
        mcap_files(str(tmp_path / "nothing"))
    os.makedirs(tmp_path / "empty")
    with pytest.raises(FileNotFoundError):
        mcap_files(str(tmp_path / "empty"))


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_export_round_trip(recording, tmp_path, fmt):
    out = tmp_path / fmt
    files = export_frames(recording.bag_dir, str(out), fmt)
    assert sorted(os.path.basename(f) for f in files) == sorted(
        f"{n}.{fmt}" for n in [t.name for t in contract.CONTROL_TOPICS] + ["clock", "diagnostics"])
    frames = read_frames(recording.bag_dir)
    path = str(out / f"measurement.{fmt}")
    back = pd.read_csv(path, index_col="tick") if fmt == "csv" else pd.read_parquet(path)
    pd.testing.assert_frame_equal(back, frames["measurement"], check_dtype=False, check_index_type=False)
    with pytest.raises(ValueError, match="csv or parquet"):
        export_frames(recording.bag_dir, str(out), "xlsx")


def test_cli_export(recording, tmp_path, capsys):
    assert main(["export", recording.bag_dir, "--csv", str(tmp_path / "x")]) == 0
    assert "measurement.csv" in capsys.readouterr().out
    assert pd.read_csv(tmp_path / "x" / "pedals.csv", index_col="tick").shape == (N, 4)  # + log, publish time
    assert main(["export", str(tmp_path / "missing"), "--parquet", str(tmp_path / "y")]) == 1

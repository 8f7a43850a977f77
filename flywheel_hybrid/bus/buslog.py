"""Bus logs in the standard formats of python-can (Vector ASC or BLF), and their replay (ROS-free).

The bridge logs every frame it sends and receives beside the MCAP
(``<record_dir>/<driveline>_<cycle>_bus.asc``); the ECU simulator can log its side too
(``--bus-log``).  :func:`replay` plays a log back onto a bus with its recorded timing (or as
fast as possible), optionally only the frames of some ids, e.g. only the ECU's measurement
frames, so a vehicle_bus_bridge (and the graph behind it) receives a recorded drive.

``python -m flywheel_hybrid.bus.buslog FILE [--ids 0x200-0x204,0x7f0] [--fast] [--interface ...
--channel ... --serve-bus]`` replays from the command line.
"""
from __future__ import annotations

import argparse
import sys
import threading
import time

import can

from flywheel_hybrid.bus.transport import BusPort, open_port

SUFFIX = {"asc": ".asc", "blf": ".blf"}


class BusLog:
    """Writes frames to an ASC or BLF file (by the file's suffix); ``log(msg, rx)`` per frame.

    Safe to call from several threads (the bridge logs what it sends from its ROS thread and what it
    receives from its bus thread): python-can's writers are not, and two threads writing one ASC
    file at once interleave their lines into frames that cannot be read back.
    """

    def __init__(self, path: str):
        self.path = path
        self.writer = can.Logger(path)
        self.count = 0
        self._lock = threading.Lock()

    def log(self, msg: can.Message, rx: bool) -> None:
        """Log one frame (``rx``: received, else sent by this process)."""
        msg.is_rx = rx
        with self._lock:
            self.writer.on_message_received(msg)
            self.count += 1

    def close(self) -> None:
        """Flush and close the file."""
        with self._lock:
            self.writer.stop()


def read(path: str) -> list[can.Message]:
    """Every frame of an ASC or BLF log, in file order."""
    with can.LogReader(path) as reader:
        return [m for m in reader if not m.is_error_frame]


def parse_ids(text: str) -> set[int] | None:
    """``"0x200-0x204,0x7f0"`` -> the set of ids; empty text -> None (all ids)."""
    if not text:
        return None
    out: set[int] = set()
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out |= set(range(int(lo, 0), int(hi or lo, 0) + 1))
    return out


def replay(path: str, port: BusPort, ids: set[int] | None = None, realtime: bool = True) -> int:
    """Send the frames of a log onto ``port`` (only ``ids`` when given); returns how many were sent.

    ``realtime`` keeps the recorded gaps between frames (python-can ``MessageSync``); else
    the frames go out back to back.
    """
    sent = 0
    with can.LogReader(path) as reader:
        source = can.MessageSync(reader, timestamps=True) if realtime else reader
        for msg in source:
            if msg.is_error_frame or (ids is not None and msg.arbitration_id not in ids):
                continue
            port.send(msg.arbitration_id, bytes(msg.data))
            sent += 1
    return sent


def main(argv=None) -> int:
    """Command line: replay a bus log onto a bus."""
    ap = argparse.ArgumentParser(prog="python -m flywheel_hybrid.bus.buslog", description=__doc__.splitlines()[0])
    ap.add_argument("log", help="ASC or BLF file")
    ap.add_argument("--ids", default="", help="only these frame ids, e.g. 0x200-0x204,0x7f0")
    ap.add_argument("--fast", action="store_true", help="no recorded timing: frames back to back")
    ap.add_argument("--interface", default="udp_multicast", help="python-can interface (as bus_interface)")
    ap.add_argument("--channel", default="[ff01::4648:1]:47100", help="python-can channel (as bus_channel)")
    ap.add_argument("--bitrate", type=int, default=500000)
    ap.add_argument("--serve-bus", action="store_true",
                    help="own the bus: serve the loopback hub of 'remote' at --channel, wait for a peer")
    ap.add_argument("--wait-peer-s", type=float, default=10.0, help="with --serve-bus: wait for a client")
    ap.add_argument("--linger-s", type=float, default=1.0,
                    help="with --serve-bus: keep the hub up this long after the last frame (delivery)")
    a = ap.parse_args(argv)
    port = open_port(a.interface, a.channel, a.bitrate, serve=a.serve_bus)
    try:
        t0 = time.monotonic()
        while a.serve_bus and not port.peers() and time.monotonic() - t0 < a.wait_peer_s:
            time.sleep(0.05)
        n = replay(a.log, port, parse_ids(a.ids), realtime=not a.fast)
        print(f"replayed {n} frames from {a.log}", file=sys.stderr)
        if a.serve_bus:
            time.sleep(a.linger_s)
    finally:
        port.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""One end of the vehicle bus: send this side's frame set, receive and check the other's (ROS-free).

The ECU simulator and the vehicle_bus_bridge node each hold a :class:`Link`: it encodes a
record into its E2E-protected frames and sends them, receives frames through the E2E
receiver (``flywheel_hybrid.bus.e2e``) into complete, decoded sets, logs every frame sent and
received (``flywheel_hybrid.bus.buslog``) and reassembles the ECU's results transfer.  Times
are ``time.monotonic()`` of this process, taken when python-can hands over the frame.
"""
from __future__ import annotations

import json
import time

from flywheel_hybrid.bus import isotp
from flywheel_hybrid.bus.buslog import BusLog
from flywheel_hybrid.bus.codec import FrameSet
from flywheel_hybrid.bus.transport import BusPort


RESULTS_BLOCK = 32              # results transfer: frames per block (ISO 15765-2 block size BS) ...
RESULTS_BLOCK_GAP_S = 0.001     # ... and the pause between blocks (assumed; 360 frames take ~11 ms)


class Link:
    """Bus end: ``send(tick, record)`` out, ``poll``/``wait_set`` in.

    Parameters
    ----------
    port : BusPort
        The attachment to the bus.
    tx, rx : FrameSet
        The frame set this end sends and the one it receives.
    lost_after : int
        ``bus_lost_after_cycles``.
    max_age_s : float
        Oldest frame age accepted [s].
    results_id : int
        Id of the results transfer frames.
    log : BusLog, optional
        Bus log that gets every frame.
    """

    def __init__(self, port: BusPort, tx: FrameSet, rx: FrameSet, lost_after: int, max_age_s: float,
                 results_id: int, log: BusLog | None = None):
        self.port, self.tx, self.rx_set = port, tx, rx
        self.rx = rx.receiver(lost_after, max_age_s)
        self.stats = self.rx.stats
        self.results_id = results_id
        self.log = log
        self.results = None          # the results document of the other end, once transferred
        self.idle = False            # the last poll found no frame waiting
        self.bus_errors = 0          # receive errors of the interface (e.g. the hub went away)
        self.last_error = None
        self._isotp = isotp.Reassembler()

    def counters(self) -> dict:
        """This end's ``bus`` block: the E2E receiver's counters and the port's (``echoes``: own
        frames dropped on receipt, ``undecodable``: datagrams on the group that are no frame)."""
        return dict(self.stats.as_dict(), echoes=self.port.echoes, undecodable=self.port.undecodable)

    def send(self, tick: int, sig) -> list[tuple[int, bytes]]:
        """Send ``sig``'s frames for ``tick``; returns them."""
        frames = self.tx.encode(tick, sig)
        self._out(frames)
        return frames

    def send_results(self, doc: dict) -> None:
        """Send a JSON document as one ISO 15765-2 transfer, in blocks of ``RESULTS_BLOCK`` frames
        ``RESULTS_BLOCK_GAP_S`` apart (as a receiver's flow control would ask; a 2.5 kB results
        document is 360 frames, more than a datagram bus's default receive buffer holds at once)."""
        payload = json.dumps(doc, allow_nan=False, separators=(",", ":")).encode()
        frames = [(self.results_id, data) for data in isotp.segments(payload)]
        for i in range(0, len(frames), RESULTS_BLOCK):
            if i:
                time.sleep(RESULTS_BLOCK_GAP_S)
            self._out(frames[i:i + RESULTS_BLOCK])

    def _out(self, frames: list[tuple[int, bytes]]) -> None:
        # the whole set goes on the bus first, then into the log (logging is off the latency path)
        sent = [self.port.send(fid, data) for fid, data in frames]
        self.stats.frames_tx += len(sent)
        if self.log is not None:
            for msg in sent:
                self.log.log(msg, rx=False)

    def poll(self, timeout_s: float):
        """Wait up to ``timeout_s`` for one frame; ``(tick, record)`` when it completes a set."""
        try:
            msg = self.port.recv(max(0.0, timeout_s))
        except Exception as e:        # noqa: BLE001 - a broken bus is silence to the E2E checks
            self.bus_errors += 1
            self.last_error = repr(e)
            time.sleep(max(0.0, timeout_s))
            msg = None
        self.idle = msg is None
        if msg is None:
            return None
        rx_s = time.monotonic()
        if self.log is not None:
            self.log.log(msg, rx=True)
        data = bytes(msg.data)
        if msg.arbitration_id == self.results_id:
            self.stats.frames_rx += 1
            payload = self._isotp.push(data)
            if payload is not None:
                self.results = json.loads(payload)
            return None
        got = self.rx.push(msg.arbitration_id, data, rx_s)
        return None if got is None else self.rx_set.decode(got[1])

    def wait_set(self, deadline_s: float, stop=lambda: False):
        """Receive until a complete set arrives (returned) or ``deadline_s`` (monotonic) has passed
        and no frame is waiting (None): frames queued while this process was late still count."""
        while not stop():
            left = deadline_s - time.monotonic()
            got = self.poll(min(max(left, 0.0), 0.1))
            if got is not None:
                return got
            if left <= 0.0 and self.idle:
                return None
        return None

    def close(self) -> None:
        """Close the bus log and leave the bus."""
        try:
            if self.log is not None:
                self.log.close()
        finally:
            self.port.close()

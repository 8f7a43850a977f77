"""The recorder's books, ROS-free: which ticks arrived per topic, what was refused, latencies.

:func:`decode_control` is the single decode path for a control topic's raw CDR bytes (the
recorder's :meth:`RecordBook.take`, the offline reader and the live view use it): it
returns the decoded ``(tick, values)`` of a valid message or raises
:class:`~flywheel_hybrid.ros.contract.ContractError`, whatever bytes arrive.  Valid means:
a well-formed CDR ``Float64MultiArray`` (:mod:`flywheel_hybrid.ros.cdr`), the topic's array
length, a tick that is an integer inside the run's window ``0 .. n_ticks - 1`` (so a NaN,
infinite, negative, fractional or far-future tick is refused before any conversion), and
fields the contract accepts: length, tick and fields are checked by
:func:`flywheel_hybrid.ros.contract.decode`, the nodes' own check.  Only accepted
messages enter the books, so a forged tick cannot inflate the expected message count and the
books stay bounded by the run's length.
"""
from __future__ import annotations

from flywheel_hybrid.ros import contract
from flywheel_hybrid.ros.cdr import CdrError, decode_float64_multiarray_cdr

__all__ = ["RecordBook", "decode_control"]

_TIMED = (contract.PEDALS.name, contract.SETPOINTS.name)     # pedal-to-setpoint latency ends


def decode_control(topic: contract.Topic, data, n_ticks: int) -> tuple[int, list[float]]:
    """The one decode path for a control topic's raw CDR bytes: valid ``(tick, values)`` or a refusal.

    Parameters
    ----------
    topic : contract.Topic
        One of ``contract.CONTROL_TOPICS``.
    data : bytes-like
        The raw CDR message.
    n_ticks : int
        Ticks of the run: the tick must be an integer in ``0 .. n_ticks - 1``.

    Returns
    -------
    tuple of (int, list of float)
        The tick and the array's values (tick first).

    Raises
    ------
    contract.ContractError
        Undecodable CDR, wrong length, a tick outside the window (NaN, infinite, negative,
        fractional, too far), or a field the contract refuses.
    """
    try:
        values = decode_float64_multiarray_cdr(data)
    except CdrError as e:
        raise contract.ContractError(f"{topic.name}: undecodable CDR: {e}") from None
    tick, _ = contract.decode(topic, values)          # the nodes' check: length, tick, fields
    if tick >= n_ticks:
        raise contract.ContractError(f"{topic.name}: tick {tick} is not an integer in [0, {n_ticks})")
    return tick, values


class RecordBook:
    """Per-topic tick sets, receive times of pedals and setpoints, and the run's summary.

    Parameters
    ----------
    n_ticks : int
        Ticks of the run (the plant publishes ticks ``0 .. n_ticks - 1``).
    """

    def __init__(self, n_ticks: int):
        self.n_ticks = int(n_ticks)
        self.ticks: dict[str, set[int]] = {t.name: set() for t in contract.CONTROL_TOPICS}
        self.stamp_ns: dict[str, dict[int, int]] = {name: {} for name in _TIMED}

    def take(self, topic: contract.Topic, data, stamp_ns: int) -> tuple[int, list[float]]:
        """Decode (:func:`decode_control`: same ``topic``, ``data``, return value and refusals) and
        book one raw message of a control topic published at ``stamp_ns`` [ns] (the recorder passes
        the writer's source timestamp); a refused message books nothing."""
        tick, values = decode_control(topic, data, self.n_ticks)
        self.ticks[topic.name].add(tick)
        timed = self.stamp_ns.get(topic.name)
        if timed is not None:
            timed[tick] = int(stamp_ns)
        return tick, values

    def expected(self) -> int:
        """Messages expected per control topic: ticks 0 .. the newest measurement tick."""
        meas = self.ticks[contract.MEASUREMENT.name]
        return (max(meas) + 1) if meas else 0

    def complete(self) -> bool:
        """True when every control topic has every expected tick."""
        n = self.expected()
        return all(len(v) >= n for v in self.ticks.values())

    def received(self) -> int:
        """Accepted messages over all control topics (distinct ticks)."""
        return sum(len(v) for v in self.ticks.values())

    def summary(self) -> dict:
        """Counts, missing messages and the pedal-to-setpoint latency (when both were timed).

        Returns
        -------
        dict
            ``expected_per_topic``, ``counts``, ``missing``, ``missing_total`` and, if any
            tick has both, ``pedal_to_setpoint_latency_ms`` (p50, p99, max, n).
        """
        expected = self.expected()
        counts = {k: len(v) for k, v in self.ticks.items()}
        missing = {k: max(0, expected - n) for k, n in counts.items()}
        out = {"expected_per_topic": expected, "counts": counts, "missing": missing,
               "missing_total": sum(missing.values())}
        ped, sp = (self.stamp_ns[n] for n in _TIMED)
        lat = sorted((sp[k] - t) * 1e-6 for k, t in ped.items() if k in sp)
        if lat:
            out["pedal_to_setpoint_latency_ms"] = {"p50": lat[len(lat) // 2], "p99": lat[int(0.99 * (len(lat) - 1))],
                                                   "max": lat[-1], "n": len(lat)}
        return out

"""Drive cycles: the shipped regulatory traces and user CSV files (ROS-free).

Shipped cycles (1 Hz, ``t_s,v_mps``) live in ``flywheel_hybrid/data/cycles/`` with their
sources in ``SOURCES.md`` there (UNECE R83 / Directive 91/441/EEC for ECE-15 and NEDC,
40 CFR 86/600 for UDDS, HWFET, US06, UN GTR 15 for WLTC class 3b).  Between samples the
speed is interpolated linearly, as the regulations prescribe.
"""
from __future__ import annotations

import csv
import importlib.resources
import math
import os
from dataclasses import dataclass, field

# found through the package, not this module's __file__: in the compiled core that is not the source path
CYCLE_DIR = os.path.join(str(importlib.resources.files("flywheel_hybrid")), "data", "cycles")
SHIPPED = ("ece15", "nedc", "udds", "hwfet", "us06", "wltc_class3b")


class CycleError(ValueError):
    """A drive cycle could not be loaded; the message names the file, line and reason."""


@dataclass(frozen=True)
class Cycle:
    """A speed trace.

    Attributes
    ----------
    name : str
        Cycle name (file stem).
    t_s : tuple of float
        Strictly increasing sample times, starting at 0 [s].
    v_mps : tuple of float
        Speeds at the samples, >= 0 [m/s].
    """

    name: str
    t_s: tuple[float, ...]
    v_mps: tuple[float, ...]
    # derived in __post_init__ (not part of the value: no init, repr or compare)
    _uniform_1hz: bool = field(init=False, repr=False, compare=False)
    _t_first: float = field(init=False, repr=False, compare=False)
    _t_last: float = field(init=False, repr=False, compare=False)
    _dt: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _dv: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _unit_grid: bool = field(init=False, repr=False, compare=False)

    @property
    def duration_s(self) -> float:
        """Length of the cycle [s]."""
        return self.t_s[-1]

    @property
    def distance_m(self) -> float:
        """Distance of the trace (trapezoidal, exact for linear interpolation) [m]."""
        t, v = self.t_s, self.v_mps
        return sum(0.5 * (v[i] + v[i + 1]) * (t[i + 1] - t[i]) for i in range(len(t) - 1))

    def speed(self, t: float) -> float:
        """Trace speed at time ``t`` [m/s], linear between samples, 0 outside."""
        if t <= self._t_first:
            return self.v_mps[0]
        if t >= self._t_last:
            return self.v_mps[-1]
        if self._unit_grid:
            # t_s is exactly 0, 1, 2, ...: the general lines below reduce to this exactly
            # (t_s[i] == i, the divisor is 1.0 and t_s[i + 1] > t always holds)
            i = int(t)
            return self.v_mps[i] + (t - i) * self._dv[i]
        ts = self.t_s
        # 1 Hz traces: direct index, fall back to a short search for other spacings
        # (t > t_s[0] here, so int() truncates to the sample at or below t)
        i = int(t - self._t_first) if self._uniform_1hz else _search(ts, t)
        if ts[i + 1] < t:
            i = _search(ts, t)
        f = (t - ts[i]) / self._dt[i]
        return self.v_mps[i] + f * self._dv[i]

    def __reduce__(self):
        """Pickled as its value (Dask ships cycles to its workers); the derived fields are made again."""
        return (Cycle, (self.name, self.t_s, self.v_mps))

    def __post_init__(self):
        t, v = self.t_s, self.v_mps
        # 1 s spacing throughout (a count of samples that matches the duration is not enough:
        # 0, 1, 2.5 has three samples over 2.5 s, and speed() would index past the end)
        uniform = all(b - a == 1.0 for a, b in zip(t, t[1:]))
        object.__setattr__(self, "_uniform_1hz", uniform)
        # cached for speed(), which runs several times per control tick: the end times and
        # the per-interval differences (the same floats speed() used to compute each call)
        object.__setattr__(self, "_t_first", t[0])
        object.__setattr__(self, "_t_last", t[-1])
        object.__setattr__(self, "_dt", tuple(t[i + 1] - t[i] for i in range(len(t) - 1)))
        object.__setattr__(self, "_dv", tuple(v[i + 1] - v[i] for i in range(len(v) - 1)))
        object.__setattr__(self, "_unit_grid", all(x == i for i, x in enumerate(t)))


def _search(ts: tuple[float, ...], t: float) -> int:
    lo, hi = 0, len(ts) - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ts[mid] <= t:
            lo = mid
        else:
            hi = mid
    return lo


def load_cycle(name_or_path: str) -> Cycle:
    """Load a shipped cycle by name or a CSV file with header ``t_s,v_mps``.

    Raises
    ------
    CycleError
        Unknown name, unreadable file, wrong header (a UTF-8 byte-order mark before it is
        accepted), non-numeric, non-finite or negative values, non-increasing time, fewer
        than two samples, a time axis not starting at 0, or a speed that is 0 throughout.
    """
    if name_or_path in SHIPPED:
        path = os.path.join(CYCLE_DIR, name_or_path + ".csv")
    else:
        path = name_or_path
        if not os.path.isfile(path):
            raise CycleError(f"cycle '{name_or_path}': neither a shipped cycle {list(SHIPPED)}"
                             " nor a readable CSV file")
    name = os.path.splitext(os.path.basename(path))[0]
    ts: list[float] = []
    vs: list[float] = []
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:      # -sig: a BOM is not part of the header
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise CycleError(f"cycle file {path}: cannot read: {e}") from None
    if not rows or [c.strip() for c in rows[0]] != ["t_s", "v_mps"]:
        raise CycleError(f"cycle file {path}: line 1 must be the header 't_s,v_mps'")
    for n, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != 2:
            raise CycleError(f"cycle file {path}: line {n}: expected 2 columns, got {len(row)}")
        try:
            t, v = float(row[0]), float(row[1])
        except ValueError:
            raise CycleError(f"cycle file {path}: line {n}: not a number: {row!r}") from None
        if not (math.isfinite(t) and math.isfinite(v)):
            raise CycleError(f"cycle file {path}: line {n}: value is not finite")
        if v < 0:
            raise CycleError(f"cycle file {path}: line {n}: negative speed {v}")
        if ts and t <= ts[-1]:
            raise CycleError(f"cycle file {path}: line {n}: time {t} does not increase")
        ts.append(t)
        vs.append(v)
    if len(ts) < 2:
        raise CycleError(f"cycle file {path}: needs at least two samples")
    if ts[0] != 0.0:
        raise CycleError(f"cycle file {path}: time must start at 0 s, starts at {ts[0]}")
    if max(vs) <= 0.0:
        raise CycleError(f"cycle file {path}: the speed is 0 throughout (no distance to drive)")
    return Cycle(name, tuple(ts), tuple(vs))

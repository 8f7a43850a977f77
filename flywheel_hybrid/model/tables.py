"""Fast scalar look-up tables on evenly spaced grids (ROS-free).

The control loop runs at 100 Hz for thousands of ticks in Python, so look-ups are plain
float arithmetic (no bisection, no numpy scalars).  Out-of-table inputs are clamped to the
table edge: the edge value is held, which every caller documents.
"""
from __future__ import annotations

from typing import Sequence

# The differences ``y[i + 1] - y[i]`` are precomputed once (``dy``/``dz``), which gives the very
# same floats as computing them per look-up.


class Table1D:
    """Linear interpolation ``y(x)`` on an evenly spaced grid, edge values held outside.

    Parameters
    ----------
    x : sequence of float
        Evenly spaced, increasing breakpoints (at least 2).
    y : sequence of float
        Values at the breakpoints, same length.
    """

    __slots__ = ("x0", "dx", "inv_dx", "n", "n1", "y", "dy", "x_last")

    def __init__(self, x: Sequence[float], y: Sequence[float]):
        if len(x) != len(y) or len(x) < 2:
            raise ValueError("Table1D needs equal-length x and y with at least 2 points")
        self.x0 = float(x[0])
        self.dx = (float(x[-1]) - self.x0) / (len(x) - 1)
        if self.dx <= 0:
            raise ValueError("Table1D breakpoints must increase")
        self.inv_dx = 1.0 / self.dx
        self.n = len(x)
        self.x_last = float(x[-1])
        self.n1 = self.n - 1
        self.y = [float(v) for v in y]
        self.dy = [self.y[i + 1] - self.y[i] for i in range(self.n1)]

    def __call__(self, x: float) -> float:
        """``y(x)``: a table passes where a function of ``x`` is expected (:meth:`at`)."""
        return self.at(x)

    def at(self, x: float) -> float:
        """``y(x)`` (the compiled core calls a method natively, an object's ``__call__`` through Python)."""
        u = (x - self.x0) * self.inv_dx
        if u <= 0.0:
            return self.y[0]
        n1 = self.n1
        if u >= n1:
            return self.y[n1]
        i = int(u)
        return self.y[i] + (u - i) * self.dy[i]


class Table2D:
    """Bilinear interpolation ``z(x, y)`` on an evenly spaced grid, edges held outside.

    Parameters
    ----------
    x, y : sequence of float
        Evenly spaced, increasing breakpoints of the rows and columns.
    z : sequence of float
        Values, row-major: ``z[i * len(y) + j]`` belongs to ``(x[i], y[j])``.
    """

    __slots__ = ("x0", "inv_dx", "nx", "y0", "inv_dy", "ny", "z", "dz", "nx1", "ny1")

    def __init__(self, x: Sequence[float], y: Sequence[float], z: Sequence[float]):
        if len(z) != len(x) * len(y) or len(x) < 2 or len(y) < 2:
            raise ValueError("Table2D needs len(z) == len(x) * len(y) and >= 2 breakpoints each")
        self.x0 = float(x[0])
        self.inv_dx = (len(x) - 1) / (float(x[-1]) - self.x0)
        self.nx = len(x)
        self.y0 = float(y[0])
        self.inv_dy = (len(y) - 1) / (float(y[-1]) - self.y0)
        self.ny = len(y)
        self.z = [[float(z[i * len(y) + j]) for j in range(len(y))] for i in range(len(x))]
        self.dz = [[row[j + 1] - row[j] for j in range(len(y) - 1)] for row in self.z]
        self.nx1 = self.nx - 1
        self.ny1 = self.ny - 1

    def __call__(self, x: float, y: float) -> float:
        """``z(x, y)``: a table passes where a function of ``x, y`` is expected (:meth:`at`)."""
        return self.at(x, y)

    def at(self, x: float, y: float) -> float:
        """``z(x, y)`` (the compiled core calls a method natively, an object's ``__call__`` through Python)."""
        u = (x - self.x0) * self.inv_dx
        nx1 = self.nx1
        if u <= 0.0:
            i, fu = 0, 0.0
        elif u >= nx1:
            i, fu = nx1 - 1, 1.0
        else:
            i = int(u)
            fu = u - i
        v = (y - self.y0) * self.inv_dy
        ny1 = self.ny1
        if v <= 0.0:
            j, fv = 0, 0.0
        elif v >= ny1:
            j, fv = ny1 - 1, 1.0
        else:
            j = int(v)
            fv = v - j
        z, dz = self.z, self.dz
        a = z[i][j] + fv * dz[i][j]
        b = z[i + 1][j] + fv * dz[i + 1][j]
        return a + fu * (b - a)

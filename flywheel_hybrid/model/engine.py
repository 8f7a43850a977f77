"""Engine fuel map and the optimal-efficiency curve Gamma derived from it (ROS-free).

The map (``config/engine_map.yaml``) gives the fuel rate over speed x brake torque, the
full-load torque and the motoring friction torque per speed.  From it this module
derives, never types in:

- the optimal operating point for every engine power (seed Fig. 3): ``w*(P), T*(P)``;
- the curve ``Gamma(w)`` (eq. 9) through those points, as a speed-indexed table;
- the best speed range ``Delta w_e``: where the BSFC along Gamma is within
  ``engine_best_range_bsfc_tolerance`` of its minimum.

Out-of-table behaviour: speeds outside the map hold the edge row; torques above full load
are clipped by the plant before the look-up.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flywheel_hybrid.model.tables import Table1D, Table2D


@dataclass(frozen=True)
class OptimalLine:
    """Derived optimal line of an engine map.

    Attributes
    ----------
    power_w : ndarray
        Engine power grid [W].
    speed_rad_s, torque_nm : ndarray
        Fuel-optimal speed [rad/s] and torque [Nm] for each power.
    bsfc_g_kwh : ndarray
        BSFC at those points [g/kWh].
    best_range_rad_s : tuple of float
        (low, high) speed of the best range [rad/s].
    min_bsfc_g_kwh : float
        Minimum BSFC on the line [g/kWh].
    """

    power_w: np.ndarray
    speed_rad_s: np.ndarray
    torque_nm: np.ndarray
    bsfc_g_kwh: np.ndarray
    best_range_rad_s: tuple[float, float]
    min_bsfc_g_kwh: float


class EngineMap:
    """Fuel rate, full load and friction of the engine, plus the derived Gamma.

    Parameters
    ----------
    p : flywheel_hybrid.params.Params
        Parameter set (engine_map_*, engine_full_load_torque_nm, engine_friction_torque_nm,
        fuel_map_scale, engine_idle_fuel_g_s, engine_best_range_bsfc_tolerance).
    """

    def __init__(self, p):
        speeds = p.engine_map_speed_rad_s
        scale = p.fuel_map_scale
        self._fuel = Table2D(speeds, p.engine_map_torque_nm, [scale * v for v in p.engine_map_fuel_g_s])
        self.full_load = Table1D(speeds, p.engine_full_load_torque_nm)
        self.friction = Table1D(speeds, p.engine_friction_torque_nm)
        self.idle_fuel_g_s = p.engine_idle_fuel_g_s
        self.speed_min_rad_s = float(speeds[0])
        self.speed_max_rad_s = float(speeds[-1])
        self.line = self._derive_line(p.engine_best_range_bsfc_tolerance)
        # Gamma(w) on an even speed grid through the optimal points (eq. 9).
        w = self.line.speed_rad_s
        t = self.line.torque_nm
        grid = np.linspace(self.speed_min_rad_s, self.speed_max_rad_s, 141)
        gamma = np.interp(grid, w, t)
        below = grid < w[0]
        gamma[below] = [self.full_load(x) * t[0] / self.full_load(w[0]) for x in grid[below]]
        self.gamma = Table1D(grid, gamma)
        # w*(P): fuel-optimal speed for a power (direct driveline, eq. 10 with J_f = 0).
        self.optimal_speed_for_power = Table1D(self.line.power_w, w)

    def fuel_g_s(self, speed_rad_s: float, torque_nm: float) -> float:
        """Fuel rate of the running engine [g/s], never below the idle fuel.

        Parameters
        ----------
        speed_rad_s : float
            Engine speed [rad/s].
        torque_nm : float
            Brake torque, 0 .. full load [Nm].
        """
        f = self._fuel(speed_rad_s, torque_nm)
        return f if f > self.idle_fuel_g_s else self.idle_fuel_g_s

    def _derive_line(self, tol: float) -> OptimalLine:
        ws = np.linspace(self.speed_min_rad_s, self.speed_max_rad_s, 561)
        tmax = np.array([self.full_load(x) for x in ws])
        pmax = float(np.max(ws * tmax))
        powers = np.linspace(1000.0, 0.98 * pmax, 160)
        best_w, best_t, bsfc = [], [], []
        fuel_tab = np.array(self._fuel.z)
        sp = np.linspace(self._fuel.x0, self._fuel.x0 + (self._fuel.nx - 1) / self._fuel.inv_dx, self._fuel.nx)
        tg = np.linspace(self._fuel.y0, self._fuel.y0 + (self._fuel.ny - 1) / self._fuel.inv_dy, self._fuel.ny)
        for pw in powers:
            tq = pw / ws
            ok = tq <= tmax
            fuel = _bilinear(sp, tg, fuel_tab, ws, tq)
            fuel[~ok] = np.inf
            k = int(np.argmin(fuel))
            best_w.append(ws[k])
            best_t.append(tq[k])
            bsfc.append(fuel[k] / pw * 3.6e6)
        best_w = np.maximum.accumulate(np.array(best_w))   # the line is monotone in speed
        best_t = powers / best_w
        bsfc = np.array([self._fuel(w, t) / p * 3.6e6 for w, t, p in zip(best_w, best_t, powers)])
        bmin = float(np.min(bsfc))
        inside = np.nonzero(bsfc <= (1.0 + tol) * bmin)[0]
        lo, hi = float(best_w[inside[0]]), float(best_w[inside[-1]])
        return OptimalLine(powers, best_w, best_t, bsfc, (lo, hi), bmin)


def _bilinear(x, y, z, xq, yq):
    """Vectorised bilinear look-up on an even grid, edges held (same rule as Table2D)."""
    u = np.clip((xq - x[0]) / (x[1] - x[0]), 0.0, len(x) - 1.0)
    v = np.clip((yq - y[0]) / (y[1] - y[0]), 0.0, len(y) - 1.0)
    i = np.minimum(u.astype(int), len(x) - 2)
    j = np.minimum(v.astype(int), len(y) - 2)
    fu, fv = u - i, v - j
    a = z[i, j] + fv * (z[i, j + 1] - z[i, j])
    b = z[i + 1, j] + fv * (z[i + 1, j + 1] - z[i + 1, j])
    return a + fu * (b - a)

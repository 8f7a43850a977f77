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

from flywheel_hybrid.model.param_types import ParamSet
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


#: the parameters an :class:`EngineMap` is built from (its cache key, :meth:`EngineMap.shared`)
MAP_PARAMETERS = ("engine_map_speed_rad_s", "engine_map_torque_nm", "engine_map_fuel_g_s",
                  "engine_full_load_torque_nm", "engine_friction_torque_nm", "fuel_map_scale",
                  "engine_idle_fuel_g_s", "engine_best_range_bsfc_tolerance")
_SHARED: dict = {}
_SHARED_MAX = 16


class EngineMap:
    """Fuel rate, full load and friction of the engine, plus the derived Gamma.

    An EngineMap is not changed after it is built, so one instance can serve any number of
    runs with the same map: :meth:`shared` keeps the last few by their parameter values.

    Parameters
    ----------
    p : flywheel_hybrid.params.Params
        Parameter set (:data:`MAP_PARAMETERS`).
    """

    @classmethod
    def shared(cls, p: ParamSet) -> "EngineMap":
        """The map for ``p``, derived once per distinct set of :data:`MAP_PARAMETERS` values.

        Deriving Gamma and the best range costs about 10 ms; a parameter sweep that leaves the
        engine alone (flywheel size, ratios, strategy, cycles) pays it once.
        """
        key = tuple(tuple(v) if isinstance(v, (list, tuple)) else v
                    for v in (getattr(p, k) for k in MAP_PARAMETERS))
        engine = _SHARED.get(key)
        if engine is None:
            if len(_SHARED) >= _SHARED_MAX:
                _SHARED.pop(next(iter(_SHARED)))
            engine = _SHARED[key] = cls(p)
        return engine

    def __init__(self, p: ParamSet):
        speeds = p.engine_map_speed_rad_s
        scale = p.fuel_map_scale
        self._fuel = Table2D(speeds, p.engine_map_torque_nm, [scale * v for v in p.engine_map_fuel_g_s])
        self.full_load = Table1D(speeds, p.engine_full_load_torque_nm)
        self.friction = Table1D(speeds, p.engine_friction_torque_nm)
        self.idle_fuel_g_s = p.engine_idle_fuel_g_s
        self.speed_min_rad_s = float(speeds[0])
        self.speed_max_rad_s = float(speeds[-1])
        self.line = self._derive_line(p.engine_best_range_bsfc_tolerance)
        self.gamma = Table1D(self.line.speed_rad_s.tolist(), self.line.torque_nm.tolist())
        # w*(P): fuel-optimal speed for a power (direct driveline, eq. 10 with J_f = 0).
        p_even = np.linspace(self.line.power_w[0], self.line.power_w[-1], 281)
        self.optimal_speed_for_power = Table1D(p_even.tolist(), np.interp(p_even, self.line.power_w,
                                                                          self.line.speed_rad_s).tolist())

    def fuel_g_s(self, speed_rad_s: float, torque_nm: float) -> float:
        """Fuel rate of the running engine [g/s], never below the idle fuel.

        Parameters
        ----------
        speed_rad_s : float
            Engine speed [rad/s].
        torque_nm : float
            Brake torque, 0 .. full load [Nm].
        """
        return max(self.idle_fuel_g_s, self._fuel.at(speed_rad_s, torque_nm))

    def _derive_line(self, tol: float) -> OptimalLine:
        """Fuel-optimal point of every power, smoothed into Gamma(w), and the best range.

        The iso-power optimum of a bilinear map sits on the map's grid speeds over power
        bands (kinks of the interpolant), which would make Gamma multi-valued; Gamma is
        therefore the least-squares cubic through those optima, kept below 95 % of full
        load.  The line, its powers w Gamma(w) and its BSFC are then evaluated on an even
        speed grid, and the best range is where that BSFC is within ``tol`` of its minimum.
        """
        ws = np.linspace(self.speed_min_rad_s, self.speed_max_rad_s, 561)
        tmax = np.array([self.full_load.at(x) for x in ws])
        pmax = float(np.max(ws * tmax))
        fz = self._fuel
        sp = np.linspace(fz.x0, fz.x0 + (fz.nx - 1) / fz.inv_dx, fz.nx)
        tg = np.linspace(fz.y0, fz.y0 + (fz.ny - 1) / fz.inv_dy, fz.ny)
        ztab = np.array(fz.z)
        # every power (rows) at every speed (columns) at once
        tq = np.linspace(2000.0, 0.9 * pmax, 200)[:, None] / ws[None, :]
        fuel = _bilinear(sp, tg, ztab, np.broadcast_to(ws, tq.shape), tq)
        fuel[tq > tmax[None, :]] = np.inf
        k = np.argmin(fuel, axis=1)
        w_opt, t_opt = ws[k], tq[np.arange(len(k)), k]
        coef = np.polyfit(w_opt, t_opt, 3)
        grid = np.linspace(w_opt.min(), w_opt.max(), 281)
        gamma = np.minimum(np.polyval(coef, grid), 0.95 * np.array([self.full_load.at(x) for x in grid]))
        power = grid * gamma
        if np.any(np.diff(power) <= 0.0):
            raise ValueError("engine map: the derived optimal line's power does not rise with speed")
        bsfc = _bilinear(sp, tg, ztab, grid, gamma) / power * 3.6e6
        bmin = float(np.min(bsfc))
        inside = np.nonzero(bsfc <= (1.0 + tol) * bmin)[0]
        lo, hi = float(grid[inside[0]]), float(grid[inside[-1]])
        return OptimalLine(power, grid, gamma, bsfc, (lo, hi), bmin)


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


def flywheel_gear_ratio(p: ParamSet, engine: "EngineMap") -> float:
    """i_f: derived (seed III: w_f^min at the start of the best range) or the parameter."""
    if p.derive_flywheel_gear_ratio:
        return p.flywheel_min_speed_rad_s / engine.line.best_range_rad_s[0]
    return p.flywheel_gear_ratio

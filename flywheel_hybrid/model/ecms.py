"""Equivalent-consumption (ECMS) decisions of the hybrid's second strategy (ROS-free).

``hybrid_strategy: ecms`` replaces two decisions of the seed's steering management
(:mod:`flywheel_hybrid.model.strategy`), each from what the car knows at that tick (the
measurement, the driver's wheel demand, the strategy's own state; nothing of the cycle
ahead):

- **engine on/off and its torque while coupled to the flywheel** (hybrid and charging
  modes, where the engine speed is the flywheel's ``w_f / i_f``): the torque that minimises
  the equivalent fuel rate ``H(T) = m_f(w, T) - s T w`` (fuel rate minus the fuel-equivalent
  of the power put into the driveline, which is what the flywheel stores or is spared), or
  engine off (``H = 0``) when that is cheaper.  A stopped engine starts only when its
  ``H`` is below zero with the flywheel ``ecms_start_band_rad_s`` faster (start hysteresis),
  and never while the driver brakes (the flywheel then takes the braking energy);
- the equivalence factor ``s`` [g/J] follows the flywheel's state of charge:
  ``s = ecms_equivalence_factor * s_best * (1 + ecms_soc_gain (w_ref - w_f) / (w_f^max - w_f^min))``,
  ``s_best`` the fuel per joule of the map's best point, ``w_ref = ecms_reference_speed_rad_s``.

The flywheel window stays a hard constraint: the seed's held-window rules (charging forced
in the guard band, full load, direct) act unchanged on top of these decisions, and the
command gate of :mod:`flywheel_hybrid.model.safety` acts on whatever is asked.
"""
from __future__ import annotations

import numpy as np

from flywheel_hybrid.model.engine import EngineMap, _bilinear
from flywheel_hybrid.model.param_types import ParamSet
from flywheel_hybrid.model.tables import Table2D

#: the torque table spans these multiples of ``s_best`` and is this fine [-]
SIGMA_RANGE = (0.0, 6.0)
SIGMA_POINTS = 121
SPEED_POINTS = 141
TORQUE_POINTS = 241


class EcmsPolicy:
    """The ECMS decisions for one parameter set (state: the last equivalence factor).

    Parameters
    ----------
    p : flywheel_hybrid.params.Params
        Parameter set (the ``ecms_*`` block, the engine map, the flywheel window).
    engine : EngineMap
        The engine map the strategy uses.
    """

    def __init__(self, p: ParamSet, engine: EngineMap):
        self.engine = engine
        self.s_best_g_j = engine.line.min_bsfc_g_kwh / 3.6e6
        self._f0 = p.ecms_equivalence_factor * self.s_best_g_j
        self._k = p.ecms_soc_gain / (p.flywheel_max_speed_rad_s - p.flywheel_min_speed_rad_s)
        self._w_ref = p.ecms_reference_speed_rad_s
        self._band = p.ecms_start_band_rad_s
        self.s_g_j = self._f0
        self._torque, self._h = self._tables(p)

    def _tables(self, p: ParamSet) -> tuple[Table2D, Table2D]:
        """``T*(w, sigma)`` [Nm] and ``H*(w, sigma)`` [g/s] on an even grid, ``s = sigma s_best``."""
        sp = np.asarray(p.engine_map_speed_rad_s, float)
        tg = np.asarray(p.engine_map_torque_nm, float)
        z = p.fuel_map_scale * np.asarray(p.engine_map_fuel_g_s, float).reshape(len(sp), len(tg))
        ws = np.linspace(sp[0], sp[-1], SPEED_POINTS)
        sig = np.linspace(SIGMA_RANGE[0], SIGMA_RANGE[1], SIGMA_POINTS)
        t_max = np.interp(ws, sp, np.asarray(p.engine_full_load_torque_nm, float))
        tq = np.linspace(0.0, 1.0, TORQUE_POINTS)[None, :] * t_max[:, None]            # (W, T)
        fuel = np.maximum(_bilinear(sp, tg, z, np.broadcast_to(ws[:, None], tq.shape), tq),
                          self.engine.idle_fuel_g_s)
        power = tq * ws[:, None]
        h = fuel[:, None, :] - (sig * self.s_best_g_j)[None, :, None] * power[:, None, :]   # (W, S, T)
        k = np.argmin(h, axis=2)
        t_best = np.take_along_axis(tq[:, None, :].repeat(len(sig), 1), k[..., None], 2)[..., 0]
        h_best = np.take_along_axis(h, k[..., None], 2)[..., 0]
        ws_l, sig_l = ws.tolist(), sig.tolist()
        return Table2D(ws_l, sig_l, t_best.ravel().tolist()), Table2D(ws_l, sig_l, h_best.ravel().tolist())

    def _sigma(self, w_f: float) -> float:
        """``s / s_best`` at flywheel speed ``w_f`` [rad/s]."""
        return max(0.0, self._f0 * (1.0 + self._k * (self._w_ref - w_f))) / self.s_best_g_j

    def update(self, w_f: float) -> float:
        """The equivalence factor for flywheel speed ``w_f`` [rad/s]: s [g/J], kept as state."""
        self.s_g_j = s = self._sigma(w_f) * self.s_best_g_j
        return s

    def torque_nm(self, w_e: float) -> float:
        """The coupled engine's torque at speed ``w_e`` for the current ``s`` [Nm]."""
        return self._torque(w_e, self.s_g_j / self.s_best_g_j)

    def engine_wanted(self, w_f: float, i_f: float, running: bool) -> bool:
        """Whether the engine coupled to the flywheel at ``w_f`` [rad/s] (engine speed ``w_f / i_f``)
        beats engine off: its least equivalent fuel rate is below zero at the current ``s`` (running),
        or would still be with the flywheel ``ecms_start_band_rad_s`` faster (stopped: the start
        hysteresis, so that a session is worth its start)."""
        if running:
            return self._h.at(w_f / i_f, self.s_g_j / self.s_best_g_j) < 0.0
        w = w_f + self._band
        return self._h.at(w / i_f, self._sigma(w)) < 0.0

    @property
    def reference_speed_rad_s(self) -> float:
        """``ecms_reference_speed_rad_s``: the flywheel speed at which ``s`` is its base value [rad/s]."""
        return self._w_ref

"""Driver model: follows a drive cycle by working the pedals (ROS-free).

Feed-forward plus feedback, in force: ``F = m_eff (a_ff + K (v_ref - v)) + F_road(v_ref)``
with ``a_ff`` the cycle's mean acceleration over the next ``driver_preview_s``, ``K`` =
``driver_speed_gain_1_s``, ``m_eff = m + J_wheel / r^2`` and the road load of eq. (3);
the force is turned into pedals through the inverse of the pedal map.  With the cycle at
rest the driver holds the brake at 30 %.  The driver knows the vehicle's nominal mass and
road load (an informed driver); everything the driveline loses is made up by the feedback.
"""
from __future__ import annotations

from typing import Final

from flywheel_hybrid.model.cycles import Cycle
from flywheel_hybrid.model.param_types import ParamSet
from flywheel_hybrid.model.pedal import PedalMap
from flywheel_hybrid.model.constants import G_M_S2
from flywheel_hybrid.model.signals import Pedals

HOLD_BRAKE: Final = 0.3


class Driver:
    """Cycle-following driver: ``step(t_s, v_m_s) -> Pedals``."""

    def __init__(self, p: ParamSet, cycle: Cycle, pedal_map: PedalMap | None = None):
        self.cycle = cycle
        self.map = pedal_map or PedalMap(p)
        r = p.wheel_radius_m
        self.m_eff = p.vehicle_mass_kg + p.wheel_inertia_kg_m2 / (r * r)
        self.k = p.driver_speed_gain_1_s
        self.preview = p.driver_preview_s
        self._h = self.preview if self.preview > 0.0 else 1e-3     # preview horizon used [s]
        self.c_aero = 0.5 * p.air_density_kg_m3 * p.drag_area_m2
        self.f_roll = p.vehicle_mass_kg * G_M_S2 * p.rolling_resistance_coeff
        self.v_ref = 0.0

    def step(self, t_s: float, v_m_s: float) -> Pedals:
        """Pedals at time ``t_s`` [s] for the measured speed ``v_m_s`` [m/s].

        The trace speed at ``t_s`` is kept in :attr:`v_ref` (the batch runner reuses it for
        its trace-miss count instead of looking it up again).
        """
        c = self.cycle
        self.v_ref = v_ref = c.speed(t_s)
        h = self._h
        v_ahead = c.speed(t_s + h)
        if v_ref <= 0.0 and v_ahead <= 0.0:
            return Pedals(0.0, HOLD_BRAKE)
        a_ff = (v_ahead - v_ref) / h
        f = self.m_eff * (a_ff + self.k * (v_ref - v_m_s)) + self.c_aero * v_ref * v_ref + self.f_roll
        return self.map.pedals_for_force(f, v_m_s)

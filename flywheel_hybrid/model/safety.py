"""Safety layer of the component controllers, like a vehicle command gate (ROS-free).

Whatever the steering management asks, the actuator command that leaves the controllers
respects three limits (each a named parameter):

- **rev limiter:** positive engine torque is cut linearly to zero over
  ``engine_rev_limit_band_rad_s`` below the engine map's maximum speed, and is zero above it;
- **flywheel guard:** above ``flywheel_max_speed_rad_s * (1 + flywheel_overspeed_margin)``
  no charging torque reaches the flywheel: engine torque is cut while C1 and C2 are asked
  closed, and C2 opens while the car brakes or stands (the ways energy flows into it);
- **C2 gate:** with the engine coupled (C1 locked) C2 is not closed on a slip above
  ``c2_max_closing_slip_rad_s`` (flywheel side): engine torque across a slipping C2 would
  have to be absorbed by the clutch, so the engine synchronises the primary first.

Each tick the gate records which rules acted (:attr:`CommandGate.last`); it counts them in
:attr:`CommandGate.counts`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from flywheel_hybrid.model.param_types import ParamSet
from flywheel_hybrid.model.signals import Measurement, Setpoints


@dataclass
class CommandGate:
    """The limits the controllers enforce on every command.

    Parameters
    ----------
    engine_max_speed_rad_s : float
        Top of the engine map [rad/s].
    rev_band_rad_s : float
        Width of the rev limiter's torque cut [rad/s].
    flywheel_limit_rad_s : float
        Flywheel speed above which no charging torque is given [rad/s].
    c2_max_slip_rad_s : float
        Largest C2 slip (flywheel side) on which C2 closes with the engine coupled [rad/s].
    flywheel_gear_ratio : float
        i_f, ``w_f = i_f w_p`` [-].
    """

    engine_max_speed_rad_s: float
    rev_band_rad_s: float
    flywheel_limit_rad_s: float
    c2_max_slip_rad_s: float
    flywheel_gear_ratio: float
    counts: dict = field(default_factory=lambda: {"rev_limit": 0, "flywheel_guard": 0, "c2_gate": 0})

    @classmethod
    def from_params(cls, p: ParamSet, flywheel_gear_ratio: float) -> "CommandGate":
        """The gate of parameter set ``p`` (see the module docstring for the parameters)."""
        return cls(float(p.engine_map_speed_rad_s[-1]), p.engine_rev_limit_band_rad_s,
                   p.flywheel_max_speed_rad_s * (1.0 + p.flywheel_overspeed_margin),
                   p.c2_max_closing_slip_rad_s, flywheel_gear_ratio)

    def engine_torque_nm(self, torque_nm: float, sp: Setpoints, m: Measurement) -> float:
        """Engine torque command after the rev limiter and the flywheel guard [Nm]."""
        if torque_nm <= 0.0:
            return torque_nm
        w_e = m.engine_speed_rad_s
        headroom = (self.engine_max_speed_rad_s - w_e) / self.rev_band_rad_s
        if headroom < 1.0:
            self.counts["rev_limit"] += 1
            torque_nm *= max(0.0, headroom)
        if sp.c1 >= 0.5 and sp.c2 >= 0.5 and self.flywheel_over(m):
            self.counts["flywheel_guard"] += 1
            torque_nm = 0.0
        return torque_nm

    def flywheel_over(self, m: Measurement) -> bool:
        """Whether the flywheel is above its guarded speed."""
        return m.flywheel_speed_rad_s > self.flywheel_limit_rad_s

    def c2_allowed(self, sp: Setpoints, m: Measurement) -> bool:
        """Whether C2 may be (or stay) commanded closed this tick."""
        if self.flywheel_over(m) and (sp.brake_torque_nm > 0.0 or sp.c3 < 0.5):
            self.counts["flywheel_guard"] += 1
            return False
        if m.c2_locked < 0.5 and m.c1_locked >= 0.5:
            slip = abs(m.flywheel_speed_rad_s - self.flywheel_gear_ratio * m.primary_speed_rad_s)
            if slip > self.c2_max_slip_rad_s:
                self.counts["c2_gate"] += 1
                return False
        return True

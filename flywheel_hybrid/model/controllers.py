"""Component controllers: setpoints + measurement -> actuator commands (ROS-free).

- engine: start/stop, torque; when a speed target is set (idle governor, synchronising
  the decoupled engine to the primary before C1 closes, direct-driveline launch) a
  proportional speed loop on top of the torque feed-forward, its positive side limited to
  ``J_e * engine_sync_rate_rad_s2`` above the feed-forward;
- CVT: ratio command within ``cvt_ratio_min..cvt_ratio_max`` and the rate limit;
- clutches: requested closed -> engagement capacity while slipping, full capacity once
  locked; C3 at launch -> the requested slip capacity; open -> 0;
- friction brake: requested torque, >= 0;
- the safety layer (:mod:`flywheel_hybrid.model.safety`): rev limiter, flywheel guard, C2 gate.

:data:`safe_command` is what the graph falls back to when its inputs go stale: engine off,
C3 (and C1, C2) open so no torque reaches the wheels, ratio held, no brake.
"""
from __future__ import annotations

from flywheel_hybrid.model.engine import EngineMap, flywheel_gear_ratio
from flywheel_hybrid.model.param_types import ParamSet, model_params
from flywheel_hybrid.model.safety import CommandGate
from flywheel_hybrid.model.signals import ActuatorCommand, Measurement, Setpoints


def safe_command(ratio: float) -> ActuatorCommand:
    """The safe actuator state: no propulsion, nothing engaged, ratio held at ``ratio``."""
    return ActuatorCommand(0.0, 0.0, ratio, 0.0, 0.0, 0.0, 0.0)


class ComponentControllers:
    """Engine, CVT, clutch and brake controllers stepped together each tick.

    Parameters
    ----------
    p : flywheel_hybrid.params.Params
        Parameter set.
    engine : EngineMap, optional
        Shared engine map (for the flywheel gear ratio i_f; built from ``p`` when omitted).
    """

    def __init__(self, p: ParamSet, engine: EngineMap | None = None):
        self.p = model_params(p)           # typed fields: the compiled core reads them directly
        self.gate = CommandGate.from_params(p, flywheel_gear_ratio(p, engine or EngineMap.shared(p)))
        self.ratio_cmd = p.cvt_ratio_min
        self.speed_gain_nm_per_rad_s = p.engine_speed_gain_nm_per_rad_s
        self.sync_torque_nm = p.engine_inertia_kg_m2 * p.engine_sync_rate_rad_s2
        self.clutch_full_nm = p.clutch_max_torque_nm
        self.clutch_engage_nm = p.clutch_engage_torque_nm

    def step(self, sp: Setpoints, m: Measurement, dt_s: float) -> ActuatorCommand:
        """Actuator command for this tick."""
        on = sp.engine_on >= 0.5
        return ActuatorCommand(1.0 if on else 0.0, self._engine_torque(sp, m, on), self._ratio(sp.cvt_ratio, dt_s),
                               self._clutch(sp.c1, m.c1_locked),
                               self._clutch(sp.c2, m.c2_locked) if self.gate.c2_allowed(sp, m) else 0.0,
                               self._c3(sp, m), max(0.0, sp.brake_torque_nm))

    def _engine_torque(self, sp: Setpoints, m: Measurement, on: bool) -> float:
        """Torque feed-forward plus, with a speed target, the proportional speed loop [Nm]."""
        if not on:
            return 0.0
        t = sp.engine_torque_nm
        target = sp.engine_speed_target_rad_s
        if target > 0.0:
            up = self.sync_torque_nm
            t += min(up, max(-up, self.speed_gain_nm_per_rad_s * (target - m.engine_speed_rad_s)))
        return self.gate.engine_torque_nm(t, sp, m)

    def _ratio(self, ratio: float, dt_s: float) -> float:
        """Ratio command clipped to the CVT's range and rate-limited from the last one [-]."""
        p = self.p
        r = min(p.cvt_ratio_max, max(p.cvt_ratio_min, ratio))
        step = p.cvt_ratio_rate_max_per_s * dt_s
        last = self.ratio_cmd
        self.ratio_cmd = r = min(last + step, max(last - step, r))
        return r

    def _clutch(self, request: float, locked: float) -> float:
        """C1 / C2 capacity: engagement torque while slipping, full once locked, 0 open [Nm]."""
        if request < 0.5:
            return 0.0
        return self.clutch_full_nm if locked >= 0.5 else self.clutch_engage_nm

    def _c3(self, sp: Setpoints, m: Measurement) -> float:
        """C3 capacity: the requested launch-slip torque while slipping, full once locked [Nm]."""
        if sp.c3 < 0.5:
            return 0.0
        full = self.clutch_full_nm
        c3 = sp.c3_torque_nm
        c3 = c3 if (c3 > 0.0 and m.c3_locked < 0.5) else full
        return min(full, c3)

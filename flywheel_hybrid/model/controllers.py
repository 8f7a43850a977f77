"""Component controllers: setpoints + measurement -> actuator commands (ROS-free).

- engine: start/stop, torque; when a speed target is set (idle governor, synchronising
  the decoupled engine to the primary before C1 closes, direct-driveline launch) a
  proportional speed loop on top of the torque feed-forward, its positive side limited to
  ``J_e * engine_sync_rate_rad_s2`` above the feed-forward;
- CVT: ratio command within ``cvt_ratio_min..cvt_ratio_max`` and the rate limit;
- clutches: requested closed -> engagement capacity while slipping, full capacity once
  locked; C3 at launch -> the requested slip capacity; open -> 0;
- friction brake: requested torque, >= 0.

:data:`safe_command` is what the graph falls back to when its inputs go stale: engine off,
C3 (and C1, C2) open so no torque reaches the wheels, ratio held, no brake.
"""
from __future__ import annotations

from flywheel_hybrid.model.signals import ActuatorCommand, Measurement, Setpoints


def safe_command(ratio: float) -> ActuatorCommand:
    """The safe actuator state: no propulsion, nothing engaged, ratio held at ``ratio``."""
    return ActuatorCommand(0.0, 0.0, ratio, 0.0, 0.0, 0.0, 0.0)


class ComponentControllers:
    """Engine, CVT, clutch and brake controllers stepped together each tick."""

    def __init__(self, p):
        self.p = p
        self.ratio_cmd = p.cvt_ratio_min
        # parameters used every tick, cached once (Params attribute access is comparatively
        # slow); products are formed exactly as the step used to form them
        self._gain = p.engine_speed_gain_nm_per_rad_s
        self._sync_up = p.engine_inertia_kg_m2 * p.engine_sync_rate_rad_s2
        self._rmin = p.cvt_ratio_min
        self._rmax = p.cvt_ratio_max
        self._rate = p.cvt_ratio_rate_max_per_s
        self._full = p.clutch_max_torque_nm
        self._engage = p.clutch_engage_torque_nm

    def step(self, sp: Setpoints, m: Measurement, dt_s: float) -> ActuatorCommand:
        """Actuator command for this tick."""
        # engine
        t = sp.engine_torque_nm
        on = sp.engine_on >= 0.5
        if on:
            target = sp.engine_speed_target_rad_s
            if target > 0.0:
                fb = self._gain * (target - m.engine_speed_rad_s)
                up = self._sync_up
                t += up if fb > up else (-up if fb < -up else fb)
        elif sp.engine_on < 0.5:
            t = 0.0
        # CVT: clip and rate-limit the ratio command
        r = sp.cvt_ratio
        rmin, rmax = self._rmin, self._rmax
        r = rmin if r < rmin else (rmax if r > rmax else r)
        step = self._rate * dt_s
        last = self.ratio_cmd
        hi, lo = last + step, last - step
        r = hi if r > hi else (lo if r < lo else r)
        self.ratio_cmd = r
        # clutches
        full = self._full
        eng = self._engage
        c1 = (full if m.c1_locked >= 0.5 else eng) if sp.c1 >= 0.5 else 0.0
        c2 = (full if m.c2_locked >= 0.5 else eng) if sp.c2 >= 0.5 else 0.0
        if sp.c3 >= 0.5:
            c3 = sp.c3_torque_nm
            c3 = c3 if (c3 > 0.0 and m.c3_locked < 0.5) else full
            c3 = full if c3 > full else c3
        else:
            c3 = 0.0
        brake = sp.brake_torque_nm
        return ActuatorCommand(1.0 if on else 0.0, t, r, c1, c2, c3, brake if brake > 0.0 else 0.0)

"""Steering management, seed sec. III: eqs. (9)-(11) and the clutch-mode logic (ROS-free).

Hybrid driveline
    The engine runs only in charging sessions: it is started when the flywheel reaches
    ``w_f^min`` and runs on ``T_e = Gamma(w_p)`` (eq. 9) until the flywheel reaches
    ``w_f^max`` (seed: until ``w_p = w_f^min / i_f + Delta w_p``), then it is shut off.
    Each tick, eq. (10) ``J (dw_p,d/dt) = Gamma(w_p,d) C1 - P_wd / w_p,d`` is integrated
    one step (Heun) from the measured primary speed, giving ``w_p,d`` and the ratio
    ``i_CVT,d = w_s / w_p,d`` (eq. 11, ``w_s = w_w / i_frg``).  ``J = i_f^2 J_f`` plus the
    engine inertia when C1 is closed and the primary's own (the seed writes ``i_f^2 J_f``;
    the others are the same physics and small).  Braking energy goes into the flywheel
    until ``w_f^max``; the friction brake takes the rest.  Below the speed at which the CVT
    at its lowest ratio still matches flywheel and wheels, C3 slips (launch) or opens.
Direct driveline (seed V)
    Same strategy with C1 = 1, C2 = 0, C3 = 1: eq. (10) with ``J_f = 0`` is algebraic,
    ``Gamma(w_p) w_p = P_wd``, so ``w_p,d`` is the fuel-optimal speed for the power asked;
    the engine idles at standstill and launches with C3 slipping.

Second strategy (``hybrid_strategy: ecms``)
    The hybrid's engine on/off and its torque while coupled are decided by
    :class:`flywheel_hybrid.model.ecms.EcmsPolicy` (equivalent consumption); everything
    else, the held window included, is the seed's strategy below.

``step(demand, measurement, dt_s) -> Setpoints`` is called once per control tick.
"""
from __future__ import annotations

from typing import Callable, Final

from flywheel_hybrid.model.ecms import EcmsPolicy
from flywheel_hybrid.model.engine import EngineMap, flywheel_gear_ratio
from flywheel_hybrid.model.modes import Mode, mode_value
from flywheel_hybrid.model.param_types import ParamSet, model_params
from flywheel_hybrid.model.signals import Measurement, Setpoints, WheelDemand

SYNC_TOL_RAD_S: Final = 2.0       # engine-primary speed match before C1 is asked to close
LAUNCH_ETA_GUESS: Final = 0.9     # variator efficiency assumed in the launch torque feed-forward
BOOST_RATIO: Final = 0.995        # hybrid: CVT this close to its top ratio with drive demand -> direct mode
BOOST_EXIT: Final = 0.9           # back to the flywheel once w_s < BOOST_EXIT * i_max * w_f / i_f
OVERRUN_TORQUE_NM: Final = -1.0   # any negative engine torque request means overrun (fuel cut-off)
FULL_TOL_RAD_S: Final = 2.0       # primary this close to w_f^max / i_f counts as a full flywheel: more than the
#                                   0.5-0.7 rad/s the primary trails the cap in hard braking (variator lag + a tick)
FULL_HYST_RAD_S: Final = 4.0      # ... until it has fallen this far below (or the driver drives)

_DIRECT_MODE: Final = float(Mode.DIRECT)


class SteeringManagement:
    """Online steering of either driveline.

    Parameters
    ----------
    p : flywheel_hybrid.params.Params
        Parameter set (``p.driveline`` selects the strategy).
    engine : EngineMap, optional
        Shared engine map.
    """

    def __init__(self, p: ParamSet, engine: EngineMap | None = None):
        self.p = model_params(p)           # typed fields: the compiled core reads them directly
        self.engine = engine or EngineMap(p)
        self.hybrid = p.driveline == "hybrid"
        self.i_f = flywheel_gear_ratio(p, self.engine)
        self.fd = p.final_drive_ratio
        self.j_fp = p.flywheel_inertia_kg_m2 * self.i_f ** 2
        self.charging = False
        self.boost = False
        self.boost_entries = 0
        self.window_direct = False
        self.window_direct_entries = 0
        self.full = False
        self.following = False
        self.w_pd = 0.0
        self._gamma = self.engine.gamma
        #: the coupled engine's torque line of eq. (10): Gamma (eq. 9), or the ECMS torque
        self._line: Callable[[float], float] = self._gamma     # the engine's torque line now
        self._ecms = EcmsPolicy(p, self.engine) if (self.hybrid and p.hybrid_strategy == "ecms") else None
        self._forced = False
        self._w_opt = self.engine.optimal_speed_for_power
        self._full_load = self.engine.full_load
        action = p.flywheel_window_action
        self._window_full_load = action in ("full_load", "full_load_direct")
        self._window_direct = action in ("direct", "full_load_direct")
        self._w_guard = p.flywheel_min_speed_rad_s + p.window_guard_band_rad_s
        self._direct_exit = p.window_direct_exit_fraction
        self._window_held = action != "none"
        self._boost_low_out = p.window_boost_exit_ratio_fraction * p.cvt_ratio_max
        # a held window starts the charging session a guard band early (the engine start and
        # synchronisation take a moment, the seed's w_f^min trigger lets the flywheel dip below)
        self._lead_s = p.window_lead_time_s
        self._j_f = p.flywheel_inertia_kg_m2
        self._rmin = p.cvt_ratio_min
        self._rmax = p.cvt_ratio_max
        self._w_f_min = p.flywheel_min_speed_rad_s
        self._w_f_max = p.flywheel_max_speed_rad_s
        self._w_cap = p.flywheel_max_speed_rad_s / self.i_f
        self._standstill = p.standstill_speed_m_s
        self._boost_in = BOOST_RATIO * p.cvt_ratio_max
        self._boost_out = BOOST_EXIT * p.cvt_ratio_max
        self._charge_at_standstill = p.charge_at_standstill
        self._decouple_at_standstill = p.decouple_flywheel_at_standstill
        self._idle = p.engine_idle_speed_rad_s
        self._engage = p.clutch_engage_torque_nm
        self._launch = p.launch_engine_speed_rad_s
        self._stop_lock = 1.05 * p.engine_idle_speed_rad_s
        self._direct_min = p.direct_min_engine_speed_rad_s
        # eq. (10) inertia J without / with the engine coupled
        self._j_free = self.j_fp + p.cvt_primary_inertia_kg_m2
        self._j_coupled = self.j_fp + p.cvt_primary_inertia_kg_m2 + p.engine_inertia_kg_m2

    # ------------------------------------------------------------------ eq. (10)
    def eq10_rhs(self, w_p: float, p_wd: float, engine_coupled: bool, j: float, full_load: bool = False) -> float:
        """dw_p,d/dt of eq. (10) [rad/s^2] at primary speed ``w_p`` for wheel power ``p_wd``.

        With ``full_load`` the engine runs on its full-load line instead of Gamma (the held
        window's action when Gamma cannot meet the demand).
        """
        line = self._full_load if full_load else self._line
        gamma = line(w_p) if engine_coupled else 0.0
        return (gamma - p_wd / max(1.0, w_p)) / j

    def eq10_step(self, w_p: float, p_wd: float, engine_coupled: bool, dt_s: float, full_load: bool = False) -> float:
        """One Heun step of eq. (10) (:meth:`eq10_rhs`) from ``w_p`` over ``dt_s``: the next w_p,d [rad/s]."""
        j = self._j_coupled if engine_coupled else self._j_free
        k1 = self.eq10_rhs(w_p, p_wd, engine_coupled, j, full_load)
        k2 = self.eq10_rhs(w_p + dt_s * k1, p_wd, engine_coupled, j, full_load)
        return w_p + 0.5 * dt_s * (k1 + k2)

    # ------------------------------------------------------------------ step
    def step(self, d: WheelDemand, m: Measurement, dt_s: float) -> Setpoints:
        """Setpoints for this tick from the wheel demand ``d`` and the measurement ``m``.

        The hybrid strategy is written out here; the direct driveline's is :meth:`_direct`.
        """
        if not self.hybrid:
            return self._direct(d, m)
        fd, i_f = self.fd, self.i_f
        rmin, rmax = self._rmin, self._rmax
        power = d.power_w
        torque = d.torque_nm
        w_f = m.flywheel_speed_rad_s
        w_p = m.primary_speed_rad_s
        w_cap = self._w_cap
        charging = self.charging
        low = self._window_held and self._flywheel_low(w_f, power)
        w_grp = w_f / i_f                       # primary speed the flywheel imposes via C2
        if self._ecms is not None:
            self.charging = charging = self._ecms_charging(w_f, power, low, m.engine_on >= 0.5)
        elif not charging and (w_f <= self._w_f_min or low):
            self.charging = charging = True
        elif charging and w_f >= self._w_f_max:
            self.charging = charging = False
        standstill = m.vehicle_speed_m_s < self._standstill and torque <= 0.0
        ws_wheel = m.wheel_speed_rad_s * fd     # secondary speed the wheels need
        c3_locked = m.c3_locked >= 0.5
        # seed sec. VI: with the CVT at its highest ratio the flywheel is too slow for the
        # vehicle speed; it is decoupled and the engine drives alone (direct mode) until
        # the vehicle is slow enough for the flywheel again
        boost = self.boost
        if not boost and power > 0.0 and c3_locked and m.cvt_ratio >= self._boost_in:
            self.boost = boost = True
            self.boost_entries += 1
        elif boost and (standstill or ws_wheel < self._boost_out * w_grp
                        or (low and ws_wheel < self._boost_low_out * w_grp)):
            self.boost = boost = False           # (a low flywheel that can couple again is charged)
        if self._window_direct:
            boost = self._window_goes_direct(power, low, w_p, w_grp, c3_locked, standstill) or boost
        engine_on = (charging or boost) and not (standstill and not self._charge_at_standstill)
        c1_locked = m.c1_locked >= 0.5
        if boost and c1_locked:
            # with the window held, a direct drive keeps the primary at least at the flywheel's
            # speed, so the open C2 drags the flywheel up, not down, and re-engages without draining it
            w_min = max(self._direct_min, w_grp) if self._window_held else self._direct_min
            w_pd, ratio, t_e = self._direct_point(d, ws_wheel, w_p, w_min)
            self.w_pd = w_pd
            self.following = False
            return Setpoints(ratio, t_e, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0, max(0.0, -torque), _DIRECT_MODE, w_pd)
        # the decoupled engine synchronises to the primary (never below its idle speed)
        idle = self._idle
        w_sync = max(idle, w_grp)
        synced = abs(m.engine_speed_rad_s - w_sync) < SYNC_TOL_RAD_S
        c1 = 1 if engine_on and (c1_locked or synced) else 0
        c2 = 0 if (standstill and self._decouple_at_standstill and not charging) else 1
        can_lock = ws_wheel >= rmin * w_grp
        brake = 0.0
        c3_torque = 0.0
        w_pd = w_grp
        # Gamma torque only once the engine drives a locked group; while C2 still slips the
        # engine synchronises the primary to the flywheel instead (no runaway on the clutch)
        c2_slipping = c2 == 1 and m.c2_locked < 0.5
        t_e = self._line(w_p) if (c1_locked and not c2_slipping) else 0.0
        full_load = (self._window_full_load and t_e > 0.0 and low
                     and power > LAUNCH_ETA_GUESS * t_e * w_p)
        if full_load:
            t_e = self._full_load.at(w_p)           # Gamma cannot meet the demand: full load
        ratio = rmin
        if standstill:
            c3 = 0
            brake = -torque
        elif not c3_locked and not can_lock:
            if torque > 0.0 and c2:
                c3 = 1
                c3_torque = torque / fd
            else:
                c3 = 0
                brake = max(0.0, -torque)
        else:
            c3 = 1
            # eq. (10) is integrated as its own state while C3 holds; it restarts from the
            # measured primary speed whenever the driveline was not following it.
            w_start = self.w_pd if (self.following and c3_locked) else w_p
            w_free = self.eq10_step(w_start, power, c1_locked, dt_s, full_load)
            # the CVT can realise only w_s / rmax .. w_s / rmin
            lo_w, hi_w = ws_wheel / rmax, ws_wheel / rmin
            w_pd = max(lo_w, min(hi_w, min(w_cap, w_free)))
            ratio = ws_wheel / w_pd if w_pd > 1.0 else rmax
            if power > 0.0 or w_grp < w_cap - FULL_HYST_RAD_S:
                self.full = False
            elif w_free > w_cap and w_p >= w_cap - FULL_TOL_RAD_S:
                self.full = True                 # latched for the rest of this braking
            if power <= 0.0 and (w_free > hi_w or self.full):
                # CVT at its lowest ratio (the wheels would drag the flywheel down) or the
                # flywheel full: C3 opens, the friction brake takes the braking, and the
                # ratio keeps the secondary synchronised for a slip-free re-engagement
                c3 = 0
                brake = max(0.0, -torque)
                ratio = ws_wheel / w_grp if w_grp > 1.0 else rmax
            elif power < 0.0:
                if w_free > w_cap:
                    dw_free = w_free - w_p
                    frac = (w_cap - w_p) / dw_free if w_cap > w_p else 0.0
                    brake = (1.0 - frac) * -torque
            ratio = min(rmax, max(rmin, ratio))
            if c3 and not c3_locked:
                c3_torque = self._engage         # re-engage gently at the synchronous ratio
        self.following = c3 == 1 and not standstill and (c3_locked or can_lock)
        self.w_pd = w_pd
        speed_target = w_sync if (engine_on and (not c1_locked or c2_slipping)) else 0.0
        return Setpoints(ratio, t_e, speed_target, float(engine_on), float(c1), float(c2), float(c3), c3_torque,
                         max(0.0, brake), mode_value(c1, c2, c3), w_pd)

    # ------------------------------------------------------------------ ECMS (hybrid_strategy: ecms)
    def _ecms_charging(self, w_f: float, power_w: float, low: bool, running: bool) -> bool:
        """ECMS: whether the engine runs coupled this tick, and its torque line (:attr:`_line`).

        The held window's low flywheel forces a session on Gamma that lasts at least until the
        flywheel is back at ``ecms_reference_speed_rad_s``; otherwise the engine runs while its
        equivalent fuel rate beats engine off (:meth:`EcmsPolicy.engine_wanted`), never above
        ``w_f^max`` and never started while the driver brakes (``power_w`` < 0).
        """
        ecms = self._ecms
        assert ecms is not None                 # called only when the strategy is ECMS
        ecms.update(w_f)
        if w_f <= self._w_f_min or low:
            self._forced = True
        elif self._forced and (w_f >= ecms.reference_speed_rad_s or w_f >= self._w_f_max):
            self._forced = False
        want = w_f < self._w_f_max and (running or power_w >= 0.0) and ecms.engine_wanted(w_f, self.i_f, running)
        self._line = ecms.torque_nm if want else self._gamma
        return want or self._forced

    def _hold_power_w(self, w_p: float) -> float:
        """Engine power the window action can give at primary speed ``w_p`` before it goes direct [W]:
        full load with the 'full_load_direct' action, Gamma (eq. 9) with 'direct'."""
        return (self._full_load.at(w_p) if self._window_full_load else self._gamma(w_p)) * w_p

    def _flywheel_low(self, w_f: float, power: float) -> bool:
        """Held window: the flywheel is inside the guard band above ``w_f^min``, or the drive power
        would empty what lies above ``w_f^min`` within ``window_lead_time_s`` (the engine start and
        synchronisation take that long)."""
        if w_f < self._w_guard:
            return True
        w_min = self._w_f_min
        return power > 0.0 and 0.5 * self._j_f * (w_f * w_f - w_min * w_min) < power * self._lead_s

    def _window_goes_direct(self, power: float, low: bool, w_p: float, w_grp: float, c3_locked: bool,
                            standstill: bool) -> bool:
        """Window action 'direct' (seed sec. VI): whether the driveline drives direct this tick.

        Entered with drive demand, C3 locked and the flywheel low (:meth:`_flywheel_low`) when
        the demand exceeds :meth:`_hold_power_w`; left at standstill or once the
        demand falls below ``window_direct_exit_fraction`` of the Gamma power at the flywheel's
        primary speed ``w_f / i_f`` (the hybrid then charges again).
        """
        if not self.window_direct:
            if power > 0.0 and c3_locked and low and power > self._hold_power_w(w_p):
                self.window_direct = True
                self.window_direct_entries += 1
        elif standstill or power < self._direct_exit * self._gamma(w_grp) * w_grp:
            self.window_direct = False
        return self.window_direct

    def _direct_point(self, d: WheelDemand, ws_wheel: float, w_p: float,
                      w_min: float) -> tuple[float, float, float]:
        """Direct-mode operating point: eq. (10) with J_f = 0, ``Gamma(w) w = P_wd``.

        Returns (w_p,d, i_CVT,d, engine torque); the speed is kept within what the ratio
        range allows and above ``w_min`` [rad/s]; no drive power -> overrun.
        """
        rmin, rmax = self._rmin, self._rmax
        lo = max(w_min, ws_wheel / rmax)
        power = d.power_w
        if power > 0.0:
            w_pd = max(lo, self._w_opt(power))
            t_e = power / max(1.0, w_p)
        else:
            w_pd = lo
            t_e = OVERRUN_TORQUE_NM              # overrun: fuel cut-off where allowed
        w_pd = min(ws_wheel / rmin, w_pd)
        ratio = ws_wheel / w_pd if w_pd > 1.0 else rmax
        return w_pd, min(rmax, max(rmin, ratio)), t_e

    def _direct(self, d: WheelDemand, m: Measurement) -> Setpoints:
        fd = self.fd
        rmin = self._rmin
        idle = self._idle
        torque = d.torque_nm
        ws_wheel = m.wheel_speed_rad_s * fd
        w_lock = ws_wheel / rmin                # primary speed with C3 closed at the lowest ratio
        standstill = m.vehicle_speed_m_s < self._standstill and torque <= 0.0
        brake = max(0.0, -torque)
        c3_torque = 0.0
        t_e = 0.0
        speed_target = 0.0
        ratio = rmin
        w_pd = idle
        if standstill:
            c3 = 0
            speed_target = idle
        elif m.c3_locked < 0.5 and w_lock < self._launch:
            if torque > 0.0:
                c3 = 1
                c3_torque = torque / fd
                speed_target = self._launch
                t_e = c3_torque * rmin / LAUNCH_ETA_GUESS
                w_pd = speed_target
            else:
                c3 = 0
                speed_target = idle
        elif m.c3_locked >= 0.5 and torque <= 0.0 and w_lock < self._stop_lock:
            c3 = 0                              # about to stop: decouple above idle
            speed_target = idle
        else:
            c3 = 1
            w_pd, ratio, t_e = self._direct_point(d, ws_wheel, m.primary_speed_rad_s, self._direct_min)
        self.w_pd = w_pd
        return Setpoints(ratio, t_e, speed_target, 1.0, 1.0, 0.0, float(c3), c3_torque,
                         brake, mode_value(1, 0, c3), w_pd)

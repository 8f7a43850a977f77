"""The flywheel hybrid CVT driveline of seed Fig. 1 as a plant (ROS-free).

Bodies: the engine (J_e), the flywheel (J_f, geared by i_f, ``w_f = i_f w_p``), the CVT
primary (pulley and shaft), the vehicle reflected to the wheels (``J_w = m r_w^2`` plus
wheel inertia).  Clutches: C1 engine-primary, C2 flywheel-primary (at the flywheel),
C3 CVT secondary-final drive.  The primary is the hub of a star, so the bodies locked to
it by closed, non-slipping clutches form one group and the others move on their own:

- C3 locked: one degree of freedom, the wheel speed, with the CVT ratio as a moving
  kinematic constraint ``w_p = w_w / (i_frg i_CVT)`` - this is eq. (2) of the seed
  (with the derivative term of ``i_CVT`` as corrected in REFERENCE.md) extended by the
  variator efficiency, the pump, the flywheel loss, the clutch drag and the brake;
- C3 slipping or open: the primary group and the wheels move separately, coupled by the
  clutch's friction torque (launch slip: the CVT at its 0.4 limit and wheels too slow).

Clutch friction: a slipping clutch transmits its commanded capacity against the slip, an
open one its drag torque (seed IV, 0.5 Nm).  A commanded clutch locks when its slip ends a
step below the tolerance or changed sign during it; the speeds then snap with momentum
conservation (at that step's end, so the lock does not depend on the step length) and
the kinetic energy that snap destroys is booked as that clutch's slip loss, so engaging a
still primary onto the flywheel dissipates the eq. (12) energy.

Energy books: every flow is integrated with the step's mean speeds, so
``fuel = wheel (road) work + every loss + change of stored energy + residual`` with a
small residual that :func:`Driveline.books` reports.

The public interface is ``measure() -> Measurement`` and ``step(command, dt_s)``; the
batch runner and the plant node call exactly these.
"""
from __future__ import annotations

from typing import Final

from flywheel_hybrid.model.compiled import mypyc_attr
from flywheel_hybrid.model.constants import G_M_S2
from flywheel_hybrid.model.engine import EngineMap, flywheel_gear_ratio
from flywheel_hybrid.model.clutch_locks import PrimaryGroup
from flywheel_hybrid.model.param_types import ParamSet, model_params
from flywheel_hybrid.model.parts import (CvtEfficiency, clutch_friction_torque, flywheel_loss_line,
                                         wheel_acceleration_eq2)
from flywheel_hybrid.model.books import BOOK_KEYS, EnergyBooks
from flywheel_hybrid.model.signals import ActuatorCommand, Measurement

__all__ = ("BOOK_KEYS", "CvtEfficiency", "Driveline", "StepTorques", "wheel_acceleration_eq2")

ROLLING_FADE_SPEED_RAD_S: Final = 0.1      # rolling resistance fades in linearly below this wheel speed
C3_BREAK_MARGIN: Final = 1.0001            # a locked C3 slips once its torque exceeds capacity by this factor
STALL_GRACE_S: Final = 0.5                 # an engine that has run this long can stall


@mypyc_attr(acyclic=True, free_list_len=1)
class StepTorques:
    """The torques [Nm] and fuel rate [g/s] of one step, evaluated at the step's start state.

    One is made each step: floats only, so compiled it is outside the garbage collector and reuses
    the last step's freed instance (``flywheel_hybrid.model.compiled``, ``mypyc_attr``)."""

    def __init__(self, fuel_rate_g_s: float, engine: float, flywheel_loss: float, pump: float, c1: float,
                 c2: float, c3: float, aero: float, rolling: float, brake: float) -> None:
        self.fuel_rate_g_s = fuel_rate_g_s
        self.engine = engine
        self.flywheel_loss = flywheel_loss
        self.pump = pump
        self.c1 = c1
        self.c2 = c2
        self.c3 = c3
        self.aero = aero
        self.rolling = rolling
        self.brake = brake


class Driveline(PrimaryGroup):
    """Plant model: state, ``step(command, dt_s)`` and the energy books.

    Parameters
    ----------
    p : flywheel_hybrid.params.Params
        Parameter set; ``p.driveline`` selects 'hybrid' or 'direct' (no flywheel, no C2).
    engine : EngineMap, optional
        Shared engine map (built from ``p`` when omitted).
    """

    def __init__(self, p: ParamSet, engine: EngineMap | None = None):
        self.p = model_params(p)           # typed fields: the compiled core reads them directly
        self.engine = engine or EngineMap(p)
        self.cvt_eta = CvtEfficiency(p)
        self.hybrid = p.driveline == "hybrid"
        self.i_f = flywheel_gear_ratio(p, self.engine)
        self.fd = p.final_drive_ratio
        r = p.wheel_radius_m
        self.r = r
        self.j_w = p.vehicle_mass_kg * r * r + p.wheel_inertia_kg_m2
        self.j_e = p.engine_inertia_kg_m2
        self.j_f = p.flywheel_inertia_kg_m2 if self.hybrid else 0.0
        self.j_p0 = p.cvt_primary_inertia_kg_m2
        self.c_aero = 0.5 * p.air_density_kg_m3 * p.drag_area_m2 * r ** 3      # T = c_d w_w^2, eq. (3)
        self.t_roll = p.vehicle_mass_kg * G_M_S2 * p.rolling_resistance_coeff * r  # T_r, eq. (3)
        self.fl_a, self.fl_b = flywheel_loss_line(p)
        self.lhv_j_g = p.fuel_lower_heating_value_j_kg * 1e-3
        #: hardware speed limits of the engine and the flywheel [rad/s]
        self.engine_limit_rad_s = self.engine.speed_max_rad_s * (1.0 + p.plant_overspeed_margin)
        self.flywheel_limit_rad_s = p.flywheel_max_speed_rad_s * (1.0 + p.plant_overspeed_margin)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Vehicle at rest, engine off, all clutches open, flywheel at its initial speed."""
        p = self.p
        self.t = 0.0
        self.w_e = 0.0
        self.w_p = 0.0
        self.w_f = p.flywheel_initial_speed_rad_s if self.hybrid else 0.0
        self.w_w = 0.0
        self.i = p.cvt_ratio_min
        self.engine_on = False
        self.l1 = self.l2 = self.l3 = False
        self.fuel_g = 0.0
        self.distance_m = 0.0
        self.fuel_rate = 0.0
        self.engine_starts = 0
        self.engine_stalls = 0
        self.limit_breaches = 0
        self.t_on = 0.0
        self.t_p = 0.0
        self.book = EnergyBooks()
        self.e_stored0 = self.stored_energy()

    def stored_energy(self) -> float:
        """Kinetic energy of vehicle, flywheel, engine and CVT primary [J]."""
        return 0.5 * (self.j_w * self.w_w ** 2 + self.j_f * self.w_f ** 2
                      + self.j_e * self.w_e ** 2 + self.j_p0 * self.w_p ** 2)

    def measure(self) -> Measurement:
        """What the driveline's sensors report: the state after the last step (or reset)."""
        w_p, w_w, i = self.w_p, self.w_w, self.i
        return Measurement(self.t, self.w_e, w_p, i * w_p, self.w_f, w_w, w_w * self.r, i,
                           self.fuel_rate, self.fuel_g, float(self.engine_on), float(self.l1),
                           float(self.l2), float(self.l3))

    # ------------------------------------------------------------------ step
    def step(self, cmd: ActuatorCommand, dt_s: float) -> None:
        """Advance the driveline by ``dt_s`` [s] under the actuator command ``cmd``.

        Phases, in order: clutch events (:meth:`_clutch_events`), variator ratio
        (:meth:`_variator`), engine and loss torques (:meth:`_torques`), dynamics
        (:meth:`_dynamics`), energy books (:meth:`_book_step`), stall, and the locks of
        clutches whose slip ended during the step (:meth:`_lock_at_slip_end`).
        """
        caps = (cmd.c1_torque_nm, cmd.c2_torque_nm if self.hybrid else 0.0, cmd.c3_torque_nm)
        self._clutch_events(caps, cmd.engine_on >= 0.5)
        i0 = self.i
        i1, di = self._variator(cmd.cvt_ratio, dt_s)
        start = (self.w_e, self.w_p, self.w_f, self.w_w)
        slips = self._slips()
        tq = self._torques(cmd, caps, slips)
        end, t_p, t_s, brake_acts, broke3 = self._dynamics(tq, caps[2], i1, di, dt_s)
        end = self._hardware_limits(start, end, i1)
        self._book_step(tq, caps, start, end, (i0, i1), (t_p, t_s), brake_acts, dt_s)
        w_e1 = end[0]
        if self.engine_on and w_e1 < 0.5 * self.p.engine_idle_speed_rad_s and tq.engine >= 0.0 \
                and self.t_on > STALL_GRACE_S:
            self.engine_on = False               # a running engine dragged below half its idle speed dies
            self.engine_stalls += 1
        self.t_on = self.t_on + dt_s if self.engine_on else 0.0
        self.i = i1
        self.w_e, self.w_p, self.w_f, self.w_w = end
        self.t_p = t_p
        self.fuel_rate = tq.fuel_rate_g_s
        self.fuel_g = self.fuel_g + tq.fuel_rate_g_s * dt_s
        self.t = self.t + dt_s
        self._lock_at_slip_end(caps, slips, broke3)

    def _clutch_events(self, caps: tuple[float, float, float], engine_on: bool) -> None:
        """Clutches released by the command open; the engine starts or stops; clutches commanded
        closed whose slip is already within ``clutch_lock_speed_tol_rad_s`` lock now (one whose
        slip crosses zero during the step locks at its end, :meth:`_lock_at_slip_end`).

        A start costs ``engine_start_fuel_g`` (booked as fuel; what does not become the engine's
        kinetic energy up to idle speed is the start loss); a stop spins the decoupled engine down
        (its kinetic energy is the stop loss).
        """
        cap1, cap2, cap3 = caps
        if self.l1 and cap1 <= 0.0:
            self.l1 = False
        if self.l2 and cap2 <= 0.0:
            self.l2 = False
        if self.l3 and cap3 <= 0.0:
            self.l3 = False
        book = self.book
        if not self.engine_on and engine_on:
            self.engine_on = True
            self.engine_starts += 1
            start_fuel = self.p.engine_start_fuel_g
            e_fuel = start_fuel * self.lhv_j_g
            self.fuel_g += start_fuel
            book.fuel += e_fuel
            ke0 = 0.5 * self.j_e * self.w_e ** 2
            if not self.l1:
                self.w_e = max(self.w_e, self.p.engine_idle_speed_rad_s)
            book.engine_start += e_fuel - (0.5 * self.j_e * self.w_e ** 2 - ke0)
        elif self.engine_on and not engine_on:
            self.engine_on = False
            if not self.l1:
                book.engine_stop += 0.5 * self.j_e * self.w_e ** 2
                self.w_e = 0.0
        tol = self.p.clutch_lock_speed_tol_rad_s
        if not self.l1 and cap1 > 0.0 and abs(self.w_e - self.w_p) < tol:
            self._lock(1)
        if self.hybrid and not self.l2 and cap2 > 0.0 and abs(self.w_f - self.i_f * self.w_p) < tol:
            self._lock(2)
        if not self.l3 and cap3 > 0.0 and abs(self.i * self.w_p - self.fd * self.w_w) < tol:
            self._lock(3)

    def _variator(self, ratio_cmd: float, dt_s: float) -> tuple[float, float]:
        """CVT ratio at the step's end and its rate [1/s]: a first-order lag of time constant
        ``cvt_ratio_time_constant_s`` toward the command, rate-limited to
        ``cvt_ratio_rate_max_per_s``, within ``cvt_ratio_min .. cvt_ratio_max``."""
        p = self.p
        rmin, rmax = p.cvt_ratio_min, p.cvt_ratio_max
        i0 = self.i
        target = min(rmax, max(rmin, ratio_cmd))
        rlim = p.cvt_ratio_rate_max_per_s
        rate = min(rlim, max(-rlim, (target - i0) / max(p.cvt_ratio_time_constant_s, dt_s)))
        i1 = min(rmax, max(rmin, i0 + rate * dt_s))
        return i1, (i1 - i0) / dt_s

    def _engine_torque(self, torque_cmd_nm: float) -> tuple[float, float]:
        """Engine brake torque [Nm] and fuel rate [g/s] at the step's start speed.

        Running: the command up to full load, fuelled by the map; a negative command above
        ``engine_cutoff_min_speed_rad_s`` is overrun with fuel cut-off (friction torque, no
        fuel) where ``engine_fuel_cutoff``; otherwise idling fuel at zero torque.  Stopped:
        motoring friction when dragged round by a locked C1.
        """
        w_e = self.w_e
        engine = self.engine
        if not self.engine_on:
            return (-engine.friction.at(w_e) if (self.l1 and w_e > 0.0) else 0.0), 0.0
        if torque_cmd_nm > 0.0:
            t_e = min(torque_cmd_nm, engine.full_load.at(w_e))
            return t_e, engine.fuel_g_s(w_e, t_e)
        if self.p.engine_fuel_cutoff and torque_cmd_nm < 0.0 and w_e >= self.p.engine_cutoff_min_speed_rad_s:
            return -engine.friction.at(w_e), 0.0
        return 0.0, engine.fuel_g_s(w_e, 0.0)

    def _torques(self, cmd: ActuatorCommand, caps: tuple[float, float, float],
                 slips: tuple[float, float, float]) -> StepTorques:
        """Engine, loss, clutch and road-load torques at the step's start state.

        Flywheel bearings/air: a loss power linear in speed between the seed's two figures;
        CVT pump ``cvt_pump_torque_nm`` (faded in below 1 rad/s of the primary); a slipping
        clutch transmits its capacity, an open one its drag (:func:`clutch_friction_torque`);
        road load eq. (3), ``T = c_d w_w^2 + T_r``; the brake torque as commanded.
        """
        t_e, fuel_rate = self._engine_torque(cmd.engine_torque_nm)
        w_e, w_p, w_f, w_w = self.w_e, self.w_p, self.w_f, self.w_w
        if self.hybrid:
            p_fl = self.fl_a + self.fl_b * w_f
            t_fl = max(0.0, p_fl) / max(1.0, w_f)
        else:
            t_fl = 0.0
        drag = self.p.clutch_drag_torque_nm
        cap1, cap2, cap3 = caps
        s1, s2, s3 = slips
        t1 = 0.0 if self.l1 else clutch_friction_torque(s1, cap1, drag, self.engine_on or w_e > 0.0)
        t2 = 0.0 if (self.l2 or not self.hybrid) else clutch_friction_torque(s2, cap2, drag, True)
        t3 = 0.0 if self.l3 else clutch_friction_torque(s3, cap3, drag, True)
        t_roll = self.t_roll * (w_w / ROLLING_FADE_SPEED_RAD_S if w_w < ROLLING_FADE_SPEED_RAD_S else 1.0)
        return StepTorques(fuel_rate, t_e, t_fl, self.p.cvt_pump_torque_nm * min(1.0, w_p), t1, t2, t3,
                           self.c_aero * w_w * w_w, t_roll, cmd.brake_torque_nm)

    def _dynamics(self, tq: StepTorques, cap3: float, i1: float, di: float,
                  dt_s: float) -> tuple[tuple[float, float, float, float], float, float, bool, bool]:
        """Explicit Euler step of the bodies: eq. (2) extended, or two bodies when C3 slips.

        Returns the speeds at the step's end ``(w_e, w_p, w_f, w_w)``, the primary and
        secondary torques of the variator [Nm], whether the friction brake acted and whether
        C3's lock broke.
        C3 locked: one degree of freedom, the wheels, with ``w_p = k w_w``, ``k = i_frg / i``;
        the variator efficiency eta (at the last step's primary torque) divides the power
        flow when it runs backwards.  A torque beyond C3's capacity breaks the lock from the
        next step.  C3 slipping or open: the primary group and the wheels each under their
        own torques, the wheels held at rest while the brake and rolling resistance hold them.
        """
        fd, i_f, i0 = self.fd, self.i_f, self.i
        w_e0, w_p0, w_f0, w_w0 = self.w_e, self.w_p, self.w_f, self.w_w
        l1, l2 = self.l1, self.l2
        j_w = self.j_w
        j_g = self._primary_group_inertia(l1, l2)
        t_g = -tq.pump + (tq.engine if l1 else tq.c1) + (-i_f * tq.flywheel_loss if l2 else i_f * tq.c2)
        eta = self.cvt_eta.at(self.t_p, i0)
        broke3 = False
        if self.l3:
            k = fd / i0
            dk = -k * di / i0
            brake_acts = w_w0 > 0.0
            t_load = tq.aero + tq.rolling + (tq.brake if brake_acts else 0.0)
            num = t_g - j_g * dk * w_w0
            a = (eta * k * num - t_load) / (j_w + eta * k * k * j_g)
            t_p = t_g - j_g * (k * a + dk * w_w0)
            e_used = eta
            if t_p < 0.0:
                e_used = 1.0 / eta
                a = (e_used * k * num - t_load) / (j_w + e_used * k * k * j_g)
                t_p = t_g - j_g * (k * a + dk * w_w0)
            t_s = e_used * t_p / i0
            w_w1 = max(w_w0 + a * dt_s, 0.0)
            w_p1 = w_w1 * fd / i1
            if abs(t_s) > cap3 * C3_BREAK_MARGIN:
                self.l3 = False
                broke3 = True
        else:
            t3 = tq.c3
            brake_acts = True
            t_p = t3 * i0 / eta if t3 > 0.0 else t3 * i0 * eta
            t_s = t3
            w_p1 = max(w_p0 + (t_g - t_p) / j_g * dt_s, 0.0)
            if w_w0 > 0.0 or t3 * fd > tq.rolling + tq.brake:
                w_w1 = max(w_w0 + (t3 * fd - tq.aero - tq.rolling - tq.brake) / j_w * dt_s, 0.0)
            else:
                w_w1 = w_w0
        if l1:
            w_e1 = w_p1
        elif self.engine_on:
            w_e1 = max(w_e0 + (tq.engine - tq.c1) / self.j_e * dt_s, 0.0)
        else:
            w_e1 = 0.0
        if l2:
            w_f1 = i_f * w_p1
        elif self.hybrid:
            w_f1 = max(w_f0 + (-tq.c2 - tq.flywheel_loss) / self.j_f * dt_s, 0.0)
        else:
            w_f1 = 0.0
        return (w_e1, w_p1, w_f1, w_w1), t_p, t_s, brake_acts, broke3

    def _book_step(self, tq: StepTorques, caps: tuple[float, float, float],
                   start: tuple[float, float, float, float], end: tuple[float, float, float, float],
                   ratios: tuple[float, float], variator_torques: tuple[float, float], brake_acts: bool,
                   dt_s: float) -> None:
        """Energy books of the step: every torque times its body's mean speed over the step.

        Fuel work ``fuel_rate * LHV``, the engine's loss (fuel work minus its shaft work), the
        flywheel loss, CVT pump and belt loss (primary power in minus secondary power out),
        aero drag and rolling resistance (eq. 3), the friction brake, and each slipping
        clutch's torque times its slip (C2's is the eq. (12) engagement loss), or its drag
        when open; the distance driven.
        """
        cap1, cap2, cap3 = caps
        w_e0, w_p0, w_f0, w_w0 = start
        w_e1, w_p1, w_f1, w_w1 = end
        i0, i1 = ratios
        t_p, t_s = variator_torques
        fd, i_f = self.fd, self.i_f
        h = 0.5 * dt_s
        wpm = (w_p0 + w_p1) * h
        wwm = (w_w0 + w_w1) * h
        wem = (w_e0 + w_e1) * h
        wfm = (w_f0 + w_f1) * h
        ws_sum = i0 * w_p0 + i1 * w_p1       # twice the mean secondary speed
        book = self.book
        e_fuel = tq.fuel_rate_g_s * dt_s * self.lhv_j_g
        book.fuel += e_fuel
        book.engine_loss += e_fuel - tq.engine * wem
        book.flywheel_loss += tq.flywheel_loss * wfm
        book.cvt_pump += tq.pump * wpm
        book.cvt_belt_loss += t_p * wpm - t_s * ws_sum * h
        book.aero_drag += tq.aero * wwm
        book.rolling_resistance += tq.rolling * wwm
        if brake_acts:
            book.friction_brake += tq.brake * wwm
        self.distance_m += wwm * self.r
        # each clutch's torque times its slip: an open clutch's drag, or the slip of an engaging one
        e1, e2, e3 = tq.c1 * (wem - wpm), tq.c2 * (wfm - i_f * wpm), tq.c3 * (ws_sum * h - fd * wwm)
        if cap1 <= 0.0:
            book.clutch_drag += e1
        else:
            book.c1_engagement += e1
        if cap2 <= 0.0:
            book.clutch_drag += e2
        else:
            book.c2_engagement += e2
        if cap3 <= 0.0:
            book.clutch_drag += e3
        else:
            book.c3_slip += e3

    # ------------------------------------------------------------------ books
    def books(self) -> dict[str, float]:
        """Energy books since reset [J]: every flow, the stored change and the residual."""
        b = self.book.as_dict()
        b["stored_change"] = self.stored_energy() - self.e_stored0
        out = sum(v for k, v in b.items() if k != "fuel")
        b["residual"] = b["fuel"] - out
        return b

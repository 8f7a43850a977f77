"""Run monitor: what a finished run is judged by, tracked tick by tick (ROS-free).

One :class:`RunMonitor` watches a run for the batch runner (:func:`flywheel_hybrid.model.sim.run`)
and for the plant node (``flywheel_hybrid.ros.nodes.plant_simulator``) alike: both hand it
the measurement that starts each tick (the state the controllers act on) and the final
state, so both report the same figures to the bit.  It tracks

- trace miss: ticks with ``|v - v_cycle| > trace_miss_tolerance_m_s``, in total and the
  longest single excursion (40 CFR 86.115-78(b): speed variations beyond the tolerance are
  acceptable only if they last less than 2 s on any occasion);
- the flywheel: minimum and maximum speed over the run, and the time spent outside the
  window ``flywheel_min_speed_rad_s .. flywheel_max_speed_rad_s``;
- the engine's highest speed;
- the SAE J2951 drive-quality metrics (:func:`drive_quality`), from the driven and the
  target speed sampled every ``drive_quality_sample_period_s``.
"""
from __future__ import annotations

import math
from typing import Any

from flywheel_hybrid.model.constants import G_M_S2
from flywheel_hybrid.model.cycles import Cycle
from flywheel_hybrid.model.param_types import ParamSet, model_params


class RunMonitor:
    """Per-tick bookkeeping of one run.

    Parameters
    ----------
    p : flywheel_hybrid.params.Params
        Parameter set (trace tolerance, flywheel window, vehicle road load and mass,
        drive-quality sampling and limits).
    cycle : Cycle
        The trace the driver follows.
    dt_s : float
        Control period [s].
    w_f0_rad_s : float
        Flywheel speed at the start of the run [rad/s] (0 for the direct driveline).
    """

    def __init__(self, p: ParamSet, cycle: Cycle, dt_s: float, w_f0_rad_s: float):
        self.p = model_params(p)           # typed fields: the compiled core reads them directly
        self.cycle = cycle
        self.dt_s = dt_s
        self.hybrid = p.driveline == "hybrid"
        self._tol = p.trace_miss_tolerance_m_s
        self._w_lo, self._w_hi = p.flywheel_min_speed_rad_s, p.flywheel_max_speed_rad_s
        self.miss_ticks = 0
        self._run = 0                       # ticks of the present excursion
        self.longest_miss_ticks = 0
        self.outside_ticks = 0
        self.w_f_min = self.w_f_max = w_f0_rad_s
        self.w_e_max = 0.0
        self._dq_period = p.drive_quality_sample_period_s
        self._dq_next = 0.0                 # next drive-quality sample time [s]
        self.samples: list[tuple[float, float, float]] = []     # (t_s, v_driven, v_target)

    def tick(self, t_s: float, v_m_s: float, v_ref_m_s: float, w_f_rad_s: float, w_e_rad_s: float) -> None:
        """Book the state that starts a tick.

        Parameters
        ----------
        t_s : float
            Time of the state [s].
        v_m_s, v_ref_m_s : float
            Vehicle speed and the cycle's speed at ``t_s`` [m/s].
        w_f_rad_s, w_e_rad_s : float
            Flywheel and engine speed [rad/s].
        """
        if abs(v_m_s - v_ref_m_s) > self._tol:
            self.miss_ticks += 1
            self._run += 1
            if self._run > self.longest_miss_ticks:
                self.longest_miss_ticks = self._run
        else:
            self._run = 0
        self._speeds(w_f_rad_s, w_e_rad_s)
        if self.hybrid and not (self._w_lo <= w_f_rad_s <= self._w_hi):
            self.outside_ticks += 1
        if t_s >= self._dq_next - 0.5 * self.dt_s:
            self.samples.append((t_s, v_m_s, v_ref_m_s))
            self._dq_next += self._dq_period

    def _speeds(self, w_f: float, w_e: float) -> None:
        if w_f < self.w_f_min:
            self.w_f_min = w_f
        elif w_f > self.w_f_max:
            self.w_f_max = w_f
        if w_e > self.w_e_max:
            self.w_e_max = w_e

    def results(self, t_s: float, v_m_s: float, w_f_rad_s: float, w_e_rad_s: float) -> dict:
        """The monitor's result keys, the state after the last step included (that state is
        not booked, so asking twice gives the same answer).

        Parameters
        ----------
        t_s, v_m_s, w_f_rad_s, w_e_rad_s : float
            Time [s], vehicle speed [m/s], flywheel and engine speed [rad/s] after the last step.
        """
        dt = self.dt_s
        out: dict[str, Any] = {
            "trace_miss_s": self.miss_ticks * dt,
            "trace_miss_longest_s": self.longest_miss_ticks * dt,
            "flywheel_speed_min_rad_s": min(self.w_f_min, w_f_rad_s) if self.hybrid else None,
            "flywheel_speed_max_rad_s": max(self.w_f_max, w_f_rad_s) if self.hybrid else None,
            "flywheel_window_violation_s": self.outside_ticks * dt,
            "engine_speed_max_rad_s": max(self.w_e_max, w_e_rad_s),
        }
        samples = self.samples
        if t_s >= self._dq_next - 0.5 * dt:
            samples = samples + [(t_s, v_m_s, self.cycle.speed(t_s))]
        out["drive_quality"] = judge(self.p, drive_quality(self.p, samples), out["trace_miss_longest_s"])
        return out


def _trace_sums(t: list[float], speeds: list[float], m_e: float, a0: float,
                c2: float) -> tuple[float, float, float, float]:
    """Cycle energy, distance, absolute speed change and positive inertial work of one trace
    (``speeds`` at the times ``t``)."""
    ce = dist = asc = iw = 0.0
    for k in range(1, len(t)):
        h = t[k] - t[k - 1]
        va, vb = speeds[k - 1], speeds[k]
        v = 0.5 * (va + vb)
        d = v * h
        a = (vb - va) / h
        f_inertia = m_e * a
        f = (a0 if v > 0.0 else 0.0) + c2 * v * v + f_inertia
        if f > 0.0:
            ce += f * d
        if f_inertia > 0.0:
            iw += f_inertia * d
        asc += abs(vb - va)
        dist += d
    return ce, dist, asc, iw


def _rating(driven: float, target: float) -> float | None:
    """``100 (driven - target) / target``; None when the target's sum is 0 or so small (a trace of
    denormal speeds) that the rating is not a finite number."""
    return _finite(100.0 * (driven - target) / target) if target > 0.0 else None


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def drive_quality(p: ParamSet, samples: list[tuple[float, float, float]]) -> dict:
    """SAE J2951 (Jan 2014) drive-quality metrics of a driven trace against its target.

    Definitions as J2951 gives them (see also the summary in UN GTR 15 "drive trace
    indices"), on samples ``i`` every ``drive_quality_sample_period_s`` (J2951: 10 Hz),
    each interval with mean speed ``v``, acceleration ``a`` and distance ``d = v dt``:

    - road-load force ``F = A + B v + C v^2 + M_e a``: here ``A = m g c_r`` (while moving),
      ``B = 0``, ``C = rho Cd A / 2`` (the model's own road load, eq. 3) and ``M_e = m +
      J_wheel / r^2`` (the model's effective mass; J2951 uses 1.015 x the test weight);
    - cycle energy ``CE = sum(F d, F > 0)``; distance ``D = sum(d)``; absolute speed
      change ``ASC = sum(|v_i - v_i-1|)``; inertial work ``IW = sum(M_e a d, a > 0)``;
    - energy rating ``ER = (CE_D - CE_T) / CE_T``, distance rating ``DR = (D_D - D_T) /
      D_T``, energy economy rating ``EER = 1 - (D_D / CE_D) / (D_T / CE_T)``, absolute speed
      change rating ``ASCR = (ASC_D - ASC_T) / ASC_T``, inertial work rating ``IWR =
      (IW_D - IW_T) / IW_T``, all in per cent (D = driven, T = target);
    - ``RMSSE = sqrt(mean((v_D - v_T)^2))`` over the samples [m/s; km/h also given].

    Parameters
    ----------
    p : flywheel_hybrid.params.Params
        Vehicle mass, wheel inertia and radius, rolling and aero coefficients.
    samples : list of (t_s, v_driven_m_s, v_target_m_s)
        The sampled traces.

    Returns
    -------
    dict
        ``energy_rating_pct``, ``distance_rating_pct``, ``energy_economy_rating_pct``,
        ``absolute_speed_change_rating_pct``, ``inertial_work_rating_pct`` (each None when
        the target's sum is 0), ``rms_speed_error_m_s``, ``rms_speed_error_km_h``.
    """
    r = p.wheel_radius_m
    m_e = p.vehicle_mass_kg + p.wheel_inertia_kg_m2 / (r * r)
    a0 = p.vehicle_mass_kg * G_M_S2 * p.rolling_resistance_coeff
    c2 = 0.5 * p.air_density_kg_m3 * p.drag_area_m2
    t = [s[0] for s in samples]
    ce_d, d_d, asc_d, iw_d = _trace_sums(t, [s[1] for s in samples], m_e, a0, c2)
    ce_t, d_t, asc_t, iw_t = _trace_sums(t, [s[2] for s in samples], m_e, a0, c2)
    eer = None
    if ce_t > 0.0 and ce_d > 0.0 and d_t > 0.0:
        eer = _finite(100.0 * (1.0 - (d_d / ce_d) / (d_t / ce_t)))
    n = len(samples)
    rmsse = math.sqrt(sum((vd - vt) ** 2 for _, vd, vt in samples) / n) if n else 0.0
    return {"energy_rating_pct": _rating(ce_d, ce_t), "distance_rating_pct": _rating(d_d, d_t),
            "energy_economy_rating_pct": eer, "absolute_speed_change_rating_pct": _rating(asc_d, asc_t),
            "inertial_work_rating_pct": _rating(iw_d, iw_t), "rms_speed_error_m_s": rmsse,
            "rms_speed_error_km_h": 3.6 * rmsse}


def judge(p: ParamSet, dq: dict, longest_miss_s: float) -> dict:
    """Add ``within_tolerance`` and ``reasons`` to drive-quality metrics.

    Limits (parameters): ER, DR and EER within +-``drive_quality_rating_limit_pct``; IWR in
    ``drive_quality_iwr_min_pct .. drive_quality_iwr_max_pct`` (UN GTR 15); RMSSE at most
    ``drive_quality_rmsse_max_m_s`` (UN GTR 15: 1.3 km/h); no single trace excursion longer
    than ``drive_quality_max_excursion_s`` (40 CFR 86.115-78: 2 s).  A rating that cannot be
    formed (target sum 0) is a reason too.  ASCR is reported, not judged (J2951 gives no limit).
    """
    reasons = []
    lim = p.drive_quality_rating_limit_pct
    for key, name in (("energy_rating_pct", "ER"), ("distance_rating_pct", "DR"),
                      ("energy_economy_rating_pct", "EER")):
        v = dq[key]
        if v is None:
            reasons.append(f"{name} undefined (the target trace's sum is 0)")
        elif abs(v) > lim:
            reasons.append(f"{name} {v:+.2f} % outside +-{lim:g} %")
    iwr, lo, hi = dq["inertial_work_rating_pct"], p.drive_quality_iwr_min_pct, p.drive_quality_iwr_max_pct
    if iwr is None:
        reasons.append("IWR undefined (the target trace never accelerates)")
    elif not lo <= iwr <= hi:
        reasons.append(f"IWR {iwr:+.2f} % outside {lo:g} .. {hi:g} %")
    if dq["rms_speed_error_m_s"] > p.drive_quality_rmsse_max_m_s:
        reasons.append(f"RMSSE {dq['rms_speed_error_km_h']:.2f} km/h above "
                       f"{3.6 * p.drive_quality_rmsse_max_m_s:.2f} km/h")
    if longest_miss_s > p.drive_quality_max_excursion_s:
        reasons.append(f"a trace excursion of {longest_miss_s:.2f} s (longer than "
                       f"{p.drive_quality_max_excursion_s:g} s)")
    return dict(dq, within_tolerance=not reasons, reasons=reasons)

"""Driveline parts without state of their own: variator efficiency, clutch friction, eq. (2) (ROS-free)."""
from __future__ import annotations

from typing import Final

from flywheel_hybrid.model.param_types import ParamSet
from flywheel_hybrid.model.tables import Table2D

#: slip over which a clutch's friction torque goes smoothly through zero [rad/s]
#: (a near-zero slip does not chatter)
CLUTCH_SMOOTHING_SLIP_RAD_S: Final = 0.05


def wheel_acceleration_eq2(i_cvt: float, di_cvt_dt: float, w_w: float, t_e: float, t_w: float, j_e: float,
                           j_f: float, i_f: float, j_w: float, i_frg: float) -> float:
    """Seed eq. (2), with the derivative term as corrected in REFERENCE.md [rad/s^2].

    ``(i^2 i_frg T_e + di/dt (J_e + i_f^2 J_f) w_w - i^3 i_frg^2 T_w) /
    (i (i^2 i_frg^2 J_w + J_e + i_f^2 J_f))`` for a lossless driveline with C1 = C2 = C3 = 1.

    Parameters
    ----------
    i_cvt, di_cvt_dt : float
        CVT ratio [-] and its rate [1/s].
    w_w : float
        Wheel speed [rad/s].
    t_e, t_w : float
        Engine torque and wheel load torque [Nm].
    j_e, j_f, j_w : float
        Engine, flywheel and wheel inertia [kg m^2].
    i_f, i_frg : float
        Flywheel gear and final reduction speed ratios [-] (``w_w = i_frg w_s``).
    """
    j_p = j_e + i_f * i_f * j_f
    num = i_cvt ** 2 * i_frg * t_e + di_cvt_dt * j_p * w_w - i_cvt ** 3 * i_frg ** 2 * t_w
    return num / (i_cvt * (i_cvt ** 2 * i_frg ** 2 * j_w + j_p))


class CvtEfficiency:
    """Variator efficiency eta(|T_p|, i_CVT) from the config table (edges held outside).

    Parameters
    ----------
    p : flywheel_hybrid.params.Params
        ``cvt_eff_torque_nm``, ``cvt_eff_ratio``, ``cvt_eff_table`` and the ablation switch
        ``cvt_lossless`` (efficiency 1).
    """

    def __init__(self, p: ParamSet):
        self._t = Table2D(p.cvt_eff_torque_nm, p.cvt_eff_ratio, p.cvt_eff_table)
        self.lossless = p.cvt_lossless

    def at(self, torque_nm: float, ratio: float) -> float:
        """Efficiency [-] at primary torque ``torque_nm`` [Nm] (either sign) and ratio ``ratio`` [-]."""
        if self.lossless:
            return 1.0
        return self._t.at(abs(torque_nm), ratio)


def flywheel_loss_line(p: ParamSet) -> tuple[float, float]:
    """The flywheel's power loss line ``P = a + b w_f`` through its losses at w_f^min and w_f^max (seed IV).

    Parameters
    ----------
    p : flywheel_hybrid.params.Params
        ``flywheel_min/max_speed_rad_s``, ``flywheel_loss_at_min/max_w``.

    Returns
    -------
    tuple of float
        ``(a [W], b [W s/rad])``; the loss is this line, not below 0 W.
    """
    w_min, w_max = p.flywheel_min_speed_rad_s, p.flywheel_max_speed_rad_s
    b = (p.flywheel_loss_at_max_w - p.flywheel_loss_at_min_w) / (w_max - w_min)
    return p.flywheel_loss_at_min_w - b * w_min, b


def clutch_friction_torque(slip_rad_s: float, capacity_nm: float, drag_nm: float, active: bool) -> float:
    """Torque a slipping clutch transmits in the direction of its slip [Nm].

    Parameters
    ----------
    slip_rad_s : float
        Input minus output speed [rad/s].
    capacity_nm : float
        Commanded capacity [Nm]; <= 0 means open.
    drag_nm : float
        Drag torque of the open clutch (seed IV) [Nm].
    active : bool
        Whether the open clutch drags (its input turns).
    """
    t = capacity_nm if capacity_nm > 0.0 else (drag_nm if active else 0.0)
    if t == 0.0:
        return 0.0
    if slip_rad_s > CLUTCH_SMOOTHING_SLIP_RAD_S:
        return t
    if slip_rad_s < -CLUTCH_SMOOTHING_SLIP_RAD_S:
        return -t
    return t * slip_rad_s / CLUTCH_SMOOTHING_SLIP_RAD_S

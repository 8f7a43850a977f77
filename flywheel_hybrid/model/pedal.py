"""Pedal translation, eq. (6): drive and brake pedal and vehicle speed -> desired wheel power.

The seed leaves the map f(alpha, beta) open (sec. III).  This one is *assumed*, in the
style of Autoware's accel map: the drive pedal asks a share of the traction envelope
``F_max(v) = min(pedal_max_drive_force_n, pedal_max_drive_power_w / v)`` (constant force at
low speed, constant power above), the brake pedal a share of ``pedal_max_brake_force_n``;
the two add.  ``P_wd = F v``; the desired wheel torque ``F r_w`` is carried too because
at standstill the power is zero while a launch still needs a torque.
Out-of-range pedals are refused by the signal validation before they get here.
"""
from __future__ import annotations

from flywheel_hybrid.model.param_types import ParamSet
from flywheel_hybrid.model.signals import Pedals, WheelDemand


class PedalMap:
    """Pedals + speed -> :class:`WheelDemand`, and its inverse for the driver model."""

    def __init__(self, p: ParamSet):
        self.f_drive = p.pedal_max_drive_force_n
        self.p_drive = p.pedal_max_drive_power_w
        self.f_brake = p.pedal_max_brake_force_n
        self.r = p.wheel_radius_m

    def drive_force_max(self, v_m_s: float) -> float:
        """Traction force at full drive pedal [N] at speed ``v_m_s`` [m/s]."""
        f = self.p_drive / v_m_s if v_m_s > 1e-3 else self.f_drive
        return f if f < self.f_drive else self.f_drive

    def step(self, pedals: Pedals, v_m_s: float) -> WheelDemand:
        """Desired wheel power [W] and torque [Nm] for these pedals at ``v_m_s`` [m/s]."""
        # drive_force_max() inlined (runs every tick)
        f_drive = self.f_drive
        f_max = self.p_drive / v_m_s if v_m_s > 1e-3 else f_drive
        f_max = f_max if f_max < f_drive else f_drive
        force = pedals.drive_pedal * f_max - pedals.brake_pedal * self.f_brake
        return WheelDemand(force * v_m_s, force * self.r)

    def pedals_for_force(self, force_n: float, v_m_s: float) -> Pedals:
        """Pedal positions that ask ``force_n`` [N] at ``v_m_s`` (clipped to 0..1)."""
        if force_n >= 0.0:
            # drive_force_max() inlined (the driver model calls this every tick)
            f_drive = self.f_drive
            f_max = self.p_drive / v_m_s if v_m_s > 1e-3 else f_drive
            a = force_n / (f_max if f_max < f_drive else f_drive)
            return Pedals(a if a < 1.0 else 1.0, 0.0)
        b = -force_n / self.f_brake
        return Pedals(0.0, b if b < 1.0 else 1.0)

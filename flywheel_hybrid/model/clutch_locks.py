"""Clutch locks around the CVT primary, the hub of the driveline's star (ROS-free).

The bodies locked to the primary by closed, non-slipping clutches form one group: the
engine by C1, the flywheel (geared by i_f) by C2, the vehicle (through the CVT ratio and the
final drive) by C3.  Locking a clutch snaps its free body onto the group with momentum
conservation; the kinetic energy the snap destroys is that clutch's slip loss (for C2 onto
a still primary the eq. (12) engagement loss).  The hardware speed limits of the engine and
the flywheel hold the group (or the free body) at the limit.

:class:`PrimaryGroup` is the part of :class:`flywheel_hybrid.model.plant.Driveline` that
does this; it uses the driveline's state (``w_e, w_p, w_f, w_w, i, l1, l2, l3``), inertias
(``j_e, j_f, j_p0, j_w``), ratios (``i_f, fd``), ``book``, parameters ``p``, the speed limits
``engine_limit_rad_s``, ``flywheel_limit_rad_s`` and the counter ``limit_breaches``.
"""
from __future__ import annotations


from flywheel_hybrid.model.books import EnergyBooks
from flywheel_hybrid.model.param_types import ModelParams


class PrimaryGroup:
    """Inertia of the primary group, clutch locks, the slip-end lock check and the speed limits."""

    # The driveline state, inertias, ratios and limits this part works on (set by Driveline).
    p: ModelParams
    w_e: float
    w_p: float
    w_f: float
    w_w: float
    i: float
    l1: bool
    l2: bool
    l3: bool
    j_e: float
    j_f: float
    j_p0: float
    j_w: float
    i_f: float
    fd: float
    hybrid: bool
    book: EnergyBooks
    engine_limit_rad_s: float
    flywheel_limit_rad_s: float
    limit_breaches: int

    def _primary_group_inertia(self, l1: bool, l2: bool) -> float:
        """Inertia of the primary with the engine (C1) and the flywheel (C2) if locked [kg m^2]."""
        return self.j_p0 + (self.j_e if l1 else 0.0) + (self.j_f * self.i_f * self.i_f if l2 else 0.0)

    def _group_inertia(self) -> float:
        """Inertia of every body locked to the primary, reflected to it [kg m^2]."""
        j = self._primary_group_inertia(self.l1, self.l2)
        if self.l3:
            k = self.i / self.fd
            j += self.j_w * k * k
        return j

    def _snap(self, j_body: float, w_body: float) -> float:
        """Lock a body (inertia and speed reflected to the primary) onto the primary group.

        Momentum is conserved; returns the kinetic energy the snap destroys [J], which the caller
        books as the clutch's loss (for C2 onto a still primary this is the eq. (12) engagement loss).
        """
        j_g = self._group_inertia()
        w_new = (j_g * self.w_p + j_body * w_body) / (j_g + j_body)
        loss = 0.5 * (j_g * self.w_p ** 2 + j_body * w_body ** 2 - (j_g + j_body) * w_new ** 2)
        self._set_primary(w_new)
        return loss

    def _lock(self, n: int) -> bool:
        """Lock clutch ``n`` (1, 2 or 3): snap its free body onto the primary group.

        Returns whether it locked (C3 cannot at a zero ratio).
        """
        if n == 1:
            self.book.c1_engagement += self._snap(self.j_e, self.w_e)
            self.l1 = True
            self.w_e = self.w_p
        elif n == 2:
            i_f = self.i_f
            self.book.c2_engagement += self._snap(self.j_f * i_f * i_f, self.w_f / i_f)
            self.l2 = True
            self.w_f = i_f * self.w_p
        else:
            k = self.i / self.fd
            if k <= 0.0:
                return False
            self.book.c3_slip += self._snap(self.j_w * k * k, self.w_w / k)
            self.l3 = True
            self.w_w = self.w_p * k
        return True

    def _set_primary(self, w: float) -> None:
        self.w_p = w
        if self.l1:
            self.w_e = w
        if self.l2:
            self.w_f = self.i_f * w
        if self.l3:
            self.w_w = w * self.i / self.fd

    def _slips(self) -> tuple[float, float, float]:
        """Slip of C1 (engine - primary), C2 (flywheel - i_f primary), C3 (secondary - i_frg wheel) [rad/s]."""
        w_p = self.w_p
        return self.w_e - w_p, self.w_f - self.i_f * w_p, self.i * w_p - self.fd * self.w_w

    def _lock_at_slip_end(self, caps: tuple[float, float, float], slips: tuple[float, float, float],
                          broke3: bool) -> None:
        """A commanded clutch whose slip changed sign during the step (or ended it within the
        tolerance) locks at the step's end, whatever the next command and however long the
        step (a step-late check lets a coarse step overshoot the zero and the synchronisation
        chase it).  A C3 whose lock broke this step stays slipping."""
        tol = self.p.clutch_lock_speed_tol_rad_s
        e1, e2, e3 = self._slips()
        s1, s2, s3 = slips
        cap1, cap2, cap3 = caps
        if not self.l1 and cap1 > 0.0 and (abs(e1) < tol or e1 * s1 < 0.0):
            self._lock(1)
        if self.hybrid and not self.l2 and cap2 > 0.0 and (abs(e2) < tol or e2 * s2 < 0.0):
            self._lock(2)
        if not self.l3 and cap3 > 0.0 and not broke3 and (abs(e3) < tol or e3 * s3 < 0.0):
            self._lock(3)

    def _hardware_limits(self, start: tuple[float, float, float, float], end: tuple[float, float, float, float],
                         i1: float) -> tuple[float, float, float, float]:
        """Speeds at the step's end held within what the hardware allows.

        An engine above :attr:`engine_limit_rad_s` or a flywheel above
        :attr:`flywheel_limit_rad_s` is held at the limit, with every body locked to it (the
        primary group); the work of the holding torque over the step's mean speeds (each body's
        ``J (w_free - w_held) (w_start + w_held) / 2``) is booked as ``overspeed_clamp`` and the
        step counts as a limit breach.  The controllers' safety layer keeps a working
        graph below these limits.
        """
        w_e, w_p, w_f, w_w = end
        w_p_new = w_p
        breach = False
        if w_e > self.engine_limit_rad_s:
            breach = True
            if self.l1:
                w_p_new = min(w_p_new, self.engine_limit_rad_s)
            else:
                w_e = self.engine_limit_rad_s
        if w_f > self.flywheel_limit_rad_s:
            breach = True
            if self.l2:
                w_p_new = min(w_p_new, self.flywheel_limit_rad_s / self.i_f)
            else:
                w_f = self.flywheel_limit_rad_s
        if not breach:
            return end
        self.limit_breaches += 1
        if w_p_new != w_p:
            w_p = w_p_new
            if self.l1:
                w_e = w_p
            if self.l2:
                w_f = self.i_f * w_p
            if self.l3:
                w_w = w_p * i1 / self.fd
        clamped = (w_e, w_p, w_f, w_w)
        inertias = (self.j_e, self.j_p0, self.j_f, self.j_w)
        self.book.overspeed_clamp += sum(j * (w1 - wc) * 0.5 * (w0 + wc)
                                         for j, w0, w1, wc in zip(inertias, start, end, clamped))
        return clamped

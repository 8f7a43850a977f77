"""The signals that flow between the driveline components (ROS-free).

Each signal is a small record of floats whose field order, units and valid ranges are the
single source of the topic contract (``flywheel_hybrid.ros.contract`` carries them over
``std_msgs/Float64MultiArray`` with the tick number first; ``msg_defs/`` documents them).
The batch runner passes these records between the components directly; the nodes pass
them over DDS.  :meth:`Signal.from_values` is the one validation path for both: it refuses
non-finite, out-of-range or wrongly sized input with a reason.
"""
from __future__ import annotations

import math
from typing import ClassVar, Final, NamedTuple, Sequence

from flywheel_hybrid.model.compiled import mypyc_attr


class Field(NamedTuple):
    """One element of a signal: name, SI unit, inclusive valid range, meaning."""

    name: str
    unit: str
    lo: float
    hi: float
    doc: str


class SignalError(ValueError):
    """A signal was refused; the message names the signal, the element and the reason."""


@mypyc_attr(acyclic=True)
class Signal:
    """Base of the signal records.

    A record is a class of floats: its constructor takes the elements positionally in contract
    order (what the type checker and the compiled core see; a plain ``__init__`` compiles to native
    code, where a dataclass's generated one would stay interpreted), and ``FIELDS`` says for each
    its name, unit, range and meaning (the contract), checked at import against the constructor.
    The loop makes one record of each kind every tick: a record holds floats only, so compiled it
    is outside the garbage collector and reuses the last tick's freed instance
    (``@mypyc_attr(acyclic=True, free_list_len=1)``, :mod:`flywheel_hybrid.model.compiled`).
    """

    FIELDS: ClassVar[tuple[Field, ...]] = ()

    def to_list(self) -> list[float]:
        """Values in contract order."""
        return [getattr(self, f.name) for f in self.FIELDS]

    @classmethod
    def from_values(cls, values: Sequence[float]) -> "Signal":
        """Build a record from contract-ordered values, refusing bad input.

        Raises
        ------
        SignalError
            Wrong length, non-finite element, or element outside its valid range.
        """
        fields = cls.FIELDS
        if len(values) != len(fields):
            raise SignalError(f"{cls.__name__}: expected {len(fields)} values, got {len(values)}")
        for f, v in zip(fields, values):
            if not math.isfinite(v):
                raise SignalError(f"{cls.__name__}.{f.name}: not finite ({v})")
            if v < f.lo or v > f.hi:
                raise SignalError(f"{cls.__name__}.{f.name}: {v} outside [{f.lo}, {f.hi}] {f.unit}")
        return cls(*values)

    @classmethod
    def labels(cls) -> list[str]:
        """Field names in contract order."""
        return [f.name for f in cls.FIELDS]

    def __repr__(self) -> str:
        inner = ", ".join(f"{f.name}={getattr(self, f.name)!r}" for f in self.FIELDS)
        return f"{type(self).__name__}({inner})"

    def __eq__(self, other) -> bool:
        return type(self) is type(other) and self.to_list() == other.to_list()

    def __reduce__(self):
        """Pickled as its values in contract order (the compiled core's records have no default pickling)."""
        return (type(self), tuple(self.to_list()))


_INF: Final = math.inf


def _contract(record: type, fields: tuple[Field, ...]) -> tuple[Field, ...]:
    """A record's ``FIELDS``, checked against its constructor: the i-th positional value must land
    in the element ``FIELDS[i]`` names (so the two declarations cannot drift apart)."""
    probe = record(*(float(i) for i in range(len(fields))))
    for i, f in enumerate(fields):
        if getattr(probe, f.name, None) != float(i):
            raise TypeError(f"{record.__name__}: positional value {i} is not the element {f.name!r} of its FIELDS")
    return fields


@mypyc_attr(acyclic=True, free_list_len=1)
class Measurement(Signal):
    """What the driveline (plant or vehicle bus) reports each tick."""

    def __init__(self, t_s: float, engine_speed_rad_s: float, primary_speed_rad_s: float,
                 secondary_speed_rad_s: float, flywheel_speed_rad_s: float, wheel_speed_rad_s: float,
                 vehicle_speed_m_s: float, cvt_ratio: float, fuel_rate_g_s: float, fuel_used_g: float,
                 engine_on: float, c1_locked: float, c2_locked: float, c3_locked: float) -> None:
        self.t_s = t_s
        self.engine_speed_rad_s = engine_speed_rad_s
        self.primary_speed_rad_s = primary_speed_rad_s
        self.secondary_speed_rad_s = secondary_speed_rad_s
        self.flywheel_speed_rad_s = flywheel_speed_rad_s
        self.wheel_speed_rad_s = wheel_speed_rad_s
        self.vehicle_speed_m_s = vehicle_speed_m_s
        self.cvt_ratio = cvt_ratio
        self.fuel_rate_g_s = fuel_rate_g_s
        self.fuel_used_g = fuel_used_g
        self.engine_on = engine_on
        self.c1_locked = c1_locked
        self.c2_locked = c2_locked
        self.c3_locked = c3_locked


Measurement.FIELDS = _contract(Measurement, (
    Field("t_s", "s", 0.0, _INF, "time of the sample"),
    Field("engine_speed_rad_s", "rad/s", 0.0, 2000.0, "engine speed w_e"),
    Field("primary_speed_rad_s", "rad/s", 0.0, 2000.0, "CVT primary speed w_p"),
    Field("secondary_speed_rad_s", "rad/s", 0.0, 5000.0, "CVT secondary speed w_s"),
    Field("flywheel_speed_rad_s", "rad/s", 0.0, 5000.0, "flywheel speed w_f"),
    Field("wheel_speed_rad_s", "rad/s", 0.0, 1000.0, "wheel speed w_w"),
    Field("vehicle_speed_m_s", "m/s", 0.0, 200.0, "vehicle speed"),
    Field("cvt_ratio", "-", 0.0, 10.0, "actual CVT ratio i_CVT = w_s / w_p"),
    Field("fuel_rate_g_s", "g/s", 0.0, 100.0, "engine fuel rate"),
    Field("fuel_used_g", "g", 0.0, _INF, "fuel used since the start"),
    Field("engine_on", "-", 0.0, 1.0, "1 = engine running"),
    Field("c1_locked", "-", 0.0, 1.0, "1 = C1 closed without slip"),
    Field("c2_locked", "-", 0.0, 1.0, "1 = C2 closed without slip"),
    Field("c3_locked", "-", 0.0, 1.0, "1 = C3 closed without slip"),
))


@mypyc_attr(acyclic=True, free_list_len=1)
class Pedals(Signal):
    """Driver's pedal positions."""

    def __init__(self, drive_pedal: float, brake_pedal: float) -> None:
        self.drive_pedal = drive_pedal
        self.brake_pedal = brake_pedal


Pedals.FIELDS = _contract(Pedals, (
    Field("drive_pedal", "-", 0.0, 1.0, "drive pedal alpha, 0 = released, 1 = floored"),
    Field("brake_pedal", "-", 0.0, 1.0, "brake pedal beta, 0 = released, 1 = floored"),
))


@mypyc_attr(acyclic=True, free_list_len=1)
class WheelDemand(Signal):
    """Pedal translation output, eq. (6)."""

    def __init__(self, power_w: float, torque_nm: float) -> None:
        self.power_w = power_w
        self.torque_nm = torque_nm


WheelDemand.FIELDS = _contract(WheelDemand, (
    Field("power_w", "W", -1.0e6, 1.0e6, "desired wheel power P_wd"),
    Field("torque_nm", "Nm", -2.0e4, 2.0e4, "desired wheel torque (P_wd / w_w; defined at standstill)"),
))


@mypyc_attr(acyclic=True, free_list_len=1)
class Setpoints(Signal):
    """Steering management output, eqs. (9)-(11) and the clutch table."""

    def __init__(self, cvt_ratio: float, engine_torque_nm: float, engine_speed_target_rad_s: float, engine_on: float,
                 c1: float, c2: float, c3: float, c3_torque_nm: float, brake_torque_nm: float, mode: float,
                 primary_speed_target_rad_s: float) -> None:
        self.cvt_ratio = cvt_ratio
        self.engine_torque_nm = engine_torque_nm
        self.engine_speed_target_rad_s = engine_speed_target_rad_s
        self.engine_on = engine_on
        self.c1 = c1
        self.c2 = c2
        self.c3 = c3
        self.c3_torque_nm = c3_torque_nm
        self.brake_torque_nm = brake_torque_nm
        self.mode = mode
        self.primary_speed_target_rad_s = primary_speed_target_rad_s


Setpoints.FIELDS = _contract(Setpoints, (
    Field("cvt_ratio", "-", 0.01, 10.0, "desired CVT ratio i_CVT,d, eq. (11)"),
    Field("engine_torque_nm", "Nm", -1000.0, 1000.0, "engine torque setpoint (Gamma(w_p) when hybrid)"),
    Field("engine_speed_target_rad_s", "rad/s", 0.0, 2000.0, "engine speed to hold (0 = torque control)"),
    Field("engine_on", "-", 0.0, 1.0, "1 = engine requested running"),
    Field("c1", "-", 0.0, 1.0, "C1 requested closed"),
    Field("c2", "-", 0.0, 1.0, "C2 requested closed"),
    Field("c3", "-", 0.0, 1.0, "C3 requested closed"),
    Field("c3_torque_nm", "Nm", 0.0, 5000.0, "C3 torque capacity while it slips (launch), 0 = full"),
    Field("brake_torque_nm", "Nm", 0.0, 1.0e5, "friction brake torque at the wheels"),
    Field("mode", "-", 0.0, 7.0, "driveline mode (flywheel_hybrid.model.modes.Mode)"),
    Field("primary_speed_target_rad_s", "rad/s", 0.0, 2000.0, "w_p,d solved from eq. (10)"),
))


@mypyc_attr(acyclic=True, free_list_len=1)
class ActuatorCommand(Signal):
    """Component controllers' commands: what a real driveline takes."""

    def __init__(self, engine_on: float, engine_torque_nm: float, cvt_ratio: float, c1_torque_nm: float,
                 c2_torque_nm: float, c3_torque_nm: float, brake_torque_nm: float) -> None:
        self.engine_on = engine_on
        self.engine_torque_nm = engine_torque_nm
        self.cvt_ratio = cvt_ratio
        self.c1_torque_nm = c1_torque_nm
        self.c2_torque_nm = c2_torque_nm
        self.c3_torque_nm = c3_torque_nm
        self.brake_torque_nm = brake_torque_nm


ActuatorCommand.FIELDS = _contract(ActuatorCommand, (
    Field("engine_on", "-", 0.0, 1.0, "1 = run the engine (start if stopped)"),
    Field("engine_torque_nm", "Nm", -1000.0, 1000.0, "engine brake torque command (<= 0: overrun)"),
    Field("cvt_ratio", "-", 0.01, 10.0, "variator ratio command"),
    Field("c1_torque_nm", "Nm", 0.0, 5000.0, "C1 torque capacity (0 = open)"),
    Field("c2_torque_nm", "Nm", 0.0, 5000.0, "C2 torque capacity (0 = open)"),
    Field("c3_torque_nm", "Nm", 0.0, 5000.0, "C3 torque capacity (0 = open)"),
    Field("brake_torque_nm", "Nm", 0.0, 1.0e5, "friction brake torque at the wheels"),
))


ALL_SIGNALS = (Measurement, Pedals, WheelDemand, Setpoints, ActuatorCommand)

"""The eight clutch modes of the seed's truth table (sec. III) as one explicit type (ROS-free)."""
from __future__ import annotations

import enum
from typing import Final


class Mode(enum.IntEnum):
    """Driveline mode; the value is the number carried on the ``mode`` contract field.

    The clutch states ``(C1, C2, C3)`` (1 = closed) are :attr:`clutches`.
    """

    IDLE_1 = 0
    IDLE_2 = 1
    IDLE_3 = 2
    IDLE_4 = 3
    FLYWHEEL = 4
    CHARGING = 5
    DIRECT = 6
    HYBRID = 7

    @property
    def clutches(self) -> tuple[int, int, int]:
        """(C1, C2, C3) of this mode, seed sec. III table."""
        return _TABLE[self]

    @classmethod
    def from_clutches(cls, c1: int, c2: int, c3: int) -> "Mode":
        """The mode whose truth-table row is ``(c1, c2, c3)``."""
        return _BY_INDEX[_row_index(c1, c2, c3)]


_TABLE = {
    Mode.IDLE_1: (0, 0, 0),
    Mode.IDLE_2: (0, 0, 1),
    Mode.IDLE_3: (0, 1, 0),
    Mode.IDLE_4: (1, 0, 0),
    Mode.FLYWHEEL: (0, 1, 1),
    Mode.CHARGING: (1, 1, 0),
    Mode.DIRECT: (1, 0, 1),
    Mode.HYBRID: (1, 1, 1),
}
_INVERSE = {v: k for k, v in _TABLE.items()}
# the modes indexed by ``4 C1 + 2 C2 + C3`` (a tuple index is much cheaper than hashing a
# tuple key; the steering management looks the mode up every tick)
_BY_INDEX = tuple(_INVERSE[(i >> 2 & 1, i >> 1 & 1, i & 1)] for i in range(8))
# ... and their contract values (``float(mode)``), for the ``mode`` field of Setpoints
MODE_VALUE_BY_INDEX: Final = tuple(float(m) for m in _BY_INDEX)


def mode_value(c1: int, c2: int, c3: int) -> float:
    """``float(Mode.from_clutches(c1, c2, c3))``, the ``mode`` field of the setpoints, without the
    enum (the steering management sets it every tick; an enum stays a Python object when compiled)."""
    return MODE_VALUE_BY_INDEX[_row_index(c1, c2, c3)]


def _row_index(c1: int, c2: int, c3: int) -> int:
    """The truth-table row ``(c1, c2, c3)`` as ``4 C1 + 2 C2 + C3`` (any truthy value is closed)."""
    return (4 if c1 else 0) + (2 if c2 else 0) + (1 if c3 else 0)

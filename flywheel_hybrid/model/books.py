"""The driveline's energy books: every energy flow of a run, summed step by step [J] (ROS-free).

One field per flow, so a step books ``books.aero_drag += ...`` as plain float arithmetic (a
dictionary of boxed floats cost a sixth of a compiled run).  :meth:`EnergyBooks.as_dict` gives
them in :data:`BOOK_KEYS` order, the order the plant's residual sums them in.
"""
from __future__ import annotations

from typing import Final

BOOK_KEYS: Final = (
    "fuel", "engine_loss", "engine_start", "engine_stop", "aero_drag", "rolling_resistance",
    "friction_brake", "flywheel_loss", "cvt_belt_loss", "cvt_pump", "clutch_drag",
    "c1_engagement", "c2_engagement", "c3_slip", "overspeed_clamp",
)


class EnergyBooks:
    """Energy of each flow since the run's start [J].

    ``fuel`` is the fuel's chemical energy; every other book is energy leaving the driveline's
    kinetic store (losses, drag, brake, the energy a clutch lock or an overspeed clamp destroys),
    booked where the plant's step makes it (``flywheel_hybrid.model.plant``).
    """

    def __init__(self) -> None:
        self.fuel = 0.0
        self.engine_loss = 0.0
        self.engine_start = 0.0
        self.engine_stop = 0.0
        self.aero_drag = 0.0
        self.rolling_resistance = 0.0
        self.friction_brake = 0.0
        self.flywheel_loss = 0.0
        self.cvt_belt_loss = 0.0
        self.cvt_pump = 0.0
        self.clutch_drag = 0.0
        self.c1_engagement = 0.0
        self.c2_engagement = 0.0
        self.c3_slip = 0.0
        self.overspeed_clamp = 0.0

    def as_dict(self) -> dict[str, float]:
        """The books by name, in :data:`BOOK_KEYS` order [J]."""
        return {k: getattr(self, k) for k in BOOK_KEYS}

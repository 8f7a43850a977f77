"""The plant side of one run, ROS-free: the driveline on its cycle with its run monitor.

The plant node (``flywheel_hybrid.ros.nodes.plant_simulator``) and the bus-side vehicle
(``flywheel_hybrid.bus.ecu_sim``) both step a :class:`PlantRun`: each tick they publish (or
send) :meth:`PlantRun.measure`, pick the command of the tick their own way (topics or bus
frames), and end the tick with :meth:`PlantRun.step` - the monitor books what the
controllers saw, the driveline applies the command for one period - exactly as ``sim.run``.
"""
from __future__ import annotations

from flywheel_hybrid.model.controllers import safe_command
from flywheel_hybrid.model.cycles import Cycle, load_cycle
from flywheel_hybrid.model.monitor import RunMonitor
from flywheel_hybrid.model.param_types import ParamSet
from flywheel_hybrid.model.plant import Driveline
from flywheel_hybrid.model.sim import n_ticks, summarise
from flywheel_hybrid.model.signals import ActuatorCommand, Measurement


class PlantRun:
    """The driveline, its cycle (``p.cycle`` unless given), tick count and run monitor."""

    def __init__(self, p: ParamSet, cycle: Cycle | None = None):
        self.p = p
        self.cycle = load_cycle(p.cycle) if cycle is None else cycle
        self.dt_s = p.control_period_s
        self.plant = Driveline(p)
        self.n = n_ticks(self.cycle, self.dt_s)
        self.monitor = RunMonitor(p, self.cycle, self.dt_s, self.plant.w_f)

    def measure(self) -> Measurement:
        """The measurement of the tick about to be stepped."""
        return self.plant.measure()

    def safe_command(self) -> ActuatorCommand:
        """The safe command at the present CVT ratio (engine off, clutches open, ratio held)."""
        return safe_command(self.plant.i)

    def step(self, m: Measurement, cmd: ActuatorCommand) -> None:
        """End a tick: book ``m`` (the measurement as the controllers received it) in the monitor,
        then apply ``cmd`` for one control period."""
        self.monitor.tick(m.t_s, m.vehicle_speed_m_s, self.cycle.speed(m.t_s), m.flywheel_speed_rad_s,
                          m.engine_speed_rad_s)
        self.plant.step(cmd, self.dt_s)

    def step_safe(self) -> None:
        """The last step of a failed run: the safe command for one period (not monitored)."""
        self.plant.step(self.safe_command(), self.dt_s)

    def results(self) -> dict:
        """The run's results so far (``sim.summarise``)."""
        return summarise(self.p, self.cycle, self.plant, self.monitor)

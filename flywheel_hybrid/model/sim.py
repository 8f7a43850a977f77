"""Batch runner: the one stepping path of the whole closed loop (ROS-free).

Each tick, exactly what the node graph does tick by tick (``flywheel_hybrid.ros.nodes``)::

    m   = plant.measure()
    ped = driver.step(m.t_s, m.vehicle_speed_m_s)          # driver node
    dem = pedal_map.step(ped, m.vehicle_speed_m_s)          # pedal_translation node
    sp  = steering.step(dem, m, dt_s)                       # steering_management node
    cmd = controllers.step(sp, m, dt_s)                     # component_controllers node
    plant.step(cmd, dt_s)                                   # plant_simulator node

so batch and lockstep-distributed runs agree to the bit when given the same parameters.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from flywheel_hybrid.model.controllers import ComponentControllers
from flywheel_hybrid.model.cycles import Cycle, load_cycle
from flywheel_hybrid.model.driver import Driver
from flywheel_hybrid.model.engine import EngineMap
from flywheel_hybrid.model.monitor import RunMonitor
from flywheel_hybrid.model.param_types import ParamSet
from flywheel_hybrid.model.pedal import PedalMap
from flywheel_hybrid.model.plant import Driveline
from flywheel_hybrid.model.signals import Measurement, Pedals, Setpoints, WheelDemand
from flywheel_hybrid.model.strategy import SteeringManagement

HISTORY_KEYS = ("t_s", "v_ref_m_s", "v_m_s", "flywheel_speed_rad_s", "engine_speed_rad_s",
                "primary_speed_rad_s", "cvt_ratio", "fuel_used_g", "mode", "drive_pedal",
                "brake_pedal", "wheel_power_w")


@dataclass
class Loop:
    """The closed loop's components, built from one parameter set."""

    p: ParamSet
    cycle: Cycle
    engine: EngineMap = field(init=False)
    plant: Driveline = field(init=False)
    driver: Driver = field(init=False)
    pedal_map: PedalMap = field(init=False)
    steering: SteeringManagement = field(init=False)
    controllers: ComponentControllers = field(init=False)
    interface: Any = None

    def __post_init__(self):
        self.engine = EngineMap.shared(self.p)
        self.plant = Driveline(self.p, self.engine)
        self.pedal_map = PedalMap(self.p)
        self.driver = Driver(self.p, self.cycle, self.pedal_map)
        self.steering = SteeringManagement(self.p, self.engine)
        self.controllers = ComponentControllers(self.p)

    def tick(self, dt_s: float) -> tuple[Measurement, Pedals, WheelDemand, Setpoints]:
        """One control tick of the closed loop, exactly as the node graph makes it.

        Returns
        -------
        tuple
            (measurement, pedals, wheel demand, setpoints) of the tick.
        """
        m = self.plant.measure()
        if self.interface is not None:              # the signals as a vehicle bus carries them
            m = self.interface.quantise_measurement(m)
        v = m.vehicle_speed_m_s
        ped = self.driver.step(m.t_s, v)
        dem = self.pedal_map.step(ped, v)
        sp = self.steering.step(dem, m, dt_s)
        cmd = self.controllers.step(sp, m, dt_s)
        if self.interface is not None:
            cmd = self.interface.quantise_command(cmd)
        self.plant.step(cmd, dt_s)
        return m, ped, dem, sp

    def advance(self, ticks: int, dt_s: float) -> "Loop":
        """Step ``ticks`` control ticks (a lockstep node that joins late restores its state so)."""
        for _ in range(ticks):
            self.tick(dt_s)
        return self


def n_ticks(cycle: Cycle, dt_s: float) -> int:
    """Number of control ticks that cover the cycle."""
    return int(round(cycle.duration_s / dt_s))


def run(p: ParamSet, cycle: Cycle | str | None = None, history: bool = True, interface=None) -> dict:
    """Run one driveline (``p.driveline``) over a cycle and return its results.

    Parameters
    ----------
    p : flywheel_hybrid.params.Params
        Parameter set.
    cycle : Cycle or str, optional
        The cycle (default ``p.cycle``).
    history : bool
        Keep the per-tick history (for plots).
    interface : object, optional
        The boundary to the car, e.g. ``flywheel_hybrid.bus.codec.Codec``: its
        ``quantise_measurement(m)`` and ``quantise_command(cmd)`` give what the other side of
        a vehicle bus receives.  None (default): the records pass unchanged.

    Returns
    -------
    dict
        ``results`` entry (see :func:`summarise`) plus ``history`` when asked.
    """
    if cycle is None or isinstance(cycle, str):
        cycle = load_cycle(cycle or p.cycle)
    loop = Loop(p, cycle, interface=interface)
    plant, driver = loop.plant, loop.driver
    dt = p.control_period_s
    n = n_ticks(cycle, dt)
    mon = RunMonitor(p, cycle, dt, plant.w_f)
    hist: dict[str, list[float]] = {k: [] for k in HISTORY_KEYS}
    appends = tuple(hist[k].append for k in HISTORY_KEYS)
    for _ in range(n):
        m, ped, dem, sp = loop.tick(dt)
        v = m.vehicle_speed_m_s
        v_ref = driver.v_ref                # = cycle.speed(m.t_s), looked up by the driver
        mon.tick(m.t_s, v, v_ref, m.flywheel_speed_rad_s, m.engine_speed_rad_s)
        if history:
            for add, val in zip(appends, (m.t_s, v_ref, v, m.flywheel_speed_rad_s,
                                          m.engine_speed_rad_s, m.primary_speed_rad_s, m.cvt_ratio,
                                          m.fuel_used_g, sp.mode, ped.drive_pedal, ped.brake_pedal,
                                          dem.power_w)):
                add(val)
    res = summarise(p, cycle, plant, mon)
    if history:
        res["history"] = hist
    return res


def summarise(p: ParamSet, cycle: Cycle, plant: Driveline, monitor: RunMonitor) -> dict:
    """Results of a finished (or stopped) run.

    Fuel per distance is per distance *driven* (``plant.distance_m``), not per the cycle's
    distance, so a run that falls behind its trace does not look thriftier than it is (its
    drive quality says how far it fell behind).  The monitor's keys (trace miss, flywheel
    window, engine speed, drive quality) are merged in; the hybrid adds the charge-corrected
    figure (:func:`charge_correction`).  ``cycle`` is the trace of the run (its distance is
    reported beside the distance driven).
    """
    b = plant.books()
    m = plant.measure()
    per_100km = _per_100km(p, plant.distance_m)
    out = {
        "driveline": p.driveline,
        "fuel_g": plant.fuel_g,
        "fuel_l_per_100km": per_100km(plant.fuel_g),
        "engine_starts": plant.engine_starts,
        "engine_stalls": plant.engine_stalls,
        "limit_breaches": plant.limit_breaches,
        "energy_residual_fraction": abs(b["residual"]) / b["fuel"] if b["fuel"] > 0 else 0.0,
        "distance_driven_m": plant.distance_m,
        "cycle_distance_m": cycle.distance_m,
    }
    out.update(monitor.results(m.t_s, m.vehicle_speed_m_s, m.flywheel_speed_rad_s, m.engine_speed_rad_s))
    out["energy_kj"] = {k: v / 1000.0 for k, v in b.items()}
    if p.driveline == "hybrid":
        corr = charge_correction(p, plant, b)
        out.update({
            "fuel_l_per_100km_charge_corrected": per_100km(plant.fuel_g + corr["fuel_g"]),
            "fuel_g_charge_corrected": plant.fuel_g + corr["fuel_g"],
            "charge_correction_engine_efficiency": corr["efficiency"],
            "charge_correction_efficiency_source": corr["efficiency_source"],
            "flywheel_speed_start_rad_s": p.flywheel_initial_speed_rad_s,
            "flywheel_speed_end_rad_s": plant.w_f,
            "flywheel_gear_ratio": plant.i_f,
        })
    return out


def _per_100km(p, distance_m: float):
    """``fuel_g -> l/100 km`` over ``distance_m``, or None when nothing was driven."""
    if distance_m <= 0.0:
        return lambda fuel_g: None
    return lambda fuel_g: fuel_g / 1000.0 / p.fuel_density_kg_l / (distance_m / 1000.0) * 100.0


def charge_correction(p: ParamSet, plant: Driveline, books: dict) -> dict:
    """Fuel that the flywheel's stored-energy change would cost (or save) at the engine's efficiency.

    ``fuel_g = -1/2 J_f (w_end^2 - w_start^2) / (eta_e LHV)``, ``eta_e`` = the run's mean
    engine efficiency, fuel -> shaft (fuel work less engine loss and start loss, over fuel
    work).  This is a *correction*, not a charge balance: it prices the energy difference at
    the run's average efficiency, so it still depends on the start speed (a flywheel started
    faster lets the engine start later and at other points; ECE-15: 4.45 .. 4.91 l/100 km for
    start speeds 500 .. 650 rad/s).  The charge-sustaining figure of
    ``flywheel_hybrid.studies.charge`` does not.  A run with no engine work (the engine never
    ran) prices the energy at the efficiency of the map's best point (on Gamma), the
    least fuel that energy can cost: ``efficiency_source`` says which was used.

    Returns
    -------
    dict
        ``fuel_g`` (added to the run's fuel), ``efficiency``, ``efficiency_source``
        (``"run"`` or ``"map best point"``).
    """
    w0, w1 = p.flywheel_initial_speed_rad_s, plant.w_f
    de_j = 0.5 * p.flywheel_inertia_kg_m2 * (w1 * w1 - w0 * w0)
    work = books["fuel"] - books["engine_loss"] - books["engine_start"]
    if work > 0.0:
        eta_e, src = work / books["fuel"], "run"
    else:
        eta_e, src = 3.6e6 / (plant.engine.line.min_bsfc_g_kwh * p.fuel_lower_heating_value_j_kg * 1e-3), \
            "map best point"
    return {"fuel_g": -de_j / (eta_e * p.fuel_lower_heating_value_j_kg) * 1000.0, "efficiency": eta_e,
            "efficiency_source": src}

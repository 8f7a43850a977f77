"""The topic contract of the node graph, defined once (ROS-free).

Every control topic carries ``std_msgs/msg/Float64MultiArray`` whose ``data`` is
``[tick, <fields of the signal in contract order>]``; the single layout dimension is
labelled with the signal name and sized to the array length, so a receiver can check the
shape without parsing labels.  Field names, units and valid ranges come from
``flywheel_hybrid.model.signals`` and are documented in ``msg_defs/`` (kept in step by
``test/test_contract.py``).  Topic names are relative, so a namespace (``-r __ns:=/car2``)
runs a second vehicle beside the first; only ``/clock`` is global, as in ROS.

Lockstep protocol: the plant publishes ``measurement`` tick k (and ``/clock``); each node
answers tick k as soon as it holds all of its inputs for tick k; the plant steps to k+1
only when ``actuator_command`` tick k has arrived, whose inputs carry tick k all the way
back to the pedals, so every node's output for the tick is in (the recorder, outside the
loop, is not waited for; its deep queue keeps up and it counts anything it missed).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from flywheel_hybrid.model.signals import (ActuatorCommand, Measurement, Pedals, Setpoints, Signal,
                                           WheelDemand)
from flywheel_hybrid.ros.ticks import MAX_TICK

MSG_TYPE = "std_msgs/msg/Float64MultiArray"
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
# the nodes that may fill the plant's place: the simulator, or the bridge to a vehicle bus
PLANT_NODES = ("plant_simulator", "vehicle_bus_bridge")
# every node a graph can have; a run's parameter ``graph_nodes`` names the ones it starts
GRAPH_NODES = ("driver", "pedal_translation", "steering_management", "component_controllers", "recorder",
               "plant_simulator")
# every node executable of the package (``ros2 run flywheel_hybrid <name>``)
EXECUTABLES = GRAPH_NODES + ("vehicle_bus_bridge", "live_view")
SUPERVISOR = "graph_supervisor"     # the launcher's node: reports process deaths and returns
DIAGNOSTICS_PREFIX = "flywheel_hybrid"   # DiagnosticStatus.name = "flywheel_hybrid/<node>" (hardware_id the same)
# RELIABLE, TRANSIENT_LOCAL, KEEP_LAST(QOS_DEPTH): a slow recorder or a late joiner of the
# first tick loses nothing
QOS_DEPTH = 1000
RATE_HZ = 100.0           # default; the rate is 1 / control_period_s


@dataclass(frozen=True)
class Topic:
    """One topic of the contract."""

    name: str
    signal: type | None
    msg_type: str
    publisher: str
    subscribers: tuple[str, ...]
    meaning: str

    @property
    def labels(self) -> list[str]:
        """Element labels of the array, tick first."""
        return ["tick"] + self.signal.labels() if self.signal else []

    @cached_property
    def size(self) -> int:
        """Array length."""
        return len(self.labels)


MEASUREMENT = Topic("measurement", Measurement, MSG_TYPE, "plant_simulator",
                    ("driver", "pedal_translation", "steering_management", "component_controllers", "recorder"),
                    "driveline sensors; the boundary to the car (a bus bridge publishes the same)")
PEDALS = Topic("pedals", Pedals, MSG_TYPE, "driver", ("pedal_translation", "recorder"),
               "drive and brake pedal positions")
WHEEL_DEMAND = Topic("wheel_demand", WheelDemand, MSG_TYPE, "pedal_translation",
                     ("steering_management", "recorder"), "desired wheel power, eq. (6)")
SETPOINTS = Topic("setpoints", Setpoints, MSG_TYPE, "steering_management",
                  ("component_controllers", "recorder"),
                  "i_CVT,d, engine torque, clutch states and mode, eqs. (9)-(11)")
ACTUATOR_COMMAND = Topic("actuator_command", ActuatorCommand, MSG_TYPE, "component_controllers",
                         ("plant_simulator", "recorder"),
                         "engine, variator, clutch and brake commands; the boundary to the car")
DIAGNOSTICS = Topic("/diagnostics", None, DIAGNOSTICS_TYPE, "every node",
                    ("every node", "graph_supervisor", "recorder"),
                    "node health the ROS way: state, refusals, input age, spin health, readiness, results")
CLOCK = Topic("/clock", None, CLOCK_TYPE, "plant_simulator", ("recorder",), "simulated time")

CONTROL_TOPICS = (MEASUREMENT, PEDALS, WHEEL_DEMAND, SETPOINTS, ACTUATOR_COMMAND)
ALL_TOPICS = CONTROL_TOPICS + (DIAGNOSTICS, CLOCK)
BY_NAME = {t.name: t for t in ALL_TOPICS}


def allowed_publishers(topic: Topic) -> tuple[str, ...]:
    """Node names whose messages on ``topic`` are taken (anything else is refused unread)."""
    return PLANT_NODES if topic.publisher == PLANT_NODES[0] else (topic.publisher,)


def expected_subscribers(topic: Topic, graph_nodes: tuple[str, ...]) -> tuple[str, ...]:
    """The subscribers of ``topic`` in a graph of ``graph_nodes`` (the plant role filled by
    whichever plant node the graph has)."""
    out = []
    for name in topic.subscribers:
        if name == PLANT_NODES[0]:
            out += [n for n in graph_nodes if n in PLANT_NODES]
        elif name in graph_nodes:
            out.append(name)
    return tuple(out)


def inputs_of(node: str) -> tuple[Topic, ...]:
    """The control topics ``node`` subscribes to (the plant role included)."""
    role = PLANT_NODES[0] if node in PLANT_NODES else node
    return tuple(t for t in CONTROL_TOPICS if role in t.subscribers)


def outputs_of(node: str) -> tuple[Topic, ...]:
    """The control topics ``node`` publishes."""
    return tuple(t for t in CONTROL_TOPICS if node in allowed_publishers(t))


class ContractError(ValueError):
    """A received array violates the contract; the message says how."""


def encode(tick: int, sig: Signal) -> list[float]:
    """Array data for ``sig`` at ``tick``."""
    return [float(tick)] + sig.to_list()


def decode(topic: Topic, data) -> tuple[int, Signal]:
    """Check and decode an array of ``topic``: (tick, signal), whatever ``data`` holds.

    The one decode path of every node: it returns a valid tick and signal or raises
    :class:`ContractError` with the reason; no other exception leaves it.

    Raises
    ------
    ContractError
        Wrong length, tick not an integer in ``0 .. ticks.MAX_TICK``, or a field refused by
        the signal's validation (non-finite, out of range).
    """
    try:
        n = len(data)
    except TypeError:
        raise ContractError(f"{topic.name}: not an array ({type(data).__name__})") from None
    if n != topic.size:
        raise ContractError(f"{topic.name}: expected {topic.size} elements, got {n}")
    try:
        values = [float(x) for x in data]
    except (TypeError, ValueError, OverflowError):
        raise ContractError(f"{topic.name}: elements are not numbers") from None
    t = values[0]
    if not (math.isfinite(t) and 0.0 <= t <= MAX_TICK and t == math.floor(t)):
        raise ContractError(f"{topic.name}: tick {t!r} is not an integer in 0 .. {MAX_TICK}")
    try:
        sig = topic.signal.from_values(values[1:])
    except (ValueError, TypeError, OverflowError) as e:
        raise ContractError(f"{topic.name}: {e}") from None
    return int(t), sig

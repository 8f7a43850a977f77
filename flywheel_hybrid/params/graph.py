"""The node graph's configuration (lockstep or real time, start-up, real-time mode, outputs) and the
vehicle bus's (bridge, ECU simulator).

Declared once here (name, default = the shipped value, unit, range, source, meaning); see
``flywheel_hybrid.params``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from flywheel_hybrid.params.spec import param


@dataclass(frozen=True)
class GraphConfig:
    """The node graph: lockstep or real time, start-up, timeouts, real-time mode, outputs."""

    COMPONENT: ClassVar[str] = 'graph'

    lockstep: bool = param(True, '-', None, None,
                           'assumed',
                           'Nodes graph: advance simulated time only when every output of a tick has arrived '
                           '(deterministic); false = wall-clock rate.')
    heartbeat_timeout_s: float = param(0.1, 's', 0.01, 10.0,
                                       'assumed (Autoware gate 0.5 s)',
                                       'Real-time mode: a command older than this puts the receiver into its safe '
                                       'state.')
    graph_nodes: str = param('driver,pedal_translation,steering_management,component_controllers,recorder,'
                             'plant_simulator', '-', None, None,
                             'assumed',
                             'Graph start: the nodes of this graph, comma separated; each waits until its edges to '
                             'the others are matched, and the plant starts tick 0 once all of them report ready.')
    graph_start_timeout_s: float = param(60.0, 's', 1.0, 3600.0,
                                         'assumed',
                                         'Graph start: the plant gives up (state failed) when the graph is not ready '
                                         'within this time (at once when a control node dies before, without respawn).')
    lockstep_timeout_s: float = param(5.0, 's', 0.1, 600.0,
                                      'assumed',
                                      "Lockstep mode: wall time the plant waits for a tick's commands before it goes "
                                      'safe and stops.')
    realtime_priority: int = param(20, '-', 0, 98,
                                   "assumed (below the kernel's own threads at 50)",
                                   'Real-time mode: SCHED_FIFO priority of the control thread of the control nodes '
                                   "and the plant, and of every node's middleware receive threads (under a CPU "
                                   'guard; their other middleware threads at nice -10); 0 = the normal scheduler. '
                                   'Refused by the OS -> a logged warning and the normal scheduler.')
    realtime_lock_memory: bool = param(True, '-', None, None,
                                       'assumed',
                                       "Real-time mode: lock the process's memory (mlockall) and keep the garbage "
                                       'collector out of the loop (objects of the start-up frozen, automatic '
                                       'collection off).')
    lockstep_realtime: bool = param(False, '-', None, None,
                                    'assumed (docs/PERFORMANCE.md: scripts/bench_chain.py measures both)',
                                    'Lockstep mode: the nodes take the real-time mode too (realtime_priority, '
                                    'realtime_lock_memory), so a hop of the tick preempts the work off the chain '
                                    '(the recorder, a node finishing its previous tick); results are unchanged. '
                                    "The recorder's own thread then runs at SCHED_FIFO priority 1, below the chain "
                                    'and above any normal-scheduler load, so it keeps pace (realtime_priority 0 or '
                                    '>= 2).')
    spin_mode: str = param('waitset', '-', None, None,
                           'assumed (docs/PERFORMANCE.md: scripts/bench_chain.py measures both)',
                           "How a node waits for its input: 'waitset' (an rcl wait set over the node's "
                           'subscriptions, measurement taken first in each batch: what rclpy.wait_for_message '
                           "uses, through rclpy's implementation module) or 'executor' (the public "
                           'SingleThreadedExecutor, one callback per spin_once).',
                           choices=('waitset', 'executor'))
    lockstep_wake: str = param('upstream', '-', None, None,
                               'assumed (docs/PERFORMANCE.md: scripts/bench_chain.py measures both)',
                               "Lockstep: what wakes a control node with an upstream input. 'upstream' (its "
                               "upstream output of the tick; the tick's measurement, published before it, is "
                               "taken in the same batch, and the node also waits on it only while it holds an "
                               "upstream input whose measurement has not arrived) or 'every_input' (each "
                               "arrival, the measurement included). Real time: every input.",
                               choices=('upstream', 'every_input'))
    recorder_take_period_s: float = param(0.01, 's', 0.0, 0.5,
                                          'assumed (docs/PERFORMANCE.md: scripts/bench_chain.py measures it)',
                                          'Recorder: it takes what has arrived at most this often (every message '
                                          'keeps its middleware receive time as its log time); 0 = at each '
                                          'arrival.')
    results_file: str = param('', '-', None, None,
                              'assumed',
                              "Plant: file the final results document is written to at the end of the run ('' = "
                              'none).')
    record_dir: str = param('recordings', '-', None, None,
                            'assumed',
                            'Recorder: directory for the MCAP file, the per-tick CSV and the summary JSON.')


@dataclass(frozen=True)
class BusConfig:
    """The vehicle bus (bridge and ECU simulator)."""

    COMPONENT: ClassVar[str] = 'bus'

    bus_interface: str = param('udp_multicast', '-', None, None,
                               'assumed',
                               "python-can interface of the vehicle bus: 'socketcan', 'pcan', 'vector' on a car; "
                               "between processes on one machine 'udp_multicast' (an interface-local IPv6 group, "
                               "no hub) or 'remote' (python-can-remote: a hub over loopback TCP); docs/VEHICLE_BUS.md.")
    bus_channel: str = param('[ff01::4648:1]:47100', '-', None, None,
                             'assumed',
                             "python-can channel: 'can0' (socketcan), 'PCAN_USBBUS1', ...; for 'udp_multicast' "
                             "[ff01::GROUP]:PORT (any group outside ff01::/16 is refused), for 'remote' the loopback "
                             'URL of the bus hub, ws://127.0.0.1:PORT/ (a non-loopback host is refused). '
                             'flywheel-hybrid launch gives each run its own (port 46000 + domain id).')
    bus_bitrate: int = param(500000, 'bit/s', 10000, 1000000,
                             'assumed (powertrain CAN)',
                             'Bit rate of the vehicle bus (8 frames per 10 ms are about 21 % of 500 kbit/s).')
    bus_lost_after_cycles: int = param(3, '-', 1, 100,
                                       'assumed',
                                       'Consecutive bus cycles without a complete, valid frame set after which the '
                                       'receiver treats the sender as lost (ECU: safe command; bridge: reports it and '
                                       'stops publishing measurements).')
    bus_max_frame_age_s: float = param(0.05, 's', 0.0005, 1.0,
                                       'assumed (5 bus cycles)',
                                       'Real-time mode: oldest frame age accepted (reception minus the time its tick '
                                       'became due: for a command, when the ECU sent the measurement it answers); '
                                       'older frames are dropped as stale, and the bridge counts a lost cycle this '
                                       'long after a set was due. Lockstep uses lockstep_timeout_s.')
    bus_log_format: str = param('asc', '-', None, None,
                                'assumed',
                                "Bus log beside the MCAP: 'asc' (Vector ASCII), 'blf' (Vector binary) or 'none'.",
                                choices=('asc', 'blf', 'none'))

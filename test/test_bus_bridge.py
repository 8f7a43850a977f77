"""vehicle_bus_bridge + vehicle_ecu_sim as real processes, a probe rclpy node as the controllers.

Lockstep: the probe answers each measurement tick with a command; the measurements it gets
are, to the bit, what a local driveline stepped with the same commands through the codec
reports, and the bridge's ``done`` status carries the ECU's results and the bus counters.
Real time: a probe that stops answering (silent bus) drives the ECU into the safe command
within 3 ticks; a stopped ECU makes the bridge report ``ecu_lost`` and stop publishing.
"""
import os
import signal
import time

from graphkit import DOMAIN, PLANT, PlantGraph, Probe  # noqa: I100

from flywheel_hybrid.bus import buslog
from flywheel_hybrid.bus.codec import Codec
from flywheel_hybrid.bus.realtime import apply_realtime
from flywheel_hybrid.model.plant import Driveline
from flywheel_hybrid.model.signals import ActuatorCommand
from flywheel_hybrid.params import load_params
from flywheel_hybrid.ros import contract
from flywheel_hybrid.ros.graph import ECU

BASE = DOMAIN + 30                                  # domains BASE + 1.. of its own
CODEC = Codec()
CYCLE = "t_s,v_mps\n0,0\n1,0\n3,2\n4,2\n"          # 4 s = 400 ticks
BRIDGE = PLANT["bus"].node


def command(k):
    """An open-loop command sequence: engine on, C1 and C3 closed, a ratio sweep, some brake."""
    return ActuatorCommand(1.0, 20.0 + (k % 50), 0.5 + k / 800.0, 400.0, 0.0, 400.0 if k > 50 else 40.0,
                           10.0 if k > 300 else 0.0)


class Controllers(Probe):
    """The graph probe named as the commands' legitimate publisher (the bridge takes actuator_command
    from it only): answers each measurement tick with ``command(k)`` (up to ``answer_until``) and
    keeps every measurement with its arrival time.  Real time: it runs as the controllers do, on
    SCHED_FIFO (``realtime_priority``; this process's threads, back to normal at ``close``), so a
    loaded machine does not starve the stand-in while the ECU and the bridge are real-time."""

    def __init__(self, domain, answer_until=None, realtime=False):
        self.meas = {}
        self.answer_until = answer_until
        super().__init__(domain, name="component_controllers")
        priority = load_params().realtime_priority if realtime else 0
        self.realtime = apply_realtime(priority, False, lambda line: None)["sched_fifo"]

    def _on_meas(self, msg):
        k, m = contract.decode(contract.MEASUREMENT, msg.data)
        self.meas[k] = (m, time.monotonic())
        self.tick = max(self.tick, k)
        if self.answer_until is None or k <= self.answer_until:
            self.send(contract.ACTUATOR_COMMAND.name, contract.encode(k, command(k)))

    def close(self):
        super().close()
        if self.realtime:
            for tid in os.listdir("/proc/self/task"):
                try:
                    os.sched_setscheduler(int(tid), os.SCHED_OTHER, os.sched_param(0))
                    os.setpriority(os.PRIO_PROCESS, int(tid), 0)     # apply_realtime reniced the others
                except OSError:             # a thread that ended meanwhile
                    pass

    def done(self):
        """The bridge's final status has come."""
        return "done" in self.health.get(BRIDGE, {})


def rig(tmp_path, domain, lockstep):
    """The bridge and the ECU alone (the probe is the controllers), the short open-loop drive."""
    cyc = tmp_path / "drive.csv"
    cyc.write_text(CYCLE)
    return PlantGraph(tmp_path, domain, str(cyc), "bus", driveline="direct", lockstep=lockstep,
                      nodes=PLANT["bus"].processes, overrides={}, graph_nodes=BRIDGE, lockstep_timeout_s=30.0,
                      results_file="")


def test_lockstep_exchange_over_the_bus(tmp_path):
    probe = Controllers(BASE + 1)
    try:
        with rig(tmp_path, BASE + 1, True) as run:
            assert probe.spin_until(probe.done, 120.0), run.log(BRIDGE)[-3000:]
            done = probe.health[BRIDGE]["done"]
    finally:
        probe.close()
    assert run.codes == {BRIDGE: 0, ECU: 0}, run.codes
    # the same driveline stepped locally with the same commands through the codec
    p = load_params(overrides={"cycle": str(tmp_path / "drive.csv"), "driveline": "direct"})
    plant = Driveline(p)
    assert sorted(probe.meas) == list(range(400))
    for k in range(400):
        assert probe.meas[k][0] == CODEC.quantise_measurement(plant.measure()), k
        plant.step(CODEC.quantise_command(command(k)), p.control_period_s)
    assert done["results"]["fuel_g"] == plant.fuel_g and done["ticks"] == 400
    bus = done["bus"]
    assert bus["frames_tx"] == 400 * 3 and bus["sets"] == 400
    assert bus["dropped_crc"] == bus["dropped_counter"] == bus["dropped_stale"] == 0
    assert bus["ecu"]["sets"] == 400 and bus["ecu"]["frames_tx"] == 400 * 5 and bus["ecu"]["dropped_counter"] == 0
    assert bus["max_frame_age_ms"] > 0.0 and bus["ecu"]["max_frame_age_ms"] > 0.0
    # udp_multicast: each end gets its own frames back and drops them as a CAN controller would
    # (counted), and nothing else on the run's group was junk
    assert bus["echoes"] > 0 and bus["ecu"]["echoes"] > 0, bus
    assert bus["undecodable"] == bus["ecu"]["undecodable"] == 0, bus
    # the bus log beside the recording holds every frame
    log = run.rec / "direct_drive_bus.asc"
    frames = buslog.read(str(log))
    ids = [m.arbitration_id for m in frames]
    assert ids.count(0x100) == 400 and ids.count(0x204) == 400 and ids.count(CODEC.results_id) >= 1


def test_realtime_silent_bus_drives_the_ecu_safe_within_3_ticks(tmp_path):
    probe = Controllers(BASE + 2, answer_until=150, realtime=True)
    try:
        with rig(tmp_path, BASE + 2, False) as run:
            assert probe.spin_until(probe.done, 120.0), run.log(BRIDGE)[-3000:]
            done = probe.health[BRIDGE]["done"]
    finally:
        probe.close()
    t = done["timing"]
    assert 140 <= t["last_command_tick"] <= 156           # a late answer is used up to 5 cycles (50 ms) on
    ev = t["safe_events"][-1]                        # the silence at the end
    assert ev["last_command_tick"] == t["last_command_tick"] and ev["until_tick"] == 399
    assert 1 <= ev["from_tick"] - ev["last_command_tick"] <= 3
    assert done["bus"]["ecu"]["lost_events"] >= 1


def test_realtime_stopped_ecu_is_reported_lost_and_measurements_stop(tmp_path):
    probe = Controllers(BASE + 3, realtime=True)
    try:
        with rig(tmp_path, BASE + 3, False) as run:
            ecu = run.procs[ECU]
            assert probe.spin_until(lambda: len(probe.meas) >= 100, 60.0)
            ecu.send_signal(signal.SIGSTOP)
            t_stop = time.monotonic()
            try:
                assert probe.spin_until(lambda: "ecu_lost" in probe.health.get(BRIDGE, {}), 10.0)
                lost = probe.health[BRIDGE]["ecu_lost"]
                probe.spin_until(lambda: False, 0.5)
                n_after = len([k for k, (_, t) in probe.meas.items() if t > t_stop + 0.1])
            finally:
                ecu.send_signal(signal.SIGCONT)
            assert probe.spin_until(lambda: "recovered_at_tick" in probe.health[BRIDGE].get("running", {}), 10.0)
    finally:
        probe.close()
    assert n_after == 0
    assert lost["since_tick"] >= 99 and lost["bus"]["lost_events"] == 1

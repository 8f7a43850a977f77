"""vehicle_bus_bridge node: the plant's two contract topics on one side, the vehicle bus on the other.

in: ``actuator_command`` -> the E2E-protected command frames ``FH_Cmd*`` of ``config/vehicle_bus.dbc``;
out: ``measurement`` (and ``/clock``, from the tick the bus carries) <- the ECU's ``FH_Meas*`` frames.
It replaces ``plant_simulator`` with no change to any other node.  The bus is python-can with
``bus_interface``/``bus_channel``/``bus_bitrate`` (``socketcan``/``can0`` on a car; the loopback
hub of ``flywheel-hybrid-ecu --serve-bus`` here).  Everything bus-side is ROS-free
(``flywheel_hybrid.bus.link``); this node only wires it to the graph:

- a bus thread receives and checks frames and publishes each complete measurement set;
- lost ECU: no complete set within ``bus_max_frame_age_s`` past its cycle (real time) or
  ``lockstep_timeout_s`` after the command (lockstep), ``bus_lost_after_cycles`` times in a
  row -> status ``ecu_lost`` and no more measurements (the controllers' and the ECU's safe
  paths take over) until the ECU's sets come back (status ``running``, ``recovered_at_tick``);
- a control node reported dead by the supervisor: the safe command goes to the ECU at once and
  (real time) every cycle until the node is back, the controllers' commands are refused
  meanwhile; ``safe_entries`` as plant_simulator's (``tick``, ``death_seen_at_tick``,
  ``back_seen_at_tick``, ``left_at_tick``: the first command forwarded again), and in
  ``deaths`` every death reported (``nodes``, ``seen_at_tick``, ``back_seen_at_tick``), lockstep too;
- at the end the ECU's results transfer arrives: status ``done`` (``failed`` if the ECU says so)
  with the same ``results`` as plant_simulator (the ECU runs ``summarise``) and ``bus``: this
  end's frame counters, with the ECU's under ``bus.ecu``;
- every frame sent and received goes to ``<record_dir>/<driveline>_<cycle>_bus.asc`` (or
  ``.blf``, ``bus_log_format``) beside the MCAP.
"""
import os
import threading
import time


from flywheel_hybrid.bus.buslog import SUFFIX, BusLog
from flywheel_hybrid.bus.codec import Codec
from flywheel_hybrid.bus.link import Link
from flywheel_hybrid.bus.transport import open_port
from flywheel_hybrid.ros import contract
from flywheel_hybrid.model.controllers import safe_command
from flywheel_hybrid.ros.nodes.common import GraphNode, outcome_line, write_results
from flywheel_hybrid.ros.nodes.lifetime import run_node
from flywheel_hybrid.ros.recording import recording_stem

NAME = "vehicle_bus_bridge"
CONTROL_NODES = ("driver", "pedal_translation", "steering_management", "component_controllers")


class BridgeNode(GraphNode):
    def __init__(self):
        super().__init__(NAME)
        p = self.p
        codec = Codec()
        log = None
        if p.bus_log_format != "none":
            os.makedirs(p.record_dir, exist_ok=True)
            self.bus_log_path = os.path.join(p.record_dir, recording_stem(p.driveline, p.cycle, self.get_namespace())
                                             + "_bus" + SUFFIX[p.bus_log_format])
            log = BusLog(self.bus_log_path)
        max_age = p.lockstep_timeout_s if p.lockstep else p.bus_max_frame_age_s
        self.link = Link(open_port(p.bus_interface, p.bus_channel, p.bus_bitrate), codec.command,
                         codec.measurement, p.bus_lost_after_cycles, max_age, codec.results_id, log)
        self.pub = self.measurement_pub()          # measurement, then /clock
        self.contract_sub(contract.ACTUATOR_COMMAND, self.on_command, self.check_ratio)
        self.deadline = None          # monotonic time by which the next measurement set is due
        # lockstep: lockstep_timeout_s without the set declares the ECU lost; real time: one cycle per loss
        self.period = p.lockstep_timeout_s / p.bus_lost_after_cycles if p.lockstep else self.dt
        self.last_tick = -1
        self.timeout_ticks = max(1, int(round(p.heartbeat_timeout_s / self.dt)))
        self.ratio = p.cvt_ratio_min          # the newest measured ratio: what the safe command holds
        self.failure = None
        self.safe_entries: list[dict] = []
        self.deaths: list[dict] = []       # each death the supervisor reported: nodes, ticks seen dead / back
        self.last_measurement_s = None   # CLOCK_MONOTONIC [s] of the newest measurement published (host-wide)
        self.death_pending = None          # tick at which a death was reported, until on_death acts on it
        self.send_lock = threading.Lock()  # commands from the ROS thread, safe commands from the bus thread
        self.ecu_lost = False
        self.done = threading.Event()

    def on_command(self, tick, cmd):
        # the plant's tick window: a command only for the tick the ECU is stepping
        if self.p.lockstep and tick != self.last_tick:
            return f"tick {tick} is not the tick being stepped ({self.last_tick})"
        if not self.p.lockstep and not self.last_tick - self.timeout_ticks <= tick <= self.last_tick:
            return f"tick {tick} is outside the window {self.last_tick - self.timeout_ticks} .. {self.last_tick}"
        if self.dead and not (self.p.lockstep and self.respawn):
            # (lockstep with respawn: the restarted node answers the very tick, as the batch run would;
            # its command may overtake the supervisor's report that it is back)
            return "a control node is dead: the safe command is sent instead"
        if tick == self.last_tick and (self.p.lockstep or tick == 0):
            # the ECU's next set follows this command: its age and deadline count from now (set
            # before sending, so the answer cannot come first)
            now = time.monotonic()
            self.link.rx.mark_due(now)
            self.deadline = now + (self.period if self.p.lockstep else self.dt + self.p.bus_max_frame_age_s)
        entry = self.safe_entries[-1] if self.safe_entries else None
        back = self.deaths[-1].get("back_seen_at_tick") if self.deaths else None    # of the newest death
        if entry is not None and "left_at_tick" not in entry and back is not None:
            entry.update(left_at_tick=tick, back_seen_at_tick=back)
            self.get_logger().warning(f"fresh commands again at tick {tick}: leaving the safe state")
        with self.send_lock:
            self.link.send(tick, cmd)
        return None

    def on_dead(self, dead: set) -> None:
        """The supervisor's set of dead control nodes changed; what follows is decided in the
        loop (:meth:`on_death`), once the whole report (with its respawn policy) is read."""
        control = {d for d in dead if d in CONTROL_NODES}
        if self.dead and not control:
            self.deaths[-1]["back_seen_at_tick"] = self.last_tick
            self.get_logger().warning(f"supervisor reports {sorted(self.dead)} back at tick {self.last_tick}")
        if control and not self.dead:
            self.death_pending = self.last_tick
            self.deaths.append({"nodes": sorted(control), "seen_at_tick": self.last_tick})
            self.get_logger().error(f"supervisor reports {sorted(control)} dead at tick {self.last_tick}")
        self.dead = control

    def on_death(self) -> None:
        """A death seen: the safe command to the ECU at once (real time, and in lockstep without
        respawn, where the run then ends as failed); lockstep with respawn waits for the node."""
        seen, self.death_pending = self.death_pending, None
        if not self.dead:
            return
        if not (self.p.lockstep and self.respawn):
            self.send_safe(max(self.last_tick, 0))
            self.safe_entries.append({"tick": self.last_tick, "reason": f"node(s) {sorted(self.dead)} dead",
                                      "death_seen_at_tick": seen})
        if self.p.lockstep and not self.respawn:
            self.failure = f"node(s) {sorted(self.dead)} died at tick {seen}"

    def send_safe(self, tick: int) -> None:
        """The safe command for ``tick`` to the ECU (what plant_simulator applies while a control node is dead)."""
        with self.send_lock:
            self.link.send(tick, safe_command(self.ratio))

    def publish(self, k, m):
        self.last_measurement_s = time.monotonic()
        self.pub(k, m)

    def bus_loop(self):
        p, link, rx = self.p, self.link, self.link.rx
        while not self.stop_requested and link.results is None:
            wait = 0.05 if self.deadline is None else min(0.05, self.deadline - time.monotonic())
            got = link.poll(wait)
            now = time.monotonic()
            if got is not None:
                k, m = got
                if self.ecu_lost:
                    self.ecu_lost = False
                    self.get_logger().warning(f"ECU back at tick {k}")
                    self.status("running", recovered_at_tick=k, bus=link.counters())
                self.last_tick = k
                self.ratio = m.cvt_ratio
                wait_command = p.lockstep or k == 0        # the next set follows the graph's command
                rx.expect(k + 1, None if wait_command else now + self.dt)
                self.deadline = None if wait_command else now + self.dt + p.bus_max_frame_age_s
                self.publish(k, m)
                if self.dead and not p.lockstep:        # real time: the safe command each cycle until back
                    self.send_safe(k)
            elif link.idle and self.deadline is not None and now > self.deadline:
                # a loss only when nothing is waiting: frames queued while this thread was late count
                if rx.miss():
                    self.ecu_lost = True
                    self.deadline = None
                    rx.expect(None, None)
                    self.get_logger().error(f"ECU lost after tick {self.last_tick}: no measurement published")
                    self.status("ecu_lost", since_tick=self.last_tick, bus=link.counters())
                else:
                    if not p.lockstep:       # real time: the ECU's clock moved on by a cycle
                        rx.expect(rx.expected + 1, rx.due_s + self.dt)
                    self.deadline += self.period
        self.done.set()

    def loop(self, spinner) -> int:
        if not self.wait_for_graph(spinner):
            write_results(self.p.results_file, {"state": "failed", "ticks": 0, "reason": self.start_failure})
            return 0 if self.stop_requested else 3
        self.status("running")
        thread = threading.Thread(target=self.bus_loop, name="bus", daemon=True)
        thread.start()
        t0 = time.monotonic()
        while not self.stop_requested and not self.done.is_set() and self.failure is None:
            spinner.once(0.05)
            self.health_tick()
            if self.death_pending is not None:
                self.on_death()
        self.stop_requested = True           # ends the bus thread
        thread.join(5.0)
        doc = self.link.results
        bus = dict(self.link.counters(), ecu=(doc or {}).get("bus"))
        if doc is None:
            state = "failed" if self.failure else "stopped"
            out = {"state": state, "ticks": self.last_tick + 1, "wall_s": time.monotonic() - t0,
                   "reason": self.failure, "bus": bus, "safe_entries": self.safe_entries,
                   "deaths": self.deaths}
        else:
            state = "done" if doc["state"] == "done" else "failed"
            out = {"state": state, "ticks": doc["ticks"], "wall_s": doc["wall_s"], "sim_s": doc["sim_s"],
                   "results": doc["results"], "timing": doc["timing"], "reason": doc["reason"], "bus": bus,
                   "applied_commands": doc.get("applied_commands"), "safe_entries": self.safe_entries,
                   "deaths": self.deaths}
        out.update(refused=dict(self.refused), last_measurement_monotonic_s=self.last_measurement_s)
        write_results(self.p.results_file, out)
        self.get_logger().info(outcome_line(state, out["ticks"], out.get("results"), out.get("reason")))
        self.status(state, flush=True, **{k: v for k, v in out.items() if k not in ("state", "refused")})
        return {"done": 0, "stopped": 0}.get(state, 3)

    def on_shutdown(self) -> None:
        self.link.close()


def main(args=None):
    raise SystemExit(run_node(BridgeNode, args, loop=lambda node, sp: node.loop(sp)))


if __name__ == "__main__":
    main()

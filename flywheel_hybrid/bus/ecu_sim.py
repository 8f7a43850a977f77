"""vehicle_ecu_sim: the model core's driveline behind the vehicle bus, as the car's ECUs (not a ROS node).

``flywheel-hybrid-ecu`` / ``python -m flywheel_hybrid.bus.ecu_sim [--params-file F ...] [-p NAME:=VALUE ...]
[--serve-bus] [--bus-log FILE.asc|.blf] [--results FILE.json]`` reads the same parameter files as
the graph (``bus_interface``, ``bus_channel``, ``bus_bitrate``, ``lockstep``, ``cycle``, ...).

Each tick k it sends the measurement frames ``FH_Meas*`` for k and receives the command frames
``FH_Cmd*`` that answer k (E2E-checked, ``flywheel_hybrid.bus.e2e``):

- lockstep: it steps as soon as the command set of tick k is in; none within
  ``lockstep_timeout_s`` -> safe command, the run ends ``failed``;
- real time: once tick 0 is answered, a 10 ms clock (``control_period_s``); the command set of
  tick k received within the cycle is applied, else the last one is held, and after
  ``bus_lost_after_cycles`` consecutive losses the safe command
  (``flywheel_hybrid.model.controllers.safe_command``) is applied until commands come back.
  Real time runs SCHED_FIFO at ``realtime_priority`` (``flywheel_hybrid.bus.realtime``), the
  hub it serves included, as the control nodes and the bridge do.

At the end it sends its results (``flywheel_hybrid.model.sim.summarise``, the same as the batch
run through the codec) as an ISO 15765-2 transfer on ``FH_Results`` and writes them to
``--results``.  Start: when it serves the hub, the ECU sends tick 0 once ``--bus-peers`` clients
(default 1, the bridge) have joined; tick 0 then waits for its command up to ``START_TIMEOUT_S``
(the graph starts meanwhile).
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import time

from flywheel_hybrid.bus.buslog import BusLog
from flywheel_hybrid.bus.codec import Codec
from flywheel_hybrid.bus.link import Link
from flywheel_hybrid.bus.realtime import apply_realtime
from flywheel_hybrid.bus.supervised import end_with_launcher
from flywheel_hybrid.bus.transport import open_port
from flywheel_hybrid.model.plant_run import PlantRun
from flywheel_hybrid.params import ParameterError, default_config_files, load_params, parse_override

START_TIMEOUT_S = 120.0
HUB_SWITCH_INTERVAL_S = 0.0005


class EcuSim:
    """The driveline on its own clock behind a bus :class:`~flywheel_hybrid.bus.link.Link`."""

    def __init__(self, p, link: Link, codec: Codec):
        self.p, self.link, self.codec = p, link, codec
        self.plant_run = PlantRun(p)     # the driveline on the cycle with its monitor (as the plant node)
        self.plant, self.n = self.plant_run.plant, self.plant_run.n
        self.stop_requested = False
        self.safe_ticks = self.late_ticks = self.fresh_ticks = 0
        self.last_command_tick = None
        self.safe_events: list[dict] = []   # each entry into the safe command (first 20)
        self.realtime: dict = {}            # what apply_realtime applied (real-time mode)

    def _measure(self, k: int):
        """Send measurement k; what the receiver decodes of it (for the trace check, as the batch)."""
        frames = self.link.send(k, self.plant_run.measure())
        self.link.rx.expect(k, None if k == 0 else time.monotonic())
        return self.codec.measurement.decode(dict(frames))[1]

    def wait_for_peers(self, n: int) -> None:
        """Served hub: wait (up to ``START_TIMEOUT_S``) until ``n`` clients have joined the bus."""
        t0 = time.monotonic()
        while (self.link.port.peers() or 0) < n and not self.stop_requested:
            if time.monotonic() - t0 > START_TIMEOUT_S:
                raise RuntimeError(f"no {n} bus peer(s) after {START_TIMEOUT_S} s")
            time.sleep(0.02)

    def run(self) -> dict:
        """Run the cycle; the results document (also sent on the bus)."""
        p, run, link, dt = self.p, self.plant_run, self.link, self.p.control_period_s
        state, reason, cmd = "done", None, None
        next_t = None
        wall0 = time.monotonic()
        k = 0
        for k in range(self.n):
            if self.stop_requested:
                state = "stopped"
                break
            q = self._measure(k)
            if p.lockstep or k == 0:
                got = link.wait_set(time.monotonic() + (START_TIMEOUT_S if k == 0 else p.lockstep_timeout_s),
                                    lambda: self.stop_requested)
                if got is None:
                    if self.stop_requested:
                        state = "stopped"
                        break
                    run.step_safe()
                    self._safe(k)
                    state, reason = "failed", f"no command set for tick {k} (lockstep timeout)"
                    break
                cmd = got[1]
                self.last_command_tick = k
                self.fresh_ticks += 1
                next_t = time.monotonic()
            else:
                next_t += dt
                got = None
                while True:
                    s = link.wait_set(next_t, lambda: self.stop_requested)
                    if s is None:
                        break
                    got = s                          # the newest complete set of the cycle
                if got is not None:
                    cmd = got[1]
                    self.last_command_tick = k
                    self.fresh_ticks += 1
                elif link.rx.miss():
                    cmd = run.safe_command()
                    self._safe(k)
                else:
                    self.late_ticks += 1             # held: the last command stays in force
            run.step(q, cmd)                         # the monitor sees the bus values, as sim.run would
        else:
            k = self.n
        doc = {"node": "vehicle_ecu_sim", "state": state, "reason": reason, "ticks": k,
               "wall_s": time.monotonic() - wall0, "sim_s": k * dt,
               "results": run.results(),
               "timing": {"safe_command_ticks": self.safe_ticks, "held_command_ticks": self.late_ticks,
                          "last_command_tick": self.last_command_tick, "safe_events": self.safe_events,
                          "realtime": self.realtime},
               "applied_commands": {"fresh": self.fresh_ticks, "late": self.late_ticks, "safe": self.safe_ticks},
               "bus": link.counters()}
        link.send_results(doc)
        return doc

    def _safe(self, k: int) -> None:
        """Count a tick on the safe command; note when the safe state begins (and which command came last)."""
        self.safe_ticks += 1
        events = self.safe_events
        if (not events or events[-1]["until_tick"] != k - 1) and len(events) < 20:
            events.append({"from_tick": k, "last_command_tick": self.last_command_tick, "until_tick": k})
        elif events and events[-1]["until_tick"] == k - 1:
            events[-1]["until_tick"] = k


def _params(args):
    """The shipped files, ``--params-file`` files, then ``-p NAME:=VALUE`` overrides (as ``ros2 run``)."""
    overrides = dict(parse_override(text.replace(":=", "=", 1)) for text in args.p)
    return load_params(default_config_files() + list(args.params_file), overrides)


def main(argv=None) -> int:
    """Command line of the ECU simulator."""
    ap = argparse.ArgumentParser(prog="flywheel-hybrid-ecu", description=__doc__.splitlines()[0])
    ap.add_argument("--params-file", action="append", default=[], help="extra ROS 2 params file(s)")
    ap.add_argument("-p", action="append", default=[], metavar="NAME:=VALUE", help="parameter override")
    ap.add_argument("--serve-bus", action="store_true", help="serve the loopback bus hub at bus_channel")
    ap.add_argument("--bus-peers", type=int, default=1, help="with --serve-bus: clients to wait for before tick 0")
    ap.add_argument("--bus-log", default="", help="log every frame to this .asc or .blf file")
    ap.add_argument("--results", default="", help="also write the results document to this JSON file")
    a = ap.parse_args(argv)
    try:
        p = _params(a)
    except ParameterError as e:
        print(f"[vehicle_ecu_sim] parameter error: {e}", file=sys.stderr)
        return 2
    codec = Codec()
    realtime = {}
    if not p.lockstep:      # before the bus opens: the hub's threads inherit the policy
        realtime = apply_realtime(p.realtime_priority, p.realtime_lock_memory,
                                  lambda line: print(f"[vehicle_ecu_sim] {line}", file=sys.stderr, flush=True))
    if a.serve_bus and p.bus_interface == "remote":    # the hub's threads hand frames over at once (default 5 ms)
        sys.setswitchinterval(HUB_SWITCH_INTERVAL_S)
    port = open_port(p.bus_interface, p.bus_channel, p.bus_bitrate, serve=a.serve_bus)
    max_age = p.lockstep_timeout_s if p.lockstep else p.bus_max_frame_age_s
    link = Link(port, codec.measurement, codec.command, p.bus_lost_after_cycles, max_age, codec.results_id,
                BusLog(a.bus_log) if a.bus_log else None)
    ecu = EcuSim(p, link, codec)
    ecu.realtime = realtime

    def _stop(signum, frame):
        ecu.stop_requested = True
    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    end_with_launcher()                       # SIGTERM (a clean stop) if the launcher goes
    doc = None
    try:
        if a.serve_bus:
            ecu.wait_for_peers(a.bus_peers)
        doc = ecu.run()
        if a.results:
            with open(a.results, "w", encoding="utf-8") as f:
                json.dump(doc, f, indent=1)
        print(json.dumps({k: doc[k] for k in ("state", "ticks", "timing", "bus")}), file=sys.stderr, flush=True)
        # the bus stays up (the hub serves the bridge) until the process is told to end
        while a.serve_bus and not ecu.stop_requested:
            time.sleep(0.05)
    finally:
        link.close()
    return {"done": 0, "stopped": 0}.get(doc["state"], 3)


if __name__ == "__main__":
    raise SystemExit(main())

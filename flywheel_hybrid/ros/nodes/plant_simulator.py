"""plant_simulator node: the model core's driveline behind the car's topic interface.

in: ``actuator_command`` (exactly what a real driveline takes) - out: ``measurement`` (the
speeds, fuel, clutch states and ratio a real driveline reports) and ``/clock``.  A vehicle
bus bridge that publishes/consumes the same two topics replaces this node with no change
to any other node.

Start: tick 0 is published only when this node's edges are matched and every node of the
graph (``graph_nodes``) has reported ``ready`` on ``/diagnostics`` (see ``common``).

Time:
- lockstep (``lockstep: true``): publish tick k, wait until ``actuator_command`` tick k has
  arrived, step, publish k+1 - deterministic and as fast as the graph allows.
- real time: a wall-clock loop at ``1 / control_period_s``; the command of tick k is
  applied at the end of period k; a late one (at most ``heartbeat_timeout_s`` old) is
  applied while it lasts, then the safe command.

Commands are taken only for the tick being stepped (lockstep: exactly k; real time:
k - heartbeat ticks .. k), so no message can be kept as "newest" by its tick alone.

Node deaths: the launcher's supervisor (``graph_supervisor`` on ``/diagnostics``) reports a
control node's death within milliseconds; from the next tick the plant applies the safe
command (engine off, clutches open, no brake, ratio held) until the node is back and fresh
commands flow again.  In lockstep the plant holds the tick while a dead node is being
restarted (``respawn``), and ends the run as ``failed`` when it is not; a command that does
not come within ``lockstep_timeout_s`` ends it too.  The results list every death reported
(``deaths``: ``nodes``, ``seen_at_tick``, ``back_seen_at_tick``).

At the end the plant publishes ``done`` (or ``failed``) with the same results the batch
runner computes (``flywheel_hybrid.model.sim.summarise``), writes them to ``results_file``
when set, and exits: 0 = done, 3 = failed.
"""
import time

from flywheel_hybrid.model.plant_run import PlantRun
from flywheel_hybrid.ros import contract
from flywheel_hybrid.ros.nodes.common import GraphNode, outcome_line, write_results
from flywheel_hybrid.ros.nodes.lifetime import run_node

CONTROL_NODES = ("driver", "pedal_translation", "steering_management", "component_controllers")


class PlantNode(GraphNode):
    def __init__(self):
        super().__init__("plant_simulator")
        self.plant_run = PlantRun(self.p)      # the driveline on the cycle with its monitor (as the bus ECU)
        self.plant, self.n = self.plant_run.plant, self.plant_run.n
        self.pub = self.measurement_pub()          # measurement, then /clock
        self.k = 0                       # the tick being stepped
        self.cmd = None                  # (tick, ActuatorCommand) newest valid command for this tick window
        self.timeout_ticks = max(1, int(round(self.p.heartbeat_timeout_s / self.dt)))
        self.contract_sub(contract.ACTUATOR_COMMAND, self.on_command, self.check_ratio)
        self.deaths: list[dict] = []     # each death the supervisor reported: nodes, ticks seen dead / back
        self.last_measurement_s = None   # CLOCK_MONOTONIC [s] of the newest measurement published (host-wide)
        self.applied = {"fresh": 0, "late": 0, "safe": 0}
        self.safe_entries: list[dict] = []
        self.in_safe = False
        self.missed_ticks: list[int] = []

    # ------------------------------------------------------------------ inputs
    def on_command(self, tick, c):
        if self.p.lockstep:
            if tick != self.k:
                return f"tick {tick} is not the tick being stepped ({self.k})"
        elif not self.k - self.timeout_ticks <= tick <= self.k:
            return f"tick {tick} is outside the window {self.k - self.timeout_ticks} .. {self.k} being stepped"
        if self.cmd is not None and tick <= self.cmd[0]:
            return f"tick {tick} is not newer than the command held for tick {self.cmd[0]}"
        self.cmd = (tick, c)
        return None

    def on_dead(self, dead: set) -> None:
        if dead and not self.dead:
            self.deaths.append({"nodes": sorted(dead), "seen_at_tick": self.k})
            self.in_safe = False          # a death opens its own safe entry, even within a stall's
            self.get_logger().error(f"supervisor reports {sorted(dead)} dead at tick {self.k}")
        elif self.dead and not dead:
            self.deaths[-1]["back_seen_at_tick"] = self.k
            self.get_logger().warning(f"supervisor reports {sorted(self.dead)} back at tick {self.k}")
        self.dead = {d for d in dead if d in CONTROL_NODES}

    # ------------------------------------------------------------------ the run
    def publish(self, k):
        """Publish tick k's measurement and clock; returns the measurement (the monitor's too)."""
        self.last_measurement_s = time.monotonic()
        m = self.plant_run.measure()
        self.pub(k, m)
        return m

    def loop(self, spinner) -> int:
        if not self.wait_for_graph(spinner):
            if self.stop_requested:
                return self.finish("stopped", 0, time.monotonic(), [])
            return self.finish("failed", 0, time.monotonic(), [], reason=self.start_failure)
        self.status("running", ticks=self.n)
        p, dt = self.p, self.dt
        periods = []
        wall0 = time.monotonic()
        next_t = wall0
        last_step = None
        for k in range(self.n):
            self.k = k
            if self.stop_requested:
                return self.finish("stopped", k, wall0, periods)
            m = self.publish(k)             # the plant does not move until it steps below
            if p.lockstep or k == 0:        # real time starts once the chain answered tick 0
                failure = self._wait_lockstep(spinner, k)
                if self.stop_requested:
                    return self.finish("stopped", k, wall0, periods)
                if failure:
                    self.plant_run.step_safe()
                    self._note_safe(k, failure)
                    return self.finish("failed", k, wall0, periods, reason=failure)
                cmd = self.cmd[1]
                self.applied["fresh"] += 1
                next_t = time.monotonic()
            else:
                next_t += dt
                while True:
                    left = next_t - time.monotonic()
                    if left <= 0.0 or self.stop_requested:
                        break
                    spinner.once(left)
                now = time.monotonic()
                if last_step is not None:
                    periods.append(now - last_step)
                last_step = now
                cmd = self._realtime_command(k)
            self.plant_run.step(m, cmd)
            self.health_tick()
        return self.finish("done", self.n, wall0, periods)

    def _wait_lockstep(self, spinner, k) -> str | None:
        """Wait for the command of tick k; the reason the run must end, or None."""
        deadline = time.monotonic() + self.p.lockstep_timeout_s
        while (self.cmd is None or self.cmd[0] != k) and not self.stop_requested:
            if self.dead:
                if not self.respawn:
                    return f"node(s) {sorted(self.dead)} died at tick {k}"
                deadline = time.monotonic() + self.p.lockstep_timeout_s    # held while they restart
            elif time.monotonic() > deadline:
                return f"lockstep timeout at tick {k}: no actuator_command within {self.p.lockstep_timeout_s} s"
            spinner.once(0.05)
            self.health_tick()
        return None

    def _realtime_command(self, k):
        """The command applied at the end of real-time period k."""
        if not self.dead and self.cmd is not None and self.cmd[0] == k:
            self.applied["fresh"] += 1
            self._leave_safe(k)
            return self.cmd[1]
        if not self.dead and self.cmd is not None and k - self.cmd[0] <= self.timeout_ticks:
            self.applied["late"] += 1
            self._note_miss(k)
            return self.cmd[1]
        self.applied["safe"] += 1
        self._note_miss(k)
        self._note_safe(k, f"node(s) {sorted(self.dead)} dead" if self.dead else
                        f"no command for {self.timeout_ticks} ticks")
        return self.plant_run.safe_command()

    def _note_safe(self, k, reason) -> None:
        if not self.in_safe:
            self.in_safe = True
            last = self.deaths[-1] if self.deaths else {}
            entry = {"tick": k, "reason": reason, "death_seen_at_tick": last.get("seen_at_tick")}
            if len(self.safe_entries) < 500 or self.dead:
                self.safe_entries.append(entry)
            self.get_logger().error(f"safe state from tick {k}: {reason}")
            self.status("safe", **{"safe_at_tick": k, "safe_reason": reason})

    def _leave_safe(self, k) -> None:
        if self.in_safe:
            self.in_safe = False
            if self.safe_entries:
                back = self.deaths[-1].get("back_seen_at_tick") if self.deaths else None
                self.safe_entries[-1].update(left_at_tick=k, back_seen_at_tick=back)
            self.get_logger().warning(f"fresh commands again at tick {k}: leaving the safe state")
            self.status("running", left_safe_at_tick=k)

    def _note_miss(self, k: int) -> None:
        if len(self.missed_ticks) < 50:
            self.missed_ticks.append(k)

    def finish(self, state, ticks, wall0, periods, reason=None) -> int:
        wall = time.monotonic() - wall0
        res = self.plant_run.results()
        timing = {}
        if periods:
            jit = sorted(abs(x - self.dt) * 1e3 for x in periods)
            timing = {"period_jitter_p99_ms": jit[int(0.99 * (len(jit) - 1))],
                      "period_jitter_max_ms": jit[-1], "late_command_ticks": self.applied["late"],
                      "safe_command_ticks": self.applied["safe"], "first_missed_ticks": self.missed_ticks,
                      "realtime": self._health_extra.get("realtime")}
        doc = {"state": state, "ticks": ticks, "wall_s": wall, "sim_s": ticks * self.dt, "results": res,
               "timing": timing, "reason": reason, "applied_commands": self.applied,
               "safe_entries": self.safe_entries, "deaths": self.deaths, "refused": dict(self.refused),
               "last_measurement_monotonic_s": self.last_measurement_s}
        write_results(self.p.results_file, doc)
        self.get_logger().info(outcome_line(state, ticks, res, reason))
        self.status(state, flush=True, **{k: v for k, v in doc.items() if k not in ("state", "refused")})
        return 0 if state == "done" else 3


def main(args=None):
    raise SystemExit(run_node(PlantNode, args, loop=lambda node, sp: node.loop(sp)))


if __name__ == "__main__":
    main()

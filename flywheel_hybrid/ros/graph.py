"""The processes of one graph run, and the supervisor that watches them (used by the launcher).

:class:`Graph` starts every node as its own OS process (``python -m
flywheel_hybrid.ros.nodes.<name> --ros-args --params-file ...``, the same parameter files
the batch runner reads), restarts one on request, and ends exactly the PIDs it started.
The launcher polls the processes every few milliseconds; its ROS node ``graph_supervisor``
(:class:`~flywheel_hybrid.ros.supervisor.Supervisor`) reports a dead control node on
``/diagnostics`` at once (the plant goes safe from its next tick) and, with ``respawn``, the
launcher restarts it; a restarted node counts as back once it reports ``ready`` again.  The
supervisor reads the nodes' health from ``/diagnostics`` only from the node that a status
names (a forged or malformed status is ignored, never fatal).

Every process gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (DDS stays on loopback).

Shared memory (:mod:`flywheel_hybrid.ros.shm`): only this run's own files count, those the
run's processes map while they live; one of them is left behind when it still exists after
the run and no live process maps it (a file shared with another program's participants is in
use, not leaked).
"""
from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import threading
import time

from flywheel_hybrid.bus.supervised import parent_env
from flywheel_hybrid.ros import contract
from flywheel_hybrid.ros.nodes.lifetime import TEARDOWN_CUT_MARK
from flywheel_hybrid.ros.shm import own_shm_file, shm_mapped_by, shm_segments

NODES = contract.GRAPH_NODES
CONTROL_NODES = ("driver", "pedal_translation", "steering_management", "component_controllers")
ECU = "vehicle_ecu_sim"          # the bus-side vehicle of ``--plant bus`` (a process, not a ROS node)
PLANTS = {"sim": ("plant_simulator",), "bus": ("vehicle_bus_bridge", ECU)}


STACKS_WAIT_S = 1.0              # stop(): time a hung process gets to write its stacks before SIGKILL


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)   # a node's own stop handlers (``run_node``, the ECU) take both


def stop_handlers_installed(pid: int) -> bool | None:
    """Has process ``pid`` installed handlers of its own for SIGINT and SIGTERM (``SigCgt`` in
    ``/proc/<pid>/status``)?  None when ``/proc`` cannot tell (the process is gone, or no procfs).

    Before that a stop request can be lost: a process started in a shell's background inherits
    SIGINT ignored, and Python keeps it so until the node sets its handler; in a foreground start
    SIGINT would raise KeyboardInterrupt into the node's imports instead.  The interpreter
    installs a SIGINT handler of its own (KeyboardInterrupt) but never one for SIGTERM, so both
    bits set means the node's ``_stop`` is in place."""
    try:
        with open(f"/proc/{pid}/status", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("SigCgt:"):
                    caught = int(line.split()[1], 16)
                    return all(caught >> (s - 1) & 1 for s in STOP_SIGNALS)
    except (OSError, ValueError, IndexError):
        return None
    return None


HANDLER_POLL_S = 0.02            # stop(): how often a process still starting is looked at


def log_tail(path: str, lines: int = 60) -> str:
    """The last ``lines`` lines of a log file ('' when it cannot be read)."""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            return "".join(f.readlines()[-lines:])
    except OSError:
        return ""


def graph_env(domain_id: int) -> dict:
    """Environment of a graph process: own domain, loopback discovery, ament prefix, and
    ``faulthandler`` from the interpreter's start (a crash in a C extension - SIGSEGV, SIGABRT -
    writes every thread's Python stack to the node's log, also during its imports).  The Fast DDS
    profile is named by each node itself (``run_node``), so ``ros2 run`` gets it too."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env["PYTHONUNBUFFERED"] = "1"
    env["PYTHONFAULTHANDLER"] = "1"
    env.update(parent_env())             # a child ends (cleanly) when this launcher goes
    return env


def _yaml_scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)             # quoted: a comma-separated list stays one string
    return str(v)


def node_command(name: str, param_files: list[str], params: dict, namespace: str = "") -> list[str]:
    """Command line of one node process."""
    cmd = [sys.executable, "-m", f"flywheel_hybrid.ros.nodes.{name}", "--ros-args"]
    if namespace:
        cmd += ["-r", f"__ns:={namespace}"]
    for f in param_files:
        cmd += ["--params-file", f]
    for k, v in params.items():
        cmd += ["-p", f"{k}:={_yaml_scalar(v)}"]
    return cmd


def ecu_command(param_files: list[str], params: dict) -> list[str]:
    """Command line of the bus-side vehicle (``flywheel_hybrid.bus.ecu_sim``, not a ROS node)
    serving the loopback bus hub at ``bus_channel``."""
    cmd = [sys.executable, "-m", "flywheel_hybrid.bus.ecu_sim", "--serve-bus"]
    for f in param_files:
        cmd += ["--params-file", f]
    for k, v in params.items():                  # its -p takes plain values (as flywheel-hybrid --set)
        cmd += ["-p", f"{k}:={str(v).lower() if isinstance(v, bool) else v}"]
    return cmd


class Graph:
    """The processes of one run; ``stop()`` ends exactly these PIDs."""

    def __init__(self, domain_id: int, param_files: list[str], params: dict, log_dir: str,
                 nodes: tuple[str, ...] = NODES, namespace: str = ""):
        self.domain_id = domain_id
        self.env = graph_env(domain_id)
        self.param_files, self.params, self.namespace = param_files, params, namespace
        self.procs: dict[str, subprocess.Popen] = {}
        self.history: list[dict] = []       # every process ever started: name, pid, exit code
        self.logs = {}
        self.log_dir = log_dir
        self.shm_own: set[str] = set()
        self.shm_before = shm_segments()    # files from before this run (another's, or stale): never its own
        self.killed: dict[str, str] = {}    # name -> log tail, for processes stop() had to kill
        self.failed_at_stop: dict[str, str] = {}   # name -> log tail, for those that ended non-zero on SIGINT
        self.stop_deferred: dict[str, float] = {}  # name -> s stop() waited for its stop handlers (still starting)
        os.makedirs(log_dir, exist_ok=True)
        for name in nodes:
            self.start(name)

    def start(self, name: str) -> subprocess.Popen:
        """Start (or restart) node ``name`` (or the bus-side vehicle ``vehicle_ecu_sim``); its
        log goes on in ``<log_dir>/<name>.log``."""
        log = self.logs.get(name) or open(os.path.join(self.log_dir, f"{name}.log"), "a", encoding="utf-8")
        self.logs[name] = log
        cmd = (ecu_command(self.param_files, self.params) if name == ECU else
               node_command(name, self.param_files, self.params, self.namespace))
        proc = subprocess.Popen(cmd, env=self.env,
                                stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        self.procs[name] = proc
        self.history.append({"name": name, "pid": proc.pid, "exit_code": None})
        return proc

    def note_shm(self) -> None:
        """Remember the shared-memory files the live processes map that are this run's own: their
        participants' segments and the ports of this run's domain (Fast DDS also maps ports that
        every participant on the machine shares, such as ``fastdds_port7000``: not this run's)."""
        mapped = shm_mapped_by(p.pid for p in self.procs.values() if p.poll() is None)
        self.shm_own |= {f for f in mapped if own_shm_file(f, self.domain_id) and f not in self.shm_before}

    def teardown_cut(self) -> list[str]:
        """Nodes whose teardown hit their watchdog (``nodes.lifetime.TEARDOWN_LIMIT_S``): their
        logs hold faulthandler's stacks, and their exit code is the node's own."""
        cut = []
        for name in self.procs:
            with open(os.path.join(self.log_dir, f"{name}.log"), encoding="utf-8", errors="replace") as f:
                if TEARDOWN_CUT_MARK in f.read():
                    cut.append(name)
        return cut

    def _kill(self, name: str, proc: subprocess.Popen) -> None:
        """SIGKILL a process that did not end on SIGINT, after asking it for its stacks
        (SIGUSR1: ``faulthandler`` in every node writes them to its log); the log's tail is
        kept in ``killed[name]``."""
        try:
            proc.send_signal(signal.SIGUSR1)
            proc.wait(timeout=STACKS_WAIT_S)
        except subprocess.TimeoutExpired:
            pass
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)
        self.logs[name].flush()
        self.killed[name] = log_tail(os.path.join(self.log_dir, f"{name}.log"))

    def stop_report(self) -> str:
        """What ``stop`` had to kill or what ended non-zero on SIGINT, with the log tails (stacks
        included): for a failure message."""
        return "\n".join([f"--- {n} did not end on SIGINT; log tail:\n{t}" for n, t in self.killed.items()]
                         + [f"--- {n} ended non-zero on SIGINT; log tail:\n{t}"
                            for n, t in self.failed_at_stop.items()])

    def dead(self) -> dict[str, int]:
        """Processes that have exited, with their exit codes."""
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def _ask_to_stop(self, group: list[str], deadline: float) -> None:
        """SIGINT each live process of ``group`` once its stop handlers are in place
        (:func:`stop_handlers_installed`), so a node still starting gets the request when it
        can take it, exactly once; one that has not set them by ``deadline`` is left to the kill."""
        waiting = [n for n in group if self.procs[n].poll() is None]
        t0, first_look = time.monotonic(), True
        while waiting:
            for n in list(waiting):
                p = self.procs[n]
                if p.poll() is not None:
                    waiting.remove(n)
                elif stop_handlers_installed(p.pid) is not False:    # (None: /proc cannot tell, ask now)
                    p.send_signal(signal.SIGINT)
                    waiting.remove(n)
                    if not first_look:
                        self.stop_deferred[n] = round(time.monotonic() - t0, 3)
            first_look = False
            if waiting:
                if time.monotonic() >= deadline:
                    self.stop_deferred.update({n: round(time.monotonic() - t0, 3) for n in waiting})
                    return
                time.sleep(HANDLER_POLL_S)

    def stop(self, grace_s: float = 10.0) -> dict[str, int]:
        """SIGINT every process (the recorder last, so it can take all that was sent; a process
        still starting as soon as its stop handlers are set), SIGKILL what is left after
        ``grace_s``; exit codes."""
        self.note_shm()
        last = [n for n in ("recorder", ECU) if n in self.procs]   # the recorder takes all; the ECU serves the bus
        order = [n for n in self.procs if n not in last] + last
        stopping = {n for n, p in self.procs.items() if p.poll() is None}   # (not those that died before)
        for group in [order[:len(order) - len(last)]] + [[n] for n in last]:
            deadline = time.monotonic() + grace_s   # per group: a slow node does not cut the recorder short
            self._ask_to_stop(group, deadline)
            for n in group:
                p = self.procs[n]
                try:
                    p.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    self._kill(n, p)
                    continue
                if p.returncode != 0 and n in stopping:
                    self.logs[n].flush()
                    self.failed_at_stop[n] = log_tail(os.path.join(self.log_dir, f"{n}.log"))
        for log in self.logs.values():
            log.close()
        codes = {n: p.returncode for n, p in self.procs.items()}
        by_pid = {p.pid: p.returncode for p in self.procs.values()}
        for h in self.history:
            if h["pid"] in by_pid:
                h["exit_code"] = by_pid[h["pid"]]
        return codes


def _pidfds_work() -> bool:
    """Can this process open a pidfd (Python >= 3.9 on Linux >= 5.3)?"""
    try:
        os.close(os.pidfd_open(os.getpid()))
        return True
    except (AttributeError, OSError):
        return False


class ExitWatch:
    """Wakes the supervisor the moment a process of ``graph`` exits, without polling.

    A thread waits on a Linux pidfd (``os.pidfd_open``) of every process of the graph that has
    not been reaped; when one becomes readable (the process exited) it calls ``wake()`` (the
    supervisor's guard condition, which ends its DDS wait).  Processes started later (respawns)
    are picked up within ``REFRESH_S``; one that exits before then is seen on that refresh, its
    pidfd readable at once.  ``active`` is False where pidfds do not work (no ``os.pidfd_open``,
    or a kernel before 5.3 refusing it): the supervisor then polls every ``POLL_S`` as before.
    """

    REFRESH_S = 0.1

    def __init__(self, graph: "Graph", wake):
        self.graph, self.wake = graph, wake
        self._stop = threading.Event()
        self.active = _pidfds_work()
        self._thread = None
        if self.active:
            self._thread = threading.Thread(target=self._run, name="fh.exit.watch", daemon=True)
            self._thread.start()

    def _run(self) -> None:
        fds: dict[int, int] = {}            # pid -> pidfd, until that process exited
        done: set[int] = set()
        try:
            while not self._stop.is_set():
                for proc in list(self.graph.procs.values()):
                    if proc.pid in fds or proc.pid in done or proc.returncode is not None:
                        continue
                    try:
                        fds[proc.pid] = os.pidfd_open(proc.pid)
                    except OSError:          # gone (and reaped) already: the supervisor has seen it
                        done.add(proc.pid)
                poller = select.poll()
                for fd in fds.values():
                    poller.register(fd, select.POLLIN)
                exited = {fd for fd, _ in poller.poll(1000 * self.REFRESH_S)}
                for pid, fd in list(fds.items()):
                    if fd in exited:
                        os.close(fd)
                        del fds[pid]
                        done.add(pid)
                if exited and not self._stop.is_set():
                    self.wake()
        finally:
            for fd in fds.values():
                os.close(fd)

    def close(self) -> None:
        """Stop watching (before the supervisor's node goes)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2 * self.REFRESH_S + 1.0)

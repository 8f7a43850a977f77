"""Real-time set-up of a process, ROS-free: SCHED_FIFO on the control path, memory locked, GC frozen.

SCHED_FIFO goes to the calling thread - the process's control loop - and to the threads it
starts afterwards (they inherit it).  Of the threads that exist already (a graph node calls this
once its node is built: the middleware's), only the ones every message passes through - Fast
DDS's receive threads, :data:`RECEIVE_THREAD_PREFIXES` - get SCHED_FIFO too; the others
(discovery, events, the async writers) get nice ``MIDDLEWARE_NICE``.  A process off the control
path that control messages still reach (the recorder) gets SCHED_FIFO for its receive threads
only (:func:`apply_receive_realtime`: they hold a lock its publishers share), and in lockstep
with ``lockstep_realtime`` its own thread at the lowest SCHED_FIFO priority
(:func:`apply_background_realtime`: it must keep pace with a chain that does not wait for it).

A :class:`CpuGuard` thread (SCHED_FIFO one priority above the control thread, asleep but for a
few microseconds per period) bounds what the middleware's real-time threads may take: one that
uses more than ``GUARD_MAX_CPU_SHARE`` of a core over a ``GUARD_PERIOD_S`` is put back on the normal
scheduler at ``MIDDLEWARE_NICE`` for good, with a warning.  Fast DDS offers no such bound
itself, and a spinning thread at SCHED_FIFO was seen to starve the machine: the async writer
thread of two nodes spun for 17 min after a peer was SIGKILLed in a real-time respawn test
(load 117; the launcher's SIGINT was never handled), when every thread of a node ran SCHED_FIFO.
Now such a thread loses its priority within one guard period, and the async writers never get it.

The bus-side vehicle (``flywheel_hybrid.bus.ecu_sim``, no DDS) calls :func:`apply_realtime` in
real-time mode before it opens the bus, so the loopback hub it serves (its server and connection
threads, created afterwards, inherit the policy) and its 10 ms clock run at the same priority as
the control nodes and the bridge (``realtime_priority``).  Each step falls back with a warning
where the OS refuses it.
"""
from __future__ import annotations

import ctypes
import errno
import gc
import os
import threading
import time
from typing import Callable

# The normal-scheduler threads that exist when the control thread takes SCHED_FIFO (the DDS
# middleware's: delivery, discovery, async writer) run at this nice value: ahead of the machine's
# other normal work (recorder, launcher, a load) when they wake with a message - about 9 to 1 in
# CPU share against nice 0 - yet a thread of them that busy-loops still leaves a nice-0 process
# about a tenth of its core, and never holds off a SCHED_FIFO control thread.  Assumed.
MIDDLEWARE_NICE = -10
#: Fast DDS's receive threads (``dds.shm.<port>``: shared memory, ``dds.udp.<port>``: UDP), on the path of
#: every message between the nodes: SCHED_FIFO at the control thread's priority, under the guard
RECEIVE_THREAD_PREFIXES = ("dds.shm.", "dds.udp.")
RECEIVE_THREAD_EXCLUDED = ("dds.shm.wdog",)     # the shared-memory watchdog: not on a message's path
#: the guard's period [s] and the share of one core a guarded thread may use over it (a receive thread
#: at 100 Hz uses well under 1 %); assumed
GUARD_PERIOD_S = 0.5
GUARD_MAX_CPU_SHARE = 0.5
GUARD_THREAD_NAME = "fh.cpu.guard"                # as ps -L and /proc show it


def apply_realtime(priority: int, lock_memory: bool, warn: Callable[[str], None]) -> dict:
    """SCHED_FIFO at ``priority`` for the calling thread (and those it starts later), ``mlockall``,
    the GC out of the loop.

    Parameters
    ----------
    priority : int
        ``realtime_priority``; 0 keeps the normal scheduler.
    lock_memory : bool
        ``realtime_lock_memory``: lock memory (current and future) and freeze the objects of the
        start-up, automatic garbage collection off.
    warn : callable
        Gets one line for each step the OS refuses.

    Returns
    -------
    dict
        ``sched_fifo``, ``middleware_nice``, ``receive_threads_fifo`` (names), ``guard_demoted``
        (names of threads the guard has demoted so far: the guard updates it), ``mlockall``,
        ``mlockall_onfault`` (pages locked as they are touched), ``gc_frozen``: what was applied.
    """
    done = nothing_applied()
    if priority > 0:
        try:
            # 0: this thread only (Linux); the threads it starts later inherit, the middleware's do not
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            done["sched_fifo"] = True
        except (OSError, AttributeError) as e:
            warn(f"real-time scheduling refused ({e}): normal scheduler")
        if done["sched_fifo"]:
            done["middleware_nice"] = _renice_other_threads(MIDDLEWARE_NICE, warn)
            _guarded_receive_threads(priority, done, warn)
    if lock_memory:
        try:
            done["mlockall_onfault"] = _lock_memory()
            done["mlockall"] = True
        except (OSError, AttributeError) as e:
            warn(f"mlockall refused ({e}): memory may be paged")
        gc.collect()
        gc.freeze()
        gc.disable()
        done["gc_frozen"] = True
    return done


MCL_CURRENT, MCL_FUTURE, MCL_ONFAULT = 1, 2, 4       # <sys/mman.h>


def _lock_memory() -> bool:
    """``mlockall``: every page of the process stays in memory.  With ``MCL_ONFAULT`` (Linux 4.4)
    a page is locked when it is first touched, not when it is mapped.  With ``MCL_FUTURE`` alone
    every mapping made later (a thread's 8 MiB stack, a peer's shared-memory segment once
    discovery finds it) is populated in full by the thread that maps it, before it goes on, with
    the process's memory-map lock held (a thread that maps or unmaps memory meanwhile, as
    Python's allocator does for each new arena, waits for it).  Falls back to ``MCL_CURRENT |
    MCL_FUTURE`` where the kernel has no ``MCL_ONFAULT``; True when ``MCL_ONFAULT`` is in effect.
    Raises OSError when refused."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) == 0:
        return True
    if ctypes.get_errno() == errno.EINVAL and libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
        return False
    raise OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno()))


def apply_receive_realtime(priority: int, warn: Callable[[str], None]) -> dict:
    """SCHED_FIFO at ``priority`` for this process's middleware receive threads only, under the
    guard; the calling thread and the others stay on the normal scheduler.

    For a process off the control path that the control messages still pass into (the recorder,
    a benchmark's listener).  Why: a publisher puts each message into every reader's
    shared-memory port under that port's interprocess mutex, and the reader's receive thread
    takes the same mutex when it wakes (Fast DDS ``SharedMemGlobal::Port``: ``try_push`` /
    ``wait_pop``); the mutex does not inherit priority, so a receive thread on the normal
    scheduler that is preempted (by a load, say) while it holds it makes a SCHED_FIFO publisher
    wait for as long (priority inversion).  At SCHED_FIFO the receive thread holds it for
    microseconds.  Returns the same document as :func:`apply_realtime` (``sched_fifo`` false:
    the process's own threads are not real-time).
    """
    done = nothing_applied()
    if priority > 0:
        _guarded_receive_threads(priority, done, warn)
    return done


#: SCHED_FIFO priority of a thread off the control path that must still keep pace with it (the
#: recorder's in lockstep_realtime): the lowest there is, so it preempts every normal-scheduler
#: process (a load) and never a node of the chain (at ``realtime_priority`` >= 2)
BACKGROUND_PRIORITY = 1


def apply_background_realtime(warn: Callable[[str], None]) -> bool:
    """SCHED_FIFO at :data:`BACKGROUND_PRIORITY` for the calling thread (and those it starts later);
    False, with a warning, where the OS refuses it.

    For the recorder in lockstep with ``lockstep_realtime``: the chain at SCHED_FIFO runs ahead of
    anything on the normal scheduler, and lockstep does not wait for the recorder, so a recorder
    that competed with a load on the normal scheduler fell more than its reader history (1,000
    messages a topic) behind and lost messages (a loaded soak run).  Its work is bounded by the
    chain's (what the chain publishes), and the kernel's real-time throttling leaves the normal
    scheduler a share of each core whatever it does."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(BACKGROUND_PRIORITY))
        return True
    except (OSError, AttributeError) as e:
        warn(f"real-time scheduling (priority {BACKGROUND_PRIORITY}) refused ({e}): normal scheduler")
        return False


def nothing_applied() -> dict:
    """The document of :func:`apply_realtime` before any step is applied (also what a process that
    does not take the real-time mode reports)."""
    return {"sched_fifo": False, "middleware_nice": None, "receive_threads_fifo": [], "guard_demoted": [],
            "mlockall": False, "mlockall_onfault": False, "gc_frozen": False}


def _guarded_receive_threads(priority: int, done: dict, warn: Callable[[str], None]) -> None:
    """SCHED_FIFO at ``priority`` for the receive threads, a :class:`CpuGuard` over them; noted in ``done``."""
    fifo = _promote_receive_threads(priority, warn)
    done["receive_threads_fifo"] = sorted(fifo.values())
    if fifo:
        CpuGuard(fifo, priority, done, warn).start()


def _renice_other_threads(nice: int, warn: Callable[[str], None]) -> int | None:
    """``nice`` for every thread of this process but the calling one (Linux: per-thread nice via
    ``setpriority(PRIO_PROCESS, tid)``); the value set, or None where the OS refuses it."""
    me = threading.get_native_id()
    try:
        for tid in os.listdir("/proc/self/task"):
            if int(tid) != me:
                try:
                    os.setpriority(os.PRIO_PROCESS, int(tid), nice)
                except ProcessLookupError:          # a thread that ended meanwhile
                    pass
    except (OSError, AttributeError) as e:
        warn(f"middleware threads' nice {nice} refused ({e}): nice 0")
        return None
    return nice


def thread_names() -> dict[int, str]:
    """``{tid: name}`` of this process's threads (Linux ``/proc/self/task/<tid>/comm``)."""
    out = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/comm", encoding="utf-8") as f:
                out[int(tid)] = f.read().strip()
        except OSError:                              # a thread that ended meanwhile
            pass
    return out


def is_receive_thread(name: str) -> bool:
    """Whether a thread of that name is one of the middleware's receive threads (:data:`RECEIVE_THREAD_PREFIXES`)."""
    return name.startswith(RECEIVE_THREAD_PREFIXES) and name not in RECEIVE_THREAD_EXCLUDED


def _promote_receive_threads(priority: int, warn: Callable[[str], None]) -> dict[int, str]:
    """SCHED_FIFO at ``priority`` for the middleware's receive threads; ``{tid: name}`` of those promoted."""
    fifo = {}
    for tid, name in thread_names().items():
        if is_receive_thread(name):
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
                fifo[tid] = name
            except ProcessLookupError:
                pass
            except OSError as e:
                warn(f"real-time scheduling of receive thread {name} refused ({e}): nice {MIDDLEWARE_NICE}")
    return fifo


def _cpu_ticks(tid: int) -> int | None:
    """utime + stime of a thread of this process [clock ticks], None once it has ended."""
    try:
        with open(f"/proc/self/task/{tid}/stat", encoding="ascii") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(fields[11]) + int(fields[12])        # fields 14 and 15 of proc(5), counted after the name


class CpuGuard(threading.Thread):
    """Puts a middleware thread that has taken more than ``GUARD_MAX_CPU_SHARE`` of a core over a
    ``GUARD_PERIOD_S`` back on the normal scheduler (nice ``MIDDLEWARE_NICE``), for good.

    It runs SCHED_FIFO one priority above the control thread (it inherits the caller's policy), so a
    spinning thread at the control priority cannot hold it off; it sleeps between its checks, and
    ends with its process (a daemon thread) or once every watched thread has ended or been demoted.

    Parameters
    ----------
    threads : dict
        ``{tid: name}`` of the threads to watch.
    priority : int
        The control thread's real-time priority.
    report : dict
        ``apply_realtime``'s result: ``guard_demoted`` gets the names demoted (a new list each time).
    warn : callable
        Gets one line per demotion.
    """

    def __init__(self, threads: dict[int, str], priority: int, report: dict, warn: Callable[[str], None],
                 period_s: float = GUARD_PERIOD_S, max_share: float = GUARD_MAX_CPU_SHARE):
        super().__init__(name=GUARD_THREAD_NAME, daemon=True)
        self.threads = dict(threads)
        self.priority = min(priority + 1, os.sched_get_priority_max(os.SCHED_FIFO))
        self.report, self.warn = report, warn
        self.period_s, self.max_share = period_s, max_share

    def start(self) -> None:
        """Start the thread and give it its name and priority before returning (``Thread.start``
        returns once the thread runs, so its id is known): the guard is in place when
        ``apply_realtime`` returns."""
        super().start()
        try:
            with open(f"/proc/self/task/{self.native_id}/comm", "w", encoding="ascii") as f:
                f.write(GUARD_THREAD_NAME)
        except OSError:
            pass
        try:
            os.sched_setscheduler(self.native_id, os.SCHED_FIFO, os.sched_param(self.priority))
        except OSError as e:
            self.warn(f"cpu guard: priority {self.priority} refused ({e}); it runs at the control priority")

    def run(self) -> None:
        period_ticks = self.period_s * os.sysconf("SC_CLK_TCK")    # one core's CPU time over a period
        last = {tid: _cpu_ticks(tid) for tid in self.threads}
        while self.threads:
            time.sleep(self.period_s)
            for tid in list(self.threads):
                now = _cpu_ticks(tid)
                if now is None:                          # the thread has ended
                    del self.threads[tid]
                    continue
                share = (now - last[tid]) / period_ticks
                if share > self.max_share:
                    self._demote(tid, share)
                last[tid] = now

    def _demote(self, tid: int, share: float) -> None:
        name = self.threads.pop(tid)
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
            os.setpriority(os.PRIO_PROCESS, tid, MIDDLEWARE_NICE)
        except OSError:                                  # it ended meanwhile
            return
        self.report["guard_demoted"] = self.report.get("guard_demoted", []) + [name]
        self.warn(f"cpu guard: middleware thread {name} used {share:.0%} of a core over {self.period_s} s at "
                  f"SCHED_FIFO: back on the normal scheduler at nice {MIDDLEWARE_NICE}")

"""Real-time set-up (``flywheel_hybrid.bus.realtime``): who gets SCHED_FIFO, and the CPU guard.

Each test runs its process in a child (the scheduling of the test process itself is left alone):
one with a real rclpy node, so the threads are Fast DDS's own, and one with threads named as the
middleware names its own, one of which spins, to show the guard taking its priority away.
"""
import json
import os
import subprocess
import sys

import pytest

from flywheel_hybrid.bus import realtime
from graphkit import DOMAIN

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

POLICIES = """
import json, os
def policies():
    from flywheel_hybrid.bus.realtime import thread_names
    out = {}
    for tid, name in thread_names().items():
        try:
            out[f"{name}#{tid}"] = [os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority,
                                    os.getpriority(os.PRIO_PROCESS, tid)]
        except OSError:
            pass
    return out
"""

DDS_NODE = POLICIES + """
import rclpy
from std_msgs.msg import Float64MultiArray
from flywheel_hybrid.bus.realtime import apply_realtime
rclpy.init()
node = rclpy.create_node("realtime_probe")
pub = node.create_publisher(Float64MultiArray, "probe", 10)
sub = node.create_subscription(Float64MultiArray, "probe", lambda m: None, 10)
warnings = []
done = apply_realtime(20, False, warnings.append)
print(json.dumps({"done": done, "warnings": warnings, "threads": policies()}))
node.destroy_node()
rclpy.shutdown()
"""

RECEIVE_ONLY_NODE = DDS_NODE.replace("from flywheel_hybrid.bus.realtime import apply_realtime",
                                     "from flywheel_hybrid.bus.realtime import apply_receive_realtime") \
    .replace("done = apply_realtime(20, False, warnings.append)", "done = apply_receive_realtime(20, warnings.append)")

SPINNER = POLICIES + """
import threading, time
from flywheel_hybrid.bus import realtime
go, stop = threading.Event(), threading.Event()
def named(name, spin):
    def body():
        with open(f"/proc/self/task/{threading.get_native_id()}/comm", "w") as f:
            f.write(name)
        go.wait()
        while not stop.is_set():
            if not spin:
                time.sleep(0.01)
    t = threading.Thread(target=body, daemon=True)
    t.start()
    return t
threads = [named("dds.shm.61001", True), named("dds.udp.61002", False), named("dds.asyn.0.0", False)]
time.sleep(0.2)
warnings = []
done = realtime.apply_realtime(20, False, warnings.append)
before = policies()
go.set()
deadline = time.monotonic() + 5.0
while not done["guard_demoted"] and time.monotonic() < deadline:
    time.sleep(0.05)
waited = 5.0 - (deadline - time.monotonic())
after = policies()
stop.set()
print(json.dumps({"done": done, "warnings": warnings, "before": before, "after": after, "waited_s": waited}))
"""


def run_child(code: str, domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def by_name(threads: dict, prefix: str) -> list:
    return [v for k, v in threads.items() if k.split("#")[0].startswith(prefix)]


def fifo_allowed() -> bool:
    """Whether this machine grants SCHED_FIFO (asked in a child, so this process stays as it is)."""
    code = "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))"
    return subprocess.run([sys.executable, "-c", code], capture_output=True).returncode == 0


@pytest.fixture(scope="module")
def fifo():
    return fifo_allowed()


def test_receive_threads_run_fifo_the_other_dds_threads_at_nice(fifo):
    r = run_child(DDS_NODE, DOMAIN + 38)
    threads, done = r["threads"], r["done"]
    receive = [v for k, v in threads.items() if realtime.is_receive_thread(k.split("#")[0])]
    others = [v for k, v in threads.items() if k.startswith("dds.") and not realtime.is_receive_thread(k.split("#")[0])]
    assert receive and others, threads                   # Fast DDS named its threads as this module expects
    if not fifo:
        assert not done["sched_fifo"] and r["warnings"], r
        assert all(v[0] == os.SCHED_OTHER for v in threads.values()), threads
        return
    assert done["sched_fifo"] and done["middleware_nice"] == realtime.MIDDLEWARE_NICE, r
    assert sorted(done["receive_threads_fifo"]) == sorted(
        k.split("#")[0] for k in threads if realtime.is_receive_thread(k.split("#")[0])), r
    assert all(v[:2] == [os.SCHED_FIFO, 20] for v in receive), threads
    assert all(v[0] == os.SCHED_OTHER and v[2] == realtime.MIDDLEWARE_NICE for v in others), threads
    guard = by_name(threads, realtime.GUARD_THREAD_NAME)
    assert guard == [[os.SCHED_FIFO, 21, 0]], threads
    assert by_name(threads, "dds.asyn"), threads     # the threads that once spun at SCHED_FIFO stay off it


def test_the_guard_takes_the_priority_of_a_spinning_middleware_thread(fifo):
    r = run_child(SPINNER, DOMAIN + 39)
    done = r["done"]
    if not fifo:
        assert not done["sched_fifo"] and not done["receive_threads_fifo"] and r["warnings"], r
        return
    assert sorted(done["receive_threads_fifo"]) == ["dds.shm.61001", "dds.udp.61002"], r
    assert by_name(r["before"], "dds.shm.61001") == [[os.SCHED_FIFO, 20, realtime.MIDDLEWARE_NICE]], r["before"]
    assert done["guard_demoted"] == ["dds.shm.61001"], r
    assert r["waited_s"] < 4.0, r
    assert any("dds.shm.61001" in w and "normal scheduler" in w for w in r["warnings"]), r
    # the spinning thread is back on the normal scheduler at the middleware's nice; the idle one keeps FIFO
    assert by_name(r["after"], "dds.shm.61001") == [[os.SCHED_OTHER, 0, realtime.MIDDLEWARE_NICE]], r["after"]
    assert by_name(r["after"], "dds.udp.61002") == [[os.SCHED_FIFO, 20, realtime.MIDDLEWARE_NICE]], r["after"]
    assert by_name(r["after"], "dds.asyn.0.0") == [[os.SCHED_OTHER, 0, realtime.MIDDLEWARE_NICE]], r["after"]


def test_off_the_control_path_only_the_receive_threads_run_fifo(fifo):
    """The recorder's set-up: its receive threads (they take the lock a publisher takes to hand them a
    message) at SCHED_FIFO under the guard; its own thread and the other DDS threads as they were."""
    r = run_child(RECEIVE_ONLY_NODE, DOMAIN + 36)
    threads, done = r["threads"], r["done"]
    receive = [v for k, v in threads.items() if realtime.is_receive_thread(k.split("#")[0])]
    assert receive, threads
    assert not done["sched_fifo"] and done["middleware_nice"] is None and not done["mlockall"], r
    main = by_name(threads, "python")
    assert main and all(v[0] == os.SCHED_OTHER and v[2] == 0 for v in main), threads
    others = [v for k, v in threads.items() if k.startswith("dds.") and not realtime.is_receive_thread(k.split("#")[0])]
    assert others and all(v[0] == os.SCHED_OTHER and v[2] == 0 for v in others), threads
    if not fifo:
        assert not done["receive_threads_fifo"] and r["warnings"], r
        assert all(v[0] == os.SCHED_OTHER for v in receive), threads
        return
    assert sorted(done["receive_threads_fifo"]) == sorted(
        k.split("#")[0] for k in threads if realtime.is_receive_thread(k.split("#")[0])), r
    assert all(v[:2] == [os.SCHED_FIFO, 20] for v in receive), threads
    assert by_name(threads, realtime.GUARD_THREAD_NAME) == [[os.SCHED_FIFO, 21, 0]], threads


LOCKED_THREAD = """
import json, threading, time
from flywheel_hybrid.bus.realtime import apply_realtime
def resident_kib():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))
warnings = []
done = apply_realtime(0, True, warnings.append)
before = resident_kib()
t = threading.Thread(target=time.sleep, args=(0.2,))
t.start()
after = resident_kib()
t.join()
print(json.dumps({"done": done, "warnings": warnings, "before_kib": before, "after_kib": after,
                  "stack_kib": threading.stack_size() // 1024 or 8192}))
"""


def test_locked_memory_is_locked_as_it_is_touched_not_when_mapped():
    """``realtime_lock_memory``: mlockall with MCL_ONFAULT, so a thread started in a real-time
    process does not have its whole stack populated and locked at once (with MCL_FUTURE alone
    it does, under the memory-map lock every other thread of the process that faults waits for)."""
    r = run_child(LOCKED_THREAD, DOMAIN + 39)
    done = r["done"]
    if not done["mlockall"]:          # the OS refused: said so, and nothing claims otherwise
        assert any("mlockall refused" in w for w in r["warnings"]), r
        assert not done["mlockall_onfault"], r
        return
    assert done["mlockall_onfault"] and done["gc_frozen"], r
    # the new thread's stack is not populated when it starts (with MCL_FUTURE alone the process's
    # resident memory grows by the whole 8 MiB stack here)
    assert r["after_kib"] - r["before_kib"] < r["stack_kib"] // 2, r

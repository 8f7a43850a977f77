"""``Graph.stop`` asks a process still starting to stop once it can take the request, exactly once.

Real child processes held by a real ``Graph`` (started with no nodes): a node started in a
shell's background inherits SIGINT ignored until it sets its own handlers (``run_node``); a
soak run saw the launcher's one SIGINT reach the driver 0.85 s before then, and the driver ran
on until it was killed.
"""
import subprocess
import sys
import textwrap
import time

from flywheel_hybrid.ros.graph import Graph, stop_handlers_installed

# A process deaf to SIGINT (inherited ignored) for its first 1.5 s, then with handlers of its own;
# it exits 0 after exactly one stop request, 4 after more than one (it listens 1.5 s longer).
LATE_HANDLERS = textwrap.dedent("""
    import signal, sys, time
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    time.sleep(1.5)
    asked = []
    signal.signal(signal.SIGINT, lambda *a: asked.append(a[0]))
    signal.signal(signal.SIGTERM, lambda *a: asked.append(a[0]))
    t0 = time.monotonic()
    while not asked and time.monotonic() - t0 < 30:
        time.sleep(0.01)
    time.sleep(1.5)
    sys.exit(0 if asked == [signal.SIGINT] else 4)
""")


def _graph(tmp_path, scripts: dict) -> Graph:
    g = Graph(0, [], {}, str(tmp_path), nodes=())
    for name, script in scripts.items():
        g.logs[name] = open(tmp_path / f"{name}.log", "a", encoding="utf-8")
        g.procs[name] = subprocess.Popen([sys.executable, "-c", script], stdout=g.logs[name],
                                         stderr=subprocess.STDOUT)
    return g


def _end(g: Graph) -> None:
    for p in g.procs.values():
        if p.poll() is None:
            p.kill()
        p.wait(5)


def test_a_process_still_starting_is_asked_to_stop_once_its_handlers_are_set(tmp_path):
    g = _graph(tmp_path, {"late": LATE_HANDLERS, "recorder": LATE_HANDLERS})
    try:
        time.sleep(0.3)
        assert stop_handlers_installed(g.procs["late"].pid) is False       # still deaf: a SIGINT now is lost
        t0 = time.monotonic()
        codes = g.stop(grace_s=20.0)
        took = time.monotonic() - t0
    finally:
        _end(g)
    assert codes == {"late": 0, "recorder": 0}, (codes, g.stop_report())
    assert g.killed == {} and g.failed_at_stop == {}
    assert 0.9 < g.stop_deferred["late"] < 20.0          # it waited for the handlers (set 1.5 s after start)
    assert "recorder" not in g.stop_deferred             # set by the time the recorder's turn came: asked at once
    assert took < 20.0                       # neither waited out its grace (ended on the one request)


def test_stop_handlers_are_read_from_proc(tmp_path):
    """Python's own SIGINT handler (KeyboardInterrupt) is not the node's: SIGTERM tells them apart."""
    plain = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    both = subprocess.Popen([sys.executable, "-c", "import signal, time\n"
                             "for s in (signal.SIGINT, signal.SIGTERM): signal.signal(s, lambda *a: None)\n"
                             "print('set', flush=True); time.sleep(30)"], stdout=subprocess.PIPE, text=True)
    try:
        assert both.stdout.readline() == "set\n"
        deadline = time.monotonic() + 10
        while "SigCgt" not in open(f"/proc/{plain.pid}/status").read() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)                      # the plain interpreter is up (its own SIGINT handler set)
        assert stop_handlers_installed(plain.pid) is False
        assert stop_handlers_installed(both.pid) is True
    finally:
        for p in (plain, both):
            p.kill()
            p.wait(5)
    assert stop_handlers_installed(plain.pid) is None      # reaped: /proc cannot tell

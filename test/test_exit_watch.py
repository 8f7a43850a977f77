"""``graph.ExitWatch``: the supervisor is woken by a process's exit, without polling it.

Real child processes; a ``Graph`` stand-in holds them as the launcher's graph does (``procs``).
"""
import subprocess
import sys
import threading

from flywheel_hybrid.ros.graph import ExitWatch


class Procs:
    def __init__(self):
        self.procs = {}


def _sleeper(seconds):
    return subprocess.Popen([sys.executable, "-c", f"import time; time.sleep({seconds})"])


def test_an_exit_wakes_the_watcher_also_of_a_process_started_later():
    graph, woken = Procs(), threading.Event()
    graph.procs["long"] = _sleeper(60)
    watch = ExitWatch(graph, woken.set)
    try:
        assert watch.active                       # Linux with pidfds: the supervisor does not poll
        assert not woken.wait(0.3)                # nothing exited: no wake-up
        graph.procs["short"] = _sleeper(0.5)      # a respawn: started after the watch
        assert woken.wait(10.0)
        assert graph.procs["short"].wait(5) == 0 and graph.procs["long"].poll() is None
        woken.clear()
        graph.procs["long"].kill()
        assert woken.wait(10.0)
    finally:
        watch.close()
        for p in graph.procs.values():
            if p.poll() is None:
                p.kill()
            p.wait(5)

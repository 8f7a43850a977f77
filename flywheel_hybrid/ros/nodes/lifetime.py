"""A node's process lifetime: create it, spin it, tear it down (SIGINT/SIGTERM end it cleanly,
a hung DDS teardown is cut by a watchdog)."""
from __future__ import annotations

import faulthandler
import signal
import sys

import rclpy
from rclpy.signals import SignalHandlerOptions

from flywheel_hybrid.bus.supervised import ExitTimer, end_with_launcher
from flywheel_hybrid.params import ParameterError
from flywheel_hybrid.ros.dds_profile import use_shipped_profile
from flywheel_hybrid.ros.spinner import Spinner


class Stop(Exception):
    """Raised inside a node to end it cleanly."""


def run_node(factory, args=None, loop=None) -> int:
    """Create, spin and tear down a node; SIGINT/SIGTERM end it cleanly.

    Parameters
    ----------
    factory : callable
        Builds the node (after ``rclpy.init``).
    loop : callable, optional
        ``loop(node, spinner)`` replaces the default event loop (the plant's clocked loop);
        its return value is the process exit code.
    """
    node = None
    asked_early = False

    def _stop(signum, frame):
        nonlocal asked_early
        if node is None:
            asked_early = True          # asked while the node is being built: it stops once it is
        else:
            node.stop_requested = True
    signal.signal(signal.SIGINT, _stop)     # first: the launcher asks only once both are set
    signal.signal(signal.SIGTERM, _stop)    # (graph.stop_handlers_installed)
    use_shipped_profile()                           # the Fast DDS profile (config/fastdds.xml) unless one is named
    rclpy.init(args=args if args is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    faulthandler.enable(all_threads=True)           # a crash in C code leaves the Python stacks (ros2 run too)
    faulthandler.register(signal.SIGUSR1, all_threads=True)     # stacks to the log on request (Graph.stop)
    code = 0
    try:
        node = factory()
        node.stop_requested = node.stop_requested or asked_early
        end_with_launcher()                  # SIGTERM (a clean stop) if the launcher goes
        spinner = Spinner(node)
        node.spinner = spinner
        node.apply_realtime()
        node.status("starting")
        if loop is not None:
            code = loop(node, spinner) or 0
        else:
            while not node.stop_requested:
                spinner.once(0.1)
                node.health_tick()
    except ParameterError as e:
        print(f"[{getattr(factory, '__name__', 'node')}] parameter error: {e}", file=sys.stderr)
        code = 2
    except Stop:
        code = 0
    finally:
        if node is not None:
            try:
                node.on_shutdown()
                spinner = getattr(node, "spinner", None)
                health = spinner.health() if spinner is not None else {}
                if health:          # to the log file directly: no rosout traffic during teardown
                    print(f"[{node.get_name()}] spin health: {health}", file=sys.stderr, flush=True)
                node.status("stopped", flush=True, exit_code=code)
            except BaseException:
                code = 1            # a teardown that raised fails the node, also if the timer below ends it
                raise
            finally:
                if getattr(node, "spinner", None) is not None:
                    node.spinner.close()
                # Everything is delivered by now (health acked, recorder file closed).  Destroying
                # the DDS participant has been seen to hang, rarely, after another node of the
                # graph was SIGKILLed (rclpy Node.destroy_node, a C call that keeps the GIL, so no
                # Python timer can run): bound it without the interpreter - faulthandler's thread
                # writes the stacks to the log, then a C-library timer ends the process with the
                # node's own exit code (``Graph.teardown_cut`` finds the stacks' header).
                faulthandler.dump_traceback_later(TEARDOWN_LIMIT_S, exit=False)
                backstop = ExitTimer(TEARDOWN_LIMIT_S + TEARDOWN_STACKS_S, code)
                if not backstop.armed:          # no POSIX timers: faulthandler's own exit (code 1)
                    faulthandler.dump_traceback_later(TEARDOWN_LIMIT_S, exit=True)
                node.destroy_node()
        rclpy.try_shutdown()
        faulthandler.cancel_dump_traceback_later()
        if node is not None:
            backstop.cancel()
    return code


TEARDOWN_LIMIT_S = 3.0       # a teardown this long has hung: its stacks go to the log ...
TEARDOWN_STACKS_S = 0.5      # ... and this much later the process ends with its own exit code
TEARDOWN_CUT_MARK = "Timeout ("   # how faulthandler's stacks begin (``Graph.teardown_cut``)

"""One node under test as its own process, and a probe node beside it (tests of single nodes)."""
import contextlib
import subprocess

import rclpy
from rclpy.node import Node

from flywheel_hybrid.params import default_config_files
from flywheel_hybrid.ros.graph import graph_env, node_command
from flywheel_hybrid.ros.shm import shm_clean


@contextlib.contextmanager
def node_under_test(name: str, params: dict, domain: int, log_path, probe: str):
    """Start node ``name`` (the shipped parameter files, then ``params``) on ROS domain ``domain``,
    its output to ``log_path``, and a probe node of its own context on the same domain.

    Yields ``(process, probe node)``; on exit the process is killed (by its PID) if it still
    runs, the probe destroyed, its context shut down and this run's DDS shared-memory files removed.
    """
    log = open(log_path, "w")
    proc = subprocess.Popen(node_command(name, default_config_files(), params), env=graph_env(domain),
                            stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = Node(probe, context=ctx)
    try:
        yield proc, node
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        log.close()
        shm_clean()

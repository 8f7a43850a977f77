"""The graph's Fast DDS profile (``config/fastdds.xml``, ``flywheel_hybrid.ros.dds_profile``).

A node of a CI-style run died at start-up of a general protection fault in Fast DDS's type
lookup thread ``dds.tls.replies``.  The shipped profile disables type propagation, so a process of
the graph has no such thread; a profiles file the user names is used instead of it, as it is.
Each check runs a real rclpy node in a child process with the environment the launcher gives it.
"""
import json
import os
import subprocess
import sys

from flywheel_hybrid.ros.dds_profile import PROFILE_ENV, shipped_profile, use_shipped_profile
from flywheel_hybrid.ros.graph import graph_env
from graphkit import DOMAIN

NODE = """
import json, os, time
import rclpy
from std_msgs.msg import Float64MultiArray
rclpy.init()
node = rclpy.create_node("profile_probe")
pub = node.create_publisher(Float64MultiArray, "probe", 10)
sub = node.create_subscription(Float64MultiArray, "probe", lambda m: None, 10)
time.sleep(0.5)
names = sorted(open(f"/proc/self/task/{t}/comm").read().strip() for t in os.listdir("/proc/self/task"))
print(json.dumps(names))
node.destroy_node()
rclpy.shutdown()
"""

PLAIN_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com"><profiles>
  <participant profile_name="users_own" is_default_profile="true"><rtps/></participant>
</profiles></dds>
"""


def _threads(env) -> list[str]:
    out = subprocess.run([sys.executable, "-c", NODE], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def _without_profile_vars(domain):
    env = graph_env(domain)
    for name in PROFILE_ENV:
        env.pop(name, None)
    return env


def test_the_shipped_profile_is_named_unless_the_user_named_one():
    env = {}
    assert use_shipped_profile(env) == shipped_profile() == env[PROFILE_ENV[0]]
    assert os.path.isfile(shipped_profile())
    for name in PROFILE_ENV:
        own = {name: "/etc/users_own.xml"}
        assert use_shipped_profile(own) == "/etc/users_own.xml" and own == {name: "/etc/users_own.xml"}


def test_a_process_of_the_graph_runs_without_the_type_lookup_threads(tmp_path):
    env = _without_profile_vars(DOMAIN + 33)
    use_shipped_profile(env)
    names = _threads(env)
    assert any(n.startswith("dds.udp.") for n in names), names            # a Fast DDS participant ran
    assert not [n for n in names if n.startswith("dds.tls.")], names
    # the same node with the user's own profile: theirs is used, and Fast DDS's default has the service
    own = tmp_path / "own.xml"
    own.write_text(PLAIN_PROFILE)
    env = _without_profile_vars(DOMAIN + 34)
    env[PROFILE_ENV[0]] = str(own)
    assert use_shipped_profile(env) == str(own)
    names = _threads(env)
    assert "dds.tls.replies" in names, names

"""The Fast DDS participant profile of every process of the graph (``config/fastdds.xml``).

Fast DDS reads its default XML profile from the file an environment variable names when the
first participant is created.  :func:`use_shipped_profile` names the shipped file, before
``rclpy.init``, unless the user named one (then theirs is used as it is, e.g. for DDS Security
or a transport of their own; to keep the shipped settings, copy them into it).  The shipped
profile disables Fast DDS's XTypes type propagation, which ROS 2 does not use (see the file).
Other middlewares ignore the variable.
"""
from __future__ import annotations

import os

from flywheel_hybrid.params import config_dir

PROFILE_FILE = "fastdds.xml"
#: the variables Fast DDS takes its profiles file from (the second is the deprecated name)
PROFILE_ENV = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE")


def shipped_profile() -> str:
    """Path of the shipped profile."""
    return os.path.join(config_dir(), PROFILE_FILE)


def use_shipped_profile(env=None) -> str:
    """Name the shipped profile in ``env`` (default: this process's environment, before
    ``rclpy.init``) unless a profiles file is named already; returns the file in use."""
    env = os.environ if env is None else env
    for name in PROFILE_ENV:
        if env.get(name):
            return env[name]
    env[PROFILE_ENV[0]] = shipped_profile()
    return env[PROFILE_ENV[0]]

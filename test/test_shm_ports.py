"""The launcher's removal of lock-less Fast DDS port segments (``shm.shm_drop_unlocked_ports``).

A port segment that has no lock file and that no process maps is left by Fast DDS after a
SIGKILL test, and ``fastdds shm clean`` never finds it; a later run in that domain adopted one and
failed its leak check.  The files here are made by the test in domain 232, whose port numbers lie
above 65535: no real participant can own them.
"""
import mmap
import os

import pytest

from flywheel_hybrid.ros.shm import DDS_DOMAIN_GAIN, DDS_PORT_BASE, shm_drop_unlocked_ports, shm_unlocked_ports

DOMAIN = 232
BASE = DDS_PORT_BASE + DDS_DOMAIN_GAIN * DOMAIN


def _port(offset: int) -> str:
    return f"/dev/shm/fastdds_port{BASE + offset}"


@pytest.fixture
def files():
    made = []

    def make(path):
        with open(path, "wb") as f:
            f.write(b"\0" * 4096)
        made.append(path)
        return path

    yield make
    for path in made:
        if os.path.exists(path):
            os.remove(path)


def test_only_an_unlocked_unmapped_port_of_the_domain_goes(files):
    stale = files(_port(11))
    stale_mutex = files(f"/dev/shm/sem.fastdds_port{BASE + 11}_mutex")
    locked = files(_port(13))
    files(_port(13) + "_el")                        # a listener's lock file: in use (the tool's business)
    mapped = files(_port(15))                       # mapped by a live process (this one)
    other = files(f"/dev/shm/fastdds_port{BASE - DDS_DOMAIN_GAIN + 11}")     # the domain below: not ours
    with open(mapped, "r+b") as f, mmap.mmap(f.fileno(), 4096):
        assert shm_unlocked_ports(DOMAIN) == sorted([stale, stale_mutex])
        assert sorted(shm_drop_unlocked_ports(DOMAIN)) == sorted([stale, stale_mutex])
    assert not os.path.exists(stale) and not os.path.exists(stale_mutex)
    assert all(os.path.exists(p) for p in (locked, mapped, other))
    assert shm_drop_unlocked_ports(DOMAIN) == [mapped]          # unmapped now: it goes too

"""Loopback TCP ports of the suite's own (ROS-free): ten per block, the blocks numbered as the
graph tests' domains are (``FLYWHEEL_TEST_DOMAIN_BASE`` moves them all), so two test runs with
different bases never share a port."""
import os

DOMAIN_BASE = int(os.environ.get("FLYWHEEL_TEST_DOMAIN_BASE", "60"))


def loopback_port(block: int, k: int = 0) -> int:
    """Port ``k`` (0-9) of block ``block`` (a test file's own, as its domain offset)."""
    assert 0 <= k < 10, k
    return 47000 + 10 * (DOMAIN_BASE + block) + k

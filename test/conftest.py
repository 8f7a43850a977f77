"""Suite-wide markers.

``launch``: the tests that start real processes (the node graph over DDS, the bus-side
vehicle, the recorder and live-view processes, the installed entry points).  ``make test``
runs the rest with pytest (``-m "not launch"``) and then these through colcon
(``make colcon-test``, ``-m launch``), as a ROS workspace's ``colcon test`` runs a package's
launch tests: every test runs once.  ``pytest test`` runs them all in one process.
"""
import os

from flywheel_hybrid.ros.dds_profile import use_shipped_profile

use_shipped_profile()      # the tests' own participants use the graph's Fast DDS profile too (config/fastdds.xml)

LAUNCH_MODULES = {"test_graph.py", "test_bus_bridge.py", "test_bus_ecu.py", "test_live_view.py",
                  "test_recorder_process.py", "test_ros_install.py",
                  "test_launcher_death.py"}


def pytest_collection_modifyitems(config, items):
    import pytest
    for item in items:
        if os.path.basename(str(item.fspath)) in LAUNCH_MODULES:
            item.add_marker(pytest.mark.launch)

"""ament_python package setup: every node is ``<prefix>/lib/flywheel_hybrid/<node>``, where `ros2 run` looks.

Three installs, one ``data_files`` list (the ament index entry, ``share/flywheel_hybrid`` and the node
executables): colcon (``setup.py install``/``develop``) and ``pip install .`` install it into the prefix;
``pip install -e .`` (PEP 660) leaves data files out, so ``make venv`` installs them with
``setup.py install_data`` after it (docs/ROS2_LAUNCH.md, "How the nodes are installed").  A node's executable
is ``resource/ros2_run_node``, which hands over to its console script ``flywheel-hybrid-<node>`` (in
``<prefix>/bin`` from pip, next to it from colcon); no generic name such as ``driver`` lands in ``bin``.
"""
import glob
import os

from setuptools import find_packages, setup

PACKAGE = "flywheel_hybrid"
NODES = ("driver", "pedal_translation", "steering_management", "component_controllers",
         "plant_simulator", "recorder", "live_view", "vehicle_bus_bridge")


# The compiled core (docs/PERFORMANCE.md, "The compiled core"): the modules of the ROS-free model in
# flywheel_hybrid/model/compiled.py, compiled by mypyc from the very same .py files, when
# FLYWHEEL_HYBRID_COMPILE=1 (`make compiled`).  Without it (the default) nothing is compiled.


def compiled_core() -> list:
    """The compiled core's extension modules, or none unless FLYWHEEL_HYBRID_COMPILE=1."""
    if os.environ.get("FLYWHEEL_HYBRID_COMPILE", "0") != "1":
        return []
    from mypyc.build import mypycify

    from flywheel_hybrid.model import compiled          # the list of modules: one place
    return mypycify([f"{PACKAGE}/model/{m}.py" for m in compiled.MODULES], opt_level="3",
                    group_name=compiled.GROUP)


def console_script(node: str) -> str:
    """The console script a node's ``lib/flywheel_hybrid/<node>`` wrapper runs (resource/ros2_run_node)."""
    return "flywheel-hybrid-" + node.replace("_", "-")


EXT_MODULES = compiled_core()

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={PACKAGE: ["data/cycles/*.csv", "data/cycles/*.md"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob.glob("config/*.yaml") + glob.glob("config/*.dbc") + glob.glob("config/*.xml"))),
        (f"share/{PACKAGE}/launch", sorted(glob.glob("launch/*.launch.py"))),
        (f"share/{PACKAGE}/msg_defs", sorted(glob.glob("msg_defs/*"))),
        (f"lib/{PACKAGE}", [f"resource/nodes/{n}" for n in NODES]),
    ],
    ext_modules=EXT_MODULES,
    install_requires=["setuptools"],
    zip_safe=not EXT_MODULES,
    maintainer="flywheel_hybrid maintainers",
    maintainer_email="maintainers@flywheel-hybrid.org",
    description="Flywheel hybrid CVT driveline as distributed ROS 2 controller nodes",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [f"{console_script(n)} = {PACKAGE}.ros.nodes.{n}:main" for n in NODES]
        + ["flywheel-hybrid = flywheel_hybrid.cli:main",
           "flywheel-hybrid-ecu = flywheel_hybrid.bus.ecu_sim:main"],
    },
)

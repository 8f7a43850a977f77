"""`ros2 run flywheel_hybrid <node>` resolves from the install (README's `make venv`, or colcon), no ros2 CLI.

The look-up is the one ros2run does (ros2pkg ``get_executable_paths`` + ros2run ``get_executable_path``):
the package's prefix from the ament index (``AMENT_PREFIX_PATH``), then the one executable file named
``<node>`` under ``<prefix>/lib/flywheel_hybrid``.  The static half (setup.py, resource/, the launch file's
arguments and its end-of-cycle shutdown) needs no install.
"""
import ast
import os
import subprocess
import sys

from ament_index_python.packages import get_package_prefix, get_package_share_directory

from graphkit import DOMAIN
from flywheel_hybrid.ros import contract
from flywheel_hybrid.ros.graph import graph_env

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = "flywheel_hybrid"
LAUNCH_FILE = os.path.join(ROOT, "launch", "flywheel_hybrid.launch.py")


def executable_path(package: str, name: str) -> str:
    """The file `ros2 run <package> <name>` runs: the only executable ``<name>`` under ``<prefix>/lib/<package>``."""
    base = os.path.join(get_package_prefix(package), "lib", package)
    found = [os.path.join(d, f) for d, dirs, files in os.walk(base) for f in files
             if f == name and os.access(os.path.join(d, f), os.X_OK)]
    assert len(found) == 1, (name, base, found)
    return found[0]


def _setup_module():
    with open(os.path.join(ROOT, "setup.py"), encoding="utf-8") as f:
        return ast.parse(f.read())


def _setup_nodes():
    for node in ast.walk(_setup_module()):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", None) == "NODES":
            return ast.literal_eval(node.value)
    raise AssertionError("setup.py has no NODES")


def test_every_node_resolves_where_ros2_run_looks():
    prefix = get_package_prefix(PACKAGE)
    for name in contract.GRAPH_NODES:
        path = executable_path(PACKAGE, name)
        assert os.path.dirname(path) == os.path.join(prefix, "lib", PACKAGE)
        assert not os.path.exists(os.path.join(prefix, "bin", name)), f"generic name {name} in {prefix}/bin"
    share = get_package_share_directory(PACKAGE)
    for f in ("package.xml", "launch/flywheel_hybrid.launch.py", "config/driveline.yaml", "config/fastdds.xml"):
        assert os.path.isfile(os.path.join(share, f)), f
    marker = os.path.join(prefix, "share", "ament_index", "resource_index", "packages", PACKAGE)
    assert os.path.isfile(marker)


def test_resolved_node_refuses_a_bad_parameter_and_names_it():
    """The installed executable is the real node: a parameter out of range ends it with code 2."""
    path = executable_path(PACKAGE, "driver")
    r = subprocess.run([path, "--ros-args", "-p", "vehicle_mass_kg:=-5.0"], env=graph_env(DOMAIN + 15),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "parameter error" in r.stderr and "vehicle_mass_kg" in r.stderr, r.stderr


def test_setup_installs_every_graph_node_through_the_wrapper():
    nodes = _setup_nodes()
    assert set(nodes) == set(contract.EXECUTABLES)
    wrapper = os.path.join(ROOT, "resource", "ros2_run_node")
    assert os.access(wrapper, os.X_OK)
    for name in nodes:
        link = os.path.join(ROOT, "resource", "nodes", name)
        assert os.path.realpath(link) == os.path.realpath(wrapper), link


def test_install_data_makes_a_prefix_ros2_run_accepts(tmp_path):
    """What `make venv` runs after `pip install -e .` (which installs no data files), into an empty prefix."""
    r = subprocess.run([sys.executable, "-W", "ignore:setup.py install is deprecated", "setup.py", "-q",
                        "install_data", "--install-dir", str(tmp_path)], cwd=ROOT, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (tmp_path / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    assert (tmp_path / "share" / PACKAGE / "package.xml").is_file()
    for name in contract.EXECUTABLES:
        exe = tmp_path / "lib" / PACKAGE / name
        assert exe.is_file() and not exe.is_symlink() and os.access(exe, os.X_OK), exe
    assert sorted(os.listdir(tmp_path / "lib" / PACKAGE)) == sorted(contract.EXECUTABLES)


def _launch_calls():
    with open(LAUNCH_FILE, encoding="utf-8") as f:
        tree = ast.parse(f.read())
    calls = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            calls.setdefault(node.func.id, []).append(node)
    return tree, calls


def _keyword(call, name):
    return next((k.value for k in call.keywords if k.arg == name), None)


def test_launch_file_declares_every_argument_it_reads():
    _, calls = _launch_calls()
    declared = {c.args[0].value for c in calls["DeclareLaunchArgument"]}
    read = {c.args[0].value for c in calls["LaunchConfiguration"]}
    assert read <= declared, read - declared
    assert {"driveline", "cycle", "lockstep", "plant", "namespace", "record_dir", "results_file"} <= declared
    for c in calls["DeclareLaunchArgument"]:
        assert _keyword(c, "default_value") is not None and _keyword(c, "description") is not None


def test_launch_ends_when_the_plant_exits():
    """OnProcessExit on the plant's Node action (simulator or bus bridge) emits Shutdown: `ros2 launch`
    ends with the cycle."""
    tree, calls = _launch_calls()
    plant_map = next(ast.literal_eval(n.value) for n in ast.walk(tree) if isinstance(n, ast.Assign)
                     and getattr(n.targets[0], "id", None) == "PLANT_NODE")
    assert plant_map == {"sim": "plant_simulator", "bus": "vehicle_bus_bridge"}
    plants = [name.id for node in ast.walk(tree) if isinstance(node, ast.Assign)
              for name in node.targets if isinstance(node.value, ast.Call)
              and getattr(node.value.func, "id", None) == "Node"
              and getattr(_keyword(node.value, "executable"), "id", None) == "plant_name"]
    assert len(plants) == 1, plants
    handlers = [c for c in calls["OnProcessExit"] if getattr(_keyword(c, "target_action"), "id", None) == plants[0]]
    assert len(handlers) == 1
    on_exit = _keyword(handlers[0], "on_exit")
    emitted = [getattr(_keyword(e, "event"), "func", None) for e in ast.walk(on_exit)
               if isinstance(e, ast.Call) and getattr(e.func, "id", None) == "EmitEvent"]
    assert [getattr(f, "id", None) for f in emitted] == ["Shutdown"]
    registered = [c for c in calls["RegisterEventHandler"] if handlers[0] in ast.walk(c)]
    assert len(registered) == 1

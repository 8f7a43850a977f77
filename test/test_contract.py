"""The topic contract: code, msg_defs/, launch file and package layout stay in step (no ROS)."""
import ast
import math
import os

import pytest

from flywheel_hybrid.ros import contract
from flywheel_hybrid.ros.msg_defs_text import render_all
from flywheel_hybrid.model.signals import ALL_SIGNALS, Measurement

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_msg_defs_match_the_code():
    files = render_all()
    for name, text in files.items():
        path = os.path.join(ROOT, "msg_defs", name)
        assert os.path.isfile(path), f"msg_defs/{name} missing: run scripts/gen_docs.py"
        with open(path, encoding="utf-8") as f:
            assert f.read() == text, f"msg_defs/{name} drifted from the code: run scripts/gen_docs.py"
    assert set(os.listdir(os.path.join(ROOT, "msg_defs"))) == set(files)


def test_topics_are_relative_and_unique():
    names = [t.name for t in contract.ALL_TOPICS]
    assert len(names) == len(set(names))
    for t in contract.ALL_TOPICS:
        assert t.name in ("/clock", "/diagnostics") or not t.name.startswith("/")      # global by ROS convention
    assert {t.signal for t in contract.CONTROL_TOPICS} == set(ALL_SIGNALS)


def test_encode_decode_roundtrip_and_refusals():
    m = Measurement(*([1.0] * len(Measurement.FIELDS)))
    data = contract.encode(7, m)
    tick, back = contract.decode(contract.MEASUREMENT, data)
    assert tick == 7 and back == m
    for bad in (data[:-1], [math.nan] + data[1:], [-1.0] + data[1:], [1.5] + data[1:],
                data[:3] + [math.inf] + data[4:], data[:3] + [-5.0] + data[4:]):
        with pytest.raises(contract.ContractError):
            contract.decode(contract.MEASUREMENT, bad)


def test_launch_file_names_existing_executables_and_params():
    path = os.path.join(ROOT, "launch", "flywheel_hybrid.launch.py")
    tree = ast.parse(open(path, encoding="utf-8").read())
    consts = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Tuple):
            consts[node.targets[0].id] = [e.value for e in node.value.elts]
    setup = open(os.path.join(ROOT, "setup.py"), encoding="utf-8").read()
    nodes = ast.literal_eval(setup.split("NODES = ", 1)[1].split(")", 1)[0] + ")")
    executables = set(consts["CONTROLLER_NODES"]) | {"plant_simulator"}
    assert {"plant_simulator", "vehicle_bus_bridge"} <= set(nodes)
    assert executables <= set(nodes)
    for name in nodes:
        assert os.path.isfile(os.path.join(ROOT, "flywheel_hybrid", "ros", "nodes", f"{name}.py"))
    for f in consts["PARAM_FILES"]:
        assert os.path.isfile(os.path.join(ROOT, "config", f)), f
    from flywheel_hybrid.ros.launcher import NODES as LAUNCHED
    assert set(LAUNCHED) == executables


def test_package_xml_is_ament_python():
    text = open(os.path.join(ROOT, "package.xml"), encoding="utf-8").read()
    assert "<build_type>ament_python</build_type>" in text
    assert "<name>flywheel_hybrid</name>" in text
    assert os.path.isfile(os.path.join(ROOT, "resource", "flywheel_hybrid"))


def test_parameter_doc_matches_schema_and_config():
    from flywheel_hybrid.params import schema_markdown
    path = os.path.join(ROOT, "docs", "PARAMETERS.md")
    with open(path, encoding="utf-8") as f:
        assert f.read() == schema_markdown(), "docs/PARAMETERS.md drifted: run scripts/gen_docs.py"


def test_shipped_parameter_file_is_generated_from_the_schema():
    from flywheel_hybrid.params import config_yaml
    with open(os.path.join(ROOT, "config", "driveline.yaml"), encoding="utf-8") as f:
        assert f.read() == config_yaml(), "config/driveline.yaml drifted from flywheel_hybrid/params/: " \
                                          "run scripts/gen_docs.py"


def test_the_model_s_typed_parameter_view_is_generated_from_the_schema():
    from flywheel_hybrid.params import param_types_py
    with open(os.path.join(ROOT, "flywheel_hybrid", "model", "param_types.py"), encoding="utf-8") as f:
        assert f.read() == param_types_py(), "flywheel_hybrid/model/param_types.py drifted: run scripts/gen_docs.py"

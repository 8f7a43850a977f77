"""The ROS-free core on PyPy: the batch runner steps the same code there, to the bit the same.

The nodes need CPython (rclpy); the batch studies can run on PyPy (``make pypy-venv``, the
interpreter given by ``FLYWHEEL_HYBRID_PYPY``, else ``.venv-pypy/bin/python``).  This test runs
both drivelines on two cycles under PyPy in a subprocess and compares every figure and every
energy book with the CPython run of this process, exactly.
"""
import json
import os
import subprocess

from flywheel_hybrid.model.sim import run
from flywheel_hybrid.params import load_params

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PYPY = os.environ.get("FLYWHEEL_HYBRID_PYPY") or os.path.join(ROOT, ".venv-pypy", "bin", "python")
CASES = [("hybrid", "ece15"), ("direct", "ece15"), ("hybrid", "udds"), ("direct", "udds")]
KEYS = ("fuel_g", "fuel_l_per_100km", "engine_starts", "trace_miss_s", "energy_residual_fraction",
        "distance_driven_m", "energy_kj")

SCRIPT = """
import json, sys
from flywheel_hybrid.model.sim import run
from flywheel_hybrid.params import load_params
cases = json.loads(sys.argv[1])
out = {"implementation": sys.implementation.name, "runs": []}
for dl, cy in cases:
    r = run(load_params(overrides={"driveline": dl}), cy, history=False)
    out["runs"].append({k: r[k] for k in %r})
print(json.dumps(out))
""" % (KEYS,)


def _hexed(d):
    """Floats as their exact hex form (JSON keeps them exactly too, this makes diffs readable)."""
    if isinstance(d, dict):
        return {k: _hexed(v) for k, v in d.items()}
    return d.hex() if isinstance(d, float) else d


def test_batch_core_on_pypy_equals_cpython_to_the_bit():
    assert os.access(PYPY, os.X_OK), f"no PyPy interpreter at {PYPY}: run `make pypy-venv`"
    env = dict(os.environ, PYTHONPATH=ROOT)
    r = subprocess.run([PYPY, "-c", SCRIPT, json.dumps(CASES)], env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout.strip().splitlines()[-1])
    assert doc["implementation"] == "pypy"
    for (dl, cy), got in zip(CASES, doc["runs"]):
        ref = run(load_params(overrides={"driveline": dl}), cy, history=False)
        want = {k: ref[k] for k in KEYS}
        assert _hexed(got) == _hexed(want), (dl, cy)

"""The compiled core (mypyc, flywheel_hybrid/model/compiled.py) gives the interpreted core's results to the bit.

Two copies of the package are made from this tree's sources: one plain, one with the compiled core
built in it (``make test`` installs the compiler first).  Each runs the same cycles in its own
process; every result and every history sample must be the same float, and each process must
really have run the core it claims to.
"""
from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys

import pytest

from flywheel_hybrid.model import compiled

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# The runs each copy makes: both drivelines, both hybrid strategies, a city and a motorway cycle.
RUNS = """
import json, pickle, sys
from flywheel_hybrid.model import compiled
from flywheel_hybrid.model.sim import run
from flywheel_hybrid.params import load_params
out = {}
for cycle, overrides in [("ece15", {"driveline": "hybrid"}), ("ece15", {"driveline": "direct"}),
                         ("ece15", {"driveline": "hybrid", "hybrid_strategy": "ecms"}),
                         ("us06", {"driveline": "hybrid"}), ("udds", {"driveline": "direct"})]:
    key = cycle + " " + json.dumps(overrides, sort_keys=True)
    out[key] = run(load_params(overrides=overrides), cycle, history=True)
# what Dask ships to its workers must survive pickling in either core
from flywheel_hybrid.model.cycles import load_cycle
from flywheel_hybrid.model.signals import Measurement
cycle = load_cycle("udds")
again = pickle.loads(pickle.dumps(cycle))
m = Measurement(*(float(i) for i in range(14)))
pickles = {"cycle": again == cycle and again.speed(100.5) == cycle.speed(100.5),
           "measurement": pickle.loads(pickle.dumps(m)) == m}
# the records made every tick: which of them the garbage collector tracks
import gc
from flywheel_hybrid.model.plant import StepTorques
from flywheel_hybrid.model.signals import ALL_SIGNALS
tracked = {cls.__name__: gc.is_tracked(cls(*(float(i) for i in range(n))))
           for cls, n in [(c, len(c.FIELDS)) for c in ALL_SIGNALS] + [(StepTorques, 10)]}
with open(sys.argv[1], "wb") as f:
    pickle.dump({"status": compiled.status(), "results": out, "pickles": pickles, "tracked": tracked}, f)
"""


def _run_in(copy_dir: str, out_path: str) -> dict:
    env = dict(os.environ, PYTHONPATH=copy_dir)
    env.pop("FLYWHEEL_HYBRID_COMPILE", None)
    proc = subprocess.run([sys.executable, "-c", RUNS, out_path], cwd=copy_dir, env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:]
    with open(out_path, "rb") as f:
        return pickle.load(f)


def _first_difference(a, b, path="") -> str | None:
    """Where two results differ (floats compared by their exact value), or None."""
    if type(a) is not type(b):
        return f"{path}: {type(a).__name__} vs {type(b).__name__}"
    if isinstance(a, dict):
        if a.keys() != b.keys():
            return f"{path}: keys {sorted(set(a) ^ set(b))}"
        for k in a:
            d = _first_difference(a[k], b[k], f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(a, (list, tuple)):
        if len(a) != len(b):
            return f"{path}: length {len(a)} vs {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            d = _first_difference(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    if isinstance(a, float):                           # repr round-trips exactly: NaN equals NaN, 0.0 is not -0.0
        return None if repr(a) == repr(b) else f"{path}: {a!r} vs {b!r}"
    return None if a == b else f"{path}: {a!r} vs {b!r}"


@pytest.fixture(scope="module")
def both_cores(tmp_path_factory):
    base = tmp_path_factory.mktemp("cores")
    plain = compiled.build_copy(str(base / "interpreted"), REPO, compiled=False)
    built = compiled.build_copy(str(base / "compiled"), REPO, compiled=True)
    return _run_in(plain, str(base / "interpreted.pkl")), _run_in(built, str(base / "compiled.pkl"))


def test_each_copy_runs_the_core_it_claims(both_cores):
    interpreted, built = both_cores
    assert interpreted["status"]["core"] == "interpreted", interpreted["status"]
    assert built["status"]["core"] == "compiled", built["status"]
    assert built["status"]["compiled_modules"] == list(compiled.MODULES)


def test_what_a_sweep_ships_to_its_workers_pickles_in_both_cores(both_cores):
    for core in both_cores:
        assert core["pickles"] == {"cycle": True, "measurement": True}, core["status"]


def test_the_compiled_per_tick_records_are_outside_the_garbage_collector(both_cores):
    # @mypyc_attr(acyclic=True, free_list_len=1): floats only, so no reference cycle can go through
    # them; the compiled core neither tracks them nor allocates them anew each tick
    interpreted, built = both_cores
    assert set(built["tracked"]) == {"Measurement", "Pedals", "WheelDemand", "Setpoints", "ActuatorCommand",
                                     "StepTorques"}
    assert not any(built["tracked"].values()), built["tracked"]
    assert all(interpreted["tracked"].values()), interpreted["tracked"]     # plain Python objects


def test_the_interpreted_core_runs_without_mypys_extensions(both_cores, tmp_path):
    # the compiler's class attributes come from mypy_extensions, a dependency of the compiler only
    copy_dir = compiled.build_copy(str(tmp_path / "plain"), REPO, compiled=False)
    script = ("import json, sys; sys.modules['mypy_extensions'] = None\n"
              "from flywheel_hybrid.model.sim import run\nfrom flywheel_hybrid.params import load_params\n"
              "print(json.dumps(run(load_params(overrides={'driveline': 'hybrid'}), 'ece15', history=False)"
              "['fuel_l_per_100km']))")
    env = dict(os.environ, PYTHONPATH=copy_dir)
    env.pop("FLYWHEEL_HYBRID_COMPILE", None)
    proc = subprocess.run([sys.executable, "-c", script], cwd=copy_dir, env=env, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:]
    ref = both_cores[0]["results"]['ece15 {"driveline": "hybrid"}']["fuel_l_per_100km"]
    assert proc.stdout.strip().splitlines()[-1] == json.dumps(ref)


def test_the_compiled_core_gives_the_interpreted_results_to_the_bit(both_cores):
    interpreted, built = both_cores
    ref, got = interpreted["results"], built["results"]
    assert list(got) == list(ref)
    for key in ref:
        assert len(ref[key]["history"]["t_s"]) > 1000, key
        diff = _first_difference(ref[key], got[key], key)
        assert diff is None, diff
    # the runs are not trivially equal: the strategies and drivelines differ from each other
    fuels = [json.dumps(ref[k]["fuel_l_per_100km"]) for k in ref]
    assert len(set(fuels)) == len(fuels), fuels


def test_a_compiled_core_older_than_its_source_is_refused(tmp_path):
    copy_dir = compiled.build_copy(str(tmp_path / "copy"), REPO, compiled=False)
    model_dir = os.path.join(copy_dir, "flywheel_hybrid", "model")
    ext = os.path.join(model_dir, "plant" + compiled._extension_suffixes()[0])
    with open(ext, "wb"):                                   # a stand-in extension, then a newer source
        pass
    src = os.path.join(model_dir, "plant.py")
    os.utime(ext, (1_000_000_000, 1_000_000_000))
    assert compiled.stale_modules(model_dir) == ["plant"]
    env = dict(os.environ, PYTHONPATH=copy_dir)
    env.pop("FLYWHEEL_HYBRID_COMPILE", None)
    proc = subprocess.run([sys.executable, "-c", "import flywheel_hybrid.model"], cwd=copy_dir, env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=120)
    assert proc.returncode != 0
    assert "the compiled core is older than its source (plant.py changed" in proc.stdout
    os.utime(src, (1_000_000_000 - 10, 1_000_000_000 - 10))   # the source older again: accepted
    assert compiled.stale_modules(model_dir) == []
    # a rebuild rewrites the group's shared library and may leave the module's shim as it was
    shared = os.path.join(model_dir, "core__mypyc" + compiled._extension_suffixes()[0])
    os.utime(src, (1_000_000_100, 1_000_000_100))
    with open(shared, "wb"):
        pass
    os.utime(shared, (1_000_000_000 + 50, 1_000_000_000 + 50))   # built before the change: stale
    assert compiled.stale_modules(model_dir) == ["plant"]
    os.utime(shared, (1_000_000_200, 1_000_000_200))             # rebuilt after it: accepted
    assert compiled.stale_modules(model_dir) == []

"""Lint: flake8 over the package, tests, scripts and launch file (a failing check fails the suite)."""
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_flake8_clean():
    r = subprocess.run([sys.executable, "-m", "flake8", "--max-line-length", "120",
                        "flywheel_hybrid", "test", "scripts", "launch"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_the_model_core_type_checks():
    """mypy over the ROS-free model: mypyc compiles only code that type-checks (``make compiled``)."""
    r = subprocess.run([sys.executable, "-m", "mypy", "--no-incremental", "flywheel_hybrid/model"], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "no issues found" in r.stdout, r.stdout


def test_public_core_functions_have_docstrings():
    """numpydoc-style: the core's public callables say what they take (python-control practice)."""
    import inspect

    import flywheel_hybrid.model.engine as engine
    import flywheel_hybrid.model.plant as plant
    import flywheel_hybrid.model.sim as sim
    import flywheel_hybrid.model.strategy as strategy
    missing = []
    for mod in (engine, plant, sim, strategy):
        for name, obj in vars(mod).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__:
                continue
            if inspect.isfunction(obj) or inspect.isclass(obj):
                if not (obj.__doc__ or "").strip():
                    missing.append(f"{mod.__name__}.{name}")
                if inspect.isclass(obj):
                    for m, f in vars(obj).items():
                        if inspect.isfunction(f) and not m.startswith("_") and not (f.__doc__ or "").strip():
                            missing.append(f"{mod.__name__}.{name}.{m}")
    assert not missing, missing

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
    """numpydoc-style: the core's public callables say what they take (python-control practice).

    Read from the source, not from the imported objects: the compiled core's classes carry no
    docstrings, and the check is about the code either way.
    """
    import ast

    missing = []
    for name in ("engine", "plant", "sim", "strategy"):
        path = os.path.join(ROOT, "flywheel_hybrid", "model", name + ".py")
        with open(path, encoding="utf-8") as f:
            tree = ast.parse(f.read(), path)
        for node in tree.body:
            if not isinstance(node, (ast.FunctionDef, ast.ClassDef)) or node.name.startswith("_"):
                continue
            if not (ast.get_docstring(node) or "").strip():
                missing.append(f"{name}.{node.name}")
            if isinstance(node, ast.ClassDef):
                for m in node.body:
                    if isinstance(m, ast.FunctionDef) and not m.name.startswith("_") \
                            and not (ast.get_docstring(m) or "").strip():
                        missing.append(f"{name}.{node.name}.{m.name}")
    assert len(tree.body) > 5                      # the files were read and parsed
    assert not missing, missing

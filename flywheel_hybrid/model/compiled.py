"""The compiled core: the model's modules compiled by mypyc from the very same .py files (ROS-free).

``make compiled`` (``FLYWHEEL_HYBRID_COMPILE=1 python setup.py build_ext --inplace``) builds the
modules of :data:`MODULES` as C extensions next to their sources; Python then imports the
extension instead of the .py file, so the batch runner, the sweeps and the nodes all step the
compiled physics, and ``make clean-compiled`` returns the tree to the interpreter.  Nothing in
the source is written for the compiler: it is the type-checked Python that runs uncompiled too
(``mypy flywheel_hybrid/model`` passes; mypyc refuses code that does not).  The uncompiled and
the compiled core give the same results to the bit (``test/test_compiled_core.py``).

:func:`status` says which modules this process runs compiled; :func:`stale_modules` finds
extensions older than their source (``flywheel_hybrid.model`` refuses to import then);
:func:`build_copy` builds a compiled (or plain) copy of the package elsewhere, for the test
and the benchmarks that compare the two side by side.
"""
from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from typing import Any

# ``@mypyc_attr(acyclic=True, free_list_len=1)`` marks the records the loop makes every tick (the
# signals, the plant's step torques): they hold floats only, so no reference cycle can pass through
# them, and the compiled core neither hands them to the garbage collector nor allocates a new one
# while the record of the last tick is freed (it keeps one freed instance per class).  This took
# about 30 % off a compiled ECE-15 run (12.4 -> 8.8 ms side by side, CHANGELOG); uncompiled, the
# decorator does nothing.
try:
    from mypy_extensions import mypyc_attr
except ImportError:                    # mypy's extensions are not installed: the core runs uncompiled
    def mypyc_attr(*attrs: Any, **kwattrs: Any) -> Any:  # type: ignore[misc]
        """The class as it is: the attributes instruct only the compiler."""
        return lambda cls: cls

PACKAGE = "flywheel_hybrid"
#: the compiled modules of flywheel_hybrid.model (setup.py compiles exactly these); this module
#: stays interpreted
MODULES = ("signals", "tables", "parts", "books", "param_types", "engine", "clutch_locks", "plant", "pedal", "driver",
           "modes", "ecms", "strategy", "safety", "controllers", "cycles", "monitor", "sim")
#: mypyc's shared library of the group: flywheel_hybrid/model/core__mypyc.<abi>.so
GROUP = f"{PACKAGE}.model.core"
_MODEL_DIR = os.path.dirname(os.path.abspath(__file__))
# what a copy of the package needs to build and run: the package, the build script, the config
_COPY = ("flywheel_hybrid", "config", "resource", "setup.py", "setup.cfg", "package.xml")
_MARKER = ".flywheel_hybrid_core_copy"


def _extension_suffixes() -> tuple[str, ...]:
    import importlib.machinery
    return tuple(importlib.machinery.EXTENSION_SUFFIXES)


def _extension(model_dir: str, module: str) -> str | None:
    for suffix in _extension_suffixes():
        path = os.path.join(model_dir, module + suffix)
        if os.path.exists(path):
            return path
    return None


def status() -> dict:
    """Which modules of the model this process imports compiled (found without importing them)."""
    compiled = []
    for m in MODULES:
        spec = importlib.util.find_spec(f"{PACKAGE}.model.{m}")
        origin = spec.origin if spec is not None else None
        if origin and origin.endswith(_extension_suffixes()):
            compiled.append(m)
    core = ("compiled" if len(compiled) == len(MODULES) else
            "interpreted" if not compiled else "partly compiled")
    return {"core": core, "compiled_modules": compiled,
            "interpreter": f"{sys.implementation.name} {sys.version.split()[0]}"}


def stale_modules(model_dir: str = _MODEL_DIR) -> list[str]:
    """Compiled modules whose build is older than their .py source (a build that no longer matches).

    A module's build is the newer of its extension and the group's shared library
    (``core__mypyc``): mypyc puts every module's code in the shared library, and a rebuild after a
    change rewrites only that library where a module's extension (a small shim) comes out the same,
    so the shim keeps the time of the first build."""
    shared = _extension(model_dir, GROUP.rsplit(".", 1)[1] + "__mypyc")
    shared_built = os.path.getmtime(shared) if shared else 0.0
    stale = []
    for m in MODULES:
        ext = _extension(model_dir, m)
        if ext is None:
            continue
        built = max(os.path.getmtime(ext), shared_built)
        if os.path.getmtime(os.path.join(model_dir, m + ".py")) > built:
            stale.append(m)
    return stale


def build_copy(dest: str, repo: str | None = None, compiled: bool = True, python: str = sys.executable) -> str:
    """Copy the package (its sources only) to ``dest`` and, with ``compiled``, build the compiled core there.

    Returns ``dest`` (absolute), the directory to put first on ``PYTHONPATH``.  An earlier copy at
    ``dest`` is removed first; any other existing ``dest`` is refused.  ``repo`` is the source tree
    (default: the one this module is in).  Raises RuntimeError with the build's output when the
    build fails (no C compiler, Python headers or mypy: ``make compiled`` installs them).
    """
    repo = repo or os.path.dirname(os.path.dirname(_MODEL_DIR))
    dest = os.path.abspath(dest)
    marker = os.path.join(dest, _MARKER)
    if os.path.exists(dest):
        if not os.path.exists(marker):
            raise RuntimeError(f"{dest} exists and is not a copy made by build_copy: not touching it")
        shutil.rmtree(dest)                 # never build on an earlier copy: its extensions could be kept
    os.makedirs(dest)
    with open(marker, "w", encoding="utf-8") as f:
        f.write(f"a copy of {repo} made by flywheel_hybrid.model.compiled.build_copy\n")
    ignore = shutil.ignore_patterns("*.so", "*.pyd", "__pycache__", "*.c", "build")
    for name in _COPY:
        src = os.path.join(repo, name)
        if os.path.isdir(src):
            shutil.copytree(src, os.path.join(dest, name), ignore=ignore, dirs_exist_ok=True)
        else:
            shutil.copy2(src, dest)
    if compiled:
        env = dict(os.environ, FLYWHEEL_HYBRID_COMPILE="1")
        proc = subprocess.run([python, "setup.py", "-q", "build_ext", "--inplace"], cwd=dest, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"building the compiled core in {dest} failed ({proc.returncode}):\n"
                               + proc.stdout[-4000:])
    return dest

"""ROS-free model core: physics, strategy, pedal map, driver, cycles and the batch runner."""
import os as _os

from flywheel_hybrid.model import compiled as _compiled

# A compiled core older than its source would run physics that no longer match the .py files.
_stale = [] if _os.environ.get("FLYWHEEL_HYBRID_COMPILE") == "1" else _compiled.stale_modules()
if _stale:
    raise ImportError(f"flywheel_hybrid.model: the compiled core is older than its source "
                      f"({', '.join(_stale)}.py changed since `make compiled`): "
                      f"run `make compiled` again, or `make clean-compiled` to run uncompiled")

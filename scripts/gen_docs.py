#!/usr/bin/env python3
"""Regenerate the generated files: ``msg_defs/``, ``docs/PARAMETERS.md``, ``config/driveline.yaml`` and
``flywheel_hybrid/model/param_types.py``.

    python scripts/gen_docs.py
"""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from flywheel_hybrid.ros.msg_defs_text import render_all  # noqa: E402
from flywheel_hybrid.params import config_yaml, param_types_py, schema_markdown  # noqa: E402


def write(path: str, text: str) -> bool:
    """Write ``text`` to ``path`` unless the file holds it already (an unchanged
    ``param_types.py`` keeps its time, so the compiled core built from it stays current)."""
    try:
        with open(path, encoding="utf-8") as f:
            if f.read() == text:
                return False
    except FileNotFoundError:
        pass
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)
    return True


def main() -> None:
    os.makedirs(os.path.join(ROOT, "msg_defs"), exist_ok=True)
    os.makedirs(os.path.join(ROOT, "docs"), exist_ok=True)
    files = {os.path.join("msg_defs", name): text for name, text in render_all().items()}
    files[os.path.join("docs", "PARAMETERS.md")] = schema_markdown()
    files[os.path.join("config", "driveline.yaml")] = config_yaml()
    files[os.path.join("flywheel_hybrid", "model", "param_types.py")] = param_types_py()
    changed = [rel for rel, text in files.items() if write(os.path.join(ROOT, rel), text)]
    print(f"generated {len(files)} files; changed: {', '.join(changed) or 'none'}")


if __name__ == "__main__":
    main()

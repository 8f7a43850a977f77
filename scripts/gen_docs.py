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


def main() -> None:
    os.makedirs(os.path.join(ROOT, "msg_defs"), exist_ok=True)
    for name, text in render_all().items():
        with open(os.path.join(ROOT, "msg_defs", name), "w", encoding="utf-8") as f:
            f.write(text)
    os.makedirs(os.path.join(ROOT, "docs"), exist_ok=True)
    with open(os.path.join(ROOT, "docs", "PARAMETERS.md"), "w", encoding="utf-8") as f:
        f.write(schema_markdown())
    with open(os.path.join(ROOT, "config", "driveline.yaml"), "w", encoding="utf-8") as f:
        f.write(config_yaml())
    with open(os.path.join(ROOT, "flywheel_hybrid", "model", "param_types.py"), "w", encoding="utf-8") as f:
        f.write(param_types_py())
    print("wrote msg_defs/, docs/PARAMETERS.md, config/driveline.yaml and flywheel_hybrid/model/param_types.py")


if __name__ == "__main__":
    main()

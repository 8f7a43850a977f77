#!/usr/bin/env python3
"""Regenerate ``msg_defs/`` from the contract in code (``flywheel_hybrid.contract``).

``msg_defs/contract.yaml`` is the machine-readable contract and ``msg_defs/<Signal>.msg``
the typed layout of each array in ROS .msg notation (what a custom interface package would
define); ``test/test_contract.py`` fails when they drift from the code.  Run:

    python scripts/gen_msg_defs.py
"""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from flywheel_hybrid.msg_defs_text import render_all  # noqa: E402


def main() -> None:
    out = os.path.join(os.path.dirname(HERE), "msg_defs")
    os.makedirs(out, exist_ok=True)
    for name, text in render_all().items():
        with open(os.path.join(out, name), "w", encoding="utf-8") as f:
            f.write(text)
        print("wrote", os.path.join("msg_defs", name))


if __name__ == "__main__":
    main()

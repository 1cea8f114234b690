#!/usr/bin/env python
"""Thin wrapper: `python tools/bench.py ...` == `python -m taichi_sph.bench ...` (see --help)."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from taichi_sph.bench.shells import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(prog="tools/bench.py"))

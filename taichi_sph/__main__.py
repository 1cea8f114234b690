import os
import sys

# Taichi prints a version banner on stdout when imported; the CLI reports what it runs on itself.
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "false")

from taichi_sph.cli import main  # noqa: E402  (after the environment is set)

sys.exit(main())

import sys

from taichi_sph.bench.shells import main

sys.exit(main())

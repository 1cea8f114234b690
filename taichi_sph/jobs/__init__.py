"""Jobs made of runs: parameter `sweep`s and the `ballistic` limit V50 (the perforation
analysis of one run is taichi_sph/runs/analysis.py)."""

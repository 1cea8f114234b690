"""The output stage: files of a run (`files`: dumps, summary, atomic writes), restart
`checkpoint`s, ParaView `export`, `slices` (fields on probe points), `frames` (offscreen
pictures: `particle_renderer`, `render`, `font`, `fields`, also drawn by the live window,
taichi_sph/gui.py)."""

"""The output stage: files of a run (`files`: dumps, summary, atomic writes), restart
`checkpoint`s, ParaView `export`, `slices` (fields on probe points), `frames` (offscreen
pictures: `particle_renderer`, `render`, `font`, `fields`) and the interactive window (`gui`)."""

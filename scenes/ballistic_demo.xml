<?xml version="1.0" encoding="utf-8"?>
<!--
  A reduced fragment / plate pair for sweeps and ballistic-limit searches on a laptop
  (docs/sweeps.md): a 4 mm steel 20 cube face-on against a 2 mm 09G2S plate, dx = 0.5 mm
  (4 layers across the plate, 2 432 particles in the quarter model), 105 us, about a minute per
  run on 2 CPU cores. The same pair is the suite's perforation / non-perforation test
  (tests/test_perforation_pair.py). It is not one of the seed's experiments: those are
  cube.xml, tile.xml, sphere.xml and satellite.xml (docs/results.md).

  - plate lateral size 24 mm = 6 fragment widths; quarter model (symmetry planes x = 0, y = 0);
  - materials: the seed's model (Murnaghan + von Mises, failure at D1), hybrid scheme;
  - end time 105 us: impact at gap / speed = 0.5 mm / v (0.5 us at 1000 m/s, 5 us at 100 m/s,
    the low end of the search in docs/sweeps.md), and physics.md §6 (revision 2) judges a plate
    outcome no earlier than 100 us after impact: 105 us is enough for every v >= 100 m/s.
    (Near V50 the fragment is still pushing a bulge 6 mm deep at 12 us at 931 m/s, moving at
    446 m/s.) At this resolution the plate is 4
    particle layers thick, so V50 here is a demonstration, not a converged value.
-->
<scene name="ballistic_demo">
  <solver scheme="hybrid" beta="0.5" end_time="105 us" precision="f32"/>
  <material name="steel20" preset="steel20" model="seed"/>
  <material name="steel09g2s" preset="steel09g2s" model="seed"/>
  <body name="plate" material="steel09g2s" dx="0.5 mm" role="target">
    <box center="0 0 -1 mm" size="24 24 2 mm"/>
  </body>
  <body name="fragment" material="steel20" dx="0.5 mm" velocity="0 0 -1000 m/s" role="projectile">
    <box center="0 0 2.5 mm" size="4 4 4 mm"/>
  </body>
  <boundary type="symmetry" point="0 0 0" normal="1 0 0"/>
  <boundary type="symmetry" point="0 0 0" normal="0 1 0"/>
  <output every="10 us"><particles every="10 us"/></output>
</scene>

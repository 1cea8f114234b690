<?xml version="1.0" encoding="utf-8"?>
<!--
  Hypervelocity: an aluminium sphere through a thin aluminium plate at 6.7 km/s, the classic
  Whipple-bumper debris-cloud test (Piekutowski's series: a 9.53 mm 2017-T4 sphere on a 2.2 mm
  6061-T6 plate at 6.7 km/s). The step towards the seed's open question (10 km/s).

  - Tillotson EOS (model="tillotson": Tillotson 1962 constants of aluminium from Melosh 1989,
    with Johnson-Cook strength). The sphere uses the 2024 preset, the closest to 2017-T4.
  - Quarter model: symmetry planes x = 0 and y = 0 through the impact axis.
  - dx = 0.275 mm: 8 layers through the plate, 35 across the sphere's diameter; about 165 000
    particles. `dx=0.55 mm` (4 layers, about 6 000 particles) runs in seconds (the test suite
    runs it for 3 us).
  - The plate is 40 mm wide (4.2 sphere diameters): the debris cloud forms long before the
    release waves come back from its edge.
  - The sphere starts 1 mm above the plate (0.15 us of flight).
  - End time 10 us: this scene is for the debris cloud (Piekutowski's radiographs are a few
    us after impact), not for judging whether the plate holds: a 9.5 mm sphere at 6.7 km/s is
    through the 2.2 mm plate within 1 us. It is the one plate scene that does not run to
    100 us after impact (physics.md §6, revision 2); to judge a plate outcome with it, set
    solver.end_time to at least 100.15 us (the cloud then spreads over ~0.7 m).
-->
<scene name="hypervelocity">
  <solver scheme="hybrid" beta="0.5" end_time="10 us" cfl="0.3" h_factor="1.3"
          integrator="predictor-corrector" precision="f32"/>

  <material name="al2024" preset="al2024" model="tillotson"/>
  <material name="al6061" preset="al6061_t6" model="tillotson"/>

  <!-- plate: top face at z = 0 -->
  <body name="plate" material="al6061" dx="0.275 mm" role="target">
    <box center="0 0 -1.1 mm" size="40 40 2.2 mm"/>
  </body>
  <!-- sphere: diameter 9.53 mm, lowest point 1 mm above the plate -->
  <body name="sphere" material="al2024" dx="0.275 mm" velocity="0 0 -6700 m/s" role="projectile">
    <sphere center="0 0 5.765 mm" radius="4.765 mm"/>
  </body>

  <boundary type="symmetry" point="0 0 0" normal="1 0 0"/>
  <boundary type="symmetry" point="0 0 0" normal="0 1 0"/>

  <output dir="out/hypervelocity" every="1 us" checkpoint_every="5 us">
    <particles every="1 us"/>
    <!-- the debris cloud from the side, cut by the symmetry plane y = 0 (drawn whole: mirrored);
         every debris particle has failed: coloured by its speed, not grey -->
    <frames name="cloud" every="0.5 us" field="velocity_magnitude" range="0 7000 m/s"
            camera="32 -115 0 mm" look_at="0 0 -22 mm" section="0 1 0" failed="field"/>
    <slice name="axis" type="line" points="0 0 12 mm; 0 0 -40 mm" resolution="500"
           fields="density pressure velocity_z internal_energy temperature failed" every="0.5 us"/>
    <!-- the symmetry plane y = 0 through the impact axis: x from 0 to 20 mm, z from -40 to 12 mm -->
    <slice name="section" type="plane" points="0 0 -40 mm; 20 0 -40 mm; 0 0 12 mm"
           resolution="101 261" fields="density pressure velocity temperature failed"
           every="1 us"/>
  </output>
</scene>

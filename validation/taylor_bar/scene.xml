<?xml version="1.0" encoding="utf-8"?>
<!--
  Taylor bar: an OFHC copper cylinder hits a rigid anvil face-on (validation/taylor_bar,
  docs/validation.md "`taylor_bar`: OFHC copper at 190 m/s").

  The test (reference.json beside this file has the numbers and the citations):
  - OFHC copper rod, length L0 = 25.4 mm, diameter D0 = 7.62 mm (1.00 in x 0.30 in),
    impact speed 190 m/s, room temperature: the copper cylinder-impact test of
    Johnson & Cook (1983) as reproduced by Zerilli & Armstrong (1987, J. Appl. Phys. 61,
    1816, p. 1822); measured final length 16.2 mm and impact-face diameter 13.6 mm.

  Model choices made here:
  - material: preset copper_ofhc with model="johnson-cook" (Mie-Grueneisen EOS and the
    Johnson-Cook strength of JC83, the constants fitted for this very copper). The seed model
    (constant yield = A = 90 MPa, no hardening) would not be a fair test: annealed copper
    hardens to about 4 x its initial yield in this test.
  - failure_strain="inf": the preset's failure strain (2.32) is the JC85 fracture strain at the
    triaxiality of uniaxial tension; the impact face is in compression, where the JC85 fracture
    strain is far larger, and the recovered specimens did not fracture. Letting the most
    strained particles at the centre of the impact face "fail" (lose strength) would be an
    artefact of the single-strain failure model, not of the test.
  - anvil: a rigid frictionless wall at z = 0 (the real anvil is hardened steel with friction;
    docs/validation.md "Tolerances" says what that does to the footprint, and
    docs/studies/validation_taylor_options.md measures it).
  - quarter model: symmetry planes x = 0 and y = 0.
  - the rod's axis is z, its impact face at z = 0 (the lowest particle layer lies at about
    dx/2 above the wall: the cylinder's lattice is centred on its mid-plane z = 12.7 mm).
  - solver: the defaults (hybrid scheme, beta = 0.5, h = 1.3 dx, CFL 0.3, predictor-corrector,
    f32).
  - end_time 80 us: the rod stops deforming at about 55-60 us. validation/run.py drives the
    run through the Python API, measures at 80 us and checks that the kinetic energy has fallen
    below 2 % of the initial one by then (measure_at_us and stop_kinetic_fraction in
    reference.json; it is 0.1 %).
  - dx: set by validation/run.py (its resolution option): 9 particles across the radius
    (coarse, dx = R/9 = 0.42333 mm) or 14 (fine, dx = R/14 = 0.27214 mm), 1.56 x finer. With
    these the lattice rod holds exactly 60 (84) layers and its mass is within +0.6 % (-0.3 %)
    of the nominal cylinder's (8 and 12 per radius would give +2.8 % and -1.0 %). The value
    below is the coarse one.
-->
<scene name="taylor_bar">
  <solver scheme="hybrid" beta="0.5" end_time="80 us" cfl="0.3" h_factor="1.3"
          integrator="predictor-corrector" precision="f32" artificial_stress="off"/>

  <material name="copper" preset="copper_ofhc" model="johnson-cook" failure_strain="inf"/>

  <body name="rod" material="copper" dx="0.423333 mm" velocity="0 0 -190 m/s" role="projectile">
    <cylinder center="0 0 12.7 mm" radius="3.81 mm" length="25.4 mm"/>
  </body>

  <boundary type="symmetry" point="0 0 0" normal="1 0 0"/>
  <boundary type="symmetry" point="0 0 0" normal="0 1 0"/>
  <boundary name="anvil" type="wall" point="0 0 0" normal="0 0 1"/>

  <output dir="out/taylor_bar" every="5 us">
    <particles every="10 us"/>
  </output>
</scene>

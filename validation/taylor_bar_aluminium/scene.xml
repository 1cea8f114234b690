<?xml version="1.0" encoding="utf-8"?>
<!--
  Taylor bar, second material: a 6061-T6 aluminium cylinder hits a rigid anvil face-on
  (validation/taylor_bar_aluminium, docs/validation.md "`taylor_bar_aluminium`: 6061-T6
  aluminium at 373 m/s").

  The test (reference.json beside this file has the numbers and the citations): Wilkins &
  Guinan (1973, J. Appl. Phys. 44, 1200), rod length L0 = 23.47 mm, diameter D0 = 7.62 mm,
  impact speed 373 m/s, room temperature; recovered length 16.5 mm (0.703 L0) and impact-face
  diameter 16.6 mm.

  Model choices, as for the copper case (validation/taylor_bar/scene.xml):
  - material: preset al6061_t6 with model="johnson-cook" (Mie-Grueneisen EOS and the
    Johnson-Cook strength of the preset, docs/materials.md); failure_strain="inf": the
    specimen did not fracture, and the impact face is in compression.
  - anvil: a rigid frictionless wall at z = 0 named "anvil" (the override anvil.friction=... for the
    sensitivity); quarter model: symmetry planes x = 0 and y = 0.
  - solver: the defaults (hybrid scheme, beta = 0.5, h = 1.3 dx, CFL 0.3, predictor-corrector, f32).
  - end_time 80 us; measured at 80 us once the kinetic energy is below 2 % of the initial.
  - dx: set by validation/run.py: 12 (coarse, dx = R/12 = 0.3175 mm) or 19 (fine) particles
    across the radius; the value below is the coarse one.
-->
<scene name="taylor_bar_aluminium">
  <solver scheme="hybrid" beta="0.5" end_time="80 us" cfl="0.3" h_factor="1.3"
          integrator="predictor-corrector" precision="f32" artificial_stress="off"/>

  <material name="aluminium" preset="al6061_t6" model="johnson-cook" failure_strain="inf"/>

  <body name="rod" material="aluminium" dx="0.3175 mm" velocity="0 0 -373 m/s" role="projectile">
    <cylinder center="0 0 11.735 mm" radius="3.81 mm" length="23.47 mm"/>
  </body>

  <boundary type="symmetry" point="0 0 0" normal="1 0 0"/>
  <boundary type="symmetry" point="0 0 0" normal="0 1 0"/>
  <boundary name="anvil" type="wall" point="0 0 0" normal="0 0 1"/>

  <output dir="out/taylor_bar_aluminium" every="5 us">
    <particles every="10 us"/>
  </output>
</scene>

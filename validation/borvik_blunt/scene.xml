<?xml version="1.0" encoding="utf-8"?>
<!--
  Borvik et al. (2002): a blunt (flat-nosed) hardened steel projectile perforating a 12 mm
  Weldox 460E plate by shear plugging (validation/borvik_blunt, docs/validation.md
  "borvik_blunt"; reference.json beside this file has the numbers and their sources).

  The test: projectile 20 mm diameter, 80 mm long, 197 g, Arne tool steel hardened to HRC 53;
  target 12 mm Weldox 460E clamped in a frame of 500 mm inner diameter; normal impact.
  Measured ballistic limit 184.5 m/s.

  Model choices made here:
  - materials: the presets weldox460e (Borvik et al. 2001: modified Johnson-Cook strength and
    fracture, rate term (1 + rate/rate0)^C, rate0 = 5e-4 /s, jc_rate_form="power") and
    arne_hrc53 (bilinear elastic-plastic, yield 1.9 GPa, no failure), both model="johnson-cook"
    (Mie-Grueneisen EOS); failure length 1.6 mm (the steel presets').
  - quarter model: symmetry planes x = 0 and y = 0 through the axis z.
  - plate: radius 60 mm, clamped: its particles beyond 50 mm from the axis are held at rest
    (the fixed capsule_shell: 50 mm <= r < 60 mm across the whole thickness), a clamp 5
    projectile radii from the axis where the test's frame held the plate at 250 mm;
    docs/validation.md says why, and how the doubling check (clamp at 100 mm) measures what it
    does to V50. A free plate of 50 mm radius dished and went along with the projectile
    instead of shearing out a plug (docs/studies/validation_borvik_variants.md).
  - the plate's front face at z = 0, the projectile's nose 2 mm above it, along -z: the
    nearest particles of the two bodies are then more than 2h apart at both levels (no
    interaction before the impact).
  - solver: the defaults of the plate scenes (hybrid, beta = 0.5, h = 1.3 dx, CFL 0.3,
    predictor-corrector, f32); end_time 300 us: the plug's speed relative to the plate
    settles within it (validation/borvik_blunt/case.py checks it from the particle dumps).
  - dx: coarse 1.0 mm (12 particles through the plate thickness), set by validation/run.py
    (its resolution option, coarse or fine: 12 or 20 through the thickness); the value below is the
    coarse one. The velocity below is 1.1 x the measured ballistic limit.
-->
<scene name="borvik_blunt">
  <solver scheme="hybrid" beta="0.5" end_time="300 us" cfl="0.3" h_factor="1.3"
          integrator="predictor-corrector" precision="f32" artificial_stress="off"/>

  <material name="weldox" preset="weldox460e" model="johnson-cook"/>
  <material name="arne" preset="arne_hrc53" model="johnson-cook"/>

  <body name="plate" material="weldox" dx="1 mm" role="target">
    <cylinder center="0 0 -6 mm" radius="60 mm" length="12 mm"/>
    <capsule_shell center="0 0 -6 mm" radius="60 mm" length="20 mm" thickness="10 mm" fixed="true"/>
  </body>
  <body name="projectile" material="arne" dx="1 mm" velocity="0 0 -202.95 m/s" role="projectile">
    <cylinder center="0 0 42 mm" radius="10 mm" length="80 mm"/>
  </body>

  <boundary type="symmetry" point="0 0 0" normal="1 0 0"/>
  <boundary type="symmetry" point="0 0 0" normal="0 1 0"/>

  <output dir="out/borvik_blunt" every="5 us" checkpoint_every="50 us">
    <particles every="25 us"/>
    <frames name="side" every="10 us" field="plastic_strain" range="0 1"
            width="1280" height="720" camera="30 -110 10 mm" look_at="0 0 0 mm"
            section="0 1 0"/>
  </output>
</scene>

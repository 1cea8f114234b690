<?xml version="1.0" encoding="utf-8"?>
<!--
  Sphere fragment perforating a steel plate: the seed thesis, section 5.3 (physics.md §6).

  From the seed: fragment of steel 20, mass 1.5 g, 925 m/s; plate of steel 09G2S, 6.0 mm
  thick. Result in LS-DYNA, in the experiment and in the seed's SPH: perforation.

  Derived / assumed here:
  - sphere radius: (3 * 1.5 g / (4 pi 7850 kg/m3))^(1/3) = 3.573 mm (diameter 7.146 mm);
    at dx = 0.375 mm the lattice sphere holds 4 x 912 particles = 1.510 g (+0.7 %);
  - plate lateral size (not in the seed): 44 mm x 44 mm = 6.2 sphere diameters (>= 6);
  - a 1 mm gap between the sphere and the plate (more than the kernel support between
    particle layers, so the bodies do not interact at t = 0);
  - quarter model: symmetry planes x = 0 and y = 0; the reader keeps x > 0, y > 0;
  - dx = 0.375 mm: the plate holds exactly 16 layers (6.0 mm); about 57 000 particles in the
    quarter model (`dx=0.25 mm`: 24 layers, about 190 000 particles);
  - materials: the seed's model (Murnaghan + von Mises yield = Johnson-Cook A, failure at D1);
  - end time 102 us: impact at gap / speed = 1 mm / 925 m/s = 1.08 us, and physics.md §6
    (revision 2) judges a plate outcome no earlier than 100 us after impact (the seed's
    figures show the perforated plate at 56 us and stop at 65 us).
-->
<scene name="sphere">
  <solver scheme="hybrid" beta="0.5" end_time="102 us" cfl="0.3" h_factor="1.3"
          integrator="predictor-corrector" precision="f32" artificial_stress="off"/>

  <material name="steel20" preset="steel20" model="seed"/>
  <material name="steel09g2s" preset="steel09g2s" model="seed"/>

  <!-- top face at z = 0, impact along -z -->
  <body name="plate" material="steel09g2s" dx="0.375 mm" role="target">
    <box center="0 0 -3.0 mm" size="44 44 6.0 mm"/>
  </body>
  <!-- lowest point at z = 1.0 mm: centre 1.0 + 3.573 = 4.573 mm -->
  <body name="fragment" material="steel20" dx="0.375 mm" velocity="0 0 -925 m/s"
        role="projectile">
    <sphere center="0 0 4.573 mm" radius="3.573 mm"/>
  </body>

  <boundary type="symmetry" point="0 0 0" normal="1 0 0"/>
  <boundary type="symmetry" point="0 0 0" normal="0 1 0"/>

  <output dir="out/sphere" every="2 us" checkpoint_every="20 us">
    <particles every="5 us"/>
    <frames name="side" every="1 us" field="velocity_magnitude" range="0 950 m/s"
            width="1280" height="720" camera="17 -45 15 mm" look_at="0 0 -2 mm"
            section="0 1 0"/>
    <frames name="plastic" every="2 us" field="plastic_strain" range="0 1"
            camera="17 -45 -19 mm" look_at="0 0 -3 mm" section="0 1 0"/>
    <!-- the impact axis, from above the sphere to below the plate -->
    <slice name="axis" type="line" points="0 0 10 mm; 0 0 -16 mm" resolution="400"
           fields="density pressure velocity_z plastic_strain failed beta" every="1 us"/>
    <!-- the symmetry plane y = 0, x from 0 to 22 mm, z from -16 to 10 mm -->
    <slice name="section" type="plane" points="0 0 -16 mm; 22 0 -16 mm; 0 0 10 mm"
           resolution="220 260" fields="density pressure velocity von_mises_stress failed"
           every="2 us"/>
  </output>
</scene>

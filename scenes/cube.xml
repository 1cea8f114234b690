<?xml version="1.0" encoding="utf-8"?>
<!--
  Cube fragment perforating a steel plate: the seed thesis, section 5.1 (physics.md §6).

  From the seed: fragment of steel 20, mass 1.5 g, 1150 m/s, face-on (presented area
  0.49 cm^2 = S_total/4 of a cube); plate of steel 09G2S, 6.2 mm thick. Result in LS-DYNA, in
  the experiment and in the seed's SPH: perforation.

  Derived / assumed here:
  - cube edge: 1.5 g / 7850 kg/m3 = 191.1 mm^3 -> edge 5.759 mm, written 5.76 mm;
  - plate lateral size (not in the seed): 40 mm x 40 mm = 6.9 cube widths (>= 6 required);
  - a 1 mm gap between the cube and the plate (more than the kernel support 2h = 0.94 mm
    between particle layers, so the bodies do not interact at t = 0; costs ~0.9 us);
  - quarter model: symmetry planes x = 0 and y = 0 through the impact axis; the scene
    describes the full cube and plate and the reader keeps the quarter x > 0, y > 0;
  - dx = 0.36 mm: the cube holds exactly 16 x 16 x 16 lattice layers (5.76 mm, 1.500 g); the
    plate holds round(6.2 / 0.36) = 17 layers, i.e. an effective thickness of 6.12 mm (-1.3 %).
    The quarter model has about 55 000 particles. `dx=0.24 mm` gives 24 cube layers and
    26 plate layers (6.24 mm), about 183 000 particles;
  - materials: the seed's model (Murnaghan EOS + von Mises yield = Johnson-Cook A, failure at
    plastic strain D1); set model="johnson-cook" on both materials for the seed's LS-DYNA model.
  - end time 101 us: impact at gap / speed = 1 mm / 1150 m/s = 0.87 us, and physics.md §6
    (revision 2) judges a plate outcome no earlier than 100 us after impact (the seed's SPH
    figures stop at 51.8 us).
-->
<scene name="cube">
  <solver scheme="hybrid" beta="0.5" end_time="101 us" cfl="0.3" h_factor="1.3"
          integrator="predictor-corrector" precision="f32" artificial_stress="off"/>

  <material name="steel20" preset="steel20" model="seed"/>
  <material name="steel09g2s" preset="steel09g2s" model="seed"/>

  <!-- top face at z = 0, impact along -z -->
  <body name="plate" material="steel09g2s" dx="0.36 mm" role="target">
    <box center="0 0 -3.1 mm" size="40 40 6.2 mm"/>
  </body>
  <!-- bottom face at z = 1.0 mm: centre 1.0 + 5.76/2 = 3.88 mm -->
  <body name="fragment" material="steel20" dx="0.36 mm" velocity="0 0 -1150 m/s"
        role="projectile">
    <box center="0 0 3.88 mm" size="5.76 5.76 5.76 mm"/>
  </body>

  <boundary type="symmetry" point="0 0 0" normal="1 0 0"/>
  <boundary type="symmetry" point="0 0 0" normal="0 1 0"/>

  <output dir="out/cube" every="2 us" checkpoint_every="20 us">
    <particles every="5 us"/>
    <frames name="side" every="1 us" field="velocity_magnitude" range="0 1200 m/s"
            width="1280" height="720" camera="16 -42 14 mm" look_at="0 0 -2 mm"
            section="0 1 0"/>
    <frames name="plastic" every="2 us" field="plastic_strain" range="0 1"
            camera="16 -42 -18 mm" look_at="0 0 -3 mm" section="0 1 0"/>
    <!-- the impact axis, from above the fragment to below the plate -->
    <slice name="axis" type="line" points="0 0 10 mm; 0 0 -16 mm" resolution="400"
           fields="density pressure velocity_z plastic_strain failed beta" every="1 us"/>
    <!-- the symmetry plane y = 0, x from 0 to 20 mm, z from -16 to 10 mm -->
    <slice name="section" type="plane" points="0 0 -16 mm; 20 0 -16 mm; 0 0 10 mm"
           resolution="200 260" fields="density pressure velocity von_mises_stress failed"
           every="2 us"/>
  </output>
</scene>

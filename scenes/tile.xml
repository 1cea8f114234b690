<?xml version="1.0" encoding="utf-8"?>
<!--
  Flat tile (parallelepiped) fragment against a steel plate: the seed thesis, section 5.2
  (physics.md §6).

  From the seed: fragment of steel 20, mass 1.5 g, 1200 m/s, mean presented area
  S_total/4 = 0.58 cm^2; plate of steel 09G2S, 6.2 mm thick. Result in LS-DYNA, in the
  experiment and in the seed's SPH: no perforation.

  Derived / assumed here:
  - the seed does not give the tile's edges; physics.md assumes a flat square tile
    8.4 x 8.4 x 2.7 mm hitting face-on: volume 190.5 mm^3 (1.496 g at 7850 kg/m3) and
    S_total/4 = (2 * 8.4^2 + 4 * 8.4 * 2.7) / 4 mm^2 = 0.58 cm^2, as in the seed. Face-on:
    the 8.4 x 8.4 mm face leads, the 2.7 mm edge is along the velocity (z);
  - plate lateral size (not in the seed): 54 mm x 54 mm = 6.4 tile widths (>= 6 required);
  - a 1 mm gap between the tile and the plate (more than the kernel support between particle
    layers, so the bodies do not interact at t = 0);
  - quarter model: symmetry planes x = 0 and y = 0; the scene describes the full bodies and
    the reader keeps the quarter x > 0, y > 0;
  - dx = 0.3 mm: the tile holds exactly 28 x 28 x 9 layers (1.496 g); the plate holds
    round(6.2 / 0.3) = 21 layers, an effective thickness of 6.3 mm (+1.6 %, which favours the
    expected "no perforation": check with `dx=0.15 mm`, 41 layers = 6.15 mm, -0.8 %, about
    1.34 million particles).
    The quarter model has about 172 000 particles;
  - materials: the seed's model (Murnaghan + von Mises yield = Johnson-Cook A, failure at D1);
  - end time 101 us: impact at gap / speed = 1 mm / 1200 m/s = 0.83 us, and physics.md §6
    (revision 2) judges a plate outcome no earlier than 100 us after impact. The seed's figures
    stop at 21 us with the tile arrested. A plate that still bulges at the end of a run may
    tear later (docs/analysis.md, "Settled or not"): extend a run with the resume command's
    end-time option (docs/outputs.md).
-->
<scene name="tile">
  <solver scheme="hybrid" beta="0.5" end_time="101 us" cfl="0.3" h_factor="1.3"
          integrator="predictor-corrector" precision="f32" artificial_stress="off"/>

  <material name="steel20" preset="steel20" model="seed"/>
  <material name="steel09g2s" preset="steel09g2s" model="seed"/>

  <!-- top face at z = 0, impact along -z -->
  <body name="plate" material="steel09g2s" dx="0.3 mm" role="target">
    <box center="0 0 -3.1 mm" size="54 54 6.2 mm"/>
  </body>
  <!-- bottom face at z = 1.0 mm: centre 1.0 + 2.7/2 = 2.35 mm -->
  <body name="fragment" material="steel20" dx="0.3 mm" velocity="0 0 -1200 m/s"
        role="projectile">
    <box center="0 0 2.35 mm" size="8.4 8.4 2.7 mm"/>
  </body>

  <boundary type="symmetry" point="0 0 0" normal="1 0 0"/>
  <boundary type="symmetry" point="0 0 0" normal="0 1 0"/>

  <output dir="out/tile" every="2 us" checkpoint_every="20 us">
    <particles every="5 us"/>
    <frames name="side" every="1 us" field="velocity_magnitude" range="0 1200 m/s"
            width="1280" height="720" camera="21 -55 18 mm" look_at="0 0 -2 mm"
            section="0 1 0"/>
    <frames name="plastic" every="2 us" field="plastic_strain" range="0 1"
            camera="21 -55 -22 mm" look_at="0 0 -3 mm" section="0 1 0"/>
    <!-- the impact axis, from above the tile to below the plate -->
    <slice name="axis" type="line" points="0 0 8 mm; 0 0 -16 mm" resolution="400"
           fields="density pressure velocity_z plastic_strain failed beta" every="1 us"/>
    <!-- the symmetry plane y = 0, x from 0 to 27 mm, z from -16 to 8 mm -->
    <slice name="section" type="plane" points="0 0 -16 mm; 27 0 -16 mm; 0 0 8 mm"
           resolution="270 240" fields="density pressure velocity von_mises_stress failed"
           every="2 us"/>
  </output>
</scene>

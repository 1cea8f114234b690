<?xml version="1.0" encoding="utf-8"?>
<!--
  Space debris / meteoroid hitting a satellite: the seed thesis, section 5.4 (physics.md §6).

  From the seed: the satellite's skin is two concentric spherical plastic shells, the outer
  one of radius 2.5 m and 0.4 m thick, the inner one of radius 1.7 m and 0.2 m thick; the
  projectile is an iron ball of radius 0.3 m at 2 km/s. Result in the seed's SPH: both shells
  perforated (figures up to 0.81 ms, 1000 steps).

  Derived / assumed here:
  - "plastic" is not named in the seed: polycarbonate (preset polycarbonate), a tough
    structural plastic; "iron" = Armco iron (preset armco_iron);
  - the radii are outer radii: the outer shell spans r = 2.1..2.5 m, the inner r = 1.5..1.7 m,
    both centred at the origin; the ball hits the pole (+z) along -z, starting 5 cm above the
    outer shell (its centre at z = 2.5 + 0.05 + 0.3 = 2.85 m);
  - the whole satellite (shells of 2.5 m radius) would need about 10^8 particles at the
    spacing below. Only the region around the impact axis is modelled: both shells are
    intersected with the box |x|, |y| < 1.5 m, 0.5 m < z < 3 m (a cap of lateral half-width
    1.5 m = 5 ball radii). The cut edges are free surfaces. Elastic waves (longitudinal speed
    sqrt((K + 4G/3)/rho) = 2.53 km/s in the polycarbonate preset) reflected there return to the
    axis: in the outer shell (mid-radius 2.3 m, nearest cut 1.63 m of arc from the pole) at
    about 1.3 ms, a millisecond after the ball has passed through it (its outcome is decided by
    then; they cannot close its hole); in the inner shell (mid-radius 1.6 m, nearest cut at
    |x| = 1.5 m, 1.94 m of arc) 1.54 ms after the debris ahead of the ball reaches it (0.40 ms
    at the coarse level: the first pressure there in the axis slice), so at about 1.9 ms, past
    the end time;
  - quarter model: symmetry planes x = 0 and y = 0; the reader keeps x > 0, y > 0;
  - dx = 8.5 mm: 47 layers across the outer shell, 23.5 across the inner one, 70 across the
    ball's diameter; about 2.7 million particles in the quarter model (one GPU;
    `dx=10 mm` gives 1.7 million, `dx=20 mm` about 210 000 for a quick look);
  - materials: the seed's model (Murnaghan + von Mises, failure at a plastic strain);
  - end time 1.6 ms: under contact (physics.md §1.2) the inner shell is pushed ahead of the
    ball before it opens; by 1.6 ms the ball is through it at every level run with this
    scene's scheme and model (docs/results.md, docs/studies/levels.md). The ball hits the outer
    shell at 5 cm / 2 km/s = 25 us and the inner one before 0.9 ms, so the run ends more than 100 us
    after both impacts (physics.md §6, revision 2: a plate outcome is judged no earlier than
    100 us after impact), before the inner shell's edge reflections return.
-->
<scene name="satellite">
  <solver scheme="hybrid" beta="0.5" end_time="1.6 ms" cfl="0.3" h_factor="1.3"
          integrator="predictor-corrector" precision="f32" artificial_stress="off"/>

  <material name="iron" preset="armco_iron" model="seed"/>
  <material name="plastic" preset="polycarbonate" model="seed"/>

  <body name="outer_shell" material="plastic" dx="8.5 mm" role="target">
    <spherical_shell center="0 0 0" outer_radius="2.5 m" thickness="0.4 m"/>
    <!-- the modelled cap: |x|, |y| < 1.5 m, 0.5 m < z < 3 m -->
    <box center="0 0 1.75 m" size="3 3 2.5 m" intersect="true"/>
  </body>
  <body name="inner_shell" material="plastic" dx="8.5 mm" role="target">
    <spherical_shell center="0 0 0" outer_radius="1.7 m" thickness="0.2 m"/>
    <box center="0 0 1.75 m" size="3 3 2.5 m" intersect="true"/>
  </body>
  <body name="ball" material="iron" dx="8.5 mm" velocity="0 0 -2 km/s" role="projectile">
    <sphere center="0 0 2.85 m" radius="0.3 m"/>
  </body>

  <boundary type="symmetry" point="0 0 0" normal="1 0 0"/>
  <boundary type="symmetry" point="0 0 0" normal="0 1 0"/>

  <output dir="out/satellite" every="20 us" checkpoint_every="200 us">
    <particles every="50 us"/>
    <frames name="side" every="10 us" field="velocity_magnitude" range="0 2000 m/s"
            width="1280" height="720" camera="3 -6 3 m" look_at="0 0 1.8 m"
            section="0 1 0"/>
    <frames name="failed" every="20 us" field="failed" range="0 1"
            camera="3 -6 3 m" look_at="0 0 1.8 m" section="0 1 0"/>
    <!-- the impact axis, from above the ball to below the inner shell -->
    <slice name="axis" type="line" points="0 0 3.3 m; 0 0 0.8 m" resolution="500"
           fields="density pressure velocity_z plastic_strain failed beta" every="10 us"/>
    <!-- the symmetry plane y = 0, x from 0 to 1.5 m, z from 0.8 to 3.3 m -->
    <slice name="section" type="plane" points="0 0 0.8 m; 1.5 0 0.8 m; 0 0 3.3 m"
           resolution="150 250" fields="density pressure velocity failed body"
           every="20 us"/>
  </output>
</scene>

# office5: a generic five-storey base-isolated office block (a third layout for the diagnosis,
# neither Solarino nor frame3).  Invented, not from the papers.  SI units throughout.
# Plan 36 m (x) by 14 m (y), storey height 3.5 m; six diaphragms: the base slab on the
#   isolators and five storeys.  Masses (kg) from ~700 kg/m² per floor; rotational inertias
#   I_z = m·(36² + 14²)/12 (kg·m², a uniform slab about its centre of mass).
# Off-centre mass: the upper floors' centres of mass sit 0.8 m east (+x) of the plan centre
#   (archive and plant at the east end); the base slab's at the centre.
# Off-centre stiffness: superstructure.stiffness_file (stiffness.csv, floor-major x, y, rz at
#   each floor's centre of mass, N/m, N/rad, N·m/rad) is written by
#   drakeiso.validation.layouts.write_office5_stiffness (run models/office5/make_stiffness.py):
#   shear-type storeys with kx = 1.6, 1.5, 1.3, 1.1, 0.8 GN/m (storeys 1..5), ky = 0.75·kx,
#   shared by frames along x at y = -7, 0, 7 m (45, 30, 25 %: the south wall line is
#   stiffest, x stiffness centre at y = -1.4 m, so a release along x twists the storeys) and
#   along y at x = -18, -9, 0, 9, 18 m (25, 15, 15, 15, 30 %).  Fixed-base modes at λk = 1:
#   1.83 Hz (y), 2.08 Hz (x), 2.61 Hz (torsion), highest 16.4 Hz; λc = 0.004 s (ζ ≈ 2.6 % at
#   2.08 Hz).  On the isolators (k0 branch): 0.56, 0.56, 0.72 Hz, then 3.1 Hz.
# Isolation (the design values): 10 bilinear (BHM) rubber bearings with viscous dampers at
#   x = -18, -9, 0, 9, 18 m, y = ±6.5 m: k0 = 5.64e6 N/m, k1 = 2.96e6 N/m, u_y = 0.010 m,
#   c = 1.12e5 N·s/m each (with the 4.25e6 kg building f0 = 0.58 Hz, f1 = 0.42 Hz, ζ ≈ 5 %
#   at f1); 6 flat sliders (CCFM) on the centre line y = 0 carrying 1 % of the weight
#   together (6.95e4 N each).
# Accelerometers: the plan corners at (±17.5, ±6.5) m; two transverse (B1y, R2y).
name: office5
floors:
  - {name: base, mass_kg: 9.0e5, rotational_inertia_kg_m2: 1.119e8, center_of_mass_m: [0.0, 0.0], elevation_m: 0.0}
  - {name: first, mass_kg: 7.0e5, rotational_inertia_kg_m2: 8.703e7, center_of_mass_m: [0.8, 0.0], elevation_m: 3.5}
  - {name: second, mass_kg: 7.0e5, rotational_inertia_kg_m2: 8.703e7, center_of_mass_m: [0.8, 0.0], elevation_m: 7.0}
  - {name: third, mass_kg: 7.0e5, rotational_inertia_kg_m2: 8.703e7, center_of_mass_m: [0.8, 0.0], elevation_m: 10.5}
  - {name: fourth, mass_kg: 7.0e5, rotational_inertia_kg_m2: 8.703e7, center_of_mass_m: [0.8, 0.0], elevation_m: 14.0}
  - {name: roof, mass_kg: 5.5e5, rotational_inertia_kg_m2: 6.838e7, center_of_mass_m: [0.8, 0.0], elevation_m: 17.5}
superstructure:
  model: flexible
  stiffness_file: stiffness.csv
  dofs: [x, y, rz]
  dof_order: floor_major
  lambda_k: 1.0
  lambda_c: 0.004
isolation:
  bearings:
    - {name: R01, position_m: [-18.0, -6.5], group: rubber, viscous_N_s_per_m: 1.12e5, hysteresis: {model: BHM, k0_N_per_m: 5.64e6, k1_N_per_m: 2.96e6, u_y_m: 0.010}}
    - {name: R02, position_m: [-9.0, -6.5], group: rubber, viscous_N_s_per_m: 1.12e5, hysteresis: {model: BHM, k0_N_per_m: 5.64e6, k1_N_per_m: 2.96e6, u_y_m: 0.010}}
    - {name: R03, position_m: [0.0, -6.5], group: rubber, viscous_N_s_per_m: 1.12e5, hysteresis: {model: BHM, k0_N_per_m: 5.64e6, k1_N_per_m: 2.96e6, u_y_m: 0.010}}
    - {name: R04, position_m: [9.0, -6.5], group: rubber, viscous_N_s_per_m: 1.12e5, hysteresis: {model: BHM, k0_N_per_m: 5.64e6, k1_N_per_m: 2.96e6, u_y_m: 0.010}}
    - {name: R05, position_m: [18.0, -6.5], group: rubber, viscous_N_s_per_m: 1.12e5, hysteresis: {model: BHM, k0_N_per_m: 5.64e6, k1_N_per_m: 2.96e6, u_y_m: 0.010}}
    - {name: R06, position_m: [-18.0, 6.5], group: rubber, viscous_N_s_per_m: 1.12e5, hysteresis: {model: BHM, k0_N_per_m: 5.64e6, k1_N_per_m: 2.96e6, u_y_m: 0.010}}
    - {name: R07, position_m: [-9.0, 6.5], group: rubber, viscous_N_s_per_m: 1.12e5, hysteresis: {model: BHM, k0_N_per_m: 5.64e6, k1_N_per_m: 2.96e6, u_y_m: 0.010}}
    - {name: R08, position_m: [0.0, 6.5], group: rubber, viscous_N_s_per_m: 1.12e5, hysteresis: {model: BHM, k0_N_per_m: 5.64e6, k1_N_per_m: 2.96e6, u_y_m: 0.010}}
    - {name: R09, position_m: [9.0, 6.5], group: rubber, viscous_N_s_per_m: 1.12e5, hysteresis: {model: BHM, k0_N_per_m: 5.64e6, k1_N_per_m: 2.96e6, u_y_m: 0.010}}
    - {name: R10, position_m: [18.0, 6.5], group: rubber, viscous_N_s_per_m: 1.12e5, hysteresis: {model: BHM, k0_N_per_m: 5.64e6, k1_N_per_m: 2.96e6, u_y_m: 0.010}}
    - {name: S01, position_m: [-18.0, 0.0], group: sliders, friction: {model: CCFM, friction_force_N: 6.95e4}}
    - {name: S02, position_m: [-13.5, 0.0], group: sliders, friction: {model: CCFM, friction_force_N: 6.95e4}}
    - {name: S03, position_m: [-4.5, 0.0], group: sliders, friction: {model: CCFM, friction_force_N: 6.95e4}}
    - {name: S04, position_m: [4.5, 0.0], group: sliders, friction: {model: CCFM, friction_force_N: 6.95e4}}
    - {name: S05, position_m: [13.5, 0.0], group: sliders, friction: {model: CCFM, friction_force_N: 6.95e4}}
    - {name: S06, position_m: [18.0, 0.0], group: sliders, friction: {model: CCFM, friction_force_N: 6.95e4}}
sensors:
  - {name: B1x, floor: base, position_m: [-17.5, -6.5], direction: [1, 0]}
  - {name: B2x, floor: base, position_m: [17.5, 6.5], direction: [1, 0]}
  - {name: B1y, floor: base, position_m: [-17.5, -6.5], direction: [0, 1]}
  - {name: F2x, floor: second, position_m: [17.5, -6.5], direction: [1, 0]}
  - {name: F4x, floor: fourth, position_m: [-17.5, 6.5], direction: [1, 0]}
  - {name: R1x, floor: roof, position_m: [-17.5, 6.5], direction: [1, 0]}
  - {name: R2x, floor: roof, position_m: [17.5, -6.5], direction: [1, 0]}
  - {name: R2y, floor: roof, position_m: [17.5, -6.5], direction: [0, 1]}

# A rigid block on four FPS bearings: the smallest 3-D FPS building, for release tests and for
# fitting SDM vs LDM models to accelerations (vertical accelerometers see the LDM's vertical
# motion at twice the sliding frequency; the SDM has none).  Our choices (no paper behind it):
#   m = 100 t, plan 6 m x 6 m, bearings at the corners (±3, ±3) m, R = 2 m (pendulum period
#   2π·sqrt(R/g) = 2.84 s), μ = 0.05, centre of mass 1 m above the sliding surfaces, radius of
#   gyration about z sqrt((6² + 6²)/12) = 2.45 m; rocking inertias 3.3e5 kg·m² (a 2 m high
#   block: m·(6² + 2²)/12).
# Large-deformation model (LDM), downward placement (dishes on the ground).
# Normal law damping 0.3 of critical: with the default 1.0 the block's rocking on the bearings'
# dashpots is overdamped and its fast real eigenvalue (~1600 1/s) makes a 2 ms fixed RK3 step unstable.
# Sensors: horizontal X and Y at two opposite corners, vertical ([0, 0, 1]) at the four corners.
name: fps-release-block-ldm
floors:
  - {name: block, mass_kg: 100000.0, rotational_inertia_kg_m2: 600000.0, elevation_m: 1.0,
     rocking_inertia_kg_m2: [333333.3333, 333333.3333]}
superstructure:
  model: rigid
  dofs: [x, y, rz]
isolation:
  bearings:
    - {name: F1, position_m: [-3.0, -3.0], fps: {radius_m: 2.0, mu: 0.05, model: LDM, placement: downward, normal_damping_ratio: 0.3}}
    - {name: F2, position_m: [3.0, -3.0], fps: {radius_m: 2.0, mu: 0.05, model: LDM, placement: downward, normal_damping_ratio: 0.3}}
    - {name: F3, position_m: [3.0, 3.0], fps: {radius_m: 2.0, mu: 0.05, model: LDM, placement: downward, normal_damping_ratio: 0.3}}
    - {name: F4, position_m: [-3.0, 3.0], fps: {radius_m: 2.0, mu: 0.05, model: LDM, placement: downward, normal_damping_ratio: 0.3}}
sensors:
  - {name: H1X, floor: block, position_m: [-3.0, -3.0], direction: [1, 0]}
  - {name: H1Y, floor: block, position_m: [-3.0, -3.0], direction: [0, 1]}
  - {name: H3X, floor: block, position_m: [3.0, 3.0], direction: [1, 0]}
  - {name: H3Y, floor: block, position_m: [3.0, 3.0], direction: [0, 1]}
  - {name: V1, floor: block, position_m: [-3.0, -3.0], direction: [0, 0, 1]}
  - {name: V2, floor: block, position_m: [3.0, -3.0], direction: [0, 0, 1]}
  - {name: V3, floor: block, position_m: [3.0, 3.0], direction: [0, 0, 1]}
  - {name: V4, floor: block, position_m: [-3.0, 3.0], direction: [0, 0, 1]}
gravity_m_s2: 9.81

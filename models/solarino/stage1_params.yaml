# Stage 1 of seed 000 (Section 2): rigid superstructure, lumped THM + CCFM isolation device,
# one shared parameter set for all release tests plus one u0 per test.  Bounds bracket
# Table 1 by a factor of about 2.
parameters:
  - {name: u_y, path: isolation.lumped.hysteresis.u_y_m, lower: 0.005, upper: 0.04, scale: log}
  - {name: u_B, path: isolation.lumped.hysteresis.u_B_m, lower: 0.04, upper: 0.16, scale: log}
  - {name: f0, path: isolation.lumped.hysteresis.f0_Hz, lower: 0.35, upper: 0.8}
  - {name: f1, path: isolation.lumped.hysteresis.f1_Hz, lower: 0.25, upper: 0.6}
  - {name: f2, path: isolation.lumped.hysteresis.f2_Hz, lower: 0.15, upper: 0.5}
  - {name: u_d0, path: isolation.lumped.friction.u_d0_m, lower: 0.001, upper: 0.01, scale: log}
  - {name: u0, path: test.initial_displacement, lower: 0.05, upper: 0.2, per_test: true}
options:
  seed: 1
  superstructure: rigid
  # the rigid model cannot follow the post-release burst of a flexible superstructure
  # (first fixed-base mode 4.5 Hz): compare below 2 Hz so the burst does not bias the fit.
  lowpass_hz: 2.0
  restarts: 2
  max_evaluations: 3000

# Stage 1 of Oliveto et al. (2017), Section 2, on the PER-BEARING Solarino model
# (solarino_bearings.yaml: 12 THM rubber bearings, 13 CCFM sliders) under a rigid
# superstructure: the Table 1 quantities of the lumped stage 1 (stage1_params.yaml) as a
# handful of parameters shared by all bearings, plus one u0 per test.
#
# Mapping onto the bearings (drakeiso.identify.params, module docstring):
#   u_y, u_B  one value written into every rubber bearing (tied, m);
#   s_k0, s_k1, s_k2  factors on every rubber bearing's documented k0, k1, k2 (the ratios
#             between bearings are kept); the lumped device's frequencies follow as
#             f_i = sqrt(s_ki·Σ_b k_i,b / M)/(2π), M = Σ floor masses;
#   s_F       one factor on every slider's documented friction_force_N; the lumped
#             device's u_d0 = s_F·Σ F0 / (s_k0·Σ k0).
# Bounds bracket Table 1 as stage1_params.yaml does: f0 0.35-0.8 Hz, f1 0.25-0.6 Hz,
# f2 0.15-0.5 Hz are factors 0.42-2.2, 0.36-2.1, 0.22-2.4 on k; u_d0 0.001-0.01 m is a
# factor 0.31-3.1 on the friction at the documented k0.  Factors are searched in log space.
# Starting point: the model file's values (factors 1; u0: the dataset's nominal release
# amplitudes) unless a parameter gives `initial`.
parameters:
  - {name: u_y, path: "isolation.bearings[group=hysteresis:THM].hysteresis.u_y_m", lower: 0.005, upper: 0.04, scale: log}
  - {name: u_B, path: "isolation.bearings[group=hysteresis:THM].hysteresis.u_B_m", lower: 0.04, upper: 0.16, scale: log}
  - {name: s_k0, path: "*isolation.bearings[*].hysteresis.k0_N_per_m", lower: 0.42, upper: 2.2, scale: log}
  - {name: s_k1, path: "*isolation.bearings[*].hysteresis.k1_N_per_m", lower: 0.36, upper: 2.1, scale: log}
  - {name: s_k2, path: "*isolation.bearings[*].hysteresis.k2_N_per_m", lower: 0.22, upper: 2.4, scale: log}
  - {name: s_F, path: "*isolation.bearings[group=friction].friction.friction_force_N", lower: 0.31, upper: 3.1, scale: log}
  - {name: u0, path: test.initial_displacement, lower: 0.05, upper: 0.2, per_test: true}
options:
  seed: 1
  superstructure: rigid
  # The centre-of-mass acceleration of the building (all floors' accelerometers combined
  # with the floor masses) is the isolation force over the total mass: the objective of
  # stage1_params.yaml, which keeps a rigid model unbiased on a flexible building's release.
  channels: centre_of_mass
  # Y sensors out of the combination and the combined rotation out of the objective, as in
  # stage1_params.yaml (a release along x of this symmetric layout hardly turns the building).
  weights: {"07": 0.0, "08": 0.0, "13": 0.0, cm_rz: 0.0}
  lowpass_hz: 2.0
  skip_s: 0.0
  # Fit (and simulate) the first 10 s of each record: the building is at rest ~9 s after
  # the release.
  fit_window_s: 10.0
  # Coarse to fine: CMA-ES on the first 2 s (about one isolation cycle), then
  # Levenberg-Marquardt on 2 s, 4 s and on the 10 s window (stage1_params.yaml explains
  # why a 10 s window searched directly has many minima).  On 1.5 s the refinement crawled
  # along the u0-k2 valley (J down 2-3 % per iteration, 8e-5 after 10 iterations, start 0
  # of scripts/bench_stage1_bearings.py); on 2 s it reached the truth's J in 6-7.
  window_schedule_s: [2.0, 4.0]
  # Fixed step > 0: the Newmark scheme (drakeiso.newmark) at newmark_step_s = 1 ms for the
  # search and the refinement alike (one integrator: the batched diagrams are built once).
  step_s: 0.005
  scheme: newmark
  newmark_step_s: 0.001
  # One 2 s candidate of five tests costs ~0.4 s of one core with 25 bearings per copy
  # (about 3x the lumped device), so CMA-ES only has to bring the start into the basin:
  # 20 generations of 12 at sigma0 0.15 of each range, no IPOP restart.  Measured on the
  # starts of scripts/bench_stage1_bearings.py: with 10 generations at sigma0 0.1, start 1
  # (u_B 22 % above the truth, above three of the five release amplitudes) ended in the
  # valley where u_B stays above the releases and k2 runs to its bound (f2 -53 %,
  # u0 -9..-12 %, J 1e-3); with 30 at sigma0 0.25 start 0 ended in the u0-f2 valley
  # (u0 +17..25 %, f2 -30 %, J 8e-5 on 2 s); with these settings both reached the truth's J.
  popsize: 12
  sigma0: 0.15
  tol_x: 1.0e-2
  restarts: 0
  max_evaluations: 240
  # Levenberg-Marquardt (a forward-difference Jacobian of n = 11 candidates, then up to
  # three batches of 5 damped steps per iteration) on each window, until an accepted step
  # gains less than 1 % of J.  On these noise-free data J at the truth is the integration
  # error of the 1 ms fit against the 0.1 ms data (3e-7 on the 10 s window), and a
  # converged window rejects every further step at growing damping (each rejected
  # iteration costing 26 simulations of five tests): measured from start 0, the 10 s
  # window went 1.33e-7 -> 1.08e-7 -> 1.079e-7 in two iterations and then spent four more
  # (2.5 min) rejecting steps.  On noisy data use 1e-5 (stage1_params.yaml): with N ~ 200
  # effectively independent residuals a one-standard-error change of a parameter changes
  # J by ~J/N, so a 1 % gain can still be more than a standard error away.
  polish_iterations: 10
  polish_tol: 1.0e-2
  # No error-controlled refinement: the continuous per-bearing diagram needed ~10^5
  # derivative evaluations for 0.3 s of a release (docs/benchmarks.md, "Where the time goes").
  final_accuracy: 0.0

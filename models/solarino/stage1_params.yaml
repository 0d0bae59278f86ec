# Stage 1 of seed 000 (Section 2): rigid superstructure, lumped THM + CCFM isolation device,
# one shared parameter set for all release tests plus one u0 per test.  Bounds bracket
# Table 1 by a factor of about 2.  Starting point: the model file's values (u0: the
# dataset's nominal release amplitudes) unless a parameter gives `initial`.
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
  # The rigid model cannot follow the post-release burst of the flexible superstructure
  # (first fixed-base mode 4.5 Hz, ~0.12 damping): simulated and measured signals are both
  # low-passed at 2 Hz (zero-phase, 4th order: the 4.5 Hz burst is attenuated ~650x, the
  # 0.4-0.6 Hz isolation response untouched), so the burst does not bias the fit.
  lowpass_hz: 2.0
  # ... and the first 0.5 s are left out: at the release the base slab alone takes the
  # isolation force (first sample 3.3x the rigid-model value), and the zero-phase filter
  # anchors its edge padding on that sample, so the filtered burst reaches ~0.3 s in; the
  # 4.5 Hz mode itself decays by 1/e in 1/(ζω) = 0.3 s.
  skip_s: 0.5
  # The building is at rest again ~9 s after the release: fit (and simulate) 10 s.
  fit_window_s: 10.0
  # Coarse to fine: CMA-ES on the first 3 s (about one isolation cycle after the skipped
  # 0.5 s, so a 10 % frequency error costs a tenth of a period, not half of one), then
  # Levenberg-Marquardt on 6 s and on the 10 s window.  Searched directly on 10 s from 10 %
  # off, LM stalled at J = 3.0 and CMA-ES (791 evaluations) ended 6 % off; LM alone on a
  # 2.5 s window from the same start came within 0.6 % in 43 s.
  window_schedule_s: [3.0, 6.0]
  # Y channels: a rigid building released along x does not turn in this model (08, 13 are
  # zero); sensor 07 is turned from Y (tests 1-5) to X (tests 6-8) between tests, and one
  # model file holds one orientation: leave these three out of stage 1.
  weights: {"07": 0.0, "08": 0.0, "13": 0.0}
  # Fixed RK3 step of the search (= the 200 Hz sample interval); the integration error
  # at the truth is NRMSE ~1.5e-3, well below a 2 % parameter error.
  step_s: 0.005
  # Candidates share one batched diagram per worker, so a generation of 20 costs little
  # more than one of 10 (2 workers).
  popsize: 20
  sigma0: 0.25
  # CMA-ES only has to find the basin (LM on the 3 s window converges from 10 % off):
  # stop when its steps are below 1 % of every range
  tol_x: 1.0e-2
  restarts: 1
  # Levenberg-Marquardt on the residuals from the best CMA-ES point (a sum of squares:
  # converges in a few iterations where the evolution strategy crawls)
  polish_iterations: 10
  # ... and on the final 10 s window error-controlled (the data's own accuracy): the
  # estimates hardly change, but the standard errors do — at the fixed step the forward
  # differences see the discretised stick-slip and came out ~3x too small (2 % noise:
  # errors up to 48 SE at 5 ms, up to 7 SE error-controlled)
  final_accuracy: 1.0e-6
  max_evaluations: 3000

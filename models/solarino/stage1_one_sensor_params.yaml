# Stage 1 of Oliveto et al. (2017), Section 2, on ONE base accelerometer (sensor 01, x):
# rigid superstructure, lumped THM + CCFM isolation device, one shared parameter set for
# all release tests plus one u0 per test.  As models/solarino/stage1_params.yaml, but the
# objective compares the sensor's own channel (channels: sensors): the centre-of-mass
# combination needs an accelerometer on every floor.  With a rigid superstructure released
# along x the base sensor's x acceleration is the isolation force over the total mass, the
# same signal the combination gives.  Bounds bracket Table 1 by a factor of about 2.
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
  channels: sensors
  lowpass_hz: 2.0
  skip_s: 0.0
  # 2 s before both records ahead of the 2 Hz low-pass: rest in the simulation, the
  # recorded hold in the data where the manifest has a release_time_s; the recorder's
  # anti-alias filter smooths the step at the release, and with the record's odd extension
  # that first sample set the low-passed start (IdentifyOptions.rest_before_s).  The
  # simulated sample at the release is read as the step's midpoint, as an anti-aliased
  # record holds it (release_sample: midpoint, the default; use instant for records
  # sampled without a filter, such as drakeiso's own simulate output).
  rest_before_s: 2.0
  release_sample: midpoint
  fit_window_s: 10.0
  window_schedule_s: [3.0, 6.0]
  step_s: 0.005
  popsize: 20
  sigma0: 0.25
  tol_x: 1.0e-2
  # One CMA-ES run: on OpenSees-made clean data an IPOP restart from the first run's optimum
  # spent ~1000 evaluations without improving it.
  restarts: 0
  polish_iterations: 40
  polish_tol: 1.0e-5
  polish_step_s: 0.002
  # No error-controlled RK3 refinement: the refinement integrates with the Newmark scheme
  # at 1 ms (options.scheme auto), and RK3 at 1e-6 took ~40 s per iteration.
  final_accuracy: 0.0
  max_evaluations: 3000

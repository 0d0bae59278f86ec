"""Linear SDOF with Coulomb friction (CCFM / LCFM) against the closed-form stick–slip solution.

Undamped oscillator m ü + k u + F sgn(u̇) = 0 released from u0 at rest: each half cycle
lasts π/ω and the peak amplitude drops by exactly 2F/k (4F/k per cycle); the mass sticks at
the first peak with |u| ≤ F/k.
"""
from __future__ import annotations

import numpy as np
import pytest

from drakeiso.simulate import Excitation, Runner

from conftest import accurate_config

MASS = 1.0  # kg, unit-scaled (see test_sdof.test_step_count_does_not_depend_on_unit_scale)
F_ISO = 0.5
K = MASS * (2 * np.pi * F_ISO) ** 2
F_FRIC = K * 0.005  # F/k = 5 mm
U0 = 0.1023  # peaks 0.1023, −0.0923, ..., +0.0123 (n = 9), then sticks at −0.0023 (n = 10)

FRICTION_YAML = """
name: coulomb-sdof
floors:
  - {{name: base, mass_kg: {m}, rotational_inertia_kg_m2: 20.0}}
superstructure: {{model: flexible, dofs: [x]}}
isolation:
  bearings:
    - name: slider
      position_m: [0.0, 0.0]
      hysteresis: {{model: linear, k0_N_per_m: {k!r}}}
      friction: {friction}
sensors:
  - {{name: A, floor: base, position_m: [0.0, 0.0], direction: [1, 0]}}
"""


def peaks(t, x, floor=0.0):
    """Local extrema of x with |x| > floor (at least 0.25 s apart), parabola-refined."""
    out_t, out_x = [], []
    for i in range(1, len(x) - 1):
        if (x[i] - x[i - 1]) * (x[i + 1] - x[i]) < 0 and abs(x[i]) > floor and (
                not out_t or t[i] - out_t[-1] > 0.25):
            y0, y1, y2 = x[i - 1], x[i], x[i + 1]
            den = y0 - 2 * y1 + y2
            s = 0.5 * (y0 - y2) / den if den != 0 else 0.0
            out_t.append(t[i] + s * (t[1] - t[0]))
            out_x.append(y1 - 0.25 * (y0 - y2) * s)
    return np.array(out_t), np.array(out_x)


REFERENCE = accurate_config(1e-9, scheme="runge_kutta5")
"""Integrator of the CCFM records: Drake's error-controlled RK5 at accuracy 1e-9, on the
continuous diagram.  Convergence check on the 31 s record against RK5 at 1e-10: base
displacement within 1.1e-7 m while sliding and 3.5e-7 m while stuck (RK3 at 1e-8: 2.0e-7 and
2.4e-7 m, with 2.1× the derivative evaluations: 204 000 against 95 000), and every quantity
the tests below assert on within 0.005 of its tolerance of the 1e-10 value (drift 0.040 of
its bound against 0.044)."""


def _ccfm_run(tmp_path_factory, duration_s: float):
    from conftest import write_model
    model = write_model(tmp_path_factory.mktemp("ccfm"), FRICTION_YAML.format(
        m=MASS, k=K, friction=f"{{model: CCFM, friction_force_N: {F_FRIC!r}, "
                              f"stick_stiffness_N_per_m: {1e3 * K!r}}}"))
    runner = Runner(model, Excitation.release(U0), REFERENCE)
    res = runner.run(duration_s, output_dt_s=0.002)
    x = res.base_displacement_m(runner.building.layout)[:, 0]
    return model, res, x


@pytest.fixture(scope="module")
def ccfm_run(tmp_path_factory):
    """The release followed through the ten sliding half cycles (1 s each) and 20 s stuck."""
    return _ccfm_run(tmp_path_factory, 31.0)


@pytest.fixture(scope="module")
def ccfm_sliding_run(tmp_path_factory):
    """The first 11 s of the same release: the ten sliding half cycles and the stop (the
    stuck interval, where the undamped stick spring rings, costs most of the 31 s run)."""
    return _ccfm_run(tmp_path_factory, 11.0)


@pytest.mark.integration
def test_ccfm_amplitude_decays_by_4F_over_k_per_cycle(ccfm_sliding_run):
    _, res, x = ccfm_sliding_run
    t = res.time_s
    moving = t < 10.5  # 10 half periods of 1 s, then stuck
    tp, xp = peaks(t[moving], x[moving], floor=F_FRIC / K)
    amp = np.r_[U0, np.abs(xp)]
    n = np.arange(len(amp))
    # exact: |u_n| = u0 − 2nF/k as long as the mass keeps sliding
    expected = U0 - 2 * n * F_FRIC / K
    assert len(amp) >= 10, amp
    drop_per_cycle = amp[:-2] - amp[2:]
    err = np.max(np.abs(drop_per_cycle - 4 * F_FRIC / K)) / (4 * F_FRIC / K)
    assert err < 1e-3, f"per-cycle decrement error {err:.2e} of 4F/k"
    np.testing.assert_allclose(amp[:10], expected[:10], rtol=0, atol=1e-3 * 4 * F_FRIC / K)
    # half period π/ω (friction does not change it)
    # (peak times from a parabola through samples 2 ms apart: ±5 ms near the stop)
    np.testing.assert_allclose(np.diff(tp[:9]), 1.0 / (2 * F_ISO), atol=5e-3)
    assert np.all(np.sign(xp[:9]) == (-1.0) ** np.arange(1, 10))


@pytest.mark.integration
def test_ccfm_sticks_inside_band_without_drift(ccfm_run):
    model, res, x = ccfm_run
    t = res.time_s
    u_stop_exact = U0 - 20 * F_FRIC / K  # after 10 half cycles, sign (+1)^10
    stuck = t > 11.0
    assert np.all(np.abs(x[stuck]) <= F_FRIC / K)
    assert x[stuck][0] == pytest.approx(u_stop_exact, abs=1e-3 * 4 * F_FRIC / K)
    ks = model.bearings[0].friction.k_stick_N_per_m
    # 20 s stuck: no creep.  The slider's slip p = d + f/k_s (f: friction force on the base)
    # must not move at all while sticking
    ff = res.bearing_force_N["friction"][stuck, 0, 0]
    slip = x[stuck] + ff / ks
    assert np.ptp(slip) < 1e-9, f"slip drift {np.ptp(slip):.3e} m"
    # the base itself: its mean does not move (first vs last 2 s of the stuck interval)
    first = x[(t > 11.0) & (t < 13.0)].mean()
    last = x[t > 29.0].mean()
    assert abs(last - first) < 1e-9 + 0.05 * 2 * F_FRIC / ks, f"drift {last - first:.3e} m"
    # the regularised stick branch allows at most a ±F/k_s wobble
    assert np.ptp(x[stuck]) < 2 * F_FRIC / ks, f"wobble {np.ptp(x[stuck]):.3e} m"
    # the friction force holds the spring (to the wobble's inertia force)
    fk = res.bearing_force_N["hysteretic"][stuck, 0, 0]
    assert np.max(np.abs(ff + fk)) < F_FRIC


@pytest.mark.integration
def test_ccfm_friction_force_is_constant_while_sliding(ccfm_sliding_run):
    _, res, x = ccfm_sliding_run
    v = res.plant_state[:, 1]
    ff = res.bearing_force_N["friction"][:, 0, 0]
    sliding = (np.abs(v) > 1e-2) & (res.time_s < 10.0)
    np.testing.assert_allclose(ff[sliding], -F_FRIC * np.sign(v[sliding]), rtol=1e-9)


@pytest.mark.integration
def test_lcfm_friction_force_grows_with_displacement(model_writer):
    F0, kr = K * 0.004, K * 0.05
    model = model_writer(FRICTION_YAML.format(
        m=MASS, k=K, friction=f"{{model: LCFM, friction_force_N: {F0!r}, slope_N_per_m: {kr!r}}}"))
    runner = Runner(model, Excitation.release(0.12), accurate_config(1e-8))
    res = runner.run(4.0, output_dt_s=0.002)
    x = res.base_displacement_m(runner.building.layout)[:, 0]
    v = res.plant_state[:, 1]
    ff = res.bearing_force_N["friction"][:, 0, 0]
    sliding = np.abs(v) > 1e-2
    assert sliding.sum() > 1000
    np.testing.assert_allclose(ff[sliding], -(F0 + kr * np.abs(x[sliding])) * np.sign(v[sliding]),
                               rtol=1e-6)
    # the release itself: the first half cycle obeys m ü + k u − (F0 + k_r|u|)... amplitude
    # reference from the exact first integral over u ∈ [u1, u0] (u > 0, u̇ < 0, so friction is +):
    # ½k(u0² − u1²) = F0(u0 − u1) + ½k_r(u0² − u1²)  →  u1 from the energy balance
    u0 = 0.12
    # with u1 < 0 past zero: work of friction = F0(u0 − u1) + ½k_r(u0² + u1²)
    roots = np.roots([0.5 * K + 0.5 * kr, -F0, 0.5 * kr * u0 ** 2 + F0 * u0 - 0.5 * K * u0 ** 2])
    u1 = roots[roots < 0][0]
    _, xp = peaks(res.time_s, x, floor=0.01)
    assert xp[0] == pytest.approx(u1, rel=1e-4)

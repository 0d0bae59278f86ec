"""Issue 6 acceptance checks: FPS bearings (drakeiso.bearings.fps) on Example 1 of
Almazán & De la Llera (2002): rigid block, B = H = 1 m, m = 1000 kg, R = 1 m, two FPS at ±B,
initial CM velocity 2 m/s.  Exact values (REFERENCE.md): LDM peak 0.6051 m, period 2.060 s;
SDM 0.6386 m, 2.006 s."""
from __future__ import annotations

import dataclasses as dc
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import SimulatorConfig

from drakeiso.bearings.fps import fps_history, uplift_intervals
from drakeiso.errors import InputError
from drakeiso.io.model_file import load_model
from drakeiso.reference.fps_augmented import (RigidBlockFPS, normal_forces_closed_form,
                                              normal_forces_closed_form_sdm, simulate_reference)
from drakeiso.simulate import Excitation, Runner

MODELS = Path(__file__).resolve().parents[1] / "models" / "almazan_example1"
G = 9.81
W = 1000.0 * G
R = 1.0
FINE = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-5, max_step_size=0.01,
                       use_error_control=True, publish_every_time_step=False)
REST = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-5, max_step_size=2e-3,
                      use_error_control=True, publish_every_time_step=False)
COARSE = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-4, max_step_size=0.01,
                         use_error_control=True, publish_every_time_step=False)


def model(kind="ldm", mu=None):
    m = load_model(MODELS / f"almazan_example1_{kind}.yaml")
    if mu is not None:
        m = m.with_changes(bearings=[dc.replace(b, fps=dc.replace(b.fps, mu=mu)) for b in m.bearings])
    return m


def run(m, duration, config=FINE, excitation=None):
    r = Runner(m, excitation or Excitation.impulse((2.0, 0.0)), config)
    res = r.run(duration, 0.005)
    b = r.building
    qi, vi, nq = b.layout.base.q_index, b.layout.base.v_index, b.layout.nq
    s = res.plant_state
    out = dict(res=res, t=res.time_s, x=s[:, qi["x"]], z=s[:, qi["z"]], th=s[:, qi["ry"]],
               vx=s[:, nq + vi["x"]], vz=s[:, nq + vi["z"]])
    out.update(fps_history(b, res))
    return out


def peak_and_period(t, x):
    i = int(np.argmax(x))
    y0, y1, y2 = x[i - 1], x[i], x[i + 1]
    peak = y1 - 0.25 * (y0 - y2) ** 2 / (y0 - 2 * y1 + y2)
    j = np.where((x[:-1] < 0) & (x[1:] >= 0))[0]
    return peak, float((t[j] - x[j] * (t[j + 1] - t[j]) / (x[j + 1] - x[j]))[0])


def block(kind, mu=0.0):
    return RigidBlockFPS(1000.0, None, 1.0, 1.0, R, mu, model=kind.upper(), gravity_m_s2=G)


@pytest.fixture(scope="module")
def ldm():
    return run(model("ldm"), 2.2)


@pytest.fixture(scope="module")
def sdm():
    return run(model("sdm"), 2.2)


def test_ldm_peak_period_rotation_constraint(ldm):
    peak, period = peak_and_period(ldm["t"], ldm["x"])
    assert peak == pytest.approx(0.6051, rel=3e-3)
    assert period == pytest.approx(2.060, rel=3e-3)
    assert np.max(np.abs(ldm["th"])) < 1e-4
    assert np.max(np.abs(ldm["delta"])) < 1e-4 * R  # constraint error of the compliant law


def test_sdm_peak_period_rotation(sdm):
    peak, period = peak_and_period(sdm["t"], sdm["x"])
    assert peak == pytest.approx(0.6386, rel=3e-3)
    assert period == pytest.approx(2.006, rel=3e-3)
    assert np.max(np.abs(sdm["th"])) < 1e-4
    assert np.max(np.abs(sdm["delta"])) < 1e-4 * R


def test_ldm_normal_forces_eq_a8(ldm):
    v = np.hypot(ldm["vx"], ldm["vz"])
    N1, N2 = normal_forces_closed_form(block("ldm"), ldm["x"], v)
    assert np.max(np.abs(ldm["N"][:, 0] - N1)) < 5e-3 * W
    assert np.max(np.abs(ldm["N"][:, 1] - N2)) < 5e-3 * W
    Nt = ldm["N"].sum(axis=1) / W
    assert np.max(np.abs(Nt - (np.sqrt(1 - (ldm["x"] / R) ** 2) + v ** 2 / (G * R)))) < 5e-3
    assert Nt[0] == pytest.approx(1.4077, abs=1e-3)  # the equilibrium hook carries m·v²/R at t = 0
    assert uplift_intervals(ldm["t"], ldm["N"]) == [[], []]


def test_sdm_normal_forces_eq_a9(sdm):
    N1, N2 = normal_forces_closed_form_sdm(block("sdm"), sdm["x"])
    assert np.max(np.abs(sdm["N"] - np.c_[N1, N2])) < 5e-3 * W
    assert np.max(np.abs(sdm["N"].sum(axis=1) / W - 1.0)) < 5e-3


def test_energy_balance_without_friction(ldm, sdm):
    for r in (ldm, sdm):
        assert r["res"].energy_balance_error < 5e-3




def reference_mu(duration, dt_out_s=0.005, v_eps_m_s=1e-3, dt_s=5e-4):
    """The paper's augmented formulation, resolved: RK4 at dt_s with the sliding direction
    regularised over v_eps (the explicit step is stable while the block sticks only for
    dt < 2.8·v_eps/(μg); dt = 5 ms with v_eps = 0.1 mm/s is unstable).  Within a few v_eps of
    zero velocity the reference's friction is viscous, not Coulomb: a smaller v_eps sharpens
    its reversals and stops."""
    b = dc.replace(block("ldm", 0.07), v_eps_m_s=v_eps_m_s)
    ref = simulate_reference(b, duration, dt_s, v0_m_s=(2.0, 0.0))
    k = int(round(dt_out_s / dt_s))
    return ref.q[::k, 0], ref.normal_forces_N[::k], ref.qdot[::k, 0]


def reversals(t, v, v_min=1e-4):
    """Times (s) where the velocity v (m/s) changes sign (ignoring |v| < v_min at rest)."""
    i = np.where((np.sign(v[1:]) != np.sign(v[:-1])) & (np.maximum(np.abs(v[1:]), np.abs(v[:-1])) > v_min))[0]
    return t[i + 1]


def assert_matches_reference(d, duration, window_s=0.02, near_tol=0.10, **reference):
    """x within 1 % of its peak everywhere; N within 1 % of its peak except for ``window_s``
    after each velocity reversal, and within ``near_tol`` there.

    At a reversal the friction force flips (μN → −μN in a few µs of stick), and with it the
    friction moment about the block's CM: N1 and N2 JUMP by ≈ 2μW·H/(2B) = 10 % of the peak
    of N.  A discontinuous exact solution cannot be compared pointwise at the jump, and the
    compliant normal law (Drake) needs a few of its time constants to settle after it while
    the regularised reference switches within v_eps/|ẍ|.  The window shrinks as the normal
    law stiffens (measured: 20 ms at the default k_n, ≤ 3 ms at 30×) — see
    test_friction_normal_forces_converge_to_constraint."""
    x_ref, N_ref, v_ref = reference_mu(duration, d["t"][1] - d["t"][0], **reference)
    assert np.max(np.abs(d["x"] - x_ref)) < 0.01 * np.max(np.abs(x_ref))
    dN = np.max(np.abs(d["N"] - N_ref), axis=1)
    rev = np.concatenate([reversals(d["t"], v_ref), reversals(d["t"], d["vx"])])
    near = np.any((d["t"][:, None] >= rev[None, :] - 0.0011) & (d["t"][:, None] <= rev[None, :] + window_s), axis=1)
    assert np.max(dN[~near]) < 0.01 * np.max(N_ref)
    assert np.max(dN) < near_tol * np.max(N_ref)
    assert np.mean(near) < 0.05


@pytest.fixture(scope="module")
def ldm_mu_short():
    return run(model("ldm", mu=0.07), 1.2, COARSE)


def test_friction_first_reversal_matches_reference(ldm_mu_short):
    """Sliding out, reversal (stick–slip event), sliding back: cheap version of the 10 s check."""
    assert_matches_reference(ldm_mu_short, 1.2)
    assert ldm_mu_short["res"].energy_balance_error < 5e-3


@pytest.fixture(scope="module")
def ldm_mu():
    return run(model("ldm", mu=0.07), 10.0, COARSE)


@pytest.mark.slow
def test_friction_matches_reference_and_sticks(ldm_mu):
    d = ldm_mu
    assert_matches_reference(d, 10.0)
    # at rest inside |x| <= μR, and really stuck (no creep) over the last 2 s
    last = d["t"] > 8.0
    assert np.all(np.abs(d["x"][last]) <= 0.07 * R * 1.001)
    assert np.ptp(d["x"][last]) < 1e-5
    assert np.all(np.abs(d["vx"][last]) < 1e-3)


@pytest.mark.slow
def test_friction_normal_forces_converge_to_constraint():
    """The compliant normal law converges to the exact constraint reaction: with
    k_n = 30× the default (6e5·W_i/R, static penetration 1.7e-6·R), ζ_n = 0.7 and RK3 at
    accuracy 3e-6, against the reference at v_eps = 0.2 mm/s, dt = 0.2 ms, over 10 s at 1 ms
    outputs: x within 1 % and N within 1 % of their peaks at every output time except ≤ 3 ms
    after each velocity reversal or stop (the jump of N there: see assert_matches_reference),
    and within 3.5 % there.  Measured: x 0.43 %; N above 1 % at 8 one-millisecond samples,
    all ≤ 2 ms after the five friction jumps (0.475, 1.492, 2.501, 3.504, 4.505 s), ≤ 3.1 %.
    At the default k_n the same holds outside 20 ms windows (test above); at accuracy 1e-5 an
    integrator error of 1.04 % appeared once at 4.423 s, mid-slide."""
    m = model("ldm", mu=0.07)
    m = m.with_changes(bearings=[dc.replace(b, fps=dc.replace(b.fps, normal_stiffness_N_per_m=30 * 2.0e4 * W / 2,
                                                                normal_damping_ratio=0.7)) for b in m.bearings])
    r = Runner(m, Excitation.impulse((2.0, 0.0)), SimulatorConfig(
        integration_scheme="runge_kutta3", accuracy=3e-6, max_step_size=0.01, use_error_control=True,
        publish_every_time_step=False))
    res = r.run(10.0, 0.001)
    b = r.building
    qi, vi, nq = b.layout.base.q_index, b.layout.base.v_index, b.layout.nq
    d = dict(t=res.time_s, x=res.plant_state[:, qi["x"]], vx=res.plant_state[:, nq + vi["x"]])
    d.update(fps_history(b, res))
    assert_matches_reference(d, 10.0, window_s=0.003, near_tol=0.035, v_eps_m_s=2e-4, dt_s=2e-4)
    assert res.energy_balance_error < 5e-3


@pytest.mark.slow
def test_energy_balance_with_friction(ldm_mu):
    res = ldm_mu["res"]
    assert res.energy_balance_error < 5e-3
    e = res.energy_J
    # what is not left as pendulum energy at rest was dissipated by friction
    assert e["fps_dissipated"][-1] == pytest.approx(e["kinetic"][0] - e["potential"][-1], rel=5e-3)


def test_at_rest_stays_at_rest():
    """At rest on the bearings (static equilibrium from set_equilibrium).  Max step 2 ms keeps
    RK3 inside its stability region for the stiff normal and stick modes (|λ| ≲ 1000 1/s):
    with 10 ms steps error control lets them grow to its tolerance (1.4e-8 m drift)."""
    d = run(model("ldm", mu=0.07), 1.0, REST, Excitation("free"))
    assert np.max(np.abs(d["x"])) < 1e-9
    assert np.max(np.abs(d["z"] - d["z"][0])) < 1e-9
    assert np.allclose(d["N"], W / 2, rtol=1e-6)


def _write(tmp_path, positions, radius=1.0, mu=0.0):
    text = (MODELS / "almazan_example1_ldm.yaml").read_text()
    text = text.replace("position_m: [-1.0, 0.0]", f"position_m: [{positions[0]}, 0.0]")
    text = text.replace("position_m: [1.0, 0.0]", f"position_m: [{positions[1]}, 0.0]")
    text = text.replace("radius_m: 1.0, mu: 0.0", f"radius_m: {radius}, mu: {mu}")
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("kw,field", [
    (dict(radius=0.0), "isolation.bearings[0].fps.radius_m"),
    (dict(radius=-1.0), "isolation.bearings[0].fps.radius_m"),
    (dict(mu=-0.1), "isolation.bearings[0].fps.mu"),
])
def test_bad_fps_parameters(tmp_path, kw, field):
    p = _write(tmp_path, (-1.0, 1.0), **kw)
    with pytest.raises(InputError) as e:
        load_model(p)
    assert e.value.field == field and e.value.file == str(p)


def test_bearings_that_do_not_carry_the_weight(tmp_path):
    p = _write(tmp_path, (2.0, 5.0))  # both on one side of the CM: bearing 1 in tension
    with pytest.raises(InputError) as e:
        load_model(p)
    assert e.value.field == "isolation.bearings[1].position_m" or e.value.field == "isolation.bearings[0].position_m"
    assert "tension" in str(e.value) and str(p) in str(e.value)

"""Linear single-floor models against closed-form solutions.

(a) damped free vibration after a release, (b) harmonic ground motion from rest (transient +
steady state, relative displacement and ABSOLUTE acceleration), (c) an eccentric two-bearing
layout against the exact linear 3-DOF (x, y, θ) solution by the matrix exponential.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from drakeiso.simulate import Excitation, Runner, simulate

from conftest import accurate_config

MASS = 1.0e5  # kg
F_ISO = 0.5  # Hz
K_ISO = MASS * (2 * np.pi * F_ISO) ** 2  # N/m
ZETA = 0.05

SDOF_YAML = f"""
name: sdof
floors:
  - {{name: base, mass_kg: {MASS}, rotational_inertia_kg_m2: 2.0e6}}
superstructure: {{model: flexible, dofs: [x]}}
isolation:
  lumped:
    hysteresis: {{model: linear, k0_N_per_m: {K_ISO!r}}}
    viscous_damping_ratio: {ZETA}
sensors:
  - {{name: A, floor: base, position_m: [0.0, 0.0], direction: [1, 0]}}
"""


def rel_err(x, ref):
    return float(np.max(np.abs(np.asarray(x) - ref)) / np.max(np.abs(ref)))


@pytest.fixture
def sdof(model_writer):
    return model_writer(SDOF_YAML)


def test_sdof_model_resolves_linear_law(sdof):
    b = sdof.bearings[0]
    assert b.hysteresis.model == "linear" and b.hysteresis.k0 == pytest.approx(K_ISO)
    assert b.viscous_N_s_per_m == pytest.approx(2 * ZETA * np.sqrt(K_ISO * MASS), rel=1e-12)


def test_release_matches_damped_free_vibration(sdof):
    u0 = 0.1
    res = simulate(sdof, Excitation.release(u0), 12.0, output_dt_s=0.01, config=accurate_config(1e-9))
    t = res.time_s
    wn = 2 * np.pi * F_ISO
    wd = wn * np.sqrt(1 - ZETA ** 2)
    e = np.exp(-ZETA * wn * t)
    u = u0 * e * (np.cos(wd * t) + ZETA * wn / wd * np.sin(wd * t))
    v = -u0 * wn ** 2 / wd * e * np.sin(wd * t)
    c = 2 * ZETA * wn * MASS
    a = -(K_ISO * u + c * v) / MASS
    x = res.base_displacement_m(Runner(sdof, Excitation.release(u0)).building.layout)[:, 0]
    assert rel_err(x, u) < 1e-4, rel_err(x, u)
    acc = res.sensor_accelerations_m_s2[:, 0]
    assert rel_err(acc, a) < 1e-4, rel_err(acc, a)
    assert acc[0] == pytest.approx(-K_ISO * u0 / MASS, rel=1e-9)
    # bearing force output: the force ON the base is −k u − c u̇
    f = res.bearing_force_N["hysteretic"][:, 0, 0] + res.bearing_force_N["viscous"][:, 0, 0]
    assert rel_err(f, MASS * a) < 1e-4


def harmonic_solution(A, Om, wn, zeta, t):
    """u'' + 2ζωu' + ω²u = −A sin Ωt, u(0) = u'(0) = 0: (u, u', absolute acceleration)."""
    D = (wn ** 2 - Om ** 2) ** 2 + (2 * zeta * wn * Om) ** 2
    C = -A * (wn ** 2 - Om ** 2) / D
    Dc = A * 2 * zeta * wn * Om / D
    wd = wn * np.sqrt(1 - zeta ** 2)
    a = -Dc
    b = (zeta * wn * a - Om * C) / wd
    e = np.exp(-zeta * wn * t)
    u = C * np.sin(Om * t) + Dc * np.cos(Om * t) + e * (a * np.cos(wd * t) + b * np.sin(wd * t))
    ud = (C * Om * np.cos(Om * t) - Dc * Om * np.sin(Om * t)
          + e * ((-zeta * wn * a + wd * b) * np.cos(wd * t) + (-zeta * wn * b - wd * a) * np.sin(wd * t)))
    acc_abs = -2 * zeta * wn * ud - wn ** 2 * u  # ü + a_g
    return u, ud, acc_abs


@pytest.mark.parametrize("f_ratio", [0.7, 1.0, 1.6])
def test_harmonic_ground_motion_full_solution(sdof, f_ratio):
    A = 1.5  # m/s²
    Om = 2 * np.pi * F_ISO * f_ratio
    dt = 5e-4  # FOH of the sine: interpolation error ≤ A(Ωdt)²/8 ≈ 2e-6·A
    tg = np.arange(0.0, 12.0 + dt / 2, dt)
    ex = Excitation.ground_motion(tg, A * np.sin(Om * tg))
    runner = Runner(sdof, ex, accurate_config(1e-9))
    res = runner.run(12.0, output_dt_s=0.01)
    t = res.time_s
    u, _, acc = harmonic_solution(A, Om, 2 * np.pi * F_ISO, ZETA, t)
    x = res.base_displacement_m(runner.building.layout)[:, 0]
    assert rel_err(x, u) < 1e-4, rel_err(x, u)
    a_sens = res.sensor_accelerations_m_s2[:, 0]
    assert rel_err(a_sens, acc) < 1e-4, rel_err(a_sens, acc)
    np.testing.assert_allclose(res.ground_acceleration_m_s2[:, 0], A * np.sin(Om * t), atol=1e-5 * A)


# ---------------------------------------------------------------------------------- (c)
ECC = dict(m=2.0e5, I=4.0e6, b=6.0, k1=3.0e6, k2=1.0e6, c1=4.0e4, c2=2.0e4)

ECC_YAML = """
name: eccentric
floors:
  - {{name: base, mass_kg: {m}, rotational_inertia_kg_m2: {I}}}
superstructure: {{model: flexible, dofs: [x, y, rz]}}
isolation:
  bearings:
    - {{name: south, position_m: [0.0, -{b}], hysteresis: {{model: linear, k0_N_per_m: {k1}}}, viscous_N_s_per_m: {c1}}}
    - {{name: north, position_m: [0.0, {b}], hysteresis: {{model: linear, k0_N_per_m: {k2}}}, viscous_N_s_per_m: {c2}}}
sensors:
  - {{name: SE, floor: base, position_m: [8.0, -{b}], direction: [1, 0]}}
  - {{name: NW, floor: base, position_m: [-8.0, {b}], direction: [1, 0]}}
  - {{name: NWy, floor: base, position_m: [-8.0, {b}], direction: [0, 1]}}
"""


def eccentric_reference(t, u0, p=ECC):
    """Exact solution of the linearised 3-DOF system [x, y, θ] by expm."""
    M = np.diag([p["m"], p["m"], p["I"]])
    K = np.zeros((3, 3))
    C = np.zeros((3, 3))
    for (k, c, ry) in ((p["k1"], p["c1"], -p["b"]), (p["k2"], p["c2"], p["b"])):
        T = np.array([[1.0, 0.0, -ry], [0.0, 1.0, 0.0]])  # bearing at (0, ry)
        K += k * T.T @ T
        C += c * T.T @ T
    Minv = np.linalg.inv(M)
    Asys = np.block([[np.zeros((3, 3)), np.eye(3)], [-Minv @ K, -Minv @ C]])
    x0 = np.array([u0, 0, 0, 0, 0, 0.0])
    X = np.array([scipy.linalg.expm(Asys * ti) @ x0 for ti in t])
    acc = (Asys @ X.T).T[:, 3:]
    return X[:, :3], acc


def test_eccentric_layout_torsion_matches_3dof_closed_form(model_writer):
    model = model_writer(ECC_YAML.format(**ECC))
    u0 = 0.05
    runner = Runner(model, Excitation.release(u0), accurate_config(1e-9))
    res = runner.run(8.0, output_dt_s=0.02)
    q_ref, a_ref = eccentric_reference(res.time_s, u0)
    qi = runner.building.layout.base.q_index
    x, th = res.plant_state[:, qi["x"]], res.plant_state[:, qi["rz"]]
    # torsion is excited: stiffness eccentricity e = b(k1 − k2)/(k1 + k2) = 3 m
    assert np.max(np.abs(th)) > 1e-3
    assert rel_err(x, q_ref[:, 0]) < 1e-4, rel_err(x, q_ref[:, 0])
    # θ to 1e-4 of its peak, with the geometric nonlinearity O(θ) of the exact kinematics
    assert rel_err(th, q_ref[:, 2]) < 1e-3, rel_err(th, q_ref[:, 2])
    # accelerometers at opposite plan corners: a_x(P) = ẍ − θ̈·y_P (linearised)
    a_se = a_ref[:, 0] - a_ref[:, 2] * (-ECC["b"])
    a_nw = a_ref[:, 0] - a_ref[:, 2] * ECC["b"]
    s = res.sensor_accelerations_m_s2
    assert rel_err(s[:, 0], a_se) < 1e-3, rel_err(s[:, 0], a_se)
    assert rel_err(s[:, 1], a_nw) < 1e-3, rel_err(s[:, 1], a_nw)
    # t = 0+: θ̈ = −b(k1 − k2)·u0 / I, read from the two corner accelerometers
    th_dd0 = (s[0, 0] - s[0, 1]) / (2 * ECC["b"])
    assert th_dd0 == pytest.approx(-ECC["b"] * (ECC["k1"] - ECC["k2"]) * u0 / ECC["I"], rel=1e-9)
    # the y motion stays second order in θ
    assert np.max(np.abs(res.plant_state[:, qi["y"]])) < 1e-2 * np.max(np.abs(x)) * np.max(np.abs(th))

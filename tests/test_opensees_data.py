"""The OpenSeesPy release-test dataset generator (drakeiso.validation.opensees_data).

Checked against closed forms (linear SDOF release with viscous damping, release ramp,
a damped two-floor flexible building with x–y–rz coupling solved by the matrix exponential),
against drakeiso's own simulator (rigid block on BHM + Coulomb slider along x and, with
circular and uncoupled laws, along a diagonal; the rigid Solarino with an eccentric lumped
device in quarters; the lumped and the 25-bearing Solarino models), and for the measurement chain (pre-release segment, offsets, noise levels,
quiet channels, the dataset drakeiso loads, one-line errors).
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.signal import butter, sosfiltfilt

from drakeiso.errors import InputError
from drakeiso.io.dataset import load_dataset
from drakeiso.validation.peers import nrmse, opensees_available

from conftest import SOLARINO_THM_CCFM, write_model

pytestmark = pytest.mark.skipif(not opensees_available(), reason="openseespy.opensees cannot be imported")

SDOF = """
name: sdof
floors:
  - {name: base, mass_kg: 1.0e5, rotational_inertia_kg_m2: 1.0e6}
superstructure: {model: rigid, dofs: [x]}
isolation:
  bearings:
    - {name: B1, position_m: [0.0, 0.0], hysteresis: {model: linear, k0_N_per_m: 4.0e6}, viscous_N_s_per_m: VISC}
sensors:
  - {name: A, floor: base, position_m: [0.0, 0.0], direction: [1, 0]}
  - {name: B, floor: base, position_m: [3.0, 0.0], direction: [0.6, 0.8]}
"""
M_KG, K_N_M = 1.0e5, 4.0e6


def _sdof(tmp_path, c_N_s_m=4.0e4):
    return write_model(tmp_path, SDOF.replace("VISC", repr(c_N_s_m)))


def _od():
    from drakeiso.validation import opensees_data
    return opensees_data


def sdof_release_m_s2(tau_s, u0_m, c_N_s_m):
    """Closed-form acceleration (m/s²) of m·ẍ + c·ẋ + k·x = 0, x(0) = u0, ẋ(0) = 0 (underdamped)."""
    wn = np.sqrt(K_N_M / M_KG)
    z = c_N_s_m / (2 * np.sqrt(K_N_M * M_KG))
    wd = wn * np.sqrt(1 - z * z)
    e = np.exp(-z * wn * tau_s)
    x = u0_m * e * (np.cos(wd * tau_s) + z / np.sqrt(1 - z * z) * np.sin(wd * tau_s))
    v = -u0_m * wn / np.sqrt(1 - z * z) * e * np.sin(wd * tau_s)
    return -(K_N_M * x + c_N_s_m * v) / M_KG


def test_sdof_release_matches_closed_form(tmp_path):
    """Raw accelerations at every 1 ms step, and the measured channel after the 80 Hz
    anti-alias filter and decimation to 200 Hz against the same chain applied to the closed
    form: both within 1e-4 of the peak (Newmark period error (ω·dt)²/12 = 3e-6)."""
    od = _od()
    model = _sdof(tmp_path)
    c, u0 = 4.0e4, 0.1
    run = od.push_and_release(model, u0, (1.0, 0.0), 3.0, 0.001, 0.5)
    t = run.time_s - run.release_time_s
    exact = np.where(t >= -1e-12, sdof_release_m_s2(np.clip(t, 0, None), u0, c), 0.0)
    a = run.sensor_accelerations_m_s2
    peak = np.max(np.abs(exact))
    assert np.isclose(run.jack_force[0], K_N_M * u0, rtol=1e-9)
    assert np.max(np.abs(a[:, 0] - exact)) < 1e-4 * peak
    assert np.max(np.abs(a[t < 0])) < 1e-9 * peak  # held still before the release
    # sensor B at r = (3, 0) along (0.6, 0.8): no rotation DOF, so 0.6·a_x
    assert np.max(np.abs(a[:, 1] - 0.6 * exact)) < 1e-4 * peak
    tm, ym = od.measure(run.time_s, a[:, :1], 200.0, 80.0, run.release_time_s)
    sos = butter(od.ANTIALIAS_ORDER, 80.0, fs=1000.0, output="sos")
    ref = sosfiltfilt(sos, exact)[::5]
    assert np.isclose(tm[1] - tm[0], 0.005)
    assert np.max(np.abs(ym[:, 0] - ref)) < 1e-4 * peak


def test_release_ramp_matches_closed_form(tmp_path):
    """Undamped SDOF, jack force removed linearly over T_r: x = P(t)/k + B·sin(ω·τ) with
    B = P0/(k·T_r·ω) during the ramp, free vibration after it."""
    od = _od()
    model = _sdof(tmp_path, 0.0)
    u0, Tr = 0.1, 0.4
    run = od.push_and_release(model, u0, (1.0, 0.0), 2.5, 0.001, 0.2, Tr)
    w = np.sqrt(K_N_M / M_KG)
    tau = run.time_s - run.release_time_s
    B = u0 / (Tr * w)
    x_r, v_r = B * np.sin(w * Tr), -u0 / Tr + B * w * np.cos(w * Tr)
    s = tau - Tr
    exact = np.where(tau < 0, 0.0, np.where(tau < Tr, -w ** 2 * B * np.sin(w * tau),
                                              -w ** 2 * (x_r * np.cos(w * s) + v_r / w * np.sin(w * s))))
    a = run.sensor_accelerations_m_s2[:, 0]
    assert np.max(np.abs(a - exact)) < 1e-3 * np.max(np.abs(exact))


FLEX = """
name: two-floor
floors:
  - {name: base, mass_kg: 1.0e5, rotational_inertia_kg_m2: 1.5e6}
  - {name: roof, mass_kg: 0.8e5, rotational_inertia_kg_m2: 1.2e6, elevation_m: 3.0}
superstructure:
  model: flexible
  stiffness_file: stiffness.csv
  dofs: [x, y, rz]
  dof_order: floor_major
  lambda_k: 0.8
  lambda_c: 0.01
isolation:
  bearings:
    - {name: B1, position_m: [-3.0, 1.0], hysteresis: {model: linear, k0_N_per_m: 2.0e6}, viscous_N_s_per_m: 3.0e4}
    - {name: B2, position_m: [3.0, -0.5], hysteresis: {model: linear, k0_N_per_m: 3.0e6}}
sensors:
  - {name: A, floor: base, position_m: [2.0, 1.0], direction: [1, 0]}
  - {name: R, floor: roof, position_m: [2.0, 1.0], direction: [0.6, 0.8]}
"""


def test_flexible_coupled_superstructure_matches_matrix_exponential(tmp_path):
    """λk·K with x–y and x–rz coupling and C = a·K (a = λc·λk², s) plus eccentric linear
    bearings and a viscous one: the OpenSees release against exp(A·t) of the linear state
    equations, to 0.5 % of each channel's peak (dt = 1 ms, top mode ≈ 5 Hz)."""
    od = _od()
    S = np.array([[4.0e7, 0.6e7, 1.0e7], [0.6e7, 3.0e7, -0.8e7], [1.0e7, -0.8e7, 6.0e8]])
    K = np.block([[S, -S], [-S, S]])
    model = write_model(tmp_path, FLEX, stiffness=K)
    u0, d = 0.08, np.array([1.0, 0.5]) / np.hypot(1.0, 0.5)
    run = od.push_and_release(model, u0, d, 2.0, 0.001, 0.1)
    Mm = model.mass_matrix()
    Kt, Ct = model.lambda_k * model.K, model.damping_coefficient() * model.K
    for b in model.bearings:
        r = b.position_m - model.floors[0].com_m
        G = np.zeros((2, 6))
        G[:, :3] = [[1.0, 0.0, -r[1]], [0.0, 1.0, r[0]]]
        Kt = Kt + b.hysteresis.k0 * G.T @ G
        Ct = Ct + b.viscous_N_s_per_m * G.T @ G
    q0 = np.array([u0 * d[0], u0 * d[1], 0.0] * 2)  # free-free K: the roof follows rigidly
    Minv = np.linalg.inv(Mm)
    A = np.block([[np.zeros((6, 6)), np.eye(6)], [-Minv @ Kt, -Minv @ Ct]])
    tau = run.time_s - run.release_time_s
    k_r = int(np.argmin(np.abs(tau)))
    step = expm(A * 0.001)
    x = np.concatenate([q0, np.zeros(6)])
    qdd = []
    for _ in range(len(tau) - k_r):
        qdd.append(-(Minv @ (Kt @ x[:6] + Ct @ x[6:])))
        x = step @ x
    qdd = np.array(qdd)
    exact = np.zeros((len(qdd), 2))
    for j, s in enumerate(model.sensors):
        o = 3 * s.floor
        r = s.position_m - model.floors[s.floor].com_m
        exact[:, j] = ((qdd[:, o] - qdd[:, o + 2] * r[1]) * s.direction[0]
                       + (qdd[:, o + 1] + qdd[:, o + 2] * r[0]) * s.direction[1])
    a = run.sensor_accelerations_m_s2[k_r:]
    for j in range(2):
        assert np.max(np.abs(a[:, j] - exact[:, j])) < 5e-3 * np.max(np.abs(exact[:, j]))
    assert np.max(np.abs(run.sensor_accelerations_m_s2[:k_r])) < 1e-6 * np.max(np.abs(exact))


BLOCK = """
name: block
floors:
  - {name: base, mass_kg: 2.0e5, rotational_inertia_kg_m2: 5.0e6}
superstructure: {model: rigid, dofs: [x]}
isolation:
  lumped:
    hysteresis: {model: BHM, u_y_m: 0.01, f0_Hz: 0.6, f1_Hz: 0.4}
    friction: {model: CCFM, u_d0_m: 0.003}
sensors:
  - {name: A, floor: base, position_m: [0.0, 0.0], direction: [1, 0]}
"""
SAME_SCHEME_NRMSE = 1e-6
"""Limit of the 5 Hz low-passed NRMSE of the base acceleration over 4 s after the release,
OpenSees vs drakeiso's Newmark scheme (1 ms, drakeiso.newmark), same stick stiffness
1000·k0.  Measured 3.6e-13 (along x, uniaxial laws) and 4.8e-13 (along [1, 1], circular
laws): the same time-stepping scheme and return-mapped EPP laws, written twice."""
OWN_STICK_NRMSE = 0.03
"""The same with the generator's own stick stiffness 300·k0 (drakeiso keeps 1000·k0).
Measured 1.3 % (100·k0: 2.0 %): the regularised stick is part of each code's model, not
of the physics the data stand for; a softer stick creeps by F0/k_s and rings at √(k_s/M)
≈ 10 Hz while stuck."""
CONTINUOUS_NRMSE = 2e-3
"""The same stick, against drakeiso's error-controlled RK3 (accuracy 1e-6) on the
continuous diagram.  Measured 2.1e-4 (raw, unfiltered: 5.8e-4): the integrators differ."""
UNIAXIAL_DIAGONAL_NRMSE = 0.1
"""Lower bound of the NRMSE of the uniaxial (uncoupled x/y) laws against drakeiso's
isotropic ones for a release along [1, 1]: measured 34 % (the square yield surface carries
up to √2 the force along a diagonal).  The approximation the module docstring states."""

BLOCK_XY = BLOCK.replace("dofs: [x]", "dofs: [x, y, rz]") + \
    "  - {name: B, floor: base, position_m: [0.0, 0.0], direction: [0, 1]}\n"


def _block_runs(tmp_path, yaml_text, direction, config, cases):
    """5 Hz low-passed base accelerations (OpenSees per case, drakeiso) after a release
    of 0.08 m along ``direction``, 4 s."""
    from drakeiso.simulate import Excitation, simulate
    od = _od()
    model = write_model(tmp_path, yaml_text)
    T, u0 = 4.0, 0.08
    sos = butter(4, 5.0, fs=200.0, output="sos")
    res = simulate(model, Excitation.release(u0, direction), T, output_dt_s=0.005, config=config)
    ref = sosfiltfilt(sos, res.sensor_accelerations_m_s2, axis=0)
    out = []
    for kw in cases:
        run = od.push_and_release(model, u0, direction, T, 0.001, 0.5, **kw)
        k_r = int(round(run.release_time_s / 0.001))
        out.append((run, sosfiltfilt(sos, run.sensor_accelerations_m_s2[k_r::5], axis=0)))
    return model, ref, out


def test_block_bhm_coulomb_matches_drakeiso_newmark(tmp_path):
    from drakeiso.newmark import NewmarkConfig
    model, ref, out = _block_runs(tmp_path, BLOCK, (1.0, 0.0), NewmarkConfig(time_step_s=0.001),
                                  [dict(stick_stiffness_factor=1000.0), dict(stick_stiffness_factor=300.0)])
    assert nrmse(out[0][1], ref) < SAME_SCHEME_NRMSE
    assert nrmse(out[1][1], ref) < OWN_STICK_NRMSE
    assert out[1][0].info["stick_stiffness_N_per_m"][0] == pytest.approx(300.0 * model.bearings[0].hysteresis.k0)


def test_diagonal_release_circular_laws_match_drakeiso(tmp_path):
    from drakeiso.newmark import NewmarkConfig
    _, ref, out = _block_runs(tmp_path, BLOCK_XY, (1.0, 1.0), NewmarkConfig(time_step_s=0.001),
                              [dict(laws="circular"), dict(laws="uniaxial")])
    assert nrmse(out[0][1], ref) < SAME_SCHEME_NRMSE
    assert nrmse(out[1][1], ref) > UNIAXIAL_DIAGONAL_NRMSE


@pytest.mark.integration
def test_block_bhm_coulomb_matches_drakeiso_continuous(tmp_path):
    from drakeiso.simulate import CONTINUOUS_CONFIG
    _, ref, out = _block_runs(tmp_path, BLOCK, (1.0, 0.0), CONTINUOUS_CONFIG, [dict(stick_stiffness_factor=1000.0)])
    assert nrmse(out[0][1], ref) < CONTINUOUS_NRMSE


RIGID_TORSION_NRMSE = (2e-3, 1e-2)
"""Limits (x channels, y channels) of the 20 Hz low-passed NRMSE, OpenSees vs drakeiso
(default config), rigid Solarino with its lumped device split into quarters (ρ = 8 m) and
an eccentricity e_y = 0.6 m, floor centres of mass off one vertical (the device acts at the
base floor's centre of mass, not the building's), 5 s.  Measured 1.4e-4 and 1.6e-3: the y
channels read only the twist θ̈·r, where small-rotation kinematics (ours) and drakeiso's
exact rotation differ by O(θ)."""


def test_rigid_lumped_quarters_eccentric_matches_drakeiso():
    from test_peers import solarino_variant
    from drakeiso.simulate import Excitation, simulate
    od = _od()
    model = solarino_variant(rigid=True, torsional_radius_m=8.0, eccentricity_m=(0.0, 0.6), centred=False)
    T = 5.0
    run = od.push_and_release(model, 0.11, (1.0, 0.0), T, 0.001, 0.2)
    res = simulate(model, Excitation.release(0.11), T, output_dt_s=0.005)
    sos = butter(4, 20.0, fs=200.0, output="sos")
    a_os = sosfiltfilt(sos, run.sensor_accelerations_m_s2[200::5], axis=0)
    a_dk = sosfiltfilt(sos, res.sensor_accelerations_m_s2, axis=0)
    assert np.sqrt(np.mean(a_dk[:, 1] ** 2)) > 0.1 * np.sqrt(np.mean(a_dk[:, 0] ** 2))  # it twists
    for j, s in enumerate(model.sensors):
        limit = RIGID_TORSION_NRMSE[0] if abs(s.direction[0]) > 0.5 else RIGID_TORSION_NRMSE[1]
        assert nrmse(a_os[:, j], a_dk[:, j]) < limit, s.name


def test_dataset_loads_with_pre_release_offsets_and_noise(tmp_path):
    """The written dataset loads with drakeiso.io.dataset; the pre-release segment holds
    only offset + noise; the noise and offsets match the request (statistics)."""
    od = _od()
    model = _sdof(tmp_path / "m")
    kw = dict(duration_s=4.0, dt_s=0.001, rate_hz=200.0, pre_release_s=1.0)
    tests = [(0.1, (1.0, 0.0)), (0.06, (1.0, 0.0))]
    clean = od.make_opensees_release_dataset(model, tmp_path / "clean", tests, **kw)
    offsets = {"A": 0.03, "B": -0.02}
    noisy = od.make_opensees_release_dataset(model, tmp_path / "noisy", tests, noise=0.05, offset_m_s2=offsets,
                                             quiet=["B"], seed=3, **kw)
    names = set(model.sensor_names())
    dc = load_dataset(clean, known_channels=names, keep_pre_release=True)
    dn = load_dataset(noisy, known_channels=names, keep_pre_release=True)
    assert [t.name for t in dn.tests] == ["release1", "release2"]
    truth = json.loads((tmp_path / "noisy" / "truth.json").read_text())
    assert [t["u0_m"] for t in truth["tests"]] == [0.1, 0.06]
    assert truth["settings"]["pre_release_s"] == 1.0 and truth["settings"]["offset_m_s2"] == offsets
    for tc, tn in zip(dc.tests, dn.tests):
        assert np.isclose(tn.sample_rate_hz, 200.0) and tn.time_s[0] == 0.0
        assert np.isclose(tn.time_s[-1], 5.0)
        pre = tn.time_s < 1.0 - 0.05  # the zero-phase filter rings ~20 ms either side of the release
        # held still (what is left is the 80 Hz filter's leakage from the release's jump)
        assert np.max(np.abs(tc.accelerations_m_s2[pre])) < 2e-5 * np.max(np.abs(tc.accelerations_m_s2))
        err = tn.accelerations_m_s2 - tc.accelerations_m_s2
        after = tn.time_s >= 1.0 - 1e-9
        rms = np.sqrt(np.mean(tc.accelerations_m_s2[after] ** 2, axis=0))
        sigma = 0.05 * np.array([rms[0], rms[0]])  # B is quiet: the other channel's RMS
        n = err.shape[0]
        for j, c in enumerate(tn.channel_names):
            assert abs(np.mean(err[:, j]) - offsets[c]) < 5 * sigma[j] / np.sqrt(n)
            assert abs(np.std(err[:, j]) / sigma[j] - 1) < 0.1
            assert abs(np.mean(tn.accelerations_m_s2[pre, j]) - offsets[c]) < 5 * sigma[j] / np.sqrt(pre.sum())


def test_sensor_subset_and_gain(tmp_path):
    od = _od()
    model = _sdof(tmp_path / "m")
    kw = dict(duration_s=1.0, pre_release_s=0.0, antialias_hz=None)
    full = od.make_opensees_release_dataset(model, tmp_path / "a", [(0.1, (1, 0))], **kw)
    part = od.make_opensees_release_dataset(model, tmp_path / "b", [(0.1, (1, 0))], sensors=["B"],
                                            gain={"B": 1.25}, **kw)
    a, b = load_dataset(full).tests[0], load_dataset(part).tests[0]
    assert b.channel_names == ["B"]
    assert np.allclose(b.channel("B"), 1.25 * a.channel("B"), rtol=0, atol=1e-12)


@pytest.mark.parametrize("kwargs, field", [
    (dict(sensors=["nope"]), "sensors"),
    (dict(tests=[(0.1, (0.0, 1.0))]), "direction"),  # the model has no y DOF
    (dict(tests=[(-20.0, (1.0, 0.0))]), "u0"),
    (dict(rate_hz=300.0), "rate_hz"),
    (dict(antialias_hz=600.0), "antialias_hz"),
    (dict(pre_release_s=0.0013), "pre_release_s"),
    (dict(offset_m_s2={"Z": 1.0}), "offset"),
    (dict(quiet=["Z"]), "quiet"),
])
def test_bad_arguments_raise_input_error_before_any_run(tmp_path, kwargs, field):
    od = _od()
    model = _sdof(tmp_path / "m")
    args = dict(tests=[(0.1, (1.0, 0.0))], duration_s=1.0)
    args.update(kwargs)
    with pytest.raises(InputError) as exc:
        od.make_opensees_release_dataset(model, tmp_path / "out", **args)
    assert exc.value.field == field
    assert not (tmp_path / "out").exists()


def test_unsupported_laws_are_refused(tmp_path):
    od = _od()
    model = write_model(tmp_path, BLOCK.replace("model: CCFM, u_d0_m: 0.003", "model: LCFM, u_d0_m: 0.003, r_d0: 0.01"))
    with pytest.raises(NotImplementedError, match="LCFM"):
        od.check_supported(model)


def test_cli_one_line_errors(tmp_path, capsys):
    import importlib.util
    from conftest import REPO
    spec = importlib.util.spec_from_file_location("make_opensees_dataset",
                                                  REPO / "scripts" / "make_opensees_dataset.py")
    cli = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cli)
    _sdof(tmp_path / "m")
    model = str(tmp_path / "m" / "model.yaml")
    for argv in ([model, "--out", str(tmp_path / "o"), "--u0", "0.1", "--sensors", "Q"],
                 [model, "--out", str(tmp_path / "o"), "--u0", "0.1", "--offset", "A=x"],
                 [str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "o"), "--u0", "0.1"]):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1
    assert cli.main([model, "--out", str(tmp_path / "o"), "--u0", "0.1", "--duration", "0.5",
                     "--pre-release", "0.1", "--noise", "0.01"]) == 0
    assert load_dataset(tmp_path / "o" / "dataset.yaml", keep_pre_release=True).tests[0].n_samples == 121
    assert load_dataset(tmp_path / "o" / "dataset.yaml").tests[0].n_samples == 101


SOLARINO_NRMSE = 0.005
"""Limit of the 20 Hz low-passed NRMSE of base sensor 01 over the first 10 s, OpenSees vs
drakeiso (default config: the Newmark scheme at 1 ms), lumped Solarino THM + CCFM, flexible,
u0 = 0.11 m.  Measured 2e-4 (against the continuous RK3 at accuracy 1e-6: 7e-4)."""


@pytest.mark.integration
def test_solarino_lumped_matches_drakeiso():
    from drakeiso.io.model_file import load_model
    from drakeiso.simulate import Excitation, simulate
    od = _od()
    model = load_model(SOLARINO_THM_CCFM)
    T = 10.0
    run = od.push_and_release(model, 0.11, (1.0, 0.0), T, 0.001, 0.5)
    k_r = int(round(run.release_time_s / 0.001))
    res = simulate(model, Excitation.release(0.11), T, output_dt_s=0.005)
    sos = butter(4, 20.0, fs=200.0, output="sos")
    j = model.sensor_names().index("01")
    a_os = sosfiltfilt(sos, run.sensor_accelerations_m_s2[k_r::5, j])
    a_dk = sosfiltfilt(sos, res.sensor_accelerations_m_s2[:, j])
    assert nrmse(a_os, a_dk) < SOLARINO_NRMSE


BEARINGS_NRMSE = (2e-3, 5e-3)
"""Limits of the 20 Hz low-passed NRMSE per channel (x channels, y channels), OpenSees
with circular laws vs drakeiso (default config), the 25-bearing Solarino model, u0 = 0.11 m,
5 s.  Measured over 10 s: ≤ 2e-4 and ≤ 8e-4 (uniaxial laws: 2–5 % and 84 %)."""


@pytest.mark.integration
def test_solarino_bearings_circular_matches_drakeiso():
    from conftest import SOLARINO_DIR
    from drakeiso.io.model_file import load_model
    from drakeiso.simulate import Excitation, simulate
    od = _od()
    model = load_model(SOLARINO_DIR / "solarino_bearings.yaml")
    T = 5.0
    run = od.push_and_release(model, 0.11, (1.0, 0.0), T, 0.001, 0.2, laws="circular")
    k_r = int(round(run.release_time_s / 0.001))
    res = simulate(model, Excitation.release(0.11), T, output_dt_s=0.005)
    sos = butter(4, 20.0, fs=200.0, output="sos")
    a_os = sosfiltfilt(sos, run.sensor_accelerations_m_s2[k_r::5], axis=0)
    a_dk = sosfiltfilt(sos, res.sensor_accelerations_m_s2, axis=0)
    for j, s in enumerate(model.sensors):
        limit = BEARINGS_NRMSE[0] if abs(s.direction[0]) > 0.5 else BEARINGS_NRMSE[1]
        assert nrmse(a_os[:, j], a_dk[:, j]) < limit, s.name

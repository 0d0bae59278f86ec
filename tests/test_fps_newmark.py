"""The fixed-step implicit scheme for SDM FPS buildings (drakeiso.fps_newmark) against closed
forms (Example 1 of Almazán & De la Llera (2002), the Coulomb-damped pendulum), the
continuous bank's own law at the same states, the scipy peer, energy balance and a plain
Drake Simulator."""
from __future__ import annotations

import dataclasses as dc
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drakeiso.bearings.fps import fps_history
from drakeiso.diagram import MakeIsolatedBuildingDiagram, SetInitialState
from drakeiso.fps_newmark import FPSNewmarkBuilding, fps_newmark_supported
from drakeiso.io.model_file import load_model
from drakeiso.newmark import NewmarkConfig, newmark_supported
from drakeiso.simulate import CONTINUOUS_CONFIG, Excitation, Runner, default_config
from drakeiso.validation.reference.fps_augmented import RigidBlockFPS, normal_forces_closed_form_sdm

REPO = Path(__file__).resolve().parents[1]
EX1 = REPO / "models" / "almazan_example1"
EX2 = REPO / "models" / "almazan_example2" / "almazan_example2_sdm.yaml"
RECORD = REPO.parent / "shared" / "ground_motions" / "RSN1044_NORTHR_NWH360.AT2"
G = 9.81
W = 1000.0 * G
R = 1.0


def example1(kind="sdm", mu=None):
    m = load_model(EX1 / f"almazan_example1_{kind}.yaml")
    if mu is not None:
        m = m.with_changes(bearings=[dc.replace(b, fps=dc.replace(b.fps, mu=mu)) for b in m.bearings])
    return m


def base_x(runner, res):
    qi = runner.building.layout.base.q_index
    return res.plant_state[:, qi["x"]]


def test_default_config_steps_fps_and_leaves_tfp_to_the_continuous_diagram():
    for kind in ("sdm", "ldm"):
        b = MakeIsolatedBuildingDiagram(example1(kind))
        assert fps_newmark_supported(b) and newmark_supported(b)
        cfg = default_config(b)
        assert isinstance(cfg, NewmarkConfig) and cfg.time_step_s == pytest.approx(0.0005)
        assert isinstance(Runner(b, Excitation.impulse((1.0, 0.0))).newmark, FPSNewmarkBuilding)
    tfp = MakeIsolatedBuildingDiagram(load_model(REPO / "models" / "tfp_block" / "tfp_block.yaml"))
    assert not newmark_supported(tfp)
    assert default_config(tfp) is CONTINUOUS_CONFIG
    with pytest.raises(NotImplementedError, match="FPS"):
        FPSNewmarkBuilding(tfp, NewmarkConfig())
    batch = MakeIsolatedBuildingDiagram(example1("sdm"), copies=2)
    assert newmark_supported(batch) and isinstance(Runner(batch, Excitation.impulse((1.0, 0.0))).newmark,
                                                   FPSNewmarkBuilding)


def test_batch_equals_separate_runs():
    """Two copies of the Example 2 frame with different μ (bank table set per copy) under one
    ground motion: each copy of the batch is the separate run of its own parameters."""
    t, a = _pulse(1.0)
    model = load_model(EX2)
    mus = (0.05, 0.08)
    batch = Runner(MakeIsolatedBuildingDiagram(model, copies=2), Excitation.ground_motion(t, a))
    bank = batch.building.banks["fps"]
    P = bank.params(batch.subcontext(bank)).copy()
    from drakeiso.bearings.fps_params import COL
    P[:4, COL["mu"]], P[4:, COL["mu"]] = mus
    P[:4, COL["mu_slow"]], P[4:, COL["mu_slow"]] = mus
    bank.set_params(batch.subcontext(bank), P)
    rb = batch.run(1.0, 0.005, energy=False)
    n = batch.building.layout.nv // 2
    for c, mu in enumerate(mus):
        single = Runner(model, Excitation.ground_motion(t, a))
        sb = single.building.banks["fps"]
        Ps = sb.params(single.subcontext(sb)).copy()
        Ps[:, COL["mu"]] = Ps[:, COL["mu_slow"]] = mu
        sb.set_params(single.subcontext(sb), Ps)
        rs = single.run(1.0, 0.005, energy=False)
        Xb = rb.plant_state
        np.testing.assert_allclose(Xb[:, c * n:(c + 1) * n], rs.plant_state[:, :n], rtol=0,
                                   atol=1e-12 * np.max(np.abs(rs.plant_state[:, :n])))
    qi = batch.building.layout.base.q_index
    assert np.max(np.abs(rb.plant_state[:, n + qi["x"]] - rb.plant_state[:, qi["x"]])) > 1e-4  # μ matters


@pytest.fixture(scope="module")
def sdm_impulse():
    r = Runner(example1("sdm"), Excitation.impulse((2.0, 0.0)))
    return r, r.run(2.2, 0.005)


def test_sdm_block_peak_period_and_normal_forces_eq_a9(sdm_impulse):
    """Example 1, SDM, v0 = 2 m/s: peak 0.6386 m, period 2.006 s (closed form of the
    translating block), N of Eq. A9, rocking and penetration small."""
    r, res = sdm_impulse
    t, x = res.time_s, base_x(r, res)
    i = int(np.argmax(x))
    y0, y1, y2 = x[i - 1], x[i], x[i + 1]
    peak = y1 - 0.25 * (y0 - y2) ** 2 / (y0 - 2 * y1 + y2)
    j = np.where((x[:-1] < 0) & (x[1:] >= 0))[0][0]
    period = t[j] - x[j] * (t[j + 1] - t[j]) / (x[j + 1] - x[j])
    assert peak == pytest.approx(0.6386, rel=1e-3)
    assert period == pytest.approx(2.006, rel=1e-3)
    h = fps_history(r.building, res)  # the continuous bank's law at the scheme's states
    N1, N2 = normal_forces_closed_form_sdm(RigidBlockFPS(1000.0, None, 1.0, 1.0, R, 0.0, model="SDM",
                                                         gravity_m_s2=G), x)
    assert np.max(np.abs(h["N"] - np.c_[N1, N2])) < 5e-3 * W
    assert np.max(np.abs(h["delta"])) < 1e-4 * R
    qi = r.building.layout.base.q_index
    assert np.max(np.abs(res.plant_state[:, qi["ry"]])) < 1e-4


@pytest.fixture(scope="module")
def ldm_impulse():
    r = Runner(example1("ldm"), Excitation.impulse((2.0, 0.0)))
    return r, r.run(2.2, 0.005)


def test_ldm_block_peak_period_and_normal_forces_eq_a8(ldm_impulse):
    """Example 1, LDM, v0 = 2 m/s: peak 0.6051 m, period 2.060 s, N of Eq. A8 (the centripetal
    term m·v²/R included), the energy balance closed."""
    r, res = ldm_impulse
    t, x = res.time_s, base_x(r, res)
    i = int(np.argmax(x))
    y0, y1, y2 = x[i - 1], x[i], x[i + 1]
    peak = y1 - 0.25 * (y0 - y2) ** 2 / (y0 - 2 * y1 + y2)
    j = np.where((x[:-1] < 0) & (x[1:] >= 0))[0][0]
    period = t[j] - x[j] * (t[j + 1] - t[j]) / (x[j + 1] - x[j])
    assert peak == pytest.approx(0.6051, rel=1e-3)
    assert period == pytest.approx(2.060, rel=1e-3)
    from drakeiso.validation.reference.fps_augmented import normal_forces_closed_form
    lay = r.building.layout
    vx = res.plant_state[:, lay.nq + lay.base.v_index["x"]]
    vz = res.plant_state[:, lay.nq + lay.base.v_index["z"]]
    h = fps_history(r.building, res)
    N1, N2 = normal_forces_closed_form(RigidBlockFPS(1000.0, None, 1.0, 1.0, R, 0.0, model="LDM", gravity_m_s2=G),
                                       x, np.hypot(vx, vz))
    assert np.max(np.abs(h["N"] - np.c_[N1, N2])) < 5e-3 * W
    assert np.max(np.abs(h["delta"])) < 1e-4 * R
    assert res.energy_balance_error < 1e-4


@pytest.mark.integration
def test_ldm_friction_matches_the_continuous_diagram():
    """Example 1, LDM, μ = 0.07, v0 = 2 m/s (slides out, stops, slides back, sticks): the
    displacement against the continuous diagram (the bank's stick element, Coulomb decision),
    and the friction work against the energy lost."""
    from pydrake.systems.analysis import SimulatorConfig
    m = example1("ldm", mu=0.07)
    fast = Runner(m, Excitation.impulse((2.0, 0.0)))
    rf = fast.run(3.0, 0.005)
    cont = Runner(m, Excitation.impulse((2.0, 0.0)), SimulatorConfig(
        integration_scheme="runge_kutta3", accuracy=1e-5, max_step_size=0.01, use_error_control=True,
        publish_every_time_step=False))
    rc = cont.run(3.0, 0.005)
    xf, xc = base_x(fast, rf), base_x(cont, rc)
    assert np.max(np.abs(xf - xc)) < 2e-3 * np.max(np.abs(xc))
    assert rf.energy_balance_error < 1e-3
    e = rf.energy_J
    assert e["fps_friction_dissipated"][-1] == pytest.approx(
        e["input_total"][-1] - e["mechanical"][-1] - e["fps_normal_dissipated"][-1], rel=2e-3)


def test_normal_force_and_bearing_force_match_the_bank_law(sdm_impulse):
    """The kernel's N and force on the structure equal drakeiso.bearings.fps's law (an
    independent implementation) at the same states (no friction: the law is a function of
    the plant state alone)."""
    r, res = sdm_impulse
    h = fps_history(r.building, res)
    nm = r.newmark
    ctx = nm.GetMyContextFromRoot(r.simulator.get_context())
    x = ctx.get_discrete_state_vector().CopyToVector()
    s = nm.bearing_states(ctx)
    np.testing.assert_allclose(s["N"], h["N"][-1], rtol=1e-9, atol=1e-6 * W)
    np.testing.assert_allclose(s["F"][:, :2], h["pendular"][-1], rtol=1e-9, atol=1e-6 * W)
    np.testing.assert_allclose(x[: 2 * nm.nv], res.plant_state[-1], rtol=0, atol=0)


def test_energy_balance_without_friction(sdm_impulse):
    _, res = sdm_impulse
    assert res.energy_balance_error < 1e-4
    assert np.max(np.abs(res.energy_J["fps_friction_dissipated"])) == 0.0


def test_coulomb_pendulum_decays_by_2_mu_R_per_half_cycle_and_sticks_without_creep():
    """SDM block released from u0 with μ = 0.05 (R = 1 m): the extremes fall by 2μR = 0.1 m
    per half cycle, π·sqrt(R/g) apart, and the block stops for good within |u| ≤ μR (the
    slip states hold: no creep)."""
    mu, u0 = 0.05, 0.33
    r = Runner(example1("sdm", mu=mu), Excitation.release(u0))
    res = r.run(5.0, 0.005)
    t, x = res.time_s, base_x(r, res)
    ext = [0] + [i for i in range(1, len(x) - 1) if (x[i] - x[i - 1]) * (x[i + 1] - x[i]) < 0
                 and abs(x[i]) > 1e-3][:3]
    np.testing.assert_allclose(np.abs(x[ext]), u0 - 2 * mu * R * np.arange(len(ext)), atol=2e-3)
    np.testing.assert_allclose(np.diff(t[ext]), np.pi * np.sqrt(R / G), rtol=1e-2)
    assert len(ext) == 4 and abs(x[ext[-1]]) < mu * R
    rest = t > t[ext[-1]] + 0.5
    assert np.max(np.abs(x[rest] - x[rest][0])) < 1e-7
    assert np.max(np.abs(x[rest][-20:] - x[rest][-1])) < 1e-9  # no creep
    e = res.energy_J
    assert res.energy_balance_error < 1e-3
    # what is not left as pendulum energy at rest was dissipated by friction
    assert e["fps_friction_dissipated"][-1] == pytest.approx(
        e["input_total"][-1] - e["mechanical"][-1] - e["fps_normal_dissipated"][-1], rel=1e-3)
    assert e["fps_friction_dissipated"][-1] == pytest.approx(
        mu * W * np.sum(np.abs(np.diff(x[ext]))), rel=2e-2)


def test_at_rest_stays_at_rest():
    r = Runner(load_model(EX2), Excitation("free"))
    res = r.run(1.0, 0.005)
    qi = r.building.layout.base.q_index
    assert np.max(np.abs(res.plant_state[:, qi["x"]])) < 1e-12
    assert np.max(np.abs(res.plant_state[:, qi["z"]] - res.plant_state[0, qi["z"]])) < 1e-10  # Newton tolerance
    h = fps_history(r.building, res)
    W2 = r.building.model.total_mass_kg * G
    np.testing.assert_allclose(h["N"], W2 / 4, rtol=1e-6)


def _pulse(T=2.0, dt=0.005, a=3.0):
    t = np.arange(0.0, T + dt / 2, dt)
    return t, np.where(t < 1.0, a * np.sin(2 * np.pi * t), 0.0)


def test_any_simulator_gives_the_same_result():
    """A plain Simulator on a diagram holding FPSNewmarkBuilding, advanced in uneven chunks,
    reaches the Runner's state (the Example 2 frame, friction sliding and sticking under a
    held ground acceleration)."""
    model = load_model(EX2)
    T, cfg = 0.6, NewmarkConfig(time_step_s=0.0005)
    ag = np.array([2.5, 0.0, 0.0])
    t = np.array([0.0, 10.0])
    ref_runner = Runner(model, Excitation.ground_motion(t, np.tile(ag, (2, 1))), cfg)
    ref = ref_runner.run(T, 0.005, energy=False)
    building = MakeIsolatedBuildingDiagram(model)
    builder = DiagramBuilder()
    nm = builder.AddSystem(FPSNewmarkBuilding(building, cfg))
    src = builder.AddSystem(ConstantVectorSource(ag))
    builder.Connect(src.get_output_port(), nm.GetInputPort("ground_acceleration"))
    sim = Simulator(builder.Build())
    bctx = building.diagram.CreateDefaultContext()
    SetInitialState(building, bctx)
    ctx = nm.GetMyMutableContextFromRoot(sim.get_mutable_context())
    nm.copy_parameters_from(bctx, ctx)
    pc = building.plant.GetMyContextFromRoot(bctx)
    bank = building.banks["fps"]
    z = bank.GetMyContextFromRoot(bctx).get_continuous_state_vector().CopyToVector()[: 4 * bank.nb]
    nm.set_initial_state(ctx, building.plant.GetPositions(pc), building.plant.GetVelocities(pc), [z], ag)
    sim.Initialize()
    for tt in np.cumsum(np.full(int(T / 0.0137), 0.0137)):
        sim.AdvanceTo(float(tt))
    sim.AdvanceTo(T)
    x = nm.GetOutputPort("plant_state").Eval(ctx)
    np.testing.assert_allclose(x, ref.plant_state[-1], rtol=0, atol=1e-12 * np.max(np.abs(ref.plant_state)))
    qi = building.layout.base.q_index
    assert abs(ref.plant_state[-1, qi["x"]]) > 1e-3  # it slid


def test_energy_balance_of_the_frame_under_ground_motion():
    """Example 2 frame (flexible, tie, upward dishes) under a sine pulse: every energy term
    booked by the steps closes the balance."""
    t, a = _pulse()
    r = Runner(load_model(EX2), Excitation.ground_motion(t, a))
    res = r.run(2.0, 0.005)
    e = res.energy_J
    assert res.energy_balance_error < 2e-3
    assert e["fps_friction_dissipated"][-1] > 0.1 * np.max(e["input_total"])


@pytest.mark.integration
@pytest.mark.parametrize("kind", ["sdm", "ldm"])
def test_frame_agrees_with_the_continuous_diagram(kind):
    """The same frame and pulse on the continuous diagram (error-controlled RK3, the bank's
    stick element and Coulomb decision), SDM and LDM (upward dishes: P-Δ at the post top):
    the plan responses agree to 1 % and the normal forces to 1 % of W/4."""
    from pydrake.systems.analysis import SimulatorConfig
    from drakeiso.validation.peers import nrmse
    t, a = _pulse(1.5)
    model = load_model(EX2.with_name(f"almazan_example2_{kind}.yaml"))
    fast = Runner(model, Excitation.ground_motion(t, a))
    rf = fast.run(1.5, 0.005, energy=False)
    cont = Runner(model, Excitation.ground_motion(t, a),
                  SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-6, max_step_size=0.01,
                                  use_error_control=True, publish_every_time_step=False))
    rc = cont.run(1.5, 0.005, energy=False)
    qi = fast.building.layout.base.q_index
    assert nrmse(rf.plant_state[:, qi["x"]], rc.plant_state[:, qi["x"]]) < 1e-2
    assert nrmse(rf.sensor_accelerations_m_s2[:, :2], rc.sensor_accelerations_m_s2[:, :2]) < 3e-2
    Nf, Nc = fps_history(fast.building, rf)["N"], fps_history(cont.building, rc)["N"]
    assert np.max(np.abs(Nf - Nc)) < 1e-2 * model.total_mass_kg * G / 4


@pytest.mark.integration
@pytest.mark.skipif(not RECORD.is_file(), reason="the Newhall record is not on this machine")
def test_example2_under_newhall_agrees_with_the_scipy_peer():
    """The first 3 s of Newhall 360 on the Example 2 frame: drakeiso's default (this scheme)
    against scipy's RK45 of the same SDM equations (drakeiso.validation.peers), ≤ 1 % on the
    benchmark's checked responses."""
    from drakeiso.io.at2 import read_at2
    from drakeiso.validation.peers import drakeiso_fps_responses, nrmse, scipy_fps_ground_motion
    T = 3.0
    model = load_model(EX2)
    rec = read_at2(RECORD)
    t = np.arange(0.0, T + rec.dt_s / 2, rec.dt_s)
    ax = np.interp(t, rec.time_s, rec.acceleration_m_s2, left=0.0, right=0.0)
    runner = Runner(model, Excitation.ground_motion(t, ax))
    d = drakeiso_fps_responses(runner, runner.run(T, 0.005, energy=False))
    s = scipy_fps_ground_motion(model, t, ax, T, 0.005)
    assert nrmse(d.floor_displacement_m[..., 0], s.floor_displacement_m[..., 0]) < 1e-2
    assert nrmse(d.bearing_displacement_m[..., 0], s.bearing_displacement_m[..., 0]) < 1e-2
    assert nrmse(d.normal_force_N, s.normal_force_N) < 1e-2

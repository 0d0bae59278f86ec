"""The Newmark scheme (drakeiso.newmark) against closed forms, the continuous diagram, an
independent integration of the continuous equations (scipy), energy balance and Drake's
own Simulator.

Newmark's average acceleration method on a linear oscillator is exact in amplitude and
lengthens the period by (ωh)²/12 to leading order; with the radial return a Coulomb
slider sticks exactly (its plastic displacement does not change while |e| < u_y)."""
from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drakeiso.diagram import MakeIsolatedBuildingDiagram, SetReleaseState
from drakeiso.newmark import NewmarkBuilding, NewmarkConfig, newmark_supported
from drakeiso.simulate import CONTINUOUS_CONFIG, Excitation, Runner, default_config, simulate
from drakeiso.validation.peers import nrmse, scipy_release

from conftest import write_model
from test_friction import F_FRIC, FRICTION_YAML, K, MASS, U0, peaks
from test_sdof import F_ISO, SDOF_YAML, ZETA

H = 0.001  # s


def test_linear_release_matches_damped_free_vibration_and_period_elongation(model_writer):
    m = model_writer(SDOF_YAML)
    u0 = 0.1
    res = simulate(m, Excitation.release(u0), 10.0, 0.005, NewmarkConfig(time_step_s=H))
    x = res.plant_state[:, 0]
    wn = 2 * np.pi * F_ISO
    # the scheme's frequency: ω_h with tan(ω_h·h/2) = ω·h/2 (undamped, exact for the
    # trapezoidal rule), ≈ ω·(1 − (ωh)²/12)
    wn_h = 2.0 / H * np.arctan(wn * H / 2)
    for w, tol in ((wn, 2e-4), (wn_h, 2e-5)):
        wd = w * np.sqrt(1 - ZETA ** 2)
        t = res.time_s
        exact = u0 * np.exp(-ZETA * w * t) * (np.cos(wd * t) + ZETA / np.sqrt(1 - ZETA ** 2) * np.sin(wd * t))
        err = np.max(np.abs(x - exact)) / u0
        assert err < tol, (w, err)


def test_coulomb_slider_decays_by_4F_over_k_and_sticks_without_creep(model_writer):
    m = model_writer(FRICTION_YAML.format(m=MASS, k=K, friction=f"{{model: CCFM, friction_force_N: {F_FRIC!r}, "
                                                                 f"stick_stiffness_N_per_m: {1e3 * K!r}}}"))
    runner = Runner(m, Excitation.release(U0), NewmarkConfig(time_step_s=H))
    res = runner.run(31.0, 0.002)
    t, x = res.time_s, res.plant_state[:, 0]
    _, xp = peaks(t[t < 10.5], x[t < 10.5], floor=F_FRIC / K)
    amp = np.r_[U0, np.abs(xp)]
    n = np.arange(len(amp))
    assert len(amp) >= 10
    np.testing.assert_allclose(amp[:10], (U0 - 2 * n * F_FRIC / K)[:10], atol=2e-3 * 4 * F_FRIC / K)
    stuck = t > 11.0
    assert x[stuck][0] == pytest.approx(U0 - 20 * F_FRIC / K, abs=2e-3 * 4 * F_FRIC / K)
    ks = m.bearings[0].friction.k_stick_N_per_m
    slip = x[stuck] + res.bearing_force_N["friction"][stuck, 0, 0] / ks
    assert np.ptp(slip) < 1e-12, f"the anchor moved by {np.ptp(slip):.2e} m while stuck"
    # while sliding the friction force is exactly F opposing the slip
    v = res.plant_state[:, 1]
    sliding = (np.abs(v) > 1e-2) & (t < 10.0)
    np.testing.assert_allclose(res.bearing_force_N["friction"][sliding, 0, 0], -F_FRIC * np.sign(v[sliding]),
                               rtol=1e-9)


@pytest.mark.integration
def test_per_bearing_solarino_agrees_with_scipy_and_conserves_energy(solarino_bearings):
    """25 bearings on a 10-DOF superstructure: the scheme at 0.1 ms against scipy's RK45 of
    the continuous equations (an independent code), and at 1 ms within the scheme's own
    second-order error; the booked dissipation closes the energy balance."""
    T = 0.3
    peer = scipy_release(solarino_bearings, 0.11, T, 0.005).sensor_accelerations_m_s2
    fine = simulate(solarino_bearings, Excitation.release(0.11), T, 0.005, NewmarkConfig(time_step_s=1e-4))
    coarse = simulate(solarino_bearings, Excitation.release(0.11), T, 0.005, NewmarkConfig(time_step_s=H))
    assert nrmse(fine.sensor_accelerations_m_s2, peer) < 1e-4
    assert nrmse(coarse.sensor_accelerations_m_s2, peer) < 2e-3
    assert coarse.energy_balance_error < 1e-4
    assert fine.energy_balance_error < coarse.energy_balance_error


@pytest.mark.integration
def test_lumped_release_agrees_with_the_continuous_diagram(solarino_thm_ccfm):
    T = 2.0
    a = simulate(solarino_thm_ccfm, Excitation.release(0.11), T, 0.005, NewmarkConfig(time_step_s=H))
    b = simulate(solarino_thm_ccfm, Excitation.release(0.11), T, 0.005, CONTINUOUS_CONFIG)
    assert nrmse(a.plant_state[:, :2], b.plant_state[:, :2]) < 1e-4
    assert nrmse(a.sensor_accelerations_m_s2, b.sensor_accelerations_m_s2) < 5e-3
    assert a.energy_balance_error < 1e-4


def test_batch_equals_separate_runs(solarino_thm_ccfm):
    import dataclasses as dc
    m = dc.replace(solarino_thm_ccfm, rigid=True)
    exs = [Excitation.release(0.104), Excitation.release(0.086)]
    batch = Runner(MakeIsolatedBuildingDiagram(m, copies=2), exs, NewmarkConfig(time_step_s=H))
    bank = batch.building.banks["friction"]
    P = bank.params(batch.subcontext(bank)).copy()
    P[1, 0] *= 1.3  # copy 1: 30 % more friction
    bank.set_params(batch.subcontext(bank), P)
    rb = batch.run(3.0, 0.005, energy=False)
    ns = len(m.sensors)
    for c, ex in enumerate(exs):
        single = Runner(m, ex, NewmarkConfig(time_step_s=H))
        if c == 1:
            sb = single.building.banks["friction"]
            single_P = sb.params(single.subcontext(sb)).copy()
            single_P[0, 0] *= 1.3
            sb.set_params(single.subcontext(sb), single_P)
        rs = single.run(3.0, 0.005, energy=False)
        A = rb.sensor_accelerations_m_s2[:, c * ns:(c + 1) * ns]
        assert np.max(np.abs(A - rs.sensor_accelerations_m_s2)) <= 1e-12 * np.max(np.abs(A))


def test_any_simulator_gives_the_same_result(solarino_thm_ccfm):
    """A plain Simulator on a diagram holding the Newmark system, advanced in uneven
    chunks, reaches the Runner's states at the update times."""
    T = 1.0
    ref = Runner(solarino_thm_ccfm, Excitation.release(0.11), NewmarkConfig(time_step_s=H)).run(T, 0.005, energy=False)
    building = MakeIsolatedBuildingDiagram(solarino_thm_ccfm)
    builder = DiagramBuilder()
    nm = builder.AddSystem(NewmarkBuilding(building, NewmarkConfig(time_step_s=H)))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(3)))
    builder.Connect(zero.get_output_port(), nm.GetInputPort("ground_acceleration"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    bctx = building.diagram.CreateDefaultContext()
    SetReleaseState(building, bctx, 0.11)
    ctx = nm.GetMyMutableContextFromRoot(sim.get_mutable_context())
    nm.copy_parameters_from(bctx, ctx)
    pc = building.plant.GetMyContextFromRoot(bctx)
    z = [bk.GetMyContextFromRoot(bctx).get_continuous_state_vector().CopyToVector()[: bk.nb * bk.n_states_per_bearing]
         for bk in nm.banks]
    nm.set_initial_state(ctx, building.plant.GetPositions(pc), building.plant.GetVelocities(pc), z)
    sim.Initialize()
    for t in np.cumsum(np.full(int(T / 0.0137), 0.0137)):
        sim.AdvanceTo(float(t))
    sim.AdvanceTo(T)
    x = nm.GetOutputPort("plant_state").Eval(ctx)
    np.testing.assert_allclose(x, ref.plant_state[-1], rtol=0, atol=1e-12 * np.max(np.abs(ref.plant_state)))


def test_default_config_falls_back_for_tfp_and_checks_the_output_interval(solarino_thm_ccfm):
    from drakeiso.io.model_file import load_model
    from conftest import REPO
    # TFP: no fixed-step form (FPS: drakeiso.fps_newmark, tests/test_fps_newmark.py)
    fps = MakeIsolatedBuildingDiagram(load_model(REPO / "models" / "tfp_block" / "tfp_block.yaml"))
    assert not newmark_supported(fps)
    assert default_config(fps) is CONTINUOUS_CONFIG
    with pytest.raises(NotImplementedError, match="fixed-step form|plan"):
        NewmarkBuilding(fps)
    b = MakeIsolatedBuildingDiagram(solarino_thm_ccfm)
    cfg = default_config(b, output_dt_s=1.0 / 256)
    assert isinstance(cfg, NewmarkConfig) and cfg.time_step_s <= 0.001
    assert (1.0 / 256) / cfg.time_step_s == pytest.approx(round((1.0 / 256) / cfg.time_step_s), abs=1e-9)
    with pytest.raises(ValueError, match="not a multiple"):
        Runner(b, Excitation.release(0.1), NewmarkConfig(time_step_s=0.003)).run(0.1, 0.005)

"""The ramped release (drakeiso.simulate.Excitation.release_ramp_s): the jack force that holds
the pushed state, P = −M·a0, released linearly over T_r, in both integrators."""
import numpy as np
import pytest
from pydrake.systems.analysis import SimulatorConfig
from scipy.linalg import expm

from drakeiso.io.model_file import load_model
from drakeiso.newmark import NewmarkConfig
from drakeiso.simulate import Excitation, simulate

M_KG, K_N_PER_M, C_N_S_PER_M = 2.0e5, 4.0e6, 1.2e5
LINEAR = f"""\
name: linear-block
floors:
  - {{name: base, mass_kg: {M_KG}, rotational_inertia_kg_m2: 1.7e6, elevation_m: 0.0}}
superstructure: {{model: rigid, dofs: [x, y, rz]}}
isolation:
  bearings:
""" + "".join(f"""\
    - {{name: R{i}, position_m: [{x}, {y}], viscous_N_s_per_m: {C_N_S_PER_M / 4},
       hysteresis: {{model: linear, k0_N_per_m: {K_N_PER_M / 4}}}}}
""" for i, (x, y) in enumerate([(-3.0, -2.0), (3.0, -2.0), (3.0, 2.0), (-3.0, 2.0)])) + """\
sensors:
  - {name: A1x, floor: base, position_m: [-3.5, -2.5], direction: [1, 0]}
"""
NONLINEAR = """\
name: block
floors:
  - {name: base, mass_kg: 2.0e5, rotational_inertia_kg_m2: 1.7e6, elevation_m: 0.0}
superstructure: {model: rigid, dofs: [x, y, rz]}
isolation:
  bearings:
    - {name: R1, position_m: [-3.0, -2.0], viscous_N_s_per_m: 1.0e4, hysteresis: {model: BHM, k0_N_per_m: 1.0e6, k1_N_per_m: 4.0e5, u_y_m: 0.01}}
    - {name: R2, position_m: [3.0, -2.0], viscous_N_s_per_m: 1.0e4, hysteresis: {model: BHM, k0_N_per_m: 1.0e6, k1_N_per_m: 4.0e5, u_y_m: 0.01}}
    - {name: S1, position_m: [3.0, 3.0], friction: {model: CCFM, friction_force_N: 1.5e4}}
sensors:
  - {name: A1x, floor: base, position_m: [-3.5, -2.5], direction: [1, 0]}
  - {name: A2y, floor: base, position_m: [3.5, 2.5], direction: [0, 1]}
"""
RK3 = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-8, max_step_size=1e-3,
                      use_error_control=True, publish_every_time_step=False)
RK3_FRICTION = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-5, max_step_size=1e-3,
                               use_error_control=True, publish_every_time_step=False)
"""RK3 for the block with a slider (its stick–slip switches cost steps: 19 s at 1e-5, 176 s
at 1e-6 for 1.5 s)."""


def _ramped_sdof_acceleration(t, u0, T):
    """Closed form of m·ẍ + c·ẋ + k·x = k·u0·max(0, 1 − t/T), x(0) = u0, ẋ(0) = 0: the
    exact propagator of the state [x, ẋ] with the piecewise-linear force (matrix
    exponential of the system augmented by the force and its slope); ẍ (m/s²)."""
    A = np.zeros((4, 4))
    A[:2, :3] = [[0, 1, 0], [-K_N_PER_M / M_KG, -C_N_S_PER_M / M_KG, 1 / M_KG]]
    A[2, 3] = 1.0
    z0 = np.array([u0, 0.0, K_N_PER_M * u0, -K_N_PER_M * u0 / T])
    zT = expm(A * T) @ z0
    zT[2:] = 0.0
    out = []
    for ti in t:
        x, v, f, _ = expm(A * ti) @ z0 if ti <= T else expm(A * (ti - T)) @ zT
        out.append((f - C_N_S_PER_M * v - K_N_PER_M * x) / M_KG)
    return np.array(out)


@pytest.fixture(scope="module")
def linear_block(tmp_path_factory):
    p = tmp_path_factory.mktemp("ramp") / "linear.yaml"
    p.write_text(LINEAR)
    return load_model(p)


@pytest.fixture(scope="module")
def nonlinear_block(tmp_path_factory):
    p = tmp_path_factory.mktemp("ramp") / "nonlinear.yaml"
    p.write_text(NONLINEAR)
    return load_model(p)


@pytest.mark.parametrize("config, tol", [(None, 3e-5), (NewmarkConfig(time_step_s=1e-4), 1e-6), (RK3, 1e-6)],
                         ids=["newmark-1ms", "newmark-0.1ms", "rk3"])
def test_ramped_release_of_a_linear_block_is_the_closed_form(linear_block, config, tol):
    """A rigid block on linear bearings with viscous damping released along x over 20 ms:
    the base acceleration equals the closed form to ``tol`` of its peak (measured 7.8e-6,
    8.9e-8, 2.5e-8), in the Newmark scheme (default 1 ms step, and 0.1 ms) and Drake's RK3
    on the continuous diagram; an instant release differs by the whole peak."""
    u0, T, dt = 0.1, 0.02, 0.005
    exact = _ramped_sdof_acceleration(np.arange(0, 2.0 + 1e-12, dt), u0, T)
    r = simulate(linear_block, Excitation.release(u0, (1.0, 0.0), ramp_s=T), 2.0, output_dt_s=dt, config=config)
    y = r.sensor_accelerations_m_s2[:, 0]
    assert np.max(np.abs(y - exact)) < tol * np.max(np.abs(exact))
    instant = simulate(linear_block, Excitation.release(u0, (1.0, 0.0)), 2.0, output_dt_s=dt, config=config)
    assert np.max(np.abs(instant.sensor_accelerations_m_s2[:, 0] - exact)) > 0.5 * np.max(np.abs(exact))


@pytest.mark.parametrize("config, tol", [(None, 3e-6), pytest.param(RK3_FRICTION, 3e-4, marks=pytest.mark.integration)],
                         ids=["newmark", "rk3"])
def test_ramped_release_books_the_jack_work(nonlinear_block, config, tol):
    """With a 30 ms ramp on rubber bearings and a Coulomb slider, the energy balance (kinetic
    + stored + dissipated = initial + input work, the jack's included) closes to ``tol`` of
    the initial energy (measured 9.6e-7 in the Newmark scheme at 1 ms, 8e-5 in RK3 at accuracy 1e-5:
    drakeiso.diagram.EnergyMeter and the Newmark steps' input work), and the jack's work is
    negative: it resists the motion while it lets go."""
    r = simulate(nonlinear_block, Excitation.release(0.08, (1.0, 0.0), ramp_s=0.03), 1.0, output_dt_s=0.005,
                 config=config)
    assert r.energy_balance_error < tol
    assert r.energy_J["input_ground"][-1] < 0


@pytest.mark.integration
def test_ramped_release_is_the_same_in_both_integrators(nonlinear_block):
    """Rubber bearings, a Coulomb slider off the centre (so the base turns), released along
    [1, 0.3] over 25 ms: the Newmark scheme at 0.1 ms and RK3 at accuracy 1e-5 agree to 3e-3
    of the peak on both channels (measured 1.3e-3; 3.1e-4 at 1e-6)."""
    ex = Excitation.release(0.08, (1.0, 0.3), ramp_s=0.025)
    a = simulate(nonlinear_block, ex, 1.5, 0.005, NewmarkConfig(time_step_s=1e-4)).sensor_accelerations_m_s2
    b = simulate(nonlinear_block, ex, 1.5, 0.005, RK3_FRICTION).sensor_accelerations_m_s2
    assert np.max(np.abs(a - b)) < 3e-3 * np.max(np.abs(b))


def test_newmark_ramp_is_continuous_down_to_the_instant_release(nonlinear_block):
    """In the Newmark scheme (1 ms), ramps of 1 µs, h/2 and h change the response by
    amounts proportional to T_r (the part held, NewmarkSystem._held): the difference from
    the instant release grows linearly from 0 up to T_r = h (d(T_r) = (T_r/h)·d(h) to 2 % of
    d(h)), so the response is continuous at T_r = 0 and the fitted ramp's derivative finite."""
    h = 1e-3

    def run(T):
        return simulate(nonlinear_block, Excitation.release(0.08, (1.0, 0.3), ramp_s=T), 1.5, 0.005,
                        NewmarkConfig(time_step_s=h)).sensor_accelerations_m_s2
    instant = run(0.0)
    peak = np.max(np.abs(instant))
    d = {T: run(T) - instant for T in (1e-6, h / 2, h)}
    assert np.max(np.abs(d[h])) > 1e-3 * peak
    for T in (1e-6, h / 2):
        assert np.max(np.abs(d[T] - T / h * d[h])) < 0.02 * np.max(np.abs(d[h])), T


def test_a_release_ramp_must_be_a_duration():
    with pytest.raises(ValueError, match="release ramp"):
        Excitation.release(0.1, (1.0, 0.0), ramp_s=-0.01)
    with pytest.raises(ValueError, match="release ramp"):
        Excitation.release(0.1, (1.0, 0.0), ramp_s=float("nan"))


def test_a_plain_simulator_with_the_jack_gives_the_ramped_release(linear_block):
    """docs/composition.md: the building diagram and a ReleaseJack in the user's own diagram,
    run by a plain Simulator after SetReleaseState and SetReleaseJack, give the base
    acceleration of the closed form (to 1e-6 of its peak at RK3 accuracy 1e-8)."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
    from pydrake.systems.framework import DiagramBuilder
    from drakeiso.diagram import MakeIsolatedBuildingDiagram, SetReleaseState
    from drakeiso.simulate import ReleaseJack, SetReleaseJack
    b = MakeIsolatedBuildingDiagram(linear_block)
    builder = DiagramBuilder()
    house = builder.AddSystem(b.diagram)
    jack = builder.AddSystem(ReleaseJack(b.layout.nv))
    builder.Connect(jack.get_output_port(), house.GetInputPort("applied_force"))
    builder.ExportInput(house.GetInputPort("ground_acceleration"), "ag")
    diagram = builder.Build()
    sim = Simulator(diagram)
    ApplySimulatorConfig(RK3, sim)
    ctx = sim.get_mutable_context()
    diagram.get_input_port(0).FixValue(ctx, np.zeros(3))
    SetReleaseState(b, ctx, 0.1)
    SetReleaseJack(b, jack, ctx, 0.02)
    sim.Initialize()
    hctx = house.GetMyContextFromRoot(ctx)
    t = np.arange(0, 1.0 + 1e-12, 0.01)
    got = []
    for ti in t:
        sim.AdvanceTo(ti)
        got.append(house.GetOutputPort("sensor_accelerations").Eval(hctx)[0])
    exact = _ramped_sdof_acceleration(t, 0.1, 0.02)
    assert np.max(np.abs(np.array(got) - exact)) < 1e-6 * np.max(np.abs(exact))

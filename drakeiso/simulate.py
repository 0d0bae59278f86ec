"""Run the building diagram: release tests, velocity impulses and ground motions.

Two ways to integrate, chosen by the config:
  * :class:`drakeiso.newmark.NewmarkConfig`: the fixed-step implicit scheme (Newmark's
    average acceleration with return mapping of the bearing laws), a discrete Drake system
    sampled at the output times as it runs.  The default for every model it can step
    (floors moving in the plan, bearings with a fixed-step form; FPS buildings on every DOF,
    drakeiso.fps_newmark): :func:`default_config`.
  * ``SimulatorConfig``: Drake's integrators on the continuous diagram (default RK3 at
    accuracy 1e-6, :data:`CONTINUOUS_CONFIG`) with *dense output*: the outputs are
    evaluated afterwards at the output times from the dense state trajectory.  TFP and
    Bouc–Wen models, and FPS mixed with other bearing laws, run this way.
The physics is the diagram's own (drakeiso.diagram; a plain ``Simulator`` gives the same
results, docs/composition.md).

Excitations (initial states by drakeiso.diagram.SetInitialState):
  * ``release``: every floor displaced by u0 along a plan direction (the superstructure
    undeformed: a static push acts only on the base and moves the rest rigidly), at rest,
    bearing states as after a monotonic quasi-static push; released at t = 0, at once or,
    with ``release_ramp_s`` = T_r > 0, by a jack whose force P = −M·a0 (the generalized
    force that holds that state at rest) falls linearly to 0 over T_r:
    τ_jack(t) = P·max(0, 1 − t/T_r) (:class:`ReleaseJack`; a test rig's release takes some
    milliseconds).
  * ``impulse``: every floor given the same initial plan velocity.
  * ``ground_motion``: ground acceleration history [x, y, z] (m/s²), first-order hold.
"""
from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drakeiso.diagram import IsolatedBuilding, MakeIsolatedBuildingDiagram, SetInitialState
from drakeiso.io.model_file import BuildingModel
from drakeiso.newmark import NewmarkConfig, newmark_system

DEFAULT_CONFIG = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-6,
                                 max_step_size=0.01, use_error_control=True,
                                 publish_every_time_step=False)
"""The continuous diagram's integrator when none is given and the Newmark scheme cannot step
the model."""
CONTINUOUS_CONFIG = DEFAULT_CONFIG
NEWMARK_STEP_S = 0.001
"""Default Newmark step (s): the peers' 1 ms.  On the 25-bearing Solarino release it is
within 3e-4 (NRMSE of the sensor accelerations) of the same scheme at 0.1 ms and of scipy's
RK45 at rtol 1e-8 (docs/benchmarks.md)."""


def default_config(building, output_dt_s: float = 0.005):
    """NewmarkConfig with the largest step ≤ NEWMARK_STEP_S (FPS: FPS_NEWMARK_STEP_S of
    drakeiso.fps_newmark) that divides ``output_dt_s``
    when the scheme can step ``building`` (drakeiso.newmark.newmark_supported), else
    :data:`CONTINUOUS_CONFIG`."""
    from drakeiso.fps_newmark import FPS_NEWMARK_STEP_S, fps_newmark_supported
    from drakeiso.newmark import newmark_supported
    if not newmark_supported(building):
        return CONTINUOUS_CONFIG
    step = FPS_NEWMARK_STEP_S if fps_newmark_supported(building) else NEWMARK_STEP_S
    n = max(1, int(np.ceil(output_dt_s / step - 1e-9)))
    return NewmarkConfig(time_step_s=output_dt_s / n)


@dc.dataclass
class Excitation:
    """What drives a run.  kind: release | impulse | ground_motion | free."""

    kind: str = "release"
    initial_displacement_m: float = 0.0
    direction: tuple = (1.0, 0.0)
    initial_velocity_m_s: tuple = (0.0, 0.0)
    ground_time_s: np.ndarray | None = None
    ground_acceleration_m_s2: np.ndarray | None = None  # (n, 3)
    release_ramp_s: float = 0.0
    """Duration T_r (s) of a release's linear ramp of the jack force (0: at once)."""

    @staticmethod
    def release(u0_m: float, direction=(1.0, 0.0), ramp_s: float = 0.0) -> "Excitation":
        d = np.asarray(direction, float)
        n = np.linalg.norm(d)
        if not np.isfinite(n) or n == 0:
            raise ValueError("release direction must be a non-zero plan vector")
        if not (np.isfinite(ramp_s) and ramp_s >= 0):
            raise ValueError(f"release ramp must be a finite duration >= 0 s, got {ramp_s}")
        return Excitation("release", float(u0_m), tuple(d / n), release_ramp_s=float(ramp_s))

    @staticmethod
    def impulse(velocity_m_s) -> "Excitation":
        return Excitation("impulse", initial_velocity_m_s=tuple(np.asarray(velocity_m_s, float)))

    @staticmethod
    def ground_motion(time_s, acceleration_m_s2) -> "Excitation":
        a = np.asarray(acceleration_m_s2, float)
        if a.ndim == 1:
            a = np.column_stack([a, np.zeros_like(a), np.zeros_like(a)])
        if a.shape[1] == 2:
            a = np.column_stack([a, np.zeros(len(a))])
        return Excitation("ground_motion", ground_time_s=np.asarray(time_s, float), ground_acceleration_m_s2=a)


@dc.dataclass
class SimulationResult:
    """Sampled outputs of one run (SI units)."""

    time_s: np.ndarray
    sensor_names: list
    sensor_accelerations_m_s2: np.ndarray  # (n, n_sensors)
    plant_state: np.ndarray  # (n, nq + nv)
    bearing_names: dict  # kind -> names
    bearing_deformation_m: dict  # kind -> (n, nb, 2)
    bearing_force_N: dict  # kind -> (n, nb, 2), force ON the base
    energy_J: dict  # name -> (n,) arrays
    ground_acceleration_m_s2: np.ndarray  # (n, 3)
    steps: int
    derivative_evaluations: int

    @property
    def energy_balance_error(self) -> float:
        """max_t |E_kin + E_stored + E_pot + E_diss − E_in − E_0| / max(E_0 + E_in) (-)."""
        e = self.energy_J
        return float(np.max(np.abs(e["balance_residual"])) / max(np.max(e["input_total"]), 1e-300))

    def base_displacement_m(self, layout) -> np.ndarray:
        """(n, 2) plan displacement of the base centre of mass."""
        qi = layout.base.q_index
        return np.column_stack([self.plant_state[:, qi[d]] if d in qi else np.zeros(len(self.time_s))
                                for d in ("x", "y")])


def ground_source(builder: DiagramBuilder, excitation: Excitation):
    if excitation.kind == "ground_motion":
        t, a = excitation.ground_time_s, excitation.ground_acceleration_m_s2
        src = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(t, a.T)))
    else:
        src = builder.AddSystem(ConstantVectorSource(np.zeros(3)))
    src.set_name("ground_motion")
    return src


class ReleaseJack(LeafSystem):
    """The jack of a release test: output ``applied_force`` (nv, N and N·m) =
    P·max(0, 1 − t/T_r) per DOF, P the hold force and T_r the ramp (s; 0: no force) of the
    DOF's copy, both numeric parameters (:meth:`set_hold`)."""

    def __init__(self, nv: int):
        super().__init__()
        self._P = self.DeclareNumericParameter(BasicVector(np.zeros(nv)))
        self._T = self.DeclareNumericParameter(BasicVector(np.zeros(nv)))
        self.DeclareVectorOutputPort("applied_force", nv, self._calc, {self.time_ticket(), self.all_parameters_ticket()})

    def set_hold(self, context, hold_N, ramp_s) -> None:
        """Hold force P (nv, N and N·m) and ramp T_r (nv, s) per DOF."""
        context.get_mutable_numeric_parameter(self._P).SetFromVector(np.asarray(hold_N, float))
        context.get_mutable_numeric_parameter(self._T).SetFromVector(np.asarray(ramp_s, float))

    def _calc(self, context, out):
        T = np.asarray(context.get_numeric_parameter(self._T).get_value())
        P = np.asarray(context.get_numeric_parameter(self._P).get_value())
        frac = np.where(T > 0, np.clip(1.0 - context.get_time() / np.where(T > 0, T, 1.0), 0.0, 1.0), 0.0)
        out.SetFromVector(P * frac)


def SetReleaseJack(building: IsolatedBuilding, jack: ReleaseJack, context, ramp_s) -> None:
    """Set ``jack`` (feeding ``building``'s ``applied_force``) in the root ``context``, whose
    initial state is written, to release each copy over its ramp ``ramp_s`` (s, a scalar or
    one per copy; 0: at once, no jack force): P = −M·a0 on a copy with a ramp, a0 the
    generalized acceleration of the state without the jack, so that the state starts at rest."""
    nv = building.layout.nv
    T = np.broadcast_to(np.asarray(ramp_s, float), (building.layout.n_copies,))
    if not np.all(np.isfinite(T) & (T >= 0)):
        raise ValueError(f"release ramps must be finite and >= 0 s, got {T}")
    jc = jack.GetMyMutableContextFromRoot(context)
    jack.set_hold(jc, np.zeros(nv), np.zeros(nv))
    if not np.any(T > 0):
        return
    Tv = T[np.arange(nv) // (nv // len(T))]
    dg = building.diagram
    a0 = dg.GetOutputPort("generalized_acceleration").Eval(dg.GetMyContextFromRoot(context))
    M = building.plant.CalcMassMatrix(building.plant.GetMyContextFromRoot(context))
    jack.set_hold(jc, np.where(Tv > 0, -M @ a0, 0.0), Tv)


def release_ramps(building: IsolatedBuilding, excitations) -> np.ndarray:
    """T_r (s) of each copy's excitation (0 for all but ramped releases)."""
    T = np.array([ex.release_ramp_s if ex.kind == "release" else 0.0 for ex in excitations], float)
    if len(T) != building.layout.n_copies:
        raise ValueError(f"{len(T)} excitations for {building.layout.n_copies} copies")
    return T


def set_initial_conditions(building: IsolatedBuilding, context, excitations):
    """Write the initial state of each copy's excitation into the root ``context``
    (drakeiso.diagram.SetInitialState: releases displace, impulses set velocities)."""
    n = building.layout.n_copies
    disp, vel = np.zeros((n, 2)), np.zeros((n, 2))
    for c, ex in enumerate(excitations):
        if ex.kind == "release":
            disp[c] = ex.initial_displacement_m * np.asarray(ex.direction, float)
        elif ex.kind == "impulse":
            vel[c] = ex.initial_velocity_m_s
    SetInitialState(building, context, disp, vel)


class Runner:
    """A reusable simulator of one building (or a batch of copies) under one excitation
    kind.  Build once, then ``run`` many times: identification changes parameters in the
    context between runs (bank ``set_params``, stiffness ``set_lambdas``) and the
    excitations' amplitudes in ``excitations``.

    The physics is the diagram's own (a plain ``Simulator`` with the same config gives the
    same result, docs/composition.md); this class adds conveniences only: the ground-motion
    source, the initial state of the excitations, dense output sampled at the output times,
    and the energy terms.  The context holds the config's accuracy for error-controlled
    configs only, so that fixed-step runs switch FPS stick–slip at step ends
    (drakeiso.bearings.fps).

    ``config``: a NewmarkConfig (the Newmark diagram steps the building; the continuous
    diagram's context then holds only the parameters and the initial state), a
    SimulatorConfig, or None for :func:`default_config` (the Newmark step is then chosen
    again for each output interval)."""

    def __init__(self, model: BuildingModel | IsolatedBuilding, excitation, config=None):
        self.building = model if isinstance(model, IsolatedBuilding) else MakeIsolatedBuildingDiagram(model)
        self._auto = config is None
        if config is None:
            config = default_config(self.building)
        n = self.building.layout.n_copies
        self.excitations = list(excitation) if isinstance(excitation, (list, tuple)) else [excitation] * n
        if len(self.excitations) != n:
            raise ValueError(f"{len(self.excitations)} excitations for {n} copies")
        builder = DiagramBuilder()
        sys = builder.AddSystem(self.building.diagram)
        src = ground_source(builder, self.excitations[0])
        builder.Connect(src.get_output_port(), sys.GetInputPort("ground_acceleration"))
        self.jack = builder.AddSystem(ReleaseJack(self.building.layout.nv))
        self.jack.set_name("release_jack")
        builder.Connect(self.jack.get_output_port(), sys.GetInputPort("applied_force"))
        self.root = builder.Build()
        self.sys = sys
        self.src = src
        self.config = config
        self.newmark = None
        if isinstance(config, NewmarkConfig):
            # the continuous diagram holds the parameters and the initial state; the
            # Newmark system steps it (drakeiso.newmark)
            self.context = self.root.CreateDefaultContext()
            self._build_newmark(config)
        else:
            self.simulator = Simulator(self.root)
            ApplySimulatorConfig(config, self.simulator)
            self.context = self.simulator.get_mutable_context()
            if config.use_error_control:  # witness isolation needs it (drakeiso.bearings.fps)
                self.context.SetAccuracy(config.accuracy)
        lay = self.building.layout
        # floors that move in the plan only: the dense output's derivative at the steps gives
        # v̇ for the sensors (see _sample_fast)
        self._plan_only = all(not ({"z", "rx", "ry"} & set(d)) for d in lay.body_dofs)

    def _build_newmark(self, config, output_dt_s=None):
        """The Newmark diagram; with ``output_dt_s`` one discrete update per output interval
        (NewmarkConfig.steps_per_update).  The ground motion is handed over as samples (zeros
        for releases and impulses), so a_g(t_{n+1}) enters each step's equilibrium."""
        if output_dt_s is not None:
            config = dc.replace(config, steps_per_update=int(round(output_dt_s / config.time_step_s)))
        self._nm_update = config.steps_per_update
        ex = self.excitations[0]
        self._nm_ground = ex
        gm = ((ex.ground_time_s, ex.ground_acceleration_m_s2) if ex.kind == "ground_motion"
              else (np.array([0.0, 1.0]), np.zeros((2, 3))))
        builder = DiagramBuilder()
        self.newmark = builder.AddSystem(newmark_system(self.building, config, gm))
        self.newmark.set_name("newmark_building")
        src = ground_source(builder, ex)
        builder.Connect(src.get_output_port(), self.newmark.GetInputPort("ground_acceleration"))
        self._nm_root = builder.Build()
        self._nm_src = src
        old = getattr(self, "simulator", None)
        self.simulator = Simulator(self._nm_root)
        if old is not None:  # a monitor or real-time rate set on the previous one carries over
            if old.get_monitor() is not None:
                self.simulator.set_monitor(old.get_monitor())
            self.simulator.set_target_realtime_rate(old.get_target_realtime_rate())
        self._nm_ctx = self.newmark.GetMyMutableContextFromRoot(self.simulator.get_mutable_context())

    def prepare(self, output_dt_s: float) -> "Runner":
        """Build the simulator for runs sampled every ``output_dt_s`` (s) now, so that a
        monitor or a real-time rate set on ``self.simulator`` afterwards is the one the run
        uses (the Newmark diagram takes one discrete update per output interval)."""
        if self.newmark is not None:
            ratio = output_dt_s / self.config.time_step_s
            if self._auto and abs(ratio - round(ratio)) > 1e-9:
                self.config = default_config(self.building, output_dt_s)
            if abs(output_dt_s / self.config.time_step_s - round(output_dt_s / self.config.time_step_s)) <= 1e-9 \
                    and self._nm_update != int(round(output_dt_s / self.config.time_step_s)):
                self._build_newmark(self.config, output_dt_s)
        return self

    def plant_state_of(self, root_context) -> np.ndarray:
        """The plant state [q; v] in the root context of ``self.simulator`` (either diagram)."""
        if self.newmark is not None:
            return self.newmark.GetOutputPort("plant_state").Eval(self.newmark.GetMyContextFromRoot(root_context))
        return self.building.plant.GetPositionsAndVelocities(self.building.plant.GetMyContextFromRoot(root_context))

    def _run_newmark(self, duration_s, output_dt_s, energy):
        """A run of the Newmark diagram, sampled at the output times as it goes (nothing
        dense is kept, so a batch's memory does not grow with the number of steps)."""
        ratio = output_dt_s / self.config.time_step_s
        if self._auto and abs(ratio - round(ratio)) > 1e-9:
            self.config = default_config(self.building, output_dt_s)
            self._build_newmark(self.config)
        b, nm, ctx = self.building, self.newmark, self._nm_ctx
        if abs(output_dt_s / self.config.time_step_s - round(output_dt_s / self.config.time_step_s)) > 1e-9:
            raise ValueError(f"output_dt_s = {output_dt_s} s is not a multiple of the Newmark step "
                             f"{self.config.time_step_s} s")
        if self._nm_update != int(round(output_dt_s / self.config.time_step_s)) or not _same_ground(
                self._nm_ground, self.excitations[0]):
            self._build_newmark(self.config, output_dt_s)
            nm, ctx = self.newmark, self._nm_ctx
        self.simulator.get_mutable_context().SetTime(0.0)
        set_initial_conditions(b, self.context, self.excitations)
        nm.copy_parameters_from(self.context, ctx)
        pc = b.plant.GetMyContextFromRoot(self.context)
        z = [bank.GetMyContextFromRoot(self.context).get_continuous_state_vector().CopyToVector()[
            : bank.nb * bank.n_states_per_bearing] for bank in nm.banks]
        nm.set_release_ramp(ctx, release_ramps(b, self.excitations))
        ex = self.excitations[0]
        ag0 = ex.ground_acceleration_m_s2[0] if ex.kind == "ground_motion" else np.zeros(3)
        nm.set_initial_state(ctx, b.plant.GetPositions(pc), b.plant.GetVelocities(pc), z, ag0)
        nm.unconverged_steps = 0
        self.simulator.Initialize()
        n_out = int(np.floor(duration_s / output_dt_s + 1e-9)) + 1
        times = np.arange(n_out) * output_dt_s
        X = np.zeros((n_out, ctx.get_discrete_state_vector().size()))
        nbp = sum(bank.nb for bank in nm.banks)
        D, F, S = (np.zeros((n_out, nbp, 2)), np.zeros((n_out, nbp, 2)), np.zeros(n_out)) if energy else (None,) * 3
        for i, t in enumerate(times):
            if t > 0:
                self.simulator.AdvanceTo(t)
            X[i] = ctx.get_discrete_state_vector().CopyToVector()
            if energy:
                D[i], F[i], S[i] = nm.point_forces(ctx)
        if nm.unconverged_steps:
            import warnings
            warnings.warn(f"Newmark: {nm.unconverged_steps} steps did not converge in "
                          f"{self.config.max_iterations} Newton iterations", RuntimeWarning)
        steps = int(round(duration_s / self.config.time_step_s))
        if ex.kind == "ground_motion":
            ag = np.column_stack([np.interp(times, ex.ground_time_s, ex.ground_acceleration_m_s2[:, j], right=0.0)
                                  for j in range(3)])
        else:
            ag = np.zeros((n_out, 3))
        nv = b.layout.nv
        sens = b.sensors.model(X[:, :nv], X[:, nv:2 * nv], X[:, 2 * nv:3 * nv], ag)
        bd, bf, en = {}, {}, {}
        if energy:
            for j, k in enumerate(b.banks):
                sl = slice(nm._bpofs[j], nm._bpofs[j + 1])
                bd[k], bf[k] = D[:, sl], F[:, sl]
            en = self._newmark_energy(X, S)
        names = b.model.sensor_names()
        if b.layout.n_copies > 1:
            names = [f"c{c}_{nm_}" for c in range(b.layout.n_copies) for nm_ in names]
        return SimulationResult(times, names, sens, X[:, : 2 * nv], {k: bank.names for k, bank in b.banks.items()},
                                bd, bf, en, ag, steps, steps)

    def _newmark_energy(self, X, bearing_stored):
        """Energy terms of a Newmark run (J): kinetic ½vᵀMv, the superstructure's ½qᵀKq, the
        bearings' stored energy, and the dissipated and input work the steps booked."""
        nm = self.newmark
        if hasattr(nm, "energy_terms"):  # FPS (drakeiso.fps_newmark)
            return nm.energy_terms(self._nm_ctx, X, bearing_stored)
        nv, C = nm.nv, nm.C
        Kb, _ = nm.linear_blocks(np.asarray(self._nm_ctx.get_numeric_parameter(nm._lam).get_value()).reshape(C, 2))
        Q, V = X[:, :nv].reshape(len(X), C, -1), X[:, nv:2 * nv].reshape(len(X), C, -1)
        kin = 0.5 * np.einsum("tci,cij,tcj->t", V, nm.Mb, V)
        pot = 0.5 * np.einsum("tci,cij,tcj->t", Q, Kb, Q)
        E = X[:, 3 * nv + nm.nz:]
        en = {"kinetic": kin, "potential": np.zeros(len(X)), "stiffness_stored": pot,
              "bearing_stored": bearing_stored, "superstructure_damping": E[:, nm.n_banks],
              "dissipated_total": E[:, :-1].sum(1), "input_ground": E[:, -1]}
        for j, kind in enumerate(nm.kinds):
            en[f"{kind}_dissipated"] = E[:, j]
        en["mechanical"] = kin + pot + bearing_stored
        en["input_total"] = en["mechanical"][0] + en["input_ground"]
        en["balance_residual"] = en["mechanical"] + en["dissipated_total"] - en["input_total"]
        return en

    @property
    def excitation(self):
        return self.excitations[0]

    @excitation.setter
    def excitation(self, ex):
        self.excitations = [ex] * len(self.excitations)

    def subcontext(self, system):
        return system.GetMyMutableContextFromRoot(self.context)

    def run(self, duration_s: float, output_dt_s: float = 0.005, energy: bool = True) -> SimulationResult:
        """Integrate from the excitations' initial state; ``energy=False`` samples only the
        sensors and states (faster)."""
        if self.newmark is not None:
            return self._run_newmark(duration_s, output_dt_s, energy)
        ctx = self.context
        ctx.SetTime(0.0)
        ctx.SetContinuousState(np.zeros(ctx.num_continuous_states()))
        set_initial_conditions(self.building, ctx, self.excitations)
        self._hold_release(ctx)
        integ = self.simulator.get_mutable_integrator()
        self.simulator.Initialize()
        integ.StartDenseIntegration()
        self.simulator.AdvanceTo(duration_s)
        traj = integ.StopDenseIntegration()
        n_out = int(np.floor(duration_s / output_dt_s + 1e-9)) + 1
        times = np.arange(n_out) * output_dt_s
        return self._sample(traj, times, energy, integ.get_num_steps_taken(),
                            integ.get_num_derivative_evaluations())

    def _hold_release(self, ctx) -> None:
        SetReleaseJack(self.building, self.jack, ctx, release_ramps(self.building, self.excitations))

    def _knot_sampling(self, times) -> bool:
        """Fixed-step run whose output times all fall on integrator steps: the dense
        output's derivative there is the system's exact time derivative."""
        c = self.config
        if c.use_error_control or len(times) < 2:
            return False
        ratio = (times[1] - times[0]) / c.max_step_size
        return abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1

    def _sample_fast(self, traj, times, steps, nderiv):
        """Sensor accelerations from the dense trajectory's derivative at integrator steps
        (no per-sample evaluation of the diagram); None when the layout does not allow it."""
        b = self.building
        nq, nv = b.layout.nq, b.layout.nv
        X = traj.vector_values(np.minimum(times, traj.end_time()).tolist())
        probe = self.root.CreateDefaultContext()
        probe.SetContinuousState(X[:, 0])
        x0 = b.plant.GetPositionsAndVelocities(b.plant.GetMyContextFromRoot(probe))
        if not np.array_equal(x0, X[: nq + nv, 0]):
            return None  # the plant's state is not at the front of the diagram's state
        D = traj.derivative(1).vector_values(np.minimum(times, traj.end_time()).tolist())
        ex = self.excitations[0]
        if ex.kind == "ground_motion":
            ag = np.column_stack([np.interp(times, ex.ground_time_s, ex.ground_acceleration_m_s2[:, j]) for j in range(3)])
        else:
            ag = np.zeros((len(times), 3))
        states = X[: nq + nv].T
        sens = b.sensors.model(states[:, :nq], states[:, nq:], D[nq: nq + nv].T, ag)
        names = b.model.sensor_names()
        if b.layout.n_copies > 1:
            names = [f"c{c}_{nm}" for c in range(b.layout.n_copies) for nm in names]
        return SimulationResult(times, names, sens, states, {k: bank.names for k, bank in b.banks.items()},
                                {}, {}, {}, ag, steps, nderiv)

    def _sample(self, traj, times, energy, steps, nderiv):
        if not energy and self._plan_only and self._knot_sampling(times):
            out = self._sample_fast(traj, times, steps, nderiv)
            if out is not None:
                return out
        b = self.building
        eval_ctx = self.root.CreateDefaultContext()
        eval_ctx.get_mutable_parameters().SetFrom(self.context.get_parameters())
        dctx = self.sys.GetMyMutableContextFromRoot(eval_ctx)
        pc = b.plant.GetMyMutableContextFromRoot(eval_ctx)
        acc_port = self.sys.GetOutputPort("generalized_acceleration")
        sctx = self.src.GetMyContextFromRoot(eval_ctx)
        n, nq, nv = len(times), b.layout.nq, b.layout.nv
        X = traj.vector_values(np.minimum(times, traj.end_time()).tolist()).T
        states = np.zeros((n, nq + nv))
        vdot = np.zeros((n, nv))
        ag = np.zeros((n, 3))
        bd = {k: np.zeros((n, bank.nb, 2)) for k, bank in b.banks.items()}
        bf = {k: np.zeros((n, bank.nb, 2)) for k, bank in b.banks.items()}
        en = {k: np.zeros(n) for k in ("kinetic", "potential", "stiffness_stored", "bearing_stored",
                                       "superstructure_damping", "input_ground")}
        for k in b.banks:
            en[f"{k}_dissipated"] = np.zeros(n)
        for i, t in enumerate(times):
            eval_ctx.SetTime(t)
            eval_ctx.SetContinuousState(X[i])
            states[i] = b.plant.GetPositionsAndVelocities(pc)
            ag[i] = self.src.get_output_port().Eval(sctx)
            vdot[i] = acc_port.Eval(dctx)
            if not energy:
                continue
            for k, bank in b.banks.items():
                bctx = bank.GetMyContextFromRoot(eval_ctx)
                bd[k][i] = bank.GetOutputPort("deformation").Eval(bctx).reshape(-1, 2)
                bf[k][i] = bank.GetOutputPort("force").Eval(bctx).reshape(-1, 2)
                en["bearing_stored"][i] += bank.GetOutputPort("stored_energy").Eval(bctx)[0]
                en[f"{k}_dissipated"][i] = bank.dissipated_energy(bctx.get_continuous_state_vector().CopyToVector())
            en["kinetic"][i] = b.plant.CalcKineticEnergy(pc)
            en["potential"][i] = b.plant.CalcPotentialEnergy(pc)
            if b.stiffness is not None:
                sc = b.stiffness.GetMyContextFromRoot(eval_ctx)
                en["stiffness_stored"][i] = b.stiffness.GetOutputPort("stored_energy").Eval(sc)[0]
                en["superstructure_damping"][i] = b.stiffness.dissipated_energy(sc.get_continuous_state_vector().CopyToVector())
            if getattr(b, "fps_tie", None) is not None:
                tc = b.fps_tie.GetMyContextFromRoot(eval_ctx)
                en["bearing_stored"][i] += b.fps_tie.GetOutputPort("stored_energy").Eval(tc)[0]
                en["superstructure_damping"][i] += b.fps_tie.dissipated_energy(tc.get_continuous_state_vector().CopyToVector())
            en["input_ground"][i] = b.energy_meter.input_energy(
                b.energy_meter.GetMyContextFromRoot(eval_ctx).get_continuous_state_vector().CopyToVector())
        sens = b.sensors.model(states[:, :nq], states[:, nq:], vdot, ag)
        if energy:
            en["potential"] -= en["potential"][0]  # gravity potential relative to the start
            stored = en["kinetic"] + en["potential"] + en["stiffness_stored"] + en["bearing_stored"]
            dissipated = en["superstructure_damping"] + sum(en[f"{k}_dissipated"] for k in b.banks)
            en["dissipated_total"] = dissipated
            en["mechanical"] = stored
            en["input_total"] = stored[0] + en["input_ground"]
            en["balance_residual"] = stored + dissipated - en["input_total"]
        names = b.model.sensor_names()
        if b.layout.n_copies > 1:
            names = [f"c{c}_{nm}" for c in range(b.layout.n_copies) for nm in names]
        return SimulationResult(times, names, sens, states,
                                {k: bank.names for k, bank in b.banks.items()}, bd, bf, en, ag,
                                steps, nderiv)


def _same_ground(a: Excitation, b: Excitation) -> bool:
    """True when two excitations have the same ground-acceleration history (or none)."""
    if (a.kind == "ground_motion") != (b.kind == "ground_motion"):
        return False
    return a.kind != "ground_motion" or (np.array_equal(a.ground_time_s, b.ground_time_s) and np.array_equal(
        a.ground_acceleration_m_s2, b.ground_acceleration_m_s2))


def simulate(model: BuildingModel, excitation: Excitation, duration_s: float,
             output_dt_s: float = 0.005, config=None) -> SimulationResult:
    """One run of ``model`` under ``excitation`` (see :class:`Runner`; ``config`` None:
    :func:`default_config`)."""
    if config is None:
        building = model if isinstance(model, IsolatedBuilding) else MakeIsolatedBuildingDiagram(model)
        return Runner(building, excitation, default_config(building, output_dt_s)).run(duration_s, output_dt_s)
    return Runner(model, excitation, config).run(duration_s, output_dt_s)

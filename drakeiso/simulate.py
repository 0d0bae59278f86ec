"""Run the building diagram: release tests, velocity impulses and ground motions.

Integration uses Drake's error-controlled integrators (``SimulatorConfig``; default RK3 at
accuracy 1e-6) with *dense output*: nothing forces steps at the output rate; the outputs
(sensor accelerations, bearing forces, energies) are evaluated afterwards at the requested
output times from the dense state trajectory.

Excitations (REFERENCE.md, issue "core"):
  * ``release``: every floor displaced by u0 along a plan direction (the superstructure
    undeformed: a static push acts only on the base and moves the rest rigidly), at rest,
    bearing states as after a monotonic quasi-static push; released at t = 0.
  * ``impulse``: every floor given the same initial plan velocity.
  * ``ground_motion``: ground acceleration history [x, y, z] (m/s²), first-order hold.
"""
from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drakeiso.diagram import IsolatedBuilding, MakeIsolatedBuildingDiagram
from drakeiso.io.model_file import BuildingModel

DEFAULT_CONFIG = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-6,
                                 max_step_size=0.01, use_error_control=True,
                                 publish_every_time_step=False)


@dc.dataclass
class Excitation:
    """What drives a run.  kind: release | impulse | ground_motion | free."""

    kind: str = "release"
    initial_displacement_m: float = 0.0
    direction: tuple = (1.0, 0.0)
    initial_velocity_m_s: tuple = (0.0, 0.0)
    ground_time_s: np.ndarray | None = None
    ground_acceleration_m_s2: np.ndarray | None = None  # (n, 3)

    @staticmethod
    def release(u0_m: float, direction=(1.0, 0.0)) -> "Excitation":
        d = np.asarray(direction, float)
        n = np.linalg.norm(d)
        if not np.isfinite(n) or n == 0:
            raise ValueError("release direction must be a non-zero plan vector")
        return Excitation("release", float(u0_m), tuple(d / n))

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


def set_initial_conditions(building: IsolatedBuilding, context, excitation: Excitation):
    """Write the excitation's initial state into the root ``context``."""
    plant, layout = building.plant, building.layout
    pc = plant.GetMyMutableContextFromRoot(context)
    q = np.zeros(layout.nq)
    v = np.zeros(layout.nv)
    for dofs in layout.body_dofs:
        for j, name in enumerate(("x", "y")):
            if name in dofs:
                if excitation.kind == "release":
                    q[dofs[name][0]] = excitation.initial_displacement_m * excitation.direction[j]
                elif excitation.kind == "impulse":
                    v[dofs[name][1]] = excitation.initial_velocity_m_s[j]
    plant.SetPositions(pc, q)
    plant.SetVelocities(pc, v)
    x = np.concatenate([q, v])
    for bank in building.banks.values():
        bank.set_push_state(bank.GetMyMutableContextFromRoot(context), x)
        if hasattr(bank, "set_equilibrium"):  # FPS: vertical equilibrium of the base
            bank.set_equilibrium(bank.GetMyMutableContextFromRoot(context), plant, pc)


class Runner:
    """A reusable simulator of one building under one excitation kind.

    Build once, then ``run`` many times (identification changes parameters in the context
    between runs through ``building``'s numeric parameters)."""

    def __init__(self, model: BuildingModel | IsolatedBuilding, excitation: Excitation,
                 config: SimulatorConfig = DEFAULT_CONFIG):
        self.building = model if isinstance(model, IsolatedBuilding) else MakeIsolatedBuildingDiagram(model)
        builder = DiagramBuilder()
        sys = builder.AddSystem(self.building.diagram)
        src = ground_source(builder, excitation)
        builder.Connect(src.get_output_port(), sys.GetInputPort("ground_acceleration"))
        self.root = builder.Build()
        self.sys = sys
        self.excitation = excitation
        self.config = config
        self.simulator = Simulator(self.root)
        ApplySimulatorConfig(config, self.simulator)
        self.context = self.simulator.get_mutable_context()
        self.context.SetAccuracy(config.accuracy)

    def subcontext(self, system):
        return system.GetMyMutableContextFromRoot(self.context)

    def run(self, duration_s: float, output_dt_s: float = 0.005, energy: bool = True) -> SimulationResult:
        b = self.building
        ctx = self.context
        ctx.SetTime(0.0)
        x0 = ctx.get_continuous_state_vector().CopyToVector()
        ctx.SetContinuousState(np.zeros_like(x0))
        set_initial_conditions(b, ctx, self.excitation)
        integ = self.simulator.get_mutable_integrator()
        self.simulator.Initialize()
        integ.StartDenseIntegration()
        self.simulator.AdvanceTo(duration_s)
        traj = integ.StopDenseIntegration()
        n_out = int(np.floor(duration_s / output_dt_s + 1e-9)) + 1
        times = np.arange(n_out) * output_dt_s
        return self._sample(traj, times, energy, integ.get_num_steps_taken(),
                            integ.get_num_derivative_evaluations())

    def _sample(self, traj, times, energy, steps, nderiv):
        b = self.building
        eval_ctx = self.root.CreateDefaultContext()
        eval_ctx.SetAccuracy(self.config.accuracy)
        params = self.context.get_parameters()
        eval_ctx.get_mutable_parameters().SetFrom(params)
        dctx = self.sys.GetMyMutableContextFromRoot(eval_ctx)
        pc = b.plant.GetMyMutableContextFromRoot(eval_ctx)
        sens_port = self.sys.GetOutputPort("sensor_accelerations")
        state_port = self.sys.GetOutputPort("plant_state")
        src = self.root.GetSubsystemByName("ground_motion")
        ag_port = src.get_output_port()
        sctx = src.GetMyContextFromRoot(eval_ctx)
        n = len(times)
        sens = np.zeros((n, b.sensors.n))
        states = np.zeros((n, b.layout.nq + b.layout.nv))
        ag = np.zeros((n, 3))
        bd = {k: np.zeros((n, bank.nb, 2)) for k, bank in b.banks.items()}
        bf = {k: np.zeros((n, bank.nb, 2)) for k, bank in b.banks.items()}
        en = {k: np.zeros(n) for k in ("kinetic", "potential", "stiffness_stored", "bearing_stored",
                                       "superstructure_damping", "input_ground")}
        for k in b.banks:
            en[f"{k}_dissipated"] = np.zeros(n)
        for i, t in enumerate(times):
            eval_ctx.SetTime(t)
            eval_ctx.SetContinuousState(traj.value(min(t, traj.end_time())).ravel())
            sens[i] = sens_port.Eval(dctx)
            states[i] = state_port.Eval(dctx)
            ag[i] = ag_port.Eval(sctx)
            for k, bank in b.banks.items():
                bctx = bank.GetMyContextFromRoot(eval_ctx)
                bd[k][i] = bank.GetOutputPort("deformation").Eval(bctx).reshape(-1, 2)
                bf[k][i] = bank.GetOutputPort("force").Eval(bctx).reshape(-1, 2)
                if energy:
                    en["bearing_stored"][i] += bank.GetOutputPort("stored_energy").Eval(bctx)[0]
                    en[f"{k}_dissipated"][i] = bank.dissipated_energy(
                        bctx.get_continuous_state_vector().CopyToVector())
            if energy:
                en["kinetic"][i] = b.plant.CalcKineticEnergy(pc)
                en["potential"][i] = b.plant.CalcPotentialEnergy(pc)
                if b.stiffness is not None:
                    sc = b.stiffness.GetMyContextFromRoot(eval_ctx)
                    en["stiffness_stored"][i] = b.stiffness.GetOutputPort("stored_energy").Eval(sc)[0]
                    en["superstructure_damping"][i] = sc.get_continuous_state_vector()[0]
                mc = b.energy_meter.GetMyContextFromRoot(eval_ctx)
                en["input_ground"][i] = mc.get_continuous_state_vector()[0]
        if energy:
            stored = en["kinetic"] + en["potential"] + en["stiffness_stored"] + en["bearing_stored"]
            dissipated = en["superstructure_damping"] + sum(en[f"{k}_dissipated"] for k in b.banks)
            en["dissipated_total"] = dissipated
            en["mechanical"] = stored
            en["input_total"] = stored[0] + en["input_ground"]
            en["balance_residual"] = stored + dissipated - en["input_total"]
        return SimulationResult(times, b.model.sensor_names(), sens, states,
                                {k: bank.names for k, bank in b.banks.items()}, bd, bf, en, ag,
                                steps, nderiv)


def simulate(model: BuildingModel, excitation: Excitation, duration_s: float,
             output_dt_s: float = 0.005, config: SimulatorConfig = DEFAULT_CONFIG) -> SimulationResult:
    """One run of ``model`` under ``excitation`` (see :class:`Runner`)."""
    return Runner(model, excitation, config).run(duration_s, output_dt_s)

"""``MakeIsolatedBuildingDiagram``: the building model as one Drake diagram.

    ground_acceleration (3, m/s²) ──► MatrixGain G (−m·a_g per body) ──┐
    applied_force (nv, N | N·m; zero when unconnected) ────────────────┤
    plant_state ──► CondensedStiffness (λk, λc) ───────────────────────┤
    plant_state [, v̇] ──► bearing banks (one LeafSystem per kind) ─────┼─► Adder ─► plant
    plant_state, v̇, a_g ──► SensorSystem ──► sensor_accelerations       │
    plant_state, a_g, τ ──► EnergyMeter (∫ input power)                 │
                                                                       ┘
Exported ports: inputs ``ground_acceleration`` (3, m/s²; must be connected or fixed) and
``applied_force`` (nv generalized forces in the plant's velocity order, N on translational
and N·m on rotational DOFs; zero when neither connected nor fixed); outputs
``sensor_accelerations``, ``plant_state``, ``generalized_acceleration``, and
``<kind>_force``/``<kind>_deformation`` for each bearing kind present (the names of
drakeiso.bearings.registry.KINDS), and ``fps_normal_force`` (N per FPS bearing).

The diagram carries all of its physics: a plain ``Simulator`` on it (or on any diagram that
contains it) gives the results of drakeiso.simulate, once :func:`SetInitialState` (or
:func:`SetReleaseState`) has written the initial state.  The FPS bank reads the plant's
generalized acceleration through a declared port (drakeiso.bearings.fps).
"""
from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Adder, ConstantVectorSource, MatrixGain

from drakeiso.bearings.base import energy_scale_J
from drakeiso.bearings import registry
from drakeiso.bearings.fps import SuperstructureTie
from drakeiso.io.model_file import BuildingModel
from drakeiso.sensors import SensorSystem
from drakeiso.superstructure import CondensedStiffness, PlantLayout, add_building_to_plant


class AppliedForceInput(LeafSystem):
    """Pass-through of the exported ``applied_force`` input (nv generalized forces, N or
    N·m): its output is the input's value, or zero when the input is neither connected nor
    fixed (so the diagram runs without it)."""

    def __init__(self, nv: int):
        super().__init__()
        self.nv = nv
        self._u = self.DeclareVectorInputPort("applied_force", nv)
        self.DeclareVectorOutputPort("generalized_force", nv, self._calc)

    def _calc(self, context, out):
        out.SetFromVector(self._u.Eval(context) if self._u.HasValue(context) else np.zeros(self.nv))


class EnergyMeter(LeafSystem):
    """Accumulates the input energy of the ground motion and the applied forces,
    E_in = ∫ (G·a_g + τ_applied)·v dt (state in units of ``energy_scale_J``)."""

    def __init__(self, G: np.ndarray, nq: int, energy_scale: float = 1.0):
        super().__init__()
        self.G, self.nq, self.energy_scale_J = G, nq, energy_scale
        self._ag = self.DeclareVectorInputPort("ground_acceleration", 3)
        self._x = self.DeclareVectorInputPort("plant_state", nq + G.shape[0])
        self._f = self.DeclareVectorInputPort("applied_force", G.shape[0])
        self.DeclareContinuousState(1)

    def DoCalcTimeDerivatives(self, context, derivatives):
        v = self._x.Eval(context)[self.nq:]
        f = self.G @ self._ag.Eval(context)
        if self._f.HasValue(context):
            f = f + self._f.Eval(context)
        derivatives.get_mutable_vector().SetAtIndex(0, float(f @ v) / self.energy_scale_J)

    def input_energy(self, state_vector) -> float:
        """Input energy (J) from this system's continuous state."""
        return float(state_vector[0]) * self.energy_scale_J


@dc.dataclass
class IsolatedBuilding:
    """The built diagram and handles to its parts."""

    diagram: object
    model: BuildingModel  # of copy 0 (all copies share the structure)
    layout: PlantLayout
    plant: MultibodyPlant
    banks: dict  # kind -> BearingBank
    stiffness: CondensedStiffness | None
    sensors: SensorSystem
    energy_meter: EnergyMeter
    fps_tie: SuperstructureTie | None = None  # FPS under a flexible multi-floor superstructure
    applied_force: AppliedForceInput | None = None

    def subcontext(self, root_context, system):
        return system.GetMyMutableContextFromRoot(root_context)


def bank_specs(model: BuildingModel):
    """Group the model's bearings by kind: kind -> (class, bearing indices, param rows)
    (drakeiso.bearings.registry.bank_specs)."""
    return registry.bank_specs(model)


def bearing_arm_m(model: BuildingModel, b, base_com):
    """Plan position of a bearing relative to the base body's centre of mass, m.  The lumped
    device of Table 1 acts at that centre of mass (the building's when it is rigid)."""
    if b.lumped:
        return b.position_m - model.floors[0].com_m
    return b.position_m - base_com


def MakeIsolatedBuildingDiagram(model: BuildingModel, lambda_k: float | None = None,
                                lambda_c: float | None = None, copies: int = 1) -> IsolatedBuilding:
    """Build the diagram of ``model`` (λk, λc default to the model file's).

    ``copies`` > 1 builds a batch: that many independent copies of the building in one
    plant, each bearing system holding the bearings of all copies (copy-major), so one
    Python evaluation serves every copy.  Copies share the ground-acceleration input and
    the integrator; their parameters and initial conditions are set per copy."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(0.0))
    plant.set_name("plant")
    plant.mutable_gravity_field().set_gravity_vector([0, 0, -model.gravity_m_s2])
    base_dofs = registry.base_dofs(model)
    flexible_fps = bool(base_dofs) and not model.rigid and len(model.floors) > 1
    layout = add_building_to_plant(plant, model, base_extra_dofs=base_dofs, copies=copies,
                                   upper_extra_dofs=("z",) if flexible_fps else ())
    nq, nv = layout.nq, layout.nv
    state = plant.get_state_output_port()

    forces = []
    escale = energy_scale_J(model.total_mass_kg * copies)
    G = layout.ground_force_matrix()
    ground = builder.AddSystem(MatrixGain(G))
    ground.set_name("ground_inertia_force")
    forces.append(ground.get_output_port())

    stiffness = None
    if not model.rigid and np.any(model.K):
        stiffness = builder.AddSystem(CondensedStiffness(
            layout, model.K, model.lambda_k if lambda_k is None else lambda_k,
            model.lambda_c if lambda_c is None else lambda_c, model.damping_convention))
        stiffness.set_name("condensed_stiffness")
        stiffness.energy_scale_J = escale
        builder.Connect(state, stiffness.get_input_port())
        forces.append(stiffness.GetOutputPort("generalized_force"))

    base_com = layout.body_com_m[0][:2]
    banks = {}
    for kind, (cls, idx, rows) in bank_specs(model).items():
        pos = np.array([bearing_arm_m(model, model.bearings[i], base_com) for i in idx])
        pos = np.tile(pos, (copies, 1))
        names = [model.bearings[i].name for i in idx]
        if copies > 1:
            names = [f"c{c}_{n}" for c in range(copies) for n in names]
        extra = registry.kind(kind).system_kwargs(layout, plant)
        bank = builder.AddSystem(cls(layout.base, pos, np.tile(np.array(rows), (copies, 1)), names, **extra))
        bank.set_name(kind)
        bank.energy_scale_J = escale
        builder.Connect(state, bank.GetInputPort("plant_state"))
        if bank.HasInputPort("generalized_acceleration"):  # FPS: the decision at v = 0
            builder.Connect(plant.get_generalized_acceleration_output_port(),
                            bank.GetInputPort("generalized_acceleration"))
        forces.append(bank.GetOutputPort("generalized_force"))
        builder.ExportOutput(bank.GetOutputPort("force"), f"{kind}_force")
        builder.ExportOutput(bank.GetOutputPort("deformation"), f"{kind}_deformation")
        if bank.HasOutputPort("normal_force"):  # FPS: N per bearing (N)
            builder.ExportOutput(bank.GetOutputPort("normal_force"), f"{kind}_normal_force")
        banks[kind] = bank

    tie = None
    if flexible_fps:
        tie = builder.AddSystem(SuperstructureTie(layout, model))
        tie.set_name("fps_superstructure_tie")
        tie.energy_scale_J = escale
        builder.Connect(state, tie.GetInputPort("plant_state"))
        if stiffness is not None:
            builder.Connect(stiffness.GetOutputPort("generalized_force"), tie.GetInputPort("stiffness_force"))
        else:
            zero = builder.AddSystem(ConstantVectorSource(np.zeros(nv)))
            builder.Connect(zero.get_output_port(), tie.GetInputPort("stiffness_force"))
        forces.append(tie.GetOutputPort("generalized_force"))
        banks["fps"].tie = tie

    applied = builder.AddSystem(AppliedForceInput(nv))
    applied.set_name("applied_force")
    forces.append(applied.get_output_port())

    adder = builder.AddSystem(Adder(len(forces), nv))
    adder.set_name("generalized_force_sum")
    for i, port in enumerate(forces):
        builder.Connect(port, adder.get_input_port(i))
    builder.Connect(adder.get_output_port(), plant.get_applied_generalized_force_input_port())

    sensors = builder.AddSystem(SensorSystem(layout, model))
    sensors.set_name("sensors")
    builder.Connect(state, sensors.GetInputPort("plant_state"))
    builder.Connect(plant.get_generalized_acceleration_output_port(),
                    sensors.GetInputPort("generalized_acceleration"))
    meter = builder.AddSystem(EnergyMeter(G, nq, escale))
    meter.set_name("energy_meter")
    builder.Connect(state, meter.GetInputPort("plant_state"))
    builder.Connect(applied.get_output_port(), meter.GetInputPort("applied_force"))

    # one exported input feeds the three consumers of the ground acceleration
    builder.ExportInput(ground.get_input_port(), "ground_acceleration")
    builder.ExportInput(applied.get_input_port(), "applied_force")
    builder.ConnectToSame(ground.get_input_port(), sensors.GetInputPort("ground_acceleration"))
    builder.ConnectToSame(ground.get_input_port(), meter.GetInputPort("ground_acceleration"))
    builder.ExportOutput(sensors.get_output_port(), "sensor_accelerations")
    builder.ExportOutput(state, "plant_state")
    builder.ExportOutput(plant.get_generalized_acceleration_output_port(), "generalized_acceleration")
    diagram = builder.Build()
    diagram.set_name(f"isolated_building[{model.name}]")
    return IsolatedBuilding(diagram, model, layout, plant, banks, stiffness, sensors, meter, tie, applied)


def _per_copy(value, n_copies: int, name: str) -> np.ndarray:
    a = np.asarray(value, float)
    if a.shape == (2,):
        a = np.tile(a, (n_copies, 1))
    if a.shape != (n_copies, 2) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: a finite plan vector [x, y] or one per copy ({n_copies}, 2)")
    return a


def SetInitialState(building: IsolatedBuilding, context, displacement_m=(0.0, 0.0),
                    velocity_m_s=(0.0, 0.0)) -> None:
    """Write the initial state of a run into ``context`` (the root context of any diagram
    that contains ``building.diagram``, or that diagram's own context).

    Every floor of a copy is displaced by ``displacement_m`` (plan [x, y], m; the
    superstructure undeformed: a static push acts only on the base and moves the rest
    rigidly) and moves with ``velocity_m_s`` (plan [x, y], m/s); either is one vector for
    all copies or one row per copy of a batch.  The bearings' internal states are those of a
    monotonic quasi-static push to that displacement (BearingBank.set_initial_state); FPS
    banks also put the base's z, rx, ry (and the upper floors' z of a flexible
    superstructure) in vertical equilibrium on the bearings.  Every energy accumulator and
    damping integral is zeroed.  The context's time is not changed."""
    plant, layout = building.plant, building.layout
    d = _per_copy(displacement_m, layout.n_copies, "displacement_m")
    u = _per_copy(velocity_m_s, layout.n_copies, "velocity_m_s")
    pc = plant.GetMyMutableContextFromRoot(context)
    q = np.zeros(layout.nq)
    v = np.zeros(layout.nv)
    for b, dofs in enumerate(layout.body_dofs):
        c = b // layout.bodies_per_copy
        for j, name in enumerate(("x", "y")):
            if name in dofs:
                q[dofs[name][0]] = d[c, j]
                v[dofs[name][1]] = u[c, j]
    plant.SetPositions(pc, q)
    plant.SetVelocities(pc, v)
    for system in (building.stiffness, building.fps_tie, building.energy_meter):
        if system is not None:
            sc = system.GetMyMutableContextFromRoot(context)
            sc.SetContinuousState(np.zeros(sc.num_continuous_states()))
    for bank in building.banks.values():
        bank.set_initial_state(bank.GetMyMutableContextFromRoot(context), plant, pc)


def SetReleaseState(building: IsolatedBuilding, context, u0_m: float, direction=(1.0, 0.0)) -> None:
    """Initial state of a release test: every floor displaced by u0_m (m) along the plan
    ``direction`` (normalised), at rest, the bearings as after a monotonic push
    (:func:`SetInitialState`)."""
    dvec = np.asarray(direction, float)
    n = np.linalg.norm(dvec)
    if dvec.shape != (2,) or not np.isfinite(n) or n == 0:
        raise ValueError("release direction must be a non-zero plan vector [x, y]")
    SetInitialState(building, context, displacement_m=float(u0_m) * dvec / n)

"""Shared base of all bearing systems: kinematics, ports, state, parameters, energy.

A :class:`BearingBank` is one ``LeafSystem`` holding every bearing of one kind under the
base body, vectorised over bearings.  It reads the plant state, computes each bearing's
plan deformation d (m) and rate ḋ (m/s) at its plan position (exact rigid-body kinematics
of the base: d = [x, y] + (R(θ) − I)·r), asks the subclass for the force on the base and
the rate of its internal state, and applies the forces at the bearing points (so an
eccentric layout produces torsion: M_z = Σ r'×f with r' = R(θ)·r).

Ports: input ``plant_state`` (a subclass may declare more inputs; the outputs depend on
``plant_state``, the bank's state and its parameters only); outputs ``generalized_force`` (to the plant),
``deformation`` and ``force`` ([d_x, d_y] / [f_x, f_y] per bearing, m and N, force ON the
base), ``stored_energy`` (J).  Continuous state: the subclass's internal states followed by
the dissipated energy (in units of ``energy_scale_J``).  Numeric parameter: a (n_bearings × n_params) table, named by
``param_names``, so identification changes it in the context without rebuilding.
"""
from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (BasicVector, LeafSystem,
                                       UnrestrictedUpdateEvent, ValueProducer)


def energy_scale_J(total_mass_kg: float) -> float:
    """Unit of the energy accumulators (dissipated, input energy) of a model, J.

    Drake's error control weighs every continuous state alike.  Integrated in joules, these
    bookkeeping integrals set the step size in proportion to the model's mass (a 1e5 kg SDOF
    took 15x the steps of the same motion at 1 kg; the Solarino release 18x).  In units of
    1e6·½·M·(1 m/s)² they never drive the step size, whatever the units of the model, and
    they are integrated with the steps the motion needs (energy balance errors ~1e-4)."""
    return 1e6 * 0.5 * total_mass_kg * 1.0 ** 2


@dc.dataclass
class BaseKinematics:
    """Where the base body's DOFs sit in the plant state vector [q; v].

    ``q_index``/``v_index`` map DOF names (x, y, z, rx, ry, rz) to indices in q and v.  A
    batch of independent buildings in one plant (drakeiso.diagram, ``copies``) passes one such pair per
    copy in ``copies``; bearing i of a bank then belongs to copy ``i // bearings_per_copy``."""

    nq: int
    nv: int
    q_index: dict
    v_index: dict
    copies: list = dc.field(default_factory=list)  # [(q_index, v_index)] per copy, or empty

    def index_arrays(self, nb: int):
        """Per-bearing flat indices into [q; v; 0] for x, y, rz and their rates (absent DOFs
        point at the trailing 0) and into [τ; sink] for the generalized forces."""
        bases = self.copies or [(self.q_index, self.v_index)]
        per = nb // len(bases)
        if per * len(bases) != nb:
            raise ValueError(f"{nb} bearings cannot be split over {len(bases)} copies")
        absent_x, absent_t = self.nq + self.nv, self.nv
        out = {k: np.zeros(nb, int) for k in ("qx", "qy", "qth", "vx", "vy", "vth", "tx", "ty", "tth")}
        for c, (qi, vi) in enumerate(bases):
            sl = slice(c * per, (c + 1) * per)
            for dof, (qk, vk, tk) in {"x": ("qx", "vx", "tx"), "y": ("qy", "vy", "ty"),
                                      "rz": ("qth", "vth", "tth")}.items():
                out[qk][sl] = qi.get(dof, absent_x)
                out[vk][sl] = self.nq + vi[dof] if dof in vi else absent_x
                out[tk][sl] = vi.get(dof, absent_t)
        return out


class BearingBank(LeafSystem):
    """Base class: bearings of one kind at plan points r (m, relative to the base CM)."""

    param_names: tuple = ()
    n_states_per_bearing: int = 0
    energy_scale_J: float = 1e9  # unit of the dissipated-energy state, J (the diagram sets energy_scale_J(M))

    def __init__(self, kinematics: BaseKinematics, positions_m: np.ndarray, params: np.ndarray,
                 names=None, project_every_step: bool = False):
        super().__init__()
        self.kin = kinematics
        self.r = np.asarray(positions_m, float).reshape(-1, 2)
        self.nb = len(self.r)
        self.names = list(names) if names is not None else [f"b{i}" for i in range(self.nb)]
        params = np.asarray(params, float).reshape(self.nb, len(self.param_names))
        self._nz = self.nb * self.n_states_per_bearing
        self._ix = kinematics.index_arrays(self.nb)
        self._state_port = self.DeclareVectorInputPort("plant_state", kinematics.nq + kinematics.nv)
        self._param_index = self.DeclareNumericParameter(BasicVector(params.ravel()))
        # the plan arms are numeric parameters too, so an identification can move the bearings
        # (e.g. an eccentricity) without rebuilding the diagram
        self._arm_index = self.DeclareNumericParameter(BasicVector(self.r.ravel()))
        self.DeclareContinuousState(self._nz + 1)
        self._cache = self.DeclareCacheEntry(
            "bearing_evaluation",
            ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=self._calc_cache),
            # every source but the other input ports a subclass declares (e.g. the FPS bank's
            # generalized acceleration): they add no direct feedthrough, no algebraic loop
            {self.all_sources_except_input_ports_ticket(),
             self.input_port_ticket(self._state_port.get_index())})
        t = {self._cache.ticket()}
        self.DeclareVectorOutputPort("generalized_force", kinematics.nv, self._out_tau, t)
        self.DeclareVectorOutputPort("deformation", 2 * self.nb, self._out_d, t)
        self.DeclareVectorOutputPort("force", 2 * self.nb, self._out_f, t)
        self.DeclareVectorOutputPort("stored_energy", 1, self._out_stored, t)
        if project_every_step:
            self.DeclarePerStepEvent(UnrestrictedUpdateEvent(self._project_event))

    # ---- subclass interface ------------------------------------------------------------
    def _evaluate(self, d, ddot, z, P):
        """Return (f (nb,2) force on the base N, zdot (nb, ns), power W, stored J)."""
        raise NotImplementedError

    def elements(self, P):
        """The law as generic plan elements (drakeiso.bearings.elements.Elements) for the
        parameter table P, which the fixed-step kernel steps (drakeiso.newmark).  Kinds
        without them run with the error-controlled integrators only."""
        raise NotImplementedError(f"bearing kind {type(self).__name__} has no fixed-step form: "
                                  "run it with an error-controlled integrator")

    def stored_energy(self, d, z, P) -> float:
        """Energy stored in the bearings at deformation d and internal state z (J)."""
        return float(self._evaluate(d, np.zeros_like(d), z, P)[3])

    def _push_state(self, d0, P):
        """Internal state after a monotonic quasi-static push to deformation d0 (nb,2)."""
        return np.zeros((self.nb, self.n_states_per_bearing))

    def _project(self, d, ddot, z, P):
        """(state put back on its admissible set, work dissipated by that slip in J), or None
        if nothing to do.  The work is booked, so projections keep the energy balance."""
        return None

    # ---- helpers -----------------------------------------------------------------------
    def params(self, context) -> np.ndarray:
        """The (nb × n_params) parameter table in this context."""
        v = context.get_numeric_parameter(self._param_index).get_value()
        return np.asarray(v).reshape(self.nb, len(self.param_names))

    def set_params(self, context, table: np.ndarray):
        context.get_mutable_numeric_parameter(self._param_index).SetFromVector(
            np.asarray(table, float).ravel())

    def arms(self, context) -> np.ndarray:
        """(nb × 2) plan arms of the bearings from the base centre of mass in this context, m."""
        return np.asarray(context.get_numeric_parameter(self._arm_index).get_value()).reshape(self.nb, 2)

    def set_arms(self, context, arms_m: np.ndarray):
        context.get_mutable_numeric_parameter(self._arm_index).SetFromVector(np.asarray(arms_m, float).ravel())

    def _z(self, context):
        x = context.get_continuous_state_vector().CopyToVector()
        return x[: self._nz].reshape(self.nb, self.n_states_per_bearing), x

    def kinematics(self, state, r=None):
        """Plan deformation d (nb,2) m, rate ḋ (nb,2) m/s, rotated arms r' (nb,2) m, for arms
        r (default: the construction-time arms)."""
        ix = self._ix
        se = np.append(state, 0.0)
        th, thd = se[ix["qth"]], se[ix["vth"]]
        c, s = np.cos(th), np.sin(th)
        r = self.r if r is None else r
        rr = np.empty_like(r)
        rr[:, 0] = c * r[:, 0] - s * r[:, 1]
        rr[:, 1] = s * r[:, 0] + c * r[:, 1]
        d = rr - r
        d[:, 0] += se[ix["qx"]]
        d[:, 1] += se[ix["qy"]]
        ddot = np.empty_like(r)
        ddot[:, 0] = se[ix["vx"]] - thd * rr[:, 1]
        ddot[:, 1] = se[ix["vy"]] + thd * rr[:, 0]
        return d, ddot, rr

    def generalized_force(self, f, rr):
        """τ (nv) of forces f (nb,2) applied at the bearing points (arms rr)."""
        ix, n = self._ix, self.kin.nv + 1
        tau = (np.bincount(ix["tx"], f[:, 0], n) + np.bincount(ix["ty"], f[:, 1], n)
               + np.bincount(ix["tth"], rr[:, 0] * f[:, 1] - rr[:, 1] * f[:, 0], n))
        return tau[:-1]

    def _calc_cache(self, context, value):
        state = self._state_port.Eval(context)
        d, ddot, rr = self.kinematics(state, self.arms(context))
        z, _ = self._z(context)
        f, zdot, power, stored = self._evaluate(d, ddot, z, self.params(context))
        value.set_value((d, f, self.generalized_force(f, rr), np.ravel(zdot), float(power), float(stored)))

    def _out_tau(self, context, out):
        out.SetFromVector(self._cache.Eval(context)[2])

    def _out_d(self, context, out):
        out.SetFromVector(self._cache.Eval(context)[0].ravel())

    def _out_f(self, context, out):
        out.SetFromVector(self._cache.Eval(context)[1].ravel())

    def _out_stored(self, context, out):
        out.SetFromVector([self._cache.Eval(context)[5]])

    def DoCalcTimeDerivatives(self, context, derivatives):
        _, _, _, zdot, power, _ = self._cache.Eval(context)
        derivatives.get_mutable_vector().SetFromVector(np.append(zdot, power / self.energy_scale_J))

    def _project_event(self, context, event, state):
        d, ddot, _ = self.kinematics(self._state_port.Eval(context), self.arms(context))
        z, x = self._z(context)
        out = self._project(d, ddot, z, self.params(context))
        if out is not None:
            z2, work = out
            x = x.copy()
            x[: self._nz] = np.ravel(z2)
            x[self._nz] += work / self.energy_scale_J
            state.get_mutable_continuous_state().SetFromVector(x)

    # ---- initial conditions ------------------------------------------------------------
    def set_push_state(self, context, plant_state):
        """Internal states consistent with a monotonic push to the given plant state."""
        d, _, _ = self.kinematics(plant_state, self.arms(context))
        z = self._push_state(d, self.params(context))
        x = np.zeros(self._nz + 1)
        x[: self._nz] = np.ravel(z)
        context.SetContinuousState(x)

    def set_initial_state(self, context, plant, plant_context):
        """Initial internal state for the plant state in ``plant_context`` (the bank's
        ``context``): a monotonic push (:meth:`set_push_state`).  Subclasses that also place
        plant DOFs (FPS: vertical equilibrium of the base) write them into ``plant_context``."""
        self.set_push_state(context, plant.GetPositionsAndVelocities(plant_context))

    def dissipated_energy(self, state_vector) -> float:
        """Dissipated energy (J) from this system's continuous state vector."""
        return float(state_vector[self._nz]) * self.energy_scale_J

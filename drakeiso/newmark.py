"""The fixed-step implicit scheme: Newmark's method with return mapping of the bearing laws.

This is how the peers (OpenSees, SAP2000) step a hysteretic structure, written as a Drake
``LeafSystem`` with one periodic discrete update per step h.  The building is the one of
drakeiso.diagram (same plant, condensed stiffness, bearing banks and sensors); what differs
is who integrates it:

    M·a + C·v + K·q − τ_b(q, v, z) − G·a_g − τ_applied = 0        at t_{n+1}

    q_{n+1} = q_n + h·v_n + h²·[(½ − β)·a_n + β·a_{n+1}]
    v_{n+1} = v_n + h·[(1 − γ)·a_n + γ·a_{n+1}]                      (Newmark 1959)

with M the plant's mass matrix, K = λk·K_c and C = a·K_c the condensed superstructure
(Eq. 7 of Oliveto et al. (2017)), and τ_b the bearings' generalized force.  Each bank's
``return_map`` ``elements`` (drakeiso.bearings.elements) are stepped by the compiled kernel
(drakeiso.newmark_kernel): the radial return of the elastic–perfectly-plastic elements from
the step-start state, so a sticking slider holds its anchor exactly and a yielding element
carries exactly its yield force; Newton iterates on a_{n+1} with the Jacobian
M + γh·(C + C_t) + βh²·(K + K_t), per copy of a batch.  γ = ½, β = ¼ (average
acceleration) is unconditionally stable and adds no numerical damping.

Scope: floors that move in the plan only (x, y, rz: the mass matrix is constant and the
plant has no bias forces; checked at construction); bearing kinds with a return map
(the banks with ``elements``: hysteretic BHM/THM/linear, friction CCFM/LCFM/μ(v), viscous).  FPS
buildings (LDM or SDM) are stepped on every DOF by drakeiso.fps_newmark (:func:`newmark_system` picks the
system); TFP and Bouc–Wen bearings run with the error-controlled integrators.

Inputs ``ground_acceleration`` (3, m/s²) and ``applied_force`` (nv; N, N·m) are read at
the step start and held over the step (zero-order hold), unless the ground motion is given
as samples at construction (``ground_motion``), when a_g(t_{n+1}) enters the end-of-step
equilibrium as in the peers.  A release with a ramp (``NewmarkSystem.set_release_ramp``)
starts held at rest by the jack's force P, which enters f_ext(t_{n+1}) as
P·max(0, 1 − t_{n+1}/T_r).  Outputs depend on the discrete state only.
"""
from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from drakeiso import newmark_kernel as kernel
from drakeiso.bearings.elements import Elements


@dc.dataclass
class NewmarkConfig:
    """The fixed-step implicit scheme of drakeiso.newmark.

    time_step_s: the step h (s).  gamma, beta: Newmark's constants (-; ½ and ¼, the average
    acceleration method).  tolerance: Newton stops when the largest residual force is below
    ``tolerance`` times the largest force of the step (-); the stick springs' round-off sits
    near 1e-8 of it (on the 25-bearing Solarino release a 1e-9 tolerance split 8 000 of
    30 000 steps for a change of 1e-6 in the response).  max_iterations: Newton
    iterations per step before the step is taken again as 2, 4, … substeps
    (drakeiso.newmark_kernel.MAX_HALVINGS); a step that still does not converge is counted
    in ``NewmarkBuilding.unconverged_steps`` and reported by drakeiso.simulate."""

    time_step_s: float = 0.001
    gamma: float = 0.5
    beta: float = 0.25
    tolerance: float = 1e-7
    max_iterations: int = 25
    steps_per_update: int = 1
    """Newmark steps per discrete update of the Drake system (its period is
    steps_per_update·time_step_s; drakeiso.simulate sets it to the output interval, so
    Drake's per-event work is paid once per output sample).  The inputs are held over an
    update; the results at the update times do not depend on it."""

    integration_scheme = "newmark"
    use_error_control = False

    @property
    def max_step_size(self) -> float:
        """The step (s), under the name SimulatorConfig uses."""
        return self.time_step_s


class NewmarkSystem(LeafSystem):
    """What the Newmark systems share (NewmarkBuilding; drakeiso.fps_newmark.FPSNewmarkBuilding):
    the discrete state [q, v, a, …] stepped by a periodic update of ``config`` (subclasses give
    ``_step``), the inputs ``ground_acceleration`` (3, m/s²) and ``applied_force`` (nv, N and
    N·m) and the outputs ``plant_state``, ``generalized_acceleration`` (m/s², rad/s²) and
    ``sensor_accelerations`` (m/s²)."""

    def _declare_common(self, n: int, ground_motion):
        """Declare the shared ports and the update event of a system of n velocities;
        ``ground_motion`` (time_s, acc (k, 3) m/s²) or None (the input is held instead)."""
        self._ag_in = self.DeclareVectorInputPort("ground_acceleration", 3)
        self._f_in = self.DeclareVectorInputPort("applied_force", n)
        self._hold = self.DeclareNumericParameter(BasicVector(np.zeros(n)))
        self._ramp = self.DeclareNumericParameter(BasicVector(np.zeros(self.C)))
        self._copy_of_v = np.arange(n) // (n // self.C)
        self._ground = None if ground_motion is None else self._ground_samples(*ground_motion)
        cfg = self.config
        self.DeclarePeriodicDiscreteUpdateEvent(cfg.time_step_s * cfg.steps_per_update, 0.0, self._step)
        xd = {self.xd_ticket()}
        self.DeclareVectorOutputPort("plant_state", 2 * n, lambda c, o: o.SetFromVector(self._x(c)[: 2 * n]), xd)
        self.DeclareVectorOutputPort("generalized_acceleration", n,
                                     lambda c, o: o.SetFromVector(self._x(c)[2 * n: 3 * n]), xd)
        self.DeclareVectorOutputPort("sensor_accelerations", self.building.sensors.n, self._out_sensors,
                                     {self.xd_ticket(), self.input_port_ticket(self._ag_in.get_index())})
        self.unconverged_steps = 0
        self.split_steps = 0  # steps taken as substeps (diagnostics)

    def _ground_samples(self, time_s, acc_m_s2):
        """a_g (m/s²) at every step time of the record (0 after its end)."""
        h = self.config.time_step_s
        t = np.arange(int(np.ceil(float(time_s[-1]) / h)) + 2) * h
        return np.column_stack([np.interp(t, time_s, acc_m_s2[:, j], right=0.0) for j in range(3)])

    def _copy_lambdas(self, building_context, context):
        """[λk, λc] of every copy from the continuous diagram's stiffness (if any)."""
        st = self.building.stiffness
        if st is not None:
            sc = st.GetMyContextFromRoot(building_context)
            context.get_mutable_numeric_parameter(self._lam).SetFromVector(
                np.asarray(sc.get_numeric_parameter(st._p).get_value()))

    def _x(self, context):
        return context.get_discrete_state_vector().CopyToVector()

    def _external(self, context, k, n):
        """f_ext (n + 1, nv) at steps k … k + n: G·a_g + τ_applied (the ground samples given
        at construction, else the input held)."""
        if self._ground is not None:
            idx = np.minimum(np.arange(k, k + n + 1), len(self._ground) - 1)
            F = self._ground[idx] @ self.G.T
        else:
            F = np.tile(self.G @ self._ag_in.Eval(context), (n + 1, 1))
        if self._f_in.HasValue(context):
            F = F + self._f_in.Eval(context)
        T = np.asarray(context.get_numeric_parameter(self._ramp).get_value())
        if np.any(T > 0):
            t = np.arange(k, k + n + 1)[:, None] * self.config.time_step_s
            Tv = T[self._copy_of_v][None, :]
            F = F + np.asarray(context.get_numeric_parameter(self._hold).get_value()) * np.where(
                Tv > 0, np.clip(1.0 - t / np.where(Tv > 0, Tv, 1.0), 0.0, 1.0), 0.0)
        return F

    def set_release_ramp(self, context, ramp_s) -> None:
        """The release ramp T_r (s) of each copy (0: released at once), read by the next
        ``set_initial_state``: a copy with T_r > 0 starts held at rest by the jack force
        P = −(the generalized force at t = 0) = −M·a0, the force that held the push, and
        the jack releases it linearly, τ_jack(t) = P·max(0, 1 − t/T_r), as a test rig does
        (and as drakeiso.validation.opensees_data's ``release_ramp_s``); a ramp shorter than
        the step is held in part (:meth:`_held`)."""
        T = np.broadcast_to(np.asarray(ramp_s, float), (self.C,))
        if not np.all(np.isfinite(T) & (T >= 0)):
            raise ValueError(f"release ramps must be finite and >= 0 s, got {T}")
        context.get_mutable_numeric_parameter(self._ramp).SetFromVector(T)

    def _held(self, context, c: int, o: int, force_N: np.ndarray) -> float:
        """Record the jack force of copy ``c`` (velocity block from ``o``) at t = 0,
        −w·``force_N`` (``force_N`` = M·a0, the generalized force the jack balances), and
        return w, the fraction held: the initial acceleration is (1 − w)·a0.  w = 1 for a
        ramp T_r ≥ h, 0 without a ramp, and T_r/h for a ramp shorter than the step, which
        the end-of-step equilibrium cannot resolve (the force is gone at t = h): that keeps
        the response continuous in T_r down to the instant release at T_r = 0, so a fitted
        ramp has a finite derivative there."""
        T = float(context.get_numeric_parameter(self._ramp).get_value()[c])
        w = min(1.0, T / self.config.time_step_s)
        P = context.get_mutable_numeric_parameter(self._hold)
        v = np.array(P.get_value())
        v[o:o + len(force_N)] = -w * np.asarray(force_N)
        P.SetFromVector(v)
        return w

    def _out_sensors(self, context, out):
        q, v, a, _, _ = self.split(self._x(context))
        ag = self._ag_in.Eval(context) if self._ag_in.HasValue(context) else np.zeros(3)
        out.SetFromVector(self.building.sensors.model(q, v, a, ag)[0])


class NewmarkBuilding(NewmarkSystem):
    """One building (or a batch of copies) stepped by :class:`NewmarkConfig`.

    Discrete state: [q, v, a (the plant's nv each, plan DOFs: q = v order), each bank's
    internal states, the energy dissipated by each bank and by the superstructure's damping,
    the input energy (J)].  Numeric parameters: each
    bank's parameter table and plan arms, and [λk, λc] per copy (the layout of the
    continuous diagram, so :meth:`copy_parameters_from` transfers a candidate).  Outputs
    ``plant_state``, ``generalized_acceleration`` (a), ``sensor_accelerations`` and
    ``<kind>_force`` / ``<kind>_deformation`` per bank (N on the base, m)."""

    def __init__(self, building, config: NewmarkConfig = NewmarkConfig(), ground_motion=None):
        super().__init__()
        self.building, self.config = building, config
        lay = building.layout
        self.nv = nv = lay.nv
        _check_scope(building)
        self.banks, self.kinds = list(building.banks.values()), list(building.banks)
        self._blocks(lay)
        self.M = building.plant.CalcMassMatrix(building.plant.CreateDefaultContext())
        self.Mb = np.ascontiguousarray(np.stack([self.M[c * self.nvc:(c + 1) * self.nvc, c * self.nvc:(c + 1) * self.nvc]
                                                 for c in range(self.C)]))
        self.G = lay.ground_force_matrix()
        self._nz = [b.nb * b.n_states_per_bearing for b in self.banks]
        self.nz = int(sum(self._nz))
        self._zofs = np.concatenate([[0], np.cumsum(self._nz)]).astype(int)
        self._bpofs = np.concatenate([[0], np.cumsum([b.nb for b in self.banks])]).astype(int)
        self.n_banks = len(self.banks)
        self.DeclareDiscreteState(BasicVector(np.zeros(3 * nv + self.nz + self.n_banks + 2)))
        self._p = [self.DeclareNumericParameter(BasicVector(np.zeros(b.nb * len(b.param_names)))) for b in self.banks]
        self._arm = [self.DeclareNumericParameter(BasicVector(b.r.ravel())) for b in self.banks]
        self._lam = self.DeclareNumericParameter(BasicVector(np.zeros(2 * self.C)))
        st = building.stiffness
        self._Kc = np.zeros((0, 0)) if st is None else np.ascontiguousarray(st.K, float)
        self._cond = (np.zeros((self.C, 0), np.int64) if st is None else
                      (lay.cond_v.reshape(self.C, -1) - (np.arange(self.C) * self.nvc)[:, None]).astype(np.int64))
        self._table4 = bool(st is not None and st.table4)
        self._el = self.DeclareCacheEntry("elements", ValueProducer(allocate=lambda: AbstractValue.Make(None),
                                                                    calc=self._calc_elements),
                                          {self.all_parameters_ticket()})
        self._declare_common(nv, ground_motion)
        pt = {self.xd_ticket(), self.all_parameters_ticket()}
        for j, kind in enumerate(self.kinds):
            nb = self.banks[j].nb
            self.DeclareVectorOutputPort(f"{kind}_deformation", 2 * nb, lambda c, o, j=j: o.SetFromVector(
                self.point_forces(c)[0][self._bpofs[j]:self._bpofs[j + 1]].ravel()), pt)
            self.DeclareVectorOutputPort(f"{kind}_force", 2 * nb, lambda c, o, j=j: o.SetFromVector(
                self.point_forces(c)[1][self._bpofs[j]:self._bpofs[j + 1]].ravel()), pt)

    # ---- construction ----------------------------------------------------------------
    def _blocks(self, lay):
        """Per-copy blocks of the velocity vector and the base's DOFs in them."""
        self.C, self.nvc = lay.n_copies, lay.nv // lay.n_copies
        for b, dofs in enumerate(lay.body_dofs):
            c = b // lay.bodies_per_copy
            if any(not c * self.nvc <= vi < (c + 1) * self.nvc for _, vi in dofs.values()):
                raise NotImplementedError("copies of the batch do not occupy contiguous velocity blocks")
        base = [[lay.body_dofs[c * lay.bodies_per_copy][d][1] - c * self.nvc
                 if d in lay.body_dofs[c * lay.bodies_per_copy] else -1 for d in ("x", "y", "rz")]
                for c in range(self.C)]
        self.base_local = np.array(base, np.int64)
        self.base_global = np.where(self.base_local >= 0, self.base_local + (np.arange(self.C) * self.nvc)[:, None], -1)

    def _calc_elements(self, context, value):
        """The kernel's flat arrays for this context's parameters (cached on them)."""
        parts, bp, arms, copy = [], [], [], []
        for j, bank in enumerate(self.banks):
            P = np.asarray(context.get_numeric_parameter(self._p[j]).get_value()).reshape(bank.nb, -1)
            e = bank.elements(P)
            e.state = np.where(e.state >= 0, e.state + self._zofs[j], -1)
            e.bearing = e.bearing + self._bpofs[j]
            parts.append(e)
            arms.append(np.asarray(context.get_numeric_parameter(self._arm[j]).get_value()).reshape(bank.nb, 2))
            copy.append(np.arange(bank.nb) // (bank.nb // self.C))
        el = Elements.concatenate(parts)
        bp_copy = np.concatenate(copy).astype(np.int64)
        order = np.argsort(bp_copy[el.bearing], kind="stable")
        start = np.searchsorted(bp_copy[el.bearing][order], np.arange(self.C + 1))
        cols = tuple(np.ascontiguousarray(getattr(el, f)[order], dt) for f, dt in (
            ("kind", np.int64), ("k_N_per_m", float), ("u_y_m", float), ("F0_N", float), ("k_r_N_per_m", float),
            ("slow_to_fast", float), ("v_ref_m_s", float), ("c_N_s_per_m", float), ("state", np.int64)))
        bank_of = np.searchsorted(self._bpofs, el.bearing[order], side="right") - 1
        cols = cols + (np.ascontiguousarray(bank_of, np.int64),)
        lam = np.asarray(context.get_numeric_parameter(self._lam).get_value()).reshape(self.C, 2).copy()
        value.set_value(dict(start=start.astype(np.int64), bp_of=el.bearing[order].astype(np.int64),
                             bp_r=np.ascontiguousarray(np.concatenate(arms)), bp_copy=bp_copy, cols=cols, lam=lam))

    # ---- parameters ------------------------------------------------------------------
    def copy_parameters_from(self, building_context, context):
        """Write the continuous diagram's parameters (bank tables, arms, λk, λc of every
        copy) from ``building_context`` (the root context of a diagram holding the
        IsolatedBuilding) into this system's ``context``."""
        for j, bank in enumerate(self.banks):
            bc = bank.GetMyContextFromRoot(building_context)
            context.get_mutable_numeric_parameter(self._p[j]).SetFromVector(bank.params(bc).ravel())
            context.get_mutable_numeric_parameter(self._arm[j]).SetFromVector(bank.arms(bc).ravel())
        self._copy_lambdas(building_context, context)

    # ---- state -----------------------------------------------------------------------
    def split(self, x):
        """(q, v, a, [z per bank], [E_bank …, E_damping, E_in]) of a state vector (J)."""
        nv, z = self.nv, x[3 * self.nv: 3 * self.nv + self.nz]
        zs = [z[self._zofs[j]:self._zofs[j + 1]].reshape(b.nb, -1) for j, b in enumerate(self.banks)]
        return x[:nv], x[nv:2 * nv], x[2 * nv:3 * nv], zs, x[3 * nv + self.nz:]

    def set_initial_state(self, context, q, v, z_list, ground_m_s2=np.zeros(3), applied_N=None):
        """State [q, v, a0, z, 0, 0] with a0 from the equilibrium at t = 0:
        M·a0 = τ_b(q, v, z) − (C·v + K·q) + G·a_g + τ_applied, or a0 = 0 held by the jack
        for a copy with a release ramp (:meth:`set_release_ramp`)."""
        x = np.concatenate([q, v, np.zeros(self.nv)] + [np.ravel(z) for z in z_list] + [np.zeros(self.n_banks + 2)])
        context.get_mutable_discrete_state_vector().SetFromVector(x)
        e = self._el.Eval(context)
        _, f, _ = self._point_forces(x, e)
        tau = np.zeros(self.nv)
        for j, bank in enumerate(self.banks):
            sl = slice(self._bpofs[j], self._bpofs[j + 1])
            d, dd, rr = bank.kinematics(np.concatenate([q, v]), e["bp_r"][sl])
            tau += bank.generalized_force(f[sl], rr)
        Q, V = q.reshape(self.C, -1), v.reshape(self.C, -1)
        Kb, Db = self.linear_blocks(e["lam"])
        rhs = (self.G @ np.asarray(ground_m_s2, float) + (0 if applied_N is None else applied_N) + tau).reshape(self.C, -1)
        rhs -= np.einsum("cij,cj->ci", Kb, Q) + np.einsum("cij,cj->ci", Db, V)
        a0 = np.linalg.solve(self.Mb, rhs[..., None])[..., 0]
        for c in range(self.C):  # a copy with a release ramp starts held (_held)
            a0[c] *= 1.0 - self._held(context, c, c * self.nvc, rhs[c])
        x[2 * self.nv: 3 * self.nv] = a0.ravel()
        context.get_mutable_discrete_state_vector().SetFromVector(x)

    def linear_blocks(self, lam):
        """Per-copy K = λk·K_c and C = a·K_c blocks (C, n, n) (N/m, N·s/m and rotational)."""
        Kb, Db = np.zeros_like(self.Mb), np.zeros_like(self.Mb)
        if self._Kc.size:
            for c in range(self.C):
                lk, lc = lam[c]
                ix = np.ix_(self._cond[c], self._cond[c])
                Kb[c][ix] = lk * self._Kc
                Db[c][ix] = lc * lk * (lk if self._table4 else 1.0) * self._Kc
        return Kb, Db

    # ---- physics ---------------------------------------------------------------------
    def _step(self, context, discrete_state):
        cfg = self.config
        x = self._x(context)
        e = self._el.Eval(context)
        n = cfg.steps_per_update
        k = int(round(context.get_time() / cfg.time_step_s))
        split, bad = kernel.steps(x, self.nv, self.nz, cfg.time_step_s, cfg.gamma, cfg.beta, cfg.tolerance,
                                  cfg.max_iterations, self.Mb, self._Kc, self._cond, e["lam"], self._table4,
                                  self.base_local, e["start"], e["bp_of"], e["bp_r"], *e["cols"],
                                  self._external(context, k, n))
        self.unconverged_steps += bad
        self.split_steps += split
        discrete_state.get_mutable_vector().SetFromVector(x)

    def _point_forces(self, x, e):
        return kernel.point_forces(x, self.nv, self.base_global, e["bp_copy"], e["bp_r"], e["bp_of"], *e["cols"])

    def point_forces(self, context):
        """(deformation (nbp, 2) m, force on the base (nbp, 2) N, stored energy J) of all
        bearings (banks in order) at the context's state."""
        return self._point_forces(self._x(context), self._el.Eval(context))


def newmark_supported(building) -> bool:
    """True when the Newmark scheme can step ``building`` (an IsolatedBuilding): with
    :class:`NewmarkBuilding` (plan DOFs, return-map banks) or with
    drakeiso.fps_newmark.FPSNewmarkBuilding (FPS buildings, every DOF)."""
    from drakeiso.fps_newmark import fps_newmark_supported
    if fps_newmark_supported(building):
        return True
    try:
        _check_scope(building)
    except NotImplementedError:
        return False
    return True


def newmark_system(building, config: NewmarkConfig = NewmarkConfig(), ground_motion=None):
    """The Newmark system for ``building``: drakeiso.fps_newmark.FPSNewmarkBuilding for FPS
    buildings, else :class:`NewmarkBuilding` (NotImplementedError when neither steps it)."""
    from drakeiso.fps_newmark import FPSNewmarkBuilding, fps_newmark_supported
    if fps_newmark_supported(building):
        return FPSNewmarkBuilding(building, config, ground_motion)
    return NewmarkBuilding(building, config, ground_motion)


def _check_scope(building):
    """NotImplementedError unless the floors move in the plan only and every bank has a
    fixed-step form."""
    lay = building.layout
    if lay.nq != lay.nv or any({"z", "rx", "ry"} & set(d) for d in lay.body_dofs):
        raise NotImplementedError("the Newmark scheme steps floors that move in the plan (x, y, rz) only; "
                                  "use an error-controlled integrator for this model")
    from drakeiso.bearings.base import BearingBank
    for kind, bank in building.banks.items():
        if type(bank).elements is BearingBank.elements:
            raise NotImplementedError(f"bearing kind {kind!r} has no fixed-step form: "
                                      "use an error-controlled integrator for this model")

"""The fixed-step implicit scheme for FPS buildings: Newmark's method with the return map of
the FPS friction, on every DOF of the plant (plan, vertical and rocking).

The building is the one of drakeiso.diagram (the same plant, condensed stiffness, FPS bank,
superstructure tie and sensors); a Drake ``LeafSystem`` with one periodic discrete update
per ``NewmarkConfig.steps_per_update`` steps h steps it (drakeiso.fps_newmark_kernel):

    M(q)·a + c(q, v) = τ_g + G·a_g + τ_s(q, v) + τ_tie(q, v) + Σ_k J_kᵀ·F_k(q, v, p)     at t_{n+1}
    q_{n+1} = q_n + h·v_n + h²·[(½ − β)·a_n + β·a_{n+1}],   v_{n+1} = v_n + h·[(1 − γ)·a_n + γ·a_{n+1}]

with the exact rigid-body terms of the plant's joint chain, the bearing laws of
Almazán & De la Llera (2002) as drakeiso.bearings.fps states them (compliant normal law
N = max(0, k_n·δ + c_n·δ̇), LDM sphere or SDM plane with the horizontal spring N/R, exact
pose, upward or downward dish, P-Δ at the contact point) and the friction of each bearing as
the stick spring k_s ∥ dashpot c_s in series with a rigid–plastic slider of capacity μN in the
tangent plane, stepped by its radial return (the element of the scipy peer of
drakeiso.validation.peers); drakeiso.fps_newmark_kernel states the equations.

READING (the decision at v = 0): the radial return decides at each step whether the static
friction holds the slider (Coulomb's law with the stick spring's compliance); at a reversal
the friction passes from +μN to −μN through the stick spring, within 2·μN/k_s of travel
(7.4 µm on Example 2), for either reversal rule of the model file.  The continuous
diagram's ``coulomb`` rule flips it at once (drakeiso.bearings.fps_reversal).  In 2-D
sliding the friction direction follows the return map (the exact flow rule) with no bound on
its turning rate (the continuous diagram bounds it, drakeiso.bearings.fps_stick.SLIP_TURN_TIME_S).

Scope (:func:`fps_newmark_supported`): every bearing an FPS (LDM or SDM) with no other law;
a batch of copies (drakeiso.diagram ``copies``) is stepped copy by copy, each with its own
Newton iteration.

Discrete state: [q, v, a (nv each), per bearing p (2, m) and ṗ (2, m/s), per copy the
energy accumulators of drakeiso.fps_newmark_kernel.N_E (J)].  Numeric parameters: the FPS table and
plan arms, [λk, λc] per copy (the layout of the continuous diagram: :meth:`copy_parameters_from`).
Outputs ``plant_state``, ``generalized_acceleration``, ``sensor_accelerations``,
``fps_force`` / ``fps_deformation`` (N on the structure, slider deformation T_xy m) and
``normal_force`` (N).
"""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, ValueProducer

from drakeiso import fps_newmark_kernel as kernel
from drakeiso.bearings.fps_geometry import DOFS
from drakeiso.bearings.fps_params import FPSColumns
from drakeiso.newmark import NewmarkSystem

FPS_NEWMARK_STEP_S = 0.0005
"""Default step (s) for FPS buildings (drakeiso.simulate.default_config).  On the Example 2
frame under Newhall 360 (10 s) the scheme agrees with scipy's RK45 (rtol 1e-8) to 2.6e-3 at
0.5 ms, 6.6e-3 at 1 ms and 4.7e-4 at 0.1 ms (NRMSE of the base shear low-passed at 20 Hz;
the displacements to 3e-4, 8e-4, 5e-5): the stick springs' 80 Hz ringing needs the smaller
step for a margin under the benchmark's 1 %."""


def _check_fps_scope(building):
    """NotImplementedError unless :class:`FPSNewmarkBuilding` can step ``building``."""
    banks = building.banks
    if set(banks) != {"fps"}:
        raise NotImplementedError("the FPS Newmark scheme steps buildings whose bearings are all FPS")
    lay = building.layout
    if lay.nq != lay.nv:
        raise NotImplementedError("the FPS Newmark scheme needs q̇ = v")
    for b in building.model.bearings:
        if b.hysteresis is not None or b.friction is not None or b.viscous_N_s_per_m:
            raise NotImplementedError("the FPS Newmark scheme steps FPS bearings without other laws")


def fps_newmark_supported(building) -> bool:
    """True when :class:`FPSNewmarkBuilding` can step ``building`` (an IsolatedBuilding)."""
    if "fps" not in building.banks:
        return False
    try:
        _check_fps_scope(building)
    except NotImplementedError:
        return False
    return True


class FPSNewmarkBuilding(NewmarkSystem):
    """One FPS building stepped by a :class:`drakeiso.newmark.NewmarkConfig` (module docstring).

    The interface is that of drakeiso.newmark.NewmarkBuilding (drakeiso.simulate drives
    either): ``copy_parameters_from``, ``set_initial_state``, ``split``, ``point_forces``,
    :meth:`energy_terms`; ``ground_motion`` (time_s, acc (n, 3) m/s²) gives a_g(t_{n+1}) in
    each step's equilibrium, else the input ``ground_acceleration`` is held over an update."""

    def __init__(self, building, config, ground_motion=None):
        super().__init__()
        _check_fps_scope(building)
        self.building, self.config = building, config
        lay = building.layout
        plant = building.plant
        self.nv = n = lay.nv
        self.bank = bank = building.banks["fps"]
        self.banks, self.kinds = [bank], ["fps"]
        self.nb = nb = bank.nb
        self.C = C = lay.n_copies
        self.nvc = nvc = n // C
        self.per = per = nb // C
        self._bpofs = np.array([0, nb])
        self.n_banks = 1
        self.nz = 4 * nb
        pc = plant.CreateDefaultContext()
        gvec = np.asarray(plant.CalcGravityGeneralizedForces(pc), float)
        self.G = lay.ground_force_matrix()
        st = building.stiffness
        self._Kc = None if st is None else np.asarray(st.K, float)
        self._table4 = bool(st is not None and st.table4)
        cond = None if st is None else np.asarray(lay.cond_v, np.int64).reshape(C, -1)
        tie = building.fps_tie
        self.copies = []
        for c in range(C):
            o = c * nvc
            loc = lambda i: int(i) - o if i is not None and 0 <= int(i) - o < nvc else -1  # noqa: E731
            bm, bI, bidx = [], [], []
            for b in range(c * lay.bodies_per_copy, (c + 1) * lay.bodies_per_copy):
                body = lay.bodies[b]
                if any(not o <= vi < o + nvc for _, vi in lay.body_dofs[b].values()):
                    raise NotImplementedError("copies of the batch do not occupy contiguous velocity blocks")
                bm.append(body.default_mass())
                bI.append(body.default_rotational_inertia().CopyToFullMatrix3())
                bidx.append([loc(lay.body_dofs[b][d][1]) if d in lay.body_dofs[b] else -1 for d in DOFS])
            ti, tf = [], []
            for r in (tie.rows if tie is not None else []):
                if r["copy"] != c:
                    continue
                ix = lambda key: loc(r[key][1]) if r[key] is not None else -1  # noqa: E731
                ti.append([ix("zj"), ix("zb"), ix("ry"), ix("rx"), ix("xj"), ix("xb"), ix("yj"), ix("yb")])
                tf.append([r["X"][0], r["X"][1], r["h"], r["k"], r["c"]])
            kb = np.arange(c * per, (c + 1) * per)
            bq = np.array([[loc(i) if i < n else -1 for i in bank.tau_index[k]] for k in kb], np.int64)
            self.copies.append(dict(
                o=o, kb=kb, bm=np.array(bm, float), bI=np.ascontiguousarray(np.array(bI, float)),
                bidx=np.array(bidx, np.int64), gvec=np.ascontiguousarray(gvec[o:o + nvc]),
                bq=np.ascontiguousarray(bq), ti=np.array(ti, np.int64).reshape(-1, 8),
                tf=np.array(tf, float).reshape(-1, 5), cond=None if cond is None else cond[c] - o))
        self.DeclareDiscreteState(BasicVector(np.zeros(3 * n + self.nz + C * kernel.N_E)))
        self._p = self.DeclareNumericParameter(BasicVector(np.zeros(nb * len(bank.param_names))))
        self._arm = self.DeclareNumericParameter(BasicVector(bank.r.ravel()))
        self._lam = self.DeclareNumericParameter(BasicVector(np.zeros(2 * C)))
        self._tab = self.DeclareCacheEntry("tables", ValueProducer(allocate=lambda: AbstractValue.Make(None),
                                                                   calc=self._calc_tables),
                                           {self.all_parameters_ticket()})
        self._declare_common(n, ground_motion)
        pt = {self.xd_ticket(), self.all_parameters_ticket()}
        self.DeclareVectorOutputPort("fps_deformation", 2 * nb, lambda c, o: o.SetFromVector(
            self.point_forces(c)[0].ravel()), pt)
        self.DeclareVectorOutputPort("fps_force", 2 * nb, lambda c, o: o.SetFromVector(
            self.point_forces(c)[1].ravel()), pt)
        self.DeclareVectorOutputPort("normal_force", nb, lambda c, o: o.SetFromVector(
            self.bearing_states(c)["N"]), pt)

    # ---- construction ----------------------------------------------------------------
    def _calc_tables(self, context, value):
        """Kernel arrays per copy for this context's parameters: bearing table, body points,
        K = λk·K_c and D = a·K_c on the copy's DOFs."""
        nvc, nb = self.nvc, self.nb
        P = np.asarray(context.get_numeric_parameter(self._p).get_value()).reshape(nb, -1)
        arms = np.asarray(context.get_numeric_parameter(self._arm).get_value()).reshape(nb, 2)
        pb = np.column_stack([arms, np.full(nb, -self.bank.com_height_m)])
        lam = np.asarray(context.get_numeric_parameter(self._lam).get_value()).reshape(self.C, 2)
        out = []
        for c, cp in enumerate(self.copies):
            K, D = np.zeros((nvc, nvc)), np.zeros((nvc, nvc))
            if self._Kc is not None:
                lk, lc = lam[c]
                ix = np.ix_(cp["cond"], cp["cond"])
                K[ix] = lk * self._Kc
                D[ix] = lc * lk * (lk if self._table4 else 1.0) * self._Kc
            kb = cp["kb"]
            out.append(dict(P=np.ascontiguousarray(P[kb], float), pb=np.ascontiguousarray(pb[kb]), K=K, D=D))
        value.set_value(out)

    # ---- parameters ------------------------------------------------------------------
    def copy_parameters_from(self, building_context, context):
        """Write the continuous diagram's parameters (FPS table, arms, λk, λc) from
        ``building_context`` (a root context holding the IsolatedBuilding) into ``context``."""
        bc = self.bank.GetMyContextFromRoot(building_context)
        context.get_mutable_numeric_parameter(self._p).SetFromVector(self.bank.params(bc).ravel())
        context.get_mutable_numeric_parameter(self._arm).SetFromVector(self.bank.arms(bc).ravel())
        self._copy_lambdas(building_context, context)

    # ---- state -----------------------------------------------------------------------
    def split(self, x):
        """(q, v, a, [bearing states (nb, 4): p m, ṗ m/s], energy accumulators (C, N_E) J)."""
        n = self.nv
        return (x[:n], x[n:2 * n], x[2 * n:3 * n], [x[3 * n:3 * n + self.nz].reshape(self.nb, 4)],
                x[3 * n + self.nz:].reshape(self.C, kernel.N_E))

    def _local(self, x, c):
        """The kernel's state [q, v, a, z, E] of copy c, from the system's state x."""
        n, nvc, cp = self.nv, self.nvc, self.copies[c]
        o, k0 = cp["o"], cp["kb"][0]
        e0 = 3 * n + self.nz + c * kernel.N_E
        return np.concatenate([x[o:o + nvc], x[n + o:n + o + nvc], x[2 * n + o:2 * n + o + nvc],
                               x[3 * n + 4 * k0:3 * n + 4 * (k0 + self.per)], x[e0:e0 + kernel.N_E]])

    def _store(self, x, c, xc):
        n, nvc, cp = self.nv, self.nvc, self.copies[c]
        o, k0 = cp["o"], cp["kb"][0]
        m = 4 * self.per
        for j in range(3):
            x[j * n + o:j * n + o + nvc] = xc[j * nvc:(j + 1) * nvc]
        x[3 * n + 4 * k0:3 * n + 4 * k0 + m] = xc[3 * nvc:3 * nvc + m]
        e0 = 3 * n + self.nz + c * kernel.N_E
        x[e0:e0 + kernel.N_E] = xc[3 * nvc + m:]

    def _args(self, c, e):
        cp = self.copies[c]
        return (cp["bm"], cp["bI"], cp["bidx"], cp["gvec"], e[c]["K"], e[c]["D"], cp["bq"], e[c]["pb"], e[c]["P"],
                cp["ti"], cp["tf"])

    def set_initial_state(self, context, q, v, z_list, ground_m_s2=np.zeros(3), applied_N=None):
        """State [q, v, a0, p, ṗ, 0] from the FPS bank's continuous state ``z_list[0]`` (nb × 4:
        stick state e/u_ref in the tangent basis (b₁, b₂), slip flag; drakeiso.bearings.fps_stick):
        p = (T − e)_xy, ṗ = (P_t·Ṫ)_xy when sliding (0 when stuck), and a0 from the equilibrium
        M·a0 = f(q, v) − c(q, v) at t = 0.  The SDM spring's work starts at ½(N/R)·|T_xy|²
        (J), the energy a push at constant N stores, so a release starts with its pendulum
        energy."""
        n, nb, nvc = self.nv, self.nb, self.nvc
        q, v = np.asarray(q, float), np.asarray(v, float)
        e = self._tab.Eval(context)
        zc = np.asarray(z_list[0], float).reshape(nb, -1)
        fext = self.G @ np.asarray(ground_m_s2, float) + (np.zeros(n) if applied_N is None else applied_N)
        x = np.zeros(3 * n + self.nz + self.C * kernel.N_E)
        x[:n], x[n:2 * n] = q, v
        for c, cp in enumerate(self.copies):
            o = cp["o"]
            qc, vc = q[o:o + nvc], v[o:o + nvc]
            P = FPSColumns(e[c]["P"])
            z = np.zeros(4 * self.per)
            for j, k in enumerate(cp["kb"]):
                q6, v6 = kernel._get6(qc, vc, cp["bq"][j])
                T, Td, _, _, _, _ = kernel._point(q6, v6, e[c]["pb"][j], bool(P.is_upward[j]), bool(P.is_sdm[j]))
                nrm, _, _, _, Pt, _, _ = kernel._contact(T, Td, e[c]["P"][j], np.zeros(2), np.zeros(2))
                b1 = np.array([1.0, 0.0, 0.0]) - nrm[0] * nrm
                b1 /= np.linalg.norm(b1)
                e3 = P.stick_unit_m[j] * (zc[k, 0] * b1 + zc[k, 1] * np.cross(nrm, b1))
                z[4 * j:4 * j + 2] = (T - e3)[:2]
                if zc[k, 2] > 0.5:
                    z[4 * j + 2:4 * j + 4] = (Pt @ Td)[:2]
            f, M, cb, _, Nb, _, _ = kernel.forces(qc, vc, z, self.config.time_step_s, False, *self._args(c, e),
                                                  np.ascontiguousarray(fext[o:o + nvc]), 0.0, 0.0,
                                                  np.zeros((nvc, nvc)))
            E = np.zeros(kernel.N_E)
            Tb = np.array([kernel._point(*kernel._get6(qc, vc, cp["bq"][j]), e[c]["pb"][j],
                                         bool(P.is_upward[j]), bool(P.is_sdm[j]))[0] for j in range(self.per)])
            E[2] = np.sum(np.where(P.is_sdm, 0.5 * Nb / P.radius_m * np.sum(Tb[:, :2] ** 2, axis=1), 0.0))
            a0 = (1.0 - self._held(context, c, o, f - cb)) * np.linalg.solve(M, f - cb)
            self._store(x, c, np.concatenate([qc, vc, a0, z, E]))
        context.get_mutable_discrete_state_vector().SetFromVector(x)

    # ---- physics ---------------------------------------------------------------------
    def _step(self, context, discrete_state):
        cfg = self.config
        x = self._x(context)
        e = self._tab.Eval(context)
        m = cfg.steps_per_update
        k = int(round(context.get_time() / cfg.time_step_s))
        F = self._external(context, k, m)
        for c, cp in enumerate(self.copies):
            xc = self._local(x, c)
            split, bad = kernel.steps(xc, self.nvc, 4 * self.per, cfg.time_step_s, cfg.gamma, cfg.beta,
                                      cfg.tolerance, cfg.max_iterations, *self._args(c, e),
                                      np.ascontiguousarray(F[:, cp["o"]:cp["o"] + self.nvc]))
            self._store(x, c, xc)
            self.unconverged_steps += bad
            self.split_steps += split
        discrete_state.get_mutable_vector().SetFromVector(x)

    def bearing_states(self, context=None, x=None):
        """Per bearing at the state x (default: the context's): T (nb, 3) m, Ṫ, N (N), force on
        the structure Fw (nb, 3, world, N), friction element force f (nb, 2, N)."""
        e = self._tab.Eval(context)
        x = self._x(context) if x is None else x
        out = {k: [] for k in ("T", "Td", "N", "F", "f")}
        for c, cp in enumerate(self.copies):
            xc = self._local(x, c)
            nvc = self.nvc
            q, v, z = xc[:nvc], xc[nvc:2 * nvc], xc[3 * nvc:3 * nvc + 4 * self.per]
            for j in range(self.per):
                q6, v6 = kernel._get6(q, v, cp["bq"][j])
                Fw, _, _, _, _, _, N, T, Td, _, fe = kernel.bearing(
                    q6, v6, e[c]["pb"][j], e[c]["P"][j], z[4 * j:4 * j + 2], z[4 * j + 2:4 * j + 4],
                    self.config.time_step_s, False)
                for key, val in (("T", T), ("Td", Td), ("N", N), ("F", Fw), ("f", fe)):
                    out[key].append(val)
        return {k: np.array(v) for k, v in out.items()}

    def point_forces(self, context, x=None):
        """(slider deformation T_xy (nb, 2) m, force on the structure (nb, 2) N, stored
        energy J: normal law, stick springs, ties and the SDM spring work) at the state."""
        x = self._x(context) if x is None else x
        s = self.bearing_states(context, x)
        e = self._tab.Eval(context)
        stored = 0.0
        nvc = self.nvc
        for c, cp in enumerate(self.copies):
            xc = self._local(x, c)
            q, v, z = xc[:nvc], xc[nvc:2 * nvc], xc[3 * nvc:3 * nvc + 4 * self.per]
            fs = -(e[c]["K"] @ q + e[c]["D"] @ v)
            stored += kernel.powers(q, v, z, cp["bq"], e[c]["pb"], e[c]["P"], cp["ti"], cp["tf"], fs, e[c]["D"])[5]
            stored += xc[3 * nvc + 4 * self.per + 2]
        return s["T"][:, :2].copy(), s["F"][:, :2].copy(), float(stored)

    def energy_terms(self, context, X, stored):
        """Energy terms (J, summed over the copies) of the sampled states X
        (drakeiso.simulate.SimulationResult.energy_J keys): kinetic ½vᵀM(q)v, gravity
        potential −τ_gᵀ·(q − q₀), the superstructure's ½qᵀKq, the bearings' and ties' stored
        energy ``stored`` (point_forces), the dissipated and input work the steps booked."""
        e = self._tab.Eval(context)
        nvc = self.nvc
        kin, pot = np.zeros(len(X)), np.zeros(len(X))
        for c, cp in enumerate(self.copies):
            XC = np.array([self._local(x, c) for x in X])
            Q, V = XC[:, :nvc], XC[:, nvc:2 * nvc]
            kin += np.array([0.5 * v @ kernel.mass_bias(q, v, cp["bm"], cp["bI"], cp["bidx"], nvc)[0] @ v
                             for q, v in zip(Q, V)])
            pot += 0.5 * np.einsum("ti,ij,tj->t", Q, e[c]["K"], Q)
        E = X[:, 3 * self.nv + self.nz:].reshape(len(X), self.C, kernel.N_E).sum(axis=1)
        grav = -E[:, 6]
        fps_diss = E[:, 0] + E[:, 1]
        en = {"kinetic": kin, "potential": grav, "stiffness_stored": pot, "bearing_stored": stored,
              "superstructure_damping": E[:, 4] + E[:, 3], "fps_dissipated": fps_diss,
              "fps_friction_dissipated": E[:, 0], "fps_normal_dissipated": E[:, 1],
              "dissipated_total": fps_diss + E[:, 3] + E[:, 4], "input_ground": E[:, 5]}
        en["mechanical"] = kin + grav + pot + stored
        en["input_total"] = en["mechanical"][0] + en["input_ground"]
        en["balance_residual"] = en["mechanical"] + en["dissipated_total"] - en["input_total"]
        return en

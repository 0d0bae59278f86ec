"""Frictional pendulum (FPS) bearings: Almazán & De la Llera (2002), seed 001.  SI units.

One :class:`FPSBearings` bank holds every FPS of the model.  The base body has the extra
DOFs z, rx, ry (:func:`fps_base_dofs`), so each bearing point moves with the EXACT pose of
the base (R_b = Rz·Ry·Rx, the joint chain of drakeiso.superstructure); there is no
small-rotation expansion as in the paper's Eqs. 6–9.

Geometry, per bearing (the "dish frame" has its z axis pointing to the centre of curvature):
  * downward placement: dish fixed to the ground, slider on the structure at the bearing
    point P (plan position, at the isolation plane).  T = P − P₀ (world axes).
  * upward placement: dish fixed to the structure (vertex at P, concave down), slider on a
    fixed post at S = P₀.  T = F·R_bᵀ·(S − P), F = diag(1, −1, −1).
  T is the slider deformation of Eq. 6; Ṫ the relative velocity slider − dish in the dish
  frame (exact: for upward placement d/dt[R_bᵀ(S − P)] = −R_bᵀ·v_struct(S)).

Normal law (the paper's Lagrange multiplier N replaced by a stiff compliant law):
  LDM: δ = |T − R·e_z| − R  (≈ G of Eq. 5a for small δ), outward normal n = ∇G/|∇G| (Eq. 11)
  SDM: δ = −T_z (the plane tangent at the vertex), n = −e_z.
  N = max(0, k_n·δ + c_n·δ̇) ≥ 0 (no tension: uplift gives N = 0).
  Defaults: k_n = 2e4·W_i/R with W_i = W/n_FPS (static penetration 5e-5·R, under 1e-4·R
  with the ±50 % swings of Example 1), c_n = 2·ζ_n·sqrt(k_n·W_i/g), ζ_n = 1 (critical for the
  bearing's vertical mode).  The mass of the vertical mode is tiny against k_n, so N tracks
  the constraint reaction the paper solves for (Eq. 24) to ~(Ω/ω_n)².
Friction (Eq. 15) with REAL stick–slip: an elastic–perfectly-plastic tangential element
  (drakeiso.bearings.plasticity, the stick-spring idea of friction.py) between the slider
  and an anchor point A on the surface; state per bearing: A's plan coordinates in the dish
  frame [p_x, p_y] (m).  Elastic part e = tangential projection of T − A, expressed in an
  orthonormal tangent basis (b₁, b₂) at the contact; yield force μN, i.e. u_y = μN/k_s.
  While sticking A does not move (no creep); while sliding the force is exactly μN opposing
  the slip.  μ(v) = μ_fast − (μ_fast − μ_slow)·exp(−|Ṫ_t|/v_ref).  Default k_s = k_n.
  READING: u̇_y in the flow rule uses Ṅ ≈ k_n·δ̇ (the c_n·δ̈ part and dμ/dt are left to the
  per-step projection, which keeps the element on its yield surface).
SDM (text of Example 1): plane + horizontal spring of stiffness N(t)/R on (T_x, T_y).  Its
  work ∫(N/R)·T·Ṫ dt is a third state per bearing, reported as stored energy.
Where the force acts (P-Δ, Eqs. 19–20): on the structure at the actual contact point.
  Downward: the contact is the structure's bearing point P, so the structure gets no P-Δ
  moment (it goes to the dish, i.e. the ground).  Upward: the contact is the post top S,
  displaced by −T from P: the moment N·T goes to the structure.  SDM: at P always (no P-Δ).
Vertical ground acceleration: the plant is in relative coordinates; the diagram adds
  −m·a_g (a_g,z included on the base's z DOF) and gravity is in the plant, so N responds to
  g + a_g,z as in w = [üx, üy, üz + g] of Eq. 1.

Outputs besides those of BearingBank: ``normal_force`` (nb, N), ``penetration`` (nb, m, the
constraint error), ``force_3d`` (3·nb, N, force ON the structure, world axes).
Initial conditions: :meth:`FPSBearings.set_equilibrium` (called by drakeiso.simulate).
"""
from __future__ import annotations

import numpy as np

from drakeiso.bearings.base import BearingBank
from drakeiso.bearings.plasticity import epp_evaluate, epp_project
from drakeiso.io.model_file import STICK_STIFFNESS_FACTOR

K_N_FACTOR = 2.0e4
"""Default normal stiffness k_n = K_N_FACTOR·W_i/R (N/m)."""

_F_UP = np.array([1.0, -1.0, -1.0])  # dish frame of an upward dish relative to the body frame


def fps_base_dofs(model) -> tuple:
    """Extra base DOFs for FPS: z always, ry if the model has x, rx if it has y."""
    if not any(b.fps is not None for b in model.bearings):
        return ()
    return tuple(d for d, need in (("z", True), ("rx", "y" in model.dofs), ("ry", "x" in model.dofs)) if need)


def fps_params(spec, weight_per_bearing_N: float, gravity_m_s2: float) -> list:
    """Parameter row of one FPSSpec (see FPSBearings.param_names)."""
    R = spec.radius_m
    kn = spec.normal_stiffness_N_per_m or K_N_FACTOR * weight_per_bearing_N / R
    cn = 2.0 * spec.normal_damping_ratio * np.sqrt(kn * weight_per_bearing_N / gravity_m_s2)
    # stick spring: 1e3 x the pendulum stiffness W_i/R (as sliders: STICK_STIFFNESS_FACTOR·k0);
    # as stiff as k_n it makes the stick mode the fastest of the system.
    ks = spec.stick_stiffness_N_per_m or STICK_STIFFNESS_FACTOR * weight_per_bearing_N / R
    mu_slow = spec.mu if spec.mu_slow < 0 else spec.mu_slow
    return [R, spec.mu, mu_slow, spec.velocity_scale_m_s, kn, cn, ks,
            1.0 if spec.model == "SDM" else 0.0, 1.0 if spec.placement == "upward" else 0.0]


def _rotation(a, b, c):
    """R = Rz(a)·Ry(b)·Rx(c) and the world axes of the rz, ry, rx joints."""
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    Rz = np.array([[ca, -sa, 0], [sa, ca, 0], [0, 0, 1.0]])
    Ry = np.array([[cb, 0, sb], [0, 1.0, 0], [-sb, 0, cb]])
    Rx = np.array([[1.0, 0, 0], [0, cc, -sc], [0, sc, cc]])
    RzRy = Rz @ Ry
    return RzRy @ Rx, {"rz": np.array([0, 0, 1.0]), "ry": Rz[:, 1], "rx": RzRy[:, 0]}


def _dot(a, b):
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def _cross(a, b):
    """Row-wise a × b for (n, 3) arrays (a or b may be a single 3-vector)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    return np.column_stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]])


class FPSBearings(BearingBank):
    """FPS bearings (LDM or SDM each) under the base body.

    Parameters per bearing: R (m), μ_fast, μ_slow, v_ref (m/s), k_n (N/m), c_n (N·s/m),
    k_s (N/m), sdm (0/1), upward (0/1).  ``com_height_m``: height of the base body's centre
    of mass above the isolation plane (the bearing points are at −com_height_m in z)."""

    param_names = ("radius_m", "mu", "mu_slow", "v_ref_m_s", "k_n_N_per_m", "c_n_N_s_per_m",
                   "k_stick_N_per_m", "sdm", "upward")
    n_states_per_bearing = 3  # anchor [p_x, p_y] (m), SDM spring work (J)

    def __init__(self, kinematics, positions_m, params, names=None, com_height_m: float = 0.0):
        if getattr(kinematics, "copies", None):
            raise NotImplementedError("FPS bearings in a batch of building copies")
        super().__init__(kinematics, positions_m, params, names, project_every_step=True)
        self.pb = np.column_stack([self.r, np.full(self.nb, -float(com_height_m))])  # body frame
        self._q = {d: i for d, i in kinematics.q_index.items()}
        self._v = {d: kinematics.nq + i for d, i in kinematics.v_index.items()}
        t = {self._cache.ticket()}
        self.DeclareVectorOutputPort("normal_force", self.nb,
                                     lambda c, o: o.SetFromVector(self._cache.Eval(c)[6]["N"]), t)
        self.DeclareVectorOutputPort("penetration", self.nb,
                                     lambda c, o: o.SetFromVector(self._cache.Eval(c)[6]["delta"]), t)
        self.DeclareVectorOutputPort("force_3d", 3 * self.nb,
                                     lambda c, o: o.SetFromVector(self._cache.Eval(c)[6]["F"].ravel()), t)

    # ---- kinematics (exact pose of the base) -------------------------------------------
    def kinematics(self, state):
        """Plan deformation T_xy (nb,2) m, its rate (nb,2) m/s, and the 3-D geometry dict."""
        g = lambda d, idx: state[idx[d]] if d in idx else 0.0  # noqa: E731
        t = np.array([g(d, self._q) for d in ("x", "y", "z")])
        v = np.array([g(d, self._v) for d in ("x", "y", "z")])
        Rb, axes = _rotation(g("rz", self._q), g("ry", self._q), g("rx", self._q))
        w = sum(axes[d] * g(d, self._v) for d in ("rz", "ry", "rx"))
        arm = self.pb @ Rb.T                      # CM -> bearing point P (world)
        vP = v + _cross(w, arm)
        T = t + arm - self.pb                     # downward: P − P₀
        Td = vP
        arm_c = arm.copy()                        # contact point arm (LDM)
        Q = np.broadcast_to(np.eye(3), (self.nb, 3, 3)).copy()  # dish frame -> world
        geom = dict(arm_P=arm, w=w, Rb=Rb, axes=axes, t=t)
        geom.update(T=T, Td=Td, arm_c=arm_c, Q=Q, vP=vP)
        return T[:, :2].copy(), Td[:, :2].copy(), geom

    def _geometry(self, state, P):
        """kinematics() completed for the upward bearings of parameter table P."""
        _, _, g = self.kinematics(state)
        up = P[:, 8] > 0.5
        if np.any(up):
            Rb, t, w = g["Rb"], g["t"], g["w"]
            S = self.pb[up]                       # post top, relative to the rest CM
            rS = S - t                            # CM -> S (world)
            vS = _cross(w, rS) + self._vt(state)  # velocity of the structure at S
            Tw = S - (t + g["arm_P"][up])         # S − P (world)
            g["T"][up] = _F_UP * (Tw @ Rb)        # F·R_bᵀ·(S − P)
            g["Td"][up] = _F_UP * ((-vS) @ Rb)
            g["arm_c"][up] = rS
            g["Q"][up] = Rb * _F_UP               # R_b·F
        return g

    def _vt(self, state):
        return np.array([state[self._v[d]] if d in self._v else 0.0 for d in ("x", "y", "z")])

    # ---- constitutive law ----------------------------------------------------------------
    def _law(self, state, z, P, friction=True):
        """Everything at one state: forces, rates, powers (see module docstring)."""
        g = self._geometry(state, P)
        T, Td = g["T"], g["Td"]
        R, muf, mus, vref, kn, cn, ks, sdm, up = P.T
        sdm = sdm > 0.5
        D = T.copy()
        D[:, 2] -= R
        dist = np.linalg.norm(D, axis=1)
        n = D / dist[:, None]
        delta = dist - R
        n[sdm] = [0.0, 0.0, -1.0]
        delta[sdm] = -T[sdm, 2]
        ddelta = _dot(n, Td)
        Ntrial = kn * delta + cn * ddelta
        N = np.maximum(Ntrial, 0.0)
        dpos = np.maximum(delta, 0.0)
        p_normal = N * ddelta - kn * dpos * ddelta         # ≥ 0: damping, or release while N = 0
        stored = 0.5 * kn * dpos ** 2
        Tt = Td - ddelta[:, None] * n                      # tangential slip velocity
        F = -N[:, None] * n                                # on the slider, dish frame
        # SDM spring N/R on (T_x, T_y)
        spring = np.where(sdm, N / R, 0.0)
        F[:, :2] -= spring[:, None] * T[:, :2]
        zdot = np.zeros((self.nb, 3))
        zdot[:, 2] = spring * (T[:, 0] * Td[:, 0] + T[:, 1] * Td[:, 1]) / self.energy_scale_J
        p_fric = np.zeros(self.nb)
        if friction:
            b1 = np.zeros((self.nb, 3))
            b1[:, 0] = 1.0
            b1 -= n[:, 0:1] * n
            b1 /= np.linalg.norm(b1, axis=1)[:, None]
            b2 = _cross(n, b1)
            A = np.column_stack([z[:, 0], z[:, 1], np.zeros(self.nb)])
            rho2 = z[:, 0] ** 2 + z[:, 1] ** 2
            A[:, 2] = np.where(sdm, 0.0, R - np.sqrt(np.maximum(R * R - rho2, 0.0)))
            e = T - A
            e2 = np.column_stack([_dot(e, b1), _dot(e, b2)])
            v2 = np.column_stack([_dot(Tt, b1), _dot(Tt, b2)])
            speed = np.linalg.norm(Tt, axis=1)
            mu = muf - (muf - mus) * np.exp(-speed / vref)
            uy = mu * N / ks
            uy_rate = np.where(Ntrial > 0, mu * kn * ddelta / ks, 0.0)
            f2, pd2, p_fric, st = epp_evaluate(e2, v2, np.zeros_like(e2), ks, uy, uy_rate)
            # no friction (μ = 0 or N = 0): the anchor follows the slider exactly (the flow
            # direction e/|e| would be round-off noise and wreck the step-size control)
            free = uy <= 0.0
            pd2[free] = v2[free]
            F -= f2[:, 0:1] * b1 + f2[:, 1:2] * b2
            Adot = pd2[:, 0:1] * b1 + pd2[:, 1:2] * b2
            zdot[:, :2] = Adot[:, :2]
            stored = stored + st
            g.update(b1=b1, b2=b2, e2=e2, uy=uy)
        stored = stored + z[:, 2] * self.energy_scale_J
        # force on the structure (world) and where it acts
        sign = np.where(up > 0.5, -1.0, 1.0)
        Fw = sign[:, None] * np.einsum("kij,kj->ki", g["Q"], F)
        arm = np.where((sdm | (up < 0.5))[:, None], g["arm_P"], g["arm_c"])
        tau = np.zeros(self.kin.nv)
        nq = self.kin.nq
        for j, dname in enumerate(("x", "y", "z")):
            if dname in self._v:
                tau[self._v[dname] - nq] = Fw[:, j].sum()
        moment = _cross(arm, Fw).sum(axis=0)
        for dname in ("rz", "ry", "rx"):
            if dname in self._v:
                tau[self._v[dname] - nq] = g["axes"][dname] @ moment
        g.update(N=N, delta=delta, ddelta=ddelta, F=Fw, n=n, tau=tau, zdot=zdot,
                 power=float(p_normal.sum() + np.sum(p_fric)), stored=float(stored.sum()))
        return g

    def _calc_cache(self, context, value):
        state = self._state_port.Eval(context)
        z, _ = self._z(context)
        g = self._law(state, z, self.params(context))
        value.set_value((g["T"][:, :2].copy(), g["F"][:, :2].copy(), g["tau"], g["zdot"].ravel(),
                         g["power"], g["stored"], g))

    def DoCalcTimeDerivatives(self, context, derivatives):
        c = self._cache.Eval(context)
        derivatives.get_mutable_vector().SetFromVector(np.append(c[3], c[4] / self.energy_scale_J))

    def _project_event(self, context, event, state):
        P = self.params(context)
        z, x = self._z(context)
        g = self._law(self._state_port.Eval(context), z, P)
        e2 = g["e2"]
        e2p = epp_project(e2, np.zeros_like(e2), g["uy"])  # shift of the anchor, tangent basis
        if np.any(e2p):
            dA = e2p[:, 0:1] * g["b1"] + e2p[:, 1:2] * g["b2"]
            z = z.copy()
            z[:, :2] += dA[:, :2]
            x = x.copy()
            x[: self._nz] = z.ravel()
            # the slip happens at the friction force k_s·u_y = μN: book its work
            x[self._nz] += float(np.sum(P[:, 6] * g["uy"] * np.hypot(e2p[:, 0], e2p[:, 1]))) / self.energy_scale_J
            state.get_mutable_continuous_state().SetFromVector(x)

    # ---- initial conditions ------------------------------------------------------------
    def _anchors(self, state, z, P):
        """Anchors for a sliding start (e along the slip velocity) or a push (along T_xy)."""
        g = self._law(state, z, P, friction=False)
        T, n = g["T"], g["n"]
        mu = P[:, 2]  # static friction: μ(0) = μ_slow
        uy = mu * g["N"] / P[:, 6]
        Tt = g["Td"] - g["ddelta"][:, None] * n
        dirv = Tt.copy()
        slow = np.linalg.norm(dirv, axis=1) < 1e-9
        Txy = np.column_stack([T[:, 0], T[:, 1], np.zeros(self.nb)])
        dirv[slow] = Txy[slow] - _dot(Txy[slow], n[slow])[:, None] * n[slow]
        nrm = np.linalg.norm(dirv, axis=1)
        dirv = np.where(nrm[:, None] > 1e-12, dirv / np.maximum(nrm, 1e-300)[:, None], 0.0)
        A = T - uy[:, None] * dirv
        out = z.copy()
        out[:, :2] = A[:, :2]
        out[:, 2] = 0.0
        return out

    def set_push_state(self, context, plant_state):
        z = self._anchors(plant_state, np.zeros((self.nb, 3)), self.params(context))
        context.SetContinuousState(np.append(z.ravel(), 0.0))

    def set_equilibrium(self, context, plant, plant_context, iterations: int = 30):
        """Put the base's z, rx, ry (and their rates) where the FPS carry the base.

        Velocities: least-squares δ̇ = 0 at every bearing.  Positions: Gauss–Newton on
        δ̈ = 0 at every bearing, the accelerations from the plant (M v̇ = τ_FPS + τ_g − C·v;
        forces of other banks and of the superstructure are left out, they act in plan).
        At rest this is the static equilibrium (the penetration that carries the weight), so
        a run at rest stays at rest; with an initial velocity it also carries the
        centripetal part of N (N_t = W + m·v²/R at the vertex), so N(0) is already right.
        Friction anchors are then set for a sliding start (or a push)."""
        P = self.params(context)
        vert = [d for d in ("z", "rx", "ry") if d in self._v]
        if not vert:
            return
        qi = [self._q[d] for d in vert]
        vi = [self._v[d] for d in vert]
        nq = self.kin.nq
        x = np.concatenate([plant.GetPositions(plant_context), plant.GetVelocities(plant_context)])
        z0 = np.zeros((self.nb, 3))

        def ddelta(xx):
            return self._law(xx, z0, P, friction=False)["ddelta"]

        def fd_jac(fun, xx, idx, h):
            f0 = fun(xx)
            J = np.zeros((len(f0), len(idx)))
            for j, i in enumerate(idx):
                xp = xx.copy()
                xp[i] += h
                J[:, j] = (fun(xp) - f0) / h
            return f0, J

        f0, J = fd_jac(ddelta, x, vi, 1e-6)
        x[vi] -= np.linalg.lstsq(J, f0, rcond=None)[0]

        def accel(xx):
            plant.SetPositions(plant_context, xx[:nq])
            plant.SetVelocities(plant_context, xx[nq:])
            g = self._law(xx, self._anchors(xx, z0, P), P)
            rhs = g["tau"] + plant.CalcGravityGeneralizedForces(plant_context) - plant.CalcBiasTerm(plant_context)
            return np.linalg.solve(plant.CalcMassMatrix(plant_context), rhs)

        def ddot_delta(xx):
            vd = accel(xx)
            xdot = np.concatenate([xx[nq:], vd])
            h = 1e-6
            return (ddelta(xx + h * xdot) - ddelta(xx - h * xdot)) / (2 * h)

        # start in contact: z from the weight on the summed normal stiffness (N = 0 has no slope)
        plant.SetPositions(plant_context, x[:nq])
        x[self._q["z"]] += plant.CalcGravityGeneralizedForces(plant_context)[self._v["z"] - nq] / np.sum(P[:, 4])
        R = float(np.min(P[:, 0]))
        for _ in range(iterations):
            r, J = fd_jac(ddot_delta, x, qi, 1e-9 * R)
            step = np.linalg.lstsq(J, r, rcond=None)[0]
            x[qi] -= step
            if np.max(np.abs(step)) < 1e-13 * R:
                break
        plant.SetPositions(plant_context, x[:nq])
        plant.SetVelocities(plant_context, x[nq:])
        z = self._anchors(x, z0, P)
        context.SetContinuousState(np.append(z.ravel(), 0.0))


# ---- post-processing -------------------------------------------------------------------
def fps_history(building, result) -> dict:
    """N (n, nb) N, penetration δ (n, nb) m, T (n, nb, 3) m and the pendular (normal + SDM
    spring) horizontal force on the structure (n, nb, 2) N, from a SimulationResult's plant
    states (friction = result.bearing_force_N["fps"] − pendular)."""
    bank = building.banks["fps"]
    ctx = bank.CreateDefaultContext()
    P = bank.params(ctx)
    z0 = np.zeros((bank.nb, 3))
    out = {k: [] for k in ("N", "delta", "T", "pendular")}
    for x in result.plant_state:
        g = bank._law(x, z0, P, friction=False)
        out["N"].append(g["N"])
        out["delta"].append(g["delta"])
        out["T"].append(g["T"].copy())
        out["pendular"].append(g["F"][:, :2].copy())
    return {k: np.array(v) for k, v in out.items()}


def uplift_intervals(time_s, N, tol_N: float = 0.0) -> list:
    """Per bearing, the [t_start, t_end] intervals (s) with N ≤ tol_N at t > 0."""
    time_s = np.asarray(time_s)
    N = np.asarray(N).reshape(len(time_s), -1)
    out = []
    for k in range(N.shape[1]):
        off = (N[:, k] <= tol_N) & (time_s > 0)
        iv, start = [], None
        for t, o in zip(time_s, off):
            if o and start is None:
                start = t
            if not o and start is not None:
                iv.append((float(start), float(prev)))
                start = None
            prev = t
        if start is not None:
            iv.append((float(start), float(time_s[-1])))
        out.append(iv)
    return out

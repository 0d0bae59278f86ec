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
Friction (Eq. 15) with REAL stick–slip, event-detected (Drake witness functions):
  a tangential element at the contact, state per bearing e (2 components in the orthonormal
  tangent basis b₁ = normalised tangential part of x̂, b₂ = n × b₁), stored as e/u_ref
  (u_ref = max(μ, 0.01)·W_i/k_s, so Drake's error control resolves it on its own scale), and a
  mode flag (continuous state with zero rate: 0 stick, 1 slip; so dense output keeps it).
    stick:  force k_s·e + c_s·v_t on the element (the slider gets the opposite), ė = v_t
            (the slider is held: it can move by at most 2·u_y, no creep), dissipation c_s·|v_t|²;
    slip:   force exactly μN·ê (ê = e/|e|) opposing the slip, dissipation μN·ê·v_t; ê turns
            towards the slip direction as the elastic–plastic flow does (rate |v_t|/u_y,
            bounded by 1/SLIP_TURN_TIME_S in 2-D sliding); straight sliding leaves it fixed.
  Transitions (witnesses, plus a per-step check as a safety net; in fixed-step runs only the
  per-step check, see ``event_detection``): when ê·v_t crosses 0, Coulomb's law decides
  (FPSSpec.reversal = "coulomb", FPSBearings._reversals): the slider slides on in the
  reversed direction at once if the system's acceleration with the friction flipped still
  points that way, else it sticks with the stick force that holds it; "elastoplastic" always
  sticks with e = u_y·ê (the spring then carries the friction through zero).  Stick → slip
  when |k_s·e + c_s·v_t| reaches μN (ê along that force).  The stored energy ½k_s|e|² of the
  stick spring is booked at each switch, so the energy balance is exact.
  μ(v) = μ_fast − (μ_fast − μ_slow)·exp(−|v_t|/v_ref); u_y = μN/k_s.  Defaults: k_s = k_n (the
  stick mode is then no faster than the normal mode), c_s = 2·ζ_s·sqrt(k_s·W_i/g) with
  ζ_s = STICK_DAMPING_RATIO.  READING: the stick state rotates with the tangent basis (its
  rate is the tangential slip velocity; the basis turning at |v_t|/R while stuck is ignored).
SDM (text of Example 1): plane + horizontal spring of stiffness N(t)/R on (T_x, T_y).  Its
  work ∫(N/R)·T·Ṫ dt is the fourth state per bearing, reported as stored energy.
Where the force acts (P-Δ, Eqs. 19–20): on the structure at the actual contact point.
  Downward: the contact is the structure's bearing point P, so the structure gets no P-Δ
  moment (it goes to the dish, i.e. the ground).  Upward: the contact is the post top S,
  displaced by −T from P: the moment N·T goes to the structure.  SDM: at P always (no P-Δ).
Vertical ground acceleration: the plant is in relative coordinates; the diagram adds
  −m·a_g (a_g,z included on the base's z DOF) and gravity is in the plant, so N responds to
  g + a_g,z as in w = [üx, üy, üz + g] of Eq. 1.

Outputs besides those of BearingBank: ``normal_force`` (nb, N), ``penetration`` (nb, m, the
constraint error), ``force_3d`` (3·nb, N, force ON the structure, world axes).
Initial conditions: :meth:`FPSBearings.set_equilibrium` (called by drakeiso.simulate; it also
places the upper floors of a flexible superstructure, :class:`SuperstructureTie`).
"""
from __future__ import annotations

import weakref

import numpy as np

from drakeiso.bearings.base import BearingBank
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (LeafSystem, UnrestrictedUpdateEvent, ValueProducer,
                                       WitnessFunctionDirection)

K_N_FACTOR = 2.0e4
"""Default normal stiffness k_n = K_N_FACTOR·W_i/R (N/m)."""
STICK_DAMPING_RATIO = 0.1
"""Stick dashpot c_s = 2·ζ_s·sqrt(k_s·W_i/g): it damps the stick vibration (the block at rest
settles in ~1/(ζ_s·ω_s) ≈ 0.02 s); larger ratios overdamp the torsional stick mode of a
building (its fast real eigenvalue then sets the explicit step size)."""
SLIP_TURN_TIME_S = 5e-3
"""Shortest time constant (s) with which the friction direction ê turns towards a new slip
direction in 2-D sliding (the elastic–plastic flow turns it with |v|/u_y, ~1e5 1/s, which an
explicit step cannot follow).  Straight-line sliding (Example 1, releases) is unaffected."""
REVERSAL_JOIN_TIME_S = 1e-3
"""At a slip → stick event, the other sliding bearings of the same base whose ê·v_t would
reach zero within this time (s) at their present deceleration are decided with it
(FPSBearings._reversals)."""
MU_REF_MIN = 0.01
"""Floor of the friction coefficient in the unit u_ref of the stick state (see FPSBearings)."""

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
    # stick spring as stiff as the normal law: the stick mode is then no faster than the
    # bearing's vertical mode, which the integrator resolves anyway
    ks = spec.stick_stiffness_N_per_m or kn
    mu_slow = spec.mu if spec.mu_slow < 0 else spec.mu_slow
    u_ref = max(spec.mu, mu_slow, MU_REF_MIN) * weight_per_bearing_N / ks
    cs = 2.0 * STICK_DAMPING_RATIO * np.sqrt(ks * weight_per_bearing_N / gravity_m_s2)
    return [R, spec.mu, mu_slow, spec.velocity_scale_m_s, kn, cn, ks,
            1.0 if spec.model == "SDM" else 0.0, 1.0 if spec.placement == "upward" else 0.0, u_ref, cs,
            1.0 if spec.reversal == "coulomb" else 0.0]


def fps_stiff_modes_rad_s(model) -> np.ndarray:
    """Circular frequencies (rad/s) of the base riding on its FPS normal and stick springs:
    vertical √(Σk_n/M), tangential √(Σk_s/M), rocking √(Σk_n·r²/I) about x and y (those with
    a lever), with M and I of the base floor (the whole building when rigid).  Empty without
    FPS."""
    fps = [b for b in model.bearings if b.fps is not None]
    if not fps:
        return np.zeros(0)
    W_i = model.total_mass_kg * model.gravity_m_s2 / len(fps)
    base = model.floors[0]
    M = model.total_mass_kg if model.rigid else base.mass_kg
    I = np.asarray(base.inertia_xy_kg_m2, float)
    if model.rigid:
        I = I + sum(f.mass_kg * (f.elevation_m - base.elevation_m) ** 2 for f in model.floors[1:])
    rows = np.array([fps_params(b.fps, W_i, model.gravity_m_s2) for b in fps])
    kn, ks = rows[:, 4], rows[:, 6]
    r = np.array([np.asarray(b.position_m, float) - base.com_m for b in fps])
    w2 = np.array([kn.sum() / M, ks.sum() / M, (kn * r[:, 1] ** 2).sum() / I[0], (kn * r[:, 0] ** 2).sum() / I[1]])
    return np.sqrt(w2[w2 > 0.0])


def fps_fastest_mode_rad_s(model) -> float:
    """Highest of fps_stiff_modes_rad_s (rad/s; 0 without FPS).  A fixed-step explicit
    integrator must keep ω·h ≲ 1.5 (RK3) or it goes unstable."""
    w = fps_stiff_modes_rad_s(model)
    return float(w.max()) if w.size else 0.0


_DOFS = ("x", "y", "z", "rz", "ry", "rx")


def _rotation(a, b, c):
    """R = Rz(a)·Ry(b)·Rx(c) (n,3,3) for angle arrays (n,) and the world axes (n,3,3) of the
    rz, ry, rx joints (axes[:, 0], axes[:, 1], axes[:, 2])."""
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    o, z = np.ones_like(a), np.zeros_like(a)
    Rz = np.stack([np.stack([ca, -sa, z], -1), np.stack([sa, ca, z], -1), np.stack([z, z, o], -1)], -2)
    Ry = np.stack([np.stack([cb, z, sb], -1), np.stack([z, o, z], -1), np.stack([-sb, z, cb], -1)], -2)
    Rx = np.stack([np.stack([o, z, z], -1), np.stack([z, cc, -sc], -1), np.stack([z, sc, cc], -1)], -2)
    RzRy = Rz @ Ry
    axes = np.stack([np.stack([z, z, o], -1), Rz[:, :, 1], RzRy[:, :, 0]], 1)
    return RzRy @ Rx, axes


def _rough(P):
    """Bearings with friction (μ_fast or μ_slow > 0) in a parameter table."""
    return (P[:, 1] > 0.0) | (P[:, 2] > 0.0)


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
    k_s (N/m), sdm (0/1), upward (0/1), u_ref (m, unit of the stick state), c_s (N·s/m),
    coulomb (0/1: FPSSpec.reversal, the decision at v = 0 of _reversals, or always stick).
    A batch (kinematics.copies): bearing k belongs to copy k // (nb/copies) and acts on that
    copy's base.  ``com_height_m``: height of the base body's centre
    of mass above the isolation plane (the bearing points are at −com_height_m in z)."""

    param_names = ("radius_m", "mu", "mu_slow", "v_ref_m_s", "k_n_N_per_m", "c_n_N_s_per_m",
                   "k_stick_N_per_m", "sdm", "upward", "stick_unit_m", "c_stick_N_s_per_m", "coulomb")
    n_states_per_bearing = 4  # stick element e/u_ref (2, -), slip flag (0/1), SDM spring work

    def __init__(self, kinematics, positions_m, params, names=None, com_height_m: float = 0.0):
        super().__init__(kinematics, positions_m, params, names, project_every_step=True)
        self.pb = np.column_stack([self.r, np.full(self.nb, -float(com_height_m))])  # body frame
        # per bearing: flat indices into [q; v; 0] (absent DOFs -> the trailing 0) and into
        # [τ; sink] for x, y, z, rz, ry, rx of the base of its copy (a batch: copy-major)
        bases = kinematics.copies or [(kinematics.q_index, kinematics.v_index)]
        per = self.nb // len(bases)
        nq, nv = kinematics.nq, kinematics.nv
        self._bases = [({d: i for d, i in qi.items()}, {d: nq + i for d, i in vi.items()}) for qi, vi in bases]
        self._copy_of = np.arange(self.nb) // per
        self._iq = np.array([[bases[c][0].get(d, nq + nv) for d in _DOFS] for c in self._copy_of])
        self._iv = np.array([[nq + bases[c][1][d] if d in bases[c][1] else nq + nv for d in _DOFS]
                             for c in self._copy_of])
        self._it = np.array([[bases[c][1].get(d, nv) for d in _DOFS] for c in self._copy_of])
        self._q, self._v = self._bases[0]
        t = {self._cache.ticket()}
        self.DeclareVectorOutputPort("normal_force", self.nb,
                                     lambda c, o: o.SetFromVector(self._cache.Eval(c)[6]["N"]), t)
        self.DeclareVectorOutputPort("penetration", self.nb,
                                     lambda c, o: o.SetFromVector(self._cache.Eval(c)[6]["delta"]), t)
        self._witnesses = [
            self.MakeWitnessFunction(name, WitnessFunctionDirection.kPositiveThenNonPositive,
                                     lambda c, i=i: self._witness_values(c)[i],
                                     UnrestrictedUpdateEvent(self._switch_event))
            for i, name in enumerate(("fps_slip_to_stick", "fps_stick_to_slip"))]
        self.DeclareVectorOutputPort("force_3d", 3 * self.nb,
                                     lambda c, o: o.SetFromVector(self._cache.Eval(c)[6]["F"].ravel()), t)

    # ---- kinematics (exact pose of the base) -------------------------------------------
    def kinematics(self, state):
        """Plan deformation T_xy (nb,2) m, its rate (nb,2) m/s, and the 3-D geometry dict
        (per bearing, each with the pose of its copy's base)."""
        se = np.append(state, 0.0)
        q, v = se[self._iq], se[self._iv]            # (nb, 6): x, y, z, rz, ry, rx
        t, vt = q[:, :3], v[:, :3]
        Rb, axes = _rotation(q[:, 3], q[:, 4], q[:, 5])
        w = axes[:, 0] * v[:, 3:4] + axes[:, 1] * v[:, 4:5] + axes[:, 2] * v[:, 5:6]
        arm = np.einsum("kij,kj->ki", Rb, self.pb)  # CM -> bearing point P (world)
        vP = vt + _cross(w, arm)
        T = t + arm - self.pb                     # downward: P − P₀
        Q = np.broadcast_to(np.eye(3), (self.nb, 3, 3)).copy()  # dish frame -> world
        geom = dict(arm_P=arm, w=w, Rb=Rb, axes=axes, t=t, vt=vt, T=T, Td=vP, arm_c=arm.copy(), Q=Q, vP=vP)
        return T[:, :2].copy(), vP[:, :2].copy(), geom

    def _geometry(self, state, P):
        """kinematics() completed for the upward bearings of parameter table P."""
        _, _, g = self.kinematics(state)
        up = P[:, 8] > 0.5
        if np.any(up):
            Rb, t, w = g["Rb"][up], g["t"][up], g["w"][up]
            S = self.pb[up]                       # post top, relative to the rest CM
            rS = S - t                            # CM -> S (world)
            vS = _cross(w, rS) + g["vt"][up]      # velocity of the structure at S
            Tw = S - (t + g["arm_P"][up])         # S − P (world)
            g["T"][up] = _F_UP * np.einsum("kji,kj->ki", Rb, Tw)     # F·R_bᵀ·(S − P)
            g["Td"][up] = _F_UP * np.einsum("kji,kj->ki", Rb, -vS)
            g["arm_c"][up] = rS
            g["Q"][up] = Rb * _F_UP               # R_b·F
        return g

    # ---- constitutive law ----------------------------------------------------------------
    def _law(self, state, z, P, friction=True):
        """Everything at one state: forces, rates, powers (see module docstring)."""
        g = self._geometry(state, P)
        T, Td = g["T"], g["Td"]
        R, muf, mus, vref, kn, cn, ks, sdm, up, uref, cs, _ = P.T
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
        F = -N[:, None] * n                                # on the slider, dish frame
        # SDM spring N/R on (T_x, T_y)
        spring = np.where(sdm, N / R, 0.0)
        F[:, :2] -= spring[:, None] * T[:, :2]
        zdot = np.zeros((self.nb, 4))
        zdot[:, 3] = spring * (T[:, 0] * Td[:, 0] + T[:, 1] * Td[:, 1]) / self.energy_scale_J
        p_fric = np.zeros(self.nb)
        if friction:
            fr = self._friction(T, Td, n, ddelta, N, z, P)
            F -= fr["f"][:, 0:1] * fr["b1"] + fr["f"][:, 1:2] * fr["b2"]
            zdot[:, :2] = fr["sdot"]
            p_fric = fr["power"]
            stored = stored + fr["stored"]
            g.update(fr)
        stored = stored + z[:, 3] * self.energy_scale_J
        # force on the structure (world) and where it acts
        sign = np.where(up > 0.5, -1.0, 1.0)
        Fw = sign[:, None] * np.einsum("kij,kj->ki", g["Q"], F)
        arm = np.where((sdm | (up < 0.5))[:, None], g["arm_P"], g["arm_c"])
        moment = _cross(arm, Fw)
        gen = np.column_stack([Fw, np.einsum("kaj,kj->ka", g["axes"], moment)])  # (nb, 6)
        tau = np.bincount(self._it.ravel(), gen.ravel(), self.kin.nv + 1)[:-1]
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

    # ---- friction: stick–slip element (see the module docstring) -----------------------
    def _friction(self, T, Td, n, ddelta, N, z, P):
        """Tangential element at the contact: force f (nb,2) it carries in the tangent basis
        (b1, b2) (the slider gets −f), state rates, dissipated power (W), stored energy (J)."""
        R, muf, mus, vref, kn, cn, ks, sdm, up, uref, cs, _ = P.T
        b1 = np.zeros((self.nb, 3))
        b1[:, 0] = 1.0
        b1 -= n[:, 0:1] * n
        b1 /= np.linalg.norm(b1, axis=1)[:, None]
        b2 = _cross(n, b1)
        Tt = Td - ddelta[:, None] * n                      # tangential slip velocity
        v2 = np.column_stack([_dot(Tt, b1), _dot(Tt, b2)])
        speed = np.hypot(v2[:, 0], v2[:, 1])
        muN = (muf - (muf - mus) * np.exp(-speed / vref)) * N
        uy = muN / ks
        e2 = uref[:, None] * z[:, :2]
        en = np.hypot(e2[:, 0], e2[:, 1])
        ehat = np.where(en[:, None] > 1e-12 * uref[:, None], e2 / np.maximum(en, 1e-300)[:, None],
                        v2 / np.maximum(speed, 1e-300)[:, None])
        slip = z[:, 2] > 0.5
        f_stick = ks[:, None] * e2 + cs[:, None] * v2
        rough = _rough(P)
        f = np.where(slip[:, None], muN[:, None] * ehat, f_stick) * rough[:, None]
        along = ehat[:, 0] * v2[:, 0] + ehat[:, 1] * v2[:, 1]
        # slip: e rotates towards the slip direction on its circle (2-D flow rule), stick: ė = v
        # (rate |v|/u_y, bounded by 1/SLIP_TURN_TIME_S so that it never sets the step size)
        rot = (en / np.maximum(np.maximum(uy, speed * SLIP_TURN_TIME_S), 1e-3 * uref))[:, None] * (
            v2 - along[:, None] * ehat)
        edot = np.where(slip[:, None], rot, v2)
        edot[~rough] = 0.0
        power = np.where(slip, muN * along, cs * speed ** 2) * rough
        stored = np.where(slip, 0.0, 0.5 * ks * en ** 2) * rough
        return dict(b1=b1, b2=b2, f=f, sdot=edot / uref[:, None], power=power, stored=stored,
                    e2=e2, v2=v2, uy=uy, muN=muN, along=along, f_stick=f_stick, slip=slip)

    def _witness_values(self, context):
        """(w_slip, w_stick): the smallest ê·v_t (m/s) over sliding bearings (sticking when it
        crosses zero) and the smallest (μN − |f|)/(k_s·u_ref) over sticking bearings
        (sliding when it crosses zero); +1 where no bearing qualifies."""
        g = self._cache.Eval(context)[6]
        P = self.params(context)
        rough = _rough(P)
        a = g["along"][rough & g["slip"] & (g["muN"] > 0.0)]
        b = ((g["muN"] - np.hypot(g["f_stick"][:, 0], g["f_stick"][:, 1])) / (P[:, 6] * P[:, 9]))
        b = b[rough & ~g["slip"]]
        return (float(a.min()) if a.size else 1.0), (float(b.min()) if b.size else 1.0)

    event_detection = True
    """Locate stick–slip transitions with witness functions (error-controlled runs).  False
    (set by drakeiso.simulate.Runner for fixed-step runs): transitions at step starts only, so
    a batch of copies takes exactly the steps each copy would take alone."""

    def DoGetWitnessFunctions(self, context):
        return self._witnesses if self.event_detection else []

    def _switch_event(self, context, event, state):
        """Stick ↔ slip transitions (witness events, and a per-step check as a safety net).
        Stick → slip: the stored spring energy ½k_s|e|² is released (booked as dissipated)
        and ê is set along the stick force k_s·e + c_s·v_t.  At ê·v_t = 0: reversal (ê → −ê,
        still sliding) or stick with e = −α·u_y·ê (_reversals; α = −1 keeps the force μN·ê),
        and ½k_s·(α·u_y)² is taken back from the dissipated energy."""
        P = self.params(context)
        z, x = self._z(context)
        g = self._cache.Eval(context)[6]
        if "slip" not in g:
            return
        ks, uref = P[:, 6], P[:, 9]
        live = _rough(P)
        to_stick = live & g["slip"] & (g["muN"] > 0.0) & (g["along"] <= 0.0)
        ft = np.hypot(g["f_stick"][:, 0], g["f_stick"][:, 1])
        to_slip = live & ~g["slip"] & (ft >= g["muN"] * (1.0 - 1e-9))
        if not (np.any(to_stick) or np.any(to_slip)):
            return
        z = z.copy()
        en = np.hypot(g["e2"][:, 0], g["e2"][:, 1])
        work = np.sum(np.where(to_slip, 0.5 * ks * en ** 2, 0.0))
        # slip -> stick, or (Karnopp-type, with a probe of the diagram) straight into the
        # reversed slip; a stick starts with e = −α·u_y·ê (α = −1: the slip force kept, just
        # inside the circle so that the stick witness starts positive)
        reverse, alpha, decided = self._reversals(context, z, g, to_stick, P)
        stick = decided & ~reverse
        a = np.clip(alpha, -(1.0 - 1e-6), 1.0 - 1e-6)
        z[stick, :2] = self._element_state(g, P, a)[stick]
        work -= np.sum(np.where(stick, 0.5 * ks * (a * g["uy"]) ** 2, 0.0))
        z[stick, 2] = 0.0
        z[reverse, :2] = -z[reverse, :2]
        # stick -> slip: the slip starts along the stick force (spring + dashpot)
        fhat = g["f_stick"] / np.maximum(ft, 1e-300)[:, None]
        z[to_slip, :2] = (g["uy"][to_slip] / uref[to_slip])[:, None] * fhat[to_slip]
        z[to_slip, 2] = 1.0
        x = x.copy()
        x[: self._nz] = z.ravel()
        x[self._nz] += work / self.energy_scale_J
        state.get_mutable_continuous_state().SetFromVector(x)

    _project_event = _switch_event  # the base class's per-step event

    # ---- the decision at v_t = 0: stick or reverse (Karnopp-type) ------------------------
    @staticmethod
    def _element_state(g, P, alpha):
        """Stick-element state e/u_ref (nb, 2) whose force is −α·μN·ê, ê the present direction
        of e (α = −1: the present slip force μN·ê, +1: its reverse)."""
        ehat = g["e2"] / np.maximum(np.hypot(g["e2"][:, 0], g["e2"][:, 1]), 1e-300)[:, None]
        return (-alpha * g["uy"] / P[:, 9])[:, None] * ehat

    def attach_probe(self, probe):
        """Let this bank evaluate the whole diagram's acceleration at slip → stick events
        (a :class:`DiagramProbe` of the simulator it runs in; drakeiso.simulate.Runner does
        this).  Without a probe of the running context, a slip → stick event always sticks."""
        self._probes = [r for r in getattr(self, "_probes", []) if r() is not None] + [weakref.ref(probe)]

    def _probe_for(self, context):
        """The attached probe whose live context holds ``context`` (probes are held weakly:
        they belong to their simulator's owner)."""
        for ref in getattr(self, "_probes", ()):
            p = ref()
            if p is not None and self.GetMyContextFromRoot(p.root_context) is context:
                return p
        return None

    def _reversals(self, context, z, g, cand, P):
        """The decision at v_t = 0 for the bearings ``cand`` (sliding, ê·v_t just crossed 0):
        (reverse, α, decided) — which of the ``decided`` bearings slide on in the reversed
        direction s = −ê, and for those that stick the stick force −α·μN·ê to start with
        (α per bearing; −1 keeps the slip force).

        READING (the paper slides permanently and flips μN at v = 0; an exact Coulomb law
        with stick–slip flips it too, unless the static friction can hold the slider).
        Karnopp-type test with the whole diagram's acceleration (DiagramProbe):
          * decided together: ``cand`` and the other sliding bearings of their copies whose
            ê·v_t would reach 0 within REVERSAL_JOIN_TIME_S at their present deceleration
            (the sliders under one base cross together, up to its tiny rocking velocity; one
            at a time, the first would always "reverse" against the others' friction);
          * every decided bearing is put into slip along s with the friction μ(0)·N opposing
            it; those whose tangential acceleration then points along s (s·a_t > 0) reverse,
            the others stick, and the test is repeated for the rest;
          * when all of a copy's decided bearings stick, their stick forces start at the
            force that holds them: s·a_t is affine in a common α with force α·μN·s on each
            (α = −1: the slip force kept, +1: reversed); α is its least-squares zero,
            clipped to the friction circle (the statically indeterminate split between the
            bearings of one base is thus in proportion to μN).
        The flip rings the compliant normal and stick springs; their vibration velocity at
        the bearing point (~Δa/ω) can exceed the new slip velocity for a few milliseconds, so
        ê·v_t may cross 0 again: the decision is then taken again, and the flip back fails
        (the constrained acceleration points the new way), so the bearing sticks with α
        clipped to the force it had, breaking away as soon as the spring loads — the force
        on the slider stays μN·s throughout (a joined bearing still moving the old way goes
        the same way).  Without this the stick spring carried the
        friction from +μN to −μN over ~π/ω_s (7 ms at the default k_s) at every reversal,
        and N lagged its jump by as long."""
        alpha = -np.ones(self.nb)
        reverse = np.zeros(self.nb, bool)
        rest = cand & (P[:, 11] < 0.5)  # FPSSpec.reversal == "elastoplastic": they stick
        cand = cand & ~rest
        probe = self._probe_for(context) if np.any(cand) else None
        if probe is None:
            return reverse, alpha, cand | rest
        ehat = g["e2"] / np.maximum(np.hypot(g["e2"][:, 0], g["e2"][:, 1]), 1e-300)[:, None]
        along_s = self._constrained_test(probe, context, z, g, cand, P, ehat)
        others = (_rough(P) & g["slip"] & (g["muN"] > 0.0) & ~cand
                  & np.isin(self._copy_of, self._copy_of[cand]))
        if np.any(others):
            # (the constraint set of along_s does not change: the joined bearings slide)
            cand = cand | (others & (g["along"] <= along_s(z) * REVERSAL_JOIN_TIME_S))

        def trial(flip):
            zz = z.copy()
            zz[cand, :2] = self._element_state(g, P, alpha)[cand]
            zz[cand, 2] = 0.0
            zz[flip, :2] = self._element_state(g, P, np.ones(self.nb))[flip]
            zz[flip, 2] = 1.0
            return zz

        flip = cand.copy()
        first = None
        while np.any(flip):
            p = along_s(trial(flip))
            first = p if first is None else first
            if np.all(p[flip] > 0.0):
                break
            flip &= p > 0.0
        reverse = flip
        stops = [c for c in np.unique(self._copy_of[cand & ~reverse])
                 if not np.any(reverse[(self._copy_of == c) & cand])]  # mixed: keep the slip force
        p_old = along_s(trial(np.zeros(self.nb, bool))) if stops else None  # α = −1 everywhere
        for c in stops:
            mine = (self._copy_of == c) & cand
            d = first[mine] - p_old[mine]  # first: every decided bearing reversed (α = +1)
            if np.dot(d, d) > 0.0:
                alpha[mine] = np.clip(-1.0 - 2.0 * np.dot(p_old[mine], d) / np.dot(d, d), -1.0, 1.0)
        return reverse, alpha, cand | rest

    def _constrained_test(self, probe, context, z, g, cand, P, ehat):
        """s·a_t (m/s², s = −ê) per bearing as a function of trial bank states zz.

        a_t = a₀ + J_t·Δv̇: a₀ the diagram's present tangential accelerations (DiagramProbe)
        without the part of v̇ the constraints C take up (the stiff springs' own vibration),
        Δv̇ the response to the change of this bank's generalized force, M·Δv̇ = Δτ + Cᵀλ,
        C·Δv̇ = 0.  C holds the normal rates of the bearings in contact and the tangential
        rates of the sticking bearings not being decided (of the copies concerned): stiff
        springs that settle within a few of their periods and carry the change, as the
        exact constraints of the paper would.  Without C the friction moment's jump would
        count as a rocking acceleration of the base: at the bearing points that is larger
        than the sliding acceleration (Example 1: 2.3 against 0.29 m/s²)."""
        x = self._state_port.Eval(context)
        a_now, vdot, M = probe.evaluate(self)
        mine = np.isin(self._copy_of, self._copy_of[cand])
        Jt, Jn = self._rate_jacobians(x, z, P, np.unique(self._it[mine]))
        stuck = mine & ~g["slip"] & _rough(P) & ~cand
        C = np.vstack([Jn[mine & (g["N"] > 0.0)], Jt[stuck].reshape(-1, Jt.shape[2])])
        MiC = np.linalg.solve(M, C.T) if C.size else None

        def settled(y):
            """y with the part the constraints C take up removed (M-orthogonal projection)."""
            return y if MiC is None else y - MiC @ np.linalg.lstsq(C @ MiC, C @ y, rcond=None)[0]

        # the present acceleration without the stiff springs' own vibration
        a0 = a_now - np.einsum("kij,j->ki", Jt, vdot - settled(vdot))
        tau0 = self._law(x, z, P)["tau"]

        def along_s(zz):
            y = settled(np.linalg.solve(M, self._law(x, zz, P)["tau"] - tau0))
            a = a0 + np.einsum("kij,j->ki", Jt, y)
            return -(a[:, 0] * ehat[:, 0] + a[:, 1] * ehat[:, 1])

        return along_s

    def _rate_jacobians(self, x, z, P, columns):
        """J_t (nb, 2, nv): tangential slip velocity in (b₁, b₂) per generalized velocity, and
        J_n (nb, nv): penetration rate δ̇ per generalized velocity, at the positions of the
        plant state x (both are linear in v: exact by unit velocities).  Only the velocity
        indices ``columns`` are filled (the bearings read their base's DOFs only, self._it;
        index nv, an absent DOF, is skipped)."""
        nq, nv = self.kin.nq, self.kin.nv
        xx = np.array(x, float)
        xx[nq:] = 0.0
        base = self._law(xx, z, P)
        Jt, Jn = np.zeros((self.nb, 2, nv)), np.zeros((self.nb, nv))
        for k in (int(c) for c in columns if c < nv):
            xx[nq + k] = 1.0
            gk = self._law(xx, z, P)
            Jt[:, :, k] = gk["v2"] - base["v2"]
            Jn[:, k] = gk["ddelta"] - base["ddelta"]
            xx[nq + k] = 0.0
        return Jt, Jn

    # ---- initial conditions ------------------------------------------------------------
    def _stick_states(self, state, z, P):
        """Friction states for a sliding start (slip, e along the slip velocity) or, at rest,
        for a push (stick, e = u_y along the push: the friction is fully mobilised)."""
        g = self._law(state, z, P, friction=False)
        fr = self._friction(g["T"], g["Td"], g["n"], g["ddelta"], g["N"], z, P)
        T2 = np.column_stack([_dot(g["T"], fr["b1"]), _dot(g["T"], fr["b2"])])
        v2 = fr["v2"]
        speed = np.hypot(v2[:, 0], v2[:, 1])
        moving = speed > 1e-9
        d = np.where(moving[:, None], v2, T2)
        dn = np.hypot(d[:, 0], d[:, 1])
        d = np.where(dn[:, None] > 1e-12, d / np.maximum(dn, 1e-300)[:, None], 0.0)
        uy = P[:, 2] * g["N"] / P[:, 6]  # static friction μ(0) = μ_slow
        out = np.zeros((self.nb, 4))
        out[:, :2] = (uy * (1.0 - 1e-6) / P[:, 9])[:, None] * d
        out[:, 2] = np.where(moving & _rough(P), 1.0, 0.0)
        return out

    def set_push_state(self, context, plant_state):
        z = self._stick_states(plant_state, np.zeros((self.nb, 4)), self.params(context))
        context.SetContinuousState(np.append(z.ravel(), 0.0))

    def set_equilibrium(self, context, plant, plant_context, iterations: int = 30, tie=None):
        """Put the base's z, rx, ry (and their rates) where the FPS carry the base.

        Velocities: least-squares δ̇ = 0 at every bearing.  Positions: Gauss–Newton on
        δ̈ = 0 at every bearing, the accelerations from the plant (M v̇ = τ_FPS + τ_g − C·v;
        forces of other banks and of the superstructure are left out, they act in plan).
        At rest this is the static equilibrium (the penetration that carries the weight), so
        a run at rest stays at rest; with an initial velocity it also carries the
        centripetal part of N (N_t = W + m·v²/R at the vertex), so N(0) is already right.
        Friction anchors are then set for a sliding start (or a push).  With a
        :class:`SuperstructureTie` the upper floors' z are unknowns too (residual: their
        vertical acceleration relative to the base, zero at rest)."""
        P = self.params(context)
        nq, ncp = self.kin.nq, len(self._bases)
        vert = [d for d in ("z", "rx", "ry") if d in self._v]
        if not vert:
            return
        rows = tie.rows if tie is not None else []
        # unknowns per copy (same order in every copy, so copies are perturbed together:
        # they are independent, the Jacobian is block diagonal)
        unk = [[(qi[d], vi[d]) for d in vert] for qi, vi in self._bases]
        for r in rows:
            unk[r["copy"]].append((r["zj"][0], nq + r["zj"][1]))
        res_copy = np.concatenate([self._copy_of, [r["copy"] for r in rows]]).astype(int)
        x = np.concatenate([plant.GetPositions(plant_context), plant.GetVelocities(plant_context)])
        z0 = np.zeros((self.nb, 4))

        def ddelta(xx):
            return self._law(xx, z0, P, friction=False)["ddelta"]

        def block_solve(fun, xx, col, h):
            """Gauss–Newton step −J⁻¹·f per copy, J by forward differences (col 0: q, 1: v)."""
            f0 = fun(xx)
            n = len(unk[0])
            J = np.zeros((len(f0), n))
            for j in range(n):
                xp = xx.copy()
                for c in range(ncp):
                    xp[unk[c][j][col]] += h
                J[:, j] = (fun(xp) - f0) / h
            step = np.zeros(ncp * n)
            for c in range(ncp):
                m = res_copy[: len(f0)] == c
                step[c * n:(c + 1) * n] = np.linalg.lstsq(J[m], f0[m], rcond=None)[0]
            return step

        def apply(xx, step, col):
            n = len(unk[0])
            for c in range(ncp):
                for j in range(n):
                    xx[unk[c][j][col]] -= step[c * n + j]

        # velocities: δ̇ = 0 at every bearing, upper floors moving vertically with the base
        for r in rows:
            x[nq + r["zj"][1]] = x[nq + r["zb"][1]]
        n0 = len(vert)
        unk_v = [u[:n0] for u in unk]
        unk, saved = unk_v, unk
        apply(x, block_solve(ddelta, x, 1, 1e-6), 1)
        unk = saved

        def accel(xx):
            plant.SetPositions(plant_context, xx[:nq])
            plant.SetVelocities(plant_context, xx[nq:])
            g = self._law(xx, self._stick_states(xx, z0, P), P)
            rhs = g["tau"] + plant.CalcGravityGeneralizedForces(plant_context) - plant.CalcBiasTerm(plant_context)
            if tie is not None:
                rhs = rhs + tie.evaluate(xx, np.zeros(self.kin.nv))[0]
            return np.linalg.solve(plant.CalcMassMatrix(plant_context), rhs)

        def ddot_delta(xx):
            vd = accel(xx)
            xdot = np.concatenate([xx[nq:], vd])
            h = 1e-6
            out = (ddelta(xx + h * xdot) - ddelta(xx - h * xdot)) / (2 * h)
            return np.concatenate([out, [vd[r["zj"][1]] - vd[r["zb"][1]] for r in rows]])

        # on the surfaces first (a release from a displaced position starts on the sphere,
        # u²/2R above the vertex): Gauss–Newton on δ = 0 for the base's z, rx, ry; the upper
        # floors of a tie move up with the base
        def delta(xx):
            return self._law(xx, z0, P, friction=False)["delta"]

        z_before = [x[qi["z"]] for qi, _ in self._bases]
        unk, saved = unk_v, unk
        R = float(np.min(P[:, 0]))
        for _ in range(iterations):
            step = block_solve(delta, x, 0, 1e-7 * R)
            apply(x, step, 0)
            if np.max(np.abs(step)) < 1e-12 * R:
                break
        unk = saved
        for r in rows:
            x[r["zj"][0]] += x[self._bases[r["copy"]][0]["z"]] - z_before[r["copy"]]
        # then in contact: z from the weight on the summed normal stiffness (N = 0 has no slope)
        plant.SetPositions(plant_context, x[:nq])
        grav = plant.CalcGravityGeneralizedForces(plant_context)
        for c, (qi, vi) in enumerate(self._bases):
            weight = grav[vi["z"] - nq] + sum(grav[r["zj"][1]] for r in rows if r["copy"] == c)
            x[qi["z"]] += weight / np.sum(P[self._copy_of == c, 4])
            for r in rows:
                if r["copy"] == c:
                    x[r["zj"][0]] = x[qi["z"]] + grav[r["zj"][1]] / r["k"]
        for _ in range(iterations):
            step = block_solve(ddot_delta, x, 0, 1e-9 * R)
            apply(x, step, 0)
            if np.max(np.abs(step)) < 1e-13 * R:
                break
        plant.SetPositions(plant_context, x[:nq])
        plant.SetVelocities(plant_context, x[nq:])
        z = self._stick_states(x, z0, P)
        context.SetContinuousState(np.append(z.ravel(), 0.0))


class DiagramProbe:
    """The accelerations and mass matrix of a running diagram at its live state, for the
    decision at v = 0 of an FPS bank (FPSBearings._reversals).

    ``root`` is the diagram a Simulator runs, ``root_context`` that simulator's context (the
    one event handlers see), ``building`` the subsystem that exports
    ``generalized_acceleration``.  Evaluations use a scratch context: the live one is
    never changed."""

    FD_STEP_S = 1e-6
    """Time step (s) of the central difference that turns v̇ into the sliders' tangential
    accelerations (it carries the velocity-product terms of the exact kinematics)."""

    def __init__(self, root, root_context, building, plant):
        self.root_context = root_context
        self._scratch = root.CreateDefaultContext()
        self._building, self._plant = building, plant
        self._acc = building.GetOutputPort("generalized_acceleration")

    def evaluate(self, bank):
        """At the live state: the sliders' tangential accelerations (nb, 2) m/s² in the tangent
        basis (b₁, b₂), the plant's generalized acceleration v̇ and its mass matrix M(q) (kg,
        kg·m, kg·m²)."""
        s = self._scratch
        s.SetTimeStateAndParametersFrom(self.root_context)
        vdot = np.asarray(self._acc.Eval(self._building.GetMyContextFromRoot(s)))
        pc = self._plant.GetMyContextFromRoot(s)
        xdot = np.concatenate([self._plant.MapVelocityToQDot(pc, self._plant.GetVelocities(pc)), vdot])
        x = self._plant.GetPositionsAndVelocities(pc)
        bctx = bank.GetMyContextFromRoot(s)
        z, P, h = bank._z(bctx)[0], bank.params(bctx), self.FD_STEP_S
        v2 = [bank._law(x + sgn * h * xdot, z, P)["v2"] for sgn in (1.0, -1.0)]
        return (v2[0] - v2[1]) / (2.0 * h), vdot, self._plant.CalcMassMatrix(pc)


# ---- post-processing -------------------------------------------------------------------
def fps_history(building, result) -> dict:
    """N (n, nb) N, penetration δ (n, nb) m, T (n, nb, 3) m and the pendular (normal + SDM
    spring) horizontal force on the structure (n, nb, 2) N, from a SimulationResult's plant
    states (friction = result.bearing_force_N["fps"] − pendular)."""
    bank = building.banks["fps"]
    ctx = bank.CreateDefaultContext()
    P = bank.params(ctx)
    z0 = np.zeros((bank.nb, 4))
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
        iv, start, prev = [], None, None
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


# ---- FPS under a flexible superstructure -----------------------------------------------
TIE_OMEGA_RAD_S = 2.0 * np.pi * 70.0
"""Angular frequency of the vertical tie of each upper floor to the base, rad/s (about the
bearings' normal mode with the default k_n, so it does not cost integrator steps)."""

TIE_DAMPING_RATIO = 0.3
"""Damping of the tie, ratio of critical for the floor's mass alone (1.0 overdamps the
relative vertical mode of two floors and its real eigenvalue sets the explicit step)."""


class SuperstructureTie(LeafSystem):
    """Carries the floors above the base on the FPS when the superstructure is flexible.

    READING (the condensed superstructure of the model file has plan DOFs only): each upper
    floor j gets a vertical DOF z_j, tied to the rigid vertical motion of the base under it
    by a stiff spring–dashpot (k_j = m_j·ω², c_j = 2·ζ·m_j·ω, ω = TIE_OMEGA_RAD_S,
    ζ = TIE_DAMPING_RATIO):

        Δ_j = z_j − (z_b − ry_b·d_x + rx_b·d_y),   d = (X_j + u_j) − (X_b + u_b)  (plan, m)
        τ = −(k_j·Δ_j + c_j·Δ̇_j)·∂Δ_j/∂q

    so the weight m_j·(g + üg_z) and the vertical inertia of every floor reach the bearings
    (N_t includes the whole building's centripetal term of the LDM), with the P-Δ moment of
    the floor's weight (its lever d moves with the plan displacements).  The overturning
    moment of the storey shears, f_j = stiffness force on floor j (input, N), acts on the
    base's rocking DOFs: M_y = −Σ h_j·f_jx, M_x = +Σ h_j·f_jy (h_j = height of floor j above
    the base's centre of mass, m).  Rocking inertia of the upper floors and the horizontal
    motion h_j·ry_b that rigid rocking would add to them are neglected (the compliant normal
    law keeps rocking at ~δ/B ~ 1e-5 rad); the work of the overturning couple on that rocking
    has no kinematic counterpart in the plan DOFs and is booked with the dissipated energy
    (so it shows, and the energy balance stays closed).
    Ports: inputs ``plant_state``, ``stiffness_force`` (nv); outputs ``generalized_force``,
    ``stored_energy`` (J); continuous state: dissipated energy (units of energy_scale_J)."""

    def __init__(self, layout, model, omega_rad_s: float = TIE_OMEGA_RAD_S):
        super().__init__()
        self.nq, self.nv = layout.nq, layout.nv
        self.energy_scale_J = 1.0
        rows = []
        for c in range(layout.n_copies):
            base = layout.body_of(c, 0)
            bd = layout.body_dofs[base]
            for f in range(1, len(model.floors)):
                j = layout.body_of(c, f)
                if j == base:
                    continue
                dj = layout.body_dofs[j]
                m = layout.body_mass_kg[j]
                rows.append(dict(copy=c, zj=dj["z"], zb=bd["z"], xj=dj.get("x"), yj=dj.get("y"), xb=bd.get("x"),
                                 yb=bd.get("y"), rx=bd.get("rx"), ry=bd.get("ry"),
                                 X=layout.body_com_m[j][:2] - layout.body_com_m[base][:2],
                                 h=layout.body_com_m[j][2] - layout.body_com_m[base][2],
                                 k=m * omega_rad_s ** 2, c=2.0 * TIE_DAMPING_RATIO * m * omega_rad_s))
        self.rows = rows
        self._x = self.DeclareVectorInputPort("plant_state", self.nq + self.nv)
        self._f = self.DeclareVectorInputPort("stiffness_force", self.nv)
        self.DeclareContinuousState(1)
        self._cache = self.DeclareCacheEntry(
            "tie_evaluation", ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=self._calc),
            {self.all_sources_ticket()})
        t = {self._cache.ticket()}
        self.DeclareVectorOutputPort("generalized_force", self.nv,
                                     lambda c, o: o.SetFromVector(self._cache.Eval(c)[0]), t)
        self.DeclareVectorOutputPort("stored_energy", 1, lambda c, o: o.SetFromVector([self._cache.Eval(c)[1]]), t)

    def evaluate(self, x, fstiff):
        """(τ (nv) N/N·m, stored J, dissipated power W, Δ per floor m)."""
        q, v = x[: self.nq], x[self.nq:]
        Q = lambda i: q[i[0]] if i is not None else 0.0  # noqa: E731
        tau = np.zeros(self.nv)
        stored = power = 0.0
        deltas = []
        for r in self.rows:
            d = r["X"] + np.array([Q(r["xj"]) - Q(r["xb"]), Q(r["yj"]) - Q(r["yb"])])
            ry, rx = Q(r["ry"]), Q(r["rx"])
            J = {r["zj"]: 1.0, r["zb"]: -1.0}
            for key, val in ((r["ry"], d[0]), (r["rx"], -d[1]), (r["xj"], ry), (r["xb"], -ry),
                             (r["yj"], -rx), (r["yb"], rx)):
                if key is not None:
                    J[key] = J.get(key, 0.0) + val
            delta = Q(r["zj"]) - (Q(r["zb"]) - ry * d[0] + rx * d[1])
            ddot = sum(val * v[key[1]] for key, val in J.items())
            F = r["k"] * delta + r["c"] * ddot
            for key, val in J.items():
                tau[key[1]] -= F * val
            stored += 0.5 * r["k"] * delta ** 2
            power += r["c"] * ddot ** 2
            deltas.append(delta)
            # overturning couple of the storey shear at floor j
            for key, fi, sgn in ((r["ry"], r["xj"], -1.0), (r["rx"], r["yj"], 1.0)):
                if key is not None and fi is not None:
                    M = sgn * r["h"] * fstiff[fi[1]]
                    tau[key[1]] += M
                    power -= M * v[key[1]]
        return tau, stored, power, np.array(deltas)

    def _calc(self, context, value):
        value.set_value(self.evaluate(self._x.Eval(context), self._f.Eval(context)))

    def DoCalcTimeDerivatives(self, context, derivatives):
        derivatives.get_mutable_vector().SetAtIndex(0, self._cache.Eval(context)[2] / self.energy_scale_J)

    def dissipated_energy(self, state_vector) -> float:
        return float(state_vector[0]) * self.energy_scale_J

    def vertical_dofs(self):
        """Velocity indices of the upper floors' z DOFs."""
        return [r["zj"][1] for r in self.rows]

"""Independent implementations of drakeiso's release-test equations, for cross-checks.

Two peers, written from the model file (``BuildingModel``) without using drakeiso's Drake
systems or its bearing code, so that a bug in one is not repeated in the other:

* :func:`scipy_release`: the same ODE as drakeiso (plan DOFs per floor or one rigid body,
  bearings at their plan positions with exact rigid-body kinematics of the base, isotropic
  elastic–perfectly-plastic (EPP) elements with the plastic displacements as ODE states,
  flow rule ṗ = n·max(0, n·ḋ − u̇_Y) on the yield surface with the exact rate of the yield
  displacement (LCFM slope and velocity factor φ(|ḋ|), using d̈), clipped return-map force)
  integrated by :func:`scipy.integrate.solve_ivp`.  Supports rigid and flexible models,
  linear/BHM/THM hysteresis, CCFM and LCFM friction (F_f = (F0 + k_r·|d|)·φ(|ḋ|),
  φ = 1 − (1 − ρ)·exp(−|ḋ|/v_ref)), linear viscous bearings, the lumped device with its
  quarters and eccentricity, releases along any plan direction.

* :func:`opensees_release`: the same model in OpenSeesPy, built from standard OpenSees
  elements (3-D model with the plan DOFs free): ``elastomericBearingPlasticity`` (coupled,
  circular plasticity) for the rubber laws, ``flatSliderBearing`` with ``Coulomb`` or
  ``VelDependent`` friction for the sliders, zeroLength Elastic springs for linear and
  viscous laws and for an exact spring decomposition of the condensed stiffness λk·K
  (general coupled K without direct x–y entries: Solarino's Table 3, shear-type buildings),
  rigid links from the floor nodes, Newmark average acceleration.  Not modelled: LCFM,
  Bouc–Wen, FPS (NotImplementedError).  See its docstring.

Friction regularisation (the same in all three codes): a slider is an EPP element whose
elastic branch is the stick spring k_stick of the model file (drakeiso.bearings.friction);
drakeiso keeps it on its yield surface by a projection after every step (velocity factor
frozen within the step), scipy_release by the exact consistency rate above, OpenSees'
flatSliderBearing by its own return map at every Newton iteration (μ from the trial
velocity).  Stated differences: OpenSees is small-rotation (rigid links linear in θ,
sensor a = a_O + θ̈·ẑ×r); scipy and drakeiso are exact in θ.

Both peers handle only release tests (no ground motion); both return the sensor
accelerations (absolute plan acceleration of the sensor point along its direction, which
turns with the floor in scipy_release) and the base displacement at the output times.
"""
from __future__ import annotations

import dataclasses as dc
import os
import time

import numpy as np

# ----------------------------------------------------------------------------------------
# Common geometry
# ----------------------------------------------------------------------------------------


@dc.dataclass
class PeerResult:
    """Output of a peer run (SI)."""

    time_s: np.ndarray
    sensor_names: list
    sensor_accelerations_m_s2: np.ndarray  # (n, n_sensors)
    base_displacement_m: np.ndarray  # (n, 2) plan displacement of the base body CM
    base_rotation_rad: np.ndarray  # (n,)
    wall_time_s: float
    info: dict


def _bodies(model):
    """Per body: (mass, Izz, plan CM); floor -> body; base CM plan."""
    m = np.array([f.mass_kg for f in model.floors])
    com = np.array([f.com_m for f in model.floors])
    if model.rigid:
        M = m.sum()
        c = (m[:, None] * com).sum(0) / M
        I = sum(f.inertia_z_kg_m2 for f in model.floors) + float(np.sum(m * np.sum((com - c) ** 2, 1)))
        return [(M, I, c)], [0] * len(model.floors)
    return [(f.mass_kg, f.inertia_z_kg_m2, np.asarray(f.com_m, float)) for f in model.floors], \
        list(range(len(model.floors)))


def _arm(model, b, c0):
    """Plan arm (m) of bearing ``b`` from the base body's centre of mass ``c0``.  The lumped
    device acts at the base body's centre of mass offset by ``position_m − floors[0].com_m``
    (its eccentricity and quarter offsets), whatever that body is (drakeiso.diagram._arm)."""
    if getattr(b, "lumped", False):
        return np.asarray(b.position_m, float) - np.asarray(model.floors[0].com_m, float)
    return np.asarray(b.position_m, float) - c0


def _bearing_laws(model):
    """Flat list of EPP elements and linear parts per bearing (all in N/m, m).

    Returns r (nb,2) arms from the base CM, elements [(bearing, k, u_y, slope, ρ, v_ref)]
    (yield displacement (u_y + slope·|d|)·φ(|ḋ|), φ = 1 − (1 − ρ)·exp(−|ḋ|/v_ref); ρ = 1
    for rubber elements), linear k (nb,), viscous c (nb,)."""
    c0 = _bodies(model)[0][0][2]  # base body CM (plan)
    r, elems, klin, cvis = [], [], [], []
    for i, b in enumerate(model.bearings):
        if b.fps is not None:
            raise NotImplementedError("peers do not model FPS bearings")
        r.append(_arm(model, b, c0))
        kl = 0.0
        h = b.hysteresis
        if h is not None:
            if h.model == "linear":
                kl += h.k0
            elif h.model == "BHM":
                kl += h.k1
                elems.append((i, h.k0 - h.k1, h.u_y, 0.0, 1.0, 1.0))
            elif h.model == "THM":
                kl += h.k2
                elems.append((i, h.k1 - h.k2, h.u_B, 0.0, 1.0, 1.0))
                elems.append((i, h.k0 - h.k1, h.u_y, 0.0, 1.0, 1.0))
            else:
                raise NotImplementedError(f"peers do not model {h.model} hysteresis")
        if b.friction is not None:
            f = b.friction
            ks = f.k_stick_N_per_m
            elems.append((i, ks, f.F0_N / ks, f.k_r_N_per_m / ks, f.slow_to_fast, f.v_ref_m_s))
        klin.append(kl)
        cvis.append(b.viscous_N_s_per_m)
    return np.array(r), elems, np.array(klin), np.array(cvis)


def _sensor_table(model, bodies, floor_body):
    rows = []
    for s in model.sensors:
        b = floor_body[s.floor]
        rows.append((b, np.asarray(s.position_m, float) - bodies[b][2], np.asarray(s.direction, float)))
    return rows


# ----------------------------------------------------------------------------------------
# scipy solve_ivp peer
# ----------------------------------------------------------------------------------------
class _ReleaseODE:
    """State y = [q (nbody·nd), v (nbody·nd), p (n_elem·2)], q floor-major like model.K.

    EPP element with yield displacement u_Y(d, ḋ) = (u_y + s·|d|)·φ(|ḋ|): force
    f = k·min(1, u_Y/|e|)·e with e = d − p; on the yield surface the flow rule is
    ṗ = n·max(0, n·ḋ − u̇_Y), n = e/|e|, where u̇_Y includes φ'(|ḋ|)·(ḋ·d̈)/|ḋ| (the forces do
    not depend on ṗ, so d̈ is known before ṗ: exact consistency, no projection needed)."""

    YIELD_TOL = 1e-9

    def __init__(self, model):
        self.model = model
        self.bodies, self.floor_body = _bodies(model)
        self.dofs = list(model.dofs)
        self.nd = len(self.dofs)
        self.nbody = len(self.bodies)
        self.n = self.nbody * self.nd
        self.minv = 1.0 / np.array([(I if d == "rz" else m) for (m, I, _) in self.bodies for d in self.dofs])
        self.r, self.elems, self.klin, self.cvis = _bearing_laws(model)
        E = np.array(self.elems, float).reshape(-1, 6)
        self.eb = E[:, 0].astype(int)
        self.ek, self.eu, self.eslope, self.erho, self.evref = E[:, 1], E[:, 2], E[:, 3], E[:, 4], E[:, 5]
        self.vdep = bool(np.any(self.erho != 1.0))
        self.ne = len(self.elems)
        self.flex = (not model.rigid) and bool(np.any(model.K))
        if self.flex:
            self.Kk = model.lambda_k * model.K
            self.C = model.damping_coefficient() * model.K
        self.ix = {d: (self.dofs.index(d) if d in self.dofs else None) for d in ("x", "y", "rz")}
        self.sensors = _sensor_table(model, self.bodies, self.floor_body)
        self.nfev = 0

    def base_q(self, y, off):
        g = lambda d: (y[off + self.ix[d]] if self.ix[d] is not None else 0.0)  # noqa: E731
        return g("x"), g("y"), g("rz")

    def kin(self, y):
        x, yy, th = self.base_q(y, 0)
        vx, vy, w = self.base_q(y, self.n)
        c, s = np.cos(th), np.sin(th)
        r = self.r
        rr = np.column_stack([c * r[:, 0] - s * r[:, 1], s * r[:, 0] + c * r[:, 1]])
        d = rr - r + np.array([x, yy])
        dd = np.column_stack([vx - w * rr[:, 1], vy + w * rr[:, 0]])
        return d, dd, rr

    def _phi(self, dde):
        """Velocity factor φ(|ḋ|) and dφ/d|ḋ| per element, and |ḋ|."""
        vn = np.hypot(dde[:, 0], dde[:, 1])
        ex = np.exp(-vn / self.evref)
        return 1.0 - (1.0 - self.erho) * ex, (1.0 - self.erho) * ex / self.evref, vn

    def epp_force(self, d, dd, p):
        """Forces (ne,2) of the EPP elements and what the flow rule needs."""
        de, dde = d[self.eb], dd[self.eb]
        dn = np.hypot(de[:, 0], de[:, 1])
        phi, _, _ = self._phi(dde)
        uy = (self.eu + self.eslope * dn) * phi
        e = de - p
        en = np.hypot(e[:, 0], e[:, 1])
        inv = 1.0 / np.maximum(en, 1e-300)
        f = (self.ek * np.minimum(1.0, uy * inv))[:, None] * e
        return f, (de, dde, dn, phi, uy, e, en, inv)

    def epp_flow(self, aux, ddd):
        """ṗ (ne,2) given the bearing accelerations d̈ (nb,2)."""
        de, dde, dn, phi, uy, e, en, inv = aux
        uy_rate = self.eslope * (de[:, 0] * dde[:, 0] + de[:, 1] * dde[:, 1]) / np.maximum(dn, 1e-300) * phi
        if self.vdep:
            _, dphi, vn = self._phi(dde)
            a = ddd[self.eb]
            vrate = (dde[:, 0] * a[:, 0] + dde[:, 1] * a[:, 1]) / np.maximum(vn, 1e-300)
            uy_rate = uy_rate + (self.eu + self.eslope * dn) * dphi * vrate
        rate = (e[:, 0] * dde[:, 0] + e[:, 1] * dde[:, 1]) * inv - uy_rate
        lam = np.where((en >= uy * (1 - self.YIELD_TOL)) & (rate > 0), rate * inv, 0.0)
        return lam[:, None] * e

    def accel(self, y):
        n = self.n
        q, v = y[:n], y[n:2 * n]
        p = y[2 * n:].reshape(self.ne, 2)
        d, dd, rr = self.kin(y)
        fe, aux = self.epp_force(d, dd, p)
        fb = -(self.klin[:, None] * d + self.cvis[:, None] * dd)
        np.subtract.at(fb, self.eb, fe)
        tau = np.zeros(n)
        for k, comp in (("x", fb[:, 0].sum()), ("y", fb[:, 1].sum()),
                        ("rz", float(np.sum(rr[:, 0] * fb[:, 1] - rr[:, 1] * fb[:, 0])))):
            if self.ix[k] is not None:
                tau[self.ix[k]] += comp
        if self.flex:
            tau -= self.Kk @ q + self.C @ v
        a = tau * self.minv
        ax, ay, al = self.base_q(a, 0)
        w = self.base_q(y, n)[2]
        ddd = np.column_stack([ax - al * rr[:, 1] - w * w * rr[:, 0], ay + al * rr[:, 0] - w * w * rr[:, 1]])
        return a, self.epp_flow(aux, ddd)

    def rhs(self, t, y):
        self.nfev += 1
        a, pdot = self.accel(y)
        return np.concatenate([y[self.n:2 * self.n], a, pdot.ravel()])

    def initial_state(self, u0, direction):
        """Every floor translated rigidly by u0 along direction; element states of a monotonic
        quasi-static push (φ(0) = ρ: static friction)."""
        y0 = np.zeros(2 * self.n + 2 * self.ne)
        dirv = np.asarray(direction, float) / np.linalg.norm(direction)
        for b in range(self.nbody):
            for j, dname in enumerate(("x", "y")):
                if self.ix[dname] is not None:
                    y0[b * self.nd + self.ix[dname]] = u0 * dirv[j]
        d, _, _ = self.kin(y0)
        de = d[self.eb]
        dn = np.hypot(de[:, 0], de[:, 1])
        uy = (self.eu + self.eslope * dn) * self.erho
        p = np.maximum(dn - uy, 0.0)[:, None] * de / np.maximum(dn, 1e-300)[:, None]
        y0[2 * self.n:] = p.ravel()
        return y0

    def sensor_acc(self, Y):
        """Y (n_t, n_state) -> (n_t, n_sensors) absolute plan accelerations (no ground motion)."""
        out = np.zeros((len(Y), len(self.sensors)))
        for i, y in enumerate(Y):
            a, _ = self.accel(y)
            for k, (b, r, dvec) in enumerate(self.sensors):
                o = b * self.nd
                g = lambda arr, dn: (arr[o + self.ix[dn]] if self.ix[dn] is not None else 0.0)  # noqa: E731
                th, w, al = g(y, "rz"), g(y[self.n:], "rz"), g(a, "rz")
                c, s = np.cos(th), np.sin(th)
                rx, ry = c * r[0] - s * r[1], s * r[0] + c * r[1]
                ax = g(a, "x") - al * ry - w * w * rx
                ay = g(a, "y") + al * rx - w * w * ry
                out[i, k] = ax * (c * dvec[0] - s * dvec[1]) + ay * (s * dvec[0] + c * dvec[1])
        return out


def scipy_release(model, u0_m, duration_s, dt_out_s=0.005, rtol=1e-8, atol=1e-10,
                  method="RK45", direction=(1.0, 0.0), max_step=np.inf) -> PeerResult:
    """Release test of ``model`` (rigid or flexible) by scipy.integrate.solve_ivp.

    atol is absolute on every state (m, rad, m/s, rad/s); the default 1e-10 resolves the
    friction elements' elastic range F0/k_stick (µm) to ~1e-4."""
    from scipy.integrate import solve_ivp
    ode = _ReleaseODE(model)
    y0 = ode.initial_state(u0_m, direction)
    n_out = int(np.floor(duration_s / dt_out_s + 1e-9)) + 1
    t_eval = np.arange(n_out) * dt_out_s
    t0 = time.perf_counter()
    sol = solve_ivp(ode.rhs, (0.0, t_eval[-1]), y0, method=method, t_eval=t_eval, rtol=rtol,
                    atol=atol, max_step=max_step)
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    Y = sol.y.T
    acc = ode.sensor_acc(Y)
    wall = time.perf_counter() - t0
    bx = np.column_stack([Y[:, ode.ix[d]] if ode.ix[d] is not None else np.zeros(n_out) for d in ("x", "y")])
    th = Y[:, ode.ix["rz"]] if ode.ix["rz"] is not None else np.zeros(n_out)
    return PeerResult(t_eval, model.sensor_names(), acc, bx, th, wall,
                      {"method": method, "rtol": rtol, "atol": atol, "nfev": int(sol.nfev),
                       "n_states": len(y0)})


# ----------------------------------------------------------------------------------------
# OpenSeesPy peer
# ----------------------------------------------------------------------------------------
def opensees_available() -> bool:
    try:
        import openseespy.opensees  # noqa: F401
        return True
    except Exception:  # noqa: BLE001  (import of the binary module can fail in many ways)
        return False


def _spring_decomposition(A):
    """Springs of a symmetric matrix: A = Σ_{i<j} (−A_ij)(e_i − e_j)(e_i − e_j)ᵀ + Σ_i (Σ_j A_ij) e_i e_iᵀ.

    Returns [(i, j, k)] (j = None: grounded spring at i); negative k allowed."""
    out = []
    n = len(A)
    scale = max(float(np.max(np.abs(A))), 1e-300)
    for i in range(n):
        for j in range(i + 1, n):
            if abs(A[i, j]) > 1e-14 * scale:
                out.append((i, j, -A[i, j]))
        rs = float(A[i].sum())
        if abs(rs) > 1e-14 * scale:
            out.append((i, None, rs))
    return out


def opensees_release(model, u0_m, duration_s, dt_out_s=0.005, dt_s=0.001, push_steps=200,
                     direction=(1.0, 0.0), tol=1e-10, normal_force_N=1.0e6, verbose=False) -> PeerResult:
    """Release test of ``model`` in OpenSeesPy (3-D model ``ndm=3, ndf=6``; the plan DOFs
    x, y, rz are free, z, rx, ry fixed on every floor).

    Nodes and elements (tags local to this call):

    * one node per body (floor, or the rigid block) at its centre of mass with mass
      (m, m, ·, ·, ·, I_z); y / rz fixed when the model lacks that DOF;
    * each bearing: elements between a fixed node and a node at the bearing's plan position
      tied to the base node by ``rigidLink beam``, all with COUPLED (circular) shear laws as
      drakeiso's isotropic ones: BHM = ``elastomericBearingPlasticity`` (kInit = k0,
      qd = (k0−k1)·u_y, α1 = k1/k0, α2 = 0); THM = the same element with (k1, (k1−k2)·u_B,
      k2/k1) in parallel with one with (k0−k1, (k0−k1)·u_y, 0); linear = zeroLength Elastic
      k0 in x and y; viscous = zeroLength Elastic(0, eta = c) in x and y; friction (CCFM and
      velocity-dependent) = ``flatSliderBearing`` with kInit = k_stick (drakeiso's
      regularisation), a constant normal force ``normal_force_N`` (an InitStrainMaterial
      axial spring whose deformation the rigid link holds at 0) and ``frictionModel
      Coulomb`` (μ = F0/N) or ``VelDependent`` (μ = μ_fast − (μ_fast − μ_slow)·exp(−|v|/v_ref)
      with μ_slow/μ_fast = slow_to_fast: drakeiso's law, v the slip-plane deformation rate).
      LCFM (F0 + k_r·|d|) has no OpenSees law here: NotImplementedError.
    * condensed superstructure λk·K (+ C = a·K, a = ``model.damping_coefficient()``): an
      EXACT spring decomposition.  Each floor rotation θ_b is made a translation of
      auxiliary nodes rigidLink-ed to the floor node, at (0, L) (x DOF = x_b − L·θ_b) and,
      with a y DOF, at (L, 0) (y DOF = y_b + L·θ_b), L = √(I_z/m) of the base body.  In
      these coordinates the energy ½qᵀKq splits into an x block and a y block when K has no
      x–y entries (shear-type buildings, Solarino's [x, rz]); each block A is decomposed by
      :func:`_spring_decomposition` into zeroLength Elastic springs (E = λk·k, eta = a·k,
      negative k allowed) between those DOFs and to the ground.  K with direct x–y coupling
      raises NotImplementedError.  (openseespy 3.7's Lagrange handler rejects equalDOF and
      equalDOF_Mixed on part of a node's DOFs — "LagrangeMP_FE - ConstrainedDOFs size !=
      Lagrange size" — hence rigid links only.)

    Push-and-release: imposed displacements (an ``sp`` load pattern, ``push_steps``
    increments) move the base node to u0·direction with its rotation held at 0, so every
    bearing is pushed monotonically (static friction φ(0) = ρ) as in drakeiso's initial
    condition; the floors follow statically and are then set exactly to the rigid
    translation; the pattern is removed and all nodes get consistent initial accelerations
    (bearing forces and −λk·K·q0 over the masses).  Transient: Newmark average acceleration
    (γ = 1/2, β = 1/4), fixed ``dt_s``, Newton, Lagrange constraints, NormDispIncr with
    tolerance max(tol, 1e-15·F_ref) (the norm includes the Lagrange multipliers, forces of
    order F_ref = u0·(Σ bearing stiffness + λk·max|K|), whose round-off is above 1e-10).

    ``verbose=False`` sends OpenSees' own messages to /dev/null (it warns about every
    zeroLength spring between non-coincident nodes, which the decomposition uses on purpose);
    a failed analysis raises RuntimeError either way.

    Kinematics are small-rotation (rigidLink is linear in θ; sensor acceleration
    a_O + θ̈·ẑ×r along the sensor's direction, not turned with the floor): the difference to
    drakeiso's exact rotation is O(θ), e.g. 1e-3 relative at θ = 1e-3 rad."""
    import openseespy.opensees as ops

    bodies, floor_body = _bodies(model)
    dofs = list(model.dofs)
    dirv = np.asarray(direction, float) / np.linalg.norm(direction)
    for j, dn in enumerate(("x", "y")):
        if abs(dirv[j]) > 1e-12 and dn not in dofs:
            raise ValueError(f"release direction {tuple(dirv)} needs a {dn} DOF")
    PLAN = {"x": 1, "y": 2, "rz": 6}  # model DOF -> OpenSees DOF
    free = [PLAN[d] for d in ("x", "y", "rz") if d in dofs]
    nb = len(bodies)
    t0 = time.perf_counter()
    ops.wipe()
    if not verbose:
        ops.logFile(os.devnull, "-noEcho")
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    body_fix = [0 if k in free else 1 for k in range(1, 7)]
    for b, (m, I, c) in enumerate(bodies):
        ops.node(1 + b, float(c[0]), float(c[1]), 0.0)
        ops.mass(1 + b, m, m, 0.0, 0.0, 0.0, I)
        ops.fix(1 + b, *body_fix)
    GROUND = 100000
    ops.node(GROUND, 0.0, 0.0, 0.0)
    ops.fix(GROUND, *[1] * 6)
    tag = {"mat": 0, "ele": 0, "node": 200000, "frn": 0}

    def newmat(*args):
        tag["mat"] += 1
        ops.uniaxialMaterial(args[0], tag["mat"], *args[1:])
        return tag["mat"]

    def newele(*args):
        tag["ele"] += 1
        ops.element(args[0], tag["ele"], *args[1:])
        return tag["ele"]

    def newnode(x, y):
        tag["node"] += 1
        ops.node(tag["node"], float(x), float(y), 0.0)
        return tag["node"]

    rigid_axial = newmat("Elastic", 1e3 * normal_force_N)
    zero = newmat("Elastic", 0.0)
    normal = newmat("InitStrainMaterial", rigid_axial, -1e-3)  # N = normal_force_N at 0 deformation
    bearing_args = ("-P", rigid_axial, "-T", zero, "-My", zero, "-Mz", zero, "-orient", 0, 0, 1, 1, 0, 0)

    followers = []  # (node, body, arm from body CM): nodes moving rigidly with a body
    c0 = bodies[0][2]
    k_sum = 0.0
    for bspec in model.bearings:
        if bspec.fps is not None:
            raise NotImplementedError("opensees_release does not model FPS bearings")
        arm = _arm(model, bspec, c0)
        top, bot = newnode(*(c0 + arm)), newnode(*(c0 + arm))
        ops.fix(bot, *[1] * 6)
        ops.rigidLink("beam", 1, top)
        followers.append((top, 0, arm))
        h = bspec.hysteresis
        if h is not None:
            k_sum += h.k0
            if h.model == "linear":
                mt = newmat("Elastic", h.k0)
                newele("zeroLength", bot, top, "-mat", mt, mt, "-dir", 1, 2)
            elif h.model == "BHM":
                newele("elastomericBearingPlasticity", bot, top, h.k0, (h.k0 - h.k1) * h.u_y, h.k1 / h.k0,
                       0.0, 2.0, *bearing_args)
            elif h.model == "THM":
                newele("elastomericBearingPlasticity", bot, top, h.k1, (h.k1 - h.k2) * h.u_B, h.k2 / h.k1,
                       0.0, 2.0, *bearing_args)
                newele("elastomericBearingPlasticity", bot, top, h.k0 - h.k1, (h.k0 - h.k1) * h.u_y, 0.0,
                       0.0, 2.0, *bearing_args)
            else:
                raise NotImplementedError(f"opensees_release does not model {h.model} hysteresis")
        f = bspec.friction
        if f is not None:
            if f.k_r_N_per_m:
                raise NotImplementedError("opensees_release: LCFM (F0 + k_r·|d|) has no OpenSees law here")
            k_sum += f.k_stick_N_per_m
            tag["frn"] += 1
            mu = f.F0_N / normal_force_N
            if f.slow_to_fast == 1.0:
                ops.frictionModel("Coulomb", tag["frn"], mu)
            else:
                ops.frictionModel("VelDependent", tag["frn"], f.slow_to_fast * mu, mu, 1.0 / f.v_ref_m_s)
            newele("flatSliderBearing", bot, top, tag["frn"], f.k_stick_N_per_m, "-P", normal, "-T", zero,
                   "-My", zero, "-Mz", zero, "-orient", 0, 0, 1, 1, 0, 0)
        if bspec.viscous_N_s_per_m:
            mt = newmat("Elastic", 0.0, bspec.viscous_N_s_per_m)
            newele("zeroLength", bot, top, "-mat", mt, mt, "-dir", 1, 2)
    n_bearing_eles = tag["ele"]

    # condensed superstructure: exact spring decomposition of λk·K (+ a·K damping)
    k_ss = 0.0
    if not model.rigid and np.any(model.K):
        K = model.K
        lk, a_damp = model.lambda_k, model.damping_coefficient()
        k_ss = lk * float(np.max(np.abs(K)))
        L = float(np.sqrt(bodies[0][1] / bodies[0][0]))
        nd = len(dofs)
        kind = [dofs[k % nd] for k in range(len(K))]
        body = [k // nd for k in range(len(K))]
        if "x" in dofs and "y" in dofs:
            ix = [k for k in range(len(K)) if kind[k] == "x"]
            iy = [k for k in range(len(K)) if kind[k] == "y"]
            if np.any(np.abs(K[np.ix_(ix, iy)]) > 1e-12 * np.max(np.abs(K))):
                raise NotImplementedError("opensees_release: condensed K with direct x–y coupling")
        coords = {1: [], 2: []}  # per block (OpenSees DOF 1 or 2): coordinate nodes

        def coord(blk, node):
            if node not in coords[blk]:
                coords[blk].append(node)
            return coords[blk].index(node)

        aux = {}
        for b in range(nb):
            c = bodies[b][2]
            for blk, (ox, oy, name) in ((1, (0.0, L, "x")), (2, (L, 0.0, "y"))):
                if name in dofs and "rz" in dofs:
                    n_aux = newnode(c[0] + ox, c[1] + oy)
                    ops.rigidLink("beam", 1 + b, n_aux)
                    aux[(b, blk)] = n_aux
                    followers.append((n_aux, b, np.array([ox, oy])))
        G = {1: {}, 2: {}}  # q index -> {coordinate: coefficient} per block
        for k in range(len(K)):
            b = body[k]
            if kind[k] in ("x", "y"):
                blk = PLAN[kind[k]]
                G[blk][k] = {coord(blk, 1 + b): 1.0}
            else:  # θ_b = (x_b − w_b)/L in the x block, (v_b − y_b)/L in the y block
                for blk, sgn in ((1, 1.0), (2, -1.0)):
                    if (b, blk) in aux:
                        G[blk][k] = {coord(blk, 1 + b): sgn / L, coord(blk, aux[(b, blk)]): -sgn / L}
        rot_blk = 1 if "x" in dofs else 2
        for blk in (1, 2):
            if not coords[blk]:
                continue
            A = np.zeros((len(coords[blk]),) * 2)
            for i, j in zip(*np.nonzero(K)):
                # a term lives in the block of its translation (θθ terms: rot_blk)
                blk_ij = PLAN.get(kind[i]) if kind[i] != "rz" else (PLAN.get(kind[j]) if kind[j] != "rz" else rot_blk)
                if blk_ij != blk:
                    continue
                for ci, gi in G[blk][i].items():
                    for cj, gj in G[blk][j].items():
                        A[ci, cj] += K[i, j] * gi * gj
            for i, j, k in _spring_decomposition(0.5 * (A + A.T)):
                mt = newmat("Elastic", lk * k, a_damp * k)
                newele("zeroLength", GROUND if j is None else coords[blk][j], coords[blk][i], "-mat", mt,
                       "-dir", blk)
    n_eles = tag["ele"]
    tol_eff = max(tol, 1e-15 * abs(u0_m) * (k_sum + k_ss))

    def analysis(kind):
        ops.constraints("Lagrange")
        ops.numberer("RCM")
        ops.system("UmfPack")
        ops.test("NormDispIncr", tol_eff, 50)
        ops.algorithm("Newton")
        if kind == "Static":
            ops.integrator("LoadControl", 1.0 / push_steps)
        else:
            ops.integrator("Newmark", 0.5, 0.25)
        ops.analysis(kind)

    # ---- push: imposed displacement of the base node to u0·direction, rotation held
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    target = {1: u0_m * dirv[0], 2: u0_m * dirv[1], 6: 0.0}
    for k in free:
        ops.sp(1, k, float(target[k]))
    analysis("Static")
    if ops.analyze(push_steps) != 0:
        raise RuntimeError("OpenSees push failed")
    ops.remove("loadPattern", 1)
    ops.wipeAnalysis()
    ops.loadConst("-time", 0.0)
    ops.setTime(0.0)
    # exact rigid translation of every floor and of the nodes tied to them
    for n in [1 + b for b in range(nb)] + [n for n, _, _ in followers]:
        for k in (1, 2):
            ops.setNodeDisp(n, k, float(target[k]), "-commit")
        for k in (3, 4, 5, 6):
            ops.setNodeDisp(n, k, 0.0, "-commit")
    # generalized force of the bearings ON the base, from their resisting forces at the top node
    push_force = np.zeros(3)
    arms = {n: arm for n, b, arm in followers if b == 0}
    for e in range(1, n_bearing_eles + 1):
        j = ops.eleNodes(e)[1]
        fr = np.asarray(ops.eleForce(e))[6:12]
        arm = arms[j]
        fx, fy = -fr[0], -fr[1]
        push_force += [fx, fy, arm[0] * fy - arm[1] * fx - fr[5]]
    acc0 = np.zeros((nb, 3))  # (x, y, rz) per body
    acc0[0] += push_force / np.array([bodies[0][0], bodies[0][0], bodies[0][1]])
    if not model.rigid and np.any(model.K):
        q0 = np.concatenate([[{"x": target[1], "y": target[2], "rz": 0.0}[d] for d in dofs] for _ in range(nb)])
        fK = -model.lambda_k * model.K @ q0
        for k, val in enumerate(fK):
            b, d = divmod(k, len(dofs))
            acc0[b, ("x", "y", "rz").index(dofs[d])] += val / (bodies[b][1] if dofs[d] == "rz" else bodies[b][0])
    acc0[:, [("x", "y", "rz").index(d) for d in ("x", "y", "rz") if d not in dofs]] = 0.0
    for b in range(nb):
        for k, val in zip((1, 2, 6), acc0[b]):
            ops.setNodeAccel(1 + b, k, float(val), "-commit")
    for n, b, arm in followers:
        a = acc0[b]
        for k, val in zip((1, 2, 6), (a[0] - a[2] * arm[1], a[1] + a[2] * arm[0], a[2])):
            ops.setNodeAccel(n, k, float(val), "-commit")
    analysis("Transient")

    sensors = _sensor_table(model, bodies, floor_body)
    n_out = int(np.floor(duration_s / dt_out_s + 1e-9)) + 1
    every = int(round(dt_out_s / dt_s))
    if abs(every * dt_s - dt_out_s) > 1e-12:
        raise ValueError("dt_out_s must be a multiple of dt_s")
    acc = np.zeros((n_out, len(sensors)))
    bx = np.zeros((n_out, 2))
    th = np.zeros(n_out)

    def sample(k):
        nodes_a = [ops.nodeAccel(1 + b) for b in range(nb)]
        for s, (b, r, dvec) in enumerate(sensors):
            a = nodes_a[b]
            acc[k, s] = (a[0] - a[5] * r[1]) * dvec[0] + (a[1] + a[5] * r[0]) * dvec[1]
        u = ops.nodeDisp(1)
        bx[k] = u[0], u[1]
        th[k] = u[5]

    sample(0)
    for k in range(1, n_out):
        if ops.analyze(every, dt_s) != 0:
            raise RuntimeError(f"OpenSees transient failed at t = {ops.getTime():.4f} s")
        sample(k)
    wall = time.perf_counter() - t0
    ops.wipe()
    return PeerResult(np.arange(n_out) * dt_out_s, model.sensor_names(), acc, bx, th, wall,
                      {"integrator": "Newmark average acceleration (gamma=1/2, beta=1/4)", "dt_s": dt_s,
                       "push_steps": push_steps, "test": f"NormDispIncr {tol_eff:g}, Newton",
                       "elements": n_eles, "bearing_elements": n_bearing_eles,
                       "push_force_N": float(np.hypot(push_force[0], push_force[1])),
                       "push_moment_N_m": float(push_force[2])})


# ----------------------------------------------------------------------------------------
# Comparison metric
# ----------------------------------------------------------------------------------------
def nrmse(a, ref) -> float:
    """‖a − ref‖ / ‖ref‖ over all samples and channels (RMS error over RMS of the reference)."""
    a, ref = np.asarray(a, float), np.asarray(ref, float)
    return float(np.sqrt(np.mean((a - ref) ** 2)) / max(np.sqrt(np.mean(ref ** 2)), 1e-300))

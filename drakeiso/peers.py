"""Independent implementations of drakeiso's release-test equations, for cross-checks.

Two peers, written from the model file (``BuildingModel``) without using drakeiso's Drake
systems or its bearing code, so that a bug in one is not repeated in the other:

* :func:`scipy_release`: the same ODE as drakeiso (plan DOFs per floor or one rigid body,
  bearings at their plan positions with exact rigid-body kinematics of the base, isotropic
  elastic–perfectly-plastic (EPP) elements with the plastic displacements as ODE states,
  flow rule ṗ = n·max(0, n·ḋ) on the yield surface, clipped return-map force) integrated
  by :func:`scipy.integrate.solve_ivp`.  Supports rigid and flexible models, BHM/THM/linear
  hysteresis, CCFM friction (LCFM: F_f = F0 + k_r·|d|), linear viscous bearings.

* :func:`opensees_release`: the same model in OpenSeesPy (a 2-D ``ndm=2, ndf=3`` model: x, y,
  rz in the plan).  One node per body (floor, or the rigid block) at its centre of mass with
  mass (m, m, I_z); y is fixed when the model has no y DOF.  Each bearing is a
  ``zeroLength`` element in directions 1 and 2 between a fixed ground node and a node at the
  bearing's plan position, tied to the base node by a ``rigidLink beam``.  Materials:
  THM = Parallel(Elastic k2, ElasticPP(k1−k2, u_B), ElasticPP(k0−k1, u_y)); friction =
  ElasticPP(k_stick, F0/k_stick) (the same regularisation as drakeiso); viscous = Elastic(0,
  eta=c).  The condensed superstructure stiffness λk·K (10×10 for Solarino, coupling x and
  θ of different floors) is represented EXACTLY by springs: every condensed DOF is made
  available as DOF 1 of a node (x: the floor node itself; θ: an auxiliary node tied by
  ``equalDOF_Mixed`` to the floor node's DOF 3), and K = Σ_{i<j} (−K_ij)(e_i − e_j)(e_i − e_j)ᵀ
  + Σ_i (Σ_j K_ij) e_i e_iᵀ, i.e. a zeroLength Elastic spring −λk·K_ij between DOFs i and j
  and a grounded spring λk·Σ_j K_ij at DOF i (negative stiffnesses are allowed); each spring
  carries eta = a·(its K entry), so C = a·K with a = ``model.damping_coefficient()``.
  OpenSees has no general stiffness-matrix element in openseespy 3.x; this decomposition is
  the intended workaround, BUT it does not run yet (constraint handlers, see
  :func:`opensees_release`): flexible models raise NotImplementedError for now.

  Differences to drakeiso that remain (stated, not hidden): OpenSees is a small-rotation
  model (rigidLink is linear in θ, sensors use a = a_O + θ̈ ẑ×r), and its bearings are two
  uncoupled uniaxial laws in x and y (square yield surface) where drakeiso's are isotropic
  (circular).  For the symmetric Solarino layout released along x, θ ≈ 0 and the bearings'
  y deformations are tiny, so both differences are below the comparison tolerance.

  Push-and-release: a static displacement-controlled push of the base node to u0 (in
  ``push_steps`` increments, so every bearing's state is that of a monotonic push; the
  floors follow statically), then the floors are set exactly to the rigid translation u0
  (as drakeiso's initial condition), the load pattern is removed, the base node is given
  the consistent initial acceleration −P/m_base (P the push force at u0), and a transient
  runs with Newmark average acceleration (γ = 1/2, β = 1/4), fixed dt (default 1 ms),
  Newton iterations with a NormDispIncr test (1e-10 m), Lagrange constraints (Transformation left rigidLink-ed nodes unmoved in a check with openseespy 3.x).

Both peers handle only release tests (no ground motion); both return the sensor
accelerations (absolute plan acceleration of the sensor point along its direction, which
turns with the floor in scipy_release) and the base displacement at the output times.
"""
from __future__ import annotations

import dataclasses as dc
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


def _bearing_laws(model):
    """Flat list of EPP elements and linear parts per bearing (all in N/m, m).

    Returns r (nb,2) arms from the base CM, elements [(bearing, k, u_y)], linear k (nb,),
    viscous c (nb,), friction slope (nb,) [LCFM], friction element indices."""
    c0 = _bodies(model)[0][0][2]  # base body CM (plan)
    r, elems, klin, cvis = [], [], [], []
    fric = []
    for i, b in enumerate(model.bearings):
        if b.fps is not None:
            raise NotImplementedError("peers do not model FPS bearings")
        r.append(np.asarray(b.position_m, float) - c0)
        kl = 0.0
        h = b.hysteresis
        if h is not None:
            if h.model == "linear":
                kl += h.k0
            elif h.model == "BHM":
                kl += h.k1
                elems.append((i, h.k0 - h.k1, h.u_y, 0.0))
            elif h.model == "THM":
                kl += h.k2
                elems.append((i, h.k1 - h.k2, h.u_B, 0.0))
                elems.append((i, h.k0 - h.k1, h.u_y, 0.0))
            else:
                raise NotImplementedError(f"peers do not model {h.model} hysteresis")
        if b.friction is not None:
            f = b.friction
            if f.slow_to_fast != 1.0:
                raise NotImplementedError("peers do not model velocity-dependent friction")
            fric.append(len(elems))
            elems.append((i, f.k_stick_N_per_m, f.F0_N / f.k_stick_N_per_m, f.k_r_N_per_m / f.k_stick_N_per_m))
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
    """State y = [q (nbody·nd), v (nbody·nd), p (n_elem·2)], q floor-major like model.K."""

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
        self.eb = np.array([e[0] for e in self.elems], int)
        self.ek = np.array([e[1] for e in self.elems])
        self.eu = np.array([e[2] for e in self.elems])
        self.eslope = np.array([e[3] for e in self.elems])  # yield-displacement slope per |d| (LCFM)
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

    def epp(self, d, dd, p):
        """Forces (ne,2) and flow rates of the EPP elements (bearing deformation d, rate dd)."""
        de, dde = d[self.eb], dd[self.eb]
        dn = np.hypot(de[:, 0], de[:, 1])
        uy = self.eu + self.eslope * dn
        uy_rate = self.eslope * (de[:, 0] * dde[:, 0] + de[:, 1] * dde[:, 1]) / np.maximum(dn, 1e-300)
        e = de - p
        en = np.hypot(e[:, 0], e[:, 1])
        inv = 1.0 / np.maximum(en, 1e-300)
        f = (self.ek * np.minimum(1.0, uy * inv))[:, None] * e
        rate = (e[:, 0] * dde[:, 0] + e[:, 1] * dde[:, 1]) * inv - uy_rate
        lam = np.where((en >= uy * (1 - self.YIELD_TOL)) & (rate > 0), rate * inv, 0.0)
        return f, lam[:, None] * e

    def accel(self, y):
        n = self.n
        q, v = y[:n], y[n:2 * n]
        p = y[2 * n:].reshape(self.ne, 2)
        d, dd, rr = self.kin(y)
        fe, pdot = self.epp(d, dd, p)
        fb = -(self.klin[:, None] * d + self.cvis[:, None] * dd)
        np.subtract.at(fb, self.eb, fe)
        tau = np.zeros(n)
        for k, comp in (("x", fb[:, 0].sum()), ("y", fb[:, 1].sum()),
                        ("rz", float(np.sum(rr[:, 0] * fb[:, 1] - rr[:, 1] * fb[:, 0])))):
            if self.ix[k] is not None:
                tau[self.ix[k]] += comp
        if self.flex:
            tau -= self.Kk @ q + self.C @ v
        return tau * self.minv, pdot

    def rhs(self, t, y):
        self.nfev += 1
        a, pdot = self.accel(y)
        return np.concatenate([y[self.n:2 * self.n], a, pdot.ravel()])

    def initial_state(self, u0, direction):
        y0 = np.zeros(2 * self.n + 2 * self.ne)
        dirv = np.asarray(direction, float) / np.linalg.norm(direction)
        for b in range(self.nbody):
            for j, dname in enumerate(("x", "y")):
                if self.ix[dname] is not None:
                    y0[b * self.nd + self.ix[dname]] = u0 * dirv[j]
        d, _, _ = self.kin(y0)
        de = d[self.eb]
        dn = np.hypot(de[:, 0], de[:, 1])
        uy = self.eu + self.eslope * dn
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


def opensees_release(model, u0_m, duration_s, dt_out_s=0.005, dt_s=0.001, push_steps=200,
                     direction=(1.0, 0.0), tol=1e-10, experimental_flexible=False) -> PeerResult:
    """Release test of ``model`` in OpenSeesPy (see the module docstring for the model).

    Flexible models raise NotImplementedError unless ``experimental_flexible``: the spring
    decomposition of K needs equalDOF_Mixed, which the Lagrange handler rejects
    ("LagrangeMP_FE - ConstrainedDOFs size != Lagrange size", then the process exits), while
    the Transformation handler leaves rigidLink-ed bearing nodes unmoved when the retained
    node carries an SP fix, and Penalty did not converge to 1e-10 (checks with openseespy
    3.x on this machine).  Case (b) is therefore not compared against OpenSees yet."""
    import openseespy.opensees as ops

    if not model.rigid and np.any(model.K) and not experimental_flexible:
        raise NotImplementedError(
            "OpenSees peer: flexible superstructure not supported (equalDOF_Mixed fails under the "
            "Lagrange handler, rigidLink under Transformation; see opensees_release docstring)")

    if tuple(np.asarray(direction, float) / np.linalg.norm(direction)) != (1.0, 0.0):
        raise NotImplementedError("opensees_release pushes along x only")
    bodies, floor_body = _bodies(model)
    dofs = list(model.dofs)
    if "x" not in dofs:
        raise ValueError("model has no x DOF")
    nd = len(dofs)
    t0 = time.perf_counter()
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    # body nodes 1..nbody at the CM (plan coordinates)
    for b, (m, I, c) in enumerate(bodies):
        tag = 1 + b
        ops.node(tag, float(c[0]), float(c[1]))
        ops.mass(tag, m, m, I)
        fix = [0, 1 if "y" not in dofs else 0, 1 if "rz" not in dofs else 0]
        if any(fix):
            ops.fix(tag, *fix)
    GROUND = 1000
    ops.node(GROUND, 0.0, 0.0)
    ops.fix(GROUND, 1, 1, 1)
    mat = [0]

    def newmat(*args):
        mat[0] += 1
        ops.uniaxialMaterial(args[0], mat[0], *args[1:])
        return mat[0]

    ele = [0]

    def newele(*args):
        ele[0] += 1
        ops.element(args[0], ele[0], *args[1:])
        return ele[0]

    # bearings
    bearing_eles = []
    for i, bspec in enumerate(model.bearings):
        if bspec.fps is not None:
            raise NotImplementedError("FPS")
        top, bot = 2000 + i, 3000 + i
        pos = np.asarray(bspec.position_m, float)
        ops.node(top, float(pos[0]), float(pos[1]))
        ops.node(bot, float(pos[0]), float(pos[1]))
        ops.fix(bot, 1, 1, 1)
        ops.rigidLink("beam", 1, top)
        parts = []
        h = bspec.hysteresis
        if h is not None:
            if h.model == "linear":
                parts.append(("Elastic", h.k0))
            elif h.model == "BHM":
                parts += [("Elastic", h.k1), ("ElasticPP", h.k0 - h.k1, h.u_y)]
            elif h.model == "THM":
                parts += [("Elastic", h.k2), ("ElasticPP", h.k1 - h.k2, h.u_B), ("ElasticPP", h.k0 - h.k1, h.u_y)]
            else:
                raise NotImplementedError(h.model)
        if bspec.friction is not None:
            f = bspec.friction
            if f.k_r_N_per_m or f.slow_to_fast != 1.0:
                raise NotImplementedError("opensees_release models CCFM only")
            parts.append(("ElasticPP", f.k_stick_N_per_m, f.F0_N / f.k_stick_N_per_m))
        if bspec.viscous_N_s_per_m:
            parts.append(("Elastic", 0.0, bspec.viscous_N_s_per_m))
        mats = []
        for _direction in (1, 2):
            tags = [newmat(*p) for p in parts]
            mats.append(newmat("Parallel", *tags) if len(tags) > 1 else tags[0])
        bearing_eles.append(newele("zeroLength", bot, top, "-mat", *mats, "-dir", 1, 2))
    # condensed superstructure: exact spring decomposition of λk·K (+ a·K damping)
    if not model.rigid and np.any(model.K):
        lk, a = model.lambda_k, model.damping_coefficient()
        K = model.K
        dof_node = []
        for b in range(len(bodies)):
            for d in dofs:
                if d == "x":
                    dof_node.append(1 + b)
                elif d == "rz":
                    aux = 4000 + b
                    ops.node(aux, float(bodies[b][2][0]), float(bodies[b][2][1]))
                    ops.fix(aux, 0, 1, 1)
                    ops.equalDOF_Mixed(1 + b, aux, 1, 3, 1)
                    dof_node.append(aux)
                else:
                    raise NotImplementedError("opensees_release: flexible models with a y DOF")
        n = len(dof_node)
        for i in range(n):
            for j in range(i + 1, n):
                if K[i, j] != 0.0:
                    mt = newmat("Elastic", -lk * K[i, j], -a * K[i, j])
                    newele("zeroLength", dof_node[i], dof_node[j], "-mat", mt, "-dir", 1)
            rs = K[i].sum()
            if rs != 0.0:
                mt = newmat("Elastic", lk * rs, a * rs)
                newele("zeroLength", GROUND, dof_node[i], "-mat", mt, "-dir", 1)
    n_model_eles = ele[0]

    # ---- static push of the base node to u0 (displacement control)
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    ops.load(1, 1.0, 0.0, 0.0)
    ops.constraints("Lagrange")
    ops.numberer("RCM")
    ops.system("FullGeneral")
    ops.test("NormDispIncr", tol, 50)
    ops.algorithm("Newton")
    ops.integrator("DisplacementControl", 1, 1, u0_m / push_steps)
    ops.analysis("Static")
    if ops.analyze(push_steps) != 0:
        raise RuntimeError("OpenSees push failed")
    P = ops.getLoadFactor(1)  # push force at u0, N
    # exact rigid translation of every floor (drakeiso's initial condition), no rotation
    for b in range(len(bodies)):
        ops.setNodeDisp(1 + b, 1, u0_m, "-commit")
        if "rz" in dofs:
            ops.setNodeDisp(1 + b, 3, 0.0, "-commit")
    ops.remove("loadPattern", 1)
    ops.wipeAnalysis()
    ops.loadConst("-time", 0.0)
    # consistent initial acceleration of the base node (the superstructure is undeformed)
    ops.setNodeAccel(1, 1, -P / bodies[0][0], "-commit")
    ops.constraints("Lagrange")
    ops.numberer("RCM")
    ops.system("FullGeneral")
    ops.test("NormDispIncr", tol, 50)
    ops.algorithm("Newton")
    ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis("Transient")

    sensors = _sensor_table(model, bodies, floor_body)
    n_out = int(np.floor(duration_s / dt_out_s + 1e-9)) + 1
    every = int(round(dt_out_s / dt_s))
    if abs(every * dt_s - dt_out_s) > 1e-12:
        raise ValueError("dt_out_s must be a multiple of dt_s")
    acc = np.zeros((n_out, len(sensors)))
    bx = np.zeros((n_out, 2))
    th = np.zeros(n_out)

    def sample(k):
        nodes_a = [ops.nodeAccel(1 + b) for b in range(len(bodies))]
        for s, (b, r, dvec) in enumerate(sensors):
            ax, ay, al = nodes_a[b]
            acc[k, s] = (ax - al * r[1]) * dvec[0] + (ay + al * r[0]) * dvec[1]
        u = ops.nodeDisp(1)
        bx[k] = u[0], u[1]
        th[k] = u[2]

    sample(0)
    for k in range(1, n_out):
        if ops.analyze(every, dt_s) != 0:
            raise RuntimeError(f"OpenSees transient failed at t = {ops.getTime():.4f} s")
        sample(k)
    wall = time.perf_counter() - t0
    ops.wipe()
    return PeerResult(np.arange(n_out) * dt_out_s, model.sensor_names(), acc, bx, th, wall,
                      {"integrator": "Newmark average acceleration (gamma=1/2, beta=1/4)", "dt_s": dt_s,
                       "push_steps": push_steps, "test": f"NormDispIncr {tol:g} m, Newton",
                       "elements": n_model_eles, "push_force_N": P})


# ----------------------------------------------------------------------------------------
# Comparison metric
# ----------------------------------------------------------------------------------------
def nrmse(a, ref) -> float:
    """‖a − ref‖ / ‖ref‖ over all samples and channels (RMS error over RMS of the reference)."""
    a, ref = np.asarray(a, float), np.asarray(ref, float)
    return float(np.sqrt(np.mean((a - ref) ** 2)) / max(np.sqrt(np.mean(ref ** 2)), 1e-300))

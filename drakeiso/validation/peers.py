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

FPS under ground motion (SDM only; bench case c, Example 2): :func:`scipy_fps_ground_motion`
(solve_ivp of drakeiso's SDM equations: compliant normal law, elastic–perfectly-plastic
friction with the stick spring, the upper floors' vertical tie; small base rotations) and
:func:`opensees_fps_ground_motion` (four ``singleFPBearing`` elements, a small-deformation
element, on rigid links from the base node; the storey springs on a node rigidly linked to the
base at the roof's height).  :func:`drakeiso_fps_responses` reads the same responses from a
drakeiso run.  See their docstrings for the stated differences.

The release peers handle only release tests (no ground motion); both return the sensor
accelerations (absolute plan acceleration of the sensor point along its direction, which
turns with the floor in scipy_release) and the base displacement at the output times.
"""
from __future__ import annotations

import dataclasses as dc
import os
import time

import numpy as np

from drakeiso.export_opensees import condensed_springs, spring_decomposition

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
    (its eccentricity and quarter offsets), whatever that body is (drakeiso.diagram.bearing_arm_m)."""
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
        from drakeiso.bearings.registry import kinds_of
        other = [k.name for k, _ in kinds_of(b) if k.name not in ("hysteretic", "friction", "viscous")]
        if other:
            raise NotImplementedError(f"peers do not model {other[0]} bearings")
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
class _SequentialTags:
    """Create OpenSees uniaxial materials / elements with the next free tag (1, 2, ...);
    ``mat``/``ele`` return the tag, ``n_ele`` counts the elements.  One per model build."""

    def __init__(self, ops):
        self.ops, self.n_mat, self.n_ele, self.n_node = ops, 0, 0, 200000

    def mat(self, *args):
        self.n_mat += 1
        self.ops.uniaxialMaterial(args[0], self.n_mat, *args[1:])
        return self.n_mat

    def ele(self, *args):
        self.n_ele += 1
        self.ops.element(args[0], self.n_ele, *args[1:])
        return self.n_ele

    def node(self, x, y):
        """A node at plan position (x, y) m, z = 0, with the next auxiliary tag (200001, …)."""
        self.n_node += 1
        self.ops.node(self.n_node, float(x), float(y), 0.0)
        return self.n_node


def _analyze_sampled(ops, sample, n_out, every, dt_s):
    """Record ``sample(i)`` at output i = 0 … n_out−1, ``every`` transient steps of dt_s (s)
    apart; a failed step raises RuntimeError with the time; the model is wiped at the end."""
    sample(0)
    for i in range(1, n_out):
        if ops.analyze(every, dt_s) != 0:
            raise RuntimeError(f"OpenSees transient failed at t = {ops.getTime():.4f} s")
        sample(i)
    ops.wipe()


def opensees_available() -> bool:
    try:
        import openseespy.opensees  # noqa: F401
        return True
    except Exception:  # noqa: BLE001  (import of the binary module can fail in many ways)
        return False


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
    * condensed superstructure λk·K (+ C = a·K): an EXACT spring decomposition on auxiliary
      rotation nodes (:func:`_ops_condensed_stiffness`).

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
    free = [_OPS_PLAN[d] for d in ("x", "y", "rz") if d in dofs]
    t0 = time.perf_counter()
    _ops_release_nodes(ops, bodies, free, verbose)
    tags = _SequentialTags(ops)
    followers = []  # (node, body, arm from body CM): nodes moving rigidly with a body
    k_sum = _ops_release_bearings(ops, tags, model, bodies, followers, normal_force_N)
    n_bearing_eles = tags.n_ele
    k_ss = _ops_condensed_stiffness(ops, tags, model, bodies, followers)
    n_eles = tags.n_ele
    tol_eff = max(tol, 1e-15 * abs(u0_m) * (k_sum + k_ss))

    target = {1: u0_m * dirv[0], 2: u0_m * dirv[1], 6: 0.0}
    push_force = _ops_push(ops, model, bodies, followers, free, target, n_bearing_eles, tol_eff, push_steps)
    _ops_initial_accelerations(ops, model, bodies, followers, target, push_force)
    _ops_analysis(ops, "Transient", tol_eff, 1.0 / push_steps)

    n_out, acc, bx, th = _ops_release_transient(ops, model, bodies, floor_body, duration_s, dt_out_s, dt_s)
    wall = time.perf_counter() - t0
    return PeerResult(np.arange(n_out) * dt_out_s, model.sensor_names(), acc, bx, th, wall,
                      {"integrator": "Newmark average acceleration (gamma=1/2, beta=1/4)", "dt_s": dt_s,
                       "push_steps": push_steps, "test": f"NormDispIncr {tol_eff:g}, Newton",
                       "elements": n_eles, "bearing_elements": n_bearing_eles,
                       "push_force_N": float(np.hypot(push_force[0], push_force[1])),
                       "push_moment_N_m": float(push_force[2])})


_OPS_PLAN = {"x": 1, "y": 2, "rz": 6}
"""Model DOF -> OpenSees DOF of :func:`opensees_release`."""
_OPS_GROUND = 100000
"""Tag of the fixed ground node of :func:`opensees_release` (auxiliary nodes from 200001)."""


def _ops_release_nodes(ops, bodies, free, verbose):
    """A fresh 3-D model (ndm 3, ndf 6): one node per body at its centre of mass with its
    mass (m, m, ·, ·, ·, I_z), the DOFs not in ``free`` fixed, and the ground node."""
    ops.wipe()
    if not verbose:
        ops.logFile(os.devnull, "-noEcho")
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    body_fix = [0 if k in free else 1 for k in range(1, 7)]
    for b, (m, I, c) in enumerate(bodies):
        ops.node(1 + b, float(c[0]), float(c[1]), 0.0)
        ops.mass(1 + b, m, m, 0.0, 0.0, 0.0, I)
        ops.fix(1 + b, *body_fix)
    ops.node(_OPS_GROUND, 0.0, 0.0, 0.0)
    ops.fix(_OPS_GROUND, *[1] * 6)


def _ops_release_transient(ops, model, bodies, floor_body, duration_s, dt_out_s, dt_s):
    """Run the transient and record, every ``dt_out_s``, the sensor accelerations (m/s²,
    small-rotation a_O + θ̈·ẑ×r along each sensor's direction), the base node's plan
    displacement (m) and rotation (rad): (n_out, acc, base_xy, base_rz)."""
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
            a = nodes_a[b]
            acc[k, s] = (a[0] - a[5] * r[1]) * dvec[0] + (a[1] + a[5] * r[0]) * dvec[1]
        u = ops.nodeDisp(1)
        bx[k] = u[0], u[1]
        th[k] = u[5]

    _analyze_sampled(ops, sample, n_out, every, dt_s)
    return n_out, acc, bx, th


def _ops_release_bearings(ops, tags, model, bodies, followers, normal_force_N) -> float:
    """The bearings of :func:`opensees_release` (its docstring), each between a fixed node
    and a node rigidly linked to the base; appends those nodes to ``followers``; returns
    the sum of the bearings' initial stiffnesses, N/m."""
    newmat, newele = tags.mat, tags.ele
    rigid_axial = newmat("Elastic", 1e3 * normal_force_N)
    zero = newmat("Elastic", 0.0)
    normal = newmat("InitStrainMaterial", rigid_axial, -1e-3)  # N = normal_force_N at 0 deformation
    bearing_args = ("-P", rigid_axial, "-T", zero, "-My", zero, "-Mz", zero, "-orient", 0, 0, 1, 1, 0, 0)
    c0 = bodies[0][2]
    k_sum, n_friction = 0.0, 0
    for bspec in model.bearings:
        if bspec.fps is not None:
            raise NotImplementedError("opensees_release does not model FPS bearings")
        arm = _arm(model, bspec, c0)
        top, bot = tags.node(*(c0 + arm)), tags.node(*(c0 + arm))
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
            n_friction += 1
            mu = f.F0_N / normal_force_N
            if f.slow_to_fast == 1.0:
                ops.frictionModel("Coulomb", n_friction, mu)
            else:
                ops.frictionModel("VelDependent", n_friction, f.slow_to_fast * mu, mu, 1.0 / f.v_ref_m_s)
            newele("flatSliderBearing", bot, top, n_friction, f.k_stick_N_per_m, "-P", normal, "-T", zero,
                   "-My", zero, "-Mz", zero, "-orient", 0, 0, 1, 1, 0, 0)
        if bspec.viscous_N_s_per_m:
            mt = newmat("Elastic", 0.0, bspec.viscous_N_s_per_m)
            newele("zeroLength", bot, top, "-mat", mt, mt, "-dir", 1, 2)
    return k_sum


def _ops_condensed_stiffness(ops, tags, model, bodies, followers) -> float:
    """The condensed superstructure of :func:`opensees_release`: λk·K (+ C = a·K, a =
    ``model.damping_coefficient()``) as an EXACT spring decomposition.

    Each floor rotation θ_b is made a translation of auxiliary nodes rigidLink-ed to the
    floor node, at (0, L) (x DOF = x_b − L·θ_b) and, with a y DOF, at (L, 0) (y DOF = y_b +
    L·θ_b), L = √(I_z/m) of the base body.  In these coordinates the energy ½qᵀKq splits
    into an x block and a y block when K has no x–y entries (shear-type buildings,
    Solarino's [x, rz]); each block is decomposed into zeroLength Elastic springs (E = λk·k,
    eta = a·k, negative k allowed) between those DOFs and to the ground, the same springs
    as the exported script's (:func:`drakeiso.export_opensees.condensed_springs`).  K with
    direct x–y coupling raises NotImplementedError.
    (openseespy 3.7's Lagrange handler rejects equalDOF and equalDOF_Mixed on part of a
    node's DOFs — "LagrangeMP_FE - ConstrainedDOFs size != Lagrange size" — hence rigid
    links only.)  Appends the auxiliary nodes to ``followers``; returns λk·max|K|, N/m (0
    for a rigid model)."""
    if model.rigid or not np.any(model.K):
        return 0.0
    try:
        aux, springs = condensed_springs(model, float(np.sqrt(bodies[0][1] / bodies[0][0])))
    except ValueError:
        raise NotImplementedError("opensees_release: condensed K with direct x–y coupling") from None
    nodes = []
    for a in aux:
        b, (ox, oy) = a["body"], a["offset"]
        c = bodies[b][2]
        nodes.append(tags.node(c[0] + ox, c[1] + oy))
        ops.rigidLink("beam", 1 + b, nodes[-1])
        followers.append((nodes[-1], b, np.array([ox, oy])))

    def node(key):
        return _OPS_GROUND if key is None else 1 + key[1] if key[0] == "b" else nodes[key[1]]

    for s in springs:
        mt = tags.mat("Elastic", s["E"], s["eta"])
        tags.ele("zeroLength", node(s["j"]), node(s["i"]), "-mat", mt, "-dir", s["dir"])
    return model.lambda_k * float(np.max(np.abs(model.K)))


def _ops_analysis(ops, kind, tol, load_increment, constraints="Lagrange"):
    """An OpenSees analysis: ``constraints`` handler, RCM, UmfPack, NormDispIncr(tol, 50),
    Newton; ``Static``: load control by ``load_increment``, ``Transient``: Newmark average
    acceleration (γ = 1/2, β = 1/4)."""
    ops.constraints(constraints)
    ops.numberer("RCM")
    ops.system("UmfPack")
    ops.test("NormDispIncr", tol, 50)
    ops.algorithm("Newton")
    if kind == "Static":
        ops.integrator("LoadControl", load_increment)
    else:
        ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis(kind)


def _ops_push(ops, model, bodies, followers, free, target, n_bearing_eles, tol_eff, push_steps) -> np.ndarray:
    """Impose the base node's displacement ``target`` (OpenSees DOF -> m, rad) in
    ``push_steps`` static increments, remove the pattern, set every floor and follower to
    the exact rigid translation; returns the bearings' generalized force (x N, y N, rz N·m)
    on the base at the pushed state, from their resisting forces at the top nodes."""
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    for k in free:
        ops.sp(1, k, float(target[k]))
    _ops_analysis(ops, "Static", tol_eff, 1.0 / push_steps)
    if ops.analyze(push_steps) != 0:
        raise RuntimeError("OpenSees push failed")
    ops.remove("loadPattern", 1)
    ops.wipeAnalysis()
    ops.loadConst("-time", 0.0)
    ops.setTime(0.0)
    for n in [1 + b for b in range(len(bodies))] + [n for n, _, _ in followers]:
        for k in (1, 2):
            ops.setNodeDisp(n, k, float(target[k]), "-commit")
        for k in (3, 4, 5, 6):
            ops.setNodeDisp(n, k, 0.0, "-commit")
    push_force = np.zeros(3)
    arms = {n: arm for n, b, arm in followers if b == 0}
    for e in range(1, n_bearing_eles + 1):
        j = ops.eleNodes(e)[1]
        fr = np.asarray(ops.eleForce(e))[6:12]
        arm = arms[j]
        fx, fy = -fr[0], -fr[1]
        push_force += [fx, fy, arm[0] * fy - arm[1] * fx - fr[5]]
    return push_force


def _ops_initial_accelerations(ops, model, bodies, followers, target, push_force):
    """Consistent initial accelerations of every body and follower node: the bearings'
    force on the base and −λk·K·q0 of the pushed rigid translation q0, over the masses
    (small-rotation kinematics a = a_O + θ̈·ẑ×r for the followers)."""
    dofs = list(model.dofs)
    acc0 = np.zeros((len(bodies), 3))  # (x, y, rz) per body
    acc0[0] += push_force / np.array([bodies[0][0], bodies[0][0], bodies[0][1]])
    if not model.rigid and np.any(model.K):
        q0 = np.concatenate([[{"x": target[1], "y": target[2], "rz": 0.0}[d] for d in dofs] for _ in bodies])
        fK = -model.lambda_k * model.K @ q0
        for k, val in enumerate(fK):
            b, d = divmod(k, len(dofs))
            acc0[b, ("x", "y", "rz").index(dofs[d])] += val / (bodies[b][1] if dofs[d] == "rz" else bodies[b][0])
    acc0[:, [("x", "y", "rz").index(d) for d in ("x", "y", "rz") if d not in dofs]] = 0.0
    for b in range(len(bodies)):
        for k, val in zip((1, 2, 6), acc0[b]):
            ops.setNodeAccel(1 + b, k, float(val), "-commit")
    for n, b, arm in followers:
        a = acc0[b]
        for k, val in zip((1, 2, 6), (a[0] - a[2] * arm[1], a[1] + a[2] * arm[0], a[2])):
            ops.setNodeAccel(n, k, float(val), "-commit")


# ----------------------------------------------------------------------------------------
# FPS under ground motion (SDM): scipy solve_ivp peer and OpenSeesPy peer
# ----------------------------------------------------------------------------------------
@dc.dataclass
class FPSPeerResult:
    """Output of an FPS ground-motion peer run (SI), at the output times.

    floor_displacement_m (n, n_floors, 2): plan displacement of each floor's centre of mass
    relative to the ground; bearing_displacement_m (n, n_bearings, 2): plan displacement of
    each bearing point P (the isolator displacement, world axes); normal_force_N
    (n, n_bearings), compression > 0; base_shear_N (n, 2): sum of the isolators' horizontal
    forces ON the structure."""

    time_s: np.ndarray
    floor_displacement_m: np.ndarray
    bearing_displacement_m: np.ndarray
    normal_force_N: np.ndarray
    base_shear_N: np.ndarray
    wall_time_s: float
    info: dict


def fps_peer_parameters(model):
    """Per-bearing FPS parameters (the documented defaults of drakeiso.bearings.fps, computed
    here from the model file): rows (R m, μ, k_n N/m, c_n N·s/m, k_s N/m), weight per bearing
    W_i = W/n_FPS (N).  Only SDM bearings with constant μ, and no other bearing law."""
    from drakeiso.bearings.fps import K_N_FACTOR
    if not model.bearings or any(b.fps is None for b in model.bearings):
        raise NotImplementedError("FPS peers: every bearing must be an FPS")
    for b in model.bearings:
        if b.hysteresis is not None or b.friction is not None or b.viscous_N_s_per_m:
            raise NotImplementedError("FPS peers: FPS bearings without other laws only")
        if b.fps.model != "SDM":
            raise NotImplementedError("FPS peers model the SDM only (plane + spring N/R)")
        if b.fps.mu_slow >= 0 and b.fps.mu_slow != b.fps.mu:
            raise NotImplementedError("FPS peers: constant friction coefficient only")
    if model.rigid and len(model.floors) > 1:
        raise NotImplementedError("FPS peers: flexible superstructure (or a single floor) only")
    g = model.gravity_m_s2
    Wi = model.total_mass_kg * g / len(model.bearings)
    rows = []
    for b in model.bearings:
        s = b.fps
        kn = s.normal_stiffness_N_per_m or K_N_FACTOR * Wi / s.radius_m
        cn = 2.0 * s.normal_damping_ratio * np.sqrt(kn * Wi / g)
        rows.append((s.radius_m, s.mu, kn, cn, s.stick_stiffness_N_per_m or kn))
    return np.array(rows), Wi


def _ground_interp(time_s, acc):
    """First-order hold of a ground acceleration (n, 1..3) m/s², zero outside the record."""
    t = np.asarray(time_s, float)
    a = np.asarray(acc, float)
    if a.ndim == 1:
        a = a[:, None]
    a = np.column_stack([a, np.zeros((len(a), 3 - a.shape[1]))])
    return t, a


class _FPSGroundODE:
    """The SDM Example-2 equations (drakeiso.bearings.fps, module docstring) written again,
    to first order in the base's rotations (rx, ry, rz ~ 1e-5 rad here; drakeiso is exact).

    Bodies: the base floor with DOFs [plan DOFs of the model, z, rx (if y), ry (if x)]; each
    upper floor with [plan DOFs, z].  Diagonal mass (m; I_x, I_y from rocking_inertia_kg_m2;
    I_z).  State y = [q, v, p (2 per bearing)], relative coordinates (q = 0 at rest without
    gravity), forces:

    * gravity −m·g on every z, ground motion −m·a_g on every translation (first-order hold);
    * condensed superstructure on the plan DOFs (floor-major as model.K):
      f = −λk·K·u − a·K·u̇, a = model.damping_coefficient();
    * bearing k at p_k = (plan position − base CM, −h_c) from the base CM (h_c = height of the
      base CM above the sliding plane): d_k = t + θ×p_k, ḋ_k = ṫ + θ̇×p_k;
      penetration δ = −d_z, N = max(0, k_n·δ + c_n·δ̇) (no tension);
      force ON the structure at P_k: F = (−(N/R)·d_xy − f_k, N) (SDM: plane + spring N/R, no
      P-Δ moment), moment p_k × F on (rx, ry, rz);
    * friction f_k: a slider in series with drakeiso's stick element, the spring k_s and
      the dashpot c_s = 2·ζ_s·sqrt(k_s·W_i/g) in parallel (ζ_s = STICK_DAMPING_RATIO of
      drakeiso.bearings.fps; no velocity regularisation, v_eps not used): e = d_xy − p,
      trial force f* = k_s·e + c_s·ḋ_xy; stick (|f*| ≤ μN): f = f*, ṗ = 0; slip: f = μN·n,
      n = f*/|f*|, and the slider flows at ṗ = n·(|f*| − μN)/c_s (from k_s·e + c_s·(ḋ − ṗ) =
      μN·n with ṗ ∥ n).  Smooth in time: no events, unlike drakeiso's witness-detected
      stick–slip switches.  With ``stick_damping=False`` (c_s = 0) the element is the
      elastic–perfectly-plastic one: f = k_s·min(1, u_y/|e|)·e, u_y = μN/k_s, flow
      ṗ = n·max(0, n·ḋ_xy − u̇_y) on |e| ≥ u_y, n = e/|e|, u̇_y = μ·Ṅ/k_s with
      Ṅ = k_n·δ̇ + c_n·δ̈ (exact consistency).  The stick stiffness is in parallel with N/R
      (k_s + N/R in stick) in both, as in drakeiso;
    * upper floor j (drakeiso.bearings.fps.SuperstructureTie, same reading): vertical tie
      Δ_j = z_j − (z_b − ry·d_x + rx·d_y), d = X_j + u_j − u_b (plan, m), force
      −(k_j·Δ_j + c_j·Δ̇_j)·∂Δ_j/∂q with k_j = m_j·ω², c_j = 2ζ·m_j·ω (ω = TIE_OMEGA_RAD_S,
      ζ = TIE_DAMPING_RATIO), and the overturning couple of the storey force f_j (condensed
      stiffness + damping force on floor j): M_y = −h_j·f_jx on ry, M_x = +h_j·f_jy on rx.
    """

    YIELD_TOL = 1e-9

    def __init__(self, model, ground_time_s, ground_acc_m_s2, stick_damping=True):
        from drakeiso.bearings.fps import STICK_DAMPING_RATIO, TIE_DAMPING_RATIO, TIE_OMEGA_RAD_S
        self.model = model
        self.P, self.Wi = fps_peer_parameters(model)
        self.stick_damping = stick_damping
        self.cs = (2.0 * STICK_DAMPING_RATIO * np.sqrt(self.P[:, 4] * self.Wi / model.gravity_m_s2)
                   if stick_damping else np.zeros(len(self.P)))  # stick dashpot, N·s/m
        self.g = model.gravity_m_s2
        self.tg, self.ag = _ground_interp(ground_time_s, ground_acc_m_s2)
        plan = list(model.dofs)
        floors = model.floors if not model.rigid else model.floors[:1]
        base_dofs = plan + ["z"] + (["rx"] if "y" in plan else []) + (["ry"] if "x" in plan else [])
        self.idx, self.mass, n = [], [], 0
        for j, f in enumerate(floors):
            names = base_dofs if j == 0 else plan + ["z"]
            d = {}
            for name in names:
                d[name] = n
                n += 1
                self.mass.append({"rx": f.inertia_xy_kg_m2[0], "ry": f.inertia_xy_kg_m2[1],
                                  "rz": f.inertia_z_kg_m2}.get(name, f.mass_kg))
            self.idx.append(d)
        if model.rigid:  # one body: the lumped building (mass, inertia about the common CM)
            self.mass = []
            m = np.array([f.mass_kg for f in model.floors])
            M = m.sum()
            zc = float(np.sum(m * [f.elevation_m for f in model.floors]) / M)
            for name in base_dofs:
                self.mass.append(M if name in "xyz" else float(
                    sum(f.inertia_z_kg_m2 for f in model.floors) if name == "rz" else
                    sum(f.inertia_xy_kg_m2[0 if name == "rx" else 1] + fm * (f.elevation_m - zc) ** 2
                        for f, fm in zip(model.floors, m))))
            self.hc = zc
        else:
            self.hc = float(model.floors[0].elevation_m)
        self.n = n
        self.minv = 1.0 / np.array(self.mass, float)
        self.nb = len(model.bearings)
        c0 = np.asarray(floors[0].com_m, float)
        self.pk = np.array([[*(np.asarray(b.position_m, float) - c0), -self.hc] for b in model.bearings])
        self.flex = (not model.rigid) and bool(np.any(model.K))
        if self.flex:
            self.cond = np.array([self.idx[j][d] for j in range(len(floors)) for d in plan])
            self.Kk = model.lambda_k * np.asarray(model.K, float)
            self.Ca = model.damping_coefficient() * np.asarray(model.K, float)
        self.ties = []
        for j in range(1, len(floors)):
            mj = floors[j].mass_kg
            self.ties.append(dict(j=j, X=np.asarray(floors[j].com_m, float) - c0,
                                  h=floors[j].elevation_m - floors[0].elevation_m,
                                  k=mj * TIE_OMEGA_RAD_S ** 2, c=2.0 * TIE_DAMPING_RATIO * mj * TIE_OMEGA_RAD_S))
        self.grav = np.zeros(n)
        self.gmat = np.zeros((n, 3))
        for j, d in enumerate(self.idx):
            for k, name in enumerate(("x", "y", "z")):
                if name in d:
                    self.gmat[d[name], k] = -self.mass[d[name]]
            self.grav[d["z"]] = -self.mass[d["z"]] * self.g
        self.nfev = 0
        self.Pt = tuple(self.P.T)
        self._prepare()

    def _g(self, vec, j, name):
        i = self.idx[j].get(name)
        return vec[..., i] if i is not None else 0.0

    def _prepare(self):
        """Index arrays into the padded vectors [q, 0] / [τ, sink] (absent DOFs -> n)."""
        n = self.n
        self.it = np.array([self.idx[0].get(k, n) for k in ("x", "y", "z")])
        self.ir = np.array([self.idx[0].get(k, n) for k in ("rx", "ry", "rz")])
        px, py, pz = self.pk.T
        # θ×p = C·θ per bearing: rows of (θ×p)_x, _y, _z in terms of (rx, ry, rz)
        self.cx = np.column_stack([np.zeros(self.nb), pz, -py])
        self.cy = np.column_stack([-pz, np.zeros(self.nb), px])
        self.cz = np.column_stack([py, -px, np.zeros(self.nb)])
        for tie in self.ties:
            j = tie["j"]
            tie["iz"] = (self.idx[j]["z"], self.idx[0]["z"])
            tie["ixy"] = np.array([self.idx[j].get("x", n), self.idx[0].get("x", n),
                                   self.idx[j].get("y", n), self.idx[0].get("y", n)])
        dg = np.diff(self.tg)
        self.slope = np.diff(self.ag, axis=0) / dg[:, None] if len(self.tg) > 1 else np.zeros((0, 3))

    def ground(self, t):
        """a_g(t) (3,) m/s², first-order hold, zero outside the record."""
        tg = self.tg
        if t < tg[0] or t > tg[-1] or len(tg) < 2:
            return np.zeros(3)
        i = min(int(np.searchsorted(tg, t, side="right")) - 1, len(tg) - 2)
        return self.ag[i] + self.slope[i] * (t - tg[i])

    def bearings(self, q, v):
        """d (nb,3) m, ḋ (nb,3) m/s of the bearing points (small rotations)."""
        qe, ve = np.append(q, 0.0), np.append(v, 0.0)
        th, w = qe[self.ir], ve[self.ir]
        d = np.column_stack([self.cx @ th, self.cy @ th, self.cz @ th]) + qe[self.it]
        dd = np.column_stack([self.cx @ w, self.cy @ w, self.cz @ w]) + ve[self.it]
        return d, dd

    def forces(self, t, y):
        """Generalized forces τ (n; N, N·m) and the bearing quantities."""
        n = self.n
        q, v, p = y[:n], y[n:2 * n], y[2 * n:].reshape(self.nb, 2)
        R, mu, kn, cn, ks = self.Pt
        tau = np.zeros(n + 1)
        tau[:n] = self.grav + self.gmat @ self.ground(t)
        d, dd = self.bearings(q, v)
        Ntr = -(kn * d[:, 2] + cn * dd[:, 2])
        N = np.maximum(Ntr, 0.0)
        cap = mu * N  # μN, N
        ft = ks[:, None] * (d[:, :2] - p) + self.cs[:, None] * dd[:, :2]  # trial force f*, N
        fn = np.sqrt(ft[:, 0] ** 2 + ft[:, 1] ** 2)
        nrm = ft / np.maximum(fn, 1e-300)[:, None]  # n
        f = np.minimum(fn, cap)[:, None] * nrm
        F = np.empty((self.nb, 3))
        F[:, :2] = -(N / R)[:, None] * d[:, :2] - f
        F[:, 2] = N
        pk = self.pk
        # Σ p×F = Σ (p_y F_z − p_z F_y, p_z F_x − p_x F_z, p_x F_y − p_y F_x)
        M = np.array([np.dot(pk[:, 1], F[:, 2]) - np.dot(pk[:, 2], F[:, 1]),
                      np.dot(pk[:, 2], F[:, 0]) - np.dot(pk[:, 0], F[:, 2]),
                      np.dot(pk[:, 0], F[:, 1]) - np.dot(pk[:, 1], F[:, 0])])
        tau[self.it] += F.sum(0)
        tau[self.ir] += M
        fs = np.zeros(n + 1)
        if self.flex:
            c = self.cond
            fs[c] = -(self.Kk @ q[c] + self.Ca @ v[c])
            tau += fs
        if self.ties:
            qe, ve = np.append(q, 0.0), np.append(v, 0.0)
            rx, ry = qe[self.ir[0]], qe[self.ir[1]]
            for tie in self.ties:
                izj, izb = tie["iz"]
                ixj, ixb, iyj, iyb = tie["ixy"]
                dx = tie["X"][0] + qe[ixj] - qe[ixb]
                dy = tie["X"][1] + qe[iyj] - qe[iyb]
                idx = np.array([izj, izb, self.ir[1], self.ir[0], ixj, ixb, iyj, iyb])
                J = np.array([1.0, -1.0, dx, -dy, ry, -ry, -rx, rx])
                Dl = qe[izj] - (qe[izb] - ry * dx + rx * dy)
                Ft = tie["k"] * Dl + tie["c"] * np.dot(J, ve[idx])
                np.subtract.at(tau, idx, Ft * J)
                tau[self.ir[1]] -= tie["h"] * fs[ixj]  # M_y = −h·f_x (sink when absent)
                tau[self.ir[0]] += tie["h"] * fs[iyj]  # M_x = +h·f_y
        aux = dict(d=d, dd=dd, N=N, Ntr=Ntr, cap=cap, fn=fn, n=nrm, F=F)
        return tau[:n], aux

    def rhs(self, t, y):
        self.nfev += 1
        n = self.n
        tau, x = self.forces(t, y)
        a = tau * self.minv
        R, mu, kn, cn, ks = self.Pt
        ae = np.append(a, 0.0)
        dddz = ae[self.it[2]] + self.cz @ ae[self.ir]  # d̈_z (first order: no centripetal terms)
        Ndot = np.where(x["Ntr"] > 0.0, kn * (-x["dd"][:, 2]) + cn * (-dddz), 0.0)
        fn, nrm, dd, cap = x["fn"], x["n"], x["dd"], x["cap"]
        if self.stick_damping:  # slider flow ṗ = n·(|f*| − μN)/c_s
            lam = np.maximum(fn - cap, 0.0) / self.cs
        else:  # elastic–plastic consistency: ṗ = n·max(0, n·ḋ − u̇_y) on the yield surface
            rate = nrm[:, 0] * dd[:, 0] + nrm[:, 1] * dd[:, 1] - mu * Ndot / ks
            lam = np.where((fn >= cap * (1 - self.YIELD_TOL)) & (rate > 0) & (fn > 0), rate, 0.0)
        return np.concatenate([y[n:2 * n], a, (lam[:, None] * nrm).ravel()])

    def equilibrium(self):
        """Initial state at rest: vertical equilibrium of z, rx, ry (base) and z_j (Newton on
        the vertical accelerations = 0, finite-difference Jacobian; N is linear in contact)."""
        n = self.n
        y = np.zeros(2 * n + 2 * self.nb)
        vert = [self.idx[0][k] for k in ("z", "rx", "ry") if k in self.idx[0]] + \
               [self.idx[t["j"]]["z"] for t in self.ties]
        kn_sum = float(self.P[:, 2].sum())
        y[self.idx[0]["z"]] = -self.model.total_mass_kg * self.g / kn_sum
        for t in self.ties:
            y[self.idx[t["j"]]["z"]] = y[self.idx[0]["z"]] - self.g / (t["k"] / self.mass[self.idx[t["j"]]["z"]])
        saved = self.ag
        self.ag = np.zeros_like(self.ag)

        def res(yy):
            return (self.forces(0.0, yy)[0] * self.minv)[vert]
        h = 1e-10
        for _ in range(20):
            r0 = res(y)
            J = np.zeros((len(vert), len(vert)))
            for c, i in enumerate(vert):
                yp = y.copy()
                yp[i] += h
                J[:, c] = (res(yp) - r0) / h
            step = np.linalg.solve(J, r0)
            y[vert] -= step
            if np.max(np.abs(step)) < 1e-15:
                break
        self.ag = saved
        return y

    def outputs(self, t, Y):
        """Floor plan displacements, bearing displacements, N, base shear at times t."""
        nt = len(t)
        nfl = len(self.idx)
        fl = np.zeros((nt, nfl, 2))
        bd = np.zeros((nt, self.nb, 2))
        Nh = np.zeros((nt, self.nb))
        V = np.zeros((nt, 2))
        for i in range(nt):
            _, x = self.forces(t[i], Y[i])
            for j in range(nfl):
                fl[i, j] = self._g(Y[i], j, "x"), self._g(Y[i], j, "y")
            bd[i] = x["d"][:, :2]
            Nh[i] = x["N"]
            V[i] = x["F"][:, :2].sum(0)
        return fl, bd, Nh, V


def scipy_fps_ground_motion(model, ground_time_s, ground_acc_m_s2, duration_s, dt_out_s=0.005,
                            rtol=1e-8, atol=1e-10, method="RK45", stick_damping=True) -> FPSPeerResult:
    """FPS building (SDM bearings) under a ground acceleration history, by solve_ivp.

    The equations are those of :class:`_FPSGroundODE` (drakeiso's SDM with its compliant
    normal law, stick–slip friction as an elastic–perfectly-plastic element with the stick
    spring k_s, and the vertical tie of the upper floors), written from the model file and
    the documented defaults (k_n = K_N_FACTOR·W_i/R, c_n = 2ζ_n·sqrt(k_n·W_i/g), k_s = k_n)
    without drakeiso's Drake systems; small rotations of the base.  Why not the paper's
    augmented formulation (drakeiso.validation.reference.fps_augmented, Eq. 24)?  Example 2 carries
    one rigid slab on FOUR isolators: with rigid constraints the four normal forces are
    statically indeterminate and Eq. 24's matrix is singular (the reference solver itself
    refuses more than three isolators per rigid body); the compliant normal law of drakeiso
    resolves them, so the peer keeps it.

    ``ground_acc_m_s2`` (n, 1..3): a_x[, a_y[, a_z]] (m/s²) at ``ground_time_s`` (s),
    first-order hold as drakeiso's TrajectorySource.  Starts at rest in static equilibrium
    (penetration δ = W_i/k_n under each bearing).  atol is absolute on every state (m, rad,
    m/s, rad/s, m); 1e-10 resolves the stick range μN/k_s = 3.7 µm of Example 2 to ~3e-5.
    ``stick_damping``: drakeiso's stick dashpot in the friction element (default, the same
    equations); False gives the dashpot-free elastic–perfectly-plastic element."""
    from scipy.integrate import solve_ivp
    ode = _FPSGroundODE(model, ground_time_s, ground_acc_m_s2, stick_damping)
    n_out = int(np.floor(duration_s / dt_out_s + 1e-9)) + 1
    t_eval = np.arange(n_out) * dt_out_s
    t0 = time.perf_counter()
    y0 = ode.equilibrium()
    sol = solve_ivp(ode.rhs, (0.0, t_eval[-1]), y0, method=method, t_eval=t_eval, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    Y = sol.y.T
    fl, bd, Nh, V = ode.outputs(t_eval, Y)
    wall = time.perf_counter() - t0
    return FPSPeerResult(t_eval, fl, bd, Nh, V, wall,
                         {"method": method, "rtol": rtol, "atol": atol, "nfev": int(sol.nfev),
                          "n_states": len(y0),
                          "friction": ("slider + stick spring k_s and dashpot c_s" if stick_damping
                                       else "elastic-perfectly-plastic, k_s = stick stiffness"),
                          "rotations": "small (first order)"})


def opensees_fps_ground_motion(model, ground_time_s, ground_acc_m_s2, duration_s, dt_out_s=0.005,
                               dt_s=0.001, tol=1e-9, verbose=False) -> FPSPeerResult:
    """The SDM FPS building under a ground acceleration history in OpenSeesPy.

    OpenSees's ``singleFPBearing`` (SingleFPSimple3d) is a small-deformation element: shear
    force (N/R_eff)·u + friction from an elastic–plastic element (initial stiffness kInit,
    yield μN, Coulomb), the sliding surface's vertical rise neglected (no -inclVertDisp), so
    it is compared with drakeiso's SDM, never with the LDM.  Model (3-D, 6 DOFs per node):

    * base floor: one node at its centre of mass (mass m, m, m, I_x, I_y, I_z), DOFs x, y, z,
      rx, ry, rz free as in drakeiso (plan DOFs of the model, z, rx if y, ry if x);
    * one upper floor (two-floor buildings only): a node at its centre of mass (m, m, m and
      I_z), plan DOFs and z free, rocking fixed; an auxiliary node at the same point
      ``rigidLink beam``-ed to the base node carries the storey: the condensed λk·K
      (+ a·K damping, a = model.damping_coefficient()) as zeroLength springs between it and
      the floor node, per DOF type x / y / rz (K with coupling between DOF types raises
      NotImplementedError), plus the vertical tie k_j = m_j·ω², c_j = 2ζ·m_j·ω of
      drakeiso.bearings.fps.SuperstructureTie; because the auxiliary node is at the floor's
      height h_j above the base centre of mass, the storey force reaches the base with the
      overturning couple h_j·f_j of drakeiso's tie (its x is x_b + h_j·ry, ~3e-5 m off);
    * each bearing: a ``singleFPBearing`` from a fixed ground node (iNode, which takes the
      element's P-Δ moment: drakeiso's SDM applies no P-Δ to the structure) to a node at the
      bearing point rigidLink-ed to the base node; R_eff = R, kInit = k_s, Coulomb μ, axial
      material Elastic(k_n, c_n) (compliant normal law, the same k_n, c_n as drakeiso; the
      element zeroes the shear when the axial force turns to tension: uplift);
    * gravity by a static step (loads −m·g, held constant), then ``UniformExcitation`` of the
      record (Path time series, linear interpolation) in x, y, z for the non-zero components;
      Newmark average acceleration, fixed ``dt_s``, Newton, NormDispIncr ``tol`` (m); the
      element's own shear iteration at tolerance 1e-12·μ·W_i N (its default, 1e-12 N absolute,
      is below the round-off of 5e4 N shear forces and fails).
    Stated differences to drakeiso's SDM: the element's normal force includes the shear's
    component along the dish normal (N = P + V·u/R), i.e. +(u/R)² + μ·u/R ≈ +2.5 % at
    u = 0.2 m, R = 1.5 m; its stick stiffness is kInit in total (drakeiso: k_s + N/R); no
    stick dashpot; small rotations.  Outputs as :class:`FPSPeerResult` (N = −axial basic force)."""
    import openseespy.opensees as ops

    Prow, Wi = fps_peer_parameters(model)
    if model.rigid or len(model.floors) not in (1, 2):
        raise NotImplementedError("opensees_fps_ground_motion: one or two floors, flexible superstructure")
    tg, ag = _ground_interp(ground_time_s, ground_acc_m_s2)
    dofs = list(model.dofs)
    t0 = time.perf_counter()
    ops.wipe()
    if not verbose:
        ops.logFile(os.devnull, "-noEcho")
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    f0 = model.floors[0]
    c0 = np.asarray(f0.com_m, float)
    ops.node(_FPS_BASE, float(c0[0]), float(c0[1]), float(f0.elevation_m))
    ops.mass(_FPS_BASE, f0.mass_kg, f0.mass_kg, f0.mass_kg, *map(float, f0.inertia_xy_kg_m2), f0.inertia_z_kg_m2)
    free_base = {1: "x" in dofs, 2: "y" in dofs, 3: True, 4: "y" in dofs, 5: "x" in dofs, 6: "rz" in dofs}
    ops.fix(_FPS_BASE, *[0 if free_base[k] else 1 for k in range(1, 7)])
    ops.node(_OPS_GROUND, 0.0, 0.0, 0.0)
    ops.fix(_OPS_GROUND, *[1] * 6)
    tags = _SequentialTags(ops)
    bearing_eles, tops = _ops_fps_bearings(ops, tags, model, Prow, Wi)
    loads = {_FPS_BASE: f0.mass_kg * model.gravity_m_s2}
    if len(model.floors) == 2:
        loads[_FPS_ROOF] = _ops_fps_storey(ops, tags, model)
    _ops_fps_gravity_and_record(ops, loads, tg, ag, tol)
    n_out, fl, bd, Nh, V = _ops_fps_transient(ops, len(model.floors), bearing_eles, tops, duration_s, dt_out_s, dt_s)
    wall = time.perf_counter() - t0
    return FPSPeerResult(np.arange(n_out) * dt_out_s, fl, bd, Nh, V, wall,
                         {"integrator": "Newmark average acceleration (gamma=1/2, beta=1/4)", "dt_s": dt_s,
                          "test": f"NormDispIncr {tol:g}, Newton", "element": "singleFPBearing (SDM-type)",
                          "elements": tags.n_ele})


_FPS_BASE, _FPS_ROOF, _FPS_AUX = 1, 2, 3
"""Node tags of :func:`opensees_fps_ground_motion`: base and upper floor centres of mass,
and the storey's auxiliary node (bearing nodes 1000 + k on the ground, 2000 + k on the base)."""


def _ops_fps_bearings(ops, tags, model, Prow, Wi):
    """One ``singleFPBearing`` per bearing (:func:`opensees_fps_ground_motion`); returns
    (element tags, their top node tags)."""
    zero = tags.mat("Elastic", 0.0)
    bearing_eles, tops = [], []
    for k, b in enumerate(model.bearings):
        R, mu, kn, cn, ks = Prow[k]
        x, y = map(float, b.position_m)
        gk, tk = 1000 + k, 2000 + k
        ops.node(gk, x, y, 0.0)
        ops.fix(gk, *[1] * 6)
        ops.node(tk, x, y, 0.0)
        ops.rigidLink("beam", _FPS_BASE, tk)
        ops.frictionModel("Coulomb", k + 1, float(mu))
        axial = tags.mat("Elastic", float(kn), float(cn))
        bearing_eles.append(tags.ele("singleFPBearing", gk, tk, k + 1, float(R), float(ks), "-P", axial,
                                     "-T", zero, "-My", zero, "-Mz", zero, "-orient", 0, 0, 1, 1, 0, 0,
                                     "-iter", 100, 1e-12 * float(mu) * Wi + 1e-9))
        tops.append(tk)
    return bearing_eles, tops


def _ops_fps_storey(ops, tags, model) -> float:
    """The upper floor of a two-floor FPS building (:func:`opensees_fps_ground_motion`): its
    node, the auxiliary node rigidly linked to the base, the vertical tie and the condensed
    λk·K (+ a·K) springs between them; returns its weight, N."""
    from drakeiso.bearings.fps import TIE_DAMPING_RATIO, TIE_OMEGA_RAD_S

    dofs = list(model.dofs)
    f1 = model.floors[1]
    X1 = np.asarray(f1.com_m, float)
    ops.node(_FPS_ROOF, float(X1[0]), float(X1[1]), float(f1.elevation_m))
    ops.mass(_FPS_ROOF, f1.mass_kg, f1.mass_kg, f1.mass_kg, 0.0, 0.0, f1.inertia_z_kg_m2)
    ops.fix(_FPS_ROOF, *[0 if (k == 3 or (k in (1, 2, 6) and {1: "x", 2: "y", 6: "rz"}[k] in dofs)) else 1
                         for k in range(1, 7)])
    ops.node(_FPS_AUX, float(X1[0]), float(X1[1]), float(f1.elevation_m))
    ops.rigidLink("beam", _FPS_BASE, _FPS_AUX)
    kt = f1.mass_kg * TIE_OMEGA_RAD_S ** 2
    ct = 2.0 * TIE_DAMPING_RATIO * f1.mass_kg * TIE_OMEGA_RAD_S
    tags.ele("zeroLength", _FPS_AUX, _FPS_ROOF, "-mat", tags.mat("Elastic", kt, ct), "-dir", 3)
    if np.any(model.K):
        K = np.asarray(model.K, float)
        nd = len(dofs)
        kind = [dofs[i % nd] for i in range(len(K))]
        for i, j in zip(*np.nonzero(K)):
            if kind[i] != kind[j]:
                raise NotImplementedError("opensees_fps_ground_motion: K couples different DOF types")
        lk, a = model.lambda_k, model.damping_coefficient()
        for name in dofs:
            sel = [i for i in range(len(K)) if kind[i] == name]  # floor 0, floor 1
            nodes = [_FPS_AUX, _FPS_ROOF]
            for i, j, kk in spring_decomposition(K[np.ix_(sel, sel)]):
                tags.ele("zeroLength", _OPS_GROUND if j is None else nodes[j], nodes[i], "-mat",
                         tags.mat("Elastic", lk * kk, a * kk), "-dir", _OPS_PLAN[name])
    return f1.mass_kg * model.gravity_m_s2


def _ops_fps_gravity_and_record(ops, loads, tg, ag, tol):
    """Gravity (node -> weight N, downwards) in 10 static steps, held constant; then the
    transient analysis of the record (``tg`` s, ``ag`` (n, 3) m/s², a UniformExcitation per
    non-zero component): Transformation constraints, Newton, NormDispIncr ``tol`` (m),
    Newmark average acceleration."""
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    for nd_, w in loads.items():
        ops.load(nd_, 0.0, 0.0, -float(w), 0.0, 0.0, 0.0)
    _ops_analysis(ops, "Static", tol, 0.1, "Transformation")
    if ops.analyze(10) != 0:
        raise RuntimeError("OpenSees gravity step failed")
    ops.loadConst("-time", 0.0)
    ops.wipeAnalysis()
    for k in range(3):
        if np.any(ag[:, k]):
            ops.timeSeries("Path", 10 + k, "-time", *map(float, tg), "-values", *map(float, ag[:, k]))
            ops.pattern("UniformExcitation", 10 + k, k + 1, "-accel", 10 + k)
    _ops_analysis(ops, "Transient", tol, 0.1, "Transformation")


def _ops_fps_transient(ops, n_floors, bearing_eles, tops, duration_s, dt_out_s, dt_s):
    """Run the transient and record, every ``dt_out_s``: floor plan displacements (m), bearing
    plan displacements (m), normal forces (N) and the total bearing shear (N):
    (n_out, floors, bearings, N, V)."""
    n_out = int(np.floor(duration_s / dt_out_s + 1e-9)) + 1
    every = int(round(dt_out_s / dt_s))
    if abs(every * dt_s - dt_out_s) > 1e-12:
        raise ValueError("dt_out_s must be a multiple of dt_s")
    fl = np.zeros((n_out, n_floors, 2))
    bd = np.zeros((n_out, len(tops), 2))
    Nh = np.zeros((n_out, len(tops)))
    V = np.zeros((n_out, 2))

    def sample(i):
        for j, nd_ in enumerate((_FPS_BASE, _FPS_ROOF)[:n_floors]):
            u = ops.nodeDisp(nd_)
            fl[i, j] = u[0], u[1]
        for k, (e, tk) in enumerate(zip(bearing_eles, tops)):
            u = ops.nodeDisp(tk)
            bd[i, k] = u[0], u[1]
            Nh[i, k] = -ops.eleResponse(e, "basicForce")[0]
            fr = ops.eleForce(e)
            V[i] -= fr[6], fr[7]

    _analyze_sampled(ops, sample, n_out, every, dt_s)
    return n_out, fl, bd, Nh, V


def drakeiso_fps_responses(runner, result, wall_time_s=float("nan")) -> FPSPeerResult:
    """The responses the FPS peers report, read from a drakeiso run (not a peer: drakeiso's own
    outputs).  Floor displacements from the plant state; bearing displacements from the FPS
    bank's exact kinematics (P − P₀, world plan axes); base shear from Newton's law on the
    plan DOFs, V = Σ_j m_j·a_j (a_j the absolute acceleration of floor j's centre of mass
    along x and y, read from sensors at the floor centres of mass: every horizontal force
    other than the isolators' is internal, the tie's plan terms ±F·r cancel between floors);
    NaN when a floor has no such sensor.  Normal forces: drakeiso.bearings.fps.fps_history."""
    from drakeiso.bearings.fps import fps_history
    b = runner.building
    lay, model = b.layout, b.model
    S = result.plant_state
    nt = len(result.time_s)
    fl = np.zeros((nt, len(model.floors), 2))
    for j in range(len(model.floors)):
        dofs = lay.body_dofs[lay.body_of(0, j)]
        for k, name in enumerate(("x", "y")):
            if name in dofs:
                fl[:, j, k] = S[:, dofs[name][0]]
    bank = b.banks["fps"]
    bd = np.array([bank.kinematics(x)[0] for x in S])
    V = np.zeros((nt, 2))
    for k, dvec in enumerate(((1.0, 0.0), (0.0, 1.0))):
        for j, f in enumerate(model.floors):
            col = [i for i, s in enumerate(model.sensors) if s.floor == j
                   and np.allclose(np.append(s.direction, [0.0] * (3 - len(s.direction))), [*dvec, 0.0])
                   and np.allclose(s.position_m, f.com_m)]
            if not col:
                V[:, k] = np.nan
                break
            V[:, k] += f.mass_kg * result.sensor_accelerations_m_s2[:, col[0]]
    h = fps_history(b, result)
    return FPSPeerResult(result.time_s, fl, bd, h["N"], V, wall_time_s,
                         {"steps": result.steps, "derivative_evaluations": result.derivative_evaluations})


# ----------------------------------------------------------------------------------------
# Comparison metric
# ----------------------------------------------------------------------------------------
def nrmse(a, ref) -> float:
    """‖a − ref‖ / ‖ref‖ over all samples and channels (RMS error over RMS of the reference)."""
    a, ref = np.asarray(a, float), np.asarray(ref, float)
    return float(np.sqrt(np.mean((a - ref) ** 2)) / max(np.sqrt(np.mean(ref ** 2)), 1e-300))

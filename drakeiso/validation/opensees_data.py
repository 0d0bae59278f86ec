"""Release-test datasets made by OpenSeesPy, independently of drakeiso's simulator.

The datasets mirror what a user's other simulator and a tester's measurement chain would
give: a quasi-static jack push to u0, a hold, the release, the free vibration, recorded by
accelerometers through an anti-alias filter, decimated, with gain errors, offsets and noise.
They serve to validate identification and diagnosis on data drakeiso did not make.  The
model is built here from the :class:`drakeiso.io.model_file.BuildingModel` alone; no Drake
system, bearing code or peer of drakeiso.validation.peers is used.

OpenSees model (``ops.model('basic', '-ndm', 2, '-ndf', 3)``: the plan is the 2-D plane and
the three DOFs of a node are exactly the plan DOFs x (m), y (m), rz (rad)):

* one node per body at its plan centre of mass with mass (m, m, I_z) (kg, kg, kg·m²): a
  floor of a flexible model, or the whole building of a rigid one (total mass, I_z about
  the common centre of mass, I_z = Σ I_z,i + Σ m_i·|c_i − c|²); DOFs not in ``model.dofs``
  are held at zero by grounded springs of :data:`PENALTY_FACTOR`·m/dt² (I_z/dt² for rz),
  not by ``fix``: with a fixed DOF on a retained node, OpenSees' Transformation handler
  resets the rigid-linked nodes' displacements when an analysis is rebuilt (push, hold and
  release each build one; measured with openseespy 3.7), and their recorded accelerations are
  set to zero;
* each bearing: a fixed node and a node at the bearing's plan position tied to the base
  node by ``rigidLink('beam')`` (Transformation constraints: the link is exact small-rotation
  kinematics u_P = u_O + θ·ẑ×r and adds no equations), joined by elements whose laws are
  the parallel of an elastic spring and elastic–perfectly-plastic (EPP) elements; written
  with one uniaxial material per plan direction x and y in a ``zeroLength`` element:

  - linear: ``Elastic(k0)``;
  - BHM: ``Parallel(Elastic(k1), ElasticPP(k0 − k1, u_y))``;
  - THM: ``Parallel(Elastic(k2), ElasticPP(k1 − k2, u_B), ElasticPP(k0 − k1, u_y))``;
  - CCFM slider: ``ElasticPP(k_s, F0/k_s)`` with this generator's OWN stick stiffness k_s
    (:func:`stick_stiffness`; not drakeiso's unless asked);
  - viscous: a separate ``zeroLength`` with ``Elastic(0, eta = c)`` (N·s/m) per direction.

  That is ``laws="uniaxial"``: an APPROXIMATION, the x and y laws are uncoupled (square
  yield surfaces) where drakeiso's are isotropic (circular, radial return).  Measured
  against drakeiso's Newmark scheme: a rigid block on BHM + CCFM released along [1, 1],
  NRMSE 34 % at 5 Hz (up to √2 in the yield force along a diagonal); the 25-bearing
  Solarino model released along x, 20 Hz low-pass, 10 s: 2–5 % on the x channels and 84 %
  on the small y channels (the base's rotation deforms the bearings in y).  The default,
  ``laws="circular"``, makes each EPP element a ``zeroLengthSection`` with a
  ``Bidirectional`` section (E = k, F_y = k·u_y, no hardening, codes P and Vy: circular
  yield surface, radial return) and the elastic part an isotropic ``Elastic`` pair: the
  same law as drakeiso's (the same two cases: 4.8e-13; 2e-4 on x, 8e-4 on y), at about
  twice the wall time on the 25-bearing model.  Not modelled (NotImplementedError): LCFM friction (F0 + k_r·|d|),
  velocity-dependent friction, Bouc–Wen, FPS and TFP bearings.
* condensed superstructure (Eq. 7 of Oliveto et al. (2017)): forces −λk·K·u − a·K·u̇,
  a = ``model.damping_coefficient()`` (s).  Each condensed DOF k (floor, x | y | rz) gets a
  coordinate node whose DOF 1 equals it (``equalDOF_Mixed`` from the floor node, exact), and
  K is written EXACTLY as springs between those coordinates and to a fixed node by
  :func:`drakeiso.export_opensees.spring_decomposition` (K = Σ k_ij·(e_i − e_j)(e_i − e_j)ᵀ
  + Σ k_i·e_i·e_iᵀ, negative k allowed): ``zeroLength`` ``Elastic(λk·k, a·k)`` in DOF 1.  Any
  symmetric K (x–y and x–rz coupling included) is represented.

Test (``push_and_release``):

1. push: a static analysis (LoadControl, ``push_steps`` increments) imposes the base node's
   plan displacement u0·d with its rotation held at 0 (``sp`` constraints: the tester's
   jacks); the upper floors follow statically through K;
2. hold: the imposed displacements are replaced by the jack force P (N, N·m) that holds the
   building there (the bearings' resisting forces carried to the base node plus λk·K·u at
   the base DOFs), and a transient runs for ``pre_release_s`` (accelerations ~0);
3. release: P is removed, at once (``release_ramp_s = 0``: the base gets the consistent
   acceleration −P/m at the release instant, as drakeiso's initial condition) or linearly
   over ``release_ramp_s`` (a ``Path`` time series);
4. free vibration for ``duration_s``.

Transient: Newmark average acceleration (γ = 1/2, β = 1/4, no numerical damping) at a fixed
step ``dt_s`` (default 1 ms), Newton iterations, test ``NormUnbalance`` with tolerance
:data:`TOL_REL` × |P| (N and N·m in one norm; one iteration suffices on a linear step, which
makes it 2-3x faster than ``NormDispIncr`` at the same result: 5e-13 of the peak
acceleration over 3 s of the Solarino bearings model), at most :data:`MAX_ITER` iterations
(the push: ``NormDispIncr`` at :data:`TOL_REL` × |u0|); a step that does not converge is
retried as :data:`SUBSTEPS` sub-steps, then with ``KrylovNewton``; a failure after that
raises RuntimeError with the time.  Newmark's period error is (ω·dt)²/12: 3e-6 at the
isolation mode and 1e-3 at 15 Hz with dt = 1 ms.

Measurement chain (:func:`measure`): each sensor reads the absolute plan acceleration of its
point along its direction, small-rotation kinematics a_P = a_O + θ̈·ẑ×r (m/s², r the plan
arm from the body's centre of mass; a vertical sensor reads its plan components only, so 0
for a purely vertical one), at every OpenSees step; a zero-phase Butterworth low-pass
(``scipy.signal.sosfiltfilt``, order :data:`ANTIALIAS_ORDER` per pass, cutoff
``antialias_hz``) then keeps every q-th sample for the output rate (q = 1/(rate·dt),
an integer); then per channel y = gain·a + offset + noise, the noise white Gaussian with
standard deviation ``noise`` × the RMS of the channel's gained signal after the release; a
channel marked quiet (a transverse sensor whose own signal is tiny) takes instead ``noise`` ×
the median RMS of the channels not marked quiet (a sensor's noise floor does not shrink with
its signal).

Dataset (:func:`make_opensees_release_dataset`): ``OUT/dataset.yaml`` plus one CSV per test
(drakeiso.io.dataset.write_dataset, atomic) and ``OUT/truth.json`` (atomic): model file,
true parameters of every bearing, u0 and direction per test, the release time and every
generator setting.  The record starts ``pre_release_s`` before the release; time 0 is the
first sample of the hold, the release is at t = ``pre_release_s`` (s), written as each test's
``release_time_s`` in the manifest: drakeiso.io.dataset.load_dataset drops the hold and
shifts the time so that t = 0 is the release (``keep_pre_release=True`` keeps it).
"""
from __future__ import annotations

import dataclasses as dc
import math
import os
import time
from pathlib import Path

import numpy as np

from drakeiso.errors import InputError, excerpt
from drakeiso.export_opensees import spring_decomposition

TOL_REL = 1e-9
"""Newton tolerance: of the push's NormDispIncr relative to |u0| (m per m), of the
transient's NormUnbalance relative to the jack force |P| (N per N)."""
MAX_ITER = 50
"""Largest number of Newton iterations per step."""
SUBSTEPS = 10
"""Sub-steps of a step that failed to converge at the full step."""
ANTIALIAS_ORDER = 4
"""Order of the Butterworth anti-alias filter per pass (sosfiltfilt runs it forward and
backward: 8th-order magnitude, zero phase)."""
STICK_STIFFNESS_FACTOR = 1.0e3
"""Default stick stiffness of a slider relative to its reference k0 (:func:`stick_stiffness`)."""
PENALTY_FACTOR = 1.0e8
"""Stiffness of the springs that hold a body's DOFs not in ``model.dofs`` at zero, relative
to m/dt² (N/m; I_z/dt², N·m/rad, for rz): they move by ~1e-8 of what the free DOFs would."""
STICK_SLIP_NO_RUBBER_M = 1.0e-4
"""Stick deformation F0/k_s (m) of sliders in an isolation system without rubber bearings."""

_SYSTEM = "UmfPack"
"""Linear solver (BandGeneral and FullGeneral measured as fast on the Solarino models)."""
_GROUND = 1
_BODY0 = 10
_AUX0 = 10000


# ----------------------------------------------------------------------------------------
# Model
# ----------------------------------------------------------------------------------------
def _bodies(model):
    """[(mass kg, I_z kg·m², plan centre of mass m (2,))] per body and floor -> body."""
    m = np.array([f.mass_kg for f in model.floors])
    com = np.array([f.com_m for f in model.floors], float)
    if model.rigid:
        M = float(m.sum())
        c = (m[:, None] * com).sum(0) / M
        Iz = sum(f.inertia_z_kg_m2 for f in model.floors) + float(np.sum(m * np.sum((com - c) ** 2, 1)))
        return [(M, Iz, c)], [0] * len(model.floors)
    return [(f.mass_kg, f.inertia_z_kg_m2, com[i]) for i, f in enumerate(model.floors)], \
        list(range(len(model.floors)))


def _bearing_point(model, bearing, c0):
    """Plan position (m) of a bearing's node: its position, or for the lumped device the
    base body's centre of mass offset by ``position_m − floors[0].com_m``."""
    if bearing.lumped:
        return np.asarray(c0, float) + np.asarray(bearing.position_m, float) - np.asarray(model.floors[0].com_m, float)
    return np.asarray(bearing.position_m, float)


def check_supported(model) -> None:
    """NotImplementedError naming the first bearing law this generator does not model."""
    for i, b in enumerate(model.bearings):
        where = f"isolation.bearings[{i}] ({b.name})"
        if b.fps is not None or b.tfp is not None:
            raise NotImplementedError(f"{where}: FPS/TFP bearings are not modelled by the OpenSees generator")
        h, f = b.hysteresis, b.friction
        if h is not None and h.model not in ("linear", "BHM", "THM"):
            raise NotImplementedError(f"{where}: {h.model} hysteresis is not modelled by the OpenSees generator")
        if f is not None and (f.model != "CCFM" or f.k_r_N_per_m):
            raise NotImplementedError(f"{where}: {f.model} friction (slope k_r) is not modelled by the "
                                      "OpenSees generator (CCFM only)")
        if f is not None and f.slow_to_fast != 1.0:
            raise NotImplementedError(f"{where}: velocity-dependent friction is not modelled by the "
                                      "OpenSees generator")


def stick_stiffness(model, factor: float = STICK_STIFFNESS_FACTOR, value_N_per_m: float | None = None) -> list:
    """Stick stiffness k_s (N/m) of each bearing's slider (None without friction).

    ``value_N_per_m`` given: that value for every slider.  Otherwise k_s = factor·k0_ref with
    k0_ref the bearing's own rubber k0 when it has one, else the isolation system's total
    rubber k0 shared among the sliders in proportion to their friction forces
    (k0_ref,i = Σk0·F0_i/ΣF0), else F0/:data:`STICK_SLIP_NO_RUBBER_M`."""
    k0_total = sum(b.hysteresis.k0 for b in model.bearings if b.hysteresis is not None)
    F_total = sum(b.friction.F0_N for b in model.bearings if b.friction is not None)
    out = []
    for b in model.bearings:
        f = b.friction
        if f is None:
            out.append(None)
        elif value_N_per_m is not None:
            out.append(float(value_N_per_m))
        elif b.hysteresis is not None:
            out.append(factor * b.hysteresis.k0)
        elif k0_total > 0:
            out.append(factor * k0_total * f.F0_N / F_total)
        else:
            out.append(f.F0_N / STICK_SLIP_NO_RUBBER_M)
    return out


class _Tags:
    """Next free tags of uniaxial materials, sections and elements."""

    def __init__(self, ops):
        self.ops, self.mat_tag, self.ele_tag, self.sec_tag = ops, 0, 0, 0

    def mat(self, kind, *args):
        self.mat_tag += 1
        self.ops.uniaxialMaterial(kind, self.mat_tag, *args)
        return self.mat_tag

    def section(self, kind, *args):
        self.sec_tag += 1
        self.ops.section(kind, self.sec_tag, *args)
        return self.sec_tag

    def ele(self, kind, *args):
        self.ele_tag += 1
        self.ops.element(kind, self.ele_tag, *args)
        return self.ele_tag


@dc.dataclass
class _Built:
    bodies: list
    floor_body: list
    free: list  # OpenSees DOFs (1 x, 2 y, 3 rz) of the bodies
    bearing_elements: list  # (element tag, arm from the base CM (2,))
    k_stick: list
    n_elements: int
    coord_nodes: list  # per condensed DOF k: its coordinate node


def _laws(bearing, k_stick):
    """(elastic stiffness N/m, [(k N/m, yield displacement m)] of its EPP elements) of one
    bearing: THM = k2 + EPP(k1 − k2, u_B) + EPP(k0 − k1, u_y), BHM = k1 + EPP(k0 − k1, u_y),
    linear = k0, CCFM slider = EPP(k_s, F0/k_s)."""
    k_el, epp = 0.0, []
    h = bearing.hysteresis
    if h is not None:
        if h.model == "linear":
            k_el = h.k0
        elif h.model == "BHM":
            k_el, epp = h.k1, [(h.k0 - h.k1, h.u_y)]
        else:  # THM
            k_el, epp = h.k2, [(h.k1 - h.k2, h.u_B), (h.k0 - h.k1, h.u_y)]
    if bearing.friction is not None:
        epp.append((k_stick, bearing.friction.F0_N / k_stick))
    return k_el, [(k, u) for k, u in epp if k > 0]


LAWS = ("circular", "uniaxial")
"""Plan bearing laws: ``uniaxial`` (one uniaxial material per direction x and y, uncoupled)
or ``circular`` (each EPP element a ``Bidirectional`` section, circular yield surface)."""


def build_model(ops, model, k_stick: list, dt_s: float, laws: str = "circular") -> _Built:
    """A fresh OpenSees model of ``model`` (module docstring); returns its bookkeeping."""
    check_supported(model)
    if laws not in LAWS:
        raise InputError(model.source, "laws", f"must be one of {', '.join(LAWS)}, got {excerpt(laws)!r}")
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    bodies, floor_body = _bodies(model)
    free = [k for k, d in ((1, "x"), (2, "y"), (3, "rz")) if d in model.dofs]
    ops.node(_GROUND, 0.0, 0.0)
    ops.fix(_GROUND, 1, 1, 1)
    tags = _Tags(ops)
    node = _AUX0
    missing = [k for k in (1, 2, 3) if k not in free]
    for b, (m, Iz, c) in enumerate(bodies):
        ops.node(_BODY0 + b, float(c[0]), float(c[1]))
        ops.mass(_BODY0 + b, m, m, Iz)
        if missing:  # penalty springs, not fix: see the module docstring
            node += 1
            ops.node(node, float(c[0]), float(c[1]))
            ops.fix(node, 1, 1, 1)
            mats = [tags.mat("Elastic", PENALTY_FACTOR * (Iz if k == 3 else m) / dt_s ** 2) for k in missing]
            tags.ele("zeroLength", node, _BODY0 + b, "-mat", *mats, "-dir", *missing)
    c0 = bodies[0][2]
    elements = []
    for i, b in enumerate(model.bearings):
        p = _bearing_point(model, b, c0)
        top, bot = node + 1, node + 2
        node += 2
        ops.node(top, float(p[0]), float(p[1]))
        ops.node(bot, float(p[0]), float(p[1]))
        ops.fix(bot, 1, 1, 1)
        ops.rigidLink("beam", _BODY0, top)
        k_el, epp = _laws(b, k_stick[i])
        arm = p - c0
        if laws == "uniaxial":
            parts = ([tags.mat("Elastic", k_el)] if k_el else []) + [tags.mat("ElasticPP", k, u) for k, u in epp]
            if parts:
                mt = parts[0] if len(parts) == 1 else tags.mat("Parallel", *parts)
                elements.append((tags.ele("zeroLength", bot, top, "-mat", mt, mt, "-dir", 1, 2), arm))
        else:  # circular: isotropic elastic part, one Bidirectional section per EPP element
            if k_el:
                mt = tags.mat("Elastic", k_el)
                elements.append((tags.ele("zeroLength", bot, top, "-mat", mt, mt, "-dir", 1, 2), arm))
            for k, u in epp:
                sec = tags.section("Bidirectional", k, k * u, 0.0, 0.0, "P", "Vy")
                elements.append((tags.ele("zeroLengthSection", bot, top, sec), arm))
        if b.viscous_N_s_per_m:
            mt = tags.mat("Elastic", 0.0, b.viscous_N_s_per_m)
            elements.append((tags.ele("zeroLength", bot, top, "-mat", mt, mt, "-dir", 1, 2), arm))
    coord_nodes = _condensed_stiffness(ops, tags, model, node)
    return _Built(bodies, floor_body, free, elements, k_stick, tags.ele_tag, coord_nodes)


def _condensed_stiffness(ops, tags, model, node0) -> list:
    """λk·K + a·K between coordinate nodes (module docstring); returns the coordinate node
    of each condensed DOF (floor-major, as ``model.K``), [] for a rigid model."""
    if model.rigid or not np.any(model.K):
        return []
    dof_of = {"x": 1, "y": 2, "rz": 3}
    nd = len(model.dofs)
    coord = []
    for k in range(len(model.K)):
        n = node0 + 1 + k
        ops.node(n, 0.0, 0.0)
        ops.fix(n, 0, 1, 1)
        ops.equalDOF_Mixed(_BODY0 + k // nd, n, 1, dof_of[model.dofs[k % nd]], 1)
        coord.append(n)
    lk, a = model.lambda_k, model.damping_coefficient()
    K = 0.5 * (model.K + model.K.T)
    for i, j, k in spring_decomposition(K):
        mt = tags.mat("Elastic", lk * k, a * k)
        tags.ele("zeroLength", _GROUND if j is None else coord[j], coord[i], "-mat", mt, "-dir", 1)
    return coord


def _analysis(ops, kind, tol, increment=None, algorithm="Newton"):
    ops.wipeAnalysis()
    ops.constraints("Transformation")
    ops.numberer("RCM")
    ops.system(_SYSTEM)
    ops.test("NormDispIncr" if kind == "Static" else "NormUnbalance", tol, MAX_ITER)
    ops.algorithm(algorithm)
    if kind == "Static":
        ops.integrator("LoadControl", increment)
    else:
        ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis(kind)


def _step(ops, dt_s, tol):
    """One transient step of dt_s (s), with the fallbacks of the module docstring."""
    if ops.analyze(1, dt_s) == 0:
        return
    if ops.analyze(SUBSTEPS, dt_s / SUBSTEPS) == 0:
        return
    ops.algorithm("KrylovNewton")
    ok = ops.analyze(SUBSTEPS, dt_s / SUBSTEPS)
    ops.algorithm("Newton")
    if ok != 0:
        raise RuntimeError(f"OpenSees transient failed at t = {ops.getTime():.4f} s")


def _jack_force(ops, model, built) -> np.ndarray:
    """Generalized force (x N, y N, rz N·m) on the base node that holds the pushed state:
    the bearings' resisting forces carried to the base centre of mass plus λk·K·u at the
    base DOFs."""
    P = np.zeros(3)
    for e, arm in built.bearing_elements:
        f = np.asarray(ops.eleForce(e), float)[3:6]  # resisting force at the top node
        P += [f[0], f[1], arm[0] * f[1] - arm[1] * f[0] + f[2]]
    if built.coord_nodes:
        u = np.array([ops.nodeDisp(n, 1) for n in built.coord_nodes])
        fK = model.lambda_k * (model.K @ u)
        nd = len(model.dofs)
        for k in range(nd):
            P[{"x": 0, "y": 1, "rz": 2}[model.dofs[k]]] += fK[k]
    return P


@dc.dataclass
class ReleaseRun:
    """A push-and-release test at the OpenSees step (SI).

    Attributes:
        time_s: (n,) from 0 (start of the hold) in steps of dt_s; the release at release_time_s.
        sensor_names: every sensor of the model.
        sensor_accelerations_m_s2: (n, n_sensors) absolute accelerations along each sensor.
        body_displacement: (n, n_bodies, 3) node displacements x, y (m), rz (rad).
        release_time_s: time of the release, s.
        jack_force: (3,) force x, y (N) and moment (N·m) that held the base before the release.
        wall_time_s: wall time of the run, s.
        info: settings and element counts.
    """

    time_s: np.ndarray
    sensor_names: list
    sensor_accelerations_m_s2: np.ndarray
    body_displacement: np.ndarray
    release_time_s: float
    jack_force: np.ndarray
    wall_time_s: float
    info: dict


def _check_release_args(model, u0_m, direction, duration_s, dt_s, pre_release_s, release_ramp_s):
    src = model.source
    d = np.asarray(direction, float).reshape(-1)
    if d.shape != (2,) or not np.all(np.isfinite(d)) or not np.any(d):
        raise InputError(src, "direction", f"must be a non-zero plan vector [dx, dy], got {excerpt(list(d))}")
    d = d / np.linalg.norm(d)
    for j, name in enumerate(("x", "y")):
        if abs(d[j]) > 1e-12 and name not in model.dofs:
            raise InputError(src, "direction", f"a release along {excerpt(list(d))} needs the {name} DOF "
                             f"(model dofs: {', '.join(model.dofs)})")
    if not (math.isfinite(u0_m) and 0 < abs(u0_m) <= 10.0):
        raise InputError(src, "u0", f"release amplitude must be in (0, 10] m, got {excerpt(u0_m)}")
    if not (math.isfinite(dt_s) and 0 < dt_s <= 0.05):
        raise InputError(src, "dt_s", f"time step must be in (0, 0.05] s, got {excerpt(dt_s)}")
    for name, v in (("duration_s", duration_s), ("pre_release_s", pre_release_s), ("release_ramp_s", release_ramp_s)):
        if not (math.isfinite(v) and v >= 0 and v <= 1e5):
            raise InputError(src, name, f"must be a time in [0, 1e5] s, got {excerpt(v)}")
        if abs(v / dt_s - round(v / dt_s)) > 1e-6:
            raise InputError(src, name, f"{v:g} s is not a multiple of the time step {dt_s:g} s")
    if duration_s <= release_ramp_s:
        raise InputError(src, "duration_s", f"{duration_s:g} s does not exceed the release ramp {release_ramp_s:g} s")
    return d


def push_and_release(model, u0_m: float, direction=(1.0, 0.0), duration_s: float = 30.0,
                     dt_s: float = 0.001, pre_release_s: float = 1.0, release_ramp_s: float = 0.0,
                     stick_stiffness_factor: float = STICK_STIFFNESS_FACTOR,
                     stick_stiffness_N_per_m: float | None = None, push_steps: int = 100,
                     laws: str = "circular", verbose: bool = False) -> ReleaseRun:
    """Push ``model`` to u0_m (m) along ``direction``, hold for pre_release_s (s), release
    (at once or over release_ramp_s, s) and record duration_s (s) of free vibration after
    the release, at every step dt_s (s); ``laws``: one of :data:`LAWS`.  See the module
    docstring."""
    import openseespy.opensees as ops

    d = _check_release_args(model, u0_m, direction, duration_s, dt_s, pre_release_s, release_ramp_s)
    t_wall = time.perf_counter()
    if not verbose:
        ops.logFile(os.devnull, "-noEcho")
    built = build_model(ops, model, stick_stiffness(model, stick_stiffness_factor, stick_stiffness_N_per_m), dt_s, laws)
    tol = TOL_REL * abs(u0_m)
    base = _BODY0
    target = {1: u0_m * d[0], 2: u0_m * d[1], 3: 0.0}
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    for k in built.free:
        ops.sp(base, k, float(target[k]))
    _analysis(ops, "Static", tol, 1.0 / push_steps)
    if ops.analyze(push_steps) != 0:
        raise RuntimeError("OpenSees push failed")
    P = _jack_force(ops, model, built)
    ops.remove("loadPattern", 1)
    ops.remove("timeSeries", 1)
    ops.setTime(0.0)
    t_r, t_end = pre_release_s, pre_release_s + duration_s
    if release_ramp_s > 0:
        ops.timeSeries("Path", 2, "-time", 0.0, t_r, t_r + release_ramp_s, t_end + 1.0,
                       "-values", 1.0, 1.0, 0.0, 0.0)
    else:
        ops.timeSeries("Constant", 2)
    ops.pattern("Plain", 2, 2)
    ops.load(base, *[float(P[k - 1]) if k in built.free else 0.0 for k in (1, 2, 3)])
    tol = TOL_REL * max(float(np.linalg.norm(P)), 1.0)
    _analysis(ops, "Transient", tol)

    n_bodies = len(built.bodies)
    n = int(round(t_end / dt_s)) + 1
    k_r = int(round(t_r / dt_s))
    acc = np.zeros((n, n_bodies, 3))
    disp = np.zeros((n, n_bodies, 3))
    nodes = [_BODY0 + b for b in range(n_bodies)]

    def sample(i):
        for b, nd in enumerate(nodes):
            acc[i, b] = ops.nodeAccel(nd)
            disp[i, b] = ops.nodeDisp(nd)

    sample(0)
    for i in range(1, n):
        if i == k_r + 1 and release_ramp_s == 0:
            _release_at_once(ops, built, P, tol)
            sample(k_r)  # the record at the release instant: the released state
        _step(ops, dt_s, tol)
        sample(i)
    ops.wipe()
    held = [k - 1 for k in (1, 2, 3) if k not in built.free]
    acc[:, :, held] = 0.0
    disp[:, :, held] = 0.0
    sensors = _sensor_rows(model, built)
    a = np.zeros((n, len(sensors)))
    for s, (b, r, dv) in enumerate(sensors):
        A = acc[:, b]
        a[:, s] = (A[:, 0] - A[:, 2] * r[1]) * dv[0] + (A[:, 1] + A[:, 2] * r[0]) * dv[1]
    info = {"dt_s": dt_s, "integrator": "Newmark average acceleration (gamma=1/2, beta=1/4)",
            "test": f"NormUnbalance {tol:g} N, {MAX_ITER} iterations, Newton", "constraints": "Transformation",
            "push_steps": push_steps, "elements": built.n_elements, "laws": laws,
            "stick_stiffness_N_per_m": [k for k in built.k_stick]}
    return ReleaseRun(np.arange(n) * dt_s, model.sensor_names(), a, disp, float(t_r), P,
                      time.perf_counter() - t_wall, info)


def _release_at_once(ops, built, P, tol):
    """Remove the jack force and give the base the acceleration −P/m (m/s², rad/s²) it has
    at the release instant; the other floors are at rest in equilibrium."""
    ops.remove("loadPattern", 2)
    m, Iz, _ = built.bodies[0]
    for k in built.free:
        ops.setNodeAccel(_BODY0, k, float(-P[k - 1] / (Iz if k == 3 else m)), "-commit")
    _analysis(ops, "Transient", tol)


def _sensor_rows(model, built):
    """(body, plan arm from the body's centre of mass (2,), plan direction (2,)) per sensor."""
    rows = []
    for s in model.sensors:
        b = built.floor_body[s.floor]
        rows.append((b, np.asarray(s.position_m, float) - built.bodies[b][2], np.asarray(s.direction, float)[:2]))
    return rows


# ----------------------------------------------------------------------------------------
# Measurement chain
# ----------------------------------------------------------------------------------------
def measure(time_s, accelerations_m_s2, rate_hz: float = 200.0, antialias_hz: float | None = 80.0,
            release_time_s: float = 0.0, gain=1.0, offset_m_s2=0.0, noise: float = 0.0,
            quiet: np.ndarray | None = None, rng=None):
    """The recorded channels: anti-alias low-pass (zero phase, cutoff antialias_hz Hz, None
    or 0: none), decimation to rate_hz (Hz), then y = gain·a + offset + noise (module
    docstring).  ``gain``/``offset_m_s2``: scalars or arrays per channel; ``quiet``: bool
    per channel.  Returns (time_s (m,), y (m, n_channels))."""
    from scipy.signal import butter, sosfiltfilt

    t = np.asarray(time_s, float)
    a = np.asarray(accelerations_m_s2, float)
    dt = float(t[1] - t[0])
    q = 1.0 / (rate_hz * dt)
    if abs(q - round(q)) > 1e-6 or round(q) < 1:
        raise InputError(None, "rate_hz", f"output rate {rate_hz:g} Hz must divide the simulation rate {1 / dt:g} Hz")
    q = int(round(q))
    if antialias_hz:
        if not antialias_hz < 0.5 / dt:
            raise InputError(None, "antialias_hz", f"{antialias_hz:g} Hz is not below the simulation "
                             f"Nyquist frequency {0.5 / dt:g} Hz")
        sos = butter(ANTIALIAS_ORDER, antialias_hz, btype="low", fs=1.0 / dt, output="sos")
        a = sosfiltfilt(sos, a, axis=0)
    t_out, y = t[::q], a[::q] * np.broadcast_to(np.asarray(gain, float), (a.shape[1],))
    if noise:
        rng = np.random.default_rng(0) if rng is None else rng
        after = t_out >= release_time_s - 1e-12
        rms = np.sqrt(np.mean(y[after] ** 2, axis=0))
        quiet = np.zeros(y.shape[1], bool) if quiet is None else np.asarray(quiet, bool)
        if np.any(quiet) and not np.all(quiet):
            rms = np.where(quiet, np.median(rms[~quiet]), rms)
        y = y + noise * rms * rng.standard_normal(y.shape)
    return t_out, y + np.broadcast_to(np.asarray(offset_m_s2, float), (y.shape[1],))


# ----------------------------------------------------------------------------------------
# Dataset
# ----------------------------------------------------------------------------------------
def _per_channel(value, names, field, src):
    """A scalar, or a {channel: value} mapping (missing channels: the default), as an array."""
    if isinstance(value, dict):
        unknown = [k for k in value if k not in names]
        if unknown:
            raise InputError(src, field, f"unknown channel {excerpt(unknown[0])!r} (channels: {', '.join(names)})")
        default = 1.0 if field == "gain" else 0.0
        out = np.array([float(value.get(c, default)) for c in names])
    else:
        out = np.full(len(names), float(value))
    if not np.all(np.isfinite(out)):
        raise InputError(src, field, f"must be finite, got {excerpt(out.tolist())}")
    return out


def _bearing_truth(model, k_stick):
    rows = []
    for b, ks in zip(model.bearings, k_stick):
        row = {"name": b.name, "position_m": list(map(float, b.position_m)), "lumped": bool(b.lumped)}
        if b.hysteresis is not None:
            h = b.hysteresis
            row["hysteresis"] = {"model": h.model, "k0_N_per_m": h.k0, "k1_N_per_m": h.k1,
                                 "k2_N_per_m": h.k2, "u_y_m": h.u_y, "u_B_m": h.u_B}
        if b.friction is not None:
            row["friction"] = {"model": b.friction.model, "F0_N": b.friction.F0_N,
                               "stick_stiffness_N_per_m": ks,
                               "drakeiso_stick_stiffness_N_per_m": b.friction.k_stick_N_per_m}
        if b.viscous_N_s_per_m:
            row["viscous_N_s_per_m"] = b.viscous_N_s_per_m
        rows.append(row)
    return rows


def make_opensees_release_dataset(model, out_dir, tests, duration_s: float = 30.0, dt_s: float = 0.001,
                                  rate_hz: float = 200.0, antialias_hz: float | None = 80.0,
                                  pre_release_s: float = 1.0, release_ramp_s: float = 0.0,
                                  sensors=None, quiet=(), gain=1.0, offset_m_s2=0.0, noise: float = 0.0,
                                  seed: int = 0, stick_stiffness_factor: float = STICK_STIFFNESS_FACTOR,
                                  stick_stiffness_N_per_m: float | None = None, laws: str = "circular",
                                  name: str | None = None, progress=None) -> Path:
    """Simulate each release test in OpenSees and write a dataset drakeiso reads.

    Args:
        model: a BuildingModel or the path of a model YAML.
        out_dir: folder of ``dataset.yaml``, its CSVs and ``truth.json``.
        tests: [(u0_m, direction)] with u0 in m and direction a plan vector (dx, dy).
        duration_s: free vibration recorded after each release, s (the record is
            pre_release_s + duration_s long).
        dt_s: OpenSees time step, s; rate_hz: output rate, Hz (1/(rate·dt) an integer);
        antialias_hz: cutoff of the zero-phase anti-alias low-pass, Hz (None: none).
        pre_release_s, release_ramp_s: hold before the release and linear release ramp, s.
        sensors: names of the channels written (None: every sensor of the model).
        quiet: channel names whose noise follows the other channels' RMS (transverse).
        gain, offset_m_s2: scalar or {channel: value}; offsets in m/s².
        noise: white-noise standard deviation as a fraction of each channel's RMS.
        seed: noise seed.  stick_*: the sliders' stick stiffness (:func:`stick_stiffness`).
        laws: plan bearing laws, one of :data:`LAWS`.
        progress: optional callable(str) told of each finished test.

    Returns the manifest path.  Raises InputError for bad arguments (before any run) and
    NotImplementedError for bearing laws the generator does not model.
    """
    from drakeiso.io.atomic import atomic_write_json
    from drakeiso.io.dataset import Dataset, TestData, write_dataset
    from drakeiso.io.model_file import load_model

    model_path = None
    if isinstance(model, (str, os.PathLike)):
        model_path = Path(model)
        model = load_model(model_path)
    src = model.source
    check_supported(model)
    if laws not in LAWS:
        raise InputError(src, "laws", f"must be one of {', '.join(LAWS)}, got {excerpt(laws)!r}")
    all_names = model.sensor_names()
    names = list(all_names) if sensors is None else list(sensors)
    for c in names:
        if c not in all_names:
            raise InputError(src, "sensors", f"unknown sensor {excerpt(c)!r} (sensors: {', '.join(all_names)})")
    if not names or len(set(names)) != len(names):
        raise InputError(src, "sensors", f"need distinct sensor names, got {excerpt(names)}")
    for c in quiet:
        if c not in names:
            raise InputError(src, "quiet", f"{excerpt(c)!r} is not among the recorded channels ({', '.join(names)})")
    gains = _per_channel(gain, names, "gain", src)
    offsets = _per_channel(offset_m_s2, names, "offset", src)
    if not (math.isfinite(noise) and 0 <= noise <= 10):
        raise InputError(src, "noise", f"must be a fraction of the RMS in [0, 10], got {excerpt(noise)}")
    if not tests:
        raise InputError(src, "tests", "no release tests given")
    dirs = [_check_release_args(model, float(u0), d, duration_s, dt_s, pre_release_s, release_ramp_s)
            for u0, d in tests]
    q = 1.0 / (rate_hz * dt_s) if rate_hz > 0 else 0.0
    if not (rate_hz > 0 and abs(q - round(q)) < 1e-6 and round(q) >= 1):
        raise InputError(src, "rate_hz", f"output rate {rate_hz:g} Hz must divide the simulation rate {1 / dt_s:g} Hz")
    if antialias_hz and not 0 < antialias_hz < 0.5 / dt_s:
        raise InputError(src, "antialias_hz", f"{antialias_hz:g} Hz must be in (0, {0.5 / dt_s:g}) Hz")
    if abs(pre_release_s * rate_hz - round(pre_release_s * rate_hz)) > 1e-6:
        raise InputError(src, "pre_release_s",
                         f"{pre_release_s:g} s does not fall on an output sample at {rate_hz:g} Hz")

    cols = [all_names.index(c) for c in names]
    quiet_mask = np.array([c in set(quiet) for c in names])
    rng = np.random.default_rng(seed)
    out = Path(out_dir)
    data, runs = [], []
    k_stick = stick_stiffness(model, stick_stiffness_factor, stick_stiffness_N_per_m)
    for j, ((u0, _), d) in enumerate(zip(tests, dirs)):
        run = push_and_release(model, float(u0), d, duration_s, dt_s, pre_release_s, release_ramp_s,
                               stick_stiffness_factor, stick_stiffness_N_per_m, laws=laws)
        t, y = measure(run.time_s, run.sensor_accelerations_m_s2[:, cols], rate_hz, antialias_hz,
                       run.release_time_s, gains, offsets, noise, quiet_mask, rng)
        data.append(TestData(f"release{j + 1}", "release", t, names, y, direction=list(map(float, d)),
                             initial_displacement_m=float(u0), release_time_s=run.release_time_s))
        runs.append({"name": f"release{j + 1}", "u0_m": float(u0), "direction": list(map(float, d)),
                     "release_time_s": run.release_time_s, "jack_force": run.jack_force.tolist(),
                     "wall_time_s": run.wall_time_s})
        if progress is not None:
            progress(f"release{j + 1}: u0 = {u0:g} m along {list(map(float, d))}, {len(t)} samples, "
                     f"{run.wall_time_s:.1f} s wall")
    manifest = write_dataset(out / "dataset.yaml", Dataset(name or f"opensees-{model.name}", data))
    truth = {
        "generator": "drakeiso.validation.opensees_data",
        "model_file": str(Path(model_path if model_path is not None else model.source).resolve()),
        "model_name": model.name,
        "rigid": bool(model.rigid), "dofs": list(model.dofs),
        "lambda_k": model.lambda_k, "lambda_c": model.lambda_c,
        "damping_coefficient_s": model.damping_coefficient(),
        "total_mass_kg": model.total_mass_kg,
        "bearings": _bearing_truth(model, k_stick),
        "tests": runs,
        "settings": {"duration_s": duration_s, "dt_s": dt_s, "rate_hz": rate_hz, "antialias_hz": antialias_hz,
                     "antialias_order_per_pass": ANTIALIAS_ORDER, "pre_release_s": pre_release_s,
                     "release_ramp_s": release_ramp_s, "channels": names, "quiet": list(quiet),
                     "gain": dict(zip(names, gains.tolist())), "offset_m_s2": dict(zip(names, offsets.tolist())),
                     "noise_fraction_of_rms": noise, "seed": seed,
                     "stick_stiffness_factor": stick_stiffness_factor,
                     "stick_stiffness_N_per_m": stick_stiffness_N_per_m, "laws": laws,
                     "newton_tolerance": f"push NormDispIncr {TOL_REL:g}*|u0|, transient NormUnbalance "
                                         f"{TOL_REL:g}*|jack force|", "max_iterations": MAX_ITER,
                     "integrator": "Newmark average acceleration (gamma=1/2, beta=1/4)",
                     "approximations": ("uncoupled x/y bearing laws; " if laws == "uniaxial" else "")
                     + "small-rotation kinematics; "
                                       "missing DOFs held by penalty springs"},
    }
    atomic_write_json(out / "truth.json", truth)
    return manifest

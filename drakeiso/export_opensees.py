"""``drakeiso export-opensees``: a standalone OpenSeesPy script of a building model.

:func:`export_script` turns a :class:`~drakeiso.io.model_file.BuildingModel` into the text of
a Python script that needs only ``openseespy`` and ``numpy``.  The script builds the same
building in OpenSees (3-D model, 6 DOFs per node), runs a push-and-release test and writes the
base displacement history (CSV) and prints its peak.  The modelling choices, written into the
header of every exported script together with what they approximate:

* **Floors**: one node per floor body at its centre of mass (a rigid diaphragm) carrying its
  mass and rotational inertia; a ``rigid`` model is one node at the common centre of mass
  with the total mass and the inertia about it.  DOFs outside the model's plan DOFs are fixed
  (the base keeps z, rx, ry free under FPS bearings).
* **Superstructure**: the condensed stiffness λk·K and damping a·K (a = λc·λk² or λc·λk,
  the model's damping convention) as an exact decomposition into ``zeroLength`` springs
  (``Elastic`` E = λk·k, eta = a·k; negative k allowed): A = Σ_{i<j} (−A_ij)(e_i − e_j)(e_i −
  e_j)ᵀ + Σ_i (Σ_j A_ij)·e_i e_iᵀ.  Floor rotations enter through auxiliary nodes
  ``rigidLink``-ed to the floor node at (0, L) (their x is x_f − L·θ_f) and (L, 0) (their y is
  y_f + L·θ_f), L = √(I_z/m) of the base floor.  Exact for a K without direct x–y entries
  (shear-type buildings, Solarino's [x, rz]) to first order in θ (rigid links are linear in
  the rotation); K with x–y entries is refused.
* **Rubber bearings** (per bearing, ``zeroLength`` between a fixed node and a node
  ``rigidLink``-ed to the base at the bearing's plan position, one uniaxial material in x and
  one in y): linear = ``Elastic`` k0; BHM = ``Parallel`` [``Elastic`` k1, ``ElasticPP``
  (k0 − k1, u_y)]; THM = ``Parallel`` [``Elastic`` k2, ``ElasticPP`` (k1 − k2, u_B),
  ``ElasticPP`` (k0 − k1, u_y)] (drakeiso's parallel elastic–perfectly-plastic
  decomposition); Bouc–Wen = ``BoucWen`` (α, k0, n, γ/u_y^n, β/u_y^n, A = 1, no degradation),
  the hysteretic variable in m (z_OpenSees = u_y·z; OpenSees's Ψ = gamma + beta·sgn(ε̇·z),
  checked against drakeiso on a release with β ≠ γ).  The uniaxial laws are UNCOUPLED in x and y, drakeiso's are
  isotropic (circular yield surfaces): the same for motion along x or y, not for
  bidirectional motion.
* **Sliders**: ``ElasticPP`` (k_stick, F0/k_stick) in x and y: drakeiso's regularised
  Coulomb law (an elastic–perfectly-plastic element with the stick spring).  Approximated:
  the LCFM slope k_r·|u| is dropped (constant F0) and a velocity-dependent μ(v) is taken at
  its fast value F0.  Uncoupled in x and y as above.
* **Viscous**: ``Viscous`` (c, α = 1) in x and y.
* **FPS**: ``singleFPBearing`` (R, Coulomb μ, kInit = k_stick, axial ``Elastic`` k_n, c_n
  of drakeiso's compliant normal law), a gravity step first.  A small-deformation element
  (plane plus the pendulum spring N/R, the SDM), so an LDM model is approximated by its
  SDM; μ(v) taken at μ_fast.  FPS under a flexible multi-floor superstructure (drakeiso's
  vertical tie) is refused: export it with ``--rigid``.
* **Release**: imposed displacements move every floor to u0·direction (rotations held at
  0), monotonically in ``PUSH_STEPS`` increments, so the bearings are in the state of a
  quasi-static push as in drakeiso; the imposed displacements are then removed and the
  floors start from rest with the accelerations of the released forces.  Transient:
  Newmark average acceleration (γ = 1/2, β = 1/4), fixed step ``--dt`` (default 1 ms),
  Newton, Lagrange constraints, NormDispIncr (its norm includes the multipliers, forces:
  tolerance max(1e-10, 1e-15·u0·k_scale), k_scale = Σ initial bearing stiffness + λk·max|K|).
  Small rotations throughout (drakeiso: exact).
"""
from __future__ import annotations

import math
import pprint

import numpy as np

from drakeiso.errors import InputError

PUSH_STEPS = 200
"""Load steps of the quasi-static push of the exported release test."""
SCRIPT_DT_S = 0.001
"""Default time step of the exported script's transient, s."""


def _bodies(model):
    """[(name, xyz m (3,), mass kg, [I_x, I_y, I_z] kg·m²)], floor -> body, offsets of the
    floors' centres of mass from their body's (nfloors, 3) m."""
    fl = model.floors
    if not model.rigid:
        bodies = [(f.name, np.array([*f.com_m, f.elevation_m]), f.mass_kg,
                   [float(f.inertia_xy_kg_m2[0]), float(f.inertia_xy_kg_m2[1]), f.inertia_z_kg_m2]) for f in fl]
        return bodies, list(range(len(fl))), np.zeros((len(fl), 3))
    m = np.array([f.mass_kg for f in fl])
    pos = np.array([[*f.com_m, f.elevation_m] for f in fl])
    M = float(m.sum())
    c = (m[:, None] * pos).sum(0) / M
    r = pos - c
    Iz = sum(f.inertia_z_kg_m2 for f in fl) + float(np.sum(m * (r[:, 0] ** 2 + r[:, 1] ** 2)))
    Ix = sum(f.inertia_xy_kg_m2[0] for f in fl) + float(np.sum(m * (r[:, 1] ** 2 + r[:, 2] ** 2)))
    Iy = sum(f.inertia_xy_kg_m2[1] for f in fl) + float(np.sum(m * (r[:, 0] ** 2 + r[:, 2] ** 2)))
    return [("superstructure", c, M, [Ix, Iy, Iz])], [0] * len(fl), r


def spring_decomposition(A):
    """Springs of a symmetric matrix A (N/m): A = Σ_{i<j} k_ij·(e_i − e_j)(e_i − e_j)ᵀ + Σ_i k_i·e_i e_iᵀ
    with k_ij = −A_ij and k_i = Σ_j A_ij.  Returns [(i, j, k)] (j None: a grounded spring at i;
    negative k allowed)."""
    out = []
    n = len(A)
    tol = 1e-14 * max(float(np.max(np.abs(A))), 1e-300)
    for i in range(n):
        for j in range(i + 1, n):
            if abs(A[i, j]) > tol:
                out.append((i, j, float(-A[i, j])))
        rs = float(A[i].sum())
        if abs(rs) > tol:
            out.append((i, None, rs))
    return out


def _materials(b, file):
    """Uniaxial material specs [(kind, args)] of one non-FPS bearing (the same in x and y)."""
    mats = []
    notes = []
    h = b.hysteresis
    if h is not None:
        if h.model == "linear":
            mats.append(("Elastic", [h.k0]))
        elif h.model == "BHM":
            mats.append(("Parallel", [("Elastic", [h.k1]), ("ElasticPP", [h.k0 - h.k1, h.u_y])]))
        elif h.model == "THM":
            mats.append(("Parallel", [("Elastic", [h.k2]), ("ElasticPP", [h.k1 - h.k2, h.u_B]),
                                      ("ElasticPP", [h.k0 - h.k1, h.u_y])]))
        elif h.model == "bouc_wen":
            s = h.u_y ** h.n
            mats.append(("BoucWen", [h.alpha, h.k0, h.n, h.gamma / s, h.beta / s, 1.0, 0.0, 0.0, 0.0]))
        else:  # pragma: no cover - the model file resolves only these
            raise InputError(file, f"bearing {b.name}", f"no OpenSees law for hysteresis {h.model}")
    f = b.friction
    if f is not None:
        mats.append(("ElasticPP", [f.k_stick_N_per_m, f.F0_N / f.k_stick_N_per_m]))
        if f.k_r_N_per_m:
            notes.append(f"{b.name}: LCFM slope k_r = {f.k_r_N_per_m:.6g} N/m dropped (constant F0)")
        if f.slow_to_fast != 1.0:
            notes.append(f"{b.name}: velocity-dependent friction taken at its fast value F0")
    if b.viscous_N_s_per_m:
        mats.append(("Viscous", [b.viscous_N_s_per_m, 1.0]))
    return mats, notes


EXPORTED_KINDS = ("hysteretic", "bouc_wen", "friction", "viscous", "fps")
"""Bearing kinds (drakeiso.bearings.registry) the exported script models."""


def export_data(model) -> dict:
    """The numbers of the exported script (nodes, masses, elements), SI."""
    file = model.source
    from drakeiso.bearings.registry import kinds_of
    for b in model.bearings:
        other = [k.name for k, _ in kinds_of(b) if k.name not in EXPORTED_KINDS]
        if other:
            raise InputError(file, f"bearing {b.name}", f"bearing kind {other[0]} is not exported "
                             f"(exported: {', '.join(EXPORTED_KINDS)})")
    bodies, floor_body, offsets = _bodies(model)
    dofs = list(model.dofs)
    fps = [b for b in model.bearings if b.fps is not None]
    if fps and not model.rigid and len(model.floors) > 1:
        raise InputError(file, "isolation", "FPS bearings under a flexible multi-floor superstructure are "
                         "not exported (drakeiso's vertical tie has no OpenSees counterpart here); "
                         "export with --rigid")
    free = {"x": "x" in dofs, "y": "y" in dofs, "rz": "rz" in dofs}
    out_bodies = []
    for k, (name, c, m, I) in enumerate(bodies):
        fix = [0 if free["x"] else 1, 0 if free["y"] else 1, 1, 1, 1, 0 if free["rz"] else 1]
        mz = 0.0
        if fps and k == 0:
            fix[2] = 0
            fix[3] = 0 if free["y"] else 1
            fix[4] = 0 if free["x"] else 1
            mz = m
        out_bodies.append({"name": name, "xyz": [float(v) for v in c], "mass": [m, m, mz, *I], "fix": fix})
    base_c = bodies[0][1]
    notes = []
    bearings = []
    n_fps = len(fps)
    for b in model.bearings:
        arm = b.position_m - (model.floors[0].com_m if b.lumped else base_c[:2])
        entry = {"name": b.name, "xy": [float(base_c[0] + arm[0]), float(base_c[1] + arm[1])]}
        if b.fps is not None:
            if b.hysteresis is not None or b.friction is not None or b.viscous_N_s_per_m:
                raise InputError(file, f"bearing {b.name}", "FPS combined with other laws is not exported")
            from drakeiso.bearings.fps_params import fps_params, PARAM_NAMES
            Wi = model.total_mass_kg * model.gravity_m_s2 / n_fps
            row = dict(zip(PARAM_NAMES, fps_params(b.fps, Wi, model.gravity_m_s2)))
            entry["fps"] = {"R": row["radius_m"], "mu": row["mu"], "k_init": row["k_stick_N_per_m"],
                            "k_n": row["k_n_N_per_m"], "c_n": row["c_n_N_s_per_m"], "W": Wi}
            if b.fps.model == "LDM":
                notes.append(f"{b.name}: LDM (spherical surface) exported as the small-deformation "
                             "singleFPBearing (SDM)")
            if b.fps.reversal == "coulomb":
                notes.append(f"{b.name}: OpenSees's friction is elastic–plastic through the stick spring at "
                             "a reversal (drakeiso's reversal: elastoplastic); the model uses coulomb")
            if row["mu_slow"] != row["mu"]:
                notes.append(f"{b.name}: μ(v) taken at μ_fast = {row['mu']:g}")
        else:
            entry["materials"], n = _materials(b, file)
            notes += n
        bearings.append(entry)

    aux, springs = [], []
    k_scale = 0.0  # N/m: Σ initial bearing stiffness + λk·max|K| (sets the convergence tolerance)
    for b in model.bearings:
        k_scale += (b.hysteresis.k0 if b.hysteresis else 0.0) + (b.friction.k_stick_N_per_m if b.friction else 0.0)
    for e in bearings:
        k_scale += e["fps"]["k_n"] if "fps" in e else 0.0
    if not model.rigid and np.any(model.K):
        aux, springs = _superstructure_springs(model, bodies, file)
        k_scale += model.lambda_k * float(np.max(np.abs(model.K)))
    return {"name": model.name, "source": str(model.source), "gravity_m_s2": model.gravity_m_s2,
            "dofs": dofs, "bodies": out_bodies, "aux_nodes": aux, "springs": springs,
            "bearings": bearings, "has_fps": bool(fps), "stiffness_scale_N_per_m": k_scale,
            "notes": notes}


def _superstructure_springs(model, bodies, file):
    """Auxiliary nodes and zeroLength springs of λk·K (+ a·K) for the script's DATA
    (:func:`condensed_springs`, keys as lists); x–y coupling is an InputError of ``file``."""
    try:
        aux, springs = condensed_springs(model, math.sqrt(bodies[0][3][2] / bodies[0][2]))
    except ValueError as e:
        raise InputError(file, "superstructure.stiffness_file", f"{e}; export with --rigid") from None
    return aux, [{**s, "i": list(s["i"]), "j": None if s["j"] is None else list(s["j"])} for s in springs]


def condensed_springs(model, L_m: float) -> tuple:
    """The exact zeroLength form of the condensed superstructure λk·K (+ C = a·K, a =
    ``model.damping_coefficient()``; module docstring): ``(aux, springs)``.

    ``aux``: [{"body": b, "offset": [dx, dy]}], auxiliary nodes rigidly linked to floor b at
    that plan offset (m) from its node: (0, L) carries x_b − L·θ_b, (L, 0) carries
    y_b + L·θ_b (with an rz DOF).  ``springs``: [{"i", "j", "dir", "E", "eta"}] between node
    keys ("b", b) (floor b's node) or ("a", k) (``aux[k]``), ``j`` None for the ground, in
    OpenSees direction 1 (x) or 2 (y), E = λk·k (N/m, negative allowed) and eta = a·k (N·s/m):
    the energy ½qᵀKq of each block (x and y) decomposed by :func:`spring_decomposition`.
    ``L_m``: the lever of the auxiliary nodes, m (√(I_z/m) of the base body).  ValueError if K
    has direct x–y entries (no exact form)."""
    K = np.asarray(model.K, float)
    dofs = list(model.dofs)
    nd = len(dofs)
    kind = [dofs[k % nd] for k in range(len(K))]
    body = [k // nd for k in range(len(K))]
    if "x" in dofs and "y" in dofs:
        ix = [k for k in range(len(K)) if kind[k] == "x"]
        iy = [k for k in range(len(K)) if kind[k] == "y"]
        if np.any(np.abs(K[np.ix_(ix, iy)]) > 1e-12 * np.max(np.abs(K))):
            raise ValueError("a condensed K with direct x–y coupling has no exact zeroLength spring form")
    L = float(L_m)
    PLAN = {"x": 1, "y": 2}
    aux = []  # {"body", "offset"}
    coords = {1: [], 2: []}  # per block: node keys ("b", i) or ("a", j)

    def coord(blk, key):
        if key not in coords[blk]:
            coords[blk].append(key)
        return coords[blk].index(key)

    aux_of = {}
    if "rz" in dofs:
        for bi in range(len(K) // nd):
            for blk, off, name in ((1, (0.0, L), "x"), (2, (L, 0.0), "y")):
                if name in dofs:
                    aux_of[(bi, blk)] = len(aux)
                    aux.append({"body": bi, "offset": list(off)})
    G = {1: {}, 2: {}}  # q index -> {coordinate: coefficient} per block
    for k in range(len(K)):
        bi = body[k]
        if kind[k] in PLAN:
            blk = PLAN[kind[k]]
            G[blk][k] = {coord(blk, ("b", bi)): 1.0}
        else:  # θ_b = (x_b − w_b)/L in the x block, (v_b − y_b)/L in the y block
            for blk, sgn in ((1, 1.0), (2, -1.0)):
                if (bi, blk) in aux_of:
                    G[blk][k] = {coord(blk, ("b", bi)): sgn / L, coord(blk, ("a", aux_of[(bi, blk)])): -sgn / L}
    rot_blk = 1 if "x" in dofs else 2
    lk, a = model.lambda_k, model.damping_coefficient()
    springs = []
    for blk in (1, 2):
        if not coords[blk]:
            continue
        A = np.zeros((len(coords[blk]),) * 2)
        for i, j in zip(*np.nonzero(K)):
            # a term lives in the block of its translation (θθ terms: rot_blk)
            bi = PLAN.get(kind[i]) if kind[i] != "rz" else (PLAN.get(kind[j]) if kind[j] != "rz" else rot_blk)
            if bi != blk:
                continue
            for ci, gi in G[blk][i].items():
                for cj, gj in G[blk][j].items():
                    A[ci, cj] += K[i, j] * gi * gj
        for i, j, k in spring_decomposition(0.5 * (A + A.T)):
            springs.append({"i": coords[blk][i], "j": None if j is None else coords[blk][j],
                            "dir": blk, "E": lk * k, "eta": a * k})
    return aux, springs


_TEMPLATE = r'''#!/usr/bin/env python3
"""OpenSeesPy model of @NAME@, exported by drakeiso from @SOURCE@.

Runs a push-and-release test and writes the base displacement history:

    python @SCRIPT@ [--release U0_M] [--direction DX,DY] [--duration T_S] [--dt DT_S] [--out CSV]

Output CSV columns: time_s, base_ux_m, base_uy_m, base_rz_rad (the node of the base body:
the base floor's centre of mass, or the common centre of mass of a rigid model).

What this model represents and approximates (drakeiso: the same building in Drake):
@HEADER@
Exported laws that differ from the drakeiso model:
@NOTES@
"""
import argparse
import sys

import numpy as np
import openseespy.opensees as ops

DATA = @DATA@
RELEASE_M = @RELEASE@
DIRECTION = @DIRECTION@
DURATION_S = @DURATION@
DT_S = @DT@
PUSH_STEPS = @PUSH_STEPS@
GROUND = 900000


def material(spec, tags):
    kind, args = spec
    tags[0] += 1
    tag = tags[0]
    if kind == "Parallel":
        inner = [material(s, tags) for s in args]
        ops.uniaxialMaterial("Parallel", tag, *inner)
    else:
        ops.uniaxialMaterial(kind, tag, *map(float, args))
    return tag


def build():
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    ops.node(GROUND, 0.0, 0.0, 0.0)
    ops.fix(GROUND, 1, 1, 1, 1, 1, 1)
    nodes = []
    for b, body in enumerate(DATA["bodies"]):
        ops.node(1 + b, *map(float, body["xyz"]))
        ops.mass(1 + b, *map(float, body["mass"]))
        ops.fix(1 + b, *body["fix"])
        nodes.append(1 + b)
    followers = []  # (node, body, plan arm m)
    aux = []
    for k, a in enumerate(DATA["aux_nodes"]):
        c = DATA["bodies"][a["body"]]["xyz"]
        n = 100000 + k
        ops.node(n, c[0] + a["offset"][0], c[1] + a["offset"][1], c[2])
        ops.rigidLink("beam", 1 + a["body"], n)
        followers.append((n, a["body"], a["offset"]))
        aux.append(n)
    tags = [0]
    ele = [0]

    def element(*args):
        ele[0] += 1
        ops.element(args[0], ele[0], *args[1:])
        return ele[0]

    def key_node(key):
        return 1 + key[1] if key[0] == "b" else aux[key[1]]

    for s in DATA["springs"]:
        tags[0] += 1
        ops.uniaxialMaterial("Elastic", tags[0], float(s["E"]), float(s["eta"]))
        j = GROUND if s["j"] is None else key_node(s["j"])
        element("zeroLength", j, key_node(s["i"]), "-mat", tags[0], "-dir", s["dir"])
    base = DATA["bodies"][0]["xyz"]
    zero = None
    for i, b in enumerate(DATA["bearings"]):
        x, y = b["xy"]
        bot, top = 200000 + i, 300000 + i
        ops.node(bot, x, y, 0.0)
        ops.fix(bot, 1, 1, 1, 1, 1, 1)
        ops.node(top, x, y, 0.0)
        ops.rigidLink("beam", 1, top)
        followers.append((top, 0, [x - base[0], y - base[1]]))
        if "fps" in b:
            p = b["fps"]
            if zero is None:
                tags[0] += 1
                zero = tags[0]
                ops.uniaxialMaterial("Elastic", zero, 0.0)
            tags[0] += 1
            axial = tags[0]
            ops.uniaxialMaterial("Elastic", axial, float(p["k_n"]), float(p["c_n"]))
            ops.frictionModel("Coulomb", 1 + i, float(p["mu"]))
            element("singleFPBearing", bot, top, 1 + i, float(p["R"]), float(p["k_init"]), "-P", axial,
                    "-T", zero, "-My", zero, "-Mz", zero, "-orient", 0, 0, 1, 1, 0, 0,
                    "-iter", 100, 1e-12 * float(p["mu"]) * float(p["W"]) + 1e-9)
            continue
        for spec in b["materials"]:
            mx = material(spec, tags)
            my = material(spec, tags)
            element("zeroLength", bot, top, "-mat", mx, my, "-dir", 1, 2)
    return nodes, followers


def analysis(kind, tol, steps=None):
    ops.wipeAnalysis()
    ops.constraints("Lagrange")
    ops.numberer("RCM")
    ops.system("UmfPack")
    ops.test("NormDispIncr", tol, 100)
    ops.algorithm("Newton")
    if kind == "Static":
        ops.integrator("LoadControl", 1.0 / steps)
    else:
        ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis(kind)


def unbalanced_acceleration(nodes, followers):
    """Accelerations (6 per floor node) of the element forces on the floors, with the forces
    on rigidly linked nodes carried to their floor node (plan components)."""
    masters = {n: b for b, n in enumerate(nodes)}
    link = {n: (b, arm) for n, b, arm in followers}
    F = {n: np.zeros(6) for n in nodes}
    for e in ops.getEleTags():
        ends = ops.eleNodes(e)
        f = np.asarray(ops.eleForce(e), float).reshape(len(ends), -1)
        for n, fn in zip(ends, f):
            on = -fn[:6]  # the element's force ON the node
            if n in masters:
                F[n] += on
            elif n in link:
                b, arm = link[n]
                F[nodes[b]][[0, 1, 5]] += [on[0], on[1], on[5] + arm[0] * on[1] - arm[1] * on[0]]
    acc = {}
    for n, body in zip(nodes, DATA["bodies"]):
        m = body["mass"]
        acc[n] = [F[n][k] / m[k] if (not body["fix"][k] and m[k] > 0) else 0.0 for k in range(6)]
    return acc


def run(release_m=RELEASE_M, direction=DIRECTION, duration_s=DURATION_S, dt_s=DT_S):
    """Release test; returns (time s, base [ux m, uy m, rz rad] (n, 3))."""
    nodes, followers = build()
    # NormDispIncr includes the Lagrange multipliers (forces): a tolerance above their round-off
    tol = max(1e-10, 1e-15 * abs(release_m) * DATA["stiffness_scale_N_per_m"])
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    if DATA["has_fps"]:  # gravity on the bearings first
        ops.timeSeries("Constant", 1)
        ops.pattern("Plain", 1, 1)
        for n, body in zip(nodes, DATA["bodies"]):
            ops.load(n, 0.0, 0.0, -body["mass"][0] * DATA["gravity_m_s2"], 0.0, 0.0, 0.0)
        analysis("Static", tol, 10)
        if ops.analyze(10) != 0:
            sys.exit("gravity step failed")
        ops.loadConst("-time", 0.0)
    # push: every floor node to u0·d, rotation held at 0
    ops.timeSeries("Linear", 2)
    ops.pattern("Plain", 2, 2)
    target = {1: release_m * d[0], 2: release_m * d[1], 6: 0.0}
    for n, body in zip(nodes, DATA["bodies"]):
        for k in (1, 2, 6):
            if not body["fix"][k - 1]:
                ops.sp(n, k, float(target[k]))
    analysis("Static", tol, PUSH_STEPS)
    if ops.analyze(PUSH_STEPS) != 0:
        sys.exit("push failed")
    ops.remove("loadPattern", 2)
    ops.loadConst("-time", 0.0)
    ops.setTime(0.0)
    acc = unbalanced_acceleration(nodes, followers)
    for n, a in acc.items():
        for k in (1, 2, 6):
            ops.setNodeAccel(n, k, float(a[k - 1]), "-commit")
    for n, b, arm in followers:
        a = acc[1 + b]
        for k, val in zip((1, 2, 6), (a[0] - a[5] * arm[1], a[1] + a[5] * arm[0], a[5])):
            ops.setNodeAccel(n, k, float(val), "-commit")
    analysis("Transient", tol)
    n_steps = int(round(duration_s / dt_s))
    t = np.zeros(n_steps + 1)
    u = np.zeros((n_steps + 1, 3))
    u0 = ops.nodeDisp(1)
    u[0] = u0[0], u0[1], u0[5]
    for i in range(1, n_steps + 1):
        if ops.analyze(1, dt_s) != 0:
            sys.exit(f"transient failed at t = {i * dt_s:g} s")
        ui = ops.nodeDisp(1)
        t[i] = ops.getTime()
        u[i] = ui[0], ui[1], ui[5]
    return t, u


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--release", type=float, default=RELEASE_M, help="release amplitude u0, m")
    p.add_argument("--direction", default=",".join(map(str, DIRECTION)), help="plan direction DX,DY")
    p.add_argument("--duration", type=float, default=DURATION_S, help="duration, s")
    p.add_argument("--dt", type=float, default=DT_S, help="time step, s")
    p.add_argument("--out", default="base_displacement.csv", help="output CSV")
    a = p.parse_args(argv)
    if not (a.dt > 0 and a.duration > 0):
        sys.exit("--dt and --duration must be > 0")
    direction = [float(v) for v in a.direction.split(",")]
    ops.logFile("opensees.log", "-noEcho")
    t, u = run(a.release, direction, a.duration, a.dt)
    np.savetxt(a.out, np.column_stack([t, u]), delimiter=",", header="time_s,base_ux_m,base_uy_m,base_rz_rad",
               comments="", fmt="%.12g")
    peak = float(np.max(np.hypot(u[:, 0], u[:, 1])))
    print(f"{DATA['name']}: release {a.release:g} m, {a.duration:g} s: peak |base displacement| "
          f"{peak:.6g} m, final ({u[-1, 0]:.6g}, {u[-1, 1]:.6g}) m; history in {a.out}")


if __name__ == "__main__":
    main()
'''


def _header_lines() -> str:
    doc = __doc__
    start = doc.index("* **Floors**")
    lines = doc[start:].rstrip().splitlines()
    return "\n".join("  " + ln.strip() if not ln.startswith("*") else ln for ln in lines)


def export_script(model, script_name: str = "model.py", release_m: float = 0.1,
                  direction=(1.0, 0.0), duration_s: float = 10.0, dt_s: float = SCRIPT_DT_S) -> str:
    """The text of the OpenSeesPy script of ``model`` (see the module docstring); the
    release amplitude (m), direction, duration (s) and step (s) are the script's defaults."""
    data = export_data(model)
    notes = "\n".join(f"  - {n}" for n in data["notes"]) or "  - none"
    fields = {"@NAME@": repr(model.name), "@SOURCE@": str(model.source), "@SCRIPT@": script_name,
              "@HEADER@": _header_lines(), "@NOTES@": notes,
              "@DATA@": pprint.pformat(_plain(data), width=100, sort_dicts=False),
              "@RELEASE@": repr(float(release_m)), "@DIRECTION@": repr([float(v) for v in direction]),
              "@DURATION@": repr(float(duration_s)), "@DT@": repr(float(dt_s)),
              "@PUSH_STEPS@": repr(PUSH_STEPS)}
    text = _TEMPLATE
    for key, value in fields.items():
        text = text.replace(key, value)
    return text


def _plain(obj):
    """numpy scalars and arrays as Python floats and lists (for a literal in the script)."""
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_plain(v) for v in obj.tolist()]
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    return obj

"""The model ladder: the baseline a diagnosis starts from, one extension per effect, and
one removal per documented effect.

Two baselines (DiagnoseOptions.baseline):

* ``documented`` (default): the model exactly as the file documents it — superstructure
  (rigid or flexible), hysteresis law (BHM/THM), friction (sliders, FPS μ, μ(v)),
  pendulum kinematics (SDM/LDM), eccentricity, viscous damping, sensors.  Calibrated, i.e.
  fitted because the values are uncertain but the physics is not missing
  (:func:`documented_calibration`): for a lumped device its slopes (f0, f1, f2 or k0, k1,
  k2, absolute, f within 0.6–1.6× and k within RUBBER_SCALE_BOUNDS of the documented
  value), u_y (log, 0.2–5×) and viscous damping ratio ζ (log, 0.2–5×); for a bearing
  layout, per bearing group (drakeiso.io.model_file.bearing_groups) one factor per
  documented branch of the rubber bearings (``k0_scale``, ``k1_scale``, ``k2_scale``, log
  within RUBBER_SCALE_BOUNDS), one on their yield displacements (``u_y_scale``, log
  0.2–5), one on the documented viscous coefficients (``c_scale``, log 0.2–5) and the
  pendulum radius of the FPS bearings (``R``, log 0.5–2×, a factor ``R_scale`` when the
  group documents different radii).  Factors are ``*`` paths: the documented
  bearing-to-bearing ratios of a group are kept.  Friction levels, u_B and the
  superstructure's λk, λc stay as documented (an effect, not a calibration).
* ``stripped``: the simplest model consistent with the model file — rigid
  superstructure, bilinear hysteresis (BHM) for rubber, SDM for pendulum bearings, no
  friction, no eccentricity, sensors exactly as documented.  Fitted: the hysteresis
  (u_y, f0/k0, f1/k1; or the pendulum radius R).  On a bearing layout: u_y tied over the
  rubber bearings, and per bearing group factors ``k0_scale``, ``k1_scale`` on their
  documented k0, k1 (``*`` paths, RUBBER_SCALE_BOUNDS).

Both fit one release amplitude u0 per test; the channel offsets are the mean removed from
every residual (drakeiso.diagnose.problem.Residuals: an offset fitted in closed form).

Each :class:`Removal` takes one documented effect out of a rung (friction → none, THM →
BHM, LDM → SDM, eccentricity → 0, flexible → rigid, μ(v) → Coulomb) with the coordinates
that belong to it; drakeiso.diagnose.core accepts it by its removal rule.

Each :class:`Extension` adds the physics of one effect of the vocabulary (docs/diagnosis.md) to
a rung and declares the new coordinates with bounds and a starting value.  Readings that
are ours (documented here because the papers do not fix them):

* ``superstructure_flexibility``: the model file's condensed stiffness, free λk and λc (log,
  1e-3–0.2 s), C as the file's damping_convention says.  λk starts where the first
  superstructure mode of the isolated model matches the measured post-release burst
  (frequencies scale with √λk) and is searched within 0.6–1.6× that value (0.05–3 without a
  burst).
* ``torsion``: a stiffness eccentricity e of the isolation system perpendicular to the
  release direction (m, ±15 % of the sensor plan extent): the lumped device's
  eccentricity_m, plus the torsional radius ρ when the file gives none; for bearing
  layouts every bearing's plan position shifted by e (``+`` path), which the batched
  problem applies per candidate through the banks' arms (set_arms), while the centres of
  mass and sensors stay where the file puts them.
* ``coulomb_friction``: CCFM slider friction F = k0·u_d0 (u_d0 log 0.3–30 mm), or the FPS
  friction coefficient μ of all pendulum bearings (log 0.005–0.3).  Sliders of a bearing
  layout (friction-law bearings, which the stripped baseline leaves out) come back with their
  documented laws times one friction scale per bearing group (``friction_scale``, log
  0.1–10, a ``*`` path: the documented slider-to-slider ratios are kept); a group
  documented frictionless gets one friction force per slider ``F_slider`` (N, equal over
  the group; start 0.3 % of the layout's rubber k0 in total, or 3 % of the weight, log
  0.1–10×).  Their stick stiffness, the model's default where the file gives none, is written
  out and follows the force (scaled with ``friction_scale``; with ``F_slider`` through a
  ``^`` path, as the default, proportional to the force, would), and gets one
  ``k_stick_scale`` per group, as in the documented baseline (its fit starts from
  STICK_SCAN and is line-scanned), so the factor is relative to the default at the fitted
  force, not at the start.  Each group of two or more sliders spread across the releases
  also gets one shift ``F_centre_<a>`` (m) of its centre of friction, which keeps its total
  force (_friction_centre).
* ``velocity_dependent_friction``: friction μ(v) = μ_fast − (μ_fast − μ_slow)·e^(−|v|/v_ref)
  (drakeiso.bearings.friction / fps); refines ``coulomb_friction``.  On layout sliders one
  slow-to-fast ratio ρ and one v_ref for all of them (a property of the sliding
  material), the levels per group as above.
* ``trilinear_hysteresis``: BHM → THM with free u_B and f2 (k2).  For the rubber bearings of
  a layout, per bearing group one u_B (m, tied) and one ratio k2/k1 (``k2_ratio``, a
  ``*`` path on k2 = k1·(1 − 1e-9) in the spec), so each bearing keeps its documented k1.

Bearing groups are the model file's (drakeiso.io.model_file.bearing_groups: the
``group`` of each bearing, by default the name of its law); ``Context.effect_groups`` can
restrict an effect to one coefficient per listed group plus one for the rest (unknown
groups are an InputError).  With one group the coordinate has the plain name
(``friction_scale``), with several ``friction_scale[<group>]``.
* ``large_deformation``: SDM → LDM for every pendulum bearing (no new coordinate).
* ``sensor_orientation``: the angle φ of ONE channel's sensitive axis in the plan relative
  to its metadata (a flip is φ = π, a swapped axis ±π/2); the channel is the one whose
  residual tracks its own or its perpendicular prediction best (evidence).
"""
from __future__ import annotations

import copy
import dataclasses as dc
import math
import typing

import numpy as np

from drakeiso.diagnose.problem import ORIENTATION, RELEASE_RAMP_MAX_S, RELEASE_RAMP_PATH, Rung
from drakeiso.errors import InputError
from drakeiso.identify.params import TEST_U0_PATH, Parameter
from drakeiso.io.model_file import (FrictionSpec, HysteresisSpec, bearing_groups, group_bearings, model_from_spec,
                                    resolve_friction)

EFFECTS = ("none", "superstructure_flexibility", "torsion", "coulomb_friction", "trilinear_hysteresis",
           "large_deformation", "velocity_dependent_friction", "sensor_orientation")


def P(name, path, lower, upper, initial, log=False, test=None) -> Parameter:
    lo, hi = float(lower), float(upper)
    init = min(max(float(initial), lo + 1e-9 * (hi - lo)), hi - 1e-9 * (hi - lo))
    return Parameter(name, path, lo, hi, log, test, init)


def _fps_indices(spec):
    return [i for i, b in enumerate(spec.isolation.bearings) if b.fps is not None]


def _tied(spec, idx, field):
    return ";".join(f"isolation.bearings[{i}].{field}" for i in idx)


def _bearing_name(b, i) -> str:
    """A bearing's name as the model resolves it (unnamed: ``bearing<i>``)."""
    return b.name or f"bearing{i}"


def _is_slider(b) -> bool:
    """A bearing with a slider friction law (not a pendulum bearing)."""
    return b.friction is not None and b.fps is None and b.tfp is None


def _is_rubber(b) -> bool:
    """A bearing with a BHM/THM rubber hysteresis."""
    return b.hysteresis is not None and b.hysteresis.model.strip().lower() in ("bhm", "bilinear", "thm", "trilinear")


@dc.dataclass
class Context:
    """What the extensions need to know about the building and the tests."""

    file_spec: object  # the model file's ModelSpec, untouched
    tests: list  # TestData
    release_direction: np.ndarray  # dominant plan direction of the releases (unit)
    plan_extent_m: float  # largest plan distance between sensors, m
    max_u0_m: float
    model_path: object = None
    effect_groups: dict = dc.field(default_factory=dict)
    """effect -> names of the bearing groups (drakeiso.io.model_file.bearing_groups) that
    get their own coefficient; the other bearings the effect acts on share one.  An effect
    not listed: one coefficient per group."""

    def partition(self, effect: str, select) -> list:
        """[(label, model-file bearing indices)] of the bearings ``select`` (BearingSpec ->
        bool) picks, one entry per coefficient of ``effect`` (see ``effect_groups``)."""
        bs = self.file_spec.isolation.bearings
        groups = [(g, [i for i in idx if select(bs[i])]) for g, idx in bearing_groups(self.file_spec).items()]
        groups = [(g, idx) for g, idx in groups if idx]
        chosen = self.effect_groups.get(effect)
        if chosen is None:
            return groups
        own = [(g, idx) for g, idx in groups if g in chosen]
        rest = sorted(i for g, idx in groups if g not in chosen for i in idx)
        return own + ([("others" if own else "all", rest)] if rest else [])

    def check_effect_groups(self) -> None:
        """Every effect and group named in ``effect_groups`` exists (InputError otherwise)."""
        file = self.model_path or self.file_spec.name
        for effect, names in self.effect_groups.items():
            if effect not in EFFECTS:
                raise InputError(file, f"effect_groups.{effect}", f"unknown effect (effects: {', '.join(EFFECTS)})")
            for k, g in enumerate(names):
                group_bearings(self.file_spec, g, file, f"effect_groups.{effect}[{k}]")

    @staticmethod
    def of(file_spec, dataset, model_path=None, effect_groups=None):
        d = np.zeros(2)
        for t in dataset.tests:
            if t.direction is not None:
                d += np.abs(np.asarray(t.direction, float)[:2]) * (t.initial_displacement_m or 1.0)
        d = d / np.linalg.norm(d) if np.linalg.norm(d) > 0 else np.array([1.0, 0.0])
        pos = np.array([s.position_m for s in file_spec.sensors]) if file_spec.sensors else np.zeros((1, 2))
        ext = float(np.max(np.ptp(pos, axis=0))) if len(pos) > 1 else 10.0
        u0 = [t.initial_displacement_m for t in dataset.tests if t.initial_displacement_m]
        ctx = Context(file_spec, list(dataset.tests), d, max(ext, 1.0), max(u0) if u0 else 0.1, model_path,
                      dict(effect_groups or {}))
        ctx.check_effect_groups()
        return ctx


U0_RANGE = (0.5, 1.6)
"""Bounds of a release amplitude without a stated tolerance, × the test's reading."""


def _u0_params(ctx):
    """One release amplitude u0 (m) per release test, starting at the reading u_r: within
    u_r ± the reading's tolerance where the dataset states one
    (``initial_displacement_tolerance``), else over :data:`U0_RANGE` × u_r.  The tolerance
    is the one datum that tells a trilinear branch from a bilinear release at a smaller
    amplitude (Extension ``trilinear_hysteresis``, docs/diagnosis.md)."""
    out = []
    for t in ctx.tests:
        if t.kind != "release":
            continue
        u = t.initial_displacement_m or 0.1
        lo, hi = U0_RANGE[0] * u, U0_RANGE[1] * u
        tol = getattr(t, "initial_displacement_tolerance_m", None)
        if tol and t.initial_displacement_m:
            lo, hi = max(lo, u - tol), min(hi, u + tol)
        out.append(P(f"u0[{t.name}]", TEST_U0_PATH, lo, hi, u, test=t.name))
    return out


def _lumped_hyst_paths(h: HysteresisSpec):
    """(attribute, is_frequency) per slope i = 0, 1, 2 of a lumped hysteresis spec."""
    return [(f"f{i}_Hz", True) if getattr(h, f"f{i}_Hz") else (f"k{i}_N_per_m", False) for i in range(3)]


BASELINES = ("documented", "stripped")
"""The baselines a diagnosis can start from (module docstring; DiagnoseOptions.baseline)."""


def baseline(file_spec, ctx: Context, kind: str = "documented") -> Rung:
    """The rung a diagnosis starts from: the model as documented and calibrated, or the
    stripped one (module docstring)."""
    if kind == "documented":
        return documented_baseline(file_spec, ctx)
    if kind == "stripped":
        return stripped_baseline(file_spec, ctx)
    raise InputError(ctx.model_path or file_spec.name, "baseline", f"unknown baseline {str(kind)[:40]!r} "
                     f"(one of {', '.join(BASELINES)})")


def stripped_baseline(file_spec, ctx: Context) -> Rung:
    """The simplest rung consistent with the model file (module docstring)."""
    spec = copy.deepcopy(file_spec)
    spec.superstructure.model = "rigid"
    iso = spec.isolation
    params = []
    if iso.lumped is not None:
        L = iso.lumped
        L.friction = None
        L.eccentricity_m = [0.0, 0.0]
        h = L.hysteresis
        if h is None:
            raise InputError(spec.name, "isolation.lumped.hysteresis", "diagnosis needs a rubber-bearing "
                             "hysteresis in the lumped device")
        (a0, f0), (a1, _), _ = _lumped_hyst_paths(h)
        k0 = getattr(h, a0)
        if h.model.lower() == "linear":
            setattr(h, a1, k0 * (0.8 if f0 else 0.64))
            h.u_y_m = h.u_y_m or 0.01
        k1 = getattr(h, a1) or k0 * (0.8 if f0 else 0.64)
        setattr(h, a1, k1)
        h.model = "BHM"
        for a in ("f2_Hz", "k2_N_per_m"):
            setattr(h, a, 0.0)
        h.u_B_m = 0.0
        base = "isolation.lumped.hysteresis."
        span = (0.6, 1.6) if f0 else (0.36, 2.6)
        params += [P("u_y", base + "u_y_m", 0.2 * h.u_y_m, 5 * h.u_y_m, h.u_y_m, log=True),
                   P(a0.split("_")[0], base + a0, span[0] * k0, span[1] * k0, k0),
                   P(a1.split("_")[0], base + a1, span[0] * k1, span[1] * k1, k1)]
    else:
        keep = []
        for i, b in enumerate(iso.bearings):
            b.name = _bearing_name(b, i)  # extensions find the model file's bearings by name
            b.friction = None
            if b.hysteresis is not None:
                if b.hysteresis.model.upper() == "THM":
                    b.hysteresis.model = "BHM"
                    b.hysteresis.k2_N_per_m = 0.0
                    b.hysteresis.u_B_m = 0.0
            if b.fps is not None:
                b.fps.model = "SDM"
                b.fps.mu = 0.0
                b.fps.mu_slow = -1.0
            if b.hysteresis or b.fps or b.viscous_N_s_per_m:
                keep.append(b)
        iso.bearings = keep
        fps = _fps_indices(spec)
        if fps:
            R = iso.bearings[fps[0]].fps.radius_m
            params.append(P("R", _tied(spec, fps, "fps.radius_m"), 0.5 * R, 2.0 * R, R, log=True))
        hyst = [i for i, b in enumerate(iso.bearings) if b.hysteresis is not None]
        if hyst:
            params.append(P("u_y", _tied(spec, hyst, "hysteresis.u_y_m"), 0.2 * iso.bearings[hyst[0]].hysteresis.u_y_m,
                            5 * iso.bearings[hyst[0]].hysteresis.u_y_m, iso.bearings[hyst[0]].hysteresis.u_y_m, log=True))
        params += _rubber_scales(spec, ctx)
    params += _u0_params(ctx)
    return Rung(spec, params, np.array([p.initial for p in params]), (), "rigid superstructure, "
                + ("bilinear (BHM) isolation" if iso.lumped is not None else "SDM pendulum / BHM bearings")
                + ", no friction, no eccentricity")


def documented_baseline(file_spec, ctx: Context) -> Rung:
    """The model as the file documents it, with the coordinates of
    :func:`documented_calibration` and one u0 per test (module docstring)."""
    spec = copy.deepcopy(file_spec)
    for i, b in enumerate(spec.isolation.bearings):
        b.name = _bearing_name(b, i)  # extensions and removals find the file's bearings by name
    _write_default_stick(spec, ctx)
    params = documented_calibration(spec, ctx) + _u0_params(ctx) + [_release_ramp()]
    return Rung(spec, params, np.array([p.initial for p in params]), (), "the model as documented, calibrated")


def _write_default_stick(spec, ctx: Context) -> None:
    """The model's default stick stiffness (N/m) written into every slider of ``spec`` with
    friction and none given, so that a ``k_stick_scale`` factor can move it."""
    for i, b in enumerate(spec.isolation.bearings):
        if _is_slider(b) and not b.friction.stick_stiffness_N_per_m and friction_level(b.friction) > 0:
            law = resolve_friction(ctx.model_path or spec.name, f"isolation.bearings[{i}].friction", b.friction,
                                   b.hysteresis.k0_N_per_m if b.hysteresis is not None else None)
            b.friction.stick_stiffness_N_per_m = law.k_stick_N_per_m


def _release_ramp() -> Parameter:
    """The release's duration T_r (s, 0–RELEASE_RAMP_MAX_S, one for all tests: the test
    rig's), simulated as the jack force falling linearly over T_r
    (drakeiso.simulate.Excitation.release_ramp_s)."""
    return P("release_ramp_s", RELEASE_RAMP_PATH, 0.0, RELEASE_RAMP_MAX_S, 0.0)


def documented_calibration(spec, ctx: Context) -> list:
    """Coordinates of the values a documented model is calibrated in (module docstring):
    a lumped device's slopes, u_y and ζ; a layout's per-group factors on the rubber
    branches, yield displacements and viscous coefficients, and its pendulum radii."""
    if spec.isolation.lumped is not None:
        return _lumped_calibration(spec.isolation.lumped)
    return (_rubber_scales(spec, ctx, documented=True) + _centre_shifts(spec, ctx) + _viscous_scales(spec, ctx)
            + _stick_scales(spec, ctx) + _fps_radii(spec, ctx))


NOMINAL_TOLERANCE = 0.10
"""Relative error of a bearing's documented stiffness that the calibration allows for
(-): each bearing's k0, k1 within ±NOMINAL_TOLERANCE of its documented value, drawn
independently (uniform), as a manufacturer's tolerance reads.  It bounds
:func:`_centre_shifts`."""

CENTRE_SHIFT_SIGMAS = 3.0
"""Bound of a centre-of-stiffness shift in standard deviations of the shift that
independent uniform errors within NOMINAL_TOLERANCE give (-)."""


def _centre_shifts(spec, ctx) -> list:
    """Per rubber group (≥ 2 bearings spread across the releases) one shift ``k0_centre_<a>``
    and one ``k1_centre_<a>`` (m) of the centre of its k0 and k1 along the plan axis a perpendicular
    to the releases, keeping Σk: bearing i's k is multiplied by 1 + e·w_i with
    w_i = (a_i − ā)·Σk/Σk_j(a_j − ā)² (1/m), ā = Σk_i a_i/Σk the documented centre, so that
    the centre moves by exactly e and Σk_i w_i = 0.  Why: bearings documented a few per
    cent off, each by its own error, move the layout's centre of stiffness, and the
    release then turns the building; group scales alone cannot follow that.  Bounds:
    |e| ≤ CENTRE_SHIFT_SIGMAS·(NOMINAL_TOLERANCE/√3)·√(Σk_i²(a_i − ā)²)/Σk (the spread of
    the shift under the documented tolerance) and 1 + e·w_i ≥ 0.1.  The k1 shift carries
    the k2 of BHM bearings with it, unused (0) until the trilinear extension writes k2 = ρ·k1
    into them, so that their k2/k1 stays ρ bearing by bearing.  Without it a trilinear truth
    of a frame3 layout (u_B = 0.060 m, ρ = 0.70) fitted from the truth ended at NRMSE 0.101
    against the bilinear baseline's 0.099: past u_B the k2 kept the documented centre while
    k1's had moved 0.25 m."""
    d = ctx.release_direction
    a = int(np.argmax(np.abs([-d[1], d[0]])))  # plan axis across the releases
    bs = spec.isolation.bearings
    parts = ctx.partition("none", _is_rubber)
    out = []
    for label, idx in parts:
        js = [j for j in (_rung_index(spec, ctx, i) for i in idx) if j is not None]
        pos = np.array([bs[j].position_m[a] for j in js], float)
        if len(js) < 2 or np.ptp(pos) <= 1e-9 * max(1.0, float(np.max(np.abs(pos)))):
            continue
        for q in ("k0", "k1"):
            k = np.array([getattr(bs[j].hysteresis, f"{q}_N_per_m") for j in js], float)
            if not np.all(k > 0):
                continue
            w, bound = _centre_weights(k, pos, NOMINAL_TOLERANCE)
            fields = [f"isolation.bearings[{j}].hysteresis.{q}_N_per_m@{float(wi)!r}" for j, wi in zip(js, w)]
            if q == "k1":
                fields += [f"isolation.bearings[{j}].hysteresis.k2_N_per_m@{float(wi)!r}" for j, wi in zip(js, w)
                           if not _thm_bearing(bs[j])]
            out.append(P(f"{q}_centre_{'xy'[a]}" + _label(parts, label), "~" + ";".join(fields), -bound, bound, 0.0))
    return out


def _centre_weights(k, pos, tolerance: float) -> tuple:
    """Weights w_i (1/m) and bound (m) of a shift e of the centre of the values ``k`` at the
    plan coordinates ``pos`` (m), keeping Σk: k_i·(1 + e·w_i), w_i = (a_i − ā)·Σk/Σk_j(a_j −
    ā)², ā = Σk_i a_i/Σk; |e| ≤ CENTRE_SHIFT_SIGMAS·(tolerance/√3)·√(Σk_i²(a_i − ā)²)/Σk
    (independent uniform errors within ±tolerance) and 1 + e·w_i ≥ 0.1
    (:func:`_centre_shifts`)."""
    k, pos = np.asarray(k, float), np.asarray(pos, float)
    arm = pos - float(np.sum(k * pos) / np.sum(k))
    w = arm * np.sum(k) / np.sum(k * arm ** 2)
    bound = min(CENTRE_SHIFT_SIGMAS * tolerance / math.sqrt(3.0) * math.sqrt(float(np.sum((k * arm) ** 2)))
                / float(np.sum(k)), 0.9 / float(np.max(np.abs(w))))
    return w, bound


FRICTION_TOLERANCE = 0.25
"""Slider-to-slider scatter of the friction force within a group that the Coulomb
candidate allows for (-): each slider's force within ±FRICTION_TOLERANCE of the group's
level, independently (uniform).  PTFE-type sliding materials of one batch differ in their
friction coefficient by tens of per cent (contact pressure, temperature, lubrication); a
group documented frictionless documents no level at all.  It bounds the friction-centre
shift ``F_centre_<a>`` (:func:`_friction_centre`)."""


def _friction_centre(spec, ctx, js, label) -> list:
    """One shift ``F_centre_<a>`` (m) of the centre of friction of the restored sliders ``js``
    of one group along the plan axis a across the releases: each slider's law (force, slope
    and stick stiffness: _friction_fields) times 1 + e·w_i (:func:`_centre_weights`, bound
    from FRICTION_TOLERANCE), keeping the group's total force.  Why: sliders that differ in
    friction put a moment Σ(a_i − ā)·F_i about the centre into a release along the other
    axis, which one level per group cannot give.  None for fewer than two sliders spread
    along a, or a slider without a constant force term (friction_force_N, N)."""
    d = ctx.release_direction
    a = int(np.argmax(np.abs([-d[1], d[0]])))
    bs = spec.isolation.bearings
    pos = np.array([bs[j].position_m[a] for j in js], float)
    F = np.array([bs[j].friction.friction_force_N for j in js], float)
    if len(js) < 2 or not np.all(F > 0) or np.ptp(pos) <= 1e-9 * max(1.0, float(np.max(np.abs(pos)))):
        return []
    w, bound = _centre_weights(F, pos, FRICTION_TOLERANCE)
    fields = [f"isolation.bearings[{j}].friction.{n}@{float(wi)!r}" for j, wi in zip(js, w)
              for n in _friction_fields(bs[j].friction)]
    return [P(f"F_centre_{'xy'[a]}" + label, "~" + ";".join(fields), -bound, bound, 0.0)]


def _thm_bearing(b) -> bool:
    return b.hysteresis.model.strip().lower() in ("thm", "trilinear")


STICK_SCALE_BOUNDS = (0.03, 30.0)
"""Bounds of a slider group's stick-stiffness factor (-).  The stick stiffness is a
modelling choice more than a documented value: OpenSees's flat sliders default to
1000 × a reference stiffness, drakeiso's to 1000·F/(0.1 m) (drakeiso.io.model_file), and on
the four-diaphragm building of scripts/bench_diagnose_building.py the two differ by 14×."""


STICK_SCAN = (0.1, 0.3, 1.0, 3.0, 10.0, 30.0)
"""Starting values of the stick-stiffness factors of a baseline fit (-, all groups alike).
The objective is multi-modal in them: the sliders' stick–slip transients ring at the stick
frequency, and a start off by a few times locks onto another phase.  Measured on two 8 s
OpenSees releases of scripts/bench_diagnose_building.py's building (OpenSees's stick
stiffness 14.2× the model's default): LM from factor 1 ended at 4.0 with the residual
1.58× the noise power (base channels 28×); from 14.2 at 1.14× (every channel ≤ 3×)."""

BASELINE_POLISH = 3
"""Starts of the scan that get two LM iterations before the best is continued."""


def stick_coordinates(rung: Rung) -> list:
    """Indices of the rung's ``k_stick_scale`` coordinates (line-scanned after the baseline
    fit: drakeiso.diagnose.problem.Fitter._line_scan)."""
    return [i for i, p in enumerate(rung.params) if _matches(p.name, "k_stick_scale*")]


def stick_starts(rung: Rung, bases, idx) -> list:
    """Each base vector with the stick-stiffness factors ``idx`` set to each of STICK_SCAN
    (within their bounds)."""
    out = []
    for b in bases:
        for f in STICK_SCAN:
            v = np.array(b, float)
            for i in idx:
                v[i] = min(max(f, rung.params[i].lower), rung.params[i].upper)
            out.append(v)
    return out


def baseline_starts(rung: Rung) -> list | None:
    """Starting vectors of a baseline fit: the rung's values with every ``k_stick_scale``
    set to each of STICK_SCAN (None when the rung has no stick-stiffness coordinate)."""
    idx = stick_coordinates(rung)
    return stick_starts(rung, [rung.values], idx) if idx else None


def _stick_scales(spec, ctx) -> list:
    """Per slider group one factor ``k_stick_scale`` (log within STICK_SCALE_BOUNDS) on the
    stick stiffnesses (N/m) of its sliders with friction; documented ratios kept."""
    parts = ctx.partition("none", _is_slider)
    out = []
    for label, idx in parts:
        js = [j for j in (_rung_index(spec, ctx, i) for i in idx) if j is not None
              and friction_level(spec.isolation.bearings[j].friction) > 0
              and spec.isolation.bearings[j].friction.stick_stiffness_N_per_m > 0]
        if js:
            out.append(P("k_stick_scale" + _label(parts, label),
                         "*" + _tied(spec, js, "friction.stick_stiffness_N_per_m"), *STICK_SCALE_BOUNDS, 1.0, log=True))
    return out


def _lumped_calibration(L) -> list:
    """A lumped device's documented slopes (f_i within 0.6–1.6×, k_i within
    RUBBER_SCALE_BOUNDS of the documented value), u_y (log 0.2–5×) and viscous damping
    ratio ζ (log 0.2–5×); zero (undocumented) values are not calibrated."""
    out = []
    base = "isolation.lumped."
    h = L.hysteresis
    if h is not None:
        m = h.model.strip().lower()
        n = 1 if m == "linear" else 3 if m in ("thm", "trilinear") else 2
        for a, freq in _lumped_hyst_paths(h)[:n]:
            v = getattr(h, a)
            if v:
                lo, hi = (0.6, 1.6) if freq else RUBBER_SCALE_BOUNDS
                out.append(P(a.split("_")[0], base + "hysteresis." + a, lo * v, hi * v, v))
        if h.u_y_m and m != "linear":
            out.append(P("u_y", base + "hysteresis.u_y_m", 0.2 * h.u_y_m, 5 * h.u_y_m, h.u_y_m, log=True))
    if L.viscous_damping_ratio:
        z = L.viscous_damping_ratio
        out.append(P("zeta", base + "viscous_damping_ratio", 0.2 * z, 5 * z, z, log=True))
    return out


def _viscous_scales(spec, ctx) -> list:
    """Per bearing group one factor ``c_scale`` (log 0.2–5) on the documented viscous
    coefficients viscous_N_s_per_m (N·s/m) of its bearings."""
    parts = ctx.partition("none", lambda b: b.viscous_N_s_per_m > 0)
    out = []
    for label, idx in parts:
        js = [j for j in (_rung_index(spec, ctx, i) for i in idx) if j is not None]
        if js:
            out.append(P("c_scale" + _label(parts, label), "*" + _tied(spec, js, "viscous_N_s_per_m"), 0.2, 5.0, 1.0,
                         log=True))
    return out


def _fps_radii(spec, ctx) -> list:
    """Per bearing group the pendulum radius of its FPS bearings (m, log 0.5–2× the
    documented one; a factor ``R_scale`` when the group documents different radii)."""
    parts = ctx.partition("none", lambda b: b.fps is not None)
    out = []
    for label, idx in parts:
        js = [j for j in (_rung_index(spec, ctx, i) for i in idx) if j is not None]
        if not js:
            continue
        R = [spec.isolation.bearings[j].fps.radius_m for j in js]
        sfx = _label(parts, label)
        if max(R) - min(R) <= 1e-12 * max(R):
            out.append(P("R" + sfx, _tied(spec, js, "fps.radius_m"), 0.5 * R[0], 2.0 * R[0], R[0], log=True))
        else:
            out.append(P("R_scale" + sfx, "*" + _tied(spec, js, "fps.radius_m"), 0.5, 2.0, 1.0, log=True))
    return out


def _matches(name: str, pattern: str) -> bool:
    """Whether a coordinate name matches ``a|b*|…`` (``*``: any name starting so)."""
    return any(name == q or (q.endswith("*") and name.startswith(q[:-1])) for q in pattern.split("|"))


RUBBER_SCALE_BOUNDS = (0.36, 2.6)
"""Bounds of a layout's rubber stiffness scales (-): the lumped device's f0, f1 span
0.6–1.6 in frequency, i.e. 0.36–2.6 in stiffness."""


def _rubber_scales(spec, ctx, documented: bool = False) -> list:
    """Stiffness coordinates of a layout's BHM/THM rubber bearings: per bearing group one
    factor on k0 and one on k1 (and on the k2 of BHM bearings, so that a later k2/k1 ratio
    stays a ratio), log within RUBBER_SCALE_BOUNDS; the documented bearing-to-bearing ratios
    are kept.  ``documented``: also one factor on the k2 of the group's THM bearings
    (``k2_scale``) and one on their yield displacements (``u_y_scale``, log 0.2–5)."""
    parts = ctx.partition("none", _is_rubber)
    out = []
    bs = spec.isolation.bearings
    for label, idx in parts:
        js = [j for j in (_rung_index(spec, ctx, i) for i in idx) if j is not None]
        if not js:
            continue
        sfx = _label(parts, label)
        thm = [j for j in js if bs[j].hysteresis.model.strip().lower() in ("thm", "trilinear")] if documented else []
        bhm = [j for j in js if j not in thm]
        k1 = _tied(spec, js, "hysteresis.k1_N_per_m") + (";" + _tied(spec, bhm, "hysteresis.k2_N_per_m") if bhm else "")
        k0 = _tied(spec, js, "hysteresis.k0_N_per_m")
        out += [P("k0_scale" + sfx, "*" + k0, *RUBBER_SCALE_BOUNDS, 1.0, log=True),
                P("k1_scale" + sfx, "*" + k1, *RUBBER_SCALE_BOUNDS, 1.0, log=True)]
        if thm:
            out.append(P("k2_scale" + sfx, "*" + _tied(spec, thm, "hysteresis.k2_N_per_m"), *RUBBER_SCALE_BOUNDS, 1.0,
                         log=True))
        uy = [j for j in js if bs[j].hysteresis.u_y_m] if documented else []
        if uy:
            out.append(P("u_y_scale" + sfx, "*" + _tied(spec, uy, "hysteresis.u_y_m"), 0.2, 5.0, 1.0, log=True))
    return out


# ----------------------------------------------------------------------------------------
@dc.dataclass
class Extension:
    """Adds one effect's physics to a rung; ``refines``: the simpler effect it contains."""

    effect: str
    text: str
    refines: str = ""
    scan: tuple = ()
    """(parameter, relative factors of its start) tried as starting points in one batch:
    the extensions' objectives are not convex in these (phase of a burst, sign of an
    eccentricity, size of a friction force)."""
    scan_at: typing.Callable = None
    """(rung, base) -> further values (SI) of the scanned parameter, from the base vector
    itself (trilinear u_B: :func:`_below_the_smallest_release`)."""
    scan_with: tuple = ()
    """(parameter, relative factors) of a second coordinate: every start of ``scan`` is also
    tried with it at each factor (a grid); the factors are on a stiffness, so a frequency
    coordinate (a name ``f…``, Hz, k ∝ f²) takes their square root.  Trilinear k2 (k2/k1 of a
    layout, k2 or f2 of a lumped device): its objective is flat in the ratio while u_B sits
    near the amplitudes, so LM leaves it where it starts (measured on OpenSees data, 2
    releases of 6 s: from the start 0.80, fits ended at 0.73, 0.67 and 0.80 for the true
    0.47, 0.46 and 0.59; started also at 0.52, at 0.480, 0.477 and 0.539)."""
    polish: int = 0
    """Starts that each get a few LM iterations before the best is continued (Fitter.fit):
    for a breakpoint (u_B) the best start by raw cost is the one where the new branch is
    idle, i.e. the old optimum."""
    search: int = 0
    """CMA-ES generations before LM when at least DiagnoseOptions.search_generations: for
    an objective whose valley LM only creeps along (μ(v), see the velocity-dependent entry
    of EXTENSIONS)."""
    keep_mean: str = ""
    """Friction level (parameter name pattern, e.g. ``u_d0|mu``) rescaled with the scanned
    slow-to-fast ratio ρ to level·2/(1 + ρ), so that the friction averaged over a velocity
    cycle (μ(v) runs from ρ·level at rest to the level when fast; (1 + ρ)/2·level as a
    crude mean) stays the start's level, which is a Coulomb (ρ = 1) one: the extension
    applies only to rungs without velocity dependence.
    Without it every start of μ(v) kept the Coulomb optimum's level with a lower ρ — less
    friction than the data shows — and the fit (Solarino, ρ = 0.25, v_ref 0.074 m/s, u_d0
    4.7 mm) ended in the local optimum ρ = 0.73, v_ref 0.017 m/s, u_d0 3.0 mm."""

    stage: typing.Callable = None
    """(rung) -> whether to also start from the documented values with the effect's own
    coordinates and the release amplitudes fitted alone first (``Diagnoser._staged``; the stick-stiffness
    factors, which no file documents, at the current optimum's): the current optimum has
    bent to mimic the missing effect, and from the plain documented values LM bends the
    same coordinates again before the new ones find their place.  Measured on OpenSees data
    of the Solarino layout (two 6 s releases at 200 Hz, trilinear truth u_B 0.058 m, k2/k1
    0.46; baseline NRMSE 0.310 with u_y ×0.68 and stick factor 17.6): from the two plain
    starts the trilinear fit ended at NRMSE 0.268 (k2/k1 at its start 0.80, stick factor
    30); with the staged ones (first stage 0.279 from the default stick factor) at 0.183,
    held-out gain 0.37, ahead of μ(v)'s 0.21.  Trilinear: on bearing layouts only (the
    lumped device's fit is the one measured on the Solarino story, docs/solarino_story)."""

    adjust: typing.Callable = None
    """(rung, names, start) -> the start with the coordinates that the scanned value trades
    against made consistent with it (None: nothing to adjust); each scanned start is tried
    as it is and so adjusted (trilinear: :func:`_keep_release_force`)."""

    applies_when: typing.Callable = None
    """(rung, context) -> whether the effect can be added to the rung."""
    build: typing.Callable = None
    """(extension, rung, context, hint) -> the rung with the effect's physics and
    coordinates (hint: the evidence's, e.g. a measured frequency)."""

    def applies(self, rung: Rung, ctx: Context) -> bool:
        """Not on a rung that has the effect, or from which the documented effect (or the
        one it refines) was removed."""
        removed = REMOVED + self.effect in rung.effects or (self.refines and REMOVED + self.refines in rung.effects)
        return self.effect not in rung.effects and not removed and self.applies_when(rung, ctx)

    def extend(self, rung: Rung, ctx: Context, hint=None) -> Rung:
        return self.build(self, rung, ctx, hint)

    def starts(self, rung: Rung, bases, ctx: Context) -> list:
        """Starting vectors: each base vector × the scan factors of the scanned parameter
        (torsion: absolute eccentricities, fractions of the plan extent, and the base's own
        eccentricity), × those of ``scan_with``; each also adjusted (``adjust``).

        The base's own eccentricity keeps what a carried or staged base brings (and e = 0, the
        current model itself, for the others).  Measured on drakeiso data of the Solarino
        layout (torsion + Coulomb hidden, e_y −0.48 m, 2 releases of 6 s): with the scanned
        eccentricities only, the round-2 torsion fit (after Coulomb) ended at NRMSE 0.223 and
        the final model at 12.1× the noise; with each base's own eccentricity a start as well,
        at 0.073 and 1.28×."""
        if not self.scan:
            return list(bases)
        pat, factors = self.scan
        names = [p.name for p in rung.params]
        idx = [i for i, n in enumerate(names) if _matches(n, pat)]
        if not idx:
            return list(bases)
        i = idx[0]
        p = rung.params[i]
        level = next((k for k, n in enumerate(names) if self.keep_mean and _matches(n, self.keep_mean)), None)
        second = [k for k, n in enumerate(names) if self.scan_with and _matches(n, self.scan_with[0])][:1]
        with_ = [(second[0], g) for g in self.scan_with[1]] if second else [(None, 1.0)]
        out = []
        for b in bases:
            values = ([b[i]] + [f * ctx.plan_extent_m for f in factors]) if pat.startswith("e_") \
                else [f * b[i] for f in factors]
            values += list(self.scan_at(rung, b)) if self.scan_at is not None else []
            for x in values:
                v = np.array(b, float)
                v[i] = min(max(x, p.lower), p.upper)
                if level is not None:
                    v = self._keep_mean(rung, names, b, v, i, level)
                for k, g in with_:
                    w = v.copy()
                    if k is not None:
                        g_k = g ** 0.5 if names[k].startswith("f") else g
                        w[k] = min(max(g_k * b[k], rung.params[k].lower), rung.params[k].upper)
                    out.append(w)
                    adjusted = self.adjust(rung, names, w.copy()) if self.adjust is not None else None
                    if adjusted is not None:
                        out.append(adjusted)
        return out

    @staticmethod
    def _keep_mean(rung, names, base, v, i, level):
        """v with its friction level rescaled to base level·2/(1 + ρ) (see ``keep_mean``);
        ρ is the scanned value itself (slow_to_fast) or its ratio to the level (mu_slow)."""
        absolute = names[i] != "slow_to_fast"
        rho_v = v[i] / base[level] if absolute else v[i]
        q = rung.params[level]
        v[level] = min(max(base[level] * 2.0 / (1 + rho_v), q.lower), q.upper)
        if absolute:  # the slow friction is an absolute value: keep its ratio to the new level
            v[i] = min(max(rho_v * v[level], rung.params[i].lower), rung.params[i].upper)
        return v


# superstructure flexibility ------------------------------------------------------------
def _applies_superstructure_flexibility(rung, ctx):
    ss = ctx.file_spec.superstructure
    return bool(ss.stiffness_file) and len(ctx.file_spec.floors) > 1 and rung.spec.superstructure.model == "rigid"


def _extend_superstructure_flexibility(ext, rung, ctx, hint):
    spec = copy.deepcopy(rung.spec)
    ss = spec.superstructure
    ss.model = "flexible"
    lk = lk_doc = ss.lambda_k
    lc = ss.lambda_c if ss.lambda_c > 0 else 0.01
    if hint:  # λk from the measured burst: superstructure frequencies scale with √λk
        from drakeiso.diagnose.problem import apply_paths
        from drakeiso.modal import modal_analysis
        m = model_from_spec(apply_paths(spec, rung.params, rung.values), ctx.model_path)
        f_model = float(modal_analysis(m).frequencies_hz[m.n_dof_per_floor])
        lk = float(np.clip(lk * (hint / f_model) ** 2, 0.06, 2.9))
        # the burst pins the frequencies: search near them, and near the documented λk
        # (the nominal start, Diagnoser.fit) — a burst read off a residual that other
        # missing physics (stick–slip) also excites can be far off
        lo, hi = 0.6 * min(lk, lk_doc), 1.6 * max(lk, lk_doc)
    else:
        lo, hi = 0.05, 3.0
    return rung.with_params([P("lambda_k", "superstructure.lambda_k", lo, hi, lk, log=True),
                             P("lambda_c", "superstructure.lambda_c", 1e-3, 0.2, lc, log=True)],
                            [lk, lc], ext.effect, ext.text, spec)


# torsion -------------------------------------------------------------------------------
def _applies_torsion(rung, ctx):
    return "rz" in ctx.file_spec.superstructure.dofs


def _extend_torsion(ext, rung, ctx, hint):
    spec = copy.deepcopy(rung.spec)
    d = ctx.release_direction
    perp = np.array([-d[1], d[0]])
    j = int(np.argmax(np.abs(perp)))  # eccentricity component perpendicular to the releases
    lim = 0.15 * ctx.plan_extent_m
    e0 = float(hint) if hint is not None and abs(hint) < lim else 0.0
    if spec.isolation.lumped is not None:
        if hint is None or abs(hint) >= lim:  # no hint: from the documented eccentricity
            e0 = float(np.clip(spec.isolation.lumped.eccentricity_m[j], -lim, lim))
        new = [P(f"e_{'xy'[j]}", f"isolation.lumped.eccentricity_m[{j}]", -lim, lim, e0)]
        vals = [e0]
        if not spec.isolation.lumped.torsional_radius_m:
            m = sum(f.mass_kg for f in spec.floors)
            rg = math.sqrt(sum(f.rotational_inertia_kg_m2 for f in spec.floors) / m)
            new.append(P("rho", "isolation.lumped.torsional_radius_m", 0.3 * rg, 1.5 * rg, 0.8 * rg, log=True))
            vals.append(0.8 * rg)
            # written into the spec too: a torsional radius > 0 makes the device four points
            # (drakeiso.io.model_file), and the rung's diagram is built from the spec
            spec.isolation.lumped.torsional_radius_m = 0.8 * rg
    else:  # the layout's centre of stiffness moved: every bearing shifted by e (set_arms per candidate)
        new, vals = [P(f"e_{'xy'[j]}", _shift_path(spec, j), -lim, lim, e0)], [e0]
    return rung.with_params(new, vals, ext.effect, ext.text, spec)


def _shift_path(spec, j) -> str:
    """Offset path moving every bearing of the layout along plan axis j (0: x, 1: y)."""
    return "+" + _tied(spec, range(len(spec.isolation.bearings)), f"position_m[{j}]")


def _retie_shift(params, spec) -> list:
    """The torsion coordinate re-tied to every bearing of ``spec`` (after bearings came back)."""
    out = []
    for p in params:
        if p.name.startswith("e_") and p.path.startswith("+isolation.bearings["):
            p = dc.replace(p, path=_shift_path(spec, int(p.path.rsplit("[", 1)[1].rstrip("]"))))
        out.append(p)
    return out


def _rung_index(spec, ctx, i, restore=False):
    """Index in ``spec`` of model-file bearing i (matched by name); with ``restore`` a bearing
    the rung left out comes back as the file has it (None when absent and not restored)."""
    fb = ctx.file_spec.isolation.bearings[i]
    name = _bearing_name(fb, i)
    for j, b in enumerate(spec.isolation.bearings):
        if _bearing_name(b, j) == name:
            return j
    if not restore:
        return None
    b = copy.deepcopy(fb)
    b.name = name
    spec.isolation.bearings.append(b)
    return len(spec.isolation.bearings) - 1


def _label(parts, label) -> str:
    return f"[{label}]" if len(parts) > 1 else ""


def _slider_missing(rung, ctx) -> bool:
    """The model file has sliders the rung leaves out or leaves frictionless (no law, or
    one with no force: a slider documented frictionless)."""
    spec = rung.spec
    for i, b in enumerate(ctx.file_spec.isolation.bearings):
        if _is_slider(b):
            j = _rung_index(spec, ctx, i)
            if j is None or friction_level(spec.isolation.bearings[j].friction) == 0:
                return True
    return False


def _friction_fields(f: FrictionSpec) -> list:
    """Fields of a slider law that a friction scale multiplies (force, slope, stick)."""
    names = ("u_d0_m", "r_d0") if (f.u_d0_m or f.r_d0) else ("friction_force_N", "slope_N_per_m")
    return [n for n in names + ("stick_stiffness_N_per_m",) if getattr(f, n)]


def _documented_force(f: FrictionSpec) -> float:
    return 0.0 if f.model.strip().lower() == "none" else abs(f.friction_force_N) + abs(f.u_d0_m)


def _restore_sliders(spec, ctx) -> list:
    """Put the model file's sliders back into ``spec`` with their documented laws; returns
    the friction coordinates (one per group, module docstring)."""
    fb = ctx.file_spec.isolation.bearings
    parts = ctx.partition("coulomb_friction", _is_slider)
    n_sliders = sum(len(idx) for _, idx in parts)
    k0 = sum(b.hysteresis.k0_N_per_m for b in fb if b.hysteresis is not None)
    weight = sum(f.mass_kg for f in ctx.file_spec.floors) * ctx.file_spec.gravity_m_s2
    F = (0.003 * k0 if k0 else 0.03 * weight) / max(n_sliders, 1)  # start, per slider, N
    new = []
    for label, idx in parts:
        js = [_rung_index(spec, ctx, i, restore=True) for i in idx]
        for i, j in zip(idx, js):
            spec.isolation.bearings[j].friction = copy.deepcopy(fb[i].friction)
        frictionless = all(_documented_force(fb[i].friction) == 0 for i in idx)
        if frictionless:
            for j in js:
                f = spec.isolation.bearings[j].friction
                spec.isolation.bearings[j].friction = FrictionSpec(
                    model="CCFM", friction_force_N=F, stick_stiffness_N_per_m=f.stick_stiffness_N_per_m,
                    slow_to_fast=f.slow_to_fast, velocity_scale_m_s=f.velocity_scale_m_s)
        # a stick stiffness the file leaves to the model's default is written out (for a
        # ``k_stick_scale``); a friction scale multiplies it with the force, as the default
        # (proportional to the force) would follow it (_friction_fields)
        _write_default_stick(spec, ctx)
        if frictionless:  # the force, with the stick stiffness following it as the default would
            new.append(P("F_slider" + _label(parts, label), "^" + _tied(spec, js, "friction.friction_force_N") + ";"
                         + _tied(spec, js, "friction.stick_stiffness_N_per_m"), 0.1 * F, 10 * F, F, log=True))
        else:
            paths = [f"isolation.bearings[{j}].friction.{a}" for j in js
                     for a in _friction_fields(spec.isolation.bearings[j].friction)]
            new.append(P("friction_scale" + _label(parts, label), "*" + ";".join(paths), 0.1, 10.0, 1.0, log=True))
        new += _friction_centre(spec, ctx, js, _label(parts, label))
    return new


def _slider_indices(spec):
    return [i for i, b in enumerate(spec.isolation.bearings) if _is_slider(b)]


# friction ------------------------------------------------------------------------------
def _applies_coulomb_friction(rung, ctx):
    s = rung.spec.isolation
    return (s.lumped is not None and s.lumped.friction is None) or \
        any(b.fps is not None and b.fps.mu == 0 for b in s.bearings) or \
        (s.lumped is None and _slider_missing(rung, ctx))


def _extend_coulomb_friction(ext, rung, ctx, hint):
    spec = copy.deepcopy(rung.spec)
    if spec.isolation.lumped is not None:
        spec.isolation.lumped.friction = FrictionSpec(model="CCFM", u_d0_m=0.003)
        return rung.with_params([P("u_d0", "isolation.lumped.friction.u_d0_m", 3e-4, 0.03, 0.003, log=True)],
                                [0.003], ext.effect, ext.text, spec)
    new = []
    fps = _fps_indices(spec)
    if fps and any(spec.isolation.bearings[i].fps.mu == 0 for i in fps):
        for i in fps:
            spec.isolation.bearings[i].fps.mu = 0.03
        new.append(P("mu", _tied(spec, fps, "fps.mu"), 0.005, 0.3, 0.03, log=True))
    if _slider_missing(rung, ctx):
        new += _restore_sliders(spec, ctx)
        # the sliders' stick stiffness is as uncertain as in a documented baseline: one factor
        # per group (started from STICK_SCAN by the diagnosis, drakeiso.diagnose.core)
        have = {p.name for p in rung.params}
        new += [p for p in _stick_scales(spec, ctx) if p.name not in have]
    out = rung.with_params(new, [p.initial for p in new], ext.effect, ext.text, spec)
    return dc.replace(out, params=_retie_shift(out.params, spec))


def _applies_velocity_dependent_friction(rung, ctx):
    s = rung.spec.isolation
    if s.lumped is not None:
        return s.lumped.friction is None or s.lumped.friction.slow_to_fast == 1.0
    sliders = any(_is_slider(b) for b in ctx.file_spec.isolation.bearings) and (
        _slider_missing(rung, ctx) or any(s.bearings[i].friction.slow_to_fast == 1.0 for i in _slider_indices(rung.spec)))
    return sliders or any(b.fps is not None and b.fps.mu_slow == -1.0 for b in s.bearings)


def _extend_velocity_dependent_friction(ext, rung, ctx, hint):
    if "coulomb_friction" not in rung.effects and _applies_coulomb_friction(rung, ctx):
        rung = _extend_coulomb_friction(Extension("coulomb_friction", ""), rung, ctx, None)
        rung = dc.replace(rung, effects=rung.effects[:-1])
    spec = copy.deepcopy(rung.spec)
    if spec.isolation.lumped is not None:
        f = spec.isolation.lumped.friction
        f.slow_to_fast, f.velocity_scale_m_s = 0.6, 0.05
        new = [P("slow_to_fast", "isolation.lumped.friction.slow_to_fast", 0.1, 1.0, 0.6),
               P("v_ref", "isolation.lumped.friction.velocity_scale_m_s", 0.005, 0.5, 0.05, log=True)]
    else:
        fps = [i for i in _fps_indices(spec) if spec.isolation.bearings[i].fps.mu_slow == -1.0]
        sliders = _slider_indices(spec)
        new, vref = [], []
        if fps:
            mu = spec.isolation.bearings[fps[0]].fps.mu
            for i in fps:
                spec.isolation.bearings[i].fps.mu_slow = 0.5 * mu
                spec.isolation.bearings[i].fps.velocity_scale_m_s = 0.05
            new.append(P("mu_slow", _tied(spec, fps, "fps.mu_slow"), 0.0, 0.3, 0.5 * mu))
            vref.append(_tied(spec, fps, "fps.velocity_scale_m_s"))
        if sliders:
            for i in sliders:
                f = spec.isolation.bearings[i].friction
                f.slow_to_fast, f.velocity_scale_m_s = 0.6, 0.05
            new.append(P("slow_to_fast", _tied(spec, sliders, "friction.slow_to_fast"), 0.1, 1.0, 0.6))
            vref.append(_tied(spec, sliders, "friction.velocity_scale_m_s"))
        if vref:
            new.append(P("v_ref", ";".join(vref), 0.005, 0.5, 0.05, log=True))
    if not any(_matches(p.name, FRICTION_LEVELS) for p in rung.params):
        new = _friction_levels(spec, ctx) + new  # a documented friction: its level free with μ(v)
    return rung.with_params(new, [p.initial for p in new], ext.effect, ext.text, spec)


VELOCITY_SEARCH_GENERATIONS = 40
"""CMA-ES generations (population 8) of a μ(v) fit.  Its objective has a curved valley in
the rubber law, the friction level, ρ and v_ref.  Measured on the velocity-dependent case
of tests/test_diagnose.py (Solarino, two 6 s releases, Newmark fits), in ½Σr²
(dimensionless) against 2.41 at the true parameters: after 10 generations the search is at
21 and Levenberg–Marquardt ends at 8.5 after 6 iterations (4.0 after 25: it creeps along the
valley, v_ref 96 % off); after 40 it is at 9.0 and LM ends at the truth (v_ref −7 %,
ρ −0.3 %, u_d0 −3 %, the residual 0.96× the noise power)."""

FRICTION_LEVELS = "u_d0|mu|friction_scale*|F_slider*"
"""Names of the coordinates that set a friction level (Extension.keep_mean)."""


def _friction_levels(spec, ctx) -> list:
    """Level coordinates of a rung's documented friction, so that μ(v) can keep its mean
    (Extension.keep_mean): a factor ``friction_scale`` (log 0.1–10) on the lumped law's
    force terms or, per bearing group, on the sliders' ones; the pendulum bearings' μ (log
    0.005–0.3, tied)."""
    iso = spec.isolation
    if iso.lumped is not None:
        f = iso.lumped.friction
        if friction_level(f) == 0:
            return []
        paths = ";".join(f"isolation.lumped.friction.{a}" for a in _friction_fields(f))
        return [P("friction_scale", "*" + paths, 0.1, 10.0, 1.0, log=True)]
    out = []
    fps = [i for i in _fps_indices(spec) if iso.bearings[i].fps.mu > 0]
    if fps:
        mu = iso.bearings[fps[0]].fps.mu
        out.append(P("mu", _tied(spec, fps, "fps.mu"), 0.005, 0.3, mu, log=True))
    parts = ctx.partition("coulomb_friction", _is_slider)
    for label, idx in parts:
        js = [j for j in (_rung_index(spec, ctx, i) for i in idx) if j is not None
              and friction_level(iso.bearings[j].friction) > 0]
        paths = [f"isolation.bearings[{j}].friction.{a}" for j in js
                 for a in _friction_fields(iso.bearings[j].friction)]
        if paths:
            out.append(P("friction_scale" + _label(parts, label), "*" + ";".join(paths), 0.1, 10.0, 1.0, log=True))
    return out


COULOMB_SCAN = (0.33, 0.66, 1.0, 1.5, 2.5, 4.0)
"""Factors on the Coulomb candidate's start: a slider force of 0.003 m × the rubber's k0
(_restore_sliders) per slider, so the starts span a friction displacement F/k0 of 1–12 mm
over the layout.  A start below the data's force is pulled up by LM only with the rubber
bent to meet it: on the Solarino layout (13 sliders, truth 12 mm) starts up to 1.5× (4.5 mm)
ended at 82 % and 54 % of the slider force with k1 at 0.67 and 0.51 of the truth."""


# trilinear -----------------------------------------------------------------------------
def _applies_trilinear_hysteresis(rung, ctx):
    L = rung.spec.isolation.lumped
    if L is None:
        return any(b.hysteresis is not None and b.hysteresis.model == "BHM" for b in rung.spec.isolation.bearings)
    return L.hysteresis is not None and L.hysteresis.model == "BHM"


K2_START_RATIO = 1.0 - 1e-9
"""k2/k1 written into a layout bearing's THM spec (a valid THM: k2 < k1) for the ``k2_ratio``
coordinate to multiply; the ratio's value is k2/k1 to 1e-9."""


def _is_layout(rung) -> bool:
    """Whether the rung's isolation is written bearing by bearing (no lumped device)."""
    return rung.spec.isolation.lumped is None


def _extend_trilinear_layout(ext, rung, ctx):
    """BHM → THM for the rubber bearings of a layout: per group one u_B and one k2/k1."""
    from drakeiso.diagnose.problem import apply_paths
    spec = copy.deepcopy(rung.spec)
    now = apply_paths(rung.spec, rung.params, rung.values)
    parts = ctx.partition("trilinear_hysteresis", _is_rubber)
    new = []
    for label, idx in parts:
        js = [j for j in (_rung_index(spec, ctx, i) for i in idx)
              if j is not None and spec.isolation.bearings[j].hysteresis.model == "BHM"]
        if not js:
            continue
        uy = max(now.isolation.bearings[j].hysteresis.u_y_m for j in js)
        uB = max(0.5 * ctx.max_u0_m, 2.5 * uy)
        for j in js:
            h = spec.isolation.bearings[j].hysteresis
            h.model, h.u_B_m, h.k2_N_per_m = "THM", uB, K2_START_RATIO * h.k1_N_per_m
        sfx = _label(parts, label)
        new += [P("u_B" + sfx, _tied(spec, js, "hysteresis.u_B_m"), max(1.5 * uy, 0.2 * uB), 3.0 * uB, uB, log=True),
                P("k2_ratio" + sfx, "*" + _tied(spec, js, "hysteresis.k2_N_per_m"), 0.3, 0.995, 0.8)]
    return rung.with_params(new, [p.initial for p in new], ext.effect, ext.text, spec)


def _keep_release_force(rung, names, v):
    """A trilinear start whose release amplitudes give the restoring force at the release
    of the bilinear optimum it starts from: below u0 the two laws differ only by the branch
    k2 = ρ·k1 past u_B, so k1·(u0_b − u_B) = k2·(u0 − u_B), i.e. u0 = u_B + (u0_b − u_B)/ρ
    for u0_b > u_B (m).  The bilinear fit of a trilinear truth shrinks the amplitudes to
    match the softer large-amplitude force (a frame3 layout with u_B = 0.060 m, ρ = 0.70:
    u0 fitted 0.096 and 0.092 m for the true 0.109 and 0.101 m), and from there every
    trilinear start with the bilinear amplitudes is worse than the bilinear optimum, so
    Levenberg–Marquardt returns to it (u_B at the amplitude: the branch idle).  Each u0 stays
    within its bounds (the reading's ``initial_displacement_tolerance`` where stated): a
    reading that does not allow the larger amplitude stops the start at its edge.
    ρ: the mean of the ``k2_ratio`` coordinates, else k2/k1 or (f2/f1)² of a lumped device
    (None when neither is a coordinate, or no amplitude exceeds u_B)."""
    val = dict(zip(names, v))
    ub = [val[n] for n in names if n == "u_B" or n.startswith("u_B[")]
    ratios = [val[n] for n in names if n == "k2_ratio" or n.startswith("k2_ratio[")]
    if not ratios:
        ratios = [val["k2"] / val["k1"]] if {"k1", "k2"} <= val.keys() else \
            [(val["f2"] / val["f1"]) ** 2] if {"f1", "f2"} <= val.keys() else []
    if not ub or not ratios:
        return None
    u_b, rho = float(np.mean(ub)), float(np.mean(ratios))
    moved = False
    for i, p in enumerate(rung.params):
        if p.path == TEST_U0_PATH and v[i] > u_b:
            v[i] = min(max(u_b + (v[i] - u_b) / rho, p.lower), p.upper)
            moved = True
    return v if moved else None


def _below_the_smallest_release(rung, b):
    """u_B (m) at 0.9× the smallest release amplitude u0 of the base vector ``b`` (one value;
    none without amplitudes).  Each release whose amplitude u_B passes turns the branch off
    in that test, so the objective has a local optimum with u_B just above each amplitude:
    on the Solarino story (docs/solarino_story; amplitudes 0.086–0.113 m, truth u_B
    0.080 m, (f2/f1)² 0.60) the fit from the scan's starts (0.034, 0.057 and 0.085 m) ended
    at u_B 0.087 m, f2 0.281 Hz, NRMSE 0.0294, 12 more LM iterations did not leave it, and
    from the truth it reached 0.0193 (the noise)."""
    u0 = [x for p, x in zip(rung.params, b) if p.path == TEST_U0_PATH]
    return [0.9 * min(u0)] if u0 else []


def _extend_trilinear_hysteresis(ext, rung, ctx, hint):
    if rung.spec.isolation.lumped is None:
        return _extend_trilinear_layout(ext, rung, ctx)
    spec = copy.deepcopy(rung.spec)
    h = spec.isolation.lumped.hysteresis
    _, (a1, _), (a2, _) = _lumped_hyst_paths(h)
    a2 = a1.replace("1", "2")
    k1 = rung.value(a1.split("_")[0]) if a1.split("_")[0] in [p.name for p in rung.params] else getattr(h, a1)
    uy = rung.value("u_y") if "u_y" in [p.name for p in rung.params] else h.u_y_m
    uB = max(0.5 * ctx.max_u0_m, 2.5 * uy)
    k2 = 0.8 * k1
    h.model, h.u_B_m = "THM", uB
    setattr(h, a2, k2)
    base = "isolation.lumped.hysteresis."
    new = [P("u_B", base + "u_B_m", max(1.5 * uy, 0.2 * uB), 3.0 * uB, uB, log=True),
           P(a2.split("_")[0], base + a2, 0.3 * k1, 0.995 * k1, k2)]
    return rung.with_params(new, [uB, k2], ext.effect, ext.text, spec)


# large deformation ---------------------------------------------------------------------
def _applies_large_deformation(rung, ctx):
    return any(b.fps is not None and b.fps.model == "SDM" for b in rung.spec.isolation.bearings)


def _extend_large_deformation(ext, rung, ctx, hint):
    spec = copy.deepcopy(rung.spec)
    for b in spec.isolation.bearings:
        if b.fps is not None:
            b.fps.model = "LDM"
    return rung.with_params([], [], ext.effect, ext.text, spec)


# sensor orientation --------------------------------------------------------------------
def _applies_sensor_orientation(rung, ctx):
    return bool(ctx.file_spec.sensors)


def _extend_sensor_orientation(ext, rung, ctx, hint):
    channel, phi = hint if hint else (ctx.file_spec.sensors[0].name, 0.0)
    path = ORIENTATION + channel
    if path in [p.path for p in rung.params]:
        raise InputError(ctx.file_spec.name, "sensors", f"channel {channel} already corrected")
    phi = math.atan2(math.sin(phi), math.cos(phi))
    return rung.with_params([P(f"phi[{channel}]", path, phi - 0.6, phi + 0.6, phi)], [phi],
                            ext.effect, f"{ext.text} of channel {channel}")


EXTENSIONS = {
    "superstructure_flexibility": Extension("superstructure_flexibility",
                                            "condensed flexible superstructure from the model file's stiffness (λk, λc)",
                                            scan=("lambda_k", (0.8, 0.87, 0.93, 1.0, 1.07, 1.15, 1.25)),
                                            applies_when=_applies_superstructure_flexibility,
                                            build=_extend_superstructure_flexibility),
    "torsion": Extension("torsion", "eccentricity of the isolation system (plan rotation)",
                         scan=("e_*", (-0.08, -0.04, 0.04, 0.08)),
                         applies_when=_applies_torsion, build=_extend_torsion),
    "coulomb_friction": Extension("coulomb_friction", "Coulomb friction in the sliders",
                                  scan=("u_d0|mu|friction_scale*|F_slider*", COULOMB_SCAN), polish=4,
                                  applies_when=_applies_coulomb_friction, build=_extend_coulomb_friction),
    "velocity_dependent_friction": Extension("velocity_dependent_friction",
                                             "velocity-dependent slider friction μ(v)", refines="coulomb_friction",
                                             scan=("slow_to_fast|mu_slow", (0.5, 1.0, 1.4)),
                                             keep_mean=FRICTION_LEVELS, search=VELOCITY_SEARCH_GENERATIONS,
                                             applies_when=_applies_velocity_dependent_friction,
                                             build=_extend_velocity_dependent_friction),
    "trilinear_hysteresis": Extension("trilinear_hysteresis", "trilinear (THM) rubber hysteresis",
                                      scan=("u_B*", (0.6, 1.0, 1.5)), scan_at=_below_the_smallest_release,
                                      scan_with=("k2_ratio*|k2|f2", (1.0, 0.65)),
                                      polish=8, adjust=_keep_release_force,
                                      stage=_is_layout,
                                      applies_when=_applies_trilinear_hysteresis, build=_extend_trilinear_hysteresis),
    "large_deformation": Extension("large_deformation", "large-deformation (LDM) pendulum kinematics",
                                   applies_when=_applies_large_deformation, build=_extend_large_deformation),
    "sensor_orientation": Extension("sensor_orientation", "sign/direction correction",
                                    applies_when=_applies_sensor_orientation, build=_extend_sensor_orientation),
}
"""Effect -> its Extension: the explicit table of the ladder (one entry per effect of
EFFECTS but ``none``)."""


# ----------------------------------------------------------------------------------------
REMOVED = "unsupported:"
"""Prefix of a removal's name (``unsupported:coulomb_friction``): in a rung's effects it marks
a documented effect taken out, and names the finding."""


@dc.dataclass
class Removal:
    """Takes one documented effect out of a rung: ``strip`` edits the spec (in place),
    the coordinates matching ``drops`` (``a|b*``) leave with it."""

    effect: str
    subject: str
    """What is removed, as a phrase (``the documented friction``)."""
    change: str
    """The edit, as a phrase (``friction → none``)."""
    drops: str
    present: typing.Callable = None
    """(spec) -> whether the spec has the effect's physics."""
    strip: typing.Callable = None

    @property
    def text(self) -> str:
        return f"{self.subject} removed ({self.change})"

    @property
    def claim(self) -> str:
        """The finding when the removal is accepted."""
        return f"{self.subject} is not supported by the data"

    @property
    def name(self) -> str:
        return REMOVED + self.effect

    def applies(self, rung: Rung, ctx: Context) -> bool:
        """Only documented physics is removed: not an effect the diagnosis added, nor one
        taken out already."""
        return self.effect not in rung.effects and self.name not in rung.effects and bool(self.present(rung.spec))

    def remove(self, rung: Rung, ctx: Context) -> Rung:
        spec = copy.deepcopy(rung.spec)
        self.strip(spec)
        keep = [i for i, p in enumerate(rung.params) if not _matches(p.name, self.drops)]
        return Rung(spec, [rung.params[i] for i in keep], rung.values[keep], rung.effects + (self.name,), self.text)


def friction_level(f) -> float:
    """Size of a friction law's documented force terms (0: none or frictionless)."""
    if f is None or f.model.strip().lower() == "none":
        return 0.0
    return abs(f.friction_force_N) + abs(f.u_d0_m) + abs(f.slope_N_per_m) + abs(f.r_d0)


def has_friction(spec) -> bool:
    """The spec has friction: a lumped law, a pendulum μ > 0 or a slider with a force."""
    iso = spec.isolation
    if iso.lumped is not None:
        return friction_level(iso.lumped.friction) > 0
    return any((b.fps is not None and b.fps.mu > 0) or
               (b.fps is None and b.tfp is None and friction_level(b.friction) > 0) for b in iso.bearings)


def _strip_friction(spec):
    iso = spec.isolation
    if iso.lumped is not None:
        iso.lumped.friction = None
        return
    for b in iso.bearings:
        if b.fps is not None:
            b.fps.mu, b.fps.mu_slow = 0.0, -1.0
        elif b.tfp is None and b.friction is not None:
            if b.hysteresis is not None or b.viscous_N_s_per_m:
                b.friction = None
            else:  # a bearing with no other law stays, frictionless
                b.friction = FrictionSpec(model="none", stick_stiffness_N_per_m=b.friction.stick_stiffness_N_per_m)


def _has_velocity_dependence(spec) -> bool:
    iso = spec.isolation
    if iso.lumped is not None:
        return iso.lumped.friction is not None and iso.lumped.friction.slow_to_fast != 1.0
    return any((b.fps is not None and b.fps.mu > 0 and b.fps.mu_slow >= 0) or
               (b.fps is None and b.friction is not None and b.friction.slow_to_fast != 1.0) for b in iso.bearings)


def _strip_velocity_dependence(spec):
    iso = spec.isolation
    if iso.lumped is not None:
        iso.lumped.friction.slow_to_fast = 1.0
        return
    for b in iso.bearings:
        if b.fps is not None:
            b.fps.mu_slow = -1.0
        elif b.friction is not None:
            b.friction.slow_to_fast = 1.0


def _thm(h) -> bool:
    return h is not None and h.model.strip().lower() in ("thm", "trilinear")


def _has_thm(spec) -> bool:
    iso = spec.isolation
    if iso.lumped is not None:
        return _thm(iso.lumped.hysteresis)
    return any(_thm(b.hysteresis) for b in iso.bearings)


def _strip_thm(spec):
    iso = spec.isolation
    hs = [iso.lumped.hysteresis] if iso.lumped is not None else [b.hysteresis for b in iso.bearings]
    for h in hs:
        if _thm(h):
            h.model, h.u_B_m, h.k2_N_per_m, h.f2_Hz = "BHM", 0.0, 0.0, 0.0


def _strip_ldm(spec):
    for b in spec.isolation.bearings:
        if b.fps is not None:
            b.fps.model = "SDM"


def _strip_eccentricity(spec):
    spec.isolation.lumped.eccentricity_m = [0.0, 0.0]


def _strip_flexibility(spec):
    spec.superstructure.model = "rigid"


REMOVALS = {
    "coulomb_friction": Removal("coulomb_friction", "the documented friction", "friction → none",
                                "u_d0|mu|mu_slow|slow_to_fast|v_ref|friction_scale*|F_slider*|F_centre_*"
                                "|k_stick_scale*",
                                has_friction, _strip_friction),
    "velocity_dependent_friction": Removal("velocity_dependent_friction",
                                           "the documented velocity dependence of friction", "μ(v) → Coulomb",
                                           "mu_slow|slow_to_fast|v_ref", _has_velocity_dependence,
                                           _strip_velocity_dependence),
    "trilinear_hysteresis": Removal("trilinear_hysteresis", "the documented trilinear hysteresis", "THM → BHM",
                                    "k2_scale*|f2|k2|u_B*|k2_ratio*", _has_thm, _strip_thm),
    "large_deformation": Removal("large_deformation", "the documented large-deformation kinematics", "LDM → SDM",
                                 "", lambda s: any(b.fps is not None and b.fps.model.upper() == "LDM"
                                                   for b in s.isolation.bearings), _strip_ldm),
    "torsion": Removal("torsion", "the documented eccentricity", "eccentricity → 0", "e_*|rho",
                       lambda s: s.isolation.lumped is not None and any(s.isolation.lumped.eccentricity_m),
                       _strip_eccentricity),
    "superstructure_flexibility": Removal("superstructure_flexibility",
                                          "the documented superstructure flexibility", "flexible → rigid",
                                          "lambda_k|lambda_c", lambda s: s.superstructure.model == "flexible" and
                                          len(s.floors) > 1, _strip_flexibility),
}
"""Documented effect -> its Removal (tried by a diagnosis from the documented baseline)."""

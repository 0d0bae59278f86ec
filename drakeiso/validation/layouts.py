"""Hidden-effect release tests of buildings documented bearing by bearing, under the
conditions of real data: every rubber bearing documented with its own nominal error, longer
records at a tester's sampling rate, DC offsets on every channel and a noise floor on the
quiet ones, and data made either by drakeiso or by OpenSees's own model.

``draw_layout_case(building, effects, seed)`` draws a :class:`drakeiso.validation.synth.HiddenCase`
whose ``documented`` and ``truth`` are model specs with ``isolation.bearings`` (no lumped
device); ``write_layout_case(case, out_dir, source)`` writes the documented model file and
the dataset.

Buildings (:data:`BUILDINGS`):

* ``frame3``: the models/frame3 geometry (four diaphragms, 3 plan DOFs each) on 8 BHM rubber
  bearings with viscous dampers and 6 CCFM sliders carrying 1 % of the weight
  (:func:`frame3_bearings`, also the building of scripts/bench_diagnose_building.py);
* ``solarino``: models/solarino/solarino_bearings.yaml, 12 HDRBs and 13 CCFM sliders; its
  HDRBs' Table 1 THM law is reduced to BHM (k0, k1, u_y kept) in the truth and the
  documentation, and the truth is THM only when the draw hides ``trilinear_hysteresis``;
* ``office5``: models/office5 (a base slab and five storeys on a 36 m x 14 m plan, the
  superstructure stiffer along the south wall line, the upper floors' mass 0.8 m east of the
  plan centre; stiffness from :func:`plan_stiffness`) on 10 BHM rubber bearings with
  viscous dampers and 6 CCFM sliders carrying 1 % of the weight;
* ``fps_block``: models/fps_block, a rigid block on four frictional pendulum bearings (the
  layout of ``large_deformation``).

The truth is the building's own per-bearing values; the documentation (``nominal`` =
(lo, hi)): every rubber bearing's k0, k1 (k2 when documented THM), u_y and viscous coefficient
its truth × (1 ± U(lo, hi)), sign and size drawn per bearing and quantity; the sliders'
friction documented exactly (``friction_nominal=True``: with the same per-slider error);
the pendulum radius R (one for all FPS bearings) truth × (1 ± U(lo, hi)); the
superstructure's λk, λc and the plan exactly.  Truth of the FPS block: R drawn in
[0.8, 1.25]·the file's, SDM, frictionless, as drakeiso.validation.synth draws it.

Release amplitudes along x (direction (1, 0)): u0 ∈ [0.6, 1.4]·0.1 m on rubber layouts,
[0.6, 1.4]·0.22·R on the FPS block, largest first (as synth); the dataset's documented u0 of
each test is the truth × (1 ± U(0, 0.1)), the operator's reading, stated with a tolerance of
:data:`READING_TOLERANCE` × the reading (``initial_displacement_tolerance``).

Hidden effects (``effects``: the first is the primary, any others secondary; names of
drakeiso.diagnose.ladder.EFFECTS), as they appear to a documented per-bearing model
(magnitudes ours, following synth):

* ``superstructure_flexibility``: documented rigid (the stiffness file kept), truth flexible
  with λk ∈ [0.7, 1.3]·the file's and λc ∈ [0.5, 1.5]·max(the file's, 0.005 s);
* ``torsion``: the truth's floors' centres of mass all shifted by s = ±[4, 8] % of the plan
  width (the bearings' extent in y) along y, perpendicular to the releases.  The ladder fits
  it as a shift e_y of every bearing, so ``truth_params["e_y"] = −s``;
* ``coulomb_friction``: the sliders documented frictionless (``friction: {model: none}``);
  truth CCFM with forces that together carry a fraction U(0.005, 0.02) of the weight, shared
  among the sliders ∝ U(0.85, 1.15) (``F_slider``: their mean, N); FPS: μ ∈ [0.02, 0.05]
  documented 0;
* ``velocity_dependent_friction``: the sliders documented CCFM, truth μ(v) with
  μ_slow/μ_fast ∈ [0.25, 0.45] and v_ref ∈ [0.03, 0.08] m/s; FPS: μ ∈ [0.03, 0.06]
  documented, μ_slow = ratio·μ hidden.  Not together with ``coulomb_friction``;
* ``trilinear_hysteresis``: documented BHM, truth THM with one u_B ∈ [0.45, 0.7]·max u0 and
  one k2/k1 ∈ [0.45, 0.7] for all rubber bearings;
* ``sensor_orientation``: as synth (one channel along the release flipped, or one across it
  turned by ±90°);
* ``large_deformation`` (``fps_block`` only): documented SDM, truth LDM;
* ``none``: only the nominal errors.

``truth_params`` names the values as the ladder names its coordinates: ``k0_scale``,
``k1_scale``, ``u_y_scale``, ``c_scale`` (means over the rubber bearings of truth/documented,
the factors a documented baseline should find), ``R``, ``lambda_k``, ``lambda_c``, ``e_y`` (m),
``F_slider`` (N), ``mu``, ``slow_to_fast``, ``v_ref`` (m/s), ``u_B`` (m), ``k2_ratio``,
``phi[<channel>]`` (degrees).
"""
from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import yaml

from drakeiso.diagnose.ladder import EFFECTS
from drakeiso.io.model_file import FrictionSpec, ModelSpec, load_model_spec
from drakeiso.validation import synth
from drakeiso.validation.synth import HiddenCase

MODELS = synth.MODELS
FRAME3 = MODELS / "frame3"
OFFICE5 = MODELS / "office5"

NOMINAL = (0.05, 0.10)
"""Range of the documented values' relative errors (-)."""

# ---------------------------------------------------------------------------- frame3
FRAME3_RUBBER = dict(k0_N_per_m=3.55e6, k1_N_per_m=2.0e6, u_y_m=0.012, viscous_N_s_per_m=7.0e4)
"""Truth of each of frame3's 8 rubber bearings (N/m, m, N·s/m): with the building's 2.0e6 kg,
f0 = 0.60 Hz, f1 = 0.45 Hz and ζ ≈ 5 % at f1 (frame3's lumped device spread over 8)."""
FRAME3_RUBBER_AT_M = [(x, y) for y in (-7.0, 7.0) for x in (-11.0, -4.0, 4.0, 11.0)]
"""Plan positions of frame3's rubber bearings, m."""
FRAME3_SLIDERS_AT_M = [(x, y) for y in (-3.5, 3.5) for x in (-7.5, 0.0, 7.5)]
"""Plan positions of frame3's sliders, m."""
FRAME3_SLIDER_FORCE_N = 0.01 * 2.0e6 * 9.81 / 6
"""Friction force of each of frame3's sliders, N: together 1 % of the weight."""


def frame3_bearings(seed: int | None = None, nominal=NOMINAL) -> dict:
    """frame3 on bearings as a model-file dict: the truth (seed None) or a documentation whose
    every rubber bearing's viscous coefficient, k0, k1 and u_y is its truth × 1 ± U(nominal)
    (sign and size drawn in that order per bearing, numpy seed ``seed``); the sliders' CCFM
    force (:data:`FRAME3_SLIDER_FORCE_N`) documented exactly.  The stiffness file is an
    absolute path; a ninth accelerometer F2x2 sits on the second floor."""
    spec = yaml.safe_load((FRAME3 / "frame3.yaml").read_text())
    spec["name"] = "frame3-bearings" + ("" if seed is None else "-documented")
    spec["superstructure"]["stiffness_file"] = str(FRAME3 / "stiffness.csv")
    rng = np.random.default_rng(seed) if seed is not None else None

    def err(v):
        if rng is None:
            return v
        return float(v * (1 + rng.choice([-1, 1]) * rng.uniform(*nominal)))
    bearings = []
    for i, p in enumerate(FRAME3_RUBBER_AT_M):
        bearings.append({"name": f"R{i + 1}", "position_m": list(p), "group": "rubber",
                         "viscous_N_s_per_m": err(FRAME3_RUBBER["viscous_N_s_per_m"]),
                         "hysteresis": {"model": "BHM", "k0_N_per_m": err(FRAME3_RUBBER["k0_N_per_m"]),
                                        "k1_N_per_m": err(FRAME3_RUBBER["k1_N_per_m"]),
                                        "u_y_m": err(FRAME3_RUBBER["u_y_m"])}})
    for i, p in enumerate(FRAME3_SLIDERS_AT_M):
        bearings.append({"name": f"S{i + 1}", "position_m": list(p), "group": "sliders",
                         "friction": {"model": "CCFM", "friction_force_N": FRAME3_SLIDER_FORCE_N}})
    spec["isolation"] = {"bearings": bearings}
    spec["sensors"].append({"name": "F2x2", "floor": "second", "position_m": [11.0, -7.0], "direction": [1, 0]})
    return spec


# ---------------------------------------------------------------------------- office5
OFFICE5_X_FRAMES = ((-7.0, 0.45), (0.0, 0.30), (7.0, 0.25))
"""Frames resisting x of office5: (plan line y, m; share of the storey's x stiffness, -).
The south wall line (y = −7 m) carries 45 %: the x stiffness centre is at y = −1.4 m."""
OFFICE5_Y_FRAMES = ((-18.0, 0.25), (-9.0, 0.15), (0.0, 0.15), (9.0, 0.15), (18.0, 0.30))
"""Frames resisting y of office5: (plan line x, m; share of the storey's y stiffness, -);
the y stiffness centre is at x = +1.8 m."""
OFFICE5_KX_N_PER_M = (1.6e9, 1.5e9, 1.3e9, 1.1e9, 0.8e9)
"""Storey shear stiffness along x of office5's storeys 1..5 (between floors i−1 and i), N/m."""
OFFICE5_KY_RATIO = 0.75
"""Storey stiffness along y relative to x (-)."""


def plan_stiffness(coms_m, x_frames, y_frames, kx_N_per_m, ky_N_per_m) -> np.ndarray:
    """Free-free condensed plan stiffness of a shear-type building, floor-major
    [x0, y0, rz0, x1, ...] at each floor's centre of mass (N/m, N/rad, N·m/rad).

    Storey s (between floors s−1 and s) has planar frames along x at lines y_f, sharing its
    stiffness kx[s] in proportions w_f, and along y at lines x_f (ky[s]).  A frame along
    the unit direction d through the plan point P reads at floor i the displacement
    a_i·q_i with a_i = [d_x, d_y, d_y·(P_x − c_x,i) − d_x·(P_y − c_y,i)] (small rotations,
    c_i the floor's centre of mass); its drift δ = a_s·q_s − a_{s−1}·q_{s−1} stores ½·k·δ²,
    so K = Σ k·b·bᵀ with b = [−a_{s−1} | a_s].  Rigid translations and a rigid rotation
    (u_i = θ·ẑ×c_i, rz_i = θ) give δ = 0: K has exactly 3 zero modes when every storey has
    frames in both directions on at least two lines."""
    coms = np.asarray(coms_m, float)
    n = len(coms)
    K = np.zeros((3 * n, 3 * n))
    for s in range(1, n):
        frames = [((1.0, 0.0), (0.0, y), w * kx_N_per_m[s - 1]) for y, w in x_frames] + \
                 [((0.0, 1.0), (x, 0.0), w * ky_N_per_m[s - 1]) for x, w in y_frames]
        for d, p, k in frames:
            b = np.zeros(3 * n)
            for i, sign in ((s - 1, -1.0), (s, 1.0)):
                c = coms[i]
                b[3 * i:3 * i + 3] = sign * np.array([d[0], d[1], d[1] * (p[0] - c[0]) - d[0] * (p[1] - c[1])])
            K += k * np.outer(b, b)
    return K


def office5_stiffness() -> np.ndarray:
    """office5's condensed stiffness (:func:`plan_stiffness` of :data:`OFFICE5_X_FRAMES`,
    :data:`OFFICE5_Y_FRAMES`, :data:`OFFICE5_KX_N_PER_M`, ky = :data:`OFFICE5_KY_RATIO`·kx)
    at the centres of mass of models/office5/office5.yaml."""
    spec = load_model_spec(OFFICE5 / "office5.yaml")
    coms = [f.center_of_mass_m for f in spec.floors]
    kx = np.array(OFFICE5_KX_N_PER_M)
    return plan_stiffness(coms, OFFICE5_X_FRAMES, OFFICE5_Y_FRAMES, kx, OFFICE5_KY_RATIO * kx)


def write_office5_stiffness(path=OFFICE5 / "stiffness.csv") -> Path:
    """Write :func:`office5_stiffness` as the CSV the model file reads (17 digits)."""
    K = office5_stiffness()
    head = ("# office5: free-free condensed stiffness, floor-major [x0,y0,rz0, x1,y1,rz1, ...], SI (N/m, N/rad, "
            "N·m/rad)\n# written by drakeiso.validation.layouts.write_office5_stiffness (plan_stiffness): "
            "shear-type storeys, kx = " + ", ".join(f"{k:.3g}" for k in OFFICE5_KX_N_PER_M)
            + f" N/m, ky = {OFFICE5_KY_RATIO:g}·kx\n")
    rows = "\n".join(",".join(f"{v:.17g}" for v in row) for row in K)
    Path(path).write_text(head + rows + "\n")
    return Path(path)


# ---------------------------------------------------------------------------- buildings
BUILDINGS = {
    "frame3": FRAME3 / "frame3.yaml",
    "solarino": MODELS / "solarino" / "solarino_bearings.yaml",
    "office5": OFFICE5 / "office5.yaml",
    "fps_block": MODELS / "fps_block" / "fps_block.yaml",
}
"""Building -> the model file its geometry (and stiffness file) comes from."""

FPS_EFFECTS = ("none", "torsion", "coulomb_friction", "velocity_dependent_friction", "large_deformation",
               "sensor_orientation")
RUBBER_EFFECTS = tuple(e for e in EFFECTS if e != "large_deformation")
APPLICABLE = {"frame3": RUBBER_EFFECTS, "solarino": RUBBER_EFFECTS, "office5": RUBBER_EFFECTS,
              "fps_block": FPS_EFFECTS}
"""Building -> the effects a draw can hide in it."""

PAIRS = (("torsion", "coulomb_friction"), ("superstructure_flexibility", "trilinear_hysteresis"),
         ("trilinear_hysteresis", "coulomb_friction"), ("superstructure_flexibility", "torsion"),
         ("sensor_orientation", "velocity_dependent_friction"), ("large_deformation", "coulomb_friction"))
"""Plausible primary + secondary pairs: a twisting building on sliders left out of the
documentation, a flexible building whose rubber stiffens, rubber that stiffens on undocumented
sliders, a flexible and eccentric building, a mislabelled channel on sliders with μ(v), and
pendulum bearings at large amplitude with friction."""


def building_for(effects, draw: int) -> str:
    """The building of draw ``draw`` of an effect (or pair): the FPS block when
    ``large_deformation`` is hidden, else frame3, solarino, office5 in turn."""
    effects = (effects,) if isinstance(effects, str) else tuple(effects)
    if "large_deformation" in effects:
        return "fps_block"
    return ("frame3", "solarino", "office5")[draw % 3]


def _absolute_stiffness(spec: ModelSpec, file: Path) -> ModelSpec:
    ss = spec.superstructure
    if ss.stiffness_file:
        ss.stiffness_file = str((file.parent / ss.stiffness_file).resolve())
    return spec


def truth_base(building: str) -> ModelSpec:
    """The building's nominal per-bearing truth before any draw (module docstring), its
    stiffness file an absolute path."""
    from pydrake.common.yaml import yaml_load_typed
    if building not in BUILDINGS:
        raise ValueError(f"unknown building {building!r} (buildings: {', '.join(BUILDINGS)})")
    file = BUILDINGS[building]
    if building == "frame3":
        spec = yaml_load_typed(schema=ModelSpec, data=yaml.safe_dump(frame3_bearings(None), sort_keys=False))
    else:
        spec = load_model_spec(file)
    spec = _absolute_stiffness(spec, file)
    for b in spec.isolation.bearings:
        h = b.hysteresis
        if h is not None and h.model.strip().upper() == "THM":  # the Solarino HDRBs: Table 1 THM -> BHM
            h.model, h.k2_N_per_m, h.u_B_m = "BHM", 0.0, 0.0
    return spec


def _rubber(spec):
    return [i for i, b in enumerate(spec.isolation.bearings)
            if b.hysteresis is not None and b.hysteresis.model.strip().upper() in ("BHM", "THM")]


def _sliders(spec):
    return [i for i, b in enumerate(spec.isolation.bearings)
            if b.friction is not None and b.fps is None and b.tfp is None]


def _fps(spec):
    return [i for i, b in enumerate(spec.isolation.bearings) if b.fps is not None]


def _weight_N(spec) -> float:
    return sum(f.mass_kg for f in spec.floors) * spec.gravity_m_s2


def _check(building, effects, n_tests, duration_s, rate_hz, noise, nominal):
    if building not in BUILDINGS:
        raise ValueError(f"unknown building {building!r} (buildings: {', '.join(BUILDINGS)})")
    for e in effects:
        if e not in EFFECTS:
            raise ValueError(f"unknown effect {e!r} (effects: {', '.join(EFFECTS)})")
        if e not in APPLICABLE[building]:
            raise ValueError(f"effect {e!r} cannot be hidden in {building!r} (effects there: "
                             f"{', '.join(APPLICABLE[building])})")
    if len(set(effects)) != len(effects):
        raise ValueError(f"effect listed twice in {effects}")
    if {"coulomb_friction", "velocity_dependent_friction"} <= set(effects):
        raise ValueError("velocity_dependent_friction refines coulomb_friction: hide one of them")
    if not (int(n_tests) == n_tests and n_tests >= 1):
        raise ValueError(f"n_tests must be a positive integer, got {n_tests!r}")
    for name, v in (("duration_s", duration_s), ("rate_hz", rate_hz)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number, got {v!r}")
    if not (isinstance(noise, (int, float)) and math.isfinite(noise) and 0 <= noise <= 1):
        raise ValueError(f"noise must be a fraction of the RMS in [0, 1], got {noise!r}")
    lo, hi = (float(v) for v in nominal)
    if not 0 <= lo <= hi < 1:
        raise ValueError(f"nominal must be (lo, hi) with 0 <= lo <= hi < 1, got {nominal!r}")


def draw_layout_case(building: str, effects=("none",), seed: int = 0, n_tests: int = 3, duration_s: float = 20.0,
                     rate_hz: float = 200.0, noise: float = 0.02, nominal=NOMINAL,
                     friction_nominal: bool = False, without: str | None = None) -> HiddenCase:
    """A hidden-effect case of a building documented bearing by bearing (module docstring).

    ``effects``: hidden effects, primary first (``("none",)``: only the nominal errors);
    ``n_tests`` releases of ``duration_s`` s sampled at ``rate_hz`` Hz, white noise
    ``noise`` × each channel's RMS; ``nominal`` = (lo, hi) the range of the documented
    values' relative errors; ``friction_nominal``: document the sliders' friction with the
    same errors.  Draws from numpy streams seeded (seed, 0) (amplitudes and effects) and
    (seed, 1) (nominal errors), so a seed gives every effect the same documentation errors.
    ``without``: one of ``effects`` drawn with the same random numbers, but with the truth
    written as the documentation states that effect (the hide's documented side applied to
    the truth), so that it differs from the full case's truth in that effect alone
    (:func:`effect_sizes`).
    Raises ValueError (one line) for an unknown building or effect, an effect the building
    cannot hide, or a bad size."""
    effects = tuple(e for e in ((effects,) if isinstance(effects, str) else tuple(effects)) if e != "none") \
        or ("none",)
    _check(building, effects, n_tests, duration_s, rate_hz, noise, nominal)
    rng = np.random.default_rng([seed, 0])
    truth = truth_base(building)
    tp = {}
    if building == "fps_block":
        R = truth.isolation.bearings[_fps(truth)[0]].fps.radius_m * rng.uniform(0.8, 1.25)
        for i in _fps(truth):
            f = truth.isolation.bearings[i].fps
            f.radius_m, f.model, f.mu = float(R), "SDM", 0.0
        tp["R"] = float(R)
        u0_scale = 0.22 * R
    else:
        u0_scale = 0.1
    u0 = sorted(rng.uniform(0.6, 1.4, int(n_tests)) * u0_scale, reverse=True)
    doc = copy.deepcopy(truth)
    doc.name = truth.name + "-documented"
    orientation = {}
    for e in effects:
        if e == without:  # the same draws; the truth takes the documentation's side of the effect
            _HIDE[e](rng, truth, copy.deepcopy(truth), dict(tp), u0, dict(orientation))
        else:
            _HIDE[e](rng, doc, truth, tp, u0, orientation)
    tp.update(_document(np.random.default_rng([seed, 1]), doc, truth, nominal, friction_nominal))
    return HiddenCase(building, effects, seed, doc, truth, tp, [float(u) for u in u0], (1.0, 0.0),
                      float(duration_s), float(rate_hz), float(noise), orientation, model_file=BUILDINGS[building])


def _noise_sigma(y: np.ndarray, quiet: np.ndarray, noise: float) -> np.ndarray:
    """Per channel, the white-noise level write_layout_case gives it, m/s²: ``noise`` × its RMS
    with a floor of 0.1 × the median RMS, and on the transverse channels ``noise`` × the
    median RMS of the others (a sensor's noise floor)."""
    rms = np.sqrt(np.mean(y ** 2, axis=0))
    sigma = noise * np.maximum(rms, 0.1 * np.median(rms))
    if quiet.any() and not quiet.all():
        sigma[quiet] = np.hypot(sigma[quiet], noise * np.median(rms[~quiet]))
    return sigma


def size_in_noise_powers(case: HiddenCase, runs, other) -> float:
    """Σ (y − y')² / Σ σ² (-) over the tests, channels and samples of two sets of the case's
    noise-free channels (:func:`drakeiso.validation.synth.measured_channels`), σ each
    channel's noise level in ``runs`` (:func:`_noise_sigma`)."""
    transverse = set(quiet_channels(case.documented, case.direction))
    quiet = np.array([s.name in transverse for s in case.documented.sensors])
    noise_power = sum(float(np.sum(_noise_sigma(y, quiet, case.noise) ** 2)) * len(y) for _, y in runs)
    diff = sum(float(np.sum((y - ye) ** 2)) for (_, y), (_, ye) in zip(runs, other))
    return diff / max(noise_power, 1e-300)


def effect_sizes(case: HiddenCase) -> dict:
    """Hidden effect -> its size in the data, in noise powers (-): :func:`size_in_noise_powers`
    between the case's noise-free channels (drakeiso's truth simulation) and the same with
    the truth as the documentation states the effect (``draw_layout_case(without=e)``).  It is
    the excess over noise that leaving the effect out of an otherwise exact model would
    leave: the primary of a pair is the larger one (scripts/diagnose_sweep.py), since the two
    effects of :data:`PAIRS` are hidden at their own single-effect magnitudes and either can
    dominate a draw.  Empty for ``("none",)``."""
    hidden = [e for e in case.effects if e != "none"]
    if not hidden:
        return {}
    full = synth.measured_channels(case)
    sizes = {}
    for e in hidden:
        rest = draw_layout_case(case.building, case.effects, case.seed, n_tests=len(case.u0_m),
                                duration_s=case.duration_s, rate_hz=case.rate_hz, noise=case.noise, without=e)
        assert rest.u0_m == case.u0_m, "a case drawn without an effect must keep its releases"
        sizes[e] = size_in_noise_powers(case, full, synth.measured_channels(rest))
    return sizes


def _err(rng, v, nominal) -> float:
    return float(v * (1 + rng.choice([-1, 1]) * rng.uniform(*nominal)))


def _document(rng, doc, truth, nominal, friction_nominal) -> dict:
    """Write the documented values from the truth with the nominal errors (module
    docstring); returns the ladder's calibration factors truth/documented (group means)."""
    ratios = {"k0_scale": [], "k1_scale": [], "k2_scale": [], "u_y_scale": [], "c_scale": []}
    db, tb = doc.isolation.bearings, truth.isolation.bearings
    for i in _rubber(doc):
        h, t = db[i].hysteresis, tb[i].hysteresis
        fields = [("k0_N_per_m", "k0_scale"), ("k1_N_per_m", "k1_scale")]
        if h.model.strip().upper() == "THM":
            fields.append(("k2_N_per_m", "k2_scale"))
        fields.append(("u_y_m", "u_y_scale"))
        for a, name in fields:
            setattr(h, a, _err(rng, getattr(t, a), nominal))
            ratios[name].append(getattr(t, a) / getattr(h, a))
        if tb[i].viscous_N_s_per_m > 0:
            db[i].viscous_N_s_per_m = _err(rng, tb[i].viscous_N_s_per_m, nominal)
            ratios["c_scale"].append(tb[i].viscous_N_s_per_m / db[i].viscous_N_s_per_m)
    if friction_nominal:
        for i in _sliders(doc):
            f = db[i].friction
            if f.model.strip().upper() != "NONE" and f.friction_force_N > 0:
                f.friction_force_N = _err(rng, tb[i].friction.friction_force_N, nominal)
    fps = _fps(doc)
    if fps:
        R = _err(rng, tb[fps[0]].fps.radius_m, nominal)
        for i in fps:
            db[i].fps.radius_m = R
    return {k: float(np.mean(v)) for k, v in ratios.items() if v}


# ---------------------------------------------------------------------------- effects
def _hide_superstructure_flexibility(rng, doc, truth, tp, u0, orientation):
    ss = truth.superstructure
    if not ss.stiffness_file or len(truth.floors) < 2:
        raise ValueError("superstructure_flexibility needs a building with a stiffness file and several floors")
    doc.superstructure.model = "rigid"
    ss.model = "flexible"
    ss.lambda_k = float(doc.superstructure.lambda_k * rng.uniform(0.7, 1.3))
    ss.lambda_c = float(max(doc.superstructure.lambda_c, 0.005) * rng.uniform(0.5, 1.5))
    tp.update(lambda_k=ss.lambda_k, lambda_c=ss.lambda_c)


def _hide_torsion(rng, doc, truth, tp, u0, orientation):
    y = np.array([b.position_m[1] for b in truth.isolation.bearings])
    width = max(float(np.ptp(y)), 1.0)
    s = float(rng.choice([-1, 1]) * rng.uniform(0.04, 0.08) * width)
    for f in truth.floors:
        f.center_of_mass_m = [float(f.center_of_mass_m[0]), float(f.center_of_mass_m[1]) + s]
    tp.update(e_y=-s, com_shift_y_m=s)


def _hide_coulomb_friction(rng, doc, truth, tp, u0, orientation):
    fps = _fps(truth)
    if fps:
        mu = float(rng.uniform(0.02, 0.05))
        for i in fps:
            truth.isolation.bearings[i].fps.mu = mu
            doc.isolation.bearings[i].fps.mu = 0.0
        tp["mu"] = mu
        return
    sliders = _sliders(truth)
    frac = float(rng.uniform(0.005, 0.02))
    share = rng.uniform(0.85, 1.15, len(sliders))
    forces = frac * _weight_N(truth) * share / share.sum()
    for i, F in zip(sliders, forces):
        t = truth.isolation.bearings[i].friction
        t.model, t.friction_force_N, t.slope_N_per_m, t.u_d0_m, t.r_d0 = "CCFM", float(F), 0.0, 0.0, 0.0
        doc.isolation.bearings[i].friction = FrictionSpec(model="none",
                                                          stick_stiffness_N_per_m=t.stick_stiffness_N_per_m)
    tp.update(F_slider=float(np.mean(forces)), friction_fraction_of_weight=frac)


def _hide_velocity_dependent_friction(rng, doc, truth, tp, u0, orientation):
    ratio, vref = float(rng.uniform(0.25, 0.45)), float(rng.uniform(0.03, 0.08))
    fps = _fps(truth)
    if fps:
        mu = float(rng.uniform(0.03, 0.06))
        for i in fps:
            f = truth.isolation.bearings[i].fps
            f.mu, f.mu_slow, f.velocity_scale_m_s = mu, ratio * mu, vref
            doc.isolation.bearings[i].fps.mu = mu
        tp.update(mu=mu, mu_slow=ratio * mu, v_ref=vref)
        return
    for i in _sliders(truth):
        f = truth.isolation.bearings[i].friction
        f.slow_to_fast, f.velocity_scale_m_s = ratio, vref
    tp.update(slow_to_fast=ratio, v_ref=vref)


def _hide_trilinear_hysteresis(rng, doc, truth, tp, u0, orientation):
    uB = float(rng.uniform(0.45, 0.7) * max(u0))
    ratio = float(rng.uniform(0.45, 0.7))
    for i in _rubber(truth):
        h = truth.isolation.bearings[i].hysteresis
        h.model, h.u_B_m, h.k2_N_per_m = "THM", uB, ratio * h.k1_N_per_m
    tp.update(u_B=uB, k2_ratio=ratio)


def _hide_large_deformation(rng, doc, truth, tp, u0, orientation):
    for i in _fps(truth):
        truth.isolation.bearings[i].fps.model = "LDM"


_HIDE = {
    "none": lambda *args: None,
    "superstructure_flexibility": _hide_superstructure_flexibility,
    "torsion": _hide_torsion,
    "coulomb_friction": _hide_coulomb_friction,
    "velocity_dependent_friction": _hide_velocity_dependent_friction,
    "trilinear_hysteresis": _hide_trilinear_hysteresis,
    "large_deformation": _hide_large_deformation,
    "sensor_orientation": synth._hide_sensor_orientation,
}
"""Effect -> how draw_layout_case hides it: (rng, documented spec, truth spec, true
parameters, release amplitudes, orientation errors) -> None, editing in place."""


# ---------------------------------------------------------------------------- data
OFFSET_RANGE_M_S2 = (0.01, 0.03)
"""Range of the DC offset of every channel, m/s² (sign random)."""
OPENSEES_DT_S = 1.0e-3
"""OpenSees time step, s."""
ANTIALIAS_HZ = 80.0
"""Anti-alias cutoff of the OpenSees data, Hz (at most 0.4 × the output rate)."""
RELEASE_RAMP_S = 0.02
"""Release ramp of the OpenSees data (the jack force removed linearly over it), s."""
HOLD_S = 1.0
"""Hold before the release of the OpenSees data, s (dropped on load)."""
READING_TOLERANCE = 0.12
"""The operator's stated accuracy of a u0 reading, × the reading: the readings are the truth
× (1 ± U(0, 0.1)), so the truth lies within ±0.1/0.9 = ±11.1 % of the reading, and
``initial_displacement_tolerance`` is written as 12 % of it."""
QUIET_COSINE = 0.3
"""A horizontal channel is quiet (transverse) when |cos| of its angle to the release < this."""


def quiet_channels(spec, direction=(1.0, 0.0)) -> list:
    """Horizontal channels nearly perpendicular to the release (their noise follows the
    other channels' RMS: a sensor's noise floor)."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    out = []
    for s in spec.sensors:
        v = np.asarray(list(s.direction) + [0.0] * (3 - len(s.direction)), float)
        if abs(v[2]) < 1e-9 and abs(np.dot(v[:2], d)) / np.linalg.norm(v[:2]) < QUIET_COSINE:
            out.append(s.name)
    return out


def _offsets(case: HiddenCase) -> dict:
    rng = np.random.default_rng([case.seed, 2])
    return {s.name: float(rng.choice([-1, 1]) * rng.uniform(*OFFSET_RANGE_M_S2)) for s in case.documented.sensors}


def _turned_sensors(spec, orientation: dict):
    """The spec with each channel of ``orientation`` pointing where it truly points: its
    documented direction turned by φ (rad) in the plan."""
    spec = copy.deepcopy(spec)
    for s in spec.sensors:
        if s.name in orientation:
            phi = orientation[s.name]
            dx, dy = s.direction[0], s.direction[1]
            s.direction = [math.cos(phi) * dx - math.sin(phi) * dy, math.sin(phi) * dx + math.cos(phi) * dy] \
                + list(s.direction[2:])
    return spec


def write_layout_case(case: HiddenCase, out_dir, source: str = "drake"):
    """Write ``model.yaml`` (the documentation), ``dataset.yaml`` (+ CSVs) and ``case.json``
    (effects, true values, true u0, the drawn offsets) in ``out_dir``; returns (model path,
    dataset path).

    ``source="drake"``: drakeiso.validation.synth.write_case (the truth simulated at
    synth.truth_config, noise ``case.noise`` × each channel's RMS with a floor of 0.1 × the
    median RMS, the operator's u0 readings), then on the transverse channels
    (:func:`quiet_channels`) white noise of ``case.noise`` × the median RMS of the other
    channels (a sensor's noise floor does not shrink with its signal; as the OpenSees
    source), and a DC offset ±U(:data:`OFFSET_RANGE_M_S2`) added to every channel.  ``source="opensees"``:
    drakeiso.validation.opensees_data.make_opensees_release_dataset on the truth (its own
    stick model, Newmark at :data:`OPENSEES_DT_S`, a :data:`HOLD_S` hold, a
    :data:`RELEASE_RAMP_S` release ramp, a zero-phase anti-alias low-pass at
    min(:data:`ANTIALIAS_HZ`, 0.4·rate), the same offsets, noise ``case.noise`` with the
    transverse channels (:func:`quiet_channels`) at the others' median RMS; a turned sensor
    is written turned in the truth), its u0 then replaced by the operator's readings
    (truth × (1 ± U(0, 0.1))).  Either way every reading gets its tolerance
    (:data:`READING_TOLERANCE`).  A law OpenSees's generator does not model (FPS, μ(v))
    raises NotImplementedError before anything is simulated."""
    from drakeiso.io.atomic import atomic_write_json, atomic_write_text
    from drakeiso.io.dataset import Dataset, load_dataset, write_dataset

    out = Path(out_dir)
    offsets = _offsets(case)
    if source == "drake":
        model_path, ds_path = synth.write_case(case, out, "drake")
        ds = load_dataset(ds_path)
        quiet = set(quiet_channels(case.documented, case.direction))
        rng = np.random.default_rng([case.seed, 4])
        for t in ds.tests:
            y = t.accelerations_m_s2
            q = np.array([c in quiet for c in t.channel_names])
            if q.any() and not q.all():  # the noise floor of the transverse sensors (as opensees_data.measure)
                floor = case.noise * float(np.median(np.sqrt(np.mean(y[:, ~q] ** 2, axis=0))))
                y[:, q] += floor * rng.standard_normal((len(y), int(q.sum())))
            t.accelerations_m_s2 = y + np.array([offsets[c] for c in t.channel_names])
        write_dataset(ds_path, Dataset(ds.name, ds.tests))
        manifest = yaml.safe_load(Path(ds_path).read_text())
    elif source == "opensees":
        from drakeiso.io.model_file import model_from_spec
        from drakeiso.validation.opensees_data import check_supported, make_opensees_release_dataset
        truth = _turned_sensors(case.truth, case.orientation)
        check_supported(model_from_spec(truth, case.model_file))
        out.mkdir(parents=True, exist_ok=True)
        truth_path = out / "truth_model.yaml"
        synth._dump_spec(truth, truth_path, Path(case.model_file).parent)
        model_path = out / "model.yaml"
        synth._dump_spec(case.documented, model_path, Path(case.model_file).parent)
        ds_path = make_opensees_release_dataset(
            truth_path, out, [(u, case.direction) for u in case.u0_m], duration_s=case.duration_s,
            dt_s=OPENSEES_DT_S, rate_hz=case.rate_hz, antialias_hz=min(ANTIALIAS_HZ, 0.4 * case.rate_hz),
            pre_release_s=HOLD_S, release_ramp_s=RELEASE_RAMP_S, quiet=quiet_channels(case.documented, case.direction),
            offset_m_s2=offsets, noise=case.noise, seed=10_000 + case.seed,
            name=f"hidden-{'+'.join(case.effects)}-opensees")
        rng = np.random.default_rng([case.seed, 3])
        manifest = yaml.safe_load(Path(ds_path).read_text())
        for entry, u in zip(manifest["tests"], case.u0_m):
            entry["initial_displacement"] = round(float(u * rng.uniform(0.9, 1.1)), 4)
    else:
        raise ValueError(f"unknown source {source!r} (drake, opensees)")
    for entry in manifest["tests"]:
        entry["initial_displacement_tolerance"] = round(READING_TOLERANCE * entry["initial_displacement"], 4)
    atomic_write_text(ds_path, yaml.safe_dump(manifest, sort_keys=False, default_flow_style=None))
    readings = [t.get("initial_displacement") for t in manifest["tests"]]
    atomic_write_json(out / "case.json", {
        "building": case.building, "effects": list(case.effects), "seed": case.seed, "source": source,
        "truth_params": case.truth_params, "u0_m": case.u0_m, "u0_documented_m": readings,
        "direction": list(case.direction), "duration_s": case.duration_s, "rate_hz": case.rate_hz,
        "noise": case.noise, "offset_m_s2": offsets, "orientation_rad": case.orientation})
    return Path(model_path), Path(ds_path)

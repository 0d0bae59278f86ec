"""The diagnosis: fit the baseline, read the residual's evidence, extend or remove, measure
the gain.

The baseline (``DiagnoseOptions.baseline``, drakeiso.diagnose.ladder) is by default the model
as the file documents it, calibrated in the values that are uncertain but not missing
physics (stiffness scales per bearing group, yield displacements, viscous damping, the
release amplitudes; the channel offsets are removed in closed form); ``stripped`` starts
from the simplest model consistent with the file instead.

Estimator shape (scikit-learn / pysindy): ``Diagnoser(options).fit(model_path,
dataset_path)`` returns a :class:`Diagnosis` (plain object; ``to_dict`` is the
``diagnosis.json`` schema); ``predict(test)`` gives the final model's channels.

Forward selection, per round:
 1. evidence (drakeiso.diagnose.evidence) ranks the extensions that apply to the current
    rung; the ``max_candidates`` best, and any with score ≥ ``always_fit_score``, are fitted
    (Levenberg–Marquardt from the current optimum, drakeiso.diagnose.problem);
 2. each fitted candidate's gain is measured on held-out tests (leave-one-test-out,
    drakeiso.diagnose.problem.held_out_residuals) against the current rung's held-out
    residual: gain = 1 − NRMSE_after/NRMSE_before;
 3. significance against the noise: z = Σ(r_before² − r_after²) / (2·sqrt(Σ σ²(r_before −
    r_after)²)) over the held-out residuals (σ the white-noise level of each channel,
    drakeiso.diagnose.problem.noise_sigma): the improvement in units of what noise alone
    could give two models that differ by r_before − r_after.  Accepted if z ≥ ``z_min``,
    gain ≥ ``min_gain``, the improvement is positive on average over time blocks of
    ``block_s`` (block z > 0) and the BIC (N ln(RSS/N) + p ln N over the in-sample residual
    samples) decreases.  With one test the same checks run on in-sample residuals;
 3b. from the documented baseline, every documented effect that can be removed
    (drakeiso.diagnose.ladder.REMOVALS: friction → none, THM → BHM, LDM → SDM, μ(v) →
    Coulomb, eccentricity → 0, flexible → rigid) is a candidate too, fitted from the current
    optimum, and accepted by the removal rule (REMOVAL_RULE): ΔBIC < 0 and either a held-out
    gain ≥ −``removal_tolerance`` with fewer coordinates (the data do not need the effect) or
    the acceptance test of an extension (the data contradict it).  Its finding is
    ``unsupported:<effect>``;
 4. a refinement (velocity_dependent_friction ⊃ coulomb_friction) is preferred to the
    simpler effect only if it beats the simpler model — refitted from the refinement's
    optimum — by z ≥ ``z_min`` and a gain ≥ ``refine_min_gain``; when the simpler effect is
    already in the current model (documented, or found in an earlier round), the
    refinement's gain over that model must reach ``refine_min_gain``;
 4b. before 4, the current model is refitted from the optimum of every accepted extension
    (Diagnoser._refit_current): if a refit is better, it becomes the current model (the
    baseline, before any finding) and every candidate of the round is compared with it
    again, so that no effect is credited with the way out of a poor local optimum;
 5. the accepted finding with the largest gain is applied and the next round starts, until
    nothing significant is left or the residual is white at the noise level
    (excess over noise < ``white_excess``).  A candidate of a later round also starts from
    its own fit of the round before (Diagnoser._carried).

Then every accepted extension but the last is tested again against the final model without
it (Diagnoser._backward), and withdrawn if it fails.  When more than one extension is
accepted, each one's contribution to the final model (the final model without it, other
values as fitted, Finding.contribution) ranks them: the largest is the principal finding
(Diagnosis.principal).  The order of acceptance says which effect the calibrated baseline
could least imitate, not which one is larger.

The outcome (drakeiso.diagnose.outcome) is read from the final model's residual and does not
alter the selection: ``unexplained`` when its power exceeds 3× the noise power overall or on
any channel (with where in time and frequency it sits and which channels carry it), else
``finding`` or ``none``; ``final.explained`` and ``final.excess_over_noise`` (residual power
/ noise power, -) in ``diagnosis.json``, and ``at_bounds`` of each fit: its values held at a
bound of their range (drakeiso.diagnose.outcome.at_bounds).
"""
from __future__ import annotations

import dataclasses as dc
import hashlib
import math
import pickle
import time
from pathlib import Path

import numpy as np

from drakeiso.diagnose.evidence import Evidence, evidence
from drakeiso.diagnose.ladder import (BASELINE_POLISH, BASELINES, EXTENSIONS, REMOVALS, REMOVED, Context, baseline,
                                      baseline_starts, friction_level, stick_coordinates, stick_starts)
from drakeiso.diagnose import outcome as _outcome
from drakeiso.bearings import registry
from drakeiso.identify.params import TEST_U0_PATH
from drakeiso.diagnose.problem import RELEASE_RAMP_PATH, ORIENTATION, FitPool, Fitter, apply_paths, held_out_residuals
from drakeiso.errors import InputError
from drakeiso.io.atomic import atomic_write_bytes
from drakeiso.io.dataset import check_uniform_sampling, load_dataset
from drakeiso.io.model_file import load_model_spec, model_from_spec
from drakeiso.modal import rk3_stable_step_s, state_eigenvalues
from drakeiso.optimize import NUMERICAL_FAILURES


@dc.dataclass
class DiagnoseOptions:
    """Settings of a diagnosis (units in the names)."""

    step_s: float = 0.005
    """Fixed RK3 step of the fits the Newmark scheme cannot step, s (lowered per rung to
    1.5/ω_max of its stiffest mode; drakeiso.diagnose.problem.DIAGNOSIS_SCHEME)."""
    max_candidates: int = 3
    always_fit_score: float = 0.5
    max_rounds: int = 3
    max_iter: int = 6
    """Levenberg–Marquardt iterations of a candidate's fit (it stops earlier at a relative
    cost change below 1e-4)."""
    baseline_max_iter: int = 12
    """LM iterations of the baseline fit.  Every candidate starts from it, and a layout's
    calibration has many coordinates.  Measured on the calibrated-only block of
    tests/test_diagnose_documented.py (10 coordinates): after 6 iterations u_y was 2.1 % off
    the truth and the stick factor 37 %; LM converged after 10, at 1.0 % (3 SE) and 1.5 %."""
    search_generations: int = 10
    """CMA-ES generations (population 8) before LM when fitting a candidate extension (an
    extension may ask for more: ladder.Extension.search)."""
    min_gain: float = 0.03
    """Smallest held-out relative NRMSE gain of an accepted finding (-)."""
    z_min: float = 3.0
    refine_min_gain: float = 0.10
    """Held-out gain a refinement needs over the effect it refines (-): its extra freedom
    also fits the fixed-step integration error of the stick phase (a Coulomb truth fitted
    with μ(v) gained 3.4 % through v_ref at its bound; a μ(v) truth gains 31 %)."""
    block_s: float = 1.0
    workers: int = 1
    """Processes that simulate each batch of candidates (drakeiso.diagnose.problem.FitPool);
    the result does not depend on it (fixed step)."""
    white_excess: float = 0.07
    """Residual excess over the noise power (-) below which nothing is left to explain: an
    extension that removed all of it would gain at most 1 − 1/√(1 + excess) < ``min_gain``."""
    baseline: str = "documented"
    """``documented``: the model file as documented, calibrated; ``stripped``: the simplest
    model consistent with it (drakeiso.diagnose.ladder)."""
    removal_tolerance: float = 0.01
    """Largest held-out loss (−gain, -) of a removal that drops coordinates and is still
    accepted (REMOVAL_RULE)."""


REMOVAL_RULE = ("a documented effect is removed when the model without it has a lower BIC (ΔBIC < 0) and either "
                "predicts the held-out tests at least as well with fewer coordinates (held-out gain ≥ "
                "−removal_tolerance) or improves them as an accepted extension must (gain ≥ min_gain, z ≥ z_min, "
                "block z > 0)")
"""The removal rule of the module docstring (step 3b), as diagnosis.json states it."""


@dc.dataclass
class Finding:
    effect: str
    evidence: str
    extension: str
    nrmse_before: float
    nrmse_after: float
    gain: float
    accepted: bool
    score: float = 0.0
    z: float = 0.0
    delta_bic: float = 0.0
    in_sample_nrmse_after: float = 0.0
    params: dict = dc.field(default_factory=dict)
    round: int = 0
    held_out: bool = True
    kind: str = "extension"
    """``extension`` (an effect added) or ``removal`` (a documented effect taken out)."""
    withdrawn: bool = False
    """Accepted in its round, then withdrawn by the backward check (Diagnoser._backward): the
    final model without it predicts the held-out tests as well."""
    contribution: float | None = None
    """An accepted extension's share of the final model (noise powers, -): how much the final
    residual power (drakeiso.diagnose.outcome.noise_powers) rises when the effect alone is
    left out of the final model, every other value as fitted (Diagnoser._contributions);
    None when not accepted, when only one effect (or a refinement with what it refines) was
    accepted, or when the final model cannot be rebuilt without it."""


@dc.dataclass
class Diagnosis:
    """Result of :meth:`Diagnoser.fit` (plain object)."""

    baseline: dict
    findings: list
    final: dict
    rounds: list
    features: dict
    wall_time_s: float
    simulations: int
    fits: dict = dc.field(default_factory=dict, repr=False)  # name -> (Fitter, FitResult)

    @property
    def principal(self) -> str:
        """The accepted finding that explains most of the data: the extension with the largest
        :attr:`Finding.contribution` to the final model (the order in which findings were
        accepted says which one the calibrated baseline could least imitate, not which one is
        larger); without contributions, the accepted finding with the largest gain; ``none``."""
        acc = [f for f in self.findings if f.accepted]
        shared = [f for f in acc if f.contribution is not None]
        if len(shared) > 1:
            return max(shared, key=lambda f: f.contribution).effect
        return acc[0].effect if acc else "none"

    @property
    def outcome(self) -> str:
        """``unexplained`` (the final residual is above UNEXPLAINED_RATIO × the noise power,
        drakeiso.diagnose.outcome), ``finding`` or ``none``."""
        return _outcome.outcome(self)

    @property
    def answer(self) -> str:
        """The engineer's answer in two sentences (drakeiso.diagnose.outcome.answer); an
        accepted removal is named in the first."""
        rem = [f for f in self.findings if f.accepted and f.kind == "removal"]
        if not rem:
            return _outcome.answer(self)
        view = dc.replace(self, findings=[f for f in self.findings if f.kind != "removal"])
        text = _outcome.answer(view)
        cut = min(i for i in (text.find(" The final model ("), text.find(" Something remains"), len(text)) if i >= 0)
        ext = [f for f in view.findings if f.accepted]
        b, fin = self.baseline, self.final
        key = "held_out_nrmse" if b.get("held_out_nrmse") is not None and fin.get("held_out_nrmse") is not None \
            else "nrmse"
        first = (f"The data contradict the model file: {_outcome._join([f.evidence for f in rem])} "
                 f"({_outcome._join([f'`{f.effect}`' for f in rem])})"
                 + (f", and the model misses {_outcome._join([f'`{f.effect}`' for f in ext])}" if ext else "")
                 + f"; correcting it changes the {'held-out ' if key != 'nrmse' else ''}NRMSE from {b[key]:.4f} "
                 f"to {fin[key]:.4f}.")
        return first + text[cut:]

    def to_dict(self) -> dict:
        return {"outcome": self.outcome, "answer": self.answer, "baseline_kind": self.baseline.get("kind"),
                "removal_rule": REMOVAL_RULE if self.baseline.get("kind") == "documented" else None,
                "baseline": self.baseline, "findings": [dc.asdict(f) for f in self.findings], "final": self.final,
                "principal_effect": self.principal, "rounds": self.rounds, "features": self.features,
                "wall_time_s": self.wall_time_s, "simulations": self.simulations}


def _rebuilt(base_rung, chain, drop, values: dict, ctx, widen: bool = False):
    """``base_rung`` extended (and reduced) by the accepted ``chain`` of steps ((kind, name,
    hint)) but the indices ``drop``, at ``values`` (name -> SI value; each bound widened to
    hold its value when ``widen``, else each value clipped to its bounds); None if a step
    does not apply without the dropped ones or a coordinate has no value."""
    rung = base_rung
    try:
        for j, (kind, name, hint) in enumerate(chain):
            if j not in drop:
                rung = (EXTENSIONS[name].extend(rung, ctx, hint) if kind == "extension"
                        else REMOVALS[name[len(REMOVED):]].remove(rung, ctx))
    except InputError:
        return None
    if any(p.name not in values for p in rung.params):
        return None
    vals = np.array([values[p.name] for p in rung.params], float)
    if widen:
        params = [dc.replace(p, lower=min(p.lower, v), upper=max(p.upper, v)) for p, v in zip(rung.params, vals)]
        return dc.replace(rung, params=params, values=vals)
    return dc.replace(rung, values=rung.clipped(vals))


def leave_out_groups(chain) -> dict:
    """The accepted steps ``chain`` ((kind, name, hint), in order) that are left out of the
    final model together (Diagnoser._contributions): index of an extension -> the indices
    that leave with it.  A refinement (μ(v) ⊃ Coulomb) accepted after the effect it refines
    has replaced that effect's law, so the two leave together, under the refinement; every
    other extension leaves alone.  Removals never leave."""
    ext = [i for i, (kind, _, _) in enumerate(chain) if kind == "extension"]
    refined = {i: [j for j in ext if j > i and EXTENSIONS[chain[j][1]].refines == chain[i][1]] for i in ext}
    absorbed = {i for i in ext if refined[i]}
    return {j: {j} | {i for i in absorbed if j in refined[i]} for j in ext if j not in absorbed}


def _rung_step(rung, model_path, step_s, starts=None):
    """Fixed step of the rungs fitted on RK3 (problem.DIAGNOSIS_SCHEME), keeping it stable for the rung's stiffest dynamics: for a
    flexible superstructure STEP_MARGIN × the exact RK3 limit of its damped eigenvalues
    (drakeiso.modal.rk3_stable_step_s; the overdamped top modes' real eigenvalues reach
    ~2× the undamped top frequency), at the most demanding starting vector; for FPS
    and other bearings with fast modes ω·h ≤ 1.5 with their fastest mode
    (drakeiso.bearings.registry.fastest_mode_rad_s: the FPS normal / stick / rocking modes, the
    TFP elastic branch), for FPS at the smallest R of the bounds.
    Candidates the fit later moves beyond the limit are rejected unsimulated
    (Fitter.predict_units), and so are starts the model refuses (a trilinear u_B below the
    u_y of another start's calibration): they do not set the step."""
    spec = rung.spec
    has_fps = registry.has_fast_modes(spec.isolation.bearings)
    if spec.superstructure.model != "flexible" and not has_fps:
        return step_s
    import copy
    s = copy.deepcopy(spec)
    for p in rung.params:
        if p.path.endswith("fps.radius_m"):  # k_n = K_N_FACTOR·W_i/R: stiffest at the smallest R
            s = apply_paths(s, [p], [p.lower])
    h = step_s
    if has_fps:
        h = min(h, 1.5 / registry.fastest_mode_rad_s(model_from_spec(s, Path(model_path))))
    if spec.superstructure.model == "flexible":
        for v in (starts if starts is not None else [rung.values]):
            try:
                m = model_from_spec(apply_paths(spec, rung.params, v), Path(model_path))
            except NUMERICAL_FAILURES:  # the model refuses this start (InputError)
                continue
            h = min(h, STEP_MARGIN * rk3_stable_step_s(state_eigenvalues(m)))
    return h


STAGE_ITER = 6
"""LM iterations of the first stage of a staged start (Diagnoser._staged), over the new
coordinates and the release amplitudes only."""

STEP_MARGIN = 0.8
"""Fraction of RK3's stability limit used as the fixed step of a flexible rung: room for
the fit to stiffen λk and λc by ~20–50 % before candidates are rejected as unstable."""


def _block_z(before: dict, after: dict, fs: float, block_s: float) -> float:
    sums = []
    nb = max(1, int(round(block_s * fs)))
    for k in before:
        d = np.sum(before[k] ** 2 - after[k] ** 2, axis=1)
        for i in range(0, len(d) - nb + 1, nb):
            sums.append(float(np.sum(d[i:i + nb])))
    sums = np.array(sums)
    if len(sums) < 3 or np.std(sums) == 0:
        return 0.0
    return float(np.mean(sums) / (np.std(sums, ddof=1) / math.sqrt(len(sums))))


def _noise_z(before: dict, after: dict, sigma: dict) -> float:
    """Held-out improvement against the noise: with r = e + d (e white noise of std σ per
    channel, d the model error), Σ(r_b² − r_a²) = Σ(d_b² − d_a²) + 2Σe·(d_b − d_a), whose
    noise part has standard deviation 2·sqrt(Σ σ²(r_b − r_a)²)."""
    num, var = 0.0, 0.0
    for k in before:
        num += float(np.sum(before[k] ** 2 - after[k] ** 2))
        var += float(np.sum((sigma[k] ** 2) * (before[k] - after[k]) ** 2))
    return num / (2.0 * math.sqrt(var)) if var > 0 else 0.0


def _nrmse(res: dict) -> float:
    return float(np.sqrt(np.mean(np.concatenate([np.mean(v ** 2, axis=0) for v in res.values()]))))


def load_inputs(model_path, dataset_path):
    """Model spec, validated model and dataset; every check before any fitting."""
    model_path = Path(model_path)
    spec = load_model_spec(model_path)
    model = model_from_spec(spec, model_path)
    ds = load_dataset(dataset_path, known_channels=set(model.sensor_names()),
                      ignored_channels=set(model.ignored_channels))
    check_uniform_sampling(ds)
    for i, t in enumerate(ds.tests):
        if t.kind != "release":
            raise InputError(dataset_path, f"tests[{i}].kind", f"diagnosis handles release tests; "
                             f"test {t.name!r} is {t.kind}")
        known = [c for c in t.channel_names if c in set(model.sensor_names())]
        if not known:
            raise InputError(dataset_path, f"tests[{i}].file", f"test {t.name!r} has no channel of the model "
                             f"(model sensors: {model.sensor_names()})")
        if t.n_samples < 50:
            raise InputError(dataset_path, f"tests[{i}].file", f"test {t.name!r} has {t.n_samples} samples; "
                             "a diagnosis needs at least 50")
    rates = {round(t.sample_rate_hz, 6) for t in ds.tests}
    if len(rates) > 1:
        raise InputError(dataset_path, "tests", f"tests are sampled at different rates {sorted(rates)} Hz")
    return spec, model, ds


class Diagnoser:
    """``fit(model, dataset)`` → :class:`Diagnosis`; see the module docstring."""

    def __init__(self, options: DiagnoseOptions | None = None, log=print, checkpoint_dir=None):
        """``checkpoint_dir``: every fit (and held-out evaluation) is stored there, keyed by
        a hash of the inputs, the rung and the options, so an interrupted diagnosis resumes
        without refitting what it had finished."""
        self.o = options or DiagnoseOptions()
        self.log = log or (lambda *a, **k: None)
        self.checkpoint_dir = Path(checkpoint_dir) if checkpoint_dir else None

    # -- pieces ---------------------------------------------------------------------------
    def _key(self, tag, rung, starts, search=0):
        h = hashlib.sha256(self.input_hash.encode())
        opts = {k: v for k, v in dc.asdict(self.o).items() if k != "workers"}  # no effect on results
        h.update(repr((tag, opts, rung.spec, search, [dc.astuple(p) for p in rung.params],
                       [np.round(np.asarray(s, float), 12).tolist() for s in (starts or [rung.values])])).encode())
        return h.hexdigest()[:24]

    def _cached(self, key, compute):
        if self.checkpoint_dir is None:
            return compute()
        path = self.checkpoint_dir / f"{key}.pkl"
        if path.exists():
            try:
                return pickle.loads(path.read_bytes())
            except Exception:  # noqa: BLE001 - a damaged entry is recomputed
                pass
        value = compute()
        atomic_write_bytes(path, pickle.dumps(value))
        return value

    def _fit(self, rung, starts=None, search=0, polish=0, groups=1, max_iter=None, line_scan=(), free=None):
        f = Fitter(rung, self.model_path, self.ds, _rung_step(rung, self.model_path, self.o.step_s, starts))
        max_iter = self.o.max_iter if max_iter is None else max_iter

        def run():
            r = f.fit(starts=starts, free=free, max_iter=max_iter, search_generations=search, polish=polish,
                      groups=groups, line_scan=line_scan)
            return r, f.simulations
        opts = (search, polish, groups, max_iter, tuple(line_scan)) + ((tuple(free),) if free is not None else ())
        r, n = self._cached(self._key("fit", rung, starts, opts), run)
        self.simulations += n
        return f, r

    def _held_out(self, fitter, fit):
        def run():
            n0 = fitter.simulations
            return held_out_residuals(fitter, fit), fitter.simulations - n0
        ho, n = self._cached(self._key("held_out", fit.rung, [fit.rung.values]), run)
        self.simulations += n
        return ho if ho is not None else fit.residuals

    @staticmethod
    def _bic(fit):
        N = fit.r.size
        rss = max(float(fit.r @ fit.r), 1e-300)
        return N * math.log(rss / N) + len(fit.rung.params) * math.log(N)

    def _describe(self, rung) -> str:
        parts = ["flexible superstructure" if rung.spec.superstructure.model == "flexible" else "rigid superstructure"]
        L = rung.spec.isolation.lumped
        if L is not None:
            parts.append(f"{L.hysteresis.model} isolation")
            if L.friction is not None:
                parts.append("velocity-dependent friction" if L.friction.slow_to_fast != 1.0
                             else f"{L.friction.model} friction")
            if L.viscous_damping_ratio:
                parts.append("viscous damping")
            if "torsion" in rung.effects or any(L.eccentricity_m):
                parts.append("eccentric device")
        else:
            bs = rung.spec.isolation.bearings
            kinds = {b.fps.model for b in bs if b.fps is not None}
            if kinds:
                parts.append("/".join(sorted(kinds)) + " pendulum bearings")
            if any(b.fps is not None and b.fps.mu > 0 for b in bs):
                parts.append("velocity-dependent friction" if any(b.fps is not None and b.fps.mu > 0 and
                                                                  b.fps.mu_slow >= 0 for b in bs) else "friction")
            rubber = {b.hysteresis.model for b in bs if b.hysteresis is not None}
            if rubber:
                parts.append("/".join(sorted(rubber)) + " rubber bearings")
            sliders = [b for b in bs if b.friction is not None and b.fps is None]
            if sliders:
                live = [b for b in sliders if friction_level(b.friction) > 0]
                parts.append(("sliders" if live else "frictionless sliders")
                             + (" (velocity-dependent)" if any(b.friction.slow_to_fast != 1.0 for b in live) else ""))
            if any(b.viscous_N_s_per_m for b in bs):
                parts.append("viscous dampers")
            if "torsion" in rung.effects:
                parts.append("eccentric bearing layout")
        ori = [p.path[len(ORIENTATION):] for p in rung.params if p.path.startswith(ORIENTATION)]
        if ori:
            parts.append("corrected orientation of " + ", ".join(ori))
        return ", ".join(parts)

    def _summary(self, fitter, fit, ho=None):
        deg = {p.name for p in fit.rung.params if p.path.startswith(ORIENTATION)}  # reported in degrees

        def shown(name, v):
            return math.degrees(v) if name in deg else float(v)
        params = {p.name: shown(p.name, v) for p, v in zip(fit.rung.params, fit.rung.values)}
        held = [h | {"value": shown(h["name"], h["value"]), "bound": shown(h["name"], h["bound"])}
                for h in _outcome.at_bounds(fit.rung.params, fit.rung.values)]
        return {"model": self._describe(fit.rung), "effects": list(fit.rung.effects), "nrmse": fit.nrmse,
                "held_out_nrmse": _nrmse(ho) if ho is not None else None,
                "params": params, "param_units": {p.name: _unit(p) for p in fit.rung.params},
                "at_bounds": held,
                "channel_nrmse": fitter.res.channel_nrmse(fit.residuals)}

    # -- the estimator --------------------------------------------------------------------
    def fit(self, model_path, dataset_path) -> Diagnosis:
        t0 = time.time()
        check_options(self.o)
        self.model_path = Path(model_path)
        self.file_spec, self.file_model, self.ds = load_inputs(model_path, dataset_path)
        with FitPool(self.o.workers, self.model_path, self.ds):
            return self._fit_all(model_path, dataset_path, t0)

    def _fit_all(self, model_path, dataset_path, t0) -> Diagnosis:
        """The forward selection of the module docstring, round by round."""
        self.input_hash = _input_hash(model_path, self.file_spec, dataset_path, self.ds)
        self.simulations = 0
        ctx = Context.of(self.file_spec, self.ds, self.model_path)
        cur = self._fit_baseline(ctx)
        base_rung, chain = cur.fit.rung, []  # the rung the accepted steps build on, and the steps
        self.tried = {}  # effect -> its latest fit's values by name (a start of its next candidate)
        base = self._summary(cur.fitter, cur.fit, cur.held_out) | {"kind": self.o.baseline}
        base_ho = cur.held_out
        fits = {"baseline": (cur.fitter, cur.fit)}
        findings, rounds, feats0 = [], [], None
        for rd in range(1, self.o.max_rounds + 1):
            ev, feats = evidence(cur.fit, cur.fitter, ctx, self.file_model)
            feats0 = feats0 or {k: dc.asdict(v) for k, v in ev.items()} | {"residual": feats}
            ranked = sorted((e for e in ev.values() if EXTENSIONS[e.effect].applies(cur.fit.rung, ctx)),
                            key=lambda e: -e.score)
            white = feats["whiteness"]["excess_over_noise"]
            rounds.append({"round": rd, "excess_over_noise": white,
                           "ranking": [{"effect": e.effect, "score": e.score, "evidence": e.text} for e in ranked]})
            self.log(f"round {rd}: excess over noise {white:.3f}; ranking "
                     + ", ".join(f"{e.effect} {e.score:.2f}" for e in ranked))
            if white < self.o.white_excess:
                break
            results = {}
            for e in self._chosen(ranked, ev, cur.fit.rung, ctx):
                c = self._candidate(e, cur, ctx)
                if c is not None:
                    results[e.effect] = c
            if self.o.baseline == "documented":
                for rem in REMOVALS.values():
                    if rem.applies(cur.fit.rung, ctx):
                        results[rem.name] = self._removal(rem, cur, ctx)
            refit = self._refit_current(results, cur, ctx)
            if refit is not None:  # a better optimum of the current model itself: not a finding
                if not any(f.accepted for f in findings):  # still the baseline: its better optimum
                    base = self._summary(refit.fitter, refit.fit, refit.held_out) | {"kind": self.o.baseline}
                    base_ho, fits["baseline"] = refit.held_out, (refit.fitter, refit.fit)
                cur = refit
            self._check_refinements(results, cur)
            new, best = self._findings(results, cur, rd)
            findings += new
            self.tried.update({e: r.fit.rung.named() for e, r in results.items() if r.kind == "extension"})
            if best is None:
                break
            chain.append((best.kind, best.evidence.effect, best.evidence.hint))
            cur = best
            fits[best.evidence.effect] = (cur.fitter, cur.fit)
            self.log(f"  accepted {best.evidence.effect}: {self._describe(cur.fit.rung)}")
        cur, chain, withdrawn = self._backward(base_rung, chain, cur, ctx)
        findings = [dc.replace(f, accepted=False, withdrawn=True) if f.accepted and f.effect in withdrawn else f
                    for f in findings]
        shares = self._contributions(base_rung, chain, cur, ctx)
        findings = [dc.replace(f, contribution=shares.get(f.effect)) if f.accepted else f for f in findings]
        # accepted first (strongest gain first), then the rest by gain
        findings.sort(key=lambda f: (not f.accepted, -f.gain))
        final = self._summary(cur.fitter, cur.fit, cur.held_out)
        # explained to the noise, or what remains and where (reported only: selection is above)
        base |= _outcome.of_fit(fits["baseline"][0], fits["baseline"][1], base_ho, self.o.block_s)
        final |= _outcome.of_fit(cur.fitter, cur.fit, cur.held_out, self.o.block_s)
        self.log(f"final: {final['residual']['text']}")
        fits["final"] = (cur.fitter, cur.fit)
        return Diagnosis(base, findings, final, rounds, feats0 or {}, time.time() - t0, self.simulations, fits)

    def _fit_baseline(self, ctx) -> "Candidate":
        """The baseline rung fitted, with its held-out residuals; also records the nominal
        values (the documented ones, and the nominal u0) that candidates start from."""
        rung = baseline(self.file_spec, ctx, self.o.baseline)
        self.nominal = rung.named()
        ss = self.file_spec.superstructure
        if ss.stiffness_file:  # the documented condensed superstructure: the flexible rung's nominal start
            self.nominal.update(lambda_k=ss.lambda_k, lambda_c=ss.lambda_c if ss.lambda_c > 0 else 0.01)
        self.log(f"baseline: {rung.description}; fitting {len(rung.params)} coordinates")
        starts = baseline_starts(rung)
        fitter, fit = self._fit(rung, starts=starts, polish=BASELINE_POLISH if starts else 0,
                                max_iter=self.o.baseline_max_iter, line_scan=stick_coordinates(rung))
        ho = self._held_out(fitter, fit)
        self.log(f"baseline NRMSE {fit.nrmse:.4f} (held out {_nrmse(ho):.4f}), {self.simulations} simulations")
        return Candidate(None, fitter, fit, ho, screened=True)

    def _chosen(self, ranked, ev, rung, ctx) -> list:
        """The ``max_candidates`` best-ranked effects and any scoring ≥ ``always_fit_score``
        (none scoring ≤ 0.02), plus the effect each refinement among them refines."""
        chosen = [e for i, e in enumerate(ranked) if i < self.o.max_candidates or e.score >= self.o.always_fit_score]
        chosen = [e for e in chosen if e.score > 0.02]
        for e in list(chosen):  # a refinement is fitted together with the effect it refines
            ref = EXTENSIONS[e.effect].refines
            if ref and ref in ev and ref not in [c.effect for c in chosen] and EXTENSIONS[ref].applies(rung, ctx):
                chosen.append(ev[ref])
        return chosen

    def _compare(self, evidence_, fitter, fit, ho, cur, screened, dropped=None) -> "Candidate":
        """A fitted rung (held-out residuals ``ho``) against the current one ``cur``: the
        gain and z against its held-out residual (its in-sample one when not ``screened``),
        block z, ΔBIC and the significance test of the module docstring; ``dropped``: the
        coordinates a removal takes out (None: an extension), judged by REMOVAL_RULE."""
        ref = cur.held_out if screened else cur.fit.residuals
        gain = 1.0 - _nrmse(ho) / max(_nrmse(ref), 1e-300)
        z = _noise_z(ref, ho, fitter.res.sigma)
        zb = _block_z(ref, ho, self.ds.tests[0].sample_rate_hz, self.o.block_s)
        dbic = self._bic(fit) - self._bic(cur.fit)
        better = gain >= self.o.min_gain and z >= self.o.z_min and zb > 0
        if dropped is not None:
            better = better or (dropped > 0 and gain >= -self.o.removal_tolerance)
        ok = screened and better and dbic < 0
        return Candidate(evidence_, fitter, fit, ho, gain, z, dbic, ok, zb, screened,
                         "extension" if dropped is None else "removal")

    def _removal(self, rem, cur, ctx) -> "Candidate":
        """The current rung without the documented effect of ``rem``, fitted from the current
        optimum and from the nominal values (no search: the remaining coordinates start near
        their optimum), compared by REMOVAL_RULE; held-out tests only when its in-sample
        BIC is lower (a necessary condition of the rule)."""
        r_c = rem.remove(cur.fit.rung, ctx)
        nominal = r_c.values.copy()
        for i, p in enumerate(r_c.params):
            if p.name in self.nominal:
                nominal[i] = self.nominal[p.name]
        f_c, fit_c = self._fit(r_c, starts=[r_c.values, nominal], groups=2)
        screened = self._bic(fit_c) < self._bic(cur.fit)
        ho_c = self._held_out(f_c, fit_c) if screened else fit_c.residuals
        ev = Evidence(rem.name, 0.0, rem.claim, {"documented": rem.subject, "change": rem.change})
        c = self._compare(ev, f_c, fit_c, ho_c, cur, screened, len(cur.fit.rung.params) - len(r_c.params))
        self.log(f"  {rem.name}: NRMSE {fit_c.nrmse:.4f}, held out {_nrmse(cur.held_out):.4f} -> {_nrmse(ho_c):.4f} "
                 f"(gain {c.gain:+.3f}, z {c.z:.1f}, dBIC {c.delta_bic:.0f})"
                 + (" accepted by the removal rule" if c.accepted else ""))
        return c

    def _candidate(self, e, cur, ctx) -> "Candidate | None":
        """The current rung extended by effect ``e``, fitted from two starts — the current
        optimum (which may have bent to mimic the missing effect) and the documented
        values, each with the new coordinates' start; for an extension with ``stage`` also
        the staged documented starts (:meth:`_staged`) — and compared with the current rung;
        held-out tests only when it is significant in sample (a held-out gain is not
        larger than the in-sample one).  None if the extension does not apply."""
        ext = EXTENSIONS[e.effect]
        try:
            r_c = ext.extend(cur.fit.rung, ctx, e.hint)
        except InputError:
            return None
        nominal = r_c.values.copy()
        for i, p in enumerate(r_c.params):
            if p.name in self.nominal:
                nominal[i] = self.nominal[p.name]
        known = {p.name for p in cur.fit.rung.params}
        bases = [r_c.values, nominal]
        carried = self._carried(e.effect, r_c)
        if carried is not None:
            bases.append(carried)
        if ext.stage is not None and ext.stage(r_c):
            bases += self._staged(ext, r_c, nominal, known, ctx)
        starts, polish = ext.starts(r_c, bases, ctx), ext.polish
        stick = [i for i in stick_coordinates(r_c) if r_c.params[i].name not in known]
        if stick:  # sliders that come back: their stick factor from STICK_SCAN, as in the baseline
            starts = stick_starts(r_c, starts, stick)
            polish = max(polish, BASELINE_POLISH)
        # every stick factor line-scanned: the candidate's other coordinates move its stick transients
        f_c, fit_c = self._fit(r_c, starts=starts, search=max(self.o.search_generations, ext.search), polish=polish,
                               groups=len(bases), line_scan=stick_coordinates(r_c))
        gain_in = 1.0 - fit_c.nrmse / max(cur.fit.nrmse, 1e-300)
        screened = gain_in >= self.o.min_gain and _noise_z(cur.fit.residuals, fit_c.residuals,
                                                           f_c.res.sigma) >= self.o.z_min
        ho_c = self._held_out(f_c, fit_c) if screened else fit_c.residuals
        c = self._compare(e, f_c, fit_c, ho_c, cur, screened)
        self.log(f"  {e.effect}: NRMSE {fit_c.nrmse:.4f}, held out {_nrmse(cur.held_out):.4f} -> {_nrmse(ho_c):.4f} "
                 f"(gain {c.gain:+.3f}, z {c.z:.1f}, block z {c.block_z:.1f}, dBIC {c.delta_bic:.0f}) "
                 f"{'significant' if c.accepted else ''}")
        return self._refinement_bar(e.effect, c, cur, ctx)

    def _carried(self, effect, r_c):
        """The start an effect's candidate carries over from its fit of an earlier round (SI):
        that fit's values, and the current ones for the coordinates of the effects accepted
        since; None if it was not fitted before or the start is the current optimum.  The
        effect accepted first has bent the coordinates it shares with this one (a flexible
        superstructure fitted without the trilinear branch its data have softens the rubber
        bearings), so the current optimum can lie outside the basin this effect had found
        on its own: measured on drakeiso data of the Solarino layout (flexibility and
        trilinear hysteresis hidden; 2 releases of 6 s), the first round's trilinear fit had
        u_B 0.0604 m and k2/k1 0.497 (truth 0.0604 m, 0.474), the second round's, from the
        flexible optimum, ended at 0.101 m and 0.79 with a held-out gain of 0.001."""
        old = self.tried.get(effect)
        if old is None:
            return None
        v = np.array([old.get(p.name, x) for p, x in zip(r_c.params, r_c.values)], float)
        v = r_c.clipped(v)
        return None if np.allclose(v, r_c.values) else v

    def _contributions(self, base_rung, chain, cur, ctx) -> dict:
        """Accepted extension -> its contribution to the final model (Finding.contribution):
        the final model rebuilt from ``base_rung`` by the accepted ``chain`` of steps ((kind,
        name, hint), in order) without that one step, at the final values, simulated once;
        the rise of its residual power over the noise power, both in the channels' own
        units (drakeiso.diagnose.outcome.noise_powers), above the final one.  No refit: a
        refit would let the calibration imitate the effect again (a bilinear release at a
        smaller amplitude imitates a trilinear branch), and the question is how much of the
        final model's match the effect carries.  A refinement
        accepted after the effect it refines leaves with it, and the pair's contribution is
        the refinement's (:func:`leave_out_groups`).  Only when more than one such group was
        accepted."""
        groups = leave_out_groups(chain)
        if len(groups) < 2:
            return {}
        final = cur.fit.rung.named()
        rho = _outcome.noise_powers(cur.fit.residuals, cur.fitter.res)
        out = {}
        for i, drop in groups.items():
            rung = _rebuilt(base_rung, chain, drop, final, ctx, widen=True)
            if rung is None:
                continue
            f = Fitter(rung, self.model_path, self.ds, _rung_step(rung, self.model_path, self.o.step_s))
            preds, used = f.predict_units([np.array([p.to_unit(v) for p, v in zip(rung.params, rung.values)])])
            self.simulations += f.simulations
            if preds[0] is None:
                continue
            without = _outcome.noise_powers(f.residual_of(preds[0], used[0]), f.res)
            out[chain[i][1]] = without - rho
            self.log(f"  without {chain[i][1]} the final model leaves {without:.2f}x the noise power (final {rho:.2f}x)")
        return out

    def _backward(self, base_rung, chain, cur, ctx):
        """Forward selection checked backwards: every accepted extension but the last (whose
        test was against the model without it) must still pass the acceptance test against
        the final model without it — rebuilt from ``base_rung`` by ``chain`` without that step
        (a refinement with what it refines, leave_out_groups), refitted from the final
        values, with its held-out residuals — and a refinement of an effect that model has
        must gain ``refine_min_gain`` over it (_refinement_bar).  An effect accepted early can
        have imitated one accepted later (μ(v) sliders imitate a trilinear branch on a
        release); once both are in, the later one carries what the first had borrowed.  A
        step that fails is withdrawn and the model without it becomes the final one; one pass,
        in the order of acceptance.  Returns (final candidate, chain, withdrawn effect names)."""
        withdrawn, tested = [], set()
        while True:
            groups = leave_out_groups(chain)
            order = sorted(groups)[:-1]  # the last accepted step was tested against the model without it
            todo = [j for j in order if chain[j][1] not in tested]
            if len(groups) < 2 or not todo:
                return cur, chain, withdrawn
            j = todo[0]
            tested.add(chain[j][1])
            rung = _rebuilt(base_rung, chain, groups[j], cur.fit.rung.named(), ctx)
            if rung is None:
                continue
            f_w, fit_w = self._fit(rung, starts=[rung.values], line_scan=stick_coordinates(rung))
            without = Candidate(None, f_w, fit_w, self._held_out(f_w, fit_w), screened=True)
            name = chain[j][1]
            kept = self._refinement_bar(name, self._compare(Evidence(name, 0.0, ""), cur.fitter, cur.fit,
                                                            cur.held_out, without, True), without, ctx)
            self.log(f"  backward: without {name} held out {_nrmse(without.held_out):.4f} against "
                     f"{_nrmse(cur.held_out):.4f} (gain {kept.gain:+.3f}, z {kept.z:.1f})"
                     + ("" if kept.accepted else f"; {name} withdrawn"))
            if not kept.accepted:
                withdrawn += [chain[k][1] for k in sorted(groups[j])]
                chain = [c for k, c in enumerate(chain) if k not in groups[j]]
                cur = without

    def _staged(self, ext, r_c, nominal, known, ctx) -> list:
        """The staged documented starts (ladder.Extension.stage): the nominal values,
        once as they are and once with the stick-stiffness factors at the current optimum's
        (no file documents them: the model's default and the fitted value are the two known
        ones), each with the extension's new coordinates and the release amplitudes and ramp
        fitted alone (STAGE_ITER LM iterations from the best of the extension's scan); the
        values (SI) at those optima."""
        bases = [nominal.copy()]
        stick = [i for i in stick_coordinates(r_c) if r_c.params[i].name in known]
        if stick and not np.allclose(nominal[stick], r_c.values[stick]):
            fitted = nominal.copy()
            fitted[stick] = r_c.values[stick]
            bases.append(fitted)
        free = [i for i, p in enumerate(r_c.params)
                if p.name not in known or p.path in (TEST_U0_PATH, RELEASE_RAMP_PATH)]
        out = []
        for b in bases:
            _, fit = self._fit(r_c, starts=ext.starts(r_c, [b], ctx), max_iter=STAGE_ITER, free=free)
            self.log(f"  {ext.effect}: documented values with the new coordinates fitted alone: NRMSE {fit.nrmse:.4f}")
            out.append(np.array(fit.rung.values, float))
        return out

    def _refinement_bar(self, effect, c: "Candidate", cur, ctx) -> "Candidate":
        """Candidate ``c`` of ``effect``, rejected when the effect refines one the current
        rung already has (documented or found before) and its gain over that rung is below
        ``refine_min_gain``: the same bar as against a simpler candidate of its own round
        (_check_refinements)."""
        ref = EXTENSIONS[effect].refines if effect in EXTENSIONS else ""
        if c.accepted and ref and not EXTENSIONS[ref].applies(cur.fit.rung, ctx) and c.gain < self.o.refine_min_gain:
            self.log(f"  {effect} not better than the {ref} of the current model (gain {c.gain:+.3f})")
            return dc.replace(c, accepted=False)
        return c

    def _recompare(self, res: "Candidate", cur: "Candidate") -> "Candidate":
        """Candidate ``res`` compared again, against the current rung ``cur`` (no simulation)."""
        dropped = None if res.kind == "extension" else len(cur.fit.rung.params) - len(res.fit.rung.params)
        return self._compare(res.evidence, res.fitter, res.fit, res.held_out, cur, res.screened, dropped)

    def _refit_current(self, results: dict, cur, ctx) -> "Candidate | None":
        """The current model refitted from the optimum of each accepted extension (its
        coordinates there; the extension's own ones dropped), the stick factors line-scanned:
        a candidate wins only against the best optimum of the current model known, not
        against a poor local one it has left by its search.  If a refit is better in sample,
        the best one is returned and every candidate is compared with it again (what failed
        against the old optimum stays failed; a refinement of an effect the current model
        has needs ``refine_min_gain`` over it); else None."""
        better = None
        for eff, res in list(results.items()):
            if not (res.accepted and res.kind == "extension"):
                continue
            rich = res.fit.rung.named()
            r_cur = cur.fit.rung
            start = np.array([rich.get(p.name, v) for p, v in zip(r_cur.params, r_cur.values)])
            f2, fit2 = self._fit(r_cur, starts=[start, r_cur.values], line_scan=stick_coordinates(r_cur))
            if fit2.nrmse < (better or cur).fit.nrmse * (1.0 - 1e-6):
                better = Candidate(None, f2, fit2, self._held_out(f2, fit2), screened=True)
                self.log(f"  current model refitted from the {eff} optimum: NRMSE {cur.fit.nrmse:.4f} -> "
                         f"{fit2.nrmse:.4f}, held out {_nrmse(cur.held_out):.4f} -> {_nrmse(better.held_out):.4f}")
        if better is None:
            return None
        for eff, res in list(results.items()):
            again = self._recompare(res, better)
            results[eff] = self._refinement_bar(eff, dc.replace(again, accepted=again.accepted and res.accepted),
                                                better, ctx)
        return better

    def _check_refinements(self, results: dict, cur):
        """A refinement must beat what it refines.  The simpler model is first refitted from
        the refinement's optimum (it is the refinement with its extra coordinates at their
        neutral value), so that a poor local optimum of the simpler fit does not make the
        refinement look necessary; then the refinement stays accepted only if it beats the
        simpler model by z ≥ ``z_min`` and a gain ≥ ``refine_min_gain``."""
        for eff, res in list(results.items()):
            ref = EXTENSIONS[eff].refines if eff in EXTENSIONS else ""
            if res.accepted and ref in results:
                rich = res.fit.rung.named()
                r_ref = results[ref].fit.rung
                start = np.array([rich.get(p.name, v) for p, v in zip(r_ref.params, r_ref.values)])
                f2, fit2 = self._fit(r_ref, starts=[start, r_ref.values])
                if fit2.nrmse < results[ref].fit.nrmse:
                    c2 = self._compare(results[ref].evidence, f2, fit2, self._held_out(f2, fit2), cur, True)
                    results[ref] = c2
                    self.log(f"  {ref} refitted from the {eff} optimum: held out {_nrmse(c2.held_out):.4f} "
                             f"(gain {c2.gain:+.3f}, z {c2.z:.1f})")
            if res.accepted and ref in results and results[ref].accepted:
                z_ref = _noise_z(results[ref].held_out, res.held_out, res.fitter.res.sigma)
                g_ref = 1.0 - _nrmse(res.held_out) / max(_nrmse(results[ref].held_out), 1e-300)
                if not (z_ref >= self.o.z_min and g_ref >= self.o.refine_min_gain):
                    results[eff] = dc.replace(res, accepted=False)
                    self.log(f"  {eff} not better than {ref} (gain {g_ref:+.3f}, z {z_ref:.1f})")

    def _findings(self, results: dict, cur, rd: int):
        """(the round's Findings, by gain; the accepted candidate with the largest gain or
        None)."""
        ranked = sorted(results.values(), key=lambda r: -r.gain)
        accepted = [r for r in ranked if r.accepted]
        best = accepted[0] if accepted else None
        out = []
        for r in ranked:
            e = r.evidence
            before = _nrmse(cur.held_out) if r.screened else cur.fit.nrmse
            step = EXTENSIONS[e.effect].text if r.kind == "extension" else REMOVALS[e.effect[len(REMOVED):]].text
            out.append(Finding(e.effect, e.text, step, before, _nrmse(r.held_out), r.gain,
                               r is best, e.score, r.z, r.delta_bic, r.fit.nrmse,
                               self._summary(r.fitter, r.fit)["params"], rd, r.screened and len(self.ds.tests) > 1,
                               r.kind))
        return out, best


@dc.dataclass
class Candidate:
    """A fitted rung of a round (or the current one) and its comparison with the current
    rung (Diagnoser._compare)."""

    evidence: object  # drakeiso.diagnose.evidence.Evidence (None for the baseline)
    fitter: Fitter
    fit: object  # FitResult
    held_out: dict  # test -> residuals the comparison uses (held out when screened)
    gain: float = 0.0
    z: float = 0.0
    delta_bic: float = 0.0
    accepted: bool = False
    block_z: float = 0.0
    screened: bool = False
    kind: str = "extension"


def check_options(o: DiagnoseOptions) -> None:
    """Options a diagnosis cannot run with are an InputError (before any work)."""
    if o.baseline not in BASELINES:
        raise InputError(None, "baseline", f"unknown baseline {str(o.baseline)[:40]!r} (one of {', '.join(BASELINES)})")
    if not (0.0 <= o.removal_tolerance < 1.0):
        raise InputError(None, "removal_tolerance", f"must be in [0, 1), got {o.removal_tolerance!r}")


def _input_hash(model_path, spec, dataset_path, ds) -> str:
    """Hash of what the inputs say (checkpoint keys): the model spec, its stiffness file by
    content rather than path (a copy of the inputs elsewhere resumes from the same
    checkpoints), the dataset file and the tests' samples."""
    ss = spec.superstructure
    h = hashlib.sha256(repr(dc.replace(spec, superstructure=dc.replace(ss, stiffness_file=""))).encode())
    if ss.stiffness_file:
        h.update((Path(model_path).parent / ss.stiffness_file).read_bytes())
    h.update(Path(dataset_path).read_bytes())
    for t in ds.tests:
        h.update(np.ascontiguousarray(t.accelerations_m_s2).tobytes())
    return h.hexdigest()


def _unit(p) -> str:
    path = p.path
    if path.startswith(ORIENTATION):
        return "deg"
    if path.startswith("*"):  # a factor on documented values
        return "-"
    if path.startswith("~"):  # a centre-of-stiffness shift (drakeiso.diagnose.ladder._centre_shifts)
        return "m"
    if path == RELEASE_RAMP_PATH:
        return "s"
    for suffix, unit in (("_force_N", "N"), ("_Hz", "Hz"), ("_N_per_m", "N/m"), ("_m_s", "m/s"), ("_m", "m"), ("_m[", "m"),
                         ("lambda_k", "-"), ("lambda_c", "s"), ("mu", "-"), ("slow_to_fast", "-"),
                         ("initial_displacement", "m")):
        if suffix in path:
            return unit
    return "-"

"""Least-squares fit of one model rung to release-test data, through the Drake diagram.

A *rung* is a model on the diagnosis ladder: a model spec (structure and values), the
coordinates being fitted (shared parameters plus one release amplitude u0 per test) and
per-channel orientation corrections.  Each rung gets one :class:`FitProblem`, a
drakeiso.identify.stage1.DiagramProblem built once, whose batched diagram holds
(candidates × tests) copies of the building, so one finite-difference Jacobian is one Drake
simulation.

Residual of channel c of test j (dimensionless)::

    r = (ŷ_c − y_c − mean_t(ŷ_c − y_c)) / std_t(y_c)   (0 in the first RELEASE_GUARD_S)

with ŷ_c the prediction read along the channel's corrected direction (``orientation``:
ŷ = cos φ·a_d + sin φ·a_d⊥, a_d⊥ the acceleration along the direction turned +90° in the
plan) and the mean removed because a constant accelerometer offset is a nuisance (fitted
in closed form).  The fit is Levenberg–Marquardt in the unit cube of the parameters
(bounds by clipping), with the trial steps of three damping values evaluated in one batch.

Parallel batches (:class:`FitPool`): inside ``with FitPool(workers, model_path, dataset)``
every Fitter splits each batch of two or more candidates over the worker processes (each
keeps the FitProblems of the rungs it has seen); the step is fixed, so a candidate's
prediction does not depend on the batch it is simulated in.
"""
from __future__ import annotations

import copy
import dataclasses as dc
import hashlib
import math
import pickle
from collections import OrderedDict
from pathlib import Path

import numpy as np

from drakeiso.identify.params import RELEASE_RAMP_PATH, IdentifyOptions, apply_paths  # noqa: F401 (RELEASE_RAMP_PATH, apply_paths: drakeiso.diagnose.core, ladder)
from drakeiso.identify.stage1 import DiagramProblem
from drakeiso.io.model_file import SensorSpec, model_from_spec
from drakeiso.modal import rk3_stable_step_s, state_eigenvalues
from drakeiso.newmark import NewmarkConfig
from drakeiso.optimize import (NUMERICAL_FAILURES, CMAOptions, Damping, Point, WorkerPool, cma_minimise,
                               levenberg_marquardt)

ORIENTATION = "orientation."
"""Path prefix of a channel-orientation parameter: ``orientation.<channel>`` (angle, rad), or
``orientation.<channel>@<test>,<test>`` for the listed tests only (metadata can change
between tests, as transducer 07 of Oliveto et al. (2017) did)."""
SHADOW = "~perp"
"""Suffix of the hidden sensor that reads the perpendicular plan direction of a channel."""
INVALID = 1e3
"""Residual value (per sample, dimensionless) of a candidate that is not a valid model."""
FIT_DAMPING = Damping(initial=1e-2, factors=(0.1, 1.0, 10.0), accept_factor=0.3, floor=1e-6,
                      reject_factor=100.0, give_up=1e6, singular="lstsq")
"""Damping schedule of :meth:`Fitter._lm`: three trials μ·{0.1, 1, 10} from μ₀ = 10⁻²; after
an accepted step μ ← max(0.3·m, 10⁻⁶), after a failed one μ ← 100·μ, given up above 10⁶."""
SEARCH = dict(sigma0=0.05, popsize=8, seed=7)
"""CMA-ES of :meth:`Fitter._cma` (unit cube): one run, σ0 = 0.05, population 8, seed 7."""


@dc.dataclass
class Rung:
    """A model on the ladder and the coordinates to fit (SI values in ``values``)."""

    spec: object  # ModelSpec
    params: list  # [Parameter]
    values: np.ndarray
    effects: tuple = ()
    description: str = "baseline"

    def value(self, name):
        return float(self.values[[p.name for p in self.params].index(name)])

    def named(self) -> dict:
        return {p.name: float(v) for p, v in zip(self.params, self.values)}

    def clipped(self, values) -> np.ndarray:
        """``values`` (SI, one per coordinate) held within the coordinates' bounds."""
        return np.clip(np.asarray(values, float), [p.lower for p in self.params], [p.upper for p in self.params])

    def with_params(self, new_params, new_values, effect, description, spec=None) -> "Rung":
        return Rung(spec if spec is not None else copy.deepcopy(self.spec), list(self.params) + list(new_params),
                    np.concatenate([self.values, np.asarray(new_values, float)]),
                    self.effects + (effect,), description)


def perpendicular_sensors(spec):
    """The spec with a hidden shadow sensor for every horizontal channel (direction +90°)."""
    spec = copy.deepcopy(spec)
    shadows = []
    for s in spec.sensors:
        d = list(s.direction) + [0.0] * (3 - len(s.direction))
        if abs(d[2]) < 1e-12 * max(1.0, abs(d[0]) + abs(d[1])):
            shadows.append(SensorSpec(s.name + SHADOW, s.floor, list(s.position_m), [-d[1], d[0]]))
    spec.sensors = list(spec.sensors) + shadows
    return spec


DIAGNOSIS_SCHEME = "auto"
"""Integrator of the diagnosis's fits (IdentifyOptions.scheme): ``auto``, the fixed-step
implicit Newmark scheme (drakeiso.newmark at IdentifyOptions.newmark_step_s, 1 ms, made to
divide the sample interval) for every rung it steps, fixed-step RK3 at the rung's step for
the others (TFP, Bouc–Wen bearings).  The hidden-effect data are made at a tenth of that
step (drakeiso.validation.synth.truth_config).  It is unconditionally stable, so a flexible
candidate needs no step below 1.5/ω_max (the RK3 fits' limit); the hidden-effect cases of
tests/test_diagnose.py ran 4–15× faster than on RK3 fits (flexibility 81 s against 1000 s,
none 26 s against 401 s, both under load).  Identification (drakeiso identify) uses the
same scheme."""
FPS_DIAGNOSIS_SCHEME = "auto"
"""Integrator of the fits of rungs whose model has FPS bearings: the Newmark scheme where it
steps the model (drakeiso.fps_newmark: every bearing an FPS), else fixed-step RK3.  The
large-deformation case of tests/test_diagnose.py (FPS block) passes with it in 245–312 s on
the 2-core machine shared at load average 12–13, against 921 s with fixed-step RK3."""


class FitProblem(DiagramProblem):
    """Predictions of one rung's structure for many parameter vectors (batched)."""

    def __init__(self, rung: Rung, model_path, dataset, step_s: float):
        spec = perpendicular_sensors(rung.spec)
        model = model_from_spec(spec, Path(model_path))
        self._shadowed = {s.name for s in model.sensors if s.name.endswith(SHADOW)}
        scheme = FPS_DIAGNOSIS_SCHEME if any(b.fps is not None for b in model.bearings) else DIAGNOSIS_SCHEME
        self._setup(Path(model_path), spec, model, dataset, rung.params, IdentifyOptions(step_s=step_s, scheme=scheme))

    def _channels(self, test):
        real = [c for c in test.channel_names if c in set(self.model.sensor_names())]
        return real + [c + SHADOW for c in real if c + SHADOW in self._shadowed]

    def _measured_columns(self, test) -> list:
        """The measured channels only: a shadow (perpendicular) sensor has no record."""
        return [test.channel_names.index(c) for c in self._channels(test) if not c.endswith(SHADOW)]


class Residuals:
    """Normalised residuals of predictions against the measured channels (module docstring).

    ``channels``: per test, the measured channels the model knows, in dataset order;
    ``shadowed``: channels that have a perpendicular shadow sensor (horizontal ones)."""

    def __init__(self, dataset, channels: dict, shadowed: set):
        self.tests = [t.name for t in dataset.tests]
        self.channels = {k: list(v) for k, v in channels.items()}
        self.shadowed = set(shadowed)
        self.meas, self.scale, self.sigma, self.guard = {}, {}, {}, {}
        for t in dataset.tests:
            self.guard[t.name] = int(math.ceil(RELEASE_GUARD_S * t.sample_rate_hz - 1e-9))
            y = t.accelerations_m_s2[:, [t.channel_names.index(c) for c in self.channels[t.name]]]
            self.meas[t.name] = y
            sd = np.std(y, axis=0)
            # a channel that hardly moves (e.g. transverse to the release) is normalised by a
            # floor of 10 % of the test's liveliest channel, not by its own (noise) level
            self.scale[t.name] = np.maximum(sd, 0.1 * np.max(sd) + 1e-12)
            sig = noise_sigma(y)
            self.sigma[t.name] = np.maximum(sig, NOISE_FLOOR * np.median(sig)) / self.scale[t.name]
        self.rows, i = {}, 0
        for k in self.tests:
            self.rows[k] = slice(i, i + self.meas[k].size)
            i += self.meas[k].size
        self.n_rows = i

    def split(self, k, p):
        """(own-direction predictions (n, nc), {channel: perpendicular prediction (n,)})."""
        chans = self.channels[k]
        nc = len(chans)
        sh = [c for c in chans if c in self.shadowed]
        return p[:, :nc], {c: p[:, nc + j] for j, c in enumerate(sh)}

    def oriented(self, pred: dict, angles: dict) -> dict:
        """Predicted channels (n, nc) per test, each read along its corrected direction."""
        out = {}
        for k, p in pred.items():
            own, perp = self.split(k, p)
            y = out[k] = np.array(own, float)
            for key, phi in angles.items():
                c, _, only = key.partition("@")
                if only and k not in only.split(","):
                    continue
                if c in self.channels[k]:
                    i = self.channels[k].index(c)
                    y[:, i] = math.cos(phi) * own[:, i] + (math.sin(phi) * perp[c] if c in perp else 0.0)
        return out

    def of(self, pred: dict, angles: dict) -> dict:
        """Normalised residuals (n, nc) per test; invalid predictions give INVALID."""
        out = {}
        for k, y in self.oriented(pred, angles).items():
            e = y[: len(self.meas[k])] - self.meas[k]
            if e.shape != self.meas[k].shape or not np.all(np.isfinite(e)) or np.max(np.abs(e)) > 1e6:
                out[k] = np.full(self.meas[k].shape, INVALID)
                continue
            g = min(self.guard[k], len(e) - 1)
            e[g:] -= e[g:].mean(axis=0)
            e[:g] = 0.0
            out[k] = e / self.scale[k]
        return out

    def stack(self, res: dict) -> np.ndarray:
        return np.concatenate([res[k].ravel() for k in self.tests])

    def nrmse(self, res: dict) -> float:
        """Root of the mean (over tests, channels and time) normalised squared residual."""
        return float(np.sqrt(np.mean(np.concatenate([np.mean(res[k] ** 2, axis=0) for k in res]))))

    def channel_nrmse(self, res: dict) -> dict:
        return {k: {c: float(v) for c, v in zip(self.channels[k], np.sqrt(np.mean(res[k] ** 2, axis=0)))}
                for k in res}


RELEASE_RAMP_MAX_S = 0.1
"""Upper bound of the release-ramp coordinate of a documented baseline (s)."""


RELEASE_GUARD_S = 0.015
"""Samples after the release left out of the residuals (weight 0), s: those within this
time of t = 0 (3 at 200 Hz, 2 at 100 Hz).  A recorder's anti-alias filter smears the step
of the acceleration at the release over them (a zero-phase 80 Hz filter at 200 Hz holds the
first sample at about half the step), which no simulation of the building reproduces.
Measured on OpenSees-made records of the four-diaphragm building of
scripts/bench_diagnose_building.py (80 Hz filter, the simulators' stick stiffness equal, no
noise): the base channels' NRMSE against drakeiso at the truth is 0.16 with them and 0.005
without the first 3 samples; 60 % of their residual power at the truth sat in the first
sample.  The mean removal (the offset) is over the other samples."""

NOISE_FLOOR = 0.01
"""Lowest white-noise level of a channel as a fraction of the median over the test's
channels (-).  A channel with no noise floor of its own (a simulated record with noise
proportional to its RMS on a channel that hardly moves; a recorder's digital zero) would
otherwise read 1e-20 of the others' noise, and any model error there as an excess of 1e25."""


def noise_sigma(y: np.ndarray) -> np.ndarray:
    """Robust white-noise std per column (same unit as y): MAD of second differences / √6.

    The second difference of a record sampled well above its content nearly cancels the
    signal and multiplies white noise by √6; the median ignores short bursts."""
    d2 = np.diff(np.asarray(y, float), 2, axis=0)
    mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)
    return np.maximum(mad / 0.6745 / math.sqrt(6.0), 1e-6 * np.std(y, axis=0) + 1e-15)


@dc.dataclass
class FitResult:
    """A fitted rung: values (SI), stacked residuals and their Jacobian in unit coordinates."""

    rung: Rung
    residuals: dict  # test -> (n, nc)
    r: np.ndarray
    J: np.ndarray | None  # (n_rows, n_params) d r / d unit-coordinate
    cost: float  # ½ Σ r²
    nrmse: float
    iterations: int
    simulations: int
    predictions: dict  # test -> (n, nc+shadows) raw predictions at the optimum


def _predict_robust(problem, values_list):
    """problem.predict_many, or one by one (None for a failed candidate) when a wild
    candidate broke the batch (NaN, singular start)."""
    try:
        return problem.predict_many(values_list)
    except NUMERICAL_FAILURES:
        out = []
        for v in values_list:
            try:
                out.append(problem.predict_many([v])[0])
            except NUMERICAL_FAILURES:
                out.append(None)
        return out


_WORKER = {}
_FIT_PROBLEMS_KEPT = 6  # FitProblems a worker keeps (a diagnosis fits a few rungs at a time)


def _init_pool_worker(model_path, dataset):
    _WORKER.update(model_path=model_path, dataset=dataset, problems=OrderedDict())


def _pool_predict(rung, test_names, step_s, values_list):
    key = hashlib.sha1(pickle.dumps((rung.spec, rung.params, test_names, step_s))).hexdigest()
    cache = _WORKER["problems"]
    if key not in cache:
        ds = _WORKER["dataset"]
        ds = dc.replace(ds, tests=[t for t in ds.tests if t.name in test_names])
        cache[key] = FitProblem(rung, _WORKER["model_path"], ds, step_s)
        while len(cache) > _FIT_PROBLEMS_KEPT:
            cache.popitem(last=False)
    cache.move_to_end(key)
    return _predict_robust(cache[key], values_list)


class FitPool(WorkerPool):
    """``with FitPool(workers, model_path, dataset):`` every Fitter created meanwhile (on
    ``dataset`` or a subset of its tests) splits its batches over ``workers`` processes
    (drakeiso.optimize.WorkerPool, spawned once; workers ≤ 1: no pool); each worker keeps
    the FitProblems of the rungs it has seen."""

    active = None
    """The pool inside whose ``with`` block the Fitters run (None: none)."""

    def __init__(self, workers: int, model_path, dataset):
        super().__init__(workers, _init_pool_worker, (Path(model_path), dataset))
        self.model_path = Path(model_path)

    def __enter__(self):
        super().__enter__()
        if self.running:
            FitPool.active = self
        return self

    def __exit__(self, *exc):
        if FitPool.active is self:
            FitPool.active = None
        super().__exit__(*exc)

    def predict(self, rung, test_names, step_s, values_list):
        return self.map_split(_pool_predict, values_list, rung, test_names, step_s)


class Fitter:
    """Levenberg–Marquardt fit of a rung (module docstring); one Drake batch per Jacobian."""

    def __init__(self, rung: Rung, model_path, dataset, step_s: float):
        self.rung = rung
        self.problem = FitProblem(rung, model_path, dataset, step_s)
        chans = {t.name: [c for c in self.problem._channels(t) if not c.endswith(SHADOW)] for t in dataset.tests}
        self.res = Residuals(dataset, chans, {c[: -len(SHADOW)] for c in self.problem._shadowed})
        self.params = rung.params
        post = [i for i, p in enumerate(self.params) if p.path.startswith(ORIENTATION)]
        self.sim_idx = [i for i in range(len(self.params)) if i not in post]
        self.out_idx = post
        """Coordinates applied to the predictions after the simulation (orientation): their
        Jacobian columns need no simulation."""
        self.simulations = 0
        self.newmark = isinstance(self.problem.config, NewmarkConfig)
        """True when the rung is stepped by the Newmark scheme (DIAGNOSIS_SCHEME)."""

    # -- evaluation ---------------------------------------------------------------------
    def _values(self, x):
        return np.array([p.from_unit(v) for p, v in zip(self.params, x)])

    def _angles(self, values):
        return {self.params[i].path[len(ORIENTATION):]: float(values[i]) for i in self.out_idx
                if self.params[i].path.startswith(ORIENTATION)}

    def predict_units(self, xs):
        """Raw predictions for unit vectors xs (None where the candidate is invalid)."""
        vals = [self._values(x) for x in xs]
        ok = []
        for i, v in enumerate(vals):
            try:
                m = self.problem.model_for(v)
                # a candidate the fixed RK3 step cannot integrate stably would return garbage
                # (and freeze its Jacobian column): rejected unsimulated (the Newmark
                # scheme is unconditionally stable)
                if not self.newmark and not m.rigid and len(m.floors) > 1 and \
                        rk3_stable_step_s(state_eigenvalues(m)) < self.problem.opts.step_s:
                    continue
            except NUMERICAL_FAILURES:  # the model refuses the candidate (InputError)
                continue
            ok.append(i)
        out = [None] * len(xs)
        if ok:
            batch = [vals[i] for i in ok]
            pool = FitPool.active
            if pool is not None and len(batch) > 1 and Path(self.problem.model_path) == pool.model_path:
                names = tuple(t.name for t in self.problem.dataset.tests)
                preds = pool.predict(self.rung, names, self.problem.opts.step_s, batch)
            else:
                preds = _predict_robust(self.problem, batch)
            self.simulations += len(ok) * len(self.res.tests)
            for i, p in zip(ok, preds):
                out[i] = p
        return out, vals

    def residual_of(self, pred, values):
        if pred is None:
            return {k: np.full(self.res.meas[k].shape, INVALID) for k in self.res.tests}
        return self.res.of(pred, self._angles(values))

    def jacobian(self, x, pred0, h=2e-3):
        """Forward differences in unit coordinates.  Per-test coordinates (u0 of each test)
        move only their own test, so all of them are perturbed in ONE candidate and their
        columns read from their own test's rows; orientation columns need no simulation."""
        v0 = self._values(x)
        r0 = self.res.stack(self.residual_of(pred0, v0))
        J = np.zeros((len(r0), len(x)))

        def step(i):
            return h if x[i] + h <= 1.0 else -h
        shared = [i for i in self.sim_idx if self.params[i].test is None]
        per_test = [i for i in self.sim_idx if self.params[i].test is not None]
        groups = [[i] for i in shared]
        while per_test:  # at most one coordinate per test in a group
            g, seen = [], set()
            for i in list(per_test):
                if self.params[i].test not in seen:
                    g.append(i)
                    seen.add(self.params[i].test)
                    per_test.remove(i)
            groups.append(g)
        xs = []
        for g in groups:
            xi = x.copy()
            for i in g:
                xi[i] += step(i)
            xs.append(xi)
        preds, vals = self.predict_units(xs) if xs else ([], [])
        for g, p, v in zip(groups, preds, vals):
            if p is None:
                continue
            dr = self.res.stack(self.residual_of(p, v)) - r0
            for i in g:
                t = self.params[i].test
                if t is None:
                    J[:, i] = dr / step(i)
                else:
                    rows = self.res.rows[t]
                    J[rows, i] = dr[rows] / step(i)
        for i in self.out_idx:
            xi = x.copy()
            xi[i] += step(i)
            J[:, i] = (self.res.stack(self.residual_of(pred0, self._values(xi))) - r0) / step(i)
        return J

    def _points(self, xs):
        """Points (cost ½‖r‖², r, (x, prediction)) of unit vectors xs; an invalid
        candidate's residuals are INVALID, so every point has a finite cost."""
        preds, vals = self.predict_units(xs)
        out = []
        for x, p, v in zip(xs, preds, vals):
            r = self.res.stack(self.residual_of(p, v))
            out.append(Point(0.5 * float(r @ r), r, (x, p)))
        return out

    def _cma(self, x, cost, pred, r, free, generations, log):
        """CMA-ES (SEARCH, drakeiso.optimize.cma_minimise) on the coordinates ``free`` from
        x for ``generations`` generations; returns (cost, x, pred, r) of the best point seen,
        x itself included."""
        best = [(cost, x, pred, r)]

        def evaluate(cand):
            xs = []
            for c in cand:
                xi = x.copy()
                xi[free] = c
                xs.append(xi)
            points = self._points(xs)
            for q in points:
                if q.cost < best[0][0]:
                    best[0] = (q.cost, q.data[0], q.data[1], q.r)
            return [q.cost for q in points]

        def report(st, es, n, dt):
            if log:
                log(f"    CMA {es.countiter}: best cost {best[0][0]:.5g}")
        cma_minimise(evaluate, lambda run: x[free], CMAOptions(**SEARCH, run_generations=generations),
                     on_generation=report)
        return best[0]

    # -- the fit --------------------------------------------------------------------------
    def fit(self, starts=None, free=None, max_iter=8, rtol=1e-4, log=None, jacobian=False,
            search_generations=0, polish=0, polish_iter=2, groups=1, line_scan=()) -> FitResult:
        """Fit the coordinates ``free`` (default all) from the best of the starting value
        vectors ``starts`` (SI; default the rung's values), evaluated in one batch; returns
        the FitResult at the optimum (with the Jacobian there if ``jacobian``).
        ``search_generations`` > 0 first runs that many generations of CMA-ES (``cma``,
        seeded, population 8, σ0 = 0.05 in the unit cube, one batch per generation) from the
        best start: friction and phase make the objective rough, and LM then polishes.
        ``polish`` > 1: the ``polish`` best starts (by cost; round-robin over ``groups``
        equal consecutive groups of ``starts``, e.g. one per base vector) each get ``polish_iter`` LM iterations before the best is continued — a
        start's cost before its own coordinates (u0, stiffnesses) adapt says little when a
        new breakpoint (u_B) or law changes which old values fit.  ``line_scan``: coordinate
        indices each scanned after LM (:meth:`_line_scan`), LM continuing from a better point."""
        starts = [self.rung.values] if starts is None else list(starts)
        xs = [np.clip([p.to_unit(v) for p, v in zip(self.params, s)], 0.0, 1.0) for s in starts]
        preds, vals = self.predict_units(xs)
        scored = []
        for x, pred, val in zip(xs, preds, vals):
            r = self.res.stack(self.residual_of(pred, val))
            scored.append((0.5 * float(r @ r), x, pred, r))
        free = list(range(len(xs[0]))) if free is None else list(free)
        if polish > 1 and free and len(scored) > 1:
            n_g = max(1, min(groups, len(scored)))
            size = -(-len(scored) // n_g)
            ranked = [sorted(range(g * size, min(len(scored), (g + 1) * size)), key=lambda i: scored[i][0])
                      for g in range(n_g)]
            picked = [i for rnd in range(size) for grp in ranked if rnd < len(grp) for i in [grp[rnd]]][:polish]
            cands = [self._lm(*scored[i], free, polish_iter, rtol, log)[:4] for i in picked]
            cost, x, pred, r = min(cands, key=lambda c: c[0])
        else:
            cost, x, pred, r = min(scored, key=lambda c: c[0])
        if search_generations and free:
            cost, x, pred, r = self._cma(x, cost, pred, r, free, search_generations, log)
        cost, x, pred, r, it = self._lm(cost, x, pred, r, free, max_iter, rtol, log)
        for i in [i for i in line_scan if i in free]:
            found = self._line_scan(i, cost, x)
            if found is not None:
                cost, x, pred, r, more = self._lm(*found, free, LINE_SCAN_ITER, rtol, log)
                it += more
        return self._finish(x, pred, free, it, jacobian)

    def _line_scan(self, i, cost, x):
        """Coordinate i scanned over its whole range (``LINE_SCAN_POINTS`` points evenly
        spaced in unit coordinates, log-spaced for a log coordinate), the others held, in one
        batch; (cost, x, pred, r) of the best point when it lowers the cost by more than
        ``LINE_SCAN_RTOL``, else None.  For a coordinate along which the objective is
        multi-modal or LM creeps, the stick stiffness of sliders: its transients ring at the
        stick frequency, and the noise-level residual barely weighs them.  Measured: on
        OpenSees data of a frame3 layout (two 6 s releases at 200 Hz) LM stopped at 9.3 where
        the cost falls smoothly to its minimum at 13.5 (the simulator's 14.5); on drakeiso
        data of the Solarino layout (truth 1) the baseline ended at 4.1 and 2.1× the noise
        power, and μ(v) then "explained" the rest with the factor back at 0.9."""
        grid = np.linspace(0.0, 1.0, LINE_SCAN_POINTS)
        xs = [np.where(np.arange(len(x)) == i, g, x) for g in grid]
        preds, vals = self.predict_units(xs)
        best = None
        for xg, pred, val in zip(xs, preds, vals):
            if pred is None:
                continue
            r = self.res.stack(self.residual_of(pred, val))
            c = 0.5 * float(r @ r)
            if best is None or c < best[0]:
                best = (c, xg, pred, r)
        return best if best is not None and best[0] < cost * (1.0 - LINE_SCAN_RTOL) else None

    def _lm(self, cost, x, pred, r, free, max_iter, rtol, log):
        """Levenberg–Marquardt (FIT_DAMPING, drakeiso.optimize.levenberg_marquardt) on the
        coordinates ``free``; returns (cost, x, pred, r, iterations)."""
        from drakeiso.progress import eta_timer
        eta = eta_timer(max_iter)

        def show(it, c, c_best, m, x_best):
            log(f"    LM {it}/{max_iter}: cost {c:.5g} -> {c_best:.5g} (λ {m:.2g}) x {np.round(x_best, 3)}; "
                f"{eta(it)}")
        x, p, it = levenberg_marquardt(self._points, lambda x, p: self.jacobian(x, p.data[1])[:, free], x,
                                       Point(cost, r, (x, pred)), max_iter, FIT_DAMPING, rtol, free,
                                       show if log else None)
        return p.cost, x, p.data[1], p.r, it

    def _finish(self, x, pred, free, it, jacobian):
        for i in [i for i in self.out_idx if i in free]:  # orientation: exact 1-D search, no simulation
            grid = np.clip(x[i] + np.linspace(-0.25, 0.25, 201), 0.0, 1.0)
            costs = []
            for g in grid:
                xg = x.copy()
                xg[i] = g
                rg = self.res.stack(self.residual_of(pred, self._values(xg)))
                costs.append(float(rg @ rg))
            x[i] = grid[int(np.argmin(costs))]
        r = self.res.stack(self.residual_of(pred, self._values(x)))
        cost = 0.5 * float(r @ r)
        J = self.jacobian(x, pred) if jacobian else None
        values = self._values(x)
        rung = dc.replace(self.rung, values=values)
        resid = self.residual_of(pred, values)
        return FitResult(rung, resid, r, J, cost, self.res.nrmse(resid), it, self.simulations, pred)



LINE_SCAN_POINTS = 21
"""Points of a line scan over a coordinate's range, evaluated in one batch (a log
coordinate over 0.03–30: steps of a factor 1.41)."""
LINE_SCAN_RTOL = 1e-3
"""Relative cost decrease (-) for which a line scan's best point is continued."""
LINE_SCAN_ITER = 4
"""LM iterations after a line scan's best point."""


def held_out_residuals(fitter: Fitter, fit: FitResult, iterations: int = 2) -> dict | None:
    """Residual of each test predicted by the rung fitted WITHOUT that test.

    Leave-one-test-out: for fold k the rung is refitted (Levenberg–Marquardt, ``iterations``,
    from the all-test optimum) on the other tests; then only the held-out test's own u0 — a
    per-test nuisance that no other test informs — is fitted on the held-out test, with the
    fold's shared parameters fixed; the residual of that run is the held-out residual.
    None with fewer than two tests."""
    ds = fitter.problem.dataset
    tests = [t.name for t in ds.tests]
    if len(tests) < 2:
        return None
    rung, step = fit.rung, fitter.problem.opts.step_s
    out = {}
    for k in tests:
        keep = [i for i, p in enumerate(rung.params) if p.test != k]
        train = dc.replace(rung, params=[rung.params[i] for i in keep], values=rung.values[keep])
        f_tr = Fitter(train, fitter.problem.model_path, dc.replace(ds, tests=[t for t in ds.tests if t.name != k]), step)
        fit_tr = f_tr.fit(max_iter=iterations)
        values = rung.values.copy()
        values[keep] = fit_tr.rung.values
        own = [i for i, p in enumerate(rung.params) if p.test == k or (p.test is None and p.path.startswith(ORIENTATION))]
        sel = [i for i, p in enumerate(rung.params) if p.test in (None, k)]
        test_rung = dc.replace(rung, params=[rung.params[i] for i in sel], values=values[sel])
        f_k = Fitter(test_rung, fitter.problem.model_path, dc.replace(ds, tests=[t for t in ds.tests if t.name == k]), step)
        free = [sel.index(i) for i in own if rung.params[i].test == k]
        fit_k = f_k.fit(free=free, max_iter=iterations) if free else f_k.fit(free=[], max_iter=0)
        out[k] = fit_k.residuals[k]
        fitter.simulations += f_tr.simulations + f_k.simulations
    return out

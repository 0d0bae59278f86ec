"""The identification engine: objective, IPOP-CMA-ES with checkpoints, standard errors.

Objective (documented in the README): for parameter values θ,

    J(θ) = Σ_tests Σ_channels w_c · mean_t[(y_sim − y_meas)²] / var_t(y_meas)

over the fit window (``skip_s`` after the release dropped), after an optional zero-phase
low-pass of both signals (``lowpass_hz``).  NRMSE per channel = sqrt(mean(r²)/var(y_meas)).

Optimiser: the ``cma`` package's ask/tell loop in the unit cube (bounds handled by cma),
restarted with population doubling (IPOP-CMA-ES, as Oliveto et al. (2017) did), seeded
(drakeiso.optimize.cma_minimise); the state (CMA object, numpy RNG, restart index, best
point, counters) is written atomically after every generation, so ``resume`` continues an
interrupted run with no lost work and ends at the same result as an uninterrupted run.
Candidates of a generation are evaluated in parallel worker processes
(drakeiso.optimize.WorkerPool).  An invalid candidate — a value the model file refuses
(e.g. f0 ≤ 0), a simulation that fails or diverges, a NaN objective — is ranked at
max(INVALID_OBJECTIVE, the generation's worst valid objective) and never becomes the best
point; a search that finds no valid candidate ends with :class:`NoValidCandidate`.

Polish (optional, ``polish_iterations``): Levenberg–Marquardt on the same residuals from
the best CMA-ES point (:func:`least_squares_polish`); deterministic, so resuming still ends
at the uninterrupted result.  Coarse-to-fine windows (optional, ``window_schedule_s``):
CMA-ES searches the first few seconds of each record only, and Levenberg–Marquardt
refines on each longer window in turn (IdentifyOptions.window_schedule_s).

Standard errors: Gauss–Newton sandwich at the optimum, cov = A⁻¹·M·A⁻¹ with A = JᵀJ, J the
Jacobian of the residuals e weighted as the objective weights them (forward differences,
all steps simulated in one batch).  The filtered residuals are far from stationary (the
zero-phase filter's odd extension gives the end samples up to 58× the noise variance), so
M is built from the UNFILTERED residuals ρ, read as stationary within each test, and the
filter applied exactly: M = Σ_tests Kᵀ·Σ_ρ·K with K = Fᵀ·J, F the low-pass and skipped start
as a matrix (Objective.filter_matrix).  Σ_ρ's auto- and cross-channel covariances at lags
up to L = :func:`hac_lag` are estimated from ρ, corrected for the fit's own projection
(ρ = (I − U·A⁻¹·Kᵀ)·ε, U the Jacobian of ρ: the fit absorbs the noise where J lives) and
Hann-tapered (:func:`_residual_sandwich`).  They count the residuals' correlation in time —
by any systematic misfit as well as by the noise — instead of assuming independent samples.
Checked against the exact covariance of a linear estimator (tests/test_standard_errors.py:
0.98–0.99) and of the stage-1 estimator under white sensor noise
(scripts/check_standard_errors.py: 1.2–2.6× conservative there, because the raw residual
also carries the model's stick–slip misfit at 5–20 Hz, 80–140× the noise's power density,
which the sandwich counts as noise; a guard-band low-pass of ρ at 2–8·f_lp removed that but
biased the linear check low, 0.75–0.94, through the record ends, and was not adopted).
Channels of weight 0 are left out.

Identifiability (:func:`identifiability`): A is eigen-decomposed in range-scaled parameters;
a direction whose curvature is below VALLEY_EIGENVALUE_RATIO of the largest is a valley, and
the standard errors along it are widened to the Δχ² = 1 half-width from its eigenvalue
(clipped to the bounds' width); parameters in a valley are reported ``identifiable: false``,
those correlated beyond |ρ| > CORRELATION_LIMIT ``se_reliable: false`` with the partner and ρ.
"""
from __future__ import annotations

import dataclasses as dc
import math
import os
import pickle
import sys
import time
from pathlib import Path

import numpy as np
import scipy.signal

from drakeiso.io.atomic import atomic_write_bytes, atomic_write_json
from drakeiso.optimize import (NUMERICAL_FAILURES, CMAOptions, Damping, Point, SearchState, WorkerPool,
                               cma_minimise, levenberg_marquardt)

INVALID_OBJECTIVE = 1e6
"""What the search ranks an invalid candidate at, at least (a model the file's checks
refuse, an integrator failure, a NaN or infinite objective: drakeiso.optimize.penalised)."""


def lowpass(y: np.ndarray, fs_hz: float, fc_hz: float) -> np.ndarray:
    """Zero-phase 4th-order Butterworth low-pass along axis 0 (fc_hz ≤ 0: unchanged); scipy's
    default odd extension of the record.  Reading: that extension weights the first and last
    samples' noise (low-passed white noise has 58× its median variance there, measured at
    2 Hz / 200 Hz), so the objective leans on the first samples after the release — where, on
    the centre-of-mass channels, the rigid model is exact by momentum balance; a zero
    extension (tried) left the u0–f2 valley open on flexible data (f2 −41 %).
    The standard errors use this filter exactly (:func:`gauss_newton_errors`)."""
    if fc_hz <= 0 or fc_hz >= 0.5 * fs_hz:
        return y
    sos = scipy.signal.butter(4, fc_hz, fs=fs_hz, output="sos")
    return scipy.signal.sosfiltfilt(sos, y, axis=0)


@dc.dataclass
class Fit:
    """Per-test residual statistics."""

    objective: float
    nrmse: dict  # test -> {channel: nrmse}


class Objective:
    """Filtered, weighted, variance-normalised squared error of predictions against data."""

    def __init__(self, measured: dict, fs_hz: float, channel_names: dict, lowpass_hz=0.0, skip_s=0.0,
                 weights=None, rest_before_s=0.0, held=None, release_midpoint=True):
        """``held``: optional {test: (n_pre, n_channels)} measured samples before each
        record's start (a release test's hold, m/s²), which the measured signal's low-pass
        sees in its ``rest_before_s`` lead instead of zeros (:meth:`_filter`).
        ``release_midpoint``: with a lead, a prediction's first sample is read as the
        midpoint of the step from rest (IdentifyOptions.release_sample)."""
        self.fs, self.fc = fs_hz, lowpass_hz
        self.start = int(round(skip_s * fs_hz))
        self.lead = int(round(rest_before_s * fs_hz)) if lowpass_hz > 0 else 0
        self.midpoint = bool(release_midpoint) and self.lead > 0
        self.raw = {k: np.asarray(v, float) for k, v in measured.items()}
        self.held = {k: self._lead_block(np.asarray(v, float), self.raw[k].shape[1:])
                     for k, v in (held or {}).items() if k in self.raw and v is not None and len(v)}
        self.meas = {k: self._filter(v, self.held.get(k))[self.start:] for k, v in self.raw.items()}
        self.names = channel_names
        w = weights or {}
        self.w = {k: np.array([w.get(c, 1.0) for c in channel_names[k]]) for k in measured}
        self.var = {k: np.maximum(np.var(m, axis=0), 1e-30) for k, m in self.meas.items()}

    def _lead_block(self, held: np.ndarray, shape) -> np.ndarray:
        """The last ``lead`` held samples, the earliest one repeated before them if the hold
        is shorter."""
        held = held.reshape((-1,) + tuple(shape))[-self.lead:] if self.lead else held[:0]
        if 0 < len(held) < self.lead:
            held = np.concatenate([np.repeat(held[:1], self.lead - len(held), 0), held], axis=0)
        return held

    def _filter(self, y: np.ndarray, held: np.ndarray | None = None) -> np.ndarray:
        """The low-pass of ``y`` (n, ...) with ``lead`` samples before it, cut back to its n
        samples (IdentifyOptions.rest_before_s): rest (zeros), which is what a simulation
        starting at the release holds, or the record's own ``held`` samples (its hold before
        the release), so that the measured step at the release is filtered whole, as the
        recorder's own filter left it.  Linear in y."""
        if self.lead <= 0:
            return lowpass(y, self.fs, self.fc)
        y = np.asarray(y, float)
        pad = held if held is not None else np.zeros((self.lead,) + y.shape[1:])
        return lowpass(np.concatenate([pad, y], axis=0), self.fs, self.fc)[self.lead:]

    def _on_record(self, test: str, predicted: np.ndarray) -> np.ndarray:
        """The prediction cut to the measured record's length (a failed or short run is
        padded with its last value); with ``midpoint``, its first sample halved: the
        simulation starts from rest at the release, and an anti-aliased record samples that
        step at its midpoint (IdentifyOptions.release_sample)."""
        n = len(self.raw[test])
        p = np.asarray(predicted, float)[:n]
        if len(p) < n:
            p = np.vstack([p, np.repeat(p[-1:], n - len(p), 0)])
        if self.midpoint:
            p = p.copy()
            p[0] *= 0.5
        return p

    def residuals(self, test: str, predicted: np.ndarray) -> np.ndarray:
        return self._filter(self._on_record(test, predicted))[self.start:] - self.meas[test]

    def raw_residuals(self, test: str, predicted: np.ndarray) -> np.ndarray:
        """Unfiltered residuals over the whole record (the skipped start included)."""
        return self._on_record(test, predicted) - self.raw[test]

    def filter_matrix(self, test: str, columns: slice = slice(None)) -> np.ndarray:
        """F (n_fit × n_raw, or the given columns) with residuals(test, p) =
        F·raw_residuals(test, p): the low-pass and the skipped start as a matrix, from the
        filter's responses to unit impulses."""
        n = len(self.raw[test])
        cols = np.arange(n)[columns]
        E = np.zeros((n, len(cols)))
        E[cols, np.arange(len(cols))] = 1.0
        return self._filter(E)[self.start:]

    def filter_transpose(self, test: str, X: np.ndarray, block: int = 256) -> np.ndarray:
        """Fᵀ·X (n_raw × m) for X (n_fit × m), built ``block`` columns of F at a time (memory
        n·block, not n², for long records)."""
        n = len(self.raw[test])
        return np.vstack([self.filter_matrix(test, slice(i, min(n, i + block))).T @ X for i in range(0, n, block)])

    def fit(self, predictions: dict) -> Fit:
        J, nr = 0.0, {}
        for k, p in predictions.items():
            r = self.residuals(k, p)
            mse = np.mean(r ** 2, axis=0) / self.var[k]
            J += float(np.sum(self.w[k] * mse))
            nr[k] = {c: float(np.sqrt(m)) for c, m in zip(self.names[k], mse)}
        return Fit(J, nr)

    def whitened(self, predictions: dict, scale: dict) -> np.ndarray:
        """Residuals divided by per-channel RMS ``scale`` (from the optimum), stacked; the
        channels of weight 0 (left out of the objective) are left out here too."""
        return np.concatenate([(self.residuals(k, p) / scale[k])[:, self.w[k] > 0].ravel()
                               for k, p in predictions.items()])

    def series_lengths(self, predictions: dict) -> list:
        """(samples, channels of weight > 0) per test, in the order ``whitened`` stacks them."""
        return [(len(self.meas[k]), int(np.sum(self.w[k] > 0))) for k in predictions]


# ---------------------------------------------------------------------------------------
# Parallel evaluation: each worker builds its own problem once (Drake objects stay there).
# ---------------------------------------------------------------------------------------
_WORKER = {}


def _init_worker(factory):
    _WORKER["problem"] = factory()


def _eval_worker(values_list):
    return _WORKER["problem"].objectives_of(values_list)


def _configure(problem, window_s, integrator):
    if getattr(problem, "window_s", None) != window_s:
        problem.set_fit_window(window_s)
    problem.set_integrator(*integrator)
    return problem


def _predict_batch(problem, values_list):
    try:
        return problem.predict_many(values_list)
    except NUMERICAL_FAILURES:  # a wild candidate broke the batch: the batch has no result
        return [None] * len(values_list)


def _predict_worker(window_s, integrator, values_list):
    return _predict_batch(_configure(_WORKER["problem"], window_s, integrator), values_list)


class Evaluator:
    """Evaluates objective values of many parameter vectors, in parallel if workers > 1
    (drakeiso.optimize.WorkerPool)."""

    def __init__(self, factory, workers: int):
        self.factory = factory
        self.pool = WorkerPool(workers, _init_worker, (factory,))
        self.local = None

    def __enter__(self):
        self.pool.__enter__()
        return self

    def __exit__(self, *exc):
        self.pool.__exit__(*exc)

    def problem(self):
        if self.local is None:
            self.local = self.factory()
        return self.local

    def __call__(self, values_list):
        if not self.pool.running:
            return self.problem().objectives_of(values_list)
        return self.pool.map_split(_eval_worker, values_list)

    def predict_many(self, values_list, window_s: float, integrator: tuple) -> list:
        """Predictions of each candidate (None where its batch failed) on the first
        ``window_s`` s with ``integrator`` = (fixed step s, accuracy).  Fixed-step batches are
        split over the workers (a copy's result does not depend on its batch); an
        error-controlled batch shares one step sequence, so it runs here, in one batch,
        whatever the number of workers."""
        if not self.pool.running or integrator[0] <= 0:
            return _predict_batch(_configure(self.problem(), window_s, integrator), values_list)
        return self.pool.map_split(_predict_worker, values_list, window_s, integrator)


# ---------------------------------------------------------------------------------------
# IPOP-CMA-ES with checkpoints
# ---------------------------------------------------------------------------------------
CHECKPOINT = "checkpoint.pkl"


def _progress(st: SearchState, rate: float, popsize: int):
    if os.environ.get("DRAKEISO_QUIET"):
        return
    msg = (f"\rrestart {st.restart} | gen {st.generations:4d} | pop {popsize:3d} | "
           f"best {st.best_f:.4e} | evals {st.evaluations:6d} | {rate:6.2f} evals/s")
    print(msg, end="", file=sys.stderr, flush=True)


def cma_search(evaluate, x0, params, opts, out_dir: Path, resume: bool, stop_after_generations=None):
    """Minimise in [0,1]^n with IPOP-CMA-ES (drakeiso.optimize.cma_minimise: every run from
    ``x0`` with ``opts.sigma0``, population ``opts.popsize`` (0: 4 + 3 ln n) doubled per
    restart, seed ``opts.seed`` + 1000·restart, at most ``opts.max_evaluations`` in all);
    the state and numpy's global RNG are checkpointed after every generation.  Returns the
    final SearchState."""
    ckpt = out_dir / CHECKPOINT
    st = None
    if resume and ckpt.exists():
        st = pickle.loads(ckpt.read_bytes())
        np.random.set_state(st.rng_state)
    n = len(x0)
    copts = CMAOptions(sigma0=opts.sigma0, popsize=opts.popsize or (4 + int(3 * math.log(n))), seed=opts.seed,
                       seed_stride=1000, restarts=opts.restarts, tolfun=opts.tol_fun, tolx=opts.tol_x,
                       max_evaluations=opts.max_evaluations, penalty=INVALID_OBJECTIVE)

    def checkpoint(st, es, n_evaluated, dt):
        _progress(st, n_evaluated / max(dt, 1e-9), es.popsize)
        st.rng_state = np.random.get_state()
        atomic_write_bytes(ckpt, pickle.dumps(st))

    st = cma_minimise(evaluate, lambda run: x0, copts, st, checkpoint, stop_after_generations)
    if not os.environ.get("DRAKEISO_QUIET"):
        print(file=sys.stderr)
    return st


def whitened_jacobian(problem, values: np.ndarray, params, objective: Objective):
    """(base prediction, scale, e0, J, steps, their predictions): the whitened residuals e0
    at ``values`` and their forward-difference Jacobian J (1e-4 of each range, backward at
    the upper bound; all steps in one batch when the problem has ``predict_many``).  The
    scale is the objective's own weighting, √(var_c / w_c) per channel, so that a sandwich
    on e is the covariance of the estimator that was actually computed."""
    base = problem.predict(values)
    scale = {k: np.sqrt(objective.var[k] / np.where(objective.w[k] > 0, objective.w[k], 1.0)) for k in base}
    e0 = objective.whitened(base, scale)
    steps = []
    for j, p in enumerate(params):
        h = 1e-4 * (p.upper - p.lower)
        v = values.copy()
        v[j] = v[j] + h if v[j] + h <= p.upper else v[j] - h
        steps.append(v)
    many = getattr(problem, "predict_many", None)
    preds = many(steps) if many is not None else [problem.predict(v) for v in steps]
    J = np.column_stack([(objective.whitened(pr, scale) - e0) / (v[j] - values[j])
                         for j, (v, pr) in enumerate(zip(steps, preds))])
    return base, scale, e0, J, steps, preds


def gauss_newton_sandwich(problem, values: np.ndarray, params, objective: Objective):
    """(cov, A, M) at ``values``: the sandwich covariance cov = A⁺·M·A⁺ (parameter units²),
    the Gauss–Newton matrix A = JᵀJ of the whitened residuals and the meat M = Σ_tests
    Kᵀ·Σ_ρ·K (see module docstring; A⁺ the pseudo-inverse).  None when A cannot be inverted."""
    base, scale, e0, J, steps, preds = whitened_jacobian(problem, values, params, objective)

    def raw(pred):  # unfiltered residuals, whitened and stacked as Objective.whitened stacks them
        return np.concatenate([(objective.raw_residuals(k, p) / scale[k])[:, objective.w[k] > 0].ravel()
                               for k, p in pred.items()])

    rho = raw(base)
    U = np.zeros((len(rho), len(values)))  # the Jacobian of the unfiltered residuals
    for j, (v, pr) in enumerate(zip(steps, preds)):
        U[:, j] = (raw(pr) - rho) / (v[j] - values[j])
    A = J.T @ J
    try:
        Ainv = np.linalg.pinv(A)
    except np.linalg.LinAlgError:
        return None
    # the meat from the UNFILTERED residuals ρ = (I − U·A⁻¹·Kᵀ)·ε, which are close to
    # stationary (sensor noise, misfit), carried through the exact filter F (K = FᵀJ):
    # M = Σ_tests Kᵀ·Σ_raw·K
    K, lengths, i = [], [], 0
    for k in base:  # in the order Objective.whitened stacks them
        n_f, nch = len(objective.meas[k]), int(np.sum(objective.w[k] > 0))
        Kk = objective.filter_transpose(k, J[i:i + n_f * nch].reshape(n_f, -1))  # (n_raw, nch·p)
        K.append(Kk.reshape(-1, J.shape[1]))
        i += n_f * nch
        lengths.append((len(Kk), nch))
    M = _residual_sandwich(np.vstack(K), rho, lengths, hac_lag(objective), Ainv, U=U)
    return Ainv @ M @ Ainv, A, M


def gauss_newton_uncertainty(problem, values: np.ndarray, params, objective: Objective) -> "Uncertainty":
    """Standard errors of ``values`` with the identifiability check (:func:`identifiability`)."""
    out = gauss_newton_sandwich(problem, values, params, objective)
    if out is None:
        return Uncertainty.unavailable(len(values))
    return identifiability(*out, params)


def gauss_newton_errors(problem, values: np.ndarray, params, objective: Objective) -> np.ndarray:
    """Standard errors of ``values`` (same units), see module docstring; along a valley of
    the objective they are the widened ones of :func:`identifiability`."""
    return gauss_newton_uncertainty(problem, values, params, objective).standard_errors


VALLEY_EIGENVALUE_RATIO = 1e-6
"""A direction of the range-scaled Gauss–Newton matrix whose eigenvalue is below this
fraction of the largest is a valley: its curvature is too small next to the others for the
sandwich (which inverts it) to be trusted — a standard error 10³× (in range units) the best
determined combination's."""
CORRELATION_LIMIT = 0.99
"""|ρ| above which two parameters are reported as correlated (their SEs are not reliable
one by one: the data fix a combination of them)."""
VALLEY_COMPONENT = 0.1
"""A parameter takes part in a valley when its component of the unit (range-scaled) valley
eigenvector is at least this (1 % of its squared length)."""


@dc.dataclass
class Uncertainty:
    """Standard errors with the identifiability check (:func:`identifiability`); arrays
    in the parameters' order and units."""

    standard_errors: np.ndarray  # √diag(covariance), widened along valleys (SI)
    local_standard_errors: np.ndarray  # √diag of the sandwich as computed (SI)
    covariance: np.ndarray  # widened covariance (SI²)
    correlation: np.ndarray  # from ``covariance``
    eigenvalue_ratios: np.ndarray  # λ_i/λ_max of the range-scaled A, ascending
    valleys: list  # dicts: eigenvalue_ratio, direction (scaled), half_width (SI), unbounded
    identifiable: np.ndarray  # bool: takes part in no valley
    se_reliable: np.ndarray  # bool: identifiable and correlated with no other parameter

    @classmethod
    def unavailable(cls, p: int) -> "Uncertainty":
        nan = np.full(p, np.nan)
        return cls(nan, nan, np.full((p, p), np.nan), np.full((p, p), np.nan), nan, [],
                   np.zeros(p, bool), np.zeros(p, bool))

    def correlated_pairs(self, limit: float = CORRELATION_LIMIT) -> list:
        """(i, j, ρ_ij) for i < j with |ρ_ij| > ``limit``, strongest first."""
        R, p = self.correlation, len(self.standard_errors)
        pairs = [(i, j, float(R[i, j])) for i in range(p) for j in range(i + 1, p) if abs(R[i, j]) > limit]
        return sorted(pairs, key=lambda t: -abs(t[2]))

    def report(self, names: list) -> dict:
        """The JSON form (result.json's ``identifiability``), parameters by name."""
        pairs = self.correlated_pairs()
        per = {}
        for j, n in enumerate(names):
            with_ = {names[b if a == j else a]: r for a, b, r in pairs if j in (a, b)}
            unbounded = any(v["unbounded"] and abs(v["direction"][j]) >= VALLEY_COMPONENT for v in self.valleys)
            per[n] = {"identifiable": bool(self.identifiable[j]), "se_reliable": bool(self.se_reliable[j]),
                      "unbounded": unbounded, "local_standard_error": float(self.local_standard_errors[j]),
                      "correlated_with": with_}
        return {
            "scaling": "each parameter divided by its range (upper - lower)",
            "eigenvalue_ratio_limit": VALLEY_EIGENVALUE_RATIO, "correlation_limit": CORRELATION_LIMIT,
            "eigenvalue_ratios": [float(r) for r in self.eigenvalue_ratios],
            "valleys": [{"eigenvalue_ratio": v["eigenvalue_ratio"], "unbounded": v["unbounded"],
                         "direction": dict(zip(names, v["direction"])),
                         "half_width": dict(zip(names, v["half_width"]))} for v in self.valleys],
            "correlated": [{"parameters": [names[a], names[b]], "rho": r} for a, b, r in pairs],
            "parameters": per}


def identifiability(cov: np.ndarray, A: np.ndarray, M: np.ndarray, params) -> Uncertainty:
    """The conditioning check of the Gauss–Newton matrix, and intervals widened along its
    valleys.

    In range-scaled parameters θ̃_j = θ_j/r_j (r_j = upper − lower, D = diag r):
    Ã = D·A·D = Σ_i λ_i·v_i·v_iᵀ, M̃ = D·M·D, C̃ = D⁻¹·cov·D⁻¹.  A direction with
    λ_i < VALLEY_EIGENVALUE_RATIO·λ_max is a valley; the others are well determined.

    Reading of the interval along a valley v: the half-width t (scaled units) at which the
    objective rises by the noise-consistent amount, Δχ² = λ·t²/s² = 1, i.e. t = s/√λ from
    the eigenvalue itself (the pseudo-inverse of the sandwich drops a numerically null
    direction, which would present it as exact), with the effective noise variance per unit
    curvature pooled over the well-determined directions, s² = Σ_well v_iᵀM̃v_i / Σ_well λ_i
    (= σ² for white noise of variance σ² in whitened units, where M = σ²·A).  t is clipped
    to 1/max_j|v_j|, the move along v that shifts no parameter by more than its whole range
    (the prior range): such a valley is ``unbounded``.  The widened covariance is
    C̃_w = P·C̃·P + Σ_valleys t²·v·vᵀ (P the projector on the well-determined directions);
    without a valley it is the sandwich unchanged.  Correlations come from C̃_w."""
    p = len(A)
    r = np.array([float(q.upper - q.lower) for q in params])
    se_local = np.sqrt(np.clip(np.diag(cov), 0, None))
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(cov))):
        out = Uncertainty.unavailable(p)
        out.local_standard_errors = se_local
        return out
    lam, V = np.linalg.eigh(r[:, None] * A * r[None, :])
    lam_max = lam[-1]
    ratios = lam / lam_max if lam_max > 0 else np.zeros(p)
    weak = ratios < VALLEY_EIGENVALUE_RATIO
    identifiable = np.ones(p, bool)
    covw, valleys = cov, []
    if np.any(weak):
        Ms = r[:, None] * M * r[None, :]
        well = ~weak
        s2 = float(np.einsum("ji,jk,ki->", V[:, well], Ms, V[:, well]) / np.sum(lam[well])) if np.any(well) else 0.0
        Cs = cov / np.outer(r, r)
        P = V[:, well] @ V[:, well].T
        Cw = P @ Cs @ P
        for i in np.flatnonzero(weak):
            v = V[:, i]
            v = v * np.sign(v[np.argmax(np.abs(v))])  # largest component positive
            t_max = 1.0 / np.max(np.abs(v))
            t = math.sqrt(max(s2, 0.0) / lam[i]) if lam[i] > 0 else math.inf
            unbounded = not t < t_max
            t = min(t, t_max)
            Cw = Cw + t * t * np.outer(v, v)
            identifiable &= np.abs(v) < VALLEY_COMPONENT
            valleys.append({"eigenvalue_ratio": float(ratios[i]), "direction": [float(x) for x in v],
                            "half_width": [float(x) for x in t * v * r], "unbounded": bool(unbounded)})
        covw = Cw * np.outer(r, r)
    se = np.sqrt(np.clip(np.diag(covw), 0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        R = covw / np.outer(se, se)
    R = np.where(np.isfinite(R), R, 0.0)
    out = Uncertainty(se, se_local, covw, R, ratios, valleys, identifiable, identifiable.copy())
    for a, b, _ in out.correlated_pairs():
        out.se_reliable[[a, b]] = False
    return out


def hac_lag(objective: Objective) -> int:
    """Lag window L (samples) of the residual covariance: eight correlation lengths of
    low-passed white noise, 8·f_s/(2·f_lp), when the objective low-passes; else the
    Newey–West rule 4·(N/100)^(2/9)."""
    n = min(len(m) for m in objective.meas.values())
    nw = int(4 * (n / 100.0) ** (2.0 / 9.0))
    return max(nw, int(round(8 * objective.fs / (2 * objective.fc)))) if objective.fc > 0 else nw


def _residual_sandwich(J: np.ndarray, r: np.ndarray, lengths: list, lag: int, Ainv: np.ndarray,
                       passes: int = 2, U: np.ndarray | None = None) -> np.ndarray:
    """M = JᵀΣJ (p×p) for residuals r = (I − H)·ε, H = U·A⁻¹·Jᵀ (U = J by default), ε
    stationary within a test.

    Σ per test: Γ_k[c, d] = E ε_{t,c} ε_{t+k,d}, estimated as Γ̂_k = Σ_t r_{t,c} r_{t+k,d}/(n − k)
    plus the projection correction Δ_k = [HΣ + ΣHᵀ − HΣHᵀ] summed along lag k /(n − k)
    (E r rᵀ = (I − H)Σ(I − H)ᵀ: the fit absorbs the noise where J lives), with Σ the current
    estimate, ``passes`` times (a fixed-point iteration; two passes are within 1 % of its
    limit), tapered by the Hann window w_k = ½(1 + cos(πk/(L + 1))), k ≤ L.  ``J``, ``U``, ``r``:
    rows stacked test by test with the channels interleaved as Objective.whitened stacks
    them; ``lengths``: (samples, channels) of each test; ``Ainv``: the fit's (JᵀJ)⁻¹.  Lag
    sums by FFT."""
    U = J if U is None else U
    p, i, tests = J.shape[1], 0, []
    for n, nch in lengths:  # per test: J as (n, channels, p), r as (n, channels), L, window
        L = min(lag, n - 1)
        tests.append((slice(i, i + n * nch), n, nch, L, 0.5 * (1.0 + np.cos(np.pi * np.arange(L + 1) / (L + 1)))))
        i += n * nch
    split = lambda X, t: X[t[0]].reshape(t[1], t[2], -1)
    raw = []
    for t in tests:
        x = split(r[:, None], t)[..., 0]
        raw.append(_lag_products(x, x, t[3]) / (t[1] - np.arange(t[3] + 1))[:, None, None])
    gammas = raw
    for _ in range(passes):
        Q = np.zeros_like(J)  # Σ·J with the current windowed estimate
        for t, G in zip(tests, gammas):
            Q[t[0]] = _toeplitz_apply(G * t[4][:, None, None], split(J, t)).reshape(-1, p)
        P, QA = U @ Ainv, Q @ Ainv
        PM = P @ (J.T @ Q)  # HΣHᵀ = P·(JᵀΣJ)·Pᵀ
        gammas = []
        for t, G in zip(tests, raw):
            Ug, Pg, Qg, QAg, PMg = (split(X, t) for X in (U, P, Q, QA, PM))
            delta = _lag_traces(Pg, Qg, t[3]) + _lag_traces(QAg, Ug, t[3]) - _lag_traces(Pg, PMg, t[3])
            gammas.append(G + delta / (t[1] - np.arange(t[3] + 1))[:, None, None])
    M = np.zeros((p, p))
    for t, G in zip(tests, gammas):
        n, nch, L = t[1:4]
        Jm = split(J, t).reshape(n, -1)
        C = _lag_products(Jm, Jm, L).reshape(L + 1, nch, p, nch, p)
        T = np.einsum("k,kcd,kcpdq->kpq", t[4], G, C)
        M += T[0] + (T[1:] + T[1:].transpose(0, 2, 1)).sum(axis=0)
    return M


def _lag_products(X: np.ndarray, Y: np.ndarray, L: int) -> np.ndarray:
    """out[k, i, j] = Σ_t X[t, i]·Y[t + k, j] for k = 0…L (X, Y: (n, ·)), by FFT."""
    n = len(X)
    m = 1 << int(math.ceil(math.log2(n + L + 1)))
    Xf, Yf = np.fft.rfft(X, m, axis=0), np.fft.rfft(Y, m, axis=0)
    return np.fft.irfft(np.conj(Xf)[:, :, None] * Yf[:, None, :], m, axis=0)[:L + 1]


def _lag_traces(X: np.ndarray, Y: np.ndarray, L: int) -> np.ndarray:
    """out[k, c, d] = Σ_t Σ_j X[t, c, j]·Y[t + k, d, j] (X, Y: (n, channels, j)), by FFT."""
    n = len(X)
    m = 1 << int(math.ceil(math.log2(n + L + 1)))
    Xf, Yf = np.fft.rfft(X, m, axis=0), np.fft.rfft(Y, m, axis=0)
    return np.fft.irfft(np.einsum("fcj,fdj->fcd", np.conj(Xf), Yf), m, axis=0)[:L + 1]


def _toeplitz_apply(K: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(Σ·X)_t = K_0·X_t + Σ_{k≥1} (K_k·X_{t+k} + K_kᵀ·X_{t−k}) for K: (L+1, c, c), X: (n, c, j);
    the block-Toeplitz product by FFT (zero outside the record)."""
    n, L = len(X), len(K) - 1
    m = 1 << int(math.ceil(math.log2(n + 2 * L + 1)))
    kern = np.zeros((m,) + K.shape[1:])
    kern[:L + 1] = K  # Σ_m kern[m]·X_{t+m}: m ≥ 0 from K_k, m < 0 (wrapped) from K_kᵀ
    kern[m - L:] = K[1:][::-1].transpose(0, 2, 1)
    Kf, Xf = np.fft.fft(kern, axis=0), np.fft.fft(X, m, axis=0)
    return np.fft.ifft(np.einsum("fcd,fdj->fcj", np.conj(Kf), Xf), axis=0)[:n].real


def _weighted_residuals(objective: Objective, predictions: dict) -> np.ndarray:
    """e with ‖e‖² = J: residuals scaled by √(w_c / (N·var_c)), stacked."""
    out = []
    for k, p in predictions.items():
        r = objective.residuals(k, p)
        out.append((r * np.sqrt(objective.w[k] / (len(r) * objective.var[k]))).ravel())
    return np.concatenate(out)


POLISH_DAMPING = Damping(initial=1e-3, factors=(1e-2, 1e-1, 1.0, 1e1, 1e2), reject_factor=1e3, give_up=0.0)
"""Damping schedule of :func:`least_squares_polish` (retries: its ``retries`` argument).  An
iteration whose retries all fail ends the refinement (give_up 0): the next Jacobian would be
formed at the same point, i.e. be the same one."""


def least_squares_polish(problem, params, x0: np.ndarray, iterations: int, h: float = 1e-3,
                         tol: float = 1e-9, retries: int = 2, predict_many=None):
    """Levenberg–Marquardt on the weighted residuals, in the normalised [0, 1] space
    (drakeiso.optimize.levenberg_marquardt).

    An iteration simulates x + h·e_j (forward-difference Jacobian, steps reversed at the
    upper bound) and, in one batch, the steps (JᵀJ + m·diag JᵀJ) δ = −Jᵀe for the five
    damping values m ∈ μ·{10⁻², 10⁻¹, 1, 10, 10²} (μ₀ = 10⁻³); the best is kept (μ ← its m)
    if it lowers J.  If none does, the same Jacobian is tried again with μ·10³ (at most
    ``retries`` times) before the iteration counts as failed.  Stops after ``iterations``,
    when an accepted step improves J by less than ``tol`` relatively, or when a Jacobian
    step fails.  Returns (x, J, evaluations).

    h = 10⁻³ of each range: at the search's fixed step the residuals move in small jumps
    with the discretised stick–slip switching, and with 10⁻⁴ those jumps made the Jacobian
    wrong often enough that most iterations were rejected (Solarino stage 1, flexible data:
    3 of 8 accepted).  ``predict_many(values_list)`` (default: the problem's, one batch)
    may spread the simulations over workers; it returns None for a failed candidate.  A
    candidate the model file refuses, or whose residuals are not finite, is invalid."""
    from drakeiso.identify.params import values_of

    predict = predict_many or (lambda vs: _predict_batch(problem, vs))
    evaluations = 0

    def evaluate(xs):
        nonlocal evaluations
        evaluations += len(xs)
        ok = []
        for i, x in enumerate(xs):
            try:
                problem.model_for(values_of(params, x))
                ok.append(i)
            except NUMERICAL_FAILURES:  # the model refuses the candidate (InputError)
                pass
        points = [None] * len(xs)
        if ok:
            for i, pr in zip(ok, predict([values_of(params, xs[i]) for i in ok])):
                if pr is not None:
                    e = _weighted_residuals(problem.objective, pr)
                    if np.all(np.isfinite(e)):
                        points[i] = Point(float(e @ e), e)
        return points

    def jacobian(x, p):
        steps = []
        for j in range(len(x)):
            xj = x.copy()
            xj[j] += h if x[j] + h <= 1.0 else -h
            steps.append(xj)
        points = evaluate(steps)
        if any(q is None for q in points):
            return None
        return np.column_stack([(q.r - p.r) / (s[j] - x[j]) for j, (s, q) in enumerate(zip(steps, points))])

    x = np.clip(np.asarray(x0, float), 0.0, 1.0)
    damping = dc.replace(POLISH_DAMPING, retries=retries)
    from drakeiso.progress import lm_progress
    x, p, _ = levenberg_marquardt(evaluate, jacobian, x, evaluate([x])[0], iterations, damping, tol,
                                  log=lm_progress("polish", iterations))
    return x, (p.cost if p is not None else math.inf), evaluations


@dc.dataclass
class IdentificationResult:
    """Estimator output (plain object; ``as_dict`` is what result.json holds)."""

    parameters: dict  # name -> value (SI)
    standard_errors: dict  # name -> value
    objective: float
    nrmse: dict  # test -> channel -> value
    evaluations: int
    generations: int
    restarts: int
    wall_time_s: float
    history: list
    identifiability: dict = dc.field(default_factory=dict)
    """Uncertainty.report: the conditioning check, correlated pairs, valleys with their
    widened half-widths, and per parameter ``identifiable``, ``se_reliable``, the local SE
    (empty when the standard errors were not computed)."""

    def as_dict(self) -> dict:
        return dc.asdict(self)


class _WindowedFactory:
    """A problem factory whose problems fit the first ``window_s`` seconds (picklable)."""

    def __init__(self, inner, window_s: float):
        self.inner, self.window_s = inner, window_s

    def __call__(self):
        return self.inner().set_fit_window(self.window_s)


class NoValidCandidate(ValueError):
    """Every candidate of the search was invalid (see INVALID_OBJECTIVE)."""

    def __init__(self, evaluations: int):
        self.evaluations = evaluations
        super().__init__(f"none of the {evaluations} candidates CMA-ES tried within the bounds was a valid "
                         "model that integrates (the model file refuses them, or the simulation fails or "
                         "diverges): narrow the bounds or lower the step")


POLISH_CHECKPOINT = "polish.pkl"
FINAL_ITERATIONS = 3
"""Levenberg–Marquardt iterations of the error-controlled refinement (options.final_accuracy)
after the fixed-step one on the final window: it only removes the fixed step's small bias
(an error-controlled batch cannot be split over workers, and 40 iterations of it took
over 10 minutes on the Solarino stage 1)."""


def run_identification(factory, params, opts, out_dir, resume=False, workers=None,
                       stop_after_generations=None, errors=True) -> IdentificationResult | None:
    """Full pipeline: search (checkpointed), polish, standard errors, result.json.

    ``factory()`` builds a problem with ``objectives_of(values_list)``, ``predict(values)`` ->
    {test: (n, nch)}, ``objective`` (an :class:`Objective`), ``set_integrator(step_s,
    accuracy, newmark_step_s)`` for the refinements, and ``set_fit_window(s)`` when
    ``opts.window_schedule_s`` is used.  With a schedule, CMA-ES runs on its first window
    and Levenberg–Marquardt refines on each following window and on ``fit_window_s``
    (IdentifyOptions.window_schedule_s); each refined window is checkpointed too.  Returns
    None if stopped early."""
    from drakeiso.identify.params import unit_vector, values_of

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    x0 = unit_vector(params, [p.initial for p in params])
    nworkers = workers if workers is not None else (opts.workers or os.cpu_count() or 1)
    windows = list(opts.window_schedule_s) + [opts.fit_window_s] if opts.window_schedule_s else []
    search_factory = _WindowedFactory(factory, windows[0]) if windows else factory
    with Evaluator(search_factory, nworkers) as ev:
        st = cma_search(lambda X: ev([values_of(params, x) for x in X]), x0, params, opts, out_dir,
                        resume, stop_after_generations)
        if not st.done:
            return None
        if not st.found_valid:
            raise NoValidCandidate(st.evaluations)
        prob = ev.problem()
        t0 = time.time()
        x, evaluations = st.best_x, st.evaluations
        if opts.polish_iterations > 0:
            ckpt = out_dir / POLISH_CHECKPOINT
            done = pickle.loads(ckpt.read_bytes()) if resume and ckpt.exists() else []
            fixed = (opts.polish_step_s or opts.step_s, opts.accuracy, opts.newmark_step_s)
            stages = [(w, fixed, opts.polish_iterations) for w in (windows or [prob.window_s])]
            if opts.final_accuracy > 0:
                stages.append((stages[-1][0], (0.0, opts.final_accuracy), min(opts.polish_iterations, FINAL_ITERATIONS)))
            for k, (w, integrator, iterations) in enumerate(stages):
                if k < len(done):  # refined before an interruption
                    x, evaluations = done[k]
                    continue
                _configure(prob, w, integrator)
                x, _, n = least_squares_polish(prob, params, x, iterations, tol=opts.polish_tol,
                                               predict_many=lambda vs: ev.predict_many(vs, w, integrator))
                evaluations += n
                done.append((x, evaluations))
                atomic_write_bytes(ckpt, pickle.dumps(done))
        elif windows:
            prob.set_fit_window(windows[-1])
    if opts.final_accuracy > 0:  # (also when every window was refined before a resume)
        prob.set_integrator(0.0, opts.final_accuracy)
    best = values_of(params, x)
    fit = prob.objective.fit(prob.predict(best))
    unc = gauss_newton_uncertainty(prob, best, params, prob.objective) if errors else None
    se = unc.standard_errors if unc is not None else np.full(len(best), np.nan)
    res = IdentificationResult(
        parameters={p.name: float(v) for p, v in zip(params, best)},
        standard_errors={p.name: float(s) for p, s in zip(params, se)},
        objective=fit.objective, nrmse=fit.nrmse, evaluations=evaluations,
        generations=st.generations, restarts=st.restart, wall_time_s=st.wall_s + (time.time() - t0),
        history=st.history,
        identifiability=unc.report([p.name for p in params]) if unc is not None else {})
    atomic_write_json(out_dir / "result.json", res.as_dict())
    return res

"""Stage 1 of Oliveto et al. (2017), Section 2, and any identification that simulates the whole diagram.

The simulated system is the Drake diagram of drakeiso.diagram, built ONCE per test; a
candidate's values are written into the model spec, re-resolved (so derived quantities such
as k_i = M·(2π f_i)² follow) and pushed into the bearing systems' numeric parameters and
the condensed stiffness's [λk, λc] in the context; per-test release amplitudes u0 go into
the initial conditions.  Nothing is rebuilt between evaluations.
"""
from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from drakeiso.diagram import MakeIsolatedBuildingDiagram, bearing_arm_m, bank_specs
from drakeiso.errors import InputError
from drakeiso.identify.base_motion import centre_of_mass_map
from drakeiso.identify.core import Objective
from drakeiso.identify.params import RELEASE_RAMP_PATH, TEST_U0_PATH, apply_paths, load_spec
from drakeiso.io.dataset import check_uniform_sampling, load_dataset
from drakeiso.io.model_file import load_model_spec, model_from_spec
from drakeiso.newmark import NewmarkConfig, newmark_supported
from drakeiso.optimize import NUMERICAL_FAILURES
from drakeiso.simulate import Excitation, Runner



def _excitation(test) -> Excitation:
    if test.kind == "release":
        return Excitation.release(test.initial_displacement_m or 0.0, test.direction)
    if test.kind == "ground_motion":
        return Excitation.ground_motion(test.time_s - test.time_s[0], test.ground_m_s2)
    return Excitation("free")


@dc.dataclass
class ProblemFactory:
    """Picklable recipe of a stage-1 problem (workers rebuild the Drake objects)."""

    model_path: str
    dataset_path: str
    spec_path: str
    tests: list | None = None  # subset of test names (None: all)

    def __call__(self):
        return DiagramProblem(self.model_path, self.dataset_path, self.spec_path, self.tests)


def _combination_map(model, test, weights):
    """(names, A) of the centre-of-mass combination of ``test``'s model channels; sensors of
    weight 0 are left out (IdentifyOptions.channels)."""
    chans = [c for c in test.channel_names if c in set(model.sensor_names())]
    return centre_of_mass_map(model, chans, exclude=[c for c in chans if weights.get(c, 1.0) == 0])


def load_problem_inputs(model_path, dataset_path, spec_path, tests=None):
    """Model spec, validated model, dataset, parameters and options; all checks up front."""
    mspec = load_model_spec(Path(model_path))
    model = model_from_spec(mspec, Path(model_path))
    ds = load_dataset(dataset_path, known_channels=set(model.sensor_names()),
                      ignored_channels=set(model.ignored_channels))
    if tests:
        missing = [t for t in tests if t not in [x.name for x in ds.tests]]
        if missing:
            raise InputError(dataset_path, "tests", f"unknown tests {missing}")
        ds = dc.replace(ds, tests=[t for t in ds.tests if t.name in tests])
    check_uniform_sampling(ds)
    nominal = {t.name: (t.initial_displacement_m or 0.0) for t in ds.tests}
    params, opts = load_spec(spec_path, mspec, [t.name for t in ds.tests], nominal)
    if opts.superstructure:
        if opts.superstructure not in ("rigid", "flexible"):
            raise InputError(spec_path, "options.superstructure", "must be rigid or flexible")
        mspec.superstructure.model = opts.superstructure
        model = model_from_spec(mspec, Path(model_path))
    if opts.channels == "centre_of_mass":
        for t in ds.tests:
            try:
                _combination_map(model, t, opts.weights)
            except ValueError as e:
                raise InputError(spec_path, "options.channels", f"test {t.name}: {e}") from None
    return mspec, model, ds, params, opts


class DiagramProblem:
    """Predictions of the Drake diagram for parameter values, and their objective.

    Candidates are simulated in batches: one diagram holds (candidates × tests) copies of
    the building (drakeiso.diagram ``copies``), so one Python evaluation of each bearing
    system serves them all; release and free-vibration tests share a batch, each
    ground-motion test gets its own (its input differs)."""

    def __init__(self, model_path, dataset_path, spec_path, tests=None):
        self._setup(Path(model_path), *load_problem_inputs(model_path, dataset_path, spec_path, tests))

    def _setup(self, model_path: Path, mspec, model, dataset, params, opts):
        """Build from loaded objects (drakeiso.diagnose builds problems in memory)."""
        self.model_path = Path(model_path)
        self.mspec, self.model, self.dataset, self.params, self.opts = mspec, model, dataset, params, opts
        o = self.opts
        self._combinations = {}  # test -> centre-of-mass map (options.channels)
        self.set_integrator(o.step_s, o.accuracy, getattr(o, "newmark_search_step_s", 0.0) or None)
        self.groups = []
        free = [t for t in self.dataset.tests if t.kind != "ground_motion"]
        if free:
            self.groups.append(free)
        self.groups += [[t] for t in self.dataset.tests if t.kind == "ground_motion"]
        self.set_fit_window(o.fit_window_s)

    def set_integrator(self, step_s: float, accuracy: float, newmark_step_s: float | None = None):
        """A fixed step when ``step_s`` > 0: the Newmark scheme (options.scheme) at
        ``newmark_step_s`` (s; None: options.newmark_step_s) or RK3 at ``step_s`` (s);
        error-controlled RK3 at ``accuracy`` when ``step_s`` is 0 (the batched copies then
        share the step of the worst one)."""
        h = newmark_step_s or self.opts.newmark_step_s
        if getattr(self, "_integrator", None) == (step_s, accuracy, h):
            return self
        self._integrator = (step_s, accuracy, h)
        if step_s > 0 and self._use_newmark():
            dt = min(t.dt_s for t in self.dataset.tests)
            n = max(1, int(np.ceil(dt / h - 1e-9)))
            self.config = NewmarkConfig(time_step_s=dt / n)
        else:
            self.config = (SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=step_s,
                                           use_error_control=False, publish_every_time_step=False)
                           if step_s > 0 else
                           SimulatorConfig(integration_scheme="runge_kutta3", accuracy=accuracy,
                                           max_step_size=0.01, publish_every_time_step=False))
        self._runners = {}  # built again with the new configuration
        return self

    def _use_newmark(self) -> bool:
        scheme = getattr(self.opts, "scheme", "auto")
        if scheme == "rk3":
            return False
        ok = newmark_supported(MakeIsolatedBuildingDiagram(self.model))
        if scheme == "newmark" and not ok:
            raise InputError(self.model_path, "options.scheme",
                             "newmark cannot step this model (TFP or Bouc–Wen bearings, or FPS with other laws); "
                             "use auto or rk3")
        return ok

    def set_fit_window(self, window_s: float):
        """Fit (and simulate) the first ``window_s`` seconds of each record (0: all); the
        objective's normalising variances are those of the measured signals in the window."""
        fs = self.dataset.tests[0].sample_rate_hz
        self.window_s = window_s
        self.n_fit = {t.name: (min(t.n_samples, int(round(window_s * fs)) + 1)
                               if window_s > 0 else t.n_samples) for t in self.dataset.tests}
        o = self.opts
        self.objective = Objective({t.name: self.fit_measured(t)[: self.n_fit[t.name]]
                                    for t in self.dataset.tests}, fs,
                                   {t.name: self.fit_channels(t) for t in self.dataset.tests},
                                   o.lowpass_hz, o.skip_s, o.weights, getattr(o, "rest_before_s", 0.0),
                                   held={t.name: self.fit_held(t) for t in self.dataset.tests},
                                   release_midpoint=getattr(o, "release_sample", "midpoint") == "midpoint")
        return self

    def _combination(self, test):
        """None, or (names, A) of options.channels = centre_of_mass: the combined channels
        and the map from this test's model channels to them (see IdentifyOptions.channels)."""
        if self.opts.channels != "centre_of_mass":
            return None
        if test.name not in self._combinations:
            self._combinations[test.name] = _combination_map(self.model, test, self.opts.weights)
        return self._combinations[test.name]

    def fit_channels(self, test) -> list:
        """Names of the signals the objective compares for ``test``."""
        c = self._combination(test)
        return self._channels(test) if c is None else c[0]

    def fit_measured(self, test) -> np.ndarray:
        """(n, len(fit_channels)) measured signals the objective compares, m/s² (rad/s²)."""
        c = self._combination(test)
        return self._measured(test) if c is None else self._measured(test) @ c[1].T

    def fit_held(self, test):
        """(n_pre, len(fit_channels)) measured samples before the release (the hold the
        dataset trimmed off, TestData.pre_release_m_s2), or None."""
        pre = getattr(test, "pre_release_m_s2", None)
        if pre is None or not len(pre):
            return None
        idx = self._measured_columns(test)
        c = self._combination(test)
        return pre[:, idx] if c is None else pre[:, idx] @ c[1].T

    def _channels(self, test):
        known = set(self.model.sensor_names())
        return [c for c in test.channel_names if c in known]

    def _measured_columns(self, test) -> list:
        """Columns of ``test``'s record that are measured signals of the model."""
        return [test.channel_names.index(c) for c in self._channels(test)]

    def _measured(self, test):
        return test.accelerations_m_s2[:, self._measured_columns(test)]

    def _runner(self, g: int, n_candidates: int) -> Runner:
        key = (g, n_candidates)
        if key not in self._runners:
            tests = self.groups[g]
            b = MakeIsolatedBuildingDiagram(self.model, copies=n_candidates * len(tests))
            self._runners[key] = Runner(b, [_excitation(t) for _ in range(n_candidates) for t in tests],
                                        self.config)
        return self._runners[key]

    MODEL_CACHE = 64
    """Resolved models kept per problem (by their parameter values): a batch validates its
    candidates' models and then simulates them."""

    def model_for(self, values):
        """The resolved BuildingModel for parameter values (shared parameters only; paths as
        drakeiso.identify.params.apply_paths), built once per distinct values."""
        key = tuple(float(v) for v in values)
        cache = self.__dict__.setdefault("_models", {})
        m = cache.get(key)
        if m is None:
            if len(cache) >= self.MODEL_CACHE:
                cache.clear()
            m = cache[key] = model_from_spec(apply_paths(self.mspec, self.params, values), self.model_path)
        return m

    def predict_many(self, values_list) -> list:
        """Predictions {test: (n, n_channels)} for each candidate (raises InputError for an
        invalid candidate)."""
        models = [self.model_for(v) for v in values_list]
        rows_of = [bank_specs(m) for m in models]  # bearing parameter rows, once per candidate
        nc = len(values_list)
        out = [dict() for _ in range(nc)]
        ns = len(self.model.sensors)
        names = self.model.sensor_names()
        for g, tests in enumerate(self.groups):
            r = self._runner(g, nc)
            b = r.building
            nt = len(tests)
            base_com = b.layout.body_com_m[0][:2]
            for kind, bank in b.banks.items():
                rows = np.concatenate([np.tile(np.array(r[kind][2]), (nt, 1)) for r in rows_of])
                bank.set_params(r.subcontext(bank), rows)
                if hasattr(bank, "set_arms"):  # bearing positions (e.g. an eccentricity) per candidate
                    arms = [np.array([bearing_arm_m(m, m.bearings[i], base_com) for i in ro[kind][1]])
                            for m, ro in zip(models, rows_of)]
                    bank.set_arms(r.subcontext(bank), np.concatenate([np.tile(a, (nt, 1)) for a in arms]))
            if b.stiffness is not None:
                for ci, m in enumerate(models):
                    for ti in range(nt):
                        b.stiffness.set_lambdas(r.subcontext(b.stiffness), m.lambda_k, m.lambda_c, ci * nt + ti)
            exc = []
            for v in values_list:
                u0 = {p.test: float(x) for p, x in zip(self.params, v) if p.path == TEST_U0_PATH}
                ramp = [float(x) for p, x in zip(self.params, v) if p.path == RELEASE_RAMP_PATH]
                for t in tests:
                    e = _excitation(t)
                    if t.name in u0:
                        e = dc.replace(e, initial_displacement_m=u0[t.name])
                    if ramp and e.kind == "release":
                        e = dc.replace(e, release_ramp_s=ramp[0])
                    exc.append(e)
            r.excitations = exc
            duration = max((self.n_fit[t.name] - 1) * t.dt_s for t in tests)
            res = r.run(duration, tests[0].dt_s, energy=False)
            for ci in range(nc):
                for ti, t in enumerate(tests):
                    c = ci * nt + ti
                    cols = [c * ns + names.index(ch) for ch in self._channels(t)]
                    y = res.sensor_accelerations_m_s2[: self.n_fit[t.name], cols]
                    comb = self._combination(t)
                    out[ci][t.name] = y if comb is None else y @ comb[1].T
        return out

    def predict(self, values) -> dict:
        return self.predict_many([values])[0]

    def objectives_of(self, values_list) -> list:
        """Objective of each candidate; an invalid one (the model file refuses it, its
        simulation fails, its objective is NaN) gets inf, which the search penalises
        (drakeiso.optimize.penalised)."""
        valid = []
        for i, v in enumerate(values_list):
            try:
                self.model_for(v)
                valid.append(i)
            except NUMERICAL_FAILURES:  # the model refuses the candidate (e.g. k1 ≥ k0: InputError)
                pass
        J = [math.inf] * len(values_list)
        if valid:
            try:
                preds = self.predict_many([values_list[i] for i in valid])
            except NUMERICAL_FAILURES:  # a wild candidate broke the batch: evaluate one by one
                preds = [None] * len(valid)
                for k, i in enumerate(valid):
                    try:
                        preds[k] = self.predict(values_list[i])
                    except NUMERICAL_FAILURES:
                        pass
            for i, p in zip(valid, preds):
                if p is not None:
                    J[i] = self.objective.fit(p).objective
        return J

    def objective_of(self, values) -> float:
        return self.objectives_of([values])[0]

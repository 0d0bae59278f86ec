"""The shared optimiser machinery (drakeiso.optimize) and how identification uses it: invalid
candidates (NaN or infinite objective, a model the file's checks refuse, a diverging
simulation) are penalised points, never a crash inside ``cma`` nor a best point that is
invalid.  Tiny closed-form problems, no Drake."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from drakeiso.errors import InputError
from drakeiso.identify.core import Objective, cma_search, least_squares_polish, run_identification
from drakeiso.identify.params import IdentifyOptions, Parameter
from drakeiso.optimize import (Damping, Point, WorkerPool, cma_minimise, CMAOptions, levenberg_marquardt,
                               penalised)

os.environ.setdefault("DRAKEISO_QUIET", "1")


def _bowl(bad, lo=0.6):
    """(x − 0.8)² summed; ``bad`` (NaN, inf) where x[0] < lo."""
    return lambda X: [float(np.sum((x - 0.8) ** 2)) if x[0] >= lo else bad for x in X]


def test_penalised_ranks_invalid_values_last_and_keeps_valid_ones():
    F = penalised([3.0, math.nan, 2e7, -math.inf, math.inf, 0.5], 1e6)
    assert F == [3.0, 2e7, 2e7, 2e7, 2e7, 0.5]
    assert penalised([math.nan], 10.0) == [10.0]


@pytest.mark.parametrize("bad", [math.inf, math.nan])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_one_dimensional_search_survives_invalid_candidates(tmp_path, bad, seed):
    """A 1-D search whose start lies where the objective is NaN or inf: cma's own bounded
    1-D step-size limit raises "not yet initialized" there, so the driver turns it off; the
    invalid candidates rank last, the search ends, and its best point is a valid one at the minimum."""
    opts = IdentifyOptions(seed=seed, popsize=4, max_evaluations=200, restarts=1)
    st = cma_search(_bowl(bad), np.array([0.3]), None, opts, tmp_path, resume=False)
    assert st.done and st.found_valid
    assert st.best_x[0] >= 0.6 and st.best_f == float(np.sum((st.best_x - 0.8) ** 2))
    assert abs(st.best_x[0] - 0.8) < 0.02


def test_seed_zero_repeats(tmp_path):
    """cma reads seed 0 as "from the clock"; the driver passes CMA_SEED_FOR_0 instead, so two
    runs with seed 0 give the same history."""
    runs = []
    for k in range(2):
        opts = IdentifyOptions(seed=0, popsize=4, max_evaluations=40, restarts=1)
        st = cma_search(_bowl(math.nan), np.array([0.7, 0.3]), None, opts, tmp_path / str(k), resume=False)
        runs.append([f for _, f in st.history])
    assert runs[0] == runs[1]


def test_nan_objectives_never_become_the_best_point(tmp_path):
    """2-D, started next to a NaN region: np.argmin picked a NaN in every generation
    that had one, so the best point stopped improving."""
    for seed in range(6):
        opts = IdentifyOptions(seed=seed, popsize=4, max_evaluations=200, restarts=1)
        st = cma_search(_bowl(math.nan), np.array([0.7, 0.3]), None, opts, tmp_path / str(seed), resume=False)
        assert st.best_x is not None and st.best_x[0] >= 0.6
        assert st.best_f == float(np.sum((st.best_x - 0.8) ** 2))
        assert np.max(np.abs(st.best_x - 0.8)) < 0.01, (seed, st.best_x)
        assert all(math.isfinite(f) for _, f in st.history if f != math.inf)


def test_all_invalid_search_reports_that_no_candidate_was_valid(tmp_path):
    opts = IdentifyOptions(seed=1, popsize=4, max_evaluations=40, restarts=1)
    st = cma_search(lambda X: [math.nan] * len(X), np.array([0.5, 0.5]), None, opts, tmp_path, resume=False)
    assert st.done and not st.found_valid and st.best_x is None


def test_ipop_restarts_double_the_population_and_change_the_seed():
    runs = []
    opts = CMAOptions(sigma0=0.3, popsize=4, seed=5, seed_stride=1000, restarts=2, tolfun=1e-3, tolx=1e-3)
    st = cma_minimise(_bowl(math.nan, lo=-1.0), lambda r: runs.append(r) or np.full(2, 0.2), opts)
    assert runs == [0, 1, 2]
    assert [r[1] for r in st.runs] == [4, 8, 16]
    assert st.evaluations == sum(r[3] for r in st.runs)


def test_levenberg_marquardt_solves_a_linear_least_squares_problem():
    """r = A·x − b: LM reaches the least-squares solution (inside the unit cube)."""
    rng = np.random.default_rng(0)
    A = rng.standard_normal((30, 3))
    x_true = np.array([0.2, 0.5, 0.7])
    b = A @ x_true + 0.01 * rng.standard_normal(30)

    def evaluate(xs):
        return [Point(float((A @ x - b) @ (A @ x - b)), A @ x - b) for x in xs]
    x, p, it = levenberg_marquardt(evaluate, lambda x, p: A, np.full(3, 0.5), evaluate([np.full(3, 0.5)])[0],
                                   20, Damping(initial=1e-3, factors=(1e-2, 1e-1, 1.0, 1e1, 1e2)), 1e-12)
    np.testing.assert_allclose(x, np.linalg.lstsq(A, b, rcond=None)[0], atol=1e-8)
    assert it >= 1


def test_levenberg_marquardt_skips_invalid_trials():
    """Trials in the NaN region (x[0] > 0.55) count as invalid, not as the best trial: with
    J = I every step points at the target, so the fit walks the straight line towards it
    up to the region's edge (higher damping, shorter steps) and stops there."""
    target = np.array([0.9, 0.4])

    def evaluate(xs):
        out = []
        for x in xs:
            r = x - target
            out.append(Point(float(r @ r), r) if x[0] <= 0.55 else Point(math.nan, np.full(2, math.nan)))
        return out
    x0 = np.array([0.1, 0.1])
    x, p, _ = levenberg_marquardt(evaluate, lambda x, p: np.eye(2), x0, evaluate([x0])[0], 60,
                                  Damping(initial=1e-3, factors=(1e-2, 1e-1, 1.0, 1e1, 1e2)), 1e-14)
    assert math.isfinite(p.cost) and 0.5 < x[0] <= 0.55
    assert x[1] - 0.1 == pytest.approx((x[0] - 0.1) * 0.3 / 0.8, rel=1e-9)


def _double(chunk):
    return [2 * v for v in chunk]


def _init_nothing():
    pass


@pytest.mark.integration
def test_worker_pool_keeps_the_order_of_the_items():
    with WorkerPool(2, _init_nothing) as pool:
        assert pool.running
        assert pool.map_split(_double, list(range(7))) == [2 * v for v in range(7)]
    assert not pool.running


def _die_on_negative(chunk):
    if any(v < 0 for v in chunk):
        os._exit(9)  # what the system's out-of-memory killer leaves of a worker
    return chunk


@pytest.mark.integration
def test_a_worker_that_dies_is_one_line_and_exit_1(capsys):
    from drakeiso.cli import main
    from drakeiso.optimize import WorkerDied

    with WorkerPool(2, _init_nothing) as pool:
        assert pool.map_split(_die_on_negative, [1, 2, 3]) == [1, 2, 3]
        with pytest.raises(WorkerDied) as e:
            pool.map_split(_die_on_negative, [1, -2, 3, 4])
    msg = str(e.value)
    assert "\n" not in msg and "died" in msg and "resume" in msg
    # the command line prints that line and exits 1 (not a traceback)
    import drakeiso.cli as cli

    def boom(args):
        raise WorkerDied(2)
    parser = cli.build_parser
    try:
        cli.build_parser = lambda: _ParserReturning(boom)
        assert main([]) == 1
    finally:
        cli.build_parser = parser
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("drakeiso: error: a worker process")


class _ParserReturning:
    def __init__(self, func):
        self.func = func

    def parse_args(self, argv):
        import argparse

        return argparse.Namespace(func=self.func)


# ------------------------------------------------------------------ identification
class ToyProblem:
    """Free vibration y = exp(−ζωt)·cos(ωt), ω = 2π·f, ζ = 0.05, sampled at 50 Hz for 2 s;
    the model refuses f ≤ 0 (InputError, as the model file refuses f0 ≤ 0) and the
    "simulation" diverges (NaN) above f_unstable, as a fixed step does beyond its
    stability limit."""

    F_TRUE = 1.3

    def __init__(self, f_unstable=2.0):
        self.t = np.arange(0, 2.0, 0.02)
        self.f_unstable = f_unstable
        self.objective = Objective({"t": self._y(self.F_TRUE)}, 50.0, {"t": ["a"]})
        self.window_s = 0.0

    def _y(self, f):
        w = 2 * math.pi * f
        return (np.exp(-0.05 * w * self.t) * np.cos(w * self.t))[:, None]

    def set_fit_window(self, window_s):
        self.window_s = window_s
        return self

    def set_integrator(self, step_s, accuracy, newmark_step_s=None):
        return self

    def model_for(self, values):
        if not values[0] > 0:
            raise InputError("toy.yaml", "f0_Hz", f"must be a positive number, got {values[0]!r}")
        return values

    def predict_many(self, values_list):
        for v in values_list:
            self.model_for(v)
        return [{"t": self._y(v[0]) if v[0] < self.f_unstable else np.full((len(self.t), 1), np.nan)}
                for v in values_list]

    def predict(self, values):
        return self.predict_many([values])[0]

    def objectives_of(self, values_list):
        out = []
        for v in values_list:
            try:
                out.append(self.objective.fit(self.predict(v)).objective)
            except InputError:
                out.append(math.inf)
        return out


F0 = Parameter("f0", "isolation.lumped.hysteresis.f0_Hz", -2.0, 2.5, False, None, 1.9)


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_identification_penalises_invalid_and_diverging_candidates(tmp_path, seed):
    """Bounds that admit f0 ≤ 0 (refused models) and f0 ≥ 2 Hz (a NaN objective): the run
    ends (search, Levenberg–Marquardt, standard errors) at the true frequency."""
    opts = IdentifyOptions(seed=seed, popsize=4, max_evaluations=60, restarts=1, sigma0=0.25,
                           polish_iterations=4)
    res = run_identification(ToyProblem, [F0], opts, tmp_path, workers=1)
    assert res.parameters["f0"] == pytest.approx(ToyProblem.F_TRUE, rel=1e-6)
    assert math.isfinite(res.objective) and res.objective < 1e-10


def test_identification_without_a_valid_candidate_says_so(tmp_path):
    from drakeiso.identify.core import NoValidCandidate

    bad = Parameter("f0", "isolation.lumped.hysteresis.f0_Hz", -2.0, -0.5, False, None, -1.0)
    opts = IdentifyOptions(seed=1, popsize=4, max_evaluations=24, restarts=1)
    with pytest.raises(NoValidCandidate, match="none of the .* candidates"):
        run_identification(ToyProblem, [bad], opts, tmp_path, workers=1)


def test_polish_ignores_trials_that_diverge(tmp_path):
    """LM from 1.9 Hz next to the diverging region (≥ 2 Hz): trials there are invalid, and
    the fit still converges to the truth."""
    prob = ToyProblem()
    x0 = np.array([F0.to_unit(1.6)])
    x, J, n = least_squares_polish(prob, [F0], x0, 30, tol=1e-14)
    assert F0.from_unit(x[0]) == pytest.approx(ToyProblem.F_TRUE, rel=1e-6) and J < 1e-12 and n > 1


@pytest.mark.integration
def test_identify_with_no_valid_model_in_the_bounds_names_the_parameters(tmp_path):
    """Bounds with f0 ≤ 0 only (the Solarino model): a one-line InputError that names the
    parameter spec and says no candidate was valid, after the search and without
    simulating any candidate."""
    import dataclasses as dc
    from pathlib import Path

    from drakeiso.identify.cli import identify
    from drakeiso.io.dataset import Dataset, write_dataset
    from drakeiso.io.model_file import load_model
    from drakeiso.report import result_to_test
    from drakeiso.simulate import Excitation, simulate

    model_path = Path(__file__).resolve().parents[1] / "models" / "solarino" / "solarino_thm_ccfm.yaml"
    ex = Excitation.release(0.1)
    res = simulate(dc.replace(load_model(model_path), rigid=True), ex, 0.5, 0.02)
    data = tmp_path / "dataset.yaml"
    write_dataset(data, Dataset(name="synthetic", tests=[result_to_test(res, ex, "t1")]))
    spec = tmp_path / "spec.yaml"
    spec.write_text("parameters:\n  - {name: f0, path: isolation.lumped.hysteresis.f0_Hz, lower: -0.5, upper: -0.1}\n"
                    "options:\n  seed: 1\n  superstructure: rigid\n  restarts: 1\n  popsize: 4\n"
                    "  max_evaluations: 16\n")
    with pytest.raises(InputError) as e:
        identify(model_path, data, spec, tmp_path / "out", workers=1, errors=False, plots=False)
    msg = str(e.value)
    assert msg.startswith(f"{spec}: parameters: none of the") and "\n" not in msg

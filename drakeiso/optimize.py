"""The optimiser machinery of identification and diagnosis: one CMA-ES driver, one
Levenberg–Marquardt, one pool of worker processes.

* :func:`cma_minimise`: the ``cma`` package's ask/tell loop with IPOP restarts (run r has
  population λ₀·2^r and seed s₀ + stride·r, started from ``start(r)``), a per-generation
  hook (identification writes its checkpoint there) and invalid candidates penalised: an
  objective that is NaN or ±inf (a model that does not load, an unstable step, an
  integrator failure) is replaced by ``max(penalty, worst finite value of its
  generation)``, so it ranks last and the best point is always a valid one.  The whole state
  is a :class:`SearchState` (picklable), so a search resumed from the state written after
  generation g continues exactly as the uninterrupted one.
* :func:`levenberg_marquardt`: batched trial steps of a damping schedule
  (:class:`Damping`) on a sum of squared residuals, in the unit cube.
* :class:`WorkerPool`: spawned worker processes, each initialised once, that split a batch
  of candidates round-robin and end when the process that spawned them is gone.
"""
from __future__ import annotations

import dataclasses as dc
import math
import multiprocessing as mp
import os
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

import numpy as np

NUMERICAL_FAILURES = (RuntimeError, np.linalg.LinAlgError, FloatingPointError, ValueError)
"""What a wild candidate's model or simulation may raise (an integrator NaN, a singular
initial equilibrium, a parameter set the model file's checks refuse: InputError is a
ValueError); the candidate is then invalid and the search goes on."""


# ---------------------------------------------------------------------------------------
# CMA-ES with IPOP restarts
# ---------------------------------------------------------------------------------------
@dc.dataclass
class CMAOptions:
    """Settings of :func:`cma_minimise` (dimensionless: the search space's own units)."""

    sigma0: float
    """Initial step size of every run."""
    popsize: int
    """Population of run 0; run r has popsize·2^r (IPOP)."""
    seed: int
    seed_stride: int = 1
    """Seed of run r: seed + seed_stride·r."""
    restarts: int = 0
    """Runs after the first."""
    bounds: tuple = (0.0, 1.0)
    """(lower, upper), scalars or one value per coordinate (``cma``'s bound handling)."""
    tolfun: float | None = None
    tolx: float | None = None
    max_evaluations: int | None = None
    """Over all runs: a run also ends when the total reaches it, and no run follows."""
    run_evaluations: int | None = None
    """Per run (``cma``'s maxfevals)."""
    run_generations: int | None = None
    """Per run (``cma``'s maxiter)."""
    penalty: float = 1e6
    """Floor of the value given to an invalid candidate (see the module docstring)."""


@dc.dataclass
class SearchState:
    """Everything :func:`cma_minimise` needs to continue (picklable)."""

    restart: int = 0
    es: object = None
    rng_state: object = None
    evaluations: int = 0
    generations: int = 0
    best_x: np.ndarray | None = None
    best_f: float = math.inf
    history: list = dc.field(default_factory=list)  # (evaluations, best_f) per generation
    wall_s: float = 0.0
    done: bool = False
    runs: list = dc.field(default_factory=list)  # (run, popsize, run's best f, run's evaluations)

    def __setstate__(self, state):
        """Unpickling: a field the checkpoint does not hold gets its default."""
        self.__dict__.update({**SearchState().__dict__, **state})

    @property
    def found_valid(self) -> bool:
        """True once some candidate was valid (had a finite objective)."""
        return self.best_x is not None


def penalised(values, penalty: float) -> list:
    """``values`` with every NaN or ±inf replaced by max(penalty, largest finite value)."""
    F = [float(f) for f in values]
    finite = [f for f in F if math.isfinite(f)]
    worst = max([penalty] + finite)
    return [f if math.isfinite(f) else worst for f in F]


CMA_SEED_FOR_0 = 2**31 - 1
"""The seed cma is given for a run whose seed s₀ + stride·r is 0: cma reads 0 (like None) as
"seed from the clock", so a run with seed 0 would not repeat."""


def _strategy(x0, opts: CMAOptions, st: SearchState):
    import cma

    pop = opts.popsize * 2 ** st.restart
    seed = opts.seed + opts.seed_stride * st.restart
    o = {"seed": seed if seed != 0 else CMA_SEED_FOR_0, "popsize": pop,
         "bounds": [list(b) if np.ndim(b) else b for b in opts.bounds], "verbose": -9}
    if opts.tolfun is not None:
        o["tolfun"] = opts.tolfun
    if opts.tolx is not None:
        o["tolx"] = opts.tolx
    if opts.max_evaluations is not None:
        o["maxfevals"] = max(opts.max_evaluations - st.evaluations, pop)
    if opts.run_evaluations is not None:
        o["maxfevals"] = min(o.get("maxfevals", math.inf), opts.run_evaluations)
    if opts.run_generations is not None:
        o["maxiter"] = opts.run_generations
    if len(x0) == 1:
        # cma (4.x) cannot hold a one-dimensional step size within its default bound-derived
        # maximum (range/3): DiagonalDecoding.set_i raises "not yet initialized".  Reading:
        # no maximum in 1-D; the bound handling keeps the candidates in the bounds.
        o["maxstd"] = math.inf
    return cma.CMAEvolutionStrategy(list(np.asarray(x0, float)), opts.sigma0, o)


def cma_minimise(evaluate, start, opts: CMAOptions, state: SearchState | None = None,
                 on_generation=None, stop_after_generations: int | None = None) -> SearchState:
    """Minimise with IPOP-CMA-ES; returns the SearchState (``done`` unless stopped early).

    ``evaluate(X)``: objective values of a generation's candidates (list of arrays);
    ``start(r)``: the starting point of run r, called once per run, in order; ``state``: a
    state to continue (from a checkpoint); ``on_generation(state, es, n, dt_s)``: called
    after every generation (``es`` the run's strategy, ``n`` candidates in ``dt_s`` s);
    ``stop_after_generations``: return after that many generations of this call (the state
    then continues the search)."""
    st = state if state is not None else SearchState()
    here = 0
    while not st.done:
        if st.es is None:
            st.es = _strategy(start(st.restart), opts, st)
        es = st.es
        t0 = time.time()
        X = es.ask()
        raw = [float(f) for f in evaluate([np.asarray(x) for x in X])]
        F = penalised(raw, opts.penalty)
        es.tell(X, F)
        st.evaluations += len(X)
        st.generations += 1
        valid = [j for j, f in enumerate(raw) if math.isfinite(f)]
        i = min(valid, key=lambda j: F[j]) if valid else None
        if i is not None and F[i] < st.best_f:
            st.best_f, st.best_x = F[i], np.asarray(X[i]).copy()
        st.history.append((st.evaluations, st.best_f))
        dt = time.time() - t0
        st.wall_s += dt
        limit = opts.max_evaluations is not None and st.evaluations >= opts.max_evaluations
        if es.stop() or limit:
            st.runs.append((st.restart, es.popsize, float(es.result.fbest), int(es.result.evaluations)))
            st.restart += 1
            st.es = None
            st.done = st.restart > opts.restarts or limit
        if on_generation is not None:
            on_generation(st, es, len(X), dt)
        here += 1
        if stop_after_generations is not None and here >= stop_after_generations and not st.done:
            break
    return st


# ---------------------------------------------------------------------------------------
# Levenberg–Marquardt
# ---------------------------------------------------------------------------------------
@dc.dataclass(frozen=True)
class Damping:
    """A Levenberg–Marquardt damping schedule.

    Each batch solves (JᵀJ + m·D)·δ = −Jᵀr, D = diag(max(diag JᵀJ, 10⁻¹²)), for the trial
    dampings m = μ·f, f in ``factors``, and simulates the trial points together.  If the
    best lowers the cost: μ ← max(accept_factor·m_best, floor).  If none does:
    μ ← reject_factor·μ, and the same Jacobian is tried again up to ``retries`` times; then
    the iteration has failed, and the search stops if μ > ``give_up``."""

    initial: float
    factors: tuple
    accept_factor: float = 1.0
    floor: float = 0.0
    reject_factor: float = 1e3
    retries: int = 0
    give_up: float = math.inf
    singular: str = "skip"
    """A singular system: ``skip`` the trial, or ``lstsq`` (minimum-norm least squares)."""


@dc.dataclass
class Point:
    """An evaluated candidate: its cost, residual vector r (the gradient is Jᵀr) and
    whatever the caller keeps with it."""

    cost: float
    r: np.ndarray
    data: object = None


def _trial(A, D, g, m, singular):
    try:
        return np.linalg.solve(A + m * D, -g)
    except np.linalg.LinAlgError:
        if singular == "lstsq":
            return np.linalg.lstsq(A + m * D, -g, rcond=None)[0]
        return None


def levenberg_marquardt(evaluate, jacobian, x0: np.ndarray, p0: Point | None, iterations: int,
                        damping: Damping, rtol: float, free=None, log=None):
    """Levenberg–Marquardt in the unit cube (trial points clipped to [0, 1]).

    ``evaluate(xs)``: a Point, or None for an invalid candidate, per unit vector;
    ``jacobian(x, p)``: d r/d x[free] at x (p its Point), or None when it cannot be formed
    (the search then stops); ``p0``: the Point of ``x0`` (None: invalid, nothing is done);
    ``free``: the coordinates moved (default all).  An iteration forms one Jacobian and
    runs the damping schedule on it (:class:`Damping`).  Stops after ``iterations``, when
    an accepted step lowers the cost by less than ``rtol`` relatively, or when the schedule
    gives up.  ``log(iteration, cost, best trial cost, its damping, its point)`` after each
    batch.  Returns (x, Point, iterations started)."""
    x = np.asarray(x0, float).copy()
    free = list(range(len(x))) if free is None else list(free)
    if p0 is None or not math.isfinite(p0.cost):
        return x, p0, 0
    p, mu, it = p0, damping.initial, 0
    for it in range(1, (iterations if free else 0) + 1):
        J = jacobian(x, p)
        if J is None or not np.all(np.isfinite(J)):
            break
        A, g = J.T @ J, J.T @ p.r
        D = np.diag(np.maximum(np.diag(A), 1e-12))
        accepted = None
        for _ in range(damping.retries + 1):
            trials = []
            for m in mu * np.asarray(damping.factors, float):
                dx = _trial(A, D, g, m, damping.singular)
                if dx is None:
                    continue
                xt = x.copy()
                xt[free] = np.clip(x[free] + dx, 0.0, 1.0)
                trials.append((m, xt))
            points = evaluate([t for _, t in trials]) if trials else []
            costs = [q.cost if q is not None and math.isfinite(q.cost) else math.inf for q in points]
            i = int(np.argmin(costs)) if costs else 0
            if log is not None and costs:
                log(it, p.cost, costs[i], trials[i][0], trials[i][1])
            if costs and costs[i] < p.cost:
                accepted = (trials[i][0], trials[i][1], points[i])
                break
            mu *= damping.reject_factor
        if accepted is None:
            if mu > damping.give_up:
                break
            continue
        m, xt, q = accepted
        rel = (p.cost - q.cost) / max(p.cost, 1e-300)
        mu, x, p = max(damping.accept_factor * m, damping.floor), xt, q
        if rel < rtol:
            break
    return x, p, it


# ---------------------------------------------------------------------------------------
# Worker processes
# ---------------------------------------------------------------------------------------
def _exit_with_parent(parent: int, poll_s: float = 1.0):
    """End this worker when the process ``parent`` (pid) that spawned it is gone (killed
    by a signal, so its pool was never shut down), rather than simulating its batch, and the
    next, for nobody: a daemon thread compares the parent pid with ``parent`` every
    ``poll_s`` seconds (also right away: the parent may die while the worker starts)."""
    import threading

    def watch():
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(1)
    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _init_worker(initializer, initargs, parent_pid):
    _exit_with_parent(parent_pid)
    initializer(*initargs)


class WorkerDied(RuntimeError):
    """A worker process of a :class:`WorkerPool` died (killed by the system, e.g. out of
    memory, or by a signal) while it simulated a batch.  One line; the command line prints it
    and exits 1.  Everything checkpointed before stays: the same command resumes."""

    def __init__(self, workers: int):
        super().__init__(f"a worker process (of {workers}) died while simulating a batch (killed: out of "
                         "memory or a signal); what was computed is checkpointed: run the same command "
                         "again to resume")


class WorkerPool:
    """``with WorkerPool(workers, initializer, initargs) as pool:`` ``workers`` spawned
    processes, each running ``initializer(*initargs)`` once (both picklable; module-level
    functions keep their state in module globals); workers ≤ 1: no processes
    (``pool.running`` is False) and the caller evaluates in its own process."""

    def __init__(self, workers: int, initializer, initargs=()):
        self.workers = max(1, int(workers))
        self.initializer, self.initargs = initializer, tuple(initargs)
        self.pool = None

    @property
    def running(self) -> bool:
        """True while worker processes serve this pool."""
        return self.pool is not None

    def __enter__(self):
        if self.workers > 1:
            self.pool = ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"),
                                            initializer=_init_worker,
                                            initargs=(self.initializer, self.initargs, os.getpid()))
        return self

    def __exit__(self, *exc):
        if self.pool is not None:
            self.pool.shutdown(cancel_futures=True)
            self.pool = None

    def map_split(self, fn, items: list, *args) -> list:
        """[results of ``items``] from ``fn(*args, chunk)`` (a list per chunk) on the
        workers, the items dealt round-robin (worker w gets items w, w + W, …); a worker
        that dies raises :class:`WorkerDied`."""
        chunks = [items[i::self.workers] for i in range(self.workers)]
        out = [None] * len(items)
        try:
            futures = [self.pool.submit(fn, *args, c) for c in chunks if c]
            for w, f in enumerate(futures):
                out[w::self.workers] = f.result()
        except BrokenProcessPool:
            raise WorkerDied(self.workers) from None
        return out

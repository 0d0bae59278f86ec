"""Stage 1 over the per-bearing Solarino model, from seeded starts up to 25 % off the truth.

    python scripts/bench_stage1_bearings.py [--starts 3] [--seed0 0] [--workers 2]
        [--spread 0.25] [--option KEY=VALUE ...] [--label TAG] [--work out/bench_stage1_bearings]

Data: drakeiso's own Newmark scheme at a 0.1 ms step (drakeiso.newmark.NewmarkConfig) on
models/solarino/solarino_bearings.yaml (12 THM rubber bearings and 13 CCFM sliders, Table 1
of Oliveto et al. (2017) THM + CCFM divided equally) with a rigid superstructure; five
releases along x with u0 = 0.104, 0.113, 0.110, 0.086, 0.089 m (tests 3, 5, 6, 7, 8), 30 s
at 200 Hz, noise-free.  Made once and cached in ``--work``/data.

Spec: models/solarino/stage1_bearings_params.yaml (u_y, u_B tied over the rubber bearings;
factors s_k0, s_k1, s_k2 on their documented stiffnesses; a factor s_F on the sliders'
friction; u0 per test), fitted with the Newmark scheme at 1 ms.  Each start draws every
identified parameter (each u0 too) uniformly within ±``--spread`` of the truth (numpy seed
``seed0 + k``; factors around 1, so ±25 % on k_i is −13…+12 % on f_i), clipped to the
spec's bounds, and runs the stage-1 pipeline (CMA-ES on the first window, Levenberg–
Marquardt on the longer ones, standard errors).

Reported per start: the Table 1 quantities of the equivalent lumped device, u_y, u_B,
f_i = sqrt(s_ki·Σ_b k_i,b / M)/(2π) (M = Σ floor masses, Hz), u_d0 = s_F·Σ F0 / (s_k0·Σ k0)
(m), and each u0, against the same quantities of the truth model; the error (%), the wall
time, the CPU time of the run and its workers, and the load average (1 min) before and after.  Acceptance: every quantity within 2 %,
at most 600 s per run.  Results: ``--work``/results<label>.json (atomic, after every start).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
MODELS = REPO / "models" / "solarino"
MODEL = MODELS / "solarino_bearings.yaml"
SPEC = MODELS / "stage1_bearings_params.yaml"
U0_M = {"release1": 0.104, "release2": 0.113, "release3": 0.110, "release4": 0.086, "release5": 0.089}
"""Release amplitudes of tests 3, 5, 6, 7, 8, m."""
TRUTH_STEP_S = 1e-4
"""Newmark step of the data, s (the fits use 1 ms)."""
DURATION_S = 30.0
RATE_HZ = 200.0
TOLERANCE = 0.02
"""Acceptance: |relative error| of every Table 1 quantity and u0."""
LIMIT_S = 600.0
"""Acceptance: wall time per run, s."""


def truth_spec():
    from drakeiso.io.model_file import load_model_spec

    spec = load_model_spec(MODEL)
    spec.superstructure.model = "rigid"
    return spec


def dataset(work: Path) -> Path:
    """The cached dataset manifest (made on first use)."""
    from drakeiso.io.dataset import Dataset, TestData, write_dataset
    from drakeiso.io.model_file import model_from_spec
    from drakeiso.newmark import NewmarkConfig
    from drakeiso.simulate import Excitation, simulate

    path = work / "data" / "dataset.yaml"
    if path.exists():
        return path
    model = model_from_spec(truth_spec(), MODEL)
    tests = []
    t0 = time.time()
    for name, u0 in U0_M.items():
        res = simulate(model, Excitation.release(u0, (1.0, 0.0)), DURATION_S, output_dt_s=1.0 / RATE_HZ,
                       config=NewmarkConfig(time_step_s=TRUTH_STEP_S))
        tests.append(TestData(name, "release", res.time_s, res.sensor_names, res.sensor_accelerations_m_s2.copy(),
                              direction=[1.0, 0.0], initial_displacement_m=u0))
        print(f"  data {name}: u0 = {u0} m, {len(res.time_s)} samples", flush=True)
    write_dataset(path, Dataset("solarino-bearings-release-rigid", tests))
    print(f"  dataset {path} made in {time.time() - t0:.0f} s", flush=True)
    return path


def lumped_quantities(spec) -> dict:
    """Table 1 quantities (u_y, u_B in m; f0, f1, f2 in Hz; u_d0 in m) of the lumped device
    equivalent to the bearings of a model spec for a rigid translation."""
    M = sum(f.mass_kg for f in spec.floors)
    rubber = [b for b in spec.isolation.bearings if b.hysteresis is not None]
    sliders = [b for b in spec.isolation.bearings if b.friction is not None]
    k = [sum(getattr(b.hysteresis, f"k{i}_N_per_m") for b in rubber) for i in range(3)]
    F0 = sum(b.friction.friction_force_N for b in sliders)
    return {"u_y": rubber[0].hysteresis.u_y_m, "u_B": rubber[0].hysteresis.u_B_m,
            **{f"f{i}": math.sqrt(k[i] / M) / (2 * math.pi) for i in range(3)}, "u_d0": F0 / k[0]}


def quantities_of(params, values) -> dict:
    """Table 1 quantities and u0s of identified parameter values."""
    from drakeiso.identify.params import TEST_U0_PATH, apply_paths

    out = lumped_quantities(apply_paths(truth_spec(), params, values))
    out.update({f"u0[{p.test}]": float(v) for p, v in zip(params, values) if p.path == TEST_U0_PATH})
    return out


def cpu_seconds() -> float:
    """User + system CPU time of this process and of its finished children (the worker
    processes of an identification end with it), s."""
    import resource

    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def load_params(spec_path, data):
    from drakeiso.identify.stage1 import load_problem_inputs

    _, _, _, params, _ = load_problem_inputs(MODEL, data, spec_path)
    return params


def draw_start(k: int, seed0: int, params, spread: float) -> dict:
    """Each parameter uniform in ±spread of the truth (seed seed0 + k), inside its bounds;
    the truth of a factor is 1, of u_y and u_B the model file's value, of u0 U0_M."""
    rng = np.random.default_rng(seed0 + k)
    out = {}
    for p in params:
        v = U0_M[p.test] if p.test else (1.0 if p.path.startswith("*") else p.initial)
        out[p.name] = float(np.clip(v * (1 + rng.uniform(-spread, spread)), p.lower * 1.0001, p.upper * 0.9999))
    return out


def start_spec(work: Path, start: dict, tag: str, overrides=()) -> Path:
    from drakeiso.validation.starts import write_start_spec

    return write_start_spec(SPEC, work / f"spec_{tag}.yaml", start, U0_M, overrides)


def run_start(work, data, k, seed0, workers, spread, overrides=(), label="") -> dict:
    from drakeiso.identify.cli import identify

    params = load_params(SPEC, data)
    start = draw_start(k, seed0, params, spread)
    truth = quantities_of(params, [1.0 if p.path.startswith("*") else (U0_M[p.test] if p.test else p.initial)
                                   for p in params])
    started = quantities_of(params, [start[p.name] for p in params])
    tag = f"start{seed0 + k}{label}"
    load0 = os.getloadavg()[0]
    t0, c0 = time.time(), cpu_seconds()
    res = identify(MODEL, data, start_spec(work, start, tag, overrides), work / f"out_{tag}", workers=workers,
                   plots=False)
    wall, cpu = time.time() - t0, cpu_seconds() - c0
    load1 = os.getloadavg()[0]
    est = quantities_of(params, [res.parameters[p.name] for p in params])
    rows = {n: {"truth": v, "start": started[n], "estimate": est[n], "rel_error": est[n] / v - 1,
                "start_error": started[n] / v - 1, "pass": bool(abs(est[n] / v - 1) <= TOLERANCE)}
            for n, v in truth.items()}
    return {"start_index": seed0 + k, "wall_time_s": wall, "cpu_time_s": cpu, "load_average_1min": [load0, load1],
            "evaluations": res.evaluations, "generations": res.generations, "objective": res.objective,
            "identified": res.parameters, "standard_errors": res.standard_errors,
            "pass": all(r["pass"] for r in rows.values()) and wall <= LIMIT_S, "quantities": rows}


def print_table(results: list) -> None:
    if not results:
        return
    names = list(results[0]["quantities"])
    short = [n.replace("u0[release", "u0_").replace("]", "") for n in names]
    print("start | " + " | ".join(f"{s:>7}" for s in short) + " | pass | wall s | CPU s | load | evals")
    for r in results:
        cells = [f"{100 * r['quantities'][n]['rel_error']:+6.2f}" + ("" if r["quantities"][n]["pass"] else "*")
                 for n in names]
        load = "/".join(f"{x:.1f}" for x in r["load_average_1min"])
        print(f"{r['start_index']:5d} | " + " | ".join(f"{c:>7}" for c in cells)
              + f" | {'PASS' if r['pass'] else 'FAIL'} | {r['wall_time_s']:6.0f} | {r['cpu_time_s']:5.0f} | {load}"
              f" | {r['evaluations']}")
    worst = max(abs(r["quantities"][n]["start_error"]) for r in results for n in names)
    print(f"cells: error % of the estimate, * = beyond {100 * TOLERANCE:g} %; starts up to {100 * worst:.1f} % off")
    walls = [r["wall_time_s"] for r in results]
    print(f"passed {sum(r['pass'] for r in results)} of {len(results)} starts; wall time per run "
          f"{min(walls):.0f}..{max(walls):.0f} s (limit {LIMIT_S:.0f} s); CPU s: this process and its workers "
          "(CPU s / workers is the wall time on otherwise idle cores); load = 1-min load average before/after")


def main(argv=None) -> int:
    from drakeiso.io.atomic import atomic_write_json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=3)
    ap.add_argument("--seed0", type=int, default=0, help="seed of the first start")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--spread", type=float, default=0.25, help="half-width of the start draw, fraction of the truth")
    ap.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                    help="override an option of the spec file (YAML value), e.g. popsize=16")
    ap.add_argument("--label", default="", help="suffix of the output names")
    ap.add_argument("--work", type=Path, default=REPO / "out" / "bench_stage1_bearings")
    a = ap.parse_args(argv)
    a.work.mkdir(parents=True, exist_ok=True)
    data = dataset(a.work)
    out = a.work / f"results{a.label}.json"
    results = []
    for k in range(a.starts):
        r = run_start(a.work, data, k, a.seed0, a.workers, a.spread, a.option, a.label)
        results.append(r)
        atomic_write_json(out, {"spec": str(SPEC), "model": str(MODEL), "options": a.option, "spread": a.spread,
                                "workers": a.workers, "results": results})
        print(f"start {r['start_index']}: {'PASS' if r['pass'] else 'FAIL'} in {r['wall_time_s']:.0f} s "
              f"(J {r['objective']:.3g}, {r['evaluations']} evaluations)", flush=True)
    print_table(results)
    print(f"results: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

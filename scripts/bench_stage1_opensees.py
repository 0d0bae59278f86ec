"""Stage 1 on OpenSees-made release tests, from seeded starts up to 25 % off the truth.

    python scripts/bench_stage1_opensees.py [--starts 10] [--sensors one|all] [--noise 0|0.02]
        [--quick] [--workers 2] [--seed0 0] [--work out/bench_stage1_opensees]

Data: drakeiso.validation.opensees_data (OpenSeesPy, not drakeiso's simulator) on the lumped
Solarino model of models/solarino/solarino_thm_ccfm.yaml with a rigid superstructure (the
stage-1 model of Oliveto et al. (2017), Section 2) at its Table 1 THM + CCFM values, five
releases along x with u0 = 0.104, 0.113, 0.110, 0.086, 0.089 m (tests 3, 5, 6, 7, 8), 30 s
after the release at 200 Hz, 1 s held before it (the manifest's ``release_time_s``), clean
or with white noise of ``--noise`` × each channel's RMS.  Made once and cached in
``--work``.  Sensors: ``all`` every accelerometer of the model file, fitted as the
centre-of-mass combination (models/solarino/stage1_params.yaml); ``one`` the base
accelerometer 01 alone (models/solarino/stage1_one_sensor_params.yaml, ``channels:
sensors``).

Each start draws every parameter (the u0 of each test too) uniformly within ±25 % of the
truth (numpy seed ``seed0 + k``, clipped to the spec's bounds), runs the full stage-1
pipeline (CMA-ES, Levenberg–Marquardt, standard errors) and prints per parameter the
error (%) and |error| / SE, then pass/fail and the wall time.  Acceptance: every
parameter within 3 % (clean data) or within 3 reported standard errors (noisy data), in
at least 9 of 10 starts; at most 10 min per run.  ``--quick``: 2 starts, 10 s records.
Results: ``--work``/results_<config>.json (atomic, after every start); ``--table LABEL ...``
prints the table of several such files (runs continued with ``--seed0``/``--label``).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
MODELS = REPO / "models" / "solarino"
MODEL = MODELS / "solarino_thm_ccfm.yaml"
SPECS = {"all": MODELS / "stage1_params.yaml", "one": MODELS / "stage1_one_sensor_params.yaml"}
TRUTH = {"u_y": 0.014, "u_B": 0.080, "f0": 0.540, "f1": 0.416, "f2": 0.323, "u_d0": 0.0032}
"""Table 1 of Oliveto et al. (2017), THM + CCFM (m, Hz): the model file's values."""
U0_M = {"release1": 0.104, "release2": 0.113, "release3": 0.110, "release4": 0.086, "release5": 0.089}
"""Release amplitudes of tests 3, 5, 6, 7, 8, m."""
BENCH_OPTIONS = ("rest_before_s=2.0", "restarts=0", "final_accuracy=0", "newmark_search_step_s=0.005")
"""Options set on top of the spec file (then ``--option``): 2 s before the low-pass, the
records' own hold there (the anti-alias filter smooths the release step; the simulated
release sample is read as the step's midpoint: IdentifyOptions.rest_before_s,
release_sample); one CMA-ES run (an IPOP restart from its optimum spent ~1000 evaluations
for nothing on clean data); no error-controlled RK3 refinement (the Newmark scheme of the
refinement at 1 ms is the reference; the RK3 one took ~40 s per iteration); the search at a
5 ms Newmark step (IdentifyOptions.newmark_search_step_s)."""
SPREAD = 0.25
"""Half-width of the uniform draw of the starts, as a fraction of the truth."""
QUIET = ("07", "08", "13")
"""Transverse (y) sensors: their noise follows the x channels' RMS."""


def rigid_model():
    from drakeiso.io.model_file import load_model_spec, model_from_spec

    mspec = load_model_spec(MODEL)
    mspec.superstructure.model = "rigid"
    return model_from_spec(mspec, MODEL)


def dataset(work: Path, noise: float, sensors: str, duration_s: float) -> Path:
    """The cached dataset manifest (made on first use)."""
    from drakeiso.io.dataset import Dataset, load_dataset, write_dataset
    from drakeiso.validation.opensees_data import make_opensees_release_dataset

    tag = f"noise{noise:g}_{duration_s:g}s"
    full = work / f"data_{tag}" / "dataset.yaml"
    if not full.exists():
        t0 = time.time()
        make_opensees_release_dataset(rigid_model(), full.parent, [(u, (1.0, 0.0)) for u in U0_M.values()],
                                      duration_s=duration_s, pre_release_s=1.0, noise=noise,
                                      quiet=QUIET, seed=7, name=f"opensees-solarino-{tag}",
                                      progress=lambda s: print("  opensees", s, flush=True))
        print(f"  dataset {full} made in {time.time() - t0:.0f} s", flush=True)
    if sensors == "all":
        return full
    one = work / f"data_{tag}_one" / "dataset.yaml"
    if not one.exists():
        ds = load_dataset(full, keep_pre_release=True)
        for t in ds.tests:
            j = t.channel_names.index("01")
            t.channel_names, t.accelerations_m_s2 = ["01"], t.accelerations_m_s2[:, [j]]
        write_dataset(one, Dataset(ds.name + "-01", ds.tests))
    return one


def draw_start(k: int, seed0: int, bounds: dict) -> dict:
    """Each parameter uniform in ±SPREAD of the truth (seed seed0 + k), inside the bounds."""
    rng = np.random.default_rng(seed0 + k)
    truth = dict(TRUTH, **{f"u0[{n}]": v for n, v in U0_M.items()})
    out = {}
    for name, v in truth.items():
        lo, hi = bounds[name.split("[")[0]]
        out[name] = float(np.clip(v * (1 + rng.uniform(-SPREAD, SPREAD)), lo * 1.0001, hi * 0.9999))
    return out


def start_spec(work: Path, sensors: str, start: dict, tag: str, quick: bool, overrides=()) -> Path:
    from drakeiso.validation.starts import write_start_spec

    return write_start_spec(SPECS[sensors], work / f"spec_{tag}.yaml", start, U0_M, overrides)


def run_start(work, data, sensors, noise, k, seed0, workers, quick, overrides=(), label="") -> dict:
    import yaml

    from drakeiso.identify.cli import identify

    spec = yaml.safe_load(SPECS[sensors].read_text())
    bounds = {p["name"]: (p["lower"], p["upper"]) for p in spec["parameters"]}
    start = draw_start(k, seed0, bounds)
    tag = f"{sensors}_noise{noise:g}{'_quick' if quick else ''}{label}_start{seed0 + k}"
    t0 = time.time()
    res = identify(MODEL, data, start_spec(work, sensors, start, tag, quick, overrides), work / f"out_{tag}",
                   workers=workers, plots=False)
    wall = time.time() - t0
    truth = dict(TRUTH, **{f"u0[{n}]": v for n, v in U0_M.items()})
    rows = {}
    for name, v in truth.items():
        est, se = res.parameters[name], res.standard_errors[name]
        err = est / v - 1
        z = abs(est - v) / se if se > 0 else float("inf")
        ok = abs(err) <= 0.03 if noise == 0 else z <= 3.0
        rows[name] = {"truth": v, "start": start[name], "estimate": est, "rel_error": err, "se": se,
                      "error_in_se": z, "pass": bool(ok)}
    return {"start_index": seed0 + k, "wall_time_s": wall, "evaluations": res.evaluations,
            "restarts": res.restarts, "objective": res.objective,
            "pass": all(r["pass"] for r in rows.values()), "parameters": rows}


def print_table(results: list, noise: float) -> None:
    if not results:
        return
    names = list(results[0]["parameters"])
    short = [n.replace("u0[release", "u0_").replace("]", "") for n in names]
    print("start | " + " | ".join(f"{s:>13}" for s in short) + " | pass | wall s | evals")
    for r in results:
        cells = []
        for n in names:
            p = r["parameters"][n]
            cells.append(f"{100 * p['rel_error']:+6.2f}%/{min(p['error_in_se'], 99.9):4.1f}"
                         + ("" if p["pass"] else "*"))
        print(f"{r['start_index']:5d} | " + " | ".join(f"{c:>13}" for c in cells)
              + f" | {'PASS' if r['pass'] else 'FAIL'} | {r['wall_time_s']:6.0f} | {r['evaluations']}")
    crit = "|error| <= 3 %" if noise == 0 else "|error| <= 3 SE"
    n_pass = sum(r["pass"] for r in results)
    walls = [r["wall_time_s"] for r in results]
    print(f"cells: error % / |error|/SE, * = fails {crit}")
    print(f"passed {n_pass} of {len(results)} starts (acceptance: >= 9 of 10, i.e. >= 90 %); "
          f"wall time per run {min(walls):.0f}..{max(walls):.0f} s (limit 600 s)")


def merged_table(work: Path, sensors: str, noise: float, quick: bool, labels) -> int:
    """Print the table over results_<config><label>.json for each label (runs split over
    several invocations, e.g. ``--seed0 6 --label _cont``), merged by start index."""
    merged = {}
    for label in labels:
        path = work / f"results_{sensors}_noise{noise:g}{'_quick' if quick else ''}{label}.json"
        if not path.exists():
            print(f"error: {path}: no such results file", file=sys.stderr)
            return 2
        for r in json.loads(path.read_text())["results"]:
            merged[r["start_index"]] = r
    print_table([merged[k] for k in sorted(merged)], noise)
    return 0


def main(argv=None) -> int:
    from drakeiso.io.atomic import atomic_write_json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=10)
    ap.add_argument("--sensors", choices=("one", "all"), default="all")
    ap.add_argument("--noise", type=float, default=0.0)
    ap.add_argument("--quick", action="store_true", help="2 starts on 10 s records")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--seed0", type=int, default=0, help="seed of the first start")
    ap.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                    help="override an option of the spec file (YAML value), e.g. max_evaluations=6000")
    ap.add_argument("--label", default="", help="suffix of the output names")
    ap.add_argument("--work", type=Path, default=REPO / "out" / "bench_stage1_opensees")
    ap.add_argument("--table", nargs="*", metavar="LABEL", default=None,
                    help="run nothing: print the table of the configuration's results files with these "
                         "labels merged by start (a later label's start replaces an earlier one's; "
                         "no label: the unlabelled file)")
    a = ap.parse_args(argv)
    if a.table is not None:
        return merged_table(a.work, a.sensors, a.noise, a.quick, a.table or [""])
    if a.noise not in (0.0, 0.02):
        print(f"warning: --noise {a.noise:g}: the acceptance speaks of 0 and 0.02", file=sys.stderr)
    starts = 2 if a.quick else a.starts
    duration_s = 10.0 if a.quick else 30.0
    a.work.mkdir(parents=True, exist_ok=True)
    data = dataset(a.work, a.noise, a.sensors, duration_s)
    config = f"{a.sensors}_noise{a.noise:g}{'_quick' if a.quick else ''}{a.label}"
    out = a.work / f"results_{config}.json"
    results = []
    for k in range(starts):
        r = run_start(a.work, data, a.sensors, a.noise, k, a.seed0, a.workers, a.quick,
                      list(BENCH_OPTIONS) + a.option, a.label)
        results.append(r)
        atomic_write_json(out, {"config": config, "noise": a.noise, "sensors": a.sensors, "options": a.option,
                                "duration_s": duration_s, "results": results})
        print(f"start {r['start_index']}: {'PASS' if r['pass'] else 'FAIL'} in {r['wall_time_s']:.0f} s "
              f"(J {r['objective']:.3g}, {r['evaluations']} evaluations)", flush=True)
    print_table(results, a.noise)
    print(f"results: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

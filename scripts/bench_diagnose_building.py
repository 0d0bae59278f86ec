#!/usr/bin/env python
"""Benchmark: a diagnosis of OpenSees-made release tests of a building documented bearing by
bearing, with its wall time and peak memory (targets: ≤ 20 min on 2 cores, ≤ 4 GB in all).

    python scripts/bench_diagnose_building.py [--tests 3] [--duration 25] [--rate 200]
        [--seed 5] [--workers 2] [--work out/bench_diagnose_building]

The building: the frame3 geometry (models/frame3: four diaphragms, the base slab and three
storeys, 3 plan DOFs each, its condensed stiffness at λk = 1, λc = 0.005) on 8 bilinear (BHM)
rubber bearings with viscous dampers and 6 Coulomb (CCFM) sliders carrying 1 % of the
weight, with 9 accelerometers, two of them transverse (B1y, R2y: nearly quiet under the
releases along x).  Written here as two model files:

* the truth (:data:`RUBBER`, :data:`SLIDER_FORCE_N`);
* the documentation: every rubber bearing's k0, k1, u_y and viscous coefficient its own
  truth × 1 ± U(0.05, 0.10) (sign and size drawn per bearing and quantity, numpy seed
  ``--seed``), so the bearings of the one group differ from each other as well as from the
  truth; the sliders' friction is documented exactly.

The data: ``--tests`` releases along x from u0 = 0.09, 0.07, 0.06 m (cycled), each
``--duration`` s after a 1 s hold, made by the OpenSeesPy generator
(drakeiso.validation.opensees_data: its own stick model, Newmark at 1 ms, an 80 Hz
zero-phase anti-alias filter, ``--rate`` Hz), with 2 % white noise (the quiet channels' noise
follows the x channels' RMS) and a DC offset of 0.01–0.03 m/s² on every channel.

The diagnosis runs as a user runs it, ``drakeiso diagnose DOC DATA --out OUT --workers N``
(the documented, calibrated baseline; 3 rounds of at most 3 candidates), in a child process.
Reported: wall time (s), the peak of the summed resident memory of the process and its
workers (sampled every 0.2 s, GB), the outcome and its answer, the final excess over the
noise, and the calibrated group factors against the mean truth/documented ratio of the
bearings.  The result is written atomically to WORK/result.json.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from drakeiso.validation.layouts import FRAME3_RUBBER as RUBBER  # noqa: E402  (truth of each rubber bearing)
from drakeiso.validation.layouts import FRAME3_SLIDER_FORCE_N as SLIDER_FORCE_N  # noqa: E402,F401
from drakeiso.validation.layouts import NOMINAL  # noqa: E402,F401
from drakeiso.validation.layouts import frame3_bearings  # noqa: E402

U0_M = (0.09, 0.07, 0.06)
"""Release amplitudes along x, m (cycled over the tests)."""
QUIET = ("B1y", "R2y")
"""The transverse channels (nearly quiet under releases along x)."""


def building(seed: int | None) -> dict:
    """The model file as a dict: the truth (seed None) or its documentation (module
    docstring; drakeiso.validation.layouts.frame3_bearings)."""
    return frame3_bearings(seed)


def write_inputs(work: Path, tests: int, duration_s: float, rate_hz: float, seed: int) -> tuple:
    """(documented model path, dataset manifest path, truth/documented ratios), the data made
    once per configuration and kept in ``work``."""
    from drakeiso.validation.opensees_data import make_opensees_release_dataset

    work.mkdir(parents=True, exist_ok=True)
    truth, doc = building(None), building(seed)
    paths = {}
    for name, spec in (("truth", truth), ("documented", doc)):
        paths[name] = work / f"{name}.yaml"
        paths[name].write_text(yaml.safe_dump(spec, sort_keys=False))
    data = work / f"data_{tests}x{duration_s:g}s_{rate_hz:g}Hz" / "dataset.yaml"
    if not data.exists():
        rng = np.random.default_rng(seed + 1000)
        names = [s["name"] for s in truth["sensors"]]
        offsets = {n: float(rng.choice([-1, 1]) * rng.uniform(0.01, 0.03)) for n in names}
        t0 = time.time()
        make_opensees_release_dataset(paths["truth"], data.parent, [(U0_M[k % len(U0_M)], (1.0, 0.0))
                                                                    for k in range(tests)],
                                      duration_s=duration_s, rate_hz=rate_hz, pre_release_s=1.0,
                                      quiet=QUIET, offset_m_s2=offsets, noise=0.02, seed=seed,
                                      name="frame3-bearings-opensees",
                                      progress=lambda s: print("  opensees", s, flush=True))
        print(f"data made by OpenSees in {time.time() - t0:.0f} s: {data}", flush=True)
    ratios = {}
    keys = {"k0": ("hysteresis", "k0_N_per_m"), "k1": ("hysteresis", "k1_N_per_m"),
            "u_y": ("hysteresis", "u_y_m"), "c": (None, "viscous_N_s_per_m")}
    for q, (sub, key) in keys.items():
        r = [(bt[sub][key] if sub else bt[key]) / (bd[sub][key] if sub else bd[key])
             for bt, bd in zip(truth["isolation"]["bearings"][:8], doc["isolation"]["bearings"][:8])]
        ratios[q] = float(np.mean(r))
    return paths["documented"], data, ratios


def run_measured(cmd, poll_s: float = 0.2) -> tuple:
    """Run ``cmd``; returns (exit code, wall time s, peak summed RSS of it and its children, B,
    stderr)."""
    import psutil

    t0 = time.time()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    ps, peak = psutil.Process(proc.pid), 0
    while proc.poll() is None:
        try:
            tree = [ps] + ps.children(recursive=True)
            peak = max(peak, sum(p.memory_info().rss for p in tree if p.is_running()))
        except psutil.Error:
            pass
        time.sleep(poll_s)
    return proc.returncode, time.time() - t0, peak, proc.stderr.read()


def main(argv=None) -> int:
    from drakeiso.io.atomic import atomic_write_json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tests", type=int, default=3)
    ap.add_argument("--duration", type=float, default=25.0, help="s after each release")
    ap.add_argument("--rate", type=float, default=200.0, help="sampling rate, Hz")
    ap.add_argument("--seed", type=int, default=5, help="seed of the nominal errors (and of the noise)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--work", type=Path, default=REPO / "out" / "bench_diagnose_building")
    a = ap.parse_args(argv)
    doc, data, ratios = write_inputs(a.work, a.tests, a.duration, a.rate, a.seed)
    out = a.work / f"diagnosis_{a.tests}x{a.duration:g}s"
    load0 = os.getloadavg()[0]
    code, wall, peak, err = run_measured([sys.executable, "-m", "drakeiso.cli", "diagnose", str(doc), str(data),
                                          "--out", str(out), "--workers", str(a.workers), "--quiet"])
    if code != 0:
        print(err.strip(), file=sys.stderr)
        return code
    d = json.loads((out / "diagnosis.json").read_text())
    params = d["baseline"]["params"]
    calib = {q: params.get(f"{q}_scale[rubber]", params.get(f"{q}_scale")) for q in ("k0", "k1", "u_y", "c")}
    result = {"tests": a.tests, "duration_s": a.duration, "rate_hz": a.rate, "seed": a.seed, "workers": a.workers,
              "wall_time_s": wall, "peak_memory_GB": peak / 1e9, "load_average_before": load0,
              "load_average_after": os.getloadavg()[0], "outcome": d["outcome"], "answer": d["answer"],
              "final_excess_over_noise": d["final"]["excess_over_noise"],
              "baseline_excess_over_noise": d["baseline"]["excess_over_noise"],
              "accepted": [f["effect"] for f in d["findings"] if f["accepted"]],
              "calibrated_scale": calib, "truth_over_documented_mean": ratios,
              "baseline_params": params}
    atomic_write_json(a.work / "result.json", result)
    print(f"diagnosis of {a.tests} tests x {a.duration:g} s at {a.rate:g} Hz, {a.workers} workers: "
          f"{wall:.0f} s wall (limit 1200 s), peak memory {peak / 1e9:.2f} GB (limit 4 GB), "
          f"load average {load0:.1f} -> {result['load_average_after']:.1f}")
    print(f"outcome {d['outcome']}: {d['answer']}")
    print(f"excess over the noise: baseline {result['baseline_excess_over_noise']:.2f}, "
          f"final {result['final_excess_over_noise']:.2f}; accepted {result['accepted'] or 'nothing'}")
    for q, v in calib.items():
        if v is not None and not math.isnan(v):
            print(f"  {q}_scale {v:.4f} against the bearings' mean truth/documented {ratios[q]:.4f}")
    print(f"result: {a.work / 'result.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

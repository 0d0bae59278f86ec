#!/usr/bin/env python
"""Benchmark: wall time of a full diagnosis of FIVE release tests (target:
≤ 15 min on the 2-core machine).

    python scripts/bench_diagnose.py [--building solarino] [--effects superstructure_flexibility]
        [--tests 5] [--duration 10] [--rate 100] [--seed 31] [--source drake] [--workers 2]
        [--out out/bench_diagnose.json]

A hidden-effect case is drawn (drakeiso.validation.synth, 2 % noise and offsets), written to a
temporary folder and diagnosed with the command line's defaults (forward selection up to 3
rounds, 3 candidates per round, leave-one-test-out over the five tests).  Reported: wall and
CPU time (s), the load average before and after (the machine may be shared), simulations,
the principal finding against the hidden effect, gains, and the parameters against the
truth.  The result is written atomically to ``--out``.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from drakeiso.diagnose.core import DiagnoseOptions, Diagnoser  # noqa: E402
from drakeiso.validation.synth import draw_case, write_case  # noqa: E402
from drakeiso.io.atomic import atomic_write_json  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--building", default="solarino")
    ap.add_argument("--effects", default="superstructure_flexibility")
    ap.add_argument("--tests", type=int, default=5)
    ap.add_argument("--duration", type=float, default=10.0, help="s per release test")
    ap.add_argument("--rate", type=float, default=100.0, help="sampling rate, Hz")
    ap.add_argument("--seed", type=int, default=31)
    ap.add_argument("--source", default="drake", choices=("drake", "opensees"))
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="processes simulating each batch (DiagnoseOptions.workers; default all cores)")
    ap.add_argument("--out", type=Path, default=REPO / "out" / "bench_diagnose.json")
    a = ap.parse_args(argv)
    effects = [e for e in a.effects.split(",") if e]
    case = draw_case(a.building, effects, a.seed, n_tests=a.tests, duration_s=a.duration, rate_hz=a.rate)
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        model, data = write_case(case, Path(tmp), a.source)
        t0, c0 = time.time(), time.process_time()
        diag = Diagnoser(DiagnoseOptions(workers=a.workers, baseline="stripped"), log=lambda m: print(f"[{time.time() - t0:7.1f} s] {m}", flush=True)
                         ).fit(model, data)
        wall, cpu = time.time() - t0, time.process_time() - c0
    acc = [f for f in diag.findings if f.accepted]
    res = {"building": a.building, "hidden_effects": effects, "tests": a.tests, "duration_s": a.duration,
           "rate_hz": a.rate, "seed": a.seed, "source": a.source, "workers": a.workers,
           "wall_time_s": wall, "cpu_time_s_main_process": cpu, "within_15_min": wall <= 900.0,
           "load_average_before": load0, "load_average_after": os.getloadavg(),
           "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
           "simulations": diag.simulations, "principal": diag.principal,
           "accepted": [{"effect": f.effect, "gain": f.gain, "params": f.params} for f in acc],
           "truth": case.truth_params, "baseline_nrmse": diag.baseline["nrmse"], "final_nrmse": diag.final["nrmse"]}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(a.out, res)
    print(f"five-test diagnosis: {wall:.0f} s wall ({cpu:.0f} s CPU in the main process, {a.workers} workers), load {load0[0]:.1f} -> "
          f"{res['load_average_after'][0]:.1f}; principal {diag.principal} (hidden {'+'.join(effects)}); "
          f"{'within' if wall <= 900 else 'OVER'} 15 min; written {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

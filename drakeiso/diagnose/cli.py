"""``drakeiso diagnose MODEL.yaml DATASET.yaml --out DIR``: what the model gets wrong, why,
what fixes it (drakeiso.diagnose.core)."""
from __future__ import annotations

import json
import os
from pathlib import Path


def diagnose(model_path, dataset_path, out_dir, options=None, quiet=False, plots=True):
    """Python API of the command: run the diagnosis and write DIR/diagnosis.json,
    DIR/report.md and its figures; returns the Diagnosis."""
    from drakeiso.diagnose.core import DiagnoseOptions, Diagnoser, check_options, load_inputs
    from drakeiso.diagnose.report import write_report

    options = options or DiagnoseOptions()
    check_options(options)
    load_inputs(model_path, dataset_path)  # every input check before any output or fitting
    # (a re-run with the same inputs and options resumes from DIR/checkpoint)
    diag = Diagnoser(options, log=None if quiet else (lambda s: print(s, flush=True)),
                     checkpoint_dir=Path(out_dir) / "checkpoint").fit(model_path, dataset_path)
    write_report(diag, out_dir, title=Path(dataset_path).stem, plots=plots)
    return diag


def cmd_diagnose(args) -> int:
    from drakeiso.diagnose.core import DiagnoseOptions
    from drakeiso.diagnose.ladder import BASELINES
    from drakeiso.errors import InputError
    from drakeiso.io.arguments import check_number, check_output_dir, check_workers

    if args.baseline not in BASELINES:
        raise InputError(None, "--baseline", f"unknown baseline {str(args.baseline)[:40]!r} (one of "
                         f"{', '.join(BASELINES)})")

    check_output_dir("--out", args.out)
    check_number("--step", args.step, lower=0, lower_open=True, upper=0.1, unit="s")
    check_number("--max-rounds", args.max_rounds, lower=0, upper=100, integer=True)
    check_number("--max-candidates", args.max_candidates, lower=1, upper=100, integer=True)
    check_workers("--workers", args.workers)
    opts = DiagnoseOptions(max_rounds=args.max_rounds, max_candidates=args.max_candidates, step_s=args.step,
                           workers=args.workers, baseline=args.baseline)
    diag = diagnose(args.model, args.dataset, args.out, opts, quiet=args.quiet)
    acc = [f for f in diag.findings if f.accepted]
    print(json.dumps({"outcome": diag.outcome, "baseline": args.baseline, "principal_effect": diag.principal,
                      "explained": diag.final.get("explained"),
                      "excess_over_noise": round(diag.final.get("excess_over_noise", float("nan")), 4),
                      "accepted": [{"effect": f.effect, "gain": round(f.gain, 4)} for f in acc],
                      "baseline_nrmse": round(diag.baseline["nrmse"], 5), "final_nrmse": round(diag.final["nrmse"], 5),
                      "report": str(Path(args.out) / "report.md")}, indent=2))
    return 0


def register(sub):
    p = sub.add_parser("diagnose", help="find what the model gets wrong, name the cause, extend the model")
    p.add_argument("model", help="building model YAML")
    p.add_argument("dataset", help="dataset manifest YAML (release tests)")
    p.add_argument("--out", required=True, help="output folder (diagnosis.json, report.md, PNGs)")
    p.add_argument("--max-rounds", type=int, default=3, help="forward-selection rounds (default 3)")
    p.add_argument("--max-candidates", type=int, default=3, help="extensions fitted per round (default 3)")
    p.add_argument("--step", type=float, default=0.005,
                   help="fixed RK3 step of the fits the Newmark scheme cannot step (TFP, Bouc–Wen), s")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="processes simulating the candidates of each batch (default: all cores; "
                        "the result does not depend on it)")
    p.add_argument("--baseline", default="documented",
                   help="model the diagnosis starts from: documented (the file as documented, calibrated; "
                        "default) or stripped (rigid, BHM/SDM, no friction, no eccentricity)")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    p.set_defaults(func=cmd_diagnose)

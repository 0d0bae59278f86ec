#!/usr/bin/env python
"""Benchmark drakeiso's simulator against independent peers (OpenSeesPy, scipy solve_ivp).

Cases (same model objects for every code):
  a  Solarino THM+CCFM lumped device (4 quarters), RIGID superstructure, push-and-release
  b  Solarino THM+CCFM, FLEXIBLE superstructure (10 condensed DOFs x, rz per floor)
  c  FPS Example 2 frame under the Newhall record (placeholder: skipped when
     models/almazan_example2/ does not exist)
plus the batch-throughput check: drakeiso's batch path (MakeIsolatedBuildingDiagram(model,
copies=N), fixed-step RK3) against N serial OpenSeesPy runs of the same rigid model, and
the batch == N separate runs check (1e-9).

Agreement is checked BEFORE times are reported: NRMSE = RMS(a − b)/RMS(b) over all samples
and all sensor channels of the sensor accelerations (m/s², 200 Hz), reference = drakeiso
default config; the base displacement NRMSE is reported as well.  Limit 1 %.  A case whose
codes disagree is reported as FAILED and its times are withheld.

Usage:
  python scripts/bench_simulate.py [--duration 30] [--quick] [--cases a,b,c] [--copies 16]
                                   [--out out/bench_simulate.json]
"""
from __future__ import annotations

import argparse
import dataclasses as dc
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from drakeiso.diagram import MakeIsolatedBuildingDiagram  # noqa: E402
from drakeiso.io.model_file import load_model  # noqa: E402
from drakeiso.peers import nrmse, opensees_available, opensees_release, scipy_release  # noqa: E402
from drakeiso.simulate import DEFAULT_CONFIG, Excitation, Runner  # noqa: E402

SOLARINO = REPO / "models" / "solarino" / "solarino_thm_ccfm.yaml"
EXAMPLE2 = REPO / "models" / "almazan_example2"
U0 = 0.110  # m, test 6 of Table 1 (THM + CCFM)
U0_BATCH = [0.104, 0.113, 0.110, 0.086, 0.089]  # tests 3/5/6/7/8
DT_OUT = 0.005  # s (200 Hz)
TOL = 0.01
FIXED = SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.002, use_error_control=False,
                        publish_every_time_step=False)


def cfg_dict(c: SimulatorConfig):
    return {"integration_scheme": c.integration_scheme, "max_step_size": c.max_step_size,
            "accuracy": c.accuracy, "use_error_control": c.use_error_control}


def run_drakeiso(model, u0, T, config):
    t0 = time.perf_counter()
    runner = Runner(model, Excitation.release(u0), config)
    build = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = runner.run(T, DT_OUT, energy=False)
    wall = time.perf_counter() - t0
    bx = res.base_displacement_m(runner.building.layout)
    return {"acc": res.sensor_accelerations_m_s2, "base": bx[:, 0], "wall": wall, "build": build,
            "steps": res.steps, "nderiv": res.derivative_evaluations}


def release_case(name, model, T, log):
    codes, skipped = {}, {}
    log(f"[{name}] drakeiso default config ...")
    codes["drakeiso"] = dict(run_drakeiso(model, U0, T, DEFAULT_CONFIG), config=cfg_dict(DEFAULT_CONFIG))
    log(f"   {codes['drakeiso']['wall']:.2f} s, {codes['drakeiso']['steps']} steps")
    log(f"[{name}] drakeiso fixed-step RK3 (batch config) ...")
    codes["drakeiso_fixed"] = dict(run_drakeiso(model, U0, T, FIXED), config=cfg_dict(FIXED))
    log(f"   {codes['drakeiso_fixed']['wall']:.2f} s")
    log(f"[{name}] scipy solve_ivp RK45 ...")
    s = scipy_release(model, U0, T, DT_OUT)
    codes["scipy"] = {"acc": s.sensor_accelerations_m_s2, "base": s.base_displacement_m[:, 0],
                      "wall": s.wall_time_s, "config": s.info}
    log(f"   {s.wall_time_s:.2f} s")
    if opensees_available():
        log(f"[{name}] OpenSeesPy ...")
        try:
            o = opensees_release(model, U0, T, DT_OUT)
            codes["opensees"] = {"acc": o.sensor_accelerations_m_s2, "base": o.base_displacement_m[:, 0],
                                 "wall": o.wall_time_s, "config": o.info}
            log(f"   {o.wall_time_s:.2f} s")
        except NotImplementedError as e:
            log(f"   SKIPPED: {e}")
            skipped["opensees"] = str(e)
    else:
        log(f"[{name}] OpenSeesPy not importable: skipped")
    ref = codes["drakeiso"]
    out = {"model": model.name, "rigid": model.rigid, "u0_m": U0, "duration_s": T, "dt_out_s": DT_OUT,
           "codes": {}}
    ok_all = True
    for k, c in codes.items():
        e_acc = nrmse(c["acc"], ref["acc"]) if k != "drakeiso" else 0.0
        e_base = nrmse(c["base"], ref["base"]) if k != "drakeiso" else 0.0
        ok = e_acc <= TOL
        ok_all &= ok
        out["codes"][k] = {"wall_s": c["wall"], "config": c["config"], "nrmse_acc_vs_drakeiso": e_acc,
                           "nrmse_base_disp_vs_drakeiso": e_base, "agrees": ok,
                           **({"steps": c["steps"], "derivative_evaluations": c["nderiv"],
                               "build_s": c["build"]} if "steps" in c else {})}
    if "scipy" in codes and "opensees" in codes:
        out["nrmse_acc_opensees_vs_scipy"] = nrmse(codes["opensees"]["acc"], codes["scipy"]["acc"])
    out["agree"] = bool(ok_all)
    out["skipped_codes"] = skipped
    for k, c in out["codes"].items():
        c["time_ratio_to_drakeiso"] = c["wall_s"] / out["codes"]["drakeiso"]["wall_s"]
    return out


def batch_check(model, T, N, log):
    """Throughput of the batch path vs serial OpenSeesPy; batch == N separate runs."""
    exs = [Excitation.release(U0_BATCH[i % len(U0_BATCH)]) for i in range(N)]
    t0 = time.perf_counter()
    b = MakeIsolatedBuildingDiagram(model, copies=N)
    runner = Runner(b, exs, FIXED)
    build = time.perf_counter() - t0
    log(f"[batch] drakeiso {N} copies, fixed-step RK3, {T} s ...")
    t0 = time.perf_counter()
    res = runner.run(T, DT_OUT, energy=False)
    wall_batch = time.perf_counter() - t0
    ns = len(model.sensors)
    log(f"   {wall_batch:.2f} s ({N / wall_batch:.2f} sim/s); separate runs ...")
    sep_runner = Runner(model, exs[0], FIXED)
    max_dev, t_sep = 0.0, 0.0
    for c in range(N):
        sep_runner.excitation = exs[c]
        t0 = time.perf_counter()
        r1 = sep_runner.run(T, DT_OUT, energy=False)
        t_sep += time.perf_counter() - t0
        A, B = res.sensor_accelerations_m_s2[:, c * ns:(c + 1) * ns], r1.sensor_accelerations_m_s2
        max_dev = max(max_dev, float(np.max(np.abs(A - B)) / np.max(np.abs(B))))
    out = {"copies": N, "duration_s": T, "config": cfg_dict(FIXED), "build_s": build,
           "drakeiso_batch_wall_s": wall_batch, "drakeiso_batch_sims_per_s": N / wall_batch,
           "drakeiso_serial_wall_s": t_sep, "drakeiso_serial_sims_per_s": N / t_sep,
           "batch_vs_separate_max_rel_dev": max_dev, "batch_equals_separate": max_dev <= 1e-9}
    if opensees_available():
        log(f"[batch] OpenSeesPy serial x{N} ...")
        t0 = time.perf_counter()
        dev = 0.0
        for c in range(N):
            o = opensees_release(model, U0_BATCH[c % len(U0_BATCH)], T, DT_OUT)
            A = res.sensor_accelerations_m_s2[:, c * ns:(c + 1) * ns]
            dev = max(dev, nrmse(A, o.sensor_accelerations_m_s2))
        w = time.perf_counter() - t0
        out.update({"opensees_serial_wall_s": w, "opensees_sims_per_s": N / w,
                    "opensees_vs_batch_max_nrmse_acc": dev,
                    "throughput_ratio_drakeiso_batch_over_opensees": (N / wall_batch) / (N / w)})
    return out


def markdown(results):
    lines = ["| case | code | configuration | wall time (s) | time / drakeiso | NRMSE acc. vs drakeiso | "
             "NRMSE base disp. | agrees (≤ 1 %) |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for case, r in results["cases"].items():
        if r.get("skipped"):
            lines.append(f"| {case} | – | skipped: {r['skipped']} | | | | | |")
            continue
        for k, c in r["codes"].items():
            cfg = c["config"]
            if k.startswith("drakeiso"):
                desc = (f"{cfg['integration_scheme']}, " + (f"accuracy {cfg['accuracy']:g}" if cfg["use_error_control"]
                                                             else f"fixed h = {cfg['max_step_size']} s"))
            elif k == "scipy":
                desc = f"solve_ivp {cfg['method']}, rtol {cfg['rtol']:g}, atol {cfg['atol']:g}"
            else:
                desc = f"Newmark avg. accel., dt = {cfg['dt_s']} s"
            wall = f"{c['wall_s']:.2f}" if r["agree"] else "withheld"
            ratio = f"{c['time_ratio_to_drakeiso']:.2f}" if r["agree"] else "–"
            lines.append(f"| {case} | {k} | {desc} | {wall} | {ratio} | {c['nrmse_acc_vs_drakeiso']:.2e} | "
                         f"{c['nrmse_base_disp_vs_drakeiso']:.2e} | {'yes' if c['agrees'] else 'NO'} |")
    b = results.get("batch")
    if b:
        lines += ["", f"Batch throughput ({b['copies']} copies, {b['duration_s']} s each, fixed-step RK3 "
                  f"h = {b['config']['max_step_size']} s): drakeiso batch {b['drakeiso_batch_sims_per_s']:.2f} sim/s, "
                  f"drakeiso serial {b['drakeiso_serial_sims_per_s']:.2f} sim/s"
                  + (f", OpenSeesPy serial {b['opensees_sims_per_s']:.2f} sim/s; ratio drakeiso batch / OpenSeesPy = "
                     f"{b['throughput_ratio_drakeiso_batch_over_opensees']:.2f}" if "opensees_sims_per_s" in b else "")
                  + f". Batch vs separate runs: max rel. deviation {b['batch_vs_separate_max_rel_dev']:.1e} "
                  f"({'OK' if b['batch_equals_separate'] else 'FAILED'} at 1e-9)."]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=30.0, help="simulated time per release, s")
    ap.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    ap.add_argument("--cases", default="a,b,c")
    ap.add_argument("--copies", type=int, default=16, help="batch size N of the throughput check")
    ap.add_argument("--batch-duration", type=float, default=None, help="s (default: --duration)")
    ap.add_argument("--no-batch", action="store_true")
    ap.add_argument("--out", default=str(REPO / "out" / "bench_simulate.json"))
    a = ap.parse_args(argv)
    T = 3.0 if a.quick else a.duration
    Tb = a.batch_duration or (2.0 if a.quick else T)
    N = 4 if a.quick else a.copies

    def log(msg):
        print(msg, flush=True)

    model = load_model(SOLARINO)
    rigid = dc.replace(model, rigid=True)
    results = {"machine": {"platform": platform.platform(), "python": platform.python_version(),
                           "cpus": os.cpu_count(), "loadavg": os.getloadavg()},
               "metric": "NRMSE = RMS(a-b)/RMS(b) over all samples and sensor channels of the sensor "
                         "accelerations (200 Hz); reference = drakeiso default config; limit 1 %",
               "cases": {}}
    cases = [c.strip() for c in a.cases.split(",") if c.strip()]
    if "a" in cases:
        results["cases"]["a"] = release_case("a: rigid lumped", rigid, T, log)
    if "b" in cases:
        results["cases"]["b"] = release_case("b: flexible 10 DOF", model, T, log)
    if "c" in cases:
        if not EXAMPLE2.is_dir():
            msg = f"{EXAMPLE2.relative_to(REPO)}/ does not exist (FPS Example 2 model not built yet)"
            log(f"[c] SKIPPED: {msg}")
            results["cases"]["c"] = {"skipped": msg}
        else:
            log("[c] SKIPPED: models/almazan_example2/ exists but the Newhall comparison is not implemented "
                "in this script yet (peers do not model FPS)")
            results["cases"]["c"] = {"skipped": "FPS Example 2 comparison not implemented (peers lack FPS)"}
    if not a.no_batch:
        results["batch"] = batch_check(rigid, Tb, N, log)
    for k, r in results["cases"].items():
        if not r.get("skipped") and not r["agree"]:
            log(f"[{k}] FAILED agreement check: times withheld")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2, default=float))
    md = markdown(results)
    print("\n" + md)
    print(f"\nwritten {out}")
    bad = [k for k, r in results["cases"].items() if not r.get("skipped") and not r["agree"]]
    if results.get("batch") and not results["batch"]["batch_equals_separate"]:
        bad.append("batch")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

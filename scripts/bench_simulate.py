#!/usr/bin/env python
"""Benchmark drakeiso's simulator against independent peers (OpenSeesPy, scipy solve_ivp).

Cases (the same BuildingModel for every code; push-and-release from u0 = 0.110 m along x,
output 200 Hz):
  a  Solarino THM+CCFM lumped device (Table 1), RIGID superstructure
     (models/solarino/solarino_thm_ccfm.yaml with superstructure.model: rigid), 30 s
  b  the full Solarino model: 10 condensed DOFs (x, rz per floor, Table 3, λk, λc of
     Table 4) on 12 THM rubber bearings + 13 CCFM sliders at plan positions
     (models/solarino/solarino_bearings.yaml), 30 s
  c  FPS Example 2 frame (models/almazan_example2/almazan_example2_sdm.yaml: slab + roof,
     6 condensed DOFs, four upward SDM FPS, R = 1.5 m, μ = 0.05) under the first
     --duration-c s (default 10) of the Newhall record (RSN1044_NORTHR_NWH360, x), read from
     ../shared/ground_motions (skipped with a message when absent; never copied here).
     Codes: drakeiso default config (the FPS Newmark scheme, drakeiso.fps_newmark, h = 0.5 ms)
     against the REFERENCE (the same scheme at h = 0.1 ms); the continuous diagram under
     error-controlled RK3 (accuracy 1e-6) and fixed-step RK3 h = 2 ms (run only if
     ω_max·h ≤ 1.5) over the first --window-c s (default 2); scipy solve_ivp RK45 of the same
     SDM equations; OpenSeesPy with four singleFPBearing elements (a small-deformation model,
     hence the SDM).  Compared responses (200 Hz): roof and slab x displacement, the four
     isolators' x displacement, base shear V_x low-passed at 20 Hz (all must be ≤ 1 %, the
     default also against scipy).
plus, with --batch, the batch check: --copies (default 32) copies of case b's model in one
Newmark diagram against serial OpenSeesPy runs of it, with the peak resident memory.

Codes of cases a and b, each against the converged REFERENCE (drakeiso's Newmark scheme at
h = 0.1 ms) on zero-phase low-passed sensor accelerations (limit 1 %):
  drakeiso       the default config: Newmark average acceleration, h = 1 ms (drakeiso.newmark)
  drakeiso_rk3   the continuous diagram under error-controlled RK3, accuracy 1e-6, over the
                 first --window-b s of case b (all of case a); so are scipy and opensees_3d
  scipy          solve_ivp RK45 (rtol 1e-8, atol 1e-10) of the continuous equations
                 (drakeiso.validation.peers.scipy_release), over the same window
  opensees       OpenSeesPy plan model (drakeiso.validation.opensees_data: ndm 2 / ndf 3,
                 zeroLength elements with circular laws, Newmark 1 ms, Newton), the model's
                 stick stiffness
  opensees_3d    OpenSeesPy 3-D model with rigid links and Lagrange constraints
                 (drakeiso.validation.peers.opensees_release)
Times are wall time of the run alone (models built and the kernel compiled beforehand for
drakeiso; OpenSees's model building and push are inside its time), compared per simulated
second.  The script exits 1 if drakeiso's default disagrees with the reference.

Usage:
  python scripts/bench_simulate.py [--duration 30] [--duration-b 30] [--window-b 1]
                                   [--duration-c 10] [--window-c 2] [--quick] [--cases a,b,c]
                                   [--batch --copies 32] [--merge] [--out out/bench_simulate.json]
(--merge keeps the other cases of an existing --out JSON, e.g. to rerun only case c.)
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
from drakeiso.io.atomic import atomic_write_text  # noqa: E402
from drakeiso.io.model_file import load_model  # noqa: E402
from drakeiso.validation.peers import nrmse, opensees_available, opensees_release, scipy_release  # noqa: E402
from drakeiso.newmark import NewmarkConfig  # noqa: E402
from drakeiso.simulate import DEFAULT_CONFIG, Excitation, Runner  # noqa: E402

SOLARINO = REPO / "models" / "solarino" / "solarino_thm_ccfm.yaml"
SOLARINO_BEARINGS = REPO / "models" / "solarino" / "solarino_bearings.yaml"
EXAMPLE2 = REPO / "models" / "almazan_example2"
U0 = 0.110  # m, test 6 of Table 1 (THM + CCFM)
U0_BATCH = [0.104, 0.113, 0.110, 0.086, 0.089]  # tests 3/5/6/7/8
DT_OUT = 0.005  # s (200 Hz)
TOL = 0.01
LOWPASS_HZ = {"a": 5.0, "b": 20.0, "c": 20.0}
"""Agreement is judged on zero-phase low-passed accelerations (the raw NRMSE is reported
beside it): (a) 5 Hz, ten times the isolation frequency; (b) 20 Hz, above the four
fixed-base modes that carry the post-release burst (4.5, 5.5, 15.5, 19.5 Hz; the next,
25.6 Hz, is 66 % damped).  What it removes is the stick-spring oscillation of the
regularised friction (17 Hz rigid, ~31 Hz on the flexible base's own mass, amplitude
≤ F0/k_stick = 3.2 µm): once the base sticks, the undamped stick oscillation persists in
scipy and OpenSees (which resolve it, and agree on it) while drakeiso's error-controlled
RK3 damps it numerically (its amplitude is below the error tolerance), which alone gives
a raw NRMSE of ~9 % over 30 s in case (a) where the motion before sticking agrees to 1e-4."""
FIXED = SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.002, use_error_control=False,
                        publish_every_time_step=False)
NEWMARK = NewmarkConfig(time_step_s=0.001)
"""drakeiso's default for these models (drakeiso.simulate.default_config): Newmark, 1 ms."""
REFERENCE = NewmarkConfig(time_step_s=0.0001)
"""The converged reference of cases a and b: the same scheme at a tenth of the step (second
order: its own error is ~100x below the 1 ms run's).  Over the window it agrees with scipy's
RK45 at rtol 1e-8, an independent integration of the continuous equations."""
WINDOW_S = {"a": 30.0, "b": 2.0}
"""Simulated time (s) of the codes too slow for the whole record (drakeiso's error-controlled
RK3 on the continuous diagram, scipy): compared with the reference over this window, timed
per simulated second."""


def cfg_dict(c):
    if isinstance(c, NewmarkConfig):
        return {"integration_scheme": "newmark", "max_step_size": c.time_step_s, "accuracy": None,
                "use_error_control": False}
    return {"integration_scheme": c.integration_scheme, "max_step_size": c.max_step_size,
            "accuracy": c.accuracy, "use_error_control": c.use_error_control}


def run_drakeiso(model, u0, T, config):
    t0 = time.perf_counter()
    runner = Runner(model, Excitation.release(u0), config)
    build = time.perf_counter() - t0
    if isinstance(config, NewmarkConfig):  # compile the kernel outside the timed run
        runner.run(2 * DT_OUT, DT_OUT, energy=False)
    t0 = time.perf_counter()
    res = runner.run(T, DT_OUT, energy=False)
    wall = time.perf_counter() - t0
    bx = res.base_displacement_m(runner.building.layout)
    return {"acc": res.sensor_accelerations_m_s2, "base": bx[:, 0], "wall": wall, "build": build,
            "steps": res.steps, "nderiv": res.derivative_evaluations, "duration_s": T}


def lowpass(x, f_hz):
    """Zero-phase 4th-order Butterworth low-pass of the columns of x (200 Hz samples)."""
    from scipy.signal import butter, sosfiltfilt
    return sosfiltfilt(butter(4, f_hz, fs=1.0 / DT_OUT, output="sos"), np.asarray(x, float), axis=0)


def opensees_lean(model, u0, T):
    """The OpenSeesPy generator of drakeiso.validation.opensees_data (2-D plan model, zeroLength
    elements with circular laws, Transformation constraints, Newmark 1 ms, Newton) with the
    model's own stick stiffness, released at t = 0, sampled at 200 Hz (no filter)."""
    from drakeiso.validation.opensees_data import push_and_release
    ks = [b.friction.k_stick_N_per_m for b in model.bearings if b.friction is not None]
    r = push_and_release(model, u0, duration_s=T, dt_s=0.001, pre_release_s=0.0,
                         stick_stiffness_N_per_m=ks[0] if ks and len(set(ks)) == 1 else None)
    every = int(round(DT_OUT / 0.001))
    n = int(np.floor(T / DT_OUT + 1e-9)) + 1
    return {"acc": r.sensor_accelerations_m_s2[::every][:n], "base": r.body_displacement[::every, 0, 0][:n],
            "wall": r.wall_time_s, "config": r.info, "duration_s": T}


def release_case(name, key, model, T, log, lowpass_hz):
    """Cases a and b: every code against the converged reference (REFERENCE), low-passed."""
    codes, skipped = {}, {}
    Tw = min(T, WINDOW_S[key])
    log(f"[{name}] reference: drakeiso Newmark h = {REFERENCE.time_step_s} s, {T} s ...")
    ref = run_drakeiso(model, U0, T, REFERENCE)
    log(f"   {ref['wall']:.2f} s")
    log(f"[{name}] drakeiso default (Newmark h = {NEWMARK.time_step_s} s) ...")
    codes["drakeiso"] = dict(run_drakeiso(model, U0, T, NEWMARK), config=cfg_dict(NEWMARK))
    log(f"   {codes['drakeiso']['wall']:.2f} s")
    log(f"[{name}] drakeiso continuous diagram, RK3 accuracy 1e-6, first {Tw} s ...")
    codes["drakeiso_rk3"] = dict(run_drakeiso(model, U0, Tw, DEFAULT_CONFIG), config=cfg_dict(DEFAULT_CONFIG))
    log(f"   {codes['drakeiso_rk3']['wall']:.2f} s")
    log(f"[{name}] scipy solve_ivp RK45, first {Tw} s ...")
    s = scipy_release(model, U0, Tw, DT_OUT)
    codes["scipy"] = {"acc": s.sensor_accelerations_m_s2, "base": s.base_displacement_m[:, 0],
                      "wall": s.wall_time_s, "config": s.info, "duration_s": Tw}
    log(f"   {s.wall_time_s:.2f} s")
    if opensees_available():
        log(f"[{name}] OpenSeesPy, plan model (drakeiso.validation.opensees_data) ...")
        codes["opensees"] = opensees_lean(model, U0, T)
        log(f"   {codes['opensees']['wall']:.2f} s")
        log(f"[{name}] OpenSeesPy, 3-D model with rigid links (drakeiso.validation.peers), first {Tw} s ...")
        try:
            o = opensees_release(model, U0, Tw, DT_OUT)
            codes["opensees_3d"] = {"acc": o.sensor_accelerations_m_s2, "base": o.base_displacement_m[:, 0],
                                    "wall": o.wall_time_s, "config": o.info, "duration_s": Tw}
            log(f"   {o.wall_time_s:.2f} s")
        except NotImplementedError as e:
            log(f"   SKIPPED: {e}")
            skipped["opensees_3d"] = str(e)
    else:
        log(f"[{name}] OpenSeesPy not importable: skipped")
    out = {"model": model.name, "source": str(Path(model.source).relative_to(REPO)), "rigid": model.rigid,
           "bearings": len(model.bearings), "condensed_dofs": 0 if model.rigid else int(len(model.K)),
           "u0_m": U0, "duration_s": T, "window_s": Tw, "dt_out_s": DT_OUT, "lowpass_hz": lowpass_hz,
           "reference": {"config": cfg_dict(REFERENCE), "wall_s": ref["wall"]}, "codes": {}}
    ok_all = True
    for k, c in codes.items():
        n = len(c["acc"])
        r_acc, r_base = ref["acc"][:n], ref["base"][:n]
        e_lp = nrmse(lowpass(c["acc"], lowpass_hz), lowpass(r_acc, lowpass_hz))
        ok = e_lp <= TOL
        ok_all &= ok or k != "drakeiso"
        out["codes"][k] = {"wall_s": c["wall"], "simulated_s": c["duration_s"],
                           "wall_per_simulated_s": c["wall"] / c["duration_s"], "config": c["config"],
                           "nrmse_acc_vs_reference": nrmse(c["acc"], r_acc), "nrmse_acc_lowpass_vs_reference": e_lp,
                           "nrmse_base_disp_vs_reference": nrmse(c["base"], r_base), "agrees": bool(ok),
                           **({"steps": c["steps"], "build_s": c["build"]} if "steps" in c else {})}
    out["agree"] = bool(ok_all)
    out["skipped_codes"] = skipped
    d = out["codes"]["drakeiso"]["wall_per_simulated_s"]
    for c in out["codes"].values():
        c["time_ratio_to_drakeiso"] = c["wall_per_simulated_s"] / d
    return out


# ---- case c: FPS Example 2 frame under the Newhall record ------------------------------
RECORD = REPO.parent / "shared" / "ground_motions" / "RSN1044_NORTHR_NWH360.AT2"
EXAMPLE2_SDM = EXAMPLE2 / "almazan_example2_sdm.yaml"
DURATION_C = 10.0
"""s of the record in case c: the first 10 s hold the strong-motion phase of Newhall 360
(PGA 5.79 m/s² at 4.32 s, the isolators' peak displacement ~0.3 m at ~5 s).  The continuous
diagram under error control costs ~15–20 s of wall time per simulated second here (stick–slip
events of four bearings, normal and stick modes at ~500 rad/s): it runs the first --window-c s
only."""
OMEGA_H_MAX = 1.5
"""Fixed-step RK3 is run only when ω_max·h ≤ 1.5 (ω_max = the FPS normal/stick/rocking mode)."""


def _fastest_fps_mode(model):
    """ω_max (rad/s) of the base on its FPS normal and stick springs."""
    try:
        from drakeiso.bearings.fps import fps_fastest_mode_rad_s
        return fps_fastest_mode_rad_s(model)
    except ImportError:  # older checkout: the same estimate from the peer's parameters
        from drakeiso.validation.peers import fps_peer_parameters
        P, _ = fps_peer_parameters(model)
        b = model.floors[0]
        r = np.array([np.asarray(x.position_m, float) - b.com_m for x in model.bearings])
        kn, ks = P[:, 2], P[:, 4]
        w2 = [kn.sum() / b.mass_kg, ks.sum() / b.mass_kg, (kn * r[:, 1] ** 2).sum() / b.inertia_xy_kg_m2[0],
              (kn * r[:, 0] ** 2).sum() / b.inertia_xy_kg_m2[1]]
        return float(np.sqrt(max(w2)))


def fps_responses(r):
    """Compared responses of an FPSPeerResult: roof and slab x displacement (m), isolator x
    displacement of the four bearings (m), base shear V_x (N; the isolators' force on the
    structure) raw and low-passed (LOWPASS_HZ['c'])."""
    V = r.base_shear_N[:, 0]
    return {"roof_disp_x": r.floor_displacement_m[:, -1, 0], "slab_disp_x": r.floor_displacement_m[:, 0, 0],
            "isolator_disp_x": r.bearing_displacement_m[..., 0], "base_shear_x": V,
            "base_shear_x_lowpass": lowpass(V, LOWPASS_HZ["c"]) if np.all(np.isfinite(V)) else V,
            "normal_force": r.normal_force_N}


CHECKED_C = ("roof_disp_x", "slab_disp_x", "isolator_disp_x", "base_shear_x_lowpass")
"""Responses whose NRMSE must be ≤ 1 % (the raw base shear and the normal forces are reported:
they carry the µm stick vibration at ~80 Hz, damped in drakeiso by its stick dashpot and
undamped in the peers' elastic–plastic elements)."""


def fps_case(T, log, window_s=2.0):
    """Case c: drakeiso's default (the FPS Newmark scheme, drakeiso.fps_newmark) and the
    converged reference (the same scheme at h = 0.1 ms) over T s; the continuous diagram
    (error-controlled RK3; fixed-step RK3 if stable) over the first ``window_s`` s; scipy
    peer and OpenSeesPy peer (singleFPBearing: SDM) over T s.  Every code against the
    reference (over its own span); the default also against scipy."""
    from drakeiso.io.at2 import read_at2
    from drakeiso.validation.peers import drakeiso_fps_responses, opensees_fps_ground_motion, scipy_fps_ground_motion
    if not RECORD.is_file():
        return {"skipped": f"{RECORD} not found (the Newhall record is not in the repository)"}
    model = load_model(EXAMPLE2_SDM)
    rec = read_at2(RECORD)
    t = np.arange(0.0, min(T, rec.duration_s) + rec.dt_s / 2, rec.dt_s)
    ax = np.interp(t, rec.time_s, rec.acceleration_m_s2, left=0.0, right=0.0)
    ex = Excitation.ground_motion(t, ax)
    codes, skipped = {}, {}
    Tw = min(window_s, T)

    def drake(cfg, name, span):
        log(f"[c] drakeiso {name} over {span:g} s ...")
        t0 = time.perf_counter()
        runner = Runner(model, ex, cfg)
        if runner.newmark is not None:  # the kernel compiled (or loaded) before timing
            runner.run(2 * DT_OUT, DT_OUT, energy=False)
        build = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = runner.run(span, DT_OUT, energy=False)
        wall = time.perf_counter() - t0
        r = drakeiso_fps_responses(runner, res, wall)
        log(f"   {wall:.2f} s, {res.steps} steps")
        cfg = runner.config
        return {"resp": fps_responses(r), "wall": wall, "span": span, "config": cfg_dict(cfg), "steps": res.steps,
                "nderiv": res.derivative_evaluations, "build": build}

    ref = drake(REFERENCE, "reference (Newmark h = 0.1 ms)", T)
    codes["drakeiso"] = drake(None, "default config", T)
    codes["drakeiso_rk3"] = drake(DEFAULT_CONFIG, "continuous diagram, RK3 accuracy 1e-6", Tw)
    w = _fastest_fps_mode(model)
    if w * FIXED.max_step_size <= OMEGA_H_MAX:
        codes["drakeiso_fixed"] = drake(FIXED, f"fixed-step RK3 h = {FIXED.max_step_size} s", Tw)
    else:
        skipped["drakeiso_fixed"] = f"ω_max·h = {w * FIXED.max_step_size:.2f} > {OMEGA_H_MAX}"
    log("[c] scipy solve_ivp RK45 ...")
    s = scipy_fps_ground_motion(model, t, ax, T, DT_OUT)
    codes["scipy"] = {"resp": fps_responses(s), "wall": s.wall_time_s, "span": T, "config": s.info}
    log(f"   {s.wall_time_s:.2f} s")
    if opensees_available():
        log("[c] OpenSeesPy singleFPBearing ...")
        try:
            o = opensees_fps_ground_motion(model, t, ax, T, DT_OUT)
            codes["opensees"] = {"resp": fps_responses(o), "wall": o.wall_time_s, "span": T, "config": o.info}
            log(f"   {o.wall_time_s:.2f} s")
        except (NotImplementedError, RuntimeError) as e:
            log(f"   SKIPPED: {e}")
            skipped["opensees"] = str(e)
    else:
        log("[c] OpenSeesPy not importable: skipped")
        skipped["opensees"] = "openseespy not importable"
    R = ref["resp"]

    def errors(resp, other, span):
        """NRMSE over the first ``span`` s (the low-passed base shear filtered over that span
        in both, so a shorter run has no filter edge of its own)."""
        m = int(round(span / DT_OUT)) + 1
        out = {name: nrmse(np.asarray(resp[name])[:m], np.asarray(other[name])[:m]) for name in R}
        a, b = np.asarray(resp["base_shear_x"])[:m], np.asarray(other["base_shear_x"])[:m]
        if np.all(np.isfinite(a)) and np.all(np.isfinite(b)):
            out["base_shear_x_lowpass"] = nrmse(lowpass(a, LOWPASS_HZ["c"]), lowpass(b, LOWPASS_HZ["c"]))
        return out

    out = {"model": model.name, "source": str(EXAMPLE2_SDM.relative_to(REPO)), "rigid": model.rigid,
           "bearings": len(model.bearings), "condensed_dofs": int(len(model.K)), "record": RECORD.name,
           "excitation": "ground motion, x component", "duration_s": T, "window_s": Tw, "dt_out_s": DT_OUT,
           "fastest_fps_mode_rad_s": w, "lowpass_hz": LOWPASS_HZ["c"], "checked_responses": list(CHECKED_C),
           "peak_roof_disp_m": float(np.max(np.abs(R["roof_disp_x"]))),
           "peak_isolator_disp_m": float(np.max(np.abs(R["isolator_disp_x"]))),
           "peak_base_shear_over_W": float(np.max(np.abs(R["base_shear_x"]))
                                           / (model.total_mass_kg * model.gravity_m_s2)),
           "reference": {"config": ref["config"], "wall_s": ref["wall"], "steps": ref["steps"]}, "codes": {}}
    for k, c in codes.items():
        e = errors(c["resp"], R, c["span"])
        ok = max(e[n] for n in CHECKED_C) <= TOL
        out["codes"][k] = {"wall_s": c["wall"], "simulated_s": c["span"], "wall_per_simulated_s": c["wall"] / c["span"],
                           "config": c["config"], **{f"nrmse_{n}_vs_reference": v for n, v in e.items()},
                           "agrees": bool(ok),
                           **({"steps": c["steps"], "derivative_evaluations": c["nderiv"], "build_s": c["build"]}
                              if "steps" in c else {})}
    if "scipy" in codes:
        out["drakeiso_vs_scipy"] = {f"nrmse_{n}": v for n, v in
                                    errors(codes["drakeiso"]["resp"], codes["scipy"]["resp"], T).items()}
        out["reference_vs_scipy"] = {f"nrmse_{n}": v for n, v in errors(R, codes["scipy"]["resp"], T).items()}
    if "scipy" in codes and "opensees" in codes:
        out["opensees_vs_scipy"] = {f"nrmse_{n}": v for n, v in
                                    errors(codes["opensees"]["resp"], codes["scipy"]["resp"], T).items()}
    out["agree"] = bool(out["codes"]["drakeiso"]["agrees"] and (
        "drakeiso_vs_scipy" not in out or max(out["drakeiso_vs_scipy"][f"nrmse_{n}"] for n in CHECKED_C) <= TOL))
    out["skipped_codes"] = skipped
    d = out["codes"]["drakeiso"]["wall_per_simulated_s"]
    for c in out["codes"].values():
        c["time_ratio_to_drakeiso"] = c["wall_per_simulated_s"] / d
    return out


def batch_check(model, T, N, log, n_serial=4):
    """Throughput of drakeiso's batch (N copies in one Newmark diagram, sampled as it runs)
    against serial OpenSeesPy runs of the same model (drakeiso.validation.opensees_data; its
    rate from ``n_serial`` runs); batch == separate runs; peak resident memory."""
    import resource
    exs = [Excitation.release(U0_BATCH[i % len(U0_BATCH)]) for i in range(N)]
    t0 = time.perf_counter()
    runner = Runner(MakeIsolatedBuildingDiagram(model, copies=N), exs, NEWMARK)
    build = time.perf_counter() - t0
    runner.run(2 * DT_OUT, DT_OUT, energy=False)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    log(f"[batch] drakeiso {N} copies of {model.name}, Newmark, {T} s ...")
    t0 = time.perf_counter()
    res = runner.run(T, DT_OUT, energy=False)
    wall_batch = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    ns = len(model.sensors)
    log(f"   {wall_batch:.2f} s ({N / wall_batch:.3f} sim/s), peak RSS {rss:.0f} MiB; separate runs ...")
    sep_runner = Runner(model, exs[0], NEWMARK)
    max_dev, t_sep = 0.0, 0.0
    for c in range(min(N, n_serial)):
        sep_runner.excitation = exs[c]
        t0 = time.perf_counter()
        r1 = sep_runner.run(T, DT_OUT, energy=False)
        t_sep += time.perf_counter() - t0
        A, B = res.sensor_accelerations_m_s2[:, c * ns:(c + 1) * ns], r1.sensor_accelerations_m_s2
        max_dev = max(max_dev, float(np.max(np.abs(A - B)) / np.max(np.abs(B))))
    n_sep = min(N, n_serial)
    out = {"copies": N, "model": model.name, "duration_s": T, "config": cfg_dict(NEWMARK), "build_s": build,
           "drakeiso_batch_wall_s": wall_batch, "drakeiso_batch_sims_per_s": N / wall_batch,
           "drakeiso_serial_sims_per_s": n_sep / t_sep, "peak_rss_MiB": rss, "rss_before_batch_MiB": rss0,
           "batch_vs_separate_max_rel_dev": max_dev, "batch_equals_separate": max_dev <= 1e-9}
    if opensees_available():
        log(f"[batch] OpenSeesPy serial x{n_sep} ...")
        t0 = time.perf_counter()
        dev = 0.0
        for c in range(n_sep):
            o = opensees_lean(model, U0_BATCH[c % len(U0_BATCH)], T)
            A = res.sensor_accelerations_m_s2[:, c * ns:(c + 1) * ns]
            dev = max(dev, nrmse(lowpass(A, LOWPASS_HZ["b"]), lowpass(o["acc"], LOWPASS_HZ["b"])))
        w = time.perf_counter() - t0
        out.update({"opensees_serial_runs": n_sep, "opensees_serial_wall_s": w, "opensees_sims_per_s": n_sep / w,
                    "opensees_vs_batch_max_nrmse_acc_lowpass": dev,
                    "throughput_ratio_drakeiso_batch_over_opensees": (N / wall_batch) / (n_sep / w)})
    return out


def machine():
    """What ran the benchmark (the load average matters: the machine is shared)."""
    cpu = ""
    try:
        cpu = next(ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    import scipy
    try:
        from importlib.metadata import version
        ver = {k: version(k) for k in ("drake", "openseespy", "numpy", "scipy")}
    except Exception:  # noqa: BLE001
        ver = {"scipy": scipy.__version__}
    return {"platform": platform.platform(), "cpu": cpu, "python": platform.python_version(),
            "cpus": os.cpu_count(), "loadavg_start": os.getloadavg(), "versions": ver}


def markdown(results):
    lines = ["| case | code | configuration | simulated (s) | wall time (s) | time / drakeiso | "
             "NRMSE acc. vs reference (low-pass) | (raw) | agrees (≤ 1 %) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    if set(results["cases"]) <= {"c"}:
        lines = []

    def describe(k, cfg):
        if k.startswith("drakeiso") or k == "reference":
            if cfg["integration_scheme"] == "newmark":
                return f"Newmark, h = {cfg['max_step_size'] * 1e3:g} ms"
            return (f"{cfg['integration_scheme']}, " + (f"accuracy {cfg['accuracy']:g}" if cfg["use_error_control"]
                                                       else f"fixed h = {cfg['max_step_size']} s"))
        if k == "scipy":
            return f"solve_ivp {cfg['method']}, rtol {cfg['rtol']:g}, atol {cfg['atol']:g}"
        if "element" in cfg:
            return f"{cfg['element']}, Newmark, dt = {cfg['dt_s']} s"
        return f"{'plan model' if k == 'opensees' else '3-D model'}, Newmark, dt = {cfg['dt_s']} s"

    for case, r in results["cases"].items():
        if r.get("skipped"):
            lines.append(f"| {case} | – | skipped: {r['skipped']} | | | | | | |")
            continue
        if case == "c":
            continue
        for k, c in r["codes"].items():
            ratio = f"{c['time_ratio_to_drakeiso']:.2f}" if c["agrees"] else f"({c['time_ratio_to_drakeiso']:.2f})"
            lines.append(f"| {case} | {k} | {describe(k, c['config'])} | {c['simulated_s']:g} | {c['wall_s']:.2f} | "
                         f"{ratio} | {c['nrmse_acc_lowpass_vs_reference']:.2e} | {c['nrmse_acc_vs_reference']:.2e} | "
                         f"{'yes' if c['agrees'] else 'NO'} |")
    r = results["cases"].get("c")
    if r and not r.get("skipped"):
        lines += ["", "| case | code | configuration | simulated (s) | wall time (s) | time / drakeiso | NRMSE roof disp. | "
                  "NRMSE slab disp. | NRMSE isolator disp. | NRMSE base shear (low-pass) | NRMSE base shear (raw) | "
                  "agrees (≤ 1 %) |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for k, c in r["codes"].items():
            wall = f"{c['wall_s']:.2f}" if c["agrees"] else f"({c['wall_s']:.2f})"
            ratio = f"{c['time_ratio_to_drakeiso']:.2f}" if c["agrees"] else f"({c['time_ratio_to_drakeiso']:.2f})"
            e = lambda n: f"{c[f'nrmse_{n}_vs_reference']:.2e}"  # noqa: E731
            lines.append(f"| c | {k} | {describe(k, c['config'])} | {c['simulated_s']:g} | {wall} | {ratio} | "
                         f"{e('roof_disp_x')} | {e('slab_disp_x')} | {e('isolator_disp_x')} | "
                         f"{e('base_shear_x_lowpass')} | {e('base_shear_x')} | {'yes' if c['agrees'] else 'NO'} |")
        ovs, dvs = r.get("opensees_vs_scipy"), r.get("drakeiso_vs_scipy")
        lines.append(f"\nCase c: {r['source']} (SDM, {r['condensed_dofs']} condensed DOFs, {r['bearings']} FPS), "
                     f"{r['record']} x, first {r['duration_s']:g} s; reference "
                     f"{describe('reference', r['reference']['config'])} ({r['reference']['wall_s']:.1f} s); "
                     f"peak roof displacement {r['peak_roof_disp_m']:.3f} m, "
                     f"peak |V|/W {r['peak_base_shear_over_W']:.3f}; ω_max = {r['fastest_fps_mode_rad_s']:.0f} rad/s; "
                     f"base shear low-pass {r['lowpass_hz']:g} Hz"
                     + (f"; drakeiso vs scipy NRMSE roof {dvs['nrmse_roof_disp_x']:.2e}, isolator "
                        f"{dvs['nrmse_isolator_disp_x']:.2e}, base shear (low-pass) "
                        f"{dvs['nrmse_base_shear_x_lowpass']:.2e}" if dvs else "")
                     + (f"; OpenSeesPy vs scipy NRMSE roof {ovs['nrmse_roof_disp_x']:.2e}, isolator "
                        f"{ovs['nrmse_isolator_disp_x']:.2e}" if ovs else "")
                     + ". Time / drakeiso is per simulated second; in parentheses: the code disagrees (> 1 %).")
    for case, r in results["cases"].items():
        if not r.get("skipped") and case != "c":
            lines.append(f"\nCase {case}: {r['source']} ({'rigid' if r['rigid'] else str(r['condensed_dofs']) + ' condensed DOFs'}, "
                         f"{r['bearings']} bearing element(s)), {r['duration_s']:g} s from u0 = {r['u0_m']} m; "
                         f"reference {describe('reference', r['reference']['config'])} ({r['reference']['wall_s']:.1f} s); "
                         f"low-pass {r['lowpass_hz']:g} Hz; time / drakeiso is per simulated second.")
    m = results["machine"]
    lines.append(f"\nMachine: {m['cpu']}, {m['cpus']} cores, {m['platform']}, Python {m['python']}, "
                 f"{', '.join(f'{k} {v}' for k, v in m.get('versions', {}).items())}; load average at start "
                 f"{m['loadavg_start'][0]:.1f}, at end {m.get('loadavg_end', [float('nan')])[0]:.1f} (shared machine: "
                 "times are upper bounds).")
    b = results.get("batch")
    if b:
        lines += ["", f"Batch throughput ({b['copies']} copies of {b.get('model', '')}, {b['duration_s']} s each, "
                  f"Newmark h = {b['config']['max_step_size']} s): drakeiso batch {b['drakeiso_batch_sims_per_s']:.3f} sim/s, "
                  f"drakeiso serial {b['drakeiso_serial_sims_per_s']:.3f} sim/s"
                  + (f", OpenSeesPy serial {b['opensees_sims_per_s']:.3f} sim/s; ratio drakeiso batch / OpenSeesPy = "
                     f"{b['throughput_ratio_drakeiso_batch_over_opensees']:.1f}; low-passed agreement "
                     f"{b['opensees_vs_batch_max_nrmse_acc_lowpass']:.1e}" if "opensees_sims_per_s" in b else "")
                  + f"; peak resident memory {b['peak_rss_MiB']:.0f} MiB. Batch vs separate runs: max rel. deviation "
                  f"{b['batch_vs_separate_max_rel_dev']:.1e} ({'OK' if b['batch_equals_separate'] else 'FAILED'} at 1e-9)."]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=30.0, help="simulated time per release, s")
    ap.add_argument("--duration-b", type=float, default=None, help="simulated time of case b, s "
                    "(default: --duration)")
    ap.add_argument("--duration-c", type=float, default=DURATION_C, help="s of the Newhall record in "
                    "case c (default %(default)s)")
    ap.add_argument("--window-b", type=float, default=1.0, help="s of case b run by the slow codes "
                    "(continuous RK3, scipy; default %(default)s)")
    ap.add_argument("--window-c", type=float, default=2.0, help="s of case c run by the continuous diagram "
                    "(RK3; default %(default)s)")
    ap.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    ap.add_argument("--cases", default="a,b,c")
    ap.add_argument("--copies", type=int, default=32, help="batch size N of the throughput check")
    ap.add_argument("--batch-duration", type=float, default=None, help="s (default: --duration)")
    ap.add_argument("--batch", action="store_true", help="also run the batch-throughput check")
    ap.add_argument("--out", default=str(REPO / "out" / "bench_simulate.json"))
    ap.add_argument("--merge", action="store_true", help="keep the other cases of an existing --out JSON "
                    "(each case keeps the machine record of its own run)")
    a = ap.parse_args(argv)
    T = 3.0 if a.quick else a.duration
    WINDOW_S["b"] = 0.3 if a.quick else a.window_b
    Tb = a.batch_duration or (2.0 if a.quick else T)
    N = 4 if a.quick else a.copies

    def log(msg):
        print(msg, flush=True)

    model = load_model(SOLARINO)
    rigid = dc.replace(model, rigid=True)
    results = {"machine": machine(), "metric": "NRMSE = RMS(a-b)/RMS(b) over all samples and sensor channels "
               "of the sensor accelerations (200 Hz), low-passed; reference = drakeiso Newmark at 0.1 ms; limit 1 %",
               "command": " ".join(sys.argv), "cases": {}}
    cases = [c.strip() for c in a.cases.split(",") if c.strip()]
    t_start = time.perf_counter()
    if "a" in cases:
        results["cases"]["a"] = release_case("a: rigid lumped THM+CCFM", "a", rigid, T, log, LOWPASS_HZ["a"])
    if "b" in cases:
        Tb_case = a.duration_b or T
        results["cases"]["b"] = release_case("b: 10 DOF + 25 bearings", "b", load_model(SOLARINO_BEARINGS), Tb_case, log,
                                             LOWPASS_HZ["b"])
    if "c" in cases:
        results["cases"]["c"] = fps_case(3.0 if a.quick else a.duration_c, log, 1.0 if a.quick else a.window_c)
        if results["cases"]["c"].get("skipped"):
            log(f"[c] SKIPPED: {results['cases']['c']['skipped']}")
    if a.batch:
        results["batch"] = batch_check(load_model(SOLARINO_BEARINGS), Tb, N, log)
    results["machine"]["loadavg_end"] = os.getloadavg()
    results["total_wall_s"] = time.perf_counter() - t_start
    for k, r in results["cases"].items():
        if not r.get("skipped") and not r["agree"]:
            log(f"[{k}] FAILED agreement check: times withheld")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for r in results["cases"].values():
        r.setdefault("machine", results["machine"])
        r.setdefault("command", results["command"])
    if a.merge and out.is_file():
        old = json.loads(out.read_text())
        for k, r in old.get("cases", {}).items():
            if k not in results["cases"]:
                r.setdefault("machine", old.get("machine"))
                r.setdefault("command", old.get("command"))
                results["cases"][k] = r
        results["cases"] = dict(sorted(results["cases"].items()))
        if old.get("batch") and "batch" not in results:
            results["batch"] = old["batch"]
    atomic_write_text(out, json.dumps(results, indent=2, default=float))
    md = markdown(results)
    print("\n" + md)
    print(f"\nwritten {out}")
    bad = [k for k, r in results["cases"].items() if not r.get("skipped") and not r["agree"]]
    if results.get("batch") and not results["batch"]["batch_equals_separate"]:
        bad.append("batch")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

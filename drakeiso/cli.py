"""Command-line tool ``drakeiso``.

    drakeiso simulate MODEL.yaml (--release U0 [--direction 1,0] | --impulse VX,VY |
                                  --ground-motion FILE.AT2 [--scale S] [--ground-motion-y F]
                                  [--ground-motion-z F] [--vertical-scale S])
                     --duration T --out DIR
    drakeiso modes MODEL.yaml [--fixed-base] [--lambda-k X --lambda-c Y] [--json]
    drakeiso spectra [--ground-motion FILE.AT2] [--run DIR [--floors A,B]] --out DIR
    drakeiso export-opensees MODEL.yaml --out model.py [--rigid]

Bad input prints one line ``drakeiso: error: FILE: FIELD: problem`` and exits with 2.
"""
from __future__ import annotations

import argparse
import dataclasses as dc
import json
import sys
from pathlib import Path

import numpy as np

from drakeiso.errors import InputError
from drakeiso.optimize import WorkerDied


def _vector(text: str, n: int | None, what: str) -> tuple:
    try:
        v = tuple(float(s) for s in text.split(","))
    except ValueError:
        raise InputError(None, what, f"expected comma-separated numbers, got {text!r}") from None
    if n is not None and len(v) != n:
        raise InputError(None, what, f"expected {n} numbers, got {text!r}")
    from drakeiso.io.arguments import check_vector
    return check_vector(what, v)


def _apply_overrides(model, args):
    changes = {}
    if getattr(args, "lambda_k", None) is not None:
        if not args.lambda_k > 0:
            raise InputError(None, "--lambda-k", "must be > 0")
        changes["lambda_k"] = args.lambda_k
    if getattr(args, "lambda_c", None) is not None:
        if not args.lambda_c >= 0:
            raise InputError(None, "--lambda-c", "must be >= 0")
        changes["lambda_c"] = args.lambda_c
    if getattr(args, "rigid", False):
        changes["rigid"] = True
    return dc.replace(model, **changes) if changes else model


def _ground_excitation(args, duration):
    from drakeiso.io.at2 import ground_acceleration_grid
    from drakeiso.simulate import Excitation

    return Excitation.ground_motion(*ground_acceleration_grid(
        ((args.ground_motion, args.scale), (args.ground_motion_y, args.scale),
         (args.ground_motion_z, args.vertical_scale)), duration))


INTEGRATORS = {
    # name: (scheme, error-controlled)
    "auto": ("auto", False),
    "newmark": ("newmark", False),
    "runge_kutta3": ("runge_kutta3", True),
    "runge_kutta5": ("runge_kutta5", True),
    "bogacki_shampine3": ("bogacki_shampine3", True),
    "runge_kutta2": ("runge_kutta2", False),
    "explicit_euler": ("explicit_euler", False),
    "semi_explicit_euler": ("semi_explicit_euler", False),
}
"""Integrators ``simulate --integrator`` accepts.  ``newmark``: the fixed-step implicit
scheme of drakeiso.newmark at ``--max-step`` (default 1 ms); ``auto`` (the default): newmark
for every model it can step, else runge_kutta3 (drakeiso.simulate.default_config), and
runge_kutta3 whenever ``--accuracy`` or ``--fixed-step`` is given.  The
others are Drake's explicit schemes on the continuous diagram: the error-controlled ones take
their step from ``--accuracy`` (up to ``--max-step``); the rest step at exactly
``--max-step`` and have no error estimate."""
INTEGRATOR_ALIASES = {"rk2": "runge_kutta2", "rk3": "runge_kutta3", "rk5": "runge_kutta5",
                      "bs3": "bogacki_shampine3", "euler": "explicit_euler"}
REFUSED_INTEGRATORS = {
    "rk4": "Drake has no classical RK4; use runge_kutta5 (rk5) or runge_kutta3 (rk3)",
    "implicit_euler": "Drake's implicit integrators abort on the dense output simulate records "
                      "(PiecewisePolynomial::RemoveFinalSegment on a rejected step); use runge_kutta3",
    "radau1": "Drake's implicit integrators abort on the dense output simulate records; use runge_kutta3",
    "radau3": "Drake's implicit integrators abort on the dense output simulate records; use runge_kutta3",
    "velocity_implicit_euler": "Drake's implicit integrators abort on the dense output simulate records; "
                               "use runge_kutta3",
    "cenic": "CENIC needs a MultibodyPlant named 'plant' at the root of the diagram; use runge_kutta3",
}
DEFAULT_ACCURACY = 1e-6
DEFAULT_MAX_STEP_S = 0.01


def resolve_integrator(name: str) -> tuple:
    """(Drake scheme, error-controlled) of an ``--integrator`` value; InputError for a name
    outside :data:`INTEGRATORS` (aliases: rk2, rk3, rk5, bs3, euler)."""
    key = INTEGRATOR_ALIASES.get(name.strip().lower(), name.strip().lower())
    if key in INTEGRATORS:
        return INTEGRATORS[key]
    if key in REFUSED_INTEGRATORS:
        raise InputError(None, "--integrator", f"{name!r} is not supported: {REFUSED_INTEGRATORS[key]}")
    raise InputError(None, "--integrator", f"unknown integrator {name[:40]!r} (one of "
                     f"{', '.join(INTEGRATORS)}; aliases {', '.join(INTEGRATOR_ALIASES)})")


def simulator_config(args):
    """SimulatorConfig of the integrator options (``--integrator``, ``--accuracy``,
    ``--max-step``); warns when a fixed-step scheme is given an accuracy it cannot use."""
    from pydrake.systems.analysis import SimulatorConfig

    from drakeiso.errors import warn_implausible

    scheme, controlled = resolve_integrator(args.integrator)
    if scheme == "auto" and (args.accuracy is not None or getattr(args, "fixed_step", False)):
        scheme, controlled = INTEGRATORS["runge_kutta3"]  # an accuracy or --fixed-step asks for RK3
    if scheme in ("auto", "newmark"):
        if args.accuracy is not None:
            warn_implausible(None, "--accuracy", f"{scheme} steps at a fixed step: --accuracy is ignored")
        if scheme == "auto" and args.max_step is None:
            return None
        from drakeiso.newmark import NewmarkConfig
        from drakeiso.simulate import NEWMARK_STEP_S
        return NewmarkConfig(time_step_s=NEWMARK_STEP_S if args.max_step is None else args.max_step)
    if getattr(args, "fixed_step", False):
        controlled = False
    max_step = DEFAULT_MAX_STEP_S if args.max_step is None else args.max_step
    if not (np.isfinite(max_step) and max_step > 0):
        raise InputError(None, "--max-step", f"must be a finite number > 0 s, got {max_step!r}")
    if not controlled and args.accuracy is not None:
        what = ("runs at a fixed step (--fixed-step)" if INTEGRATORS.get(scheme, ("", False))[1]
                else "is a fixed-step integrator without error control")
        warn_implausible(None, "--accuracy", f"{scheme} {what}: --accuracy is ignored, it steps at "
                         f"--max-step = {max_step:g} s")
    acc = DEFAULT_ACCURACY if args.accuracy is None else args.accuracy
    return SimulatorConfig(integration_scheme=scheme, accuracy=acc, max_step_size=max_step,
                           use_error_control=controlled, publish_every_time_step=False)


def _config_for(building, cfg, args):
    """The run's config: ``auto`` resolved for this building; ``newmark`` refused (one line)
    for a model it cannot step; the Newmark step made to divide the output interval."""
    from drakeiso.newmark import NewmarkConfig, newmark_supported
    from drakeiso.simulate import default_config
    dt = 1.0 / args.output_rate
    if cfg is None or (isinstance(cfg, NewmarkConfig) and args.integrator == "auto" and not newmark_supported(building)):
        return default_config(building, dt)
    if isinstance(cfg, NewmarkConfig):
        if not newmark_supported(building):
            raise InputError(args.model, "--integrator", "newmark cannot step this model (TFP or Bouc–Wen "
                             "bearings, or FPS with other laws); use auto or runge_kutta3")
        ratio = dt / cfg.time_step_s
        if abs(ratio - round(ratio)) > 1e-9:
            raise InputError(None, "--max-step", f"the Newmark step {cfg.time_step_s:g} s must divide the output "
                             f"interval {dt:g} s (1/--output-rate)")
    return cfg


def _warn_no_vertical(args, building) -> None:
    from drakeiso.errors import warn_implausible

    if getattr(args, "ground_motion_z", None) and not any("z" in d for d in building.layout.body_dofs):
        warn_implausible(args.model, "--ground-motion-z", "the vertical record has no effect: the model "
                         "has no vertical DOF (only FPS bearings give the base one)")


def cmd_simulate(args) -> int:
    from drakeiso.diagram import MakeIsolatedBuildingDiagram
    from drakeiso.io.model_file import load_model
    from drakeiso.progress import Progress, simulator_monitor
    from drakeiso.recorder import recording_model
    from drakeiso.report import dumps, write_outputs
    from drakeiso.simulate import Excitation, Runner

    from drakeiso.io.arguments import check_release_plausible, check_simulate_args, check_simulation_memory

    scheme, _ = resolve_integrator(args.integrator)
    args.integrator = scheme
    check_simulate_args(args)
    from drakeiso.io.arguments import check_number
    check_number("--view-magnification", args.view_magnification, lower=0, lower_open=True)
    check_number("--realtime-rate", args.realtime_rate, lower=0, lower_open=True)
    check_number("--max-step", args.max_step, lower=0, lower_open=True, upper=args.duration, unit="s")
    cfg = simulator_config(args)
    model = _apply_overrides(load_model(args.model), args)
    check_simulation_memory("--duration/--output-rate", model, args.duration, 1.0 / args.output_rate,
                            0.001 if cfg is None else cfg.max_step_size)
    if args.release is not None:
        check_release_plausible("--release", model, args.release)
    if not args.duration > 0:
        raise InputError(None, "--duration", "must be > 0 s")
    if not args.output_rate > 0:
        raise InputError(None, "--output-rate", "must be > 0 Hz")
    given = [x is not None for x in (args.release, args.impulse, args.ground_motion)]
    if sum(given) != 1:
        raise InputError(None, "excitation", "give exactly one of --release, --impulse, --ground-motion")
    if args.release is not None:
        d = np.asarray(_vector(args.direction, 2, "--direction"))
        if not np.linalg.norm(d) > 0:
            raise InputError(None, "--direction", "zero direction vector")
        exc = Excitation.release(args.release, d)
    elif args.impulse is not None:
        exc = Excitation.impulse(_vector(args.impulse, 2, "--impulse"))
    else:
        exc = _ground_excitation(args, args.duration)
    building = MakeIsolatedBuildingDiagram(recording_model(model))
    _warn_no_vertical(args, building)
    cfg = _config_for(building, cfg, args)
    runner = Runner(building, exc, cfg).prepare(1.0 / args.output_rate)
    magnification = args.view_magnification or 1.0
    meshcat = live = None
    if args.meshcat or args.html:
        from pydrake.geometry import Meshcat

        from drakeiso.viz import LiveView, ViewerDiagram

        meshcat = Meshcat()
        if args.meshcat:
            print(f"drakeiso: Meshcat at {meshcat.web_url()}", file=sys.stderr, flush=True)
            live = LiveView(ViewerDiagram(building, meshcat, magnification), runner.plant_state_of)
            runner.simulator.set_target_realtime_rate(args.realtime_rate)
    progress = Progress(f"simulate {model.name}", args.duration, "s")
    runner.simulator.set_monitor(simulator_monitor(progress, *([live] if live else [])))
    result = runner.run(args.duration, 1.0 / args.output_rate)
    progress.close()
    summ = write_outputs(result, building, exc, Path(args.out), test_name=args.test_name, csv=args.csv)
    if meshcat is not None:
        from drakeiso.viz import save_html

        if args.html:
            save_html(building, result, args.html, magnification, meshcat=meshcat)
        elif args.meshcat:  # the replay, to scrub through in the browser
            from drakeiso.viz import replay
            replay(ViewerDiagram(building, meshcat, magnification), result.time_s, result.plant_state)
    e = summ["energy_J"]
    print(f"{model.name}: {exc.kind}, {args.duration:g} s, {result.steps} steps; "
          f"energy balance error {e['balance_error_relative']:.2e}; outputs in {args.out}")
    if args.json:
        print(dumps(summ))
    if args.meshcat and sys.stdin.isatty():
        input("drakeiso: the replay is in Meshcat; press Enter to exit ")
    return 0


def cmd_modes(args) -> int:
    from drakeiso.io.model_file import load_model
    from drakeiso.modal import modal_analysis

    from drakeiso.io.arguments import check_modes_args

    check_modes_args(args)
    model = load_model(args.model)
    _apply_overrides(model, args)  # validates the values
    try:
        modes = modal_analysis(model, fixed_base=args.fixed_base, lambda_k=args.lambda_k, lambda_c=args.lambda_c)
    except ValueError as e:
        raise InputError(args.model, "floors", str(e)) from None
    if args.json:
        print(json.dumps({"frequencies_hz": [round(float(f), 6) for f in modes.frequencies_hz],
                          "damping_ratios": [round(float(z), 6) for z in modes.damping_ratios]}))
    else:
        print(f"{'mode':>4} {'f [Hz]':>10} {'T [s]':>9} {'zeta':>7}")
        for i, (f, z) in enumerate(zip(modes.frequencies_hz, modes.damping_ratios), 1):
            T = 1 / f if f > 0 else float("inf")
            print(f"{i:>4} {f:>10.4f} {T:>9.4f} {z:>7.4f}")
    return 0


def _spectra_run(args):
    """Simulate MODEL under the --ground-motion records for ``drakeiso spectra``; returns the
    recorder table (also written to --out as histories.parquet)."""
    from drakeiso.diagram import MakeIsolatedBuildingDiagram
    from drakeiso.io.arguments import check_simulation_memory
    from drakeiso.io.at2 import ground_acceleration_grid, read_at2
    from drakeiso.io.model_file import load_model
    from drakeiso.progress import Progress, simulator_monitor
    from drakeiso.recorder import record, recording_model, write_table
    from drakeiso.simulate import DEFAULT_CONFIG, Excitation, Runner

    if not args.ground_motion:
        raise InputError(None, "--ground-motion", "a MODEL needs a ground motion to respond to")
    if len(args.ground_motion) > 1:
        raise InputError(None, "--ground-motion", "with a MODEL give one record for x (and --ground-motion-y)")
    model = _apply_overrides(load_model(args.model), args)
    duration = args.duration or read_at2(args.ground_motion[0]).duration_s
    check_simulation_memory("--duration", model, duration, 0.005, DEFAULT_CONFIG.max_step_size)
    t, a = ground_acceleration_grid(((args.ground_motion[0], args.scale), (args.ground_motion_y, args.scale),
                                     (None, 1.0)), duration)
    building = MakeIsolatedBuildingDiagram(recording_model(model))
    runner = Runner(building, Excitation.ground_motion(t, a))
    progress = Progress(f"simulate {model.name}", duration, "s")
    runner.simulator.set_monitor(simulator_monitor(progress))
    result = runner.run(duration, 0.005)
    progress.close()
    cols = record(result, building)
    write_table(cols, Path(args.out))
    return cols, Path(args.out) / "histories.parquet"


def cmd_spectra(args) -> int:
    """Pseudo-acceleration spectra of ground-motion records and of the floors of a run."""
    from drakeiso.io.arguments import check_number, check_output_dir
    from drakeiso.spectra import period_grid, response_spectrum, uniform, write_spectra

    check_number("--damping", args.damping, lower=0, upper=0.99)
    check_number("--scale", args.scale)
    check_number("--duration", args.duration, lower=0, lower_open=True, unit="s")
    check_output_dir("--out", args.out)
    periods = period_grid(args.periods)
    axes = [a.strip() for a in args.axes.split(",") if a.strip()]
    if not axes or any(ax not in ("x", "y") for ax in axes):
        raise InputError(None, "--axes", f"entries must be x or y, got {args.axes!r}")
    if args.model and args.run:
        raise InputError(None, "--run", "give a MODEL to simulate or --run DIR, not both")
    if not (args.ground_motion or args.run):
        raise InputError(None, "spectra", "give --ground-motion FILE.AT2 (with or without a MODEL) or --run DIR")
    series = []  # (name, dt s, samples m/s²)
    from drakeiso.io.at2 import read_at2
    records = list(args.ground_motion or []) + ([args.ground_motion_y] if args.ground_motion_y else [])
    for path in records:
        rec = read_at2(path).scaled(args.scale)
        series.append((f"ground/{rec.name}", rec.dt_s, rec.acceleration_m_s2))
    cols = table_path = None
    if args.model:
        cols, table_path = _spectra_run(args)
    elif args.run:
        from drakeiso.recorder import read_table
        run = Path(args.run)
        table_path = next((run / n for n in ("histories.parquet", "histories.csv") if (run / n).is_file()), None)
        if table_path is None:
            raise InputError(run, "--run", "no histories.parquet or histories.csv (a drakeiso simulate output folder)")
        cols = read_table(table_path)
        if not records:
            for ax in axes:
                g = cols.get(f"ground_a{ax}_m_s2")
                if g is not None and np.any(g):
                    series.append((f"ground/{ax}", *uniform(cols["time_s"], g)))
    if cols is not None:
        t = cols["time_s"]
        names = [k.split("/")[1] for k in cols if k.startswith("floor/") and k.endswith("/ax_m_s2")]
        floors = [f.strip() for f in args.floors.split(",") if f.strip()] if args.floors else names
        for fl in floors:
            for ax in axes:
                key = f"floor/{fl}/a{ax}_m_s2"
                if key not in cols:
                    raise InputError(table_path, "--floors", f"no column {key} (floors with accelerations: "
                                     f"{', '.join(names) or 'none'})")
                if not args.floors and not np.any(cols[f"floor/{fl}/u{ax}_m"]):
                    continue  # a floor that does not move along ax: its spectrum is the input's
                series.append((f"floor/{fl}/{ax}", *uniform(t, cols[key])))
    spectra = [response_spectrum(name, a, dt, periods, args.damping) for name, dt, a in series]
    paths = write_spectra(spectra, Path(args.out))
    for sp in spectra:
        k = int(np.argmax(sp.pseudo_acceleration_m_s2))
        print(f"{sp.name}: peak S_a {sp.pseudo_acceleration_m_s2[k]:.4g} m/s² at T = {sp.periods_s[k]:.3g} s; "
              f"PGA {sp.peak_input_m_s2:.4g} m/s²")
    print(f"spectra (damping {args.damping:g}) in {', '.join(str(p) for p in paths)}")
    return 0


def cmd_export_opensees(args) -> int:
    """Write a standalone OpenSeesPy script of MODEL."""
    from drakeiso.export_opensees import export_script
    from drakeiso.io.arguments import check_number
    from drakeiso.io.atomic import atomic_write_text
    from drakeiso.io.model_file import load_model

    check_number("--release", args.release, unit="m")
    check_number("--duration", args.duration, lower=0, lower_open=True, unit="s")
    check_number("--dt", args.dt, lower=0, lower_open=True, unit="s")
    d = _vector(args.direction, 2, "--direction")
    if not np.linalg.norm(d) > 0:
        raise InputError(None, "--direction", "zero direction vector")
    out = Path(args.out)
    if out.exists() and out.is_dir():
        raise InputError(None, "--out", f"{out} is a folder; give the script's file name")
    model = _apply_overrides(load_model(args.model), args)
    text = export_script(model, out.name, args.release, d, args.duration, args.dt)
    atomic_write_text(out, text)
    print(f"{model.name}: OpenSeesPy script in {out} (run: python {out} --out base_displacement.csv)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="drakeiso", description="Base-isolated structures on Drake.")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="simulate a release test, an impulse or a ground motion")
    s.add_argument("model", help="model YAML file")
    s.add_argument("--release", type=float, metavar="U0_M", help="push-and-release from U0 (m)")
    s.add_argument("--direction", default="1,0", help="plan direction of the release, e.g. 1,0")
    s.add_argument("--impulse", metavar="VX,VY", help="initial plan velocity of all floors (m/s)")
    s.add_argument("--ground-motion", metavar="FILE.AT2", help="PEER AT2 record for x (in g)")
    s.add_argument("--ground-motion-y", metavar="FILE.AT2", help="PEER AT2 record for y (in g)")
    s.add_argument("--ground-motion-z", metavar="FILE.AT2",
                   help="PEER AT2 record for the vertical (in g); acts only on models with FPS bearings")
    s.add_argument("--scale", type=float, default=1.0, help="scale factor of the horizontal records")
    s.add_argument("--vertical-scale", type=float, default=1.0, help="scale factor of the vertical record")
    s.add_argument("--duration", type=float, required=True, help="simulated duration, s")
    s.add_argument("--out", required=True, help="output folder")
    s.add_argument("--output-rate", type=float, default=200.0, help="output sample rate, Hz (default 200)")
    s.add_argument("--rigid", action="store_true", help="rigid superstructure (stage-1 model)")
    s.add_argument("--lambda-k", type=float, help="stiffness multiplier λk (overrides the model file)")
    s.add_argument("--lambda-c", type=float, help="damping coefficient λc, s (overrides the model file)")
    s.add_argument("--integrator", default="auto",
                   help=f"one of {', '.join(INTEGRATORS)} (aliases {', '.join(INTEGRATOR_ALIASES)}; "
                        "default auto: newmark at 1 ms where it applies, else runge_kutta3)")
    s.add_argument("--accuracy", type=float, default=None,
                   help=f"error-control accuracy of the integrator (default {DEFAULT_ACCURACY:g}; "
                        "fixed-step integrators ignore it)")
    s.add_argument("--max-step", type=float, default=None,
                   help=f"largest integrator step, s (default {DEFAULT_MAX_STEP_S:g}; the step of "
                        "fixed-step integrators)")
    s.add_argument("--fixed-step", action="store_true",
                   help="no error control: step at exactly --max-step (any integrator)")
    s.add_argument("--test-name", default="run", help="name of the test in the written dataset")
    s.add_argument("--csv", action="store_true", help="also write the time histories as histories.csv")
    s.add_argument("--meshcat", action="store_true", help="show the run live in Meshcat (prints its URL)")
    s.add_argument("--html", metavar="FILE.html", help="save a self-contained 3-D replay (Meshcat) to FILE")
    s.add_argument("--view-magnification", type=float, default=None,
                   help="displacement magnification of the 3-D view (default 1)")
    s.add_argument("--realtime-rate", type=float, default=1.0,
                   help="target real-time rate of a --meshcat run (default 1)")
    s.add_argument("--json", action="store_true", help="also print the summary JSON")
    s.set_defaults(func=cmd_simulate)

    m = sub.add_parser("modes", help="modal frequencies and damping ratios")
    m.add_argument("model", help="model YAML file")
    m.add_argument("--fixed-base", action="store_true", help="base floor as input (Eq. 5)")
    m.add_argument("--lambda-k", type=float, help="stiffness multiplier λk (overrides the model file)")
    m.add_argument("--lambda-c", type=float, help="damping coefficient λc, s (overrides the model file)")
    m.add_argument("--json", action="store_true", help="print the frequencies and damping ratios as JSON")
    m.set_defaults(func=cmd_modes)

    sp = sub.add_parser("spectra", help="pseudo-acceleration response spectra of records and floors")
    sp.add_argument("model", nargs="?", help="model YAML file: simulate it under --ground-motion and add "
                    "the floor spectra (optional)")
    sp.add_argument("--ground-motion", metavar="FILE.AT2", action="append",
                    help="PEER AT2 record (in g), x component; repeat for several without a MODEL")
    sp.add_argument("--ground-motion-y", metavar="FILE.AT2", help="PEER AT2 record (in g) for y")
    sp.add_argument("--scale", type=float, default=1.0, help="scale factor of the records")
    sp.add_argument("--duration", type=float, help="simulated duration with a MODEL, s (default: the record's)")
    sp.add_argument("--rigid", action="store_true", help="rigid superstructure (stage-1 model)")
    sp.add_argument("--lambda-k", type=float, help="stiffness multiplier λk (overrides the model file)")
    sp.add_argument("--lambda-c", type=float, help="damping coefficient λc, s (overrides the model file)")
    sp.add_argument("--run", metavar="DIR", help="output folder of drakeiso simulate (its histories table) "
                    "instead of a MODEL")
    sp.add_argument("--floors", help="comma list of floors (default: every floor)")
    sp.add_argument("--axes", default="x,y", help="floor axes, x and/or y (default x,y; without --floors "
                    "only the axes a floor moves along)")
    sp.add_argument("--damping", type=float, default=0.05, help="damping ratio (default 0.05)")
    sp.add_argument("--periods", metavar="FIRST:LAST:COUNT",
                    help="period grid, s: log-spaced FIRST:LAST:COUNT or a comma list (default 0.02:5:120)")
    sp.add_argument("--out", required=True, help="output folder (spectra.csv, spectra.png)")
    sp.set_defaults(func=cmd_spectra)

    ex = sub.add_parser("export-opensees", help="write a standalone OpenSeesPy script of a model")
    ex.add_argument("model", help="model YAML file")
    ex.add_argument("--out", required=True, help="script file to write, e.g. model.py")
    ex.add_argument("--rigid", action="store_true", help="rigid superstructure (stage-1 model)")
    ex.add_argument("--lambda-k", type=float, help="stiffness multiplier λk (overrides the model file)")
    ex.add_argument("--lambda-c", type=float, help="damping coefficient λc, s (overrides the model file)")
    ex.add_argument("--release", type=float, default=0.1, help="the script's default release amplitude, m")
    ex.add_argument("--direction", default="1,0", help="the script's default release direction")
    ex.add_argument("--duration", type=float, default=10.0, help="the script's default duration, s")
    ex.add_argument("--dt", type=float, default=0.001, help="the script's default time step, s")
    ex.set_defaults(func=cmd_export_opensees)

    for register in _extra_commands():
        register(sub)
    return p


def _extra_commands():
    """Sub-commands defined next to their implementation (identification, diagnosis, ...)."""
    import importlib
    import importlib.util

    regs = []
    for mod in ("drakeiso.identify.cli", "drakeiso.diagnose.cli", "drakeiso.study"):
        try:
            found = importlib.util.find_spec(mod) is not None
        except ModuleNotFoundError:
            found = False
        if not found:
            continue
        m = importlib.import_module(mod)
        if hasattr(m, "register"):
            regs.append(m.register)
    return regs


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except InputError as e:
        print(f"drakeiso: error: {e}", file=sys.stderr)
        return 2
    except WorkerDied as e:
        print(f"drakeiso: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("drakeiso: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

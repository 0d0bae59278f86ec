"""Command-line tool ``drakeiso``.

    drakeiso simulate MODEL.yaml (--release U0 [--direction 1,0] | --impulse VX,VY |
                                  --ground-motion FILE.AT2 [--scale S] [--ground-motion-y F]
                                  [--ground-motion-z F] [--vertical-scale S])
                     --duration T --out DIR
    drakeiso modes MODEL.yaml [--fixed-base] [--lambda-k X --lambda-c Y] [--json]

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


def _vector(text: str, n: int | None, what: str) -> tuple:
    try:
        v = tuple(float(s) for s in text.split(","))
    except ValueError:
        raise InputError(None, what, f"expected comma-separated numbers, got {text!r}") from None
    if n is not None and len(v) != n:
        raise InputError(None, what, f"expected {n} numbers, got {text!r}")
    return v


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
    from drakeiso.io.at2 import read_at2
    from drakeiso.simulate import Excitation

    comps = []
    for path, scale in ((args.ground_motion, args.scale), (args.ground_motion_y, args.scale),
                        (args.ground_motion_z, args.vertical_scale)):
        comps.append(read_at2(path).scaled(scale) if path else None)
    dt = min(c.dt_s for c in comps if c is not None)
    t = np.arange(0.0, duration + dt / 2, dt)
    a = np.zeros((len(t), 3))
    for j, c in enumerate(comps):
        if c is not None:
            a[:, j] = np.interp(t, c.time_s, c.acceleration_m_s2, left=0.0, right=0.0)
    return Excitation.ground_motion(t, a)


def cmd_simulate(args) -> int:
    from pydrake.systems.analysis import SimulatorConfig

    from drakeiso.diagram import MakeIsolatedBuildingDiagram
    from drakeiso.io.model_file import load_model
    from drakeiso.report import dumps, write_outputs
    from drakeiso.simulate import Excitation, Runner

    model = _apply_overrides(load_model(args.model), args)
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
    cfg = SimulatorConfig(integration_scheme=args.integrator, accuracy=args.accuracy,
                          max_step_size=0.01, publish_every_time_step=False)
    building = MakeIsolatedBuildingDiagram(model)
    result = Runner(building, exc, cfg).run(args.duration, 1.0 / args.output_rate)
    summ = write_outputs(result, building, exc, Path(args.out), test_name=args.test_name)
    e = summ["energy_J"]
    print(f"{model.name}: {exc.kind}, {args.duration:g} s, {result.steps} steps; "
          f"energy balance error {e['balance_error_relative']:.2e}; outputs in {args.out}")
    if args.json:
        print(dumps(summ))
    return 0


def cmd_modes(args) -> int:
    from drakeiso.io.model_file import load_model
    from drakeiso.modal import modal_analysis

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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="drakeiso", description="Base-isolated structures on Drake.")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="simulate a release test, an impulse or a ground motion")
    s.add_argument("model")
    s.add_argument("--release", type=float, metavar="U0_M", help="push-and-release from U0 (m)")
    s.add_argument("--direction", default="1,0", help="plan direction of the release, e.g. 1,0")
    s.add_argument("--impulse", metavar="VX,VY", help="initial plan velocity of all floors (m/s)")
    s.add_argument("--ground-motion", metavar="FILE.AT2", help="PEER AT2 record for x (in g)")
    s.add_argument("--ground-motion-y", metavar="FILE.AT2")
    s.add_argument("--ground-motion-z", metavar="FILE.AT2")
    s.add_argument("--scale", type=float, default=1.0, help="scale factor of the horizontal records")
    s.add_argument("--vertical-scale", type=float, default=1.0, help="scale factor of the vertical record")
    s.add_argument("--duration", type=float, required=True, help="s")
    s.add_argument("--out", required=True, help="output folder")
    s.add_argument("--output-rate", type=float, default=200.0, help="Hz (default 200)")
    s.add_argument("--rigid", action="store_true", help="rigid superstructure (stage-1 model)")
    s.add_argument("--lambda-k", type=float)
    s.add_argument("--lambda-c", type=float)
    s.add_argument("--integrator", default="runge_kutta3")
    s.add_argument("--accuracy", type=float, default=1e-6)
    s.add_argument("--test-name", default="run")
    s.add_argument("--json", action="store_true", help="also print the summary JSON")
    s.set_defaults(func=cmd_simulate)

    m = sub.add_parser("modes", help="modal frequencies and damping ratios")
    m.add_argument("model")
    m.add_argument("--fixed-base", action="store_true", help="base floor as input (Eq. 5)")
    m.add_argument("--lambda-k", type=float)
    m.add_argument("--lambda-c", type=float)
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=cmd_modes)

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
    except KeyboardInterrupt:
        print("drakeiso: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

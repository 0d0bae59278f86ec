"""Release-test dataset of a building model, simulated by OpenSeesPy (not by drakeiso).

    python scripts/make_opensees_dataset.py MODEL.yaml --out DIR --u0 0.104 0.113 [--direction 1 0]
        [--duration 30] [--dt 0.001] [--rate 200] [--antialias 80] [--pre-release 1.0]
        [--release-ramp 0.0] [--noise 0.02] [--offset 0.005 | --offset 01=0.01 08=-0.02]
        [--gain 1.0 | --gain 01=1.05] [--sensors 01 08 ...] [--quiet 08 07] [--seed 0]
        [--stick-factor 1000 | --stick-stiffness N_PER_M] [--laws circular|uniaxial] [--name NAME]

One release test per ``--u0`` value (m), all along ``--direction``.  Writes DIR/dataset.yaml
(+ DIR/dataset/*.csv) and DIR/truth.json; see drakeiso.validation.opensees_data for the
OpenSees model, the test sequence and the measurement chain.  ``--offset`` and ``--gain`` take
one number for every channel and/or CHANNEL=VALUE pairs (offsets in m/s²); ``--noise`` is the
white noise's standard deviation as a fraction of each channel's RMS.  Bad input: one line
on stderr, exit status 2.
"""
import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from drakeiso.errors import InputError  # noqa: E402


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        self.exit(2, f"{self.prog}: {message}\n")


def _channel_values(tokens, names, default, field):
    """'V' (every channel) and/or 'NAME=V' tokens -> {channel: value} over ``names``."""
    out = {c: default for c in names}
    for tok in tokens or ():
        key, sep, val = tok.rpartition("=")
        try:
            v = float(val)
        except ValueError:
            raise InputError(None, f"--{field}", f"{tok!r} is not a number or CHANNEL=NUMBER") from None
        if not sep:
            out = {c: v for c in out}
        elif key not in out:
            raise InputError(None, f"--{field}", f"unknown channel {key!r} (channels: {', '.join(names)})")
        else:
            out[key] = v
    return out


def main(argv=None) -> int:
    ap = _Parser(description=__doc__.splitlines()[0])
    ap.add_argument("model", type=Path, help="building model YAML")
    ap.add_argument("--out", required=True, type=Path, help="output folder")
    ap.add_argument("--u0", required=True, type=float, nargs="+", help="release amplitudes, m")
    ap.add_argument("--direction", type=float, nargs=2, default=[1.0, 0.0], metavar=("DX", "DY"))
    ap.add_argument("--duration", type=float, default=30.0, help="free vibration after the release, s")
    ap.add_argument("--dt", type=float, default=0.001, help="OpenSees time step, s")
    ap.add_argument("--rate", type=float, default=200.0, help="output rate, Hz")
    ap.add_argument("--antialias", type=float, default=80.0, help="anti-alias cutoff, Hz (0: none)")
    ap.add_argument("--pre-release", type=float, default=1.0, help="hold before the release, s")
    ap.add_argument("--release-ramp", type=float, default=0.0, help="linear release ramp, s")
    ap.add_argument("--noise", type=float, default=0.0, help="noise std as a fraction of channel RMS")
    ap.add_argument("--offset", nargs="+", help="offset, m/s²: V and/or CHANNEL=V")
    ap.add_argument("--gain", nargs="+", help="gain: V and/or CHANNEL=V")
    ap.add_argument("--sensors", nargs="+", help="channels to write (default: every sensor)")
    ap.add_argument("--quiet", nargs="+", default=[], help="channels whose noise follows the others' RMS")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--stick-factor", type=float, default=None, help="slider stick stiffness / reference k0")
    ap.add_argument("--stick-stiffness", type=float, default=None, help="slider stick stiffness, N/m")
    ap.add_argument("--laws", default="circular", choices=("circular", "uniaxial"),
                    help="plan bearing laws: circular yield surfaces (drakeiso's) or uncoupled x/y materials")
    ap.add_argument("--name", default=None, help="dataset name")
    args = ap.parse_args(argv)
    try:
        from drakeiso.io.model_file import load_model
        from drakeiso.validation import opensees_data as od

        if args.out.exists() and not args.out.is_dir():
            raise InputError(args.out, "--out", "exists and is not a folder")
        if args.stick_factor is not None and not args.stick_factor > 0:
            raise InputError(None, "--stick-factor", f"must be > 0, got {args.stick_factor:g}")
        if args.stick_stiffness is not None and not args.stick_stiffness > 0:
            raise InputError(None, "--stick-stiffness", f"must be > 0 N/m, got {args.stick_stiffness:g}")
        model = load_model(args.model)
        names = args.sensors or model.sensor_names()
        t0 = time.perf_counter()
        path = od.make_opensees_release_dataset(
            model, args.out, [(u, tuple(args.direction)) for u in args.u0], duration_s=args.duration,
            dt_s=args.dt, rate_hz=args.rate, antialias_hz=args.antialias or None,
            pre_release_s=args.pre_release, release_ramp_s=args.release_ramp, sensors=args.sensors,
            quiet=args.quiet, gain=_channel_values(args.gain, names, 1.0, "gain"),
            offset_m_s2=_channel_values(args.offset, names, 0.0, "offset"), noise=args.noise, seed=args.seed,
            stick_stiffness_factor=od.STICK_STIFFNESS_FACTOR if args.stick_factor is None else args.stick_factor,
            stick_stiffness_N_per_m=args.stick_stiffness, laws=args.laws, name=args.name,
            progress=lambda msg: print(msg, flush=True))
    except (InputError, NotImplementedError) as exc:
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    print(f"{path} ({time.perf_counter() - t0:.1f} s wall)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

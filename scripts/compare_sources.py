"""How far OpenSees-made data of a layout case are from drakeiso's simulation of the same truth.

    python scripts/compare_sources.py --building frame3 --effects superstructure_flexibility,torsion \
        --seed 2011 [--tests 2] [--duration 6] [--rate 200]

The case is drawn as the layout sweep draws it (drakeiso.validation.layouts.draw_layout_case).
OpenSees writes its releases without noise or offsets (drakeiso.validation.opensees_data:
its own Newmark at 1 ms, the layout cases' 1 s hold, 20 ms release ramp and anti-alias
filter), and drakeiso simulates the truth with the sliders at OpenSees's stick stiffness
(opensees_data.stick_stiffness), once released at once and once with the same ramp
(drakeiso.simulate.Excitation.release_ramp_s).  The residuals are formed as the diagnosis
forms them (the first RELEASE_GUARD_S left out, each channel's mean removed), and printed as
Σ residual² / Σ σ², with σ the noise the layout case gives each channel
(layouts._noise_sigma): the part of a diagnosis's final excess over noise that the two
simulators' difference alone would leave.  Needs openseespy.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np


def compare(building, effects, seed, n_tests=2, duration_s=6.0, rate_hz=200.0) -> dict:
    """{"instant" | "ramped": (total, {channel: size})} in noise powers (-)."""
    from drakeiso.diagnose.problem import RELEASE_GUARD_S
    from drakeiso.io.dataset import load_dataset
    from drakeiso.io.model_file import model_from_spec
    from drakeiso.simulate import Excitation, simulate
    from drakeiso.validation import layouts as L, synth
    from drakeiso.validation.opensees_data import make_opensees_release_dataset, stick_stiffness
    c = L.draw_layout_case(building, effects, seed, n_tests=n_tests, duration_s=duration_s, rate_hz=rate_hz)
    for b, k in zip(c.truth.isolation.bearings, stick_stiffness(model_from_spec(c.truth, c.model_file))):
        if k is not None:
            b.friction.stick_stiffness_N_per_m = float(k)
    names = [s.name for s in c.documented.sensors]
    transverse = set(L.quiet_channels(c.documented, c.direction))
    quiet = np.array([n in transverse for n in names])
    sigma = [L._noise_sigma(y, quiet, c.noise) for _, y in synth.measured_channels(c)]
    model = model_from_spec(synth.perpendicular_sensors(c.truth), c.model_file)
    cols = [model.sensor_names().index(n) for n in names]
    dt = 1.0 / rate_hz
    guard = int(np.ceil(RELEASE_GUARD_S * rate_hz - 1e-9))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        synth._dump_spec(L._turned_sensors(c.truth, c.orientation), out / "truth.yaml", Path(c.model_file).parent)
        ds = load_dataset(make_opensees_release_dataset(
            out / "truth.yaml", out / "data", [(u, c.direction) for u in c.u0_m], duration_s=duration_s,
            dt_s=L.OPENSEES_DT_S, rate_hz=rate_hz, antialias_hz=min(L.ANTIALIAS_HZ, 0.4 * rate_hz),
            pre_release_s=L.HOLD_S, release_ramp_s=L.RELEASE_RAMP_S, sensors=names))
    result = {}
    for mode, ramp in (("instant", 0.0), ("ramped", L.RELEASE_RAMP_S)):
        num, den = np.zeros(len(names)), np.zeros(len(names))
        for u0, sg, t in zip(c.u0_m, sigma, ds.tests):
            y = simulate(model, Excitation.release(u0, c.direction, ramp_s=ramp), duration_s, output_dt_s=dt,
                         config=synth.truth_config(model, dt)).sensor_accelerations_m_s2[:, cols]
            k = int(np.searchsorted(t.time_s, t.release_time_s - 1e-9))
            meas = t.accelerations_m_s2[k:k + len(y)]
            e = y[:len(meas)] - meas
            e[guard:] -= e[guard:].mean(axis=0)
            e[:guard] = 0.0
            num += np.sum(e ** 2, axis=0)
            den += sg ** 2 * len(e)
        result[mode] = (float(num.sum() / den.sum()), dict(zip(names, (num / den).tolist())))
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--building", required=True)
    ap.add_argument("--effects", default="none", help="comma-separated hidden effects")
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--tests", type=int, default=2)
    ap.add_argument("--duration", type=float, default=6.0, help="s per test")
    ap.add_argument("--rate", type=float, default=200.0, help="Hz")
    a = ap.parse_args(argv)
    from drakeiso.validation.peers import opensees_available
    if not opensees_available():
        print("error: openseespy.opensees cannot be imported (pip install openseespy; apt-get install "
              "libblas3 liblapack3)", file=sys.stderr)
        return 2
    try:
        res = compare(a.building, tuple(e for e in a.effects.split(",") if e), a.seed, a.tests, a.duration, a.rate)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for mode, (total, per) in res.items():
        worst = sorted(per.items(), key=lambda kv: -kv[1])[:3]
        print(f"{mode:8s} {total:9.3f} noise powers; largest: "
              + ", ".join(f"{c} {v:.2f}" for c, v in worst))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

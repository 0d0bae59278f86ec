#!/usr/bin/env python3
"""Write drakeiso's synthetic ground motion (not a recorded earthquake).

    python scripts/make_synthetic_motion.py [--out out/ground_motions/synthetic_pulse.AT2]

The record, sampled at DT_S = 0.01 s for DURATION_S = 20 s, is the sum of

* a near-fault-like velocity pulse: a Gabor wavelet of acceleration
  a_p(t) = A_p·cos(2π·f_p·(t − t_p))·exp(−((t − t_p)/τ_p)²), f_p = 0.5 Hz (period 2 s, in
  the range of isolation periods), t_p = 6 s, τ_p = 1.2 s;
* broadband shaking: white noise from a fixed seed (numpy PCG64, seed 20040712), band-passed
  0.3–12 Hz (4th-order Butterworth, zero phase) and shaped by the envelope
  e(t) = (t/t_e)^2·exp(2·(1 − t/t_e)) (t_e = 4 s; Saragoni–Hart form, peak 1 at t_e);

then baseline-corrected (a constant removed from the acceleration, i.e. a linear trend from
the velocity, so the final ground velocity is zero within round-off) and scaled to a peak ground acceleration of PGA_G = 0.30 g.  The file
is a PEER NGA-style AT2 (four header lines, values in g).  Deterministic: the same bytes on
every run (the tour's ground-motion command runs from a fresh clone)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy import signal

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from drakeiso.io.at2 import G, GroundMotionRecord, write_at2  # noqa: E402

DT_S = 0.01
DURATION_S = 20.0
PGA_G = 0.30
SEED = 20040712
PULSE_HZ, PULSE_T_S, PULSE_WIDTH_S, PULSE_SHARE = 0.5, 6.0, 1.2, 0.6
BAND_HZ = (0.3, 12.0)
ENVELOPE_PEAK_S = 4.0


def synthetic_acceleration_m_s2() -> np.ndarray:
    """The record's samples, m/s² (see the module docstring)."""
    t = np.arange(0.0, DURATION_S, DT_S)
    pulse = np.cos(2 * np.pi * PULSE_HZ * (t - PULSE_T_S)) * np.exp(-(((t - PULSE_T_S) / PULSE_WIDTH_S) ** 2))
    rng = np.random.Generator(np.random.PCG64(SEED))
    sos = signal.butter(4, BAND_HZ, btype="bandpass", fs=1.0 / DT_S, output="sos")
    noise = signal.sosfiltfilt(sos, rng.standard_normal(len(t)))
    env = (t / ENVELOPE_PEAK_S) ** 2 * np.exp(2 * (1 - t / ENVELOPE_PEAK_S))
    noise = env * noise / np.max(np.abs(env * noise))
    a = PULSE_SHARE * pulse + (1 - PULSE_SHARE) * noise
    # baseline: a constant removed from the acceleration (a linear trend from the velocity)
    # brings the final velocity to zero
    v = np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * DT_S)])
    a = a - v[-1] / t[-1]
    return a / np.max(np.abs(a)) * PGA_G * G


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(REPO / "out" / "ground_motions" / "synthetic_pulse.AT2"),
                   help="AT2 file to write")
    args = p.parse_args(argv)
    rec = GroundMotionRecord("synthetic_pulse", DT_S, synthetic_acceleration_m_s2(),
                             description=f"drakeiso synthetic pulse + noise, seed {SEED}, PGA {PGA_G} g")
    path = write_at2(args.out, rec)
    a = rec.acceleration_m_s2
    v = np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * DT_S)])
    print(f"{path}: {rec.n_samples} samples at {DT_S} s, PGA {rec.pga_m_s2 / G:.3f} g, "
          f"final velocity {v[-1]:.2e} m/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

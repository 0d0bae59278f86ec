"""Whether a fitted model explains the data to the noise, and where it does not.

A model explains the data when its residual is white noise at the noise level.  The test is
on power ratios (dimensionless): with r the residual of channel c in test k and σ_kc that
channel's white-noise standard deviation (drakeiso.diagnose.problem.noise_sigma: MAD of the
measured channel's second differences / √6, same unit as r),

    ρ_c = Σ_k Σ_t (r_kc(t)/σ_kc)² / Σ_k n_k                (per channel)
    ρ   = Σ_k Σ_c mean_t r_kc² / Σ_k Σ_c σ_kc²             (overall; normalised residuals)

White noise at the estimated level gives ρ = ρ_c = 1 (to ±√(2/n)).  The data are
**unexplained** when ρ > ``UNEXPLAINED_RATIO`` or any ρ_c > ``UNEXPLAINED_RATIO``: a channel
the model misses is not explained because the other channels are.  The overall ρ is
``final.excess_over_noise`` of ``diagnosis.json``; it weights channels by their noise power
in the normalised residuals (channel / its measured std, drakeiso.diagnose.problem.Residuals),
as the whiteness feature of drakeiso.diagnose.evidence does.  (That feature's "excess over
noise", Σ max(mean r² − σ², 0)/Σσ², is ≈ ρ − 1.)

σ assumes white noise.  Sensor noise that the acquisition itself low-passes is coloured and
its second differences read it low: white noise through a 4th-order Butterworth anti-alias
filter at 80 Hz (50 Hz), sampled at 200 Hz, gives ρ = 1.6 (6.0) with no model error.

Where the unexplained part sits, read on the channels that carry it (ρ_c above the
threshold, or all channels when none is):

* time: ρ over consecutive blocks of ``block_s`` seconds from the start of the records (the
  release), the intervals whose ρ exceeds the threshold, and the share of the excess power
  Σ(r² − σ²) that falls in them;
* frequency: the Welch spectrum of r/σ averaged over those channels and tests, whose white
  noise floor is 2/fs (one-sided density of unit-variance white noise, 1/Hz); its excess over
  the floor, its peak and the narrowest band of whole bins grown from the peak that holds half
  of the excess.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.signal

UNEXPLAINED_RATIO = 3.0
"""Residual power over noise power (-) above which the data are not explained."""

BAND_SHARE = 0.5
"""Share of the residual's excess spectral power (-) that the reported band holds."""

AT_BOUND_FRACTION = 1e-3
"""A fitted coordinate within this fraction of its range (of log value for a log coordinate)
of a bound is reported held at that bound (-)."""


def residual_outcome(r: dict, sigma: dict, channels: dict, fs_hz: float, block_s: float = 1.0,
                     threshold: float = UNEXPLAINED_RATIO) -> dict:
    """Explained or not, with the evidence of the module docstring.

    ``r``: test → residual (n, nc) (any unit, e.g. normalised); ``sigma``: test → noise std
    (nc,) in the same unit; ``channels``: test → channel names (nc); ``fs_hz``: sample rate,
    Hz; ``block_s``: time block, s.  Returns a JSON-ready dict: ``explained`` (bool),
    ``excess_over_noise`` (ρ, -), ``threshold`` (-), ``channel_ratio`` (ρ_c per channel, -),
    ``test_channel_ratio``, ``carriers`` (channels with ρ_c > threshold, largest excess first)
    and their ``carrier_excess_share`` (-), ``time`` and ``frequency`` (see the module
    docstring; times in s from the start of the records, frequencies in Hz) and ``text``
    (one sentence)."""
    tests = [k for k in r if r[k].size]
    num = {}  # channel -> Σ_k Σ_t (r/σ)²
    den = {}  # channel -> Σ_k n_k
    test_ratio = {}
    total_ms, total_noise = 0.0, 0.0
    for k in tests:
        rk = np.asarray(r[k], float)
        sk = np.asarray(sigma[k], float)
        ms = np.mean(rk ** 2, axis=0)
        total_ms += float(np.sum(ms))
        total_noise += float(np.sum(sk ** 2))
        test_ratio[k] = {c: float(m / max(s ** 2, 1e-300)) for c, m, s in zip(channels[k], ms, sk)}
        n = rk.shape[0]
        for i, c in enumerate(channels[k]):
            num[c] = num.get(c, 0.0) + float(np.sum(rk[:, i] ** 2 / max(sk[i] ** 2, 1e-300)))
            den[c] = den.get(c, 0.0) + n
    rho = total_ms / max(total_noise, 1e-300)
    ch_ratio = {c: num[c] / den[c] for c in num}
    excess = {c: max(num[c] - den[c], 0.0) for c in num}  # Σ(r²/σ² − 1), noise-power units × samples
    tot_ex = sum(excess.values())
    carriers = sorted((c for c in ch_ratio if ch_ratio[c] > threshold), key=lambda c: -excess[c])
    explained = bool(rho <= threshold and not carriers)
    use = carriers or list(ch_ratio)
    out = {"explained": explained, "excess_over_noise": float(rho), "threshold": float(threshold),
           "channel_ratio": ch_ratio, "test_channel_ratio": test_ratio, "carriers": carriers,
           "carrier_excess_share": {c: excess[c] / tot_ex if tot_ex > 0 else 0.0 for c in carriers},
           "time": _time(r, sigma, channels, use, fs_hz, block_s, threshold),
           "frequency": _frequency(r, sigma, channels, use, fs_hz)}
    out["text"] = describe(out)
    return out


def _z(r, sigma, channels, k, use):
    """Test k's residual on channels ``use`` divided by each channel's noise std (n, m)."""
    idx = [i for i, c in enumerate(channels[k]) if c in use]
    return np.asarray(r[k], float)[:, idx] / np.maximum(np.asarray(sigma[k], float)[idx], 1e-300)


def _time(r, sigma, channels, use, fs_hz, block_s, threshold) -> dict:
    """ρ per block of ``block_s`` s (summed over tests and the channels ``use``), the
    intervals above the threshold (s from the start of the records) and their excess share."""
    nb = max(1, int(round(block_s * fs_hz)))
    s2, cnt = {}, {}
    n_max = 0
    for k in r:
        z = _z(r, sigma, channels, k, use)
        if z.size == 0:
            continue
        n_max = max(n_max, z.shape[0])
        starts = list(range(0, z.shape[0], nb))
        if len(starts) > 1 and z.shape[0] - starts[-1] < nb // 2:
            starts.pop()  # a short last block joins the one before
        for b, i in enumerate(starts):
            blk = z[i:starts[b + 1] if b + 1 < len(starts) else z.shape[0]]
            s2[b] = s2.get(b, 0.0) + float(np.sum(blk ** 2))
            cnt[b] = cnt.get(b, 0) + blk.size
    blocks = sorted(s2)
    ratio = [s2[b] / cnt[b] for b in blocks]
    ex = np.array([max(s2[b] - cnt[b], 0.0) for b in blocks])
    over = [b for b, q in zip(blocks, ratio) if q > threshold]
    intervals = []
    for b in over:
        t0 = b * block_s
        t1 = (b + 1) * block_s if b + 1 < len(blocks) else n_max / fs_hz
        if intervals and abs(intervals[-1][1] - t0) < 1e-9:
            intervals[-1][1] = t1
        else:
            intervals.append([t0, t1])
    tot = float(ex.sum())
    share_over = float(sum(ex[blocks.index(b)] for b in over) / tot) if tot > 0 else 0.0
    duration = n_max / fs_hz
    quarters = [0.0] * 4
    for b, e in zip(blocks, ex):
        q = min(3, int(4 * (b + 0.5) * block_s / max(duration, 1e-300)))
        quarters[q] += float(e) / tot if tot > 0 else 0.0
    return {"block_s": float(block_s), "block_ratio": ratio, "intervals_s": intervals,
            "fraction_of_record": float(sum(b - a for a, b in intervals) / max(duration, 1e-300)),
            "excess_share_in_intervals": share_over, "excess_share_by_quarter": quarters,
            "record_s": float(duration)}


def _frequency(r, sigma, channels, use, fs_hz) -> dict:
    """Welch spectrum of r/σ over the channels ``use`` (mean over them and the tests, 1/Hz),
    its excess over the white floor 2/fs, the peak (Hz) and the band (Hz) grown from the
    peak that holds ``BAND_SHARE`` of the excess."""
    acc, f, w = None, None, 0
    for k in r:
        z = _z(r, sigma, channels, k, use)
        if z.shape[0] < 16 or z.shape[1] == 0:
            continue
        n = z.shape[0]
        fk, p = scipy.signal.welch(z, fs=fs_hz, nperseg=min(n, max(64, int(4 * fs_hz))), axis=0)
        p = p.mean(axis=1)
        if f is None:
            f, acc = fk, p * n
        else:  # tests of different lengths: onto the first test's bins
            acc = acc + np.interp(f, fk, p) * n
        w += n
    if f is None:
        return {"peak_hz": None, "band_hz": None, "band_excess_share": 0.0}
    psd = acc / w
    ex = np.maximum(psd - 2.0 / fs_hz, 0.0)
    ex[0] = 0.0  # the offsets are removed; the DC bin carries no information
    tot = float(ex.sum())
    if tot <= 0:
        return {"peak_hz": None, "band_hz": None, "band_excess_share": 0.0}
    ip = int(np.argmax(ex))
    lo = hi = ip
    held = float(ex[ip])
    while held < BAND_SHARE * tot:
        left = ex[lo - 1] if lo > 0 else -1.0
        right = ex[hi + 1] if hi + 1 < len(ex) else -1.0
        if right >= left:
            hi += 1
            held += float(right)
        else:
            lo -= 1
            held += float(left)
    df = f[1] - f[0]
    return {"peak_hz": float(f[ip]), "band_hz": [float(max(f[lo] - 0.5 * df, 0.0)), float(f[hi] + 0.5 * df)],
            "band_excess_share": held / tot}


def _fmt_t(v: float) -> str:
    return f"{v:.0f}" if abs(v - round(v)) < 1e-9 else f"{v:.1f}"


def where(out: dict) -> str:
    """Channels, time and frequency of the residual's excess, as a phrase."""
    parts = []
    car = out["carriers"]
    if car:
        parts.append(f"carried by channel{'s' if len(car) > 1 else ''} "
                     + ", ".join(f"{c} ({out['channel_ratio'][c]:.1f}× its noise power)" for c in car[:4])
                     + (f" and {len(car) - 4} more channels" if len(car) > 4 else ""))
    t = out["time"]
    if t["intervals_s"]:
        iv = ", ".join(f"{_fmt_t(a)}–{_fmt_t(b)} s" for a, b in t["intervals_s"][:3])
        parts.append(f"{100 * t['excess_share_in_intervals']:.0f}% of the excess {iv} after the release "
                     f"({100 * t['fraction_of_record']:.0f}% of the record)")
    else:
        q = t["excess_share_by_quarter"]
        i = int(np.argmax(q))
        parts.append(f"spread over the record (largest share {100 * q[i]:.0f}% in its "
                     f"{['first', 'second', 'third', 'last'][i]} quarter)")
    fr = out["frequency"]
    if fr["band_hz"]:
        parts.append(f"{100 * fr['band_excess_share']:.0f}% of the spectral excess at "
                     f"{fr['band_hz'][0]:.2f}–{fr['band_hz'][1]:.2f} Hz (peak {fr['peak_hz']:.2f} Hz)")
    return "; ".join(parts)


def describe(out: dict) -> str:
    """One sentence: explained to the noise, or what remains and where."""
    rho = out["excess_over_noise"]
    if out["explained"]:
        return (f"the residual is {rho:.2f}× the noise power (at most {out['threshold']:.0f}× on every "
                f"channel): the model explains the data to the noise")
    return (f"the residual is {rho:.1f}× the noise power overall (unexplained above {out['threshold']:.0f}×); "
            + where(out))


def answer(diag) -> str:
    """The engineer's answer in two sentences: what the data show the model gets wrong and
    what fixes it, or that the model explains the data to the noise, or that something remains
    unexplained and where (``diag``: drakeiso.diagnose.core.Diagnosis)."""
    acc = [f for f in diag.findings if f.accepted]
    fin = diag.final
    res = fin.get("residual") or {}
    rho = fin.get("excess_over_noise", float("nan"))
    if acc:
        acc = sorted(acc, key=lambda f: (f.effect != diag.principal, f.round))  # the principal first
        b = diag.baseline
        key = "held_out_nrmse" if b.get("held_out_nrmse") is not None and fin.get("held_out_nrmse") is not None \
            else "nrmse"
        first = (f"The data show that the model misses {_join([f'`{f.effect}`' for f in acc])}: adding "
                 f"{_join([f.extension for f in acc])} lowers the {'held-out ' if key != 'nrmse' else ''}NRMSE "
                 f"from {b[key]:.4f} to {fin[key]:.4f}.")
    else:
        first = ("The data show nothing that an extension of the model fixes: no effect of the vocabulary "
                 "improves the fit of held-out tests significantly against the noise.")
    if fin.get("explained", False):
        second = (f"The final model ({fin['model']}) explains the data to the noise: its residual is "
                  f"{rho:.2f}× the noise power.")
    else:
        second = (f"Something remains unexplained: the final model ({fin['model']}) leaves {rho:.1f}× the noise "
                  f"power overall (unexplained above {res.get('threshold', UNEXPLAINED_RATIO):.0f}×)"
                  + ("; " + where(res) if res else "") + ".")
    return first + " " + second


def at_bounds(params, values, frac: float = AT_BOUND_FRACTION) -> list:
    """The fitted coordinates held at a bound of their range: ``params`` (objects with name,
    lower, upper, log) and their ``values`` (natural units).  A value held there is one the
    data would push further than the fit allows: a release amplitude at the edge of its
    reading's tolerance (``initial_displacement_tolerance``) says the data want another
    amplitude than the one read.  A bound at zero (an instant release, no friction) is a limit
    of the physics, not of the fit, and is not listed.  Returns [{name, side ("lower" or
    "upper"), value, bound}]."""
    out = []
    for p, v in zip(params, values):
        f = (math.log(v) if v > 0 else -math.inf) if p.log else float(v)
        lo, hi = (math.log(p.lower), math.log(p.upper)) if p.log else (p.lower, p.upper)
        tol = frac * (hi - lo)
        for side, b, near in (("lower", p.lower, f <= lo + tol), ("upper", p.upper, f >= hi - tol)):
            if near and b != 0.0:
                out.append({"name": p.name, "side": side, "value": float(v), "bound": float(b)})
    return out


def describe_bounds(held: list, units: dict) -> str:
    """One paragraph on the values ``held`` at a bound (:func:`at_bounds`), '' if none."""
    if not held:
        return ""
    unit = {k: "" if u in ("", "-") else " " + u for k, u in units.items()}
    items = [f"{h['name']} = {h['value']:.5g}{unit.get(h['name'], '')} ({h['side']} bound)" for h in held]
    text = (f"Held at a bound of its range: {_join(items)}. The data push "
            + ("this value" if len(held) == 1 else "these values") + " beyond what the fit allows.")
    if any(h["name"].startswith("u0[") for h in held):
        text += (" A release amplitude held at the edge of its reading's tolerance is what a trilinear branch "
                 "at the release (it reads as a smaller release) or a misread displacement gives.")
    return text


def _join(items: list) -> str:
    items = list(items)
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def outcome(diag) -> str:
    """``unexplained`` if the final residual is above the threshold, else ``finding`` (an
    accepted effect) or ``none`` (the documented model explains the data)."""
    if not diag.final.get("explained", False):
        return "unexplained"
    return "finding" if any(f.accepted for f in diag.findings) else "none"


def noise_powers(r: dict, res) -> float:
    """Residual power in noise powers (-), the channels in their own units (m/s²):
    Σ_k Σ_c Σ_t (r_kc s_kc)² / Σ_k n_k Σ_c (σ_kc s_kc)², with ``r`` test → normalised
    residuals (n, nc), ``res`` their drakeiso.diagnose.problem.Residuals (σ the normalised
    noise std, s each channel's normalising scale, m/s²).  Unlike ρ (module docstring), which
    weights every channel by its own level, this weights the channels as measured: it is the
    measure of an effect's size in the data (drakeiso.validation.layouts.size_in_noise_powers)
    and of its contribution to a fitted model (drakeiso.diagnose.core.Finding.contribution)."""
    num = sum(float(np.sum((np.asarray(r[k], float) * res.scale[k]) ** 2)) for k in r)
    den = sum(float(np.sum((res.sigma[k] * res.scale[k]) ** 2)) * np.asarray(r[k]).shape[0] for k in r)
    return num / max(den, 1e-300)


def of_fit(fitter, fit, held_out=None, block_s: float = 1.0) -> dict:
    """The fields a fitted rung's summary gets (``fitter``: drakeiso.diagnose.problem.Fitter,
    ``fit`` its FitResult, ``held_out`` test → held-out residuals or None): ``explained``,
    ``excess_over_noise`` (ρ of the in-sample residual, -), ``held_out_excess_over_noise``
    (ρ of the held-out residuals, -, or None) and ``residual`` (residual_outcome)."""
    res = fitter.res
    fs = fitter.problem.dataset.tests[0].sample_rate_hz
    o = residual_outcome(fit.residuals, res.sigma, res.channels, fs, block_s)
    ho = None
    if held_out is not None and held_out is not fit.residuals:
        ho = residual_outcome(held_out, res.sigma, res.channels, fs, block_s)["excess_over_noise"]
    return {"explained": o["explained"], "excess_over_noise": o["excess_over_noise"],
            "held_out_excess_over_noise": ho, "residual": o}

"""Features of the residual that carry evidence, and a score per effect of the vocabulary.

All features are computed from a fitted rung's normalised residuals r (drakeiso.diagnose.
problem), its predictions and the measured channels; none depends on how the data were
made.  Scores are in [0, 1] — roughly the fraction of the residual's excess over noise that
the effect's signature accounts for — and only RANK the candidates: which effect is named
is decided by fitting the extended models and measuring their held-out gain
(drakeiso.diagnose.core).

Signatures (the effect vocabulary of docs/diagnosis.md):

* superstructure_flexibility: residual energy above f_b = max(3·f_iso, 0.35·f_s1) (f_iso the
  dominant measured frequency, f_s1 the first fixed-base frequency of the file's
  superstructure), its growth with floor height and its concentration after the release.
* torsion: for pairs of parallel sensors on one floor at different lever arms, the share of
  the residual that is antisymmetric, e_i − e_j (a plan rotation the model misses).
* coulomb_friction / velocity_dependent_friction: the model's motion outlasting the data
  (late-record RMS ratio measured/predicted), and the decrement per cycle of the measured
  peaks: constant (Coulomb), proportional (viscous/hysteretic) or neither.
* trilinear_hysteresis / large_deformation: the half-cycle period's dependence on amplitude,
  measured against predicted; for LDM also the vertical channels' residual near 2·f_iso.
* sensor_orientation: per channel, the plan angle φ whose reading of the predictions,
  cos φ·a_d + sin φ·a_d⊥ (a sensor turned by φ), best fits the measured channel: a scan of
  the unit circle (``ORIENTATION_SCAN_DEG``), and the share of the channel's residual power
  that the turn removes.
"""
from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
import scipy.signal

from drakeiso.diagnose.ladder import has_friction
from drakeiso.modal import modal_analysis


@dc.dataclass
class Evidence:
    effect: str
    score: float
    text: str
    numbers: dict = dc.field(default_factory=dict)
    hint: object = None


def _psd(x, fs):
    n = len(x)
    f, p = scipy.signal.welch(x, fs=fs, nperseg=min(n, max(64, int(4 * fs))), axis=0)
    return f, p


def band_ms(x, fs, lo=0.0, hi=None):
    """Mean square per column of x band-passed to [lo, hi] Hz (zero-phase Butterworth,
    time domain: a transient at the start of the record counts in full, unlike a windowed
    spectrum)."""
    nyq = 0.5 * fs
    hi = None if hi is None or hi >= 0.95 * nyq else hi
    if lo <= 0 and hi is None:
        y = x
    elif lo <= 0:
        y = scipy.signal.sosfiltfilt(scipy.signal.butter(4, hi, "lowpass", fs=fs, output="sos"), x, axis=0)
    elif hi is None:
        y = scipy.signal.sosfiltfilt(scipy.signal.butter(4, lo, "highpass", fs=fs, output="sos"), x, axis=0)
    else:
        y = scipy.signal.sosfiltfilt(scipy.signal.butter(4, [lo, hi], "bandpass", fs=fs, output="sos"), x, axis=0)
    return np.mean(y ** 2, axis=0)


def _half_cycles(y, t):
    """Zero crossings of y: half-cycle durations (s) and peak |y| in each, mid times."""
    s = np.sign(y)
    idx = np.where(s[:-1] * s[1:] < 0)[0]
    if len(idx) < 3:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    tz = t[idx] - y[idx] * (t[idx + 1] - t[idx]) / (y[idx + 1] - y[idx])
    T = np.diff(tz)
    A = np.array([np.max(np.abs(y[a:b + 1])) for a, b in zip(idx[:-1], idx[1:])])
    return T, A, 0.5 * (tz[1:] + tz[:-1])


@dc.dataclass
class Inputs:
    """Per test: normalised residual (n, nc), own and perpendicular predictions (SI),
    measured (SI), scale (std of measured), noise σ (normalised), sample rate (Hz), and
    the samples of the release guard (drakeiso.diagnose.problem.RELEASE_GUARD_S)."""

    tests: list
    channels: dict
    r: dict
    pred: dict
    perp: dict
    meas: dict
    scale: dict
    sigma: dict
    fs: float
    guard: dict


def inputs_of(fit, fitter) -> Inputs:
    res = fitter.res
    pred, perp = {}, {}
    angles = fitter._angles(fit.rung.values)
    oriented = res.oriented(fit.predictions, angles)
    for k in res.tests:
        own, pp = res.split(k, fit.predictions[k])
        pred[k] = oriented[k][: len(res.meas[k])]
        perp[k] = {c: v[: len(res.meas[k])] for c, v in pp.items()}
    t0 = fitter.problem.dataset.tests[0]
    return Inputs(res.tests, res.channels, fit.residuals, pred, perp, res.meas, res.scale, res.sigma,
                  t0.sample_rate_hz, dict(res.guard))


def _excess(inp):
    """Per test and channel: mean r² − σ² (≥ 0), and the totals."""
    ex = {k: np.maximum(np.mean(inp.r[k] ** 2, axis=0) - inp.sigma[k] ** 2, 0.0) for k in inp.tests}
    noise = sum(float(np.sum(inp.sigma[k] ** 2)) for k in inp.tests)
    return ex, sum(float(np.sum(v)) for v in ex.values()), noise


def whiteness(inp) -> dict:
    """How far the residual is from white noise at the estimated noise level."""
    ex, total, noise = _excess(inp)
    rho = []
    for k in inp.tests:
        r = inp.r[k]
        rho.append(np.sum(r[1:] * r[:-1], axis=0) / np.maximum(np.sum(r * r, axis=0), 1e-300))
    return {"excess_over_noise": total / max(noise, 1e-300), "lag1_autocorrelation": float(np.mean(np.concatenate(rho)))}


@dc.dataclass
class _Shared:
    """What every effect's signature reads: the inputs, the model's sensors by name, the
    excess over noise per test and channel and in total, and the dominant measured
    (isolation) frequency, Hz."""

    inp: Inputs
    sens: dict
    ex: dict
    total_ex: float
    f_iso: float
    ctx: object


def evidence(fit, fitter, ctx, file_model) -> tuple[dict, dict]:
    """(effect -> Evidence, features) for a fitted rung (module docstring)."""
    inp = inputs_of(fit, fitter)
    ex, total_ex, _ = _excess(inp)
    feats = {"whiteness": whiteness(inp), "dominant_frequency_hz": _dominant_frequency_hz(inp)}
    S = _Shared(inp, {s.name: s for s in fitter.problem.model.sensors}, ex, max(total_ex, 1e-300),
                feats["dominant_frequency_hz"], ctx)
    out = {}
    _flexibility(S, file_model, out)
    _torsion(S, out)
    amp_err = _friction(S, has_friction(fit.rung.spec), feats["whiteness"]["excess_over_noise"], out)
    corr, slope = _period_amplitude(S, amp_err, out)
    _large_deformation(S, corr, slope, out)
    _orientation(S, out)
    return out, feats


def _dominant_frequency_hz(inp) -> float:
    """Peak of the summed Welch spectra of the normalised measured channels (isolation
    mode), Hz."""
    f_all, p_all = None, 0.0
    for k in inp.tests:
        f, p = _psd(inp.meas[k] / inp.scale[k], inp.fs)
        p_all = p_all + p.sum(axis=1)
        f_all = f
    return float(f_all[1:][np.argmax(p_all[1:])])


def _flexibility(S, file_model, out):
    """superstructure_flexibility: high-frequency residual energy, its growth with height
    and concentration after the release, the isolation mode's shape, the burst frequency."""
    inp, sens, ex, total_ex, f_iso = S.inp, S.sens, S.ex, S.total_ex, S.f_iso
    ctx = S.ctx
    f_s1 = None
    if len(file_model.floors) > 1 and np.any(file_model.K):
        try:
            f_s1 = float(modal_analysis(file_model, fixed_base=True).frequencies_hz[0])
        except Exception:  # noqa: BLE001 - a singular partition: no superstructure frequency
            f_s1 = None
    if f_s1:
        fb = max(3.0 * f_iso, 0.35 * f_s1)
        band, early, by_floor = 0.0, 0.0, {}
        for k in inp.tests:
            r = inp.r[k]
            e_hi = np.maximum(band_ms(r, inp.fs, fb) - inp.sigma[k] ** 2 * (1 - 2 * fb / inp.fs), 0.0)
            band += float(np.sum(np.minimum(e_hi, ex[k] + 1e-300)))
            sos = scipy.signal.butter(4, min(fb, 0.45 * inp.fs), "highpass", fs=inp.fs, output="sos")
            rh = scipy.signal.sosfiltfilt(sos, r, axis=0)
            n4 = max(1, len(rh) // 4)
            early += float(np.sum(rh[:n4] ** 2)) / max(float(np.sum(rh ** 2)), 1e-300) / len(inp.tests)
            for i, c in enumerate(inp.channels[k]):
                fl = sens[c].floor
                by_floor.setdefault(fl, []).append(float(np.mean(rh[:, i] ** 2) * inp.scale[k][i] ** 2))
        share = band / total_ex
        fl = sorted(by_floor)
        growth = (np.mean(by_floor[fl[-1]]) / max(np.mean(by_floor[fl[0]]), 1e-300)) if len(fl) > 1 else 1.0
        score = share * (0.5 + 0.5 * min(1.0, early / 0.5))
        # the isolation mode's shape: a per-channel amplitude error that varies with height
        gains, heights, explained = [], [], 0.0
        for k in inp.tests:
            for i, c in enumerate(inp.channels[k]):
                sc = sens[c]
                if abs(sc.direction[2]) > 0.5 or abs(sc.direction[:2] @ ctx.release_direction) < 0.7:
                    continue
                X = inp.pred[k][:, i] - inp.pred[k][:, i].mean()
                E = inp.r[k][:, i]
                g = float(X @ E) / max(float(X @ X), 1e-300)
                explained += g * g * float(X @ X) / len(X)
                gains.append(g * inp.scale[k][i])
                heights.append(file_model.floors[sc.floor].elevation_m)
        shape_corr = float(np.corrcoef(heights, gains)[0, 1]) if len(set(heights)) > 1 and np.std(gains) > 0 else 0.0
        # dominant frequency of the post-release burst the rigid model misses: the residual
        # of the highest instrumented floor, searched in 0.4–3 × the file's first
        # superstructure frequency (the measured signal itself is dominated there by the
        # isolation motion's harmonics)
        top = max(sens[c].floor for c in inp.channels[inp.tests[0]])
        lo_b, hi_b = max(fb, 0.4 * f_s1), min(3.0 * f_s1, 0.45 * inp.fs)
        sos_b = scipy.signal.butter(4, lo_b, "highpass", fs=inp.fs, output="sos")
        spec_sum, freqs = 0.0, None
        for k in inp.tests:
            for i, c in enumerate(inp.channels[k]):
                if sens[c].floor == top and abs(sens[c].direction[2]) < 0.5:
                    y = scipy.signal.sosfiltfilt(sos_b, inp.r[k][:, i] * inp.scale[k][i])[: max(16, int(4 * inp.fs))]
                    nfft = 8 * len(y)
                    spec_sum = spec_sum + np.abs(np.fft.rfft(y * np.hanning(len(y)) ** 0.5, nfft)) ** 2
                    freqs = np.fft.rfftfreq(nfft, 1 / inp.fs)
        f_burst = float(freqs[np.argmax(spec_sum * ((freqs >= lo_b) & (freqs <= hi_b)))]) if freqs is not None else None
        shape_share = min(1.0, explained / total_ex)
        score = max(score, shape_share * abs(shape_corr))
        out["superstructure_flexibility"] = Evidence(
            "superstructure_flexibility", float(min(1, score)),
            f"{100 * share:.0f}% of the residual's excess over noise lies above {fb:.2f} Hz "
            f"(first fixed-base superstructure frequency of the file {f_s1:.2f} Hz, isolation {f_iso:.2f} Hz); "
            f"the high-frequency residual grows {growth:.1f}x from the lowest to the highest instrumented floor "
            f"(acceleration² ratio) and {100 * early:.0f}% of it falls in the first quarter after release"
            + (f"; the measured burst peaks at {f_burst:.2f} Hz" if f_burst else "") +
            f"; the channels' amplitude error correlates with floor height ({shape_corr:+.2f}, explaining "
            f"{100 * shape_share:.0f}% of the excess: the isolation mode is not a rigid translation)",
            {"band_share": share, "band_from_hz": fb, "height_growth": float(growth), "early_share": early,
             "f_s1_hz": f_s1, "mode_shape_height_correlation": shape_corr, "mode_shape_share": shape_share,
             "burst_frequency_hz": f_burst}, hint=f_burst)


def _torsion(S, out):
    """torsion: the antisymmetric share of parallel sensors' residuals across the plan."""
    inp, sens, ex, total_ex, f_iso = S.inp, S.sens, S.ex, S.total_ex, S.f_iso
    ctx = S.ctx
    anti, sym, pairs = 0.0, 0.0, []
    for k in inp.tests:
        ch = inp.channels[k]
        for i in range(len(ch)):
            for j in range(i + 1, len(ch)):
                a, b = sens[ch[i]], sens[ch[j]]
                if a.floor != b.floor or abs(a.direction[2]) > 0.5 or abs(a.direction @ b.direction) < 0.99:
                    continue
                la = a.position_m[0] * a.direction[1] - a.position_m[1] * a.direction[0]
                lb = b.position_m[0] * b.direction[1] - b.position_m[1] * b.direction[0]
                if abs(la - lb) < 0.3 * ctx.plan_extent_m:
                    continue
                sgn = float(np.sign(a.direction @ b.direction))
                ea, eb = inp.r[k][:, i] * inp.scale[k][i], sgn * inp.r[k][:, j] * inp.scale[k][j]
                na = inp.sigma[k][i] * inp.scale[k][i]
                nb = inp.sigma[k][j] * inp.scale[k][j]
                anti += max(float(np.mean((ea - eb) ** 2)) - na ** 2 - nb ** 2, 0.0)
                sym += max(float(np.mean((ea + eb) ** 2)) - na ** 2 - nb ** 2, 0.0)
                pairs.append((ch[i], ch[j]))
    if pairs:
        share = anti / max(anti + sym, 1e-300)
        # how much of the total excess do the paired channels carry
        paired = {c for p in pairs for c in p}
        carry = sum(float(np.sum([ex[k][inp.channels[k].index(c)] for c in paired if c in inp.channels[k]]))
                    for k in inp.tests) / total_ex
        out["torsion"] = Evidence(
            "torsion", float(share * min(1.0, 2 * carry)),
            f"{100 * share:.0f}% of the residual of parallel sensors at opposite plan edges "
            f"({', '.join(f'{a}/{b}' for a, b in sorted(set(pairs)))}) is antisymmetric (a plan rotation "
            f"the model misses)", {"antisymmetric_share": share, "pairs": sorted(set(pairs))})
    else:
        out["torsion"] = Evidence("torsion", 0.0, "plan rotation not observable: no parallel sensors at "
                                  "different lever arms on one floor", {})


def _friction(S, has_friction: bool, excess_over_noise: float, out) -> list:
    """coulomb_friction and velocity_dependent_friction from the decay of the base channels
    along the release; returns the (measured peaks, period error) pairs per channel that
    the amplitude dependence of the period reads."""
    inp, sens, ex, total_ex, f_iso = S.inp, S.sens, S.ex, S.total_ex, S.f_iso
    ctx = S.ctx
    base_ch = [c for c in inp.channels[inp.tests[0]] if sens[c].floor == 0 and abs(sens[c].direction[2]) < 0.5
               and abs(sens[c].direction[:2] @ ctx.release_direction) > 0.7]
    if not base_ch:
        base_ch = [c for c in inp.channels[inp.tests[0]] if abs(sens[c].direction[2]) < 0.5][:1]
    late, dec_lin, dec_prop, amp_err = [], [], [], []
    sos = scipy.signal.butter(4, min(2.5 * f_iso, 0.45 * inp.fs), fs=inp.fs, output="sos")
    for k in inp.tests:
        for c in base_ch:
            if c not in inp.channels[k]:
                continue
            i = inp.channels[k].index(c)
            y = scipy.signal.sosfiltfilt(sos, inp.meas[k][:, i] - inp.meas[k][:, i].mean())
            yp = scipy.signal.sosfiltfilt(sos, inp.pred[k][:, i] - inp.pred[k][:, i].mean())
            n = len(y)
            tail = slice(int(0.6 * n), n)
            late.append(float(np.sqrt(np.mean(y[tail] ** 2)) / max(np.sqrt(np.mean(yp[tail] ** 2)), 1e-300)))
            t = np.arange(n) / inp.fs
            T, A, _ = _half_cycles(y, t)
            noise_lvl = 3 * inp.sigma[k][i] * inp.scale[k][i]
            keep = A > max(noise_lvl, 0.05 * (A.max() if len(A) else 0))
            A = A[keep]
            if len(A) >= 4:
                d = -np.diff(A)  # decrement per half cycle
                Am = 0.5 * (A[1:] + A[:-1])
                X = np.column_stack([np.ones_like(Am), Am])
                coef, *_ = np.linalg.lstsq(X, d, rcond=None)
                dec_lin.append(float(coef[0] / max(np.mean(d), 1e-300)))  # constant part share
                dec_prop.append(float(coef[1] * np.mean(Am) / max(np.mean(d), 1e-300)))
            Tp, Ap, _ = _half_cycles(yp, t)
            if len(A) >= 4 and len(Tp) >= 4:
                o = np.argsort(Ap)
                amp_err.append((A, T[keep] - np.interp(A, Ap[o], Tp[o])))
    late_ratio = float(np.median(late)) if late else 1.0
    c_share = float(np.median(dec_lin)) if dec_lin else 0.0
    friction_sig = float(np.clip(1.0 - late_ratio, 0.0, 1.0))
    out["coulomb_friction"] = Evidence(
        "coulomb_friction", friction_sig * (0.6 + 0.4 * float(np.clip(c_share, 0, 1))),
        f"late in the records the measured base motion is {100 * late_ratio:.0f}% of the model's "
        f"(the model keeps moving where the building has stopped); a share {c_share:.2f} of the measured "
        f"decrement per half cycle is constant (Coulomb-like), {float(np.median(dec_prop)) if dec_prop else 0:.2f} "
        f"proportional to amplitude",
        {"late_rms_ratio": late_ratio, "constant_decrement_share": c_share,
         "proportional_decrement_share": float(np.median(dec_prop)) if dec_prop else 0.0})
    mixed = 1.0 - abs(2 * float(np.clip(c_share, 0, 1)) - 1.0)  # neither constant nor proportional
    has_fric = has_friction
    vd_score = (friction_sig * (0.5 + 0.4 * mixed)) if not has_fric else \
        min(1.0, excess_over_noise / 10) * (0.3 + 0.5 * mixed)
    out["velocity_dependent_friction"] = Evidence(
        "velocity_dependent_friction", float(vd_score),
        f"decrement per half cycle neither constant nor proportional to amplitude (mixedness {mixed:.2f})"
        + (" with the model's Coulomb friction" if has_fric else ""), {"mixedness": mixed})
    return amp_err


def _period_amplitude(S, amp_err, out) -> tuple[float, float]:
    """trilinear_hysteresis: the half-cycle period's departure from the model's with
    amplitude and the early residual near the isolation frequency; returns (correlation,
    slope s) of that departure."""
    inp, sens, ex, total_ex, f_iso = S.inp, S.sens, S.ex, S.total_ex, S.f_iso
    slope, corr = 0.0, 0.0
    if amp_err:
        A = np.concatenate([a for a, _ in amp_err])
        E = np.concatenate([e for _, e in amp_err])
        if len(A) > 4 and np.std(A) > 0 and np.std(E) > 0:
            corr = float(np.corrcoef(A, E)[0, 1])
            slope = float(np.polyfit(A / np.max(A), E, 1)[0])
    iso_band_share, early_lo = 0.0, 0.0
    sos_lo = scipy.signal.butter(4, [0.3 * f_iso, min(2.5 * f_iso, 0.45 * inp.fs)], "bandpass", fs=inp.fs,
                                 output="sos")
    for k in inp.tests:
        iso_band_share += float(np.sum(np.minimum(band_ms(inp.r[k], inp.fs, 0.5 * f_iso, 2.5 * f_iso), ex[k]))) \
            / total_ex
        rl = scipy.signal.sosfiltfilt(sos_lo, inp.r[k], axis=0)
        n2 = max(1, int(0.4 * len(rl)))
        early_lo += float(np.sum(rl[:n2] ** 2)) / max(float(np.sum(rl ** 2)), 1e-300) / len(inp.tests)
    iso_band_share = min(1.0, iso_band_share)
    # a missing amplitude-dependent branch misfits the large first cycles at the isolation
    # frequency (friction misfits the late, small ones; flexibility lies at higher frequency)
    tri = iso_band_share * float(np.clip((early_lo - 0.4) / 0.5, 0.0, 1.0)) * (0.6 + 0.4 * corr ** 2)
    out["trilinear_hysteresis"] = Evidence(
        "trilinear_hysteresis", float(min(1.0, tri)),
        f"{100 * iso_band_share:.0f}% of the residual lies near the isolation frequency, {100 * early_lo:.0f}% of it in "
        f"the first 40% of the records (the large cycles); the measured half-cycle period departs from the model's "
        f"with amplitude (correlation {corr:+.2f}, {1000 * slope:+.1f} ms from small to large cycles)",
        {"period_amplitude_correlation": corr, "period_slope_s": slope, "isolation_band_share": iso_band_share,
         "early_isolation_band_share": early_lo})
    return corr, slope


def _large_deformation(S, corr, slope, out):
    """large_deformation: the vertical channels' residual near twice the sliding frequency."""
    inp, sens, ex, total_ex, f_iso = S.inp, S.sens, S.ex, S.total_ex, S.f_iso
    vert = [c for c in sens if abs(sens[c].direction[2]) > 0.5]
    vshare, v2f = 0.0, 0.0
    for k in inp.tests:
        for c in vert:
            if c not in inp.channels[k]:
                continue
            i = inp.channels[k].index(c)
            vshare += float(ex[k][i]) / total_ex
            rr = inp.r[k][:, i]
            v2f += float(band_ms(rr, inp.fs, 1.5 * f_iso, 2.5 * f_iso) / max(float(np.mean(rr ** 2)), 1e-300)) \
                / len(inp.tests) / max(len(vert), 1)
    out["large_deformation"] = Evidence(
        "large_deformation", float(min(1.0, vshare * (0.3 + 0.7 * min(1.0, 2 * v2f)) + 0.2 * corr ** 2 * (slope > 0))),
        (f"vertical channels carry {100 * vshare:.0f}% of the residual excess, {100 * v2f:.0f}% of their residual "
         f"near twice the sliding frequency ({2 * f_iso:.2f} Hz)" if vert else "no vertical channel")
        + f"; period-amplitude correlation {corr:+.2f}", {"vertical_share": vshare, "vertical_2f_share": v2f})


ORIENTATION_SCAN_DEG = 2.0
"""Step (degrees) of the scan of a channel's plan angle in the orientation evidence."""


def _turned_fit(meas, own, perp, guard):
    """(φ, r²): the plan angle φ (rad) whose reading y_φ = cos φ·own + sin φ·perp best fits
    ``meas`` (least squares over the samples after ``guard``, each series less its mean,
    as drakeiso.diagnose.problem.Residuals forms the residual), and the share of the
    residual power at φ = 0 that it removes.  A scan, not a regression on (own, perp): a
    quiet channel's own prediction is small and nearly proportional to the perpendicular
    one (torsion), so a free coefficient on it is ill-determined and its angle meaningless."""
    o, p, m = (v[guard:] - v[guard:].mean() for v in (own, perp, meas))
    oo, op, pp, om, pm, mm = o @ o, o @ p, p @ p, o @ m, p @ m, m @ m
    phi = np.radians(np.arange(-180.0, 180.0, ORIENTATION_SCAN_DEG))
    c, s = np.cos(phi), np.sin(phi)
    cost = c * c * oo + 2 * c * s * op + s * s * pp - 2 * (c * om + s * pm) + mm  # ||y_φ − m||²
    e0 = oo - 2 * om + mm
    i = int(np.argmin(cost))
    return float(phi[i]), 1.0 - float(cost[i]) / max(float(e0), 1e-300)


def _circular_median(angles, ref) -> float:
    """The median of plan angles (rad) on the circle, taken about ``ref`` (rad): ref plus
    the median of each angle's difference from ref, in (−π, π].  A flipped sensor read as
    +176° in one test and −180° in another is at 178°, where the plain median is −2°."""
    d = [math.remainder(a - ref, 2 * math.pi) for a in angles]
    return math.remainder(ref + float(np.median(d)), 2 * math.pi)


def _orientation(S, out):
    """sensor_orientation: per channel, the plan angle that best reads its own and its
    perpendicular prediction as the measured channel (:func:`_turned_fit`)."""
    inp, ex, total_ex = S.inp, S.ex, S.total_ex
    best = (0.0, None, 0.0, 0.0, [])
    for c in {c for k in inp.tests for c in inp.channels[k]}:
        per = []  # (test, φ, r², excess share)
        for k in inp.tests:
            q = inp.perp[k].get(c)
            if c not in inp.channels[k] or q is None:
                continue
            i = inp.channels[k].index(c)
            n = len(inp.meas[k])
            phi, r2 = _turned_fit(inp.meas[k][:, i], inp.pred[k][:n, i], q[:n], inp.guard[k])
            per.append((k, phi, r2, float(ex[k][i]) / total_ex))
        strong = [p for p in per if p[2] > 0.5 and abs(p[1]) > 0.3]
        if not strong:
            continue
        phi = _circular_median([p[1] for p in strong], max(strong, key=lambda p: p[2])[1])
        tests = [p[0] for p in strong if abs(math.remainder(p[1] - phi, 2 * math.pi)) < 0.5]
        if not tests:
            continue
        r2 = float(np.mean([p[2] for p in strong if p[0] in tests]))
        share = sum(p[3] for p in strong if p[0] in tests)
        s = r2 * min(1.0, 1.5 * share)
        if s > best[0]:
            best = (s, c, phi, r2, tests)
    s, c, phi, r2, tests = best
    key = c if c is None or len(tests) == len(inp.tests) else f"{c}@{','.join(tests)}"
    out["sensor_orientation"] = Evidence(
        "sensor_orientation", float(s),
        (f"the residual of channel {c}" + ("" if key == c else f" in {', '.join(tests)}") +
         f" falls by {100 * r2:.0f}% when the predictions are read as by a sensor turned by "
         f"{math.degrees(phi):+.0f}° from its metadata") if c else "no channel reads better turned in the plan",
        {"channel": c, "tests": tests, "angle_deg": math.degrees(phi), "r2": r2}, hint=(key, phi) if c else None)

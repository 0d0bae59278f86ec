"""Honest outcomes of the diagnosis: explained to the noise, or ``unexplained`` with where
the residual sits (drakeiso.diagnose.outcome), and how report.md and diagnosis.json say it."""
import json
import re

import numpy as np
import pytest

from drakeiso.diagnose.core import Diagnosis, Finding
from drakeiso.diagnose.outcome import UNEXPLAINED_RATIO, answer, at_bounds, residual_outcome
from drakeiso.identify.params import Parameter
from drakeiso.diagnose.problem import noise_sigma
from drakeiso.diagnose.report import write_report

FS_HZ = 200.0
CHANNELS = ["B1x", "F1x", "F2y"]


def _noise(seed, n, sigma):
    return np.random.default_rng(seed).standard_normal((n, len(sigma))) * sigma


def _early_sine(n, f_hz, power, until_s):
    """A sinusoid of mean power ``power`` (amplitude √(2·power)) for t < ``until_s`` s."""
    t = np.arange(n) / FS_HZ
    return np.where(t < until_s, np.sqrt(2 * power) * np.sin(2 * np.pi * f_hz * t), 0.0)


def _sentences(text):
    return [s for s in re.split(r"(?<=[.])\s+(?=[A-Z])", text.strip()) if s]


def test_white_noise_at_the_noise_level_is_explained():
    sigma = np.array([0.02, 0.01, 0.005])
    r = {k: _noise(i, 4000, sigma) for i, k in enumerate(("t1", "t2"))}
    o = residual_outcome(r, {k: sigma for k in r}, {k: CHANNELS for k in r}, FS_HZ)
    assert o["explained"] and not o["carriers"]
    assert abs(o["excess_over_noise"] - 1.0) < 0.05  # ±√(2/n) per channel
    for c in CHANNELS:
        assert abs(o["channel_ratio"][c] - 1.0) < 0.06
    assert o["time"]["intervals_s"] == []
    assert "explains the data to the noise" in o["text"]


def test_early_3_hz_residual_on_one_channel_is_unexplained_and_located():
    """Noise σ on three channels (σ from the MAD of second differences of a measured
    record), plus on F1x a 3 Hz sinusoid of 8σ² mean power for the first 5 s of 10 s:
    ρ(F1x) = 1 + 8·5/10 = 5 > 3 while the overall ρ = (1 + 5 + 1)/3 ≈ 2.3 stays below it —
    a channel the model misses is not explained by the others."""
    n = int(10 * FS_HZ)
    sig_true = np.array([0.03, 0.02, 0.01])
    t = np.arange(n) / FS_HZ
    measured = np.column_stack([np.exp(-0.2 * t) * np.cos(2 * np.pi * 0.45 * t)] * 3) + _noise(1, n, sig_true)
    sigma = noise_sigma(measured)
    r = _noise(2, n, sig_true)
    r[:, 1] += _early_sine(n, 3.0, 8 * sig_true[1] ** 2, 5.0)
    o = residual_outcome({"t1": r}, {"t1": sigma}, {"t1": CHANNELS}, FS_HZ)
    assert not o["explained"]
    assert o["carriers"] == ["F1x"]
    assert o["channel_ratio"]["F1x"] == pytest.approx(5.0, rel=0.15)  # σ estimated to ~4 % from 2000 samples
    assert o["excess_over_noise"] < UNEXPLAINED_RATIO  # the per-channel rule decides here
    lo, hi = o["frequency"]["band_hz"]
    assert lo <= 3.0 <= hi and hi - lo <= 1.0
    assert abs(o["frequency"]["peak_hz"] - 3.0) <= 0.25
    (iv,) = o["time"]["intervals_s"]
    assert iv == pytest.approx([0.0, 5.0])
    assert o["time"]["excess_share_in_intervals"] > 0.95
    assert o["time"]["fraction_of_record"] == pytest.approx(0.5)
    assert "F1x" in o["text"] and "0–5 s" in o["text"] and "B1x" not in o["text"]


@pytest.mark.parametrize("power,explained", [(1.5, True), (2.5, False)])
def test_threshold_is_three_times_the_noise_power(power, explained):
    """Every channel carries noise σ² plus a 3 Hz sinusoid of ``power``·σ² over the whole
    record: residual power (1 + power)·σ², explained below 3σ² and not above.  The record
    (30.005 s) is not a whole number of 1 s blocks: its short last block joins the one before."""
    n, sigma = 6001, np.array([0.1, 0.1, 0.1])
    r = _noise(3, n, sigma) + _early_sine(n, 3.0, power * 0.01, 1e9)[:, None]
    o = residual_outcome({"t": r}, {"t": sigma}, {"t": CHANNELS}, FS_HZ)
    assert o["excess_over_noise"] == pytest.approx(1 + power, rel=0.05)
    assert o["explained"] is explained
    if not explained:
        assert sorted(o["carriers"]) == sorted(CHANNELS)
        assert o["time"]["fraction_of_record"] == pytest.approx(1.0, abs=1e-12)
        assert o["time"]["intervals_s"] == [pytest.approx([0.0, n / FS_HZ])]


def _diag(r, sigma, findings=(), fs=FS_HZ):
    """A Diagnosis whose baseline and final carry residual_outcome of ``r`` (no fits: the
    report is written without figures)."""
    o = residual_outcome({"t1": r}, {"t1": sigma}, {"t1": CHANNELS}, fs)
    nr = {"t1": {c: float(v) for c, v in zip(CHANNELS, np.sqrt(np.mean(r ** 2, axis=0)))}}
    summary = {"model": "rigid superstructure, bilinear isolation", "effects": [], "nrmse": 0.1,
               "held_out_nrmse": 0.11, "params": {"u_y": 0.003}, "param_units": {"u_y": "m"},
               "channel_nrmse": nr, "explained": o["explained"], "excess_over_noise": o["excess_over_noise"],
               "held_out_excess_over_noise": None, "residual": o}
    return Diagnosis(dict(summary), list(findings), dict(summary, nrmse=0.05, held_out_nrmse=0.055),
                     [], {}, 1.0, 10)


def test_report_opens_with_the_answer_and_never_claims_an_unexplained_residual(tmp_path):
    n, sigma = int(10 * FS_HZ), np.array([0.02, 0.02, 0.02])
    r = _noise(4, n, sigma)
    r[:, 2] += _early_sine(n, 3.0, 10 * 0.02 ** 2, 4.0)
    d = _diag(r, sigma)
    write_report(d, tmp_path, title="case", plots=False)
    rep = (tmp_path / "report.md").read_text()
    first = rep.splitlines()[2]
    assert len(_sentences(first)) == 2, first
    assert "unexplained" in first and "F2y" in first and "Hz" in first
    assert "the baseline explains the data" not in rep and "explains the data to the noise" not in rep
    j = json.loads((tmp_path / "diagnosis.json").read_text())
    assert j["outcome"] == "unexplained" and j["final"]["explained"] is False
    rho = float(np.sum(np.mean(r ** 2, axis=0)) / np.sum(sigma ** 2))  # closed form of ρ
    assert j["final"]["excess_over_noise"] == pytest.approx(rho, rel=1e-9)
    assert j["answer"] == first


def test_answer_when_the_model_explains_the_data(tmp_path):
    sigma = np.array([0.02, 0.01, 0.01])
    r = _noise(5, 4000, sigma)
    f = Finding("coulomb_friction", "late motion", "Coulomb friction in the isolation", 0.1, 0.05, 0.5, True)
    d = _diag(r, sigma, [f])
    assert d.outcome == "finding"
    s = _sentences(answer(d))
    assert len(s) == 2
    assert "`coulomb_friction`" in s[0] and "Coulomb friction in the isolation" in s[0]
    assert "explains the data to the noise" in s[1]
    none = _diag(r, sigma)
    write_report(none, tmp_path, plots=False)
    j = json.loads((tmp_path / "diagnosis.json").read_text())
    assert j["outcome"] == "none" and j["final"]["explained"] is True
    assert j["final"]["excess_over_noise"] == pytest.approx(1.0, abs=0.06)
    assert "the baseline explains the data" in (tmp_path / "report.md").read_text()


def test_report_names_the_largest_contribution_principal(tmp_path):
    """Two accepted extensions, the first accepted with the smaller contribution to the final
    model: the answer, report.md and diagnosis.json name the larger one principal, and the
    report lists both contributions."""
    sigma = np.array([0.02, 0.01, 0.01])
    r = _noise(6, 4000, sigma)
    flex = Finding("superstructure_flexibility", "burst", "a flexible superstructure", 0.3, 0.16, 0.47, True,
                   round=1, contribution=93.0)
    tri = Finding("trilinear_hysteresis", "period", "THM rubber bearings", 0.16, 0.07, 0.54, True,
                  round=2, contribution=710.0)
    mu = Finding("velocity_dependent_friction", "decay", "μ(v) sliders", 0.3, 0.2, 0.3, False, round=1,
                 withdrawn=True)
    d = _diag(r, sigma, [flex, tri, mu])
    assert d.principal == "trilinear_hysteresis"
    assert answer(d).startswith("The data show that the model misses `trilinear_hysteresis` and "
                                "`superstructure_flexibility`")
    write_report(d, tmp_path, plots=False)
    rep = (tmp_path / "report.md").read_text()
    assert "**Principal finding: `trilinear_hysteresis`**" in rep
    assert "`trilinear_hysteresis` 710; `superstructure_flexibility` 93" in rep
    assert "| velocity_dependent_friction | μ(v) sliders |" in rep and "withdrawn (backward check) |" in rep
    j = json.loads((tmp_path / "diagnosis.json").read_text())
    assert j["principal_effect"] == "trilinear_hysteresis"
    assert [f["contribution"] for f in j["findings"]] == [93.0, 710.0, None]
    assert [f["withdrawn"] for f in j["findings"]] == [False, False, True]


@pytest.mark.integration
def test_diagnosis_reports_a_residual_no_model_explains(tmp_path):
    """End to end: clean release tests of the three-storey frame (2 % noise) plus, on channel
    F2x of every test, a 3 Hz sinusoid of 10× that channel's noise power during the first
    second — which no building model produces on one channel alone.  The baseline-only
    diagnosis (no rounds) must report ``unexplained``, name F2x, 3 Hz and the first second;
    the same data without the sinusoid are explained to the noise."""
    from drakeiso.diagnose.core import DiagnoseOptions, Diagnoser
    from drakeiso.io.dataset import load_dataset
    from drakeiso.validation.synth import draw_case, write_case

    case = draw_case("frame3", ["none"], 11, n_tests=2, duration_s=2.0)
    model, data = write_case(case, tmp_path / "case")
    clean = Diagnoser(DiagnoseOptions(max_rounds=0, baseline="stripped"), log=None).fit(model, data)
    assert clean.outcome == "none" and clean.final["explained"]
    assert clean.final["excess_over_noise"] < 1.5
    for t in load_dataset(data).tests:
        csv = tmp_path / "case" / "dataset" / f"{t.name}.csv"
        head = csv.read_text().splitlines()[0]
        y = np.loadtxt(csv, delimiter=",", skiprows=1)
        i = head.split(",").index("F2x")
        fs = 1.0 / (y[1, 0] - y[0, 0])
        p = 10 * noise_sigma(y[:, i:i + 1])[0] ** 2
        y[:, i] += np.where(y[:, 0] < 1.0, np.sqrt(2 * p) * np.sin(2 * np.pi * 3.0 * y[:, 0]), 0.0)
        np.savetxt(csv, y, delimiter=",", header=head, comments="", fmt="%.17g")
    diag = Diagnoser(DiagnoseOptions(max_rounds=0, baseline="stripped"), log=None).fit(model, data)
    write_report(diag, tmp_path / "out", plots=False)
    j = json.loads((tmp_path / "out" / "diagnosis.json").read_text())
    assert j["outcome"] == "unexplained" and j["final"]["explained"] is False
    res = j["final"]["residual"]
    assert j["final"]["excess_over_noise"] == res["excess_over_noise"]
    assert res["carriers"][0] == "F2x" and res["channel_ratio"]["F2x"] > 3.0
    lo, hi = res["frequency"]["band_hz"]
    assert lo - 0.5 <= 3.0 <= hi + 0.5, (lo, hi, fs)
    assert res["time"]["intervals_s"][0][0] == 0.0 and res["time"]["intervals_s"][0][1] <= 1.0 + 1e-9
    first = (tmp_path / "out" / "report.md").read_text().splitlines()[2]
    assert len(_sentences(first)) == 2 and "F2x" in first and "unexplained" in first


def test_values_held_at_a_bound_are_reported_and_read_as_a_release_amplitude(tmp_path):
    """at_bounds flags a coordinate within 0.1 % of its range of a bound (linear, and in log
    value for a log coordinate) and no other; report.md lists it under the final model and, for
    a release amplitude, reads it as the data asking for another amplitude than the one read."""
    reading, tol = 0.1257, 0.12 * 0.1257
    u0 = Parameter("u0[release1]", "test.initial_displacement", reading - tol, reading + tol, False, "release1", reading)
    k = Parameter("k0_scale", "*k0", 0.5, 2.0, True, None, 1.0)
    c = Parameter("c_scale", "*c", 0.5, 2.0, True, None, 1.0)
    inside = reading - tol + 2e-3 * 2 * tol  # 0.2 % of the range above the lower bound: not held
    assert at_bounds([u0, k, c], [reading - tol, 2.0 * 0.9995, 1.0]) == [
        {"name": "u0[release1]", "side": "lower", "value": reading - tol, "bound": reading - tol},
        {"name": "k0_scale", "side": "upper", "value": 2.0 * 0.9995, "bound": 2.0}]  # log: 7e-4 of ln 4
    assert at_bounds([u0, k], [inside, 2.0 * 0.998]) == []  # log: 1.4e-3 of ln 4
    ramp = Parameter("release_ramp_s", "release_ramp", 0.0, 0.1, False, None, 0.02)
    assert at_bounds([ramp], [3e-5]) == []  # an instant release: a physical limit, not the fit's
    sigma = np.array([0.02, 0.02, 0.02])
    d = _diag(_noise(3, 2000, sigma), sigma)
    shift = Parameter("k0_centre_y", "~k0_y", -0.4, 0.4, False, None, 0.0)
    d.final["at_bounds"] = at_bounds([u0, shift, k], [reading - tol, -0.4, 2.0])
    d.final["param_units"] = {"u0[release1]": "m", "k0_centre_y": "m", "k0_scale": "-"}
    write_report(d, tmp_path, plots=False)
    rep = (tmp_path / "report.md").read_text()
    assert f"u0[release1] = {reading - tol:.5g} m (lower bound)" in rep
    assert "k0_centre_y = -0.4 m (lower bound)" in rep and "k0_scale = 2 (upper bound)" in rep
    assert "reading's tolerance" in rep and "trilinear branch" in rep
    assert json.loads((tmp_path / "diagnosis.json").read_text())["final"]["at_bounds"][0]["side"] == "lower"
    write_report(_diag(_noise(3, 2000, sigma), sigma), tmp_path / "none", plots=False)
    assert "Held at a bound" not in (tmp_path / "none" / "report.md").read_text()

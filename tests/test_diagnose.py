"""Hidden-effect tests of the diagnosis.

Each case draws (seeded) a building's isolation parameters, release amplitudes and the
magnitude of one hidden effect, simulates release tests with drakeiso at a tenth of the
fits' step (drakeiso.validation.synth.truth_config), adds 2 % noise and channel offsets, and runs the
diagnosis from the documented model file.  Asserted: the principal accepted finding is
the hidden effect (none: no accepted finding), its held-out gain is positive, and the
extended model's parameters are near the truth.  Two buildings (Solarino, frame3) so
nothing is tuned to one geometry.  The sweep (scripts/diagnose_sweep.py) runs many draws
and the OpenSeesPy source.
"""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from drakeiso.diagnose.core import DiagnoseOptions, Diagnoser
from drakeiso.validation.synth import BUILDINGS, draw_case, write_case

pytestmark = pytest.mark.integration

# effect -> (building, seed, {parameter: relative (or absolute for angles/eccentricity) tolerance},
#            duration of each of the two release tests, s)
FAST = {
    "none": ("frame3", 11, {}, 6.0),
    "superstructure_flexibility": ("solarino", 12, {"lambda_k": 0.10, "lambda_c": 0.35}, 4.0),
    "torsion": ("frame3", 13, {"e_y": 0.20}, 6.0),
    "coulomb_friction": ("solarino", 14, {"u_d0": 0.15}, 4.0),
    "trilinear_hysteresis": ("frame3", 15, {"u_B": 0.25, "f2": 0.08}, 4.0),
    "velocity_dependent_friction": ("solarino", 16, {"slow_to_fast": 0.35, "v_ref": 0.35, "u_d0": 0.2}, 6.0),
    "sensor_orientation": ("frame3", 17, {}, 6.0),
    "large_deformation": ("fps_block", 18, {"R": 0.05}, 4.0),
}


def run_case(effects, building, seed, tmp_path, source="drake", n_tests=2, duration_s=6.0, **options):
    """The fast configuration: two short tests, one round of at most two fitted candidates
    (the sweep and the slow tests run the full one)."""
    case = draw_case(building, effects, seed, n_tests=n_tests, duration_s=duration_s)
    model, data = write_case(case, tmp_path / "case", source)
    opts = dict(max_rounds=1, max_candidates=2, baseline="stripped") | options
    diag = Diagnoser(DiagnoseOptions(**opts), log=None).fit(model, data)
    return case, diag


def check_params(case, diag, tol):
    acc = [f for f in diag.findings if f.accepted]
    params = acc[0].params
    for name, t in tol.items():
        true = case.truth_params[name]
        got = params[name]
        err = abs(got - true) / (abs(true) if name not in ("e_y",) else max(abs(true), 1e-9))
        assert err <= t, f"{name}: identified {got:.5g}, truth {true:.5g} (error {err:.3f} > {t})"


# Measured in the fast configuration (docs/diagnosis.md): every effect is found with the right
# parameters in the default suite (μ(v): ρ 0.2535 vs 0.2543, v_ref −7 %, u_d0 −3 %; its starts
# keep the mean friction, ladder.Extension.keep_mean, and its search runs 40 generations,
# ladder.VELOCITY_SEARCH_GENERATIONS).
# An effect whose case becomes unreliable goes here with a pytest mark and the reason.
SLOW_OR_FAILING = {}
CASES = [pytest.param(e, marks=[pytest.mark.slow] + ([SLOW_OR_FAILING[e]] if SLOW_OR_FAILING[e].name == "xfail" else []))
         if e in SLOW_OR_FAILING else e for e in FAST if e != "sensor_orientation"]
# sensor_orientation runs through the command line: test_cli_finds_sensor_orientation_and_writes_report


@pytest.mark.parametrize("effect", CASES)
def test_hidden_effect_is_found(effect, tmp_path):
    building, seed, tol, duration_s = FAST[effect]
    if not BUILDINGS[building].exists():
        pytest.skip(f"model {BUILDINGS[building]} not present")
    case, diag = run_case([effect], building, seed, tmp_path, duration_s=duration_s)
    acc = [f for f in diag.findings if f.accepted]
    if effect == "none":
        assert not acc, f"false finding on clean data: {[(f.effect, f.gain, f.z) for f in acc]}"
        assert diag.final["nrmse"] < 0.05  # noise 2 % of RMS (+ offsets removed)
        return
    assert acc, f"nothing accepted; findings {[(f.effect, round(f.gain, 3), round(f.z, 1)) for f in diag.findings]}"
    assert acc[0].effect == effect, f"principal {acc[0].effect} instead of {effect}"
    assert acc[0].gain > 0 and acc[0].nrmse_after < acc[0].nrmse_before
    check_params(case, diag, tol)


@pytest.mark.slow
def test_two_hidden_effects(tmp_path):
    case, diag = run_case(["superstructure_flexibility", "coulomb_friction"], "solarino", 21, tmp_path, n_tests=3,
                          duration_s=10.0, max_rounds=3, max_candidates=3)
    acc = {f.effect for f in diag.findings if f.accepted}
    assert {"superstructure_flexibility", "coulomb_friction"} <= acc


def _diagnose_cli(model, data, out):
    return subprocess.run([sys.executable, "-m", "drakeiso.cli", "diagnose", str(model), str(data), "--out", str(out)],
                          capture_output=True, text=True)


def test_bad_dataset_fails_before_fitting(tmp_path):
    """Channels the model does not know, or tests sampled differently: one-line error naming
    the file, exit 2, nothing written."""
    case = draw_case("frame3", ["none"], 1, n_tests=2, duration_s=2.0)
    model, data = write_case(case, tmp_path / "c")
    csvs = sorted((tmp_path / "c").rglob("*.csv"))
    original = csvs[0].read_text()
    lines = original.splitlines()
    csvs[0].write_text("\n".join([lines[0].replace("B1x", "B9x")] + lines[1:]) + "\n")
    p = _diagnose_cli(model, data, tmp_path / "o")
    assert p.returncode == 2, p.stderr
    assert "B9x" in p.stderr and str(csvs[0].name) in p.stderr
    assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
    # the second test at half the sampling rate of the first
    csvs[0].write_text(original)
    lines = csvs[1].read_text().splitlines()
    csvs[1].write_text("\n".join([lines[0]] + lines[1::2]) + "\n")
    p = _diagnose_cli(model, data, tmp_path / "o2")
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert "Hz" in p.stderr and len(p.stderr.strip().splitlines()) == 1 and not (tmp_path / "o2").exists()


def test_cli_finds_sensor_orientation_and_writes_report(tmp_path):
    """The sensor_orientation case of FAST, end to end through the command line (the
    hidden-effect assertions of test_hidden_effect_is_found on diagnosis.json), plus the
    JSON schema, the report and its figures."""
    building, seed, tol, duration_s = FAST["sensor_orientation"]
    case = draw_case(building, ["sensor_orientation"], seed, n_tests=2, duration_s=duration_s)
    model, data = write_case(case, tmp_path / "c")
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "drakeiso.cli", "diagnose", str(model), str(data), "--out", str(out),
                        "--quiet", "--max-rounds", "1", "--max-candidates", "2", "--baseline", "stripped"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    d = json.loads((out / "diagnosis.json").read_text())
    for key in ("model", "nrmse", "params"):
        assert key in d["baseline"] and key in d["final"]
    for f in d["findings"]:
        assert set(f) >= {"effect", "evidence", "extension", "nrmse_before", "nrmse_after", "gain", "accepted"}
    flags = [f["accepted"] for f in d["findings"]]
    assert flags == sorted(flags, reverse=True)  # accepted findings first
    rep = (out / "report.md").read_text()
    for img in ("residual_spectra.png", "fit_release1.png"):
        assert img in rep and (out / img).stat().st_size > 1000
    assert np.isfinite(d["final"]["nrmse"]) and d["final"]["nrmse"] <= d["baseline"]["nrmse"] + 1e-12
    acc = [f for f in d["findings"] if f["accepted"]]
    assert acc and acc[0]["effect"] == "sensor_orientation", [(f["effect"], f["gain"]) for f in d["findings"]]
    assert acc[0]["gain"] > 0 and acc[0]["nrmse_after"] < acc[0]["nrmse_before"]
    assert d["principal_effect"] == "sensor_orientation" and "sensor_orientation" in rep
    (c,) = case.orientation
    phi = acc[0]["params"][f"phi[{c}]"]
    true = math.degrees(case.orientation[c])
    assert abs((phi - true + 180) % 360 - 180) < 15.0

"""Stage 1 on OpenSees-made release tests: the dataset's release time and the
force coordinate of the release amplitudes (drakeiso.identify.params)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from drakeiso.errors import InputError
from drakeiso.identify.params import backbone_acceleration, load_spec, unit_vector, values_of
from drakeiso.io.dataset import Dataset, TestData, load_dataset, write_dataset
from drakeiso.io.model_file import load_model_spec

REPO = Path(__file__).resolve().parents[1]
MODEL = REPO / "models" / "solarino" / "solarino_thm_ccfm.yaml"
SPEC = REPO / "models" / "solarino" / "stage1_params.yaml"


def _held_release(tmp_path, release_time_s=0.5, dt=0.01, n=200):
    t = np.arange(n) * dt
    y = np.where(t < release_time_s - 1e-12, 0.0, np.cos(t - release_time_s))[:, None]
    test = TestData("r1", "release", t, ["01"], y, direction=[1.0, 0.0], initial_displacement_m=0.1,
                    release_time_s=release_time_s)
    return write_dataset(tmp_path / "d.yaml", Dataset("d", [test])), t, y


def test_release_time_trims_the_hold(tmp_path):
    path, t, y = _held_release(tmp_path)
    assert yaml.safe_load(path.read_text())["tests"][0]["release_time_s"] == 0.5
    test = load_dataset(path).tests[0]
    k = 50  # the sample at 0.5 s
    assert test.n_samples == len(t) - k and test.time_s[0] == 0.0 and test.release_time_s == 0.0
    np.testing.assert_allclose(test.time_s, t[k:] - t[k], atol=1e-12)
    np.testing.assert_array_equal(test.accelerations_m_s2, y[k:])
    assert test.accelerations_m_s2[0, 0] == 1.0  # the released state: cos(0)
    kept = load_dataset(path, keep_pre_release=True).tests[0]
    assert kept.n_samples == len(t) and kept.release_time_s == 0.5
    np.testing.assert_array_equal(test.pre_release_m_s2, y[:k])  # the hold, kept beside the record
    again = load_dataset(write_dataset(tmp_path / "again.yaml", Dataset("d", [test])))
    np.testing.assert_array_equal(again.tests[0].pre_release_m_s2, y[:k])  # written back before the release
    np.testing.assert_array_equal(again.tests[0].accelerations_m_s2, y[k:])


@pytest.mark.parametrize("value, problem", [(0.505, "not a sample time"), (5.0, "not a sample time"),
                                            (1.99, "fewer than 2 samples"), (-1.0, ">= 0")])
def test_bad_release_time_is_one_line_naming_file_and_field(tmp_path, value, problem):
    path, _, _ = _held_release(tmp_path)
    raw = yaml.safe_load(path.read_text())
    raw["tests"][0]["release_time_s"] = value
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(InputError) as e:
        load_dataset(path)
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg and "tests[0].release_time_s" in msg and problem in msg


def _force_params(tmp_path):
    spec = yaml.safe_load(SPEC.read_text())
    spec["options"]["release_coordinate"] = "force"
    p = tmp_path / "spec.yaml"
    p.write_text(yaml.safe_dump(spec))
    return load_spec(p, load_model_spec(MODEL), ["a", "b"], {"a": 0.104, "b": 0.06})


def _parallel_law(u, uy, uB, f0, f1, f2):
    """The THM virgin curve per unit mass as the parallel of an elastic spring k2 and two
    elastic–perfectly-plastic ones (k1 − k2 yielding at u_B, k0 − k1 at u_y), m/s²."""
    k0, k1, k2 = ((2 * math.pi * f) ** 2 for f in (f0, f1, f2))
    return k2 * u + (k1 - k2) * min(u, uB) + (k0 - k1) * min(u, uy)


def test_force_coordinate_round_trip_and_backbone(tmp_path):
    params, opts = _force_params(tmp_path)
    assert opts.release_coordinate == "force"
    names = [p.name for p in params]
    v = np.array([0.014, 0.08, 0.54, 0.416, 0.323, 0.0032, 0.104, 0.06])
    np.testing.assert_allclose(values_of(params, unit_vector(params, v)), v, rtol=1e-12)
    for u in (0.005, 0.05, 0.104, 0.19):
        assert math.isclose(backbone_acceleration(u, (0.014, 0.08) + tuple((2 * math.pi * f) ** 2 for f in
                                                                          (0.54, 0.416, 0.323))),
                            _parallel_law(u, 0.014, 0.08, 0.54, 0.416, 0.323), rel_tol=1e-12)
    # a u0 coordinate fixes the release force: lowering f2 at the same coordinates moves a
    # release beyond u_B (0.104 m > 0.08 m) outwards, by exactly what keeps the force
    x = unit_vector(params, v)
    x2 = x.copy()
    j_f2, j_a = names.index("f2"), names.index("u0[a]")
    x2[j_f2] -= 0.1
    v2 = values_of(params, x2)
    assert v2[j_f2] < v[j_f2] and v2[j_a] > v[j_a]
    assert math.isclose(_parallel_law(v2[j_a], *v2[:5]), _parallel_law(v[j_a], *v[:5]), rel_tol=1e-10)


def test_force_coordinate_rejects_a_log_u0(tmp_path):
    spec = yaml.safe_load(SPEC.read_text())
    spec["options"]["release_coordinate"] = "force"
    spec["parameters"][-1]["scale"] = "log"
    p = tmp_path / "spec.yaml"
    p.write_text(yaml.safe_dump(spec))
    with pytest.raises(InputError) as e:
        load_spec(p, load_model_spec(MODEL), ["a"], {"a": 0.1})
    assert "options.release_coordinate" in str(e.value) and "\n" not in str(e.value)


def _released_pair(fs=200.0, n=600):
    """A released signal a(t) = −0.8·cos(2π·0.5·t) (m/s²) from t = 0, and what a recorder
    with a zero-phase 80 Hz anti-alias filter gives of it (the step from rest smoothed)."""
    import scipy.signal

    q = 5  # the recorder filters at 1 kHz and keeps every 5th sample
    t = np.arange(n * q) / (q * fs)
    fine = np.concatenate([np.zeros(200 * q), -0.8 * np.cos(2 * np.pi * 0.5 * t)])
    sos = scipy.signal.butter(4, 80.0, fs=q * fs, output="sos")
    return fine[200 * q::q], scipy.signal.sosfiltfilt(sos, fine)[200 * q::q]


def test_rest_before_release_removes_the_antialias_edge():
    from drakeiso.identify.core import Objective

    sharp, recorded = _released_pair()
    assert abs(recorded[0] / sharp[0] - 0.5) < 0.1  # the smoothed step: about half at the release
    names = {"r": ["01"]}
    odd = Objective({"r": recorded[:, None]}, 200.0, names, lowpass_hz=2.0)
    rest = Objective({"r": recorded[:, None]}, 200.0, names, lowpass_hz=2.0, rest_before_s=2.0)
    j_odd = odd.fit({"r": sharp[:, None]}).objective
    j_rest = rest.fit({"r": sharp[:, None]}).objective
    assert j_odd > 1e-3 and j_rest < 1e-2 * j_odd


def test_release_sample_is_the_midpoint_of_the_anti_aliased_step():
    """The recorder's anti-alias filter samples the release step at about its midpoint;
    reading the simulated first sample as that midpoint removes the half sample of released
    force (impulse ½·a(0)·dt) that the low-passed start otherwise carries; the recorded hold
    before the release leads the measured low-pass exactly as the whole record's low-pass."""
    from drakeiso.identify.core import Objective, lowpass

    sharp, recorded = _released_pair()
    names = {"r": ["01"]}
    instant = Objective({"r": recorded[:, None]}, 200.0, names, lowpass_hz=2.0, rest_before_s=2.0,
                        release_midpoint=False)
    mid = Objective({"r": recorded[:, None]}, 200.0, names, lowpass_hz=2.0, rest_before_s=2.0)
    j_instant = instant.fit({"r": sharp[:, None]}).objective
    j_mid = mid.fit({"r": sharp[:, None]}).objective
    assert j_mid < 0.2 * j_instant  # measured 0.15
    # a hold recorded before the release: the lead is the record's own samples, not zeros
    import scipy.signal

    q, fs = 5, 200.0
    t = np.arange(800 * q) / (q * fs)
    fine = np.concatenate([np.zeros(400 * q), -0.8 * np.cos(2 * np.pi * 0.5 * t)])
    fine = fine + 0.05 * np.sin(2 * np.pi * 0.3 * np.arange(len(fine)) / (q * fs))  # not at rest before
    rec = scipy.signal.sosfiltfilt(scipy.signal.butter(4, 80.0, fs=q * fs, output="sos"), fine)[::q]
    held, after = rec[:400, None], rec[400:, None]
    ob = Objective({"r": after}, fs, names, lowpass_hz=2.0, rest_before_s=2.0, held={"r": held})
    np.testing.assert_allclose(ob.meas["r"], lowpass(rec[:, None], fs, 2.0)[400:], atol=1e-9)


def test_rest_before_release_is_the_filter_matrix():
    from drakeiso.identify.core import Objective

    sharp, recorded = _released_pair(n=300)
    ob = Objective({"r": recorded[:, None]}, 200.0, {"r": ["01"]}, lowpass_hz=2.0, rest_before_s=1.0, skip_s=0.1)
    p = (sharp * 1.1)[:, None]
    F = ob.filter_matrix("r")
    np.testing.assert_allclose(F @ ob.raw_residuals("r", p), ob.residuals("r", p), atol=1e-12)

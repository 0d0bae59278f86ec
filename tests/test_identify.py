"""Identification (issue 3): input checks before any simulation, checkpoint/resume equality,
and recovery of the isolation parameters on synthetic release data."""
from __future__ import annotations

import dataclasses as dc
import json
import os
from pathlib import Path

import numpy as np
import pytest

from drakeiso.errors import InputError
from drakeiso.identify.cli import identify
from drakeiso.identify.stage1 import load_problem_inputs
from drakeiso.io.dataset import Dataset, write_dataset
from drakeiso.io.model_file import load_model
from drakeiso.report import result_to_test
from drakeiso.simulate import Excitation, simulate

os.environ.setdefault("DRAKEISO_QUIET", "1")
REPO = Path(__file__).resolve().parents[1]
SOLARINO = REPO / "models" / "solarino" / "solarino_thm_ccfm.yaml"
TRUTH = {"u_y": 0.014, "f0": 0.540, "u_d0": 0.0032}


def _dataset(tmp_path, tests, rate_hz=50.0, duration=4.0, noise=0.0, seed=0, rigid=True):
    """Synthetic release tests from the Solarino THM+CCFM model (rigid superstructure)."""
    model = dc.replace(load_model(SOLARINO), rigid=rigid)
    rng = np.random.default_rng(seed)
    out = []
    for name, u0 in tests:
        ex = Excitation.release(u0)
        res = simulate(model, ex, duration, 1.0 / rate_hz)
        t = result_to_test(res, ex, name)
        if noise:
            rms = np.sqrt(np.mean(t.accelerations_m_s2 ** 2, axis=0))
            t.accelerations_m_s2 = t.accelerations_m_s2 + noise * rms * rng.standard_normal(t.accelerations_m_s2.shape)
        t.initial_displacement_m = round(u0 * 1.15, 4)  # nominal value, not the truth
        out.append(t)
    path = tmp_path / "data" / "dataset.yaml"
    write_dataset(path, Dataset(name="synthetic", tests=out))
    return path


def _spec(tmp_path, params, **options):
    lines = ["parameters:"] + [f"  - {p}" for p in params]
    opts = {"seed": 3, "superstructure": "rigid", "restarts": 0, **options}
    lines += ["options:"] + [f"  {k}: {v}" for k, v in opts.items()]
    path = tmp_path / "spec.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


P_UY = "{name: u_y, path: isolation.lumped.hysteresis.u_y_m, lower: 0.006, upper: 0.03, scale: log}"
P_F0 = "{name: f0, path: isolation.lumped.hysteresis.f0_Hz, lower: 0.45, upper: 0.7}"
P_UD0 = "{name: u_d0, path: isolation.lumped.friction.u_d0_m, lower: 0.001, upper: 0.008, scale: log}"
P_U0 = "{name: u0, path: test.initial_displacement, lower: 0.05, upper: 0.2, per_test: true}"


@pytest.fixture(scope="module")
def small_data(tmp_path_factory):
    return _dataset(tmp_path_factory.mktemp("ds"), [("t5", 0.113)], duration=4.0)


@pytest.mark.parametrize("param,field", [
    ("{name: a, path: isolation.lumped.hysteresis.u_q_m, lower: 0.1, upper: 0.2}", "parameters[0].path"),
    ("{name: a, path: isolation.lumped.hysteresis.u_y_m, lower: 0.2, upper: 0.1}", "parameters[0].lower"),
    ("{name: a, path: superstructure.lambda_k, lower: -1, upper: 2, scale: log}", "parameters[0].lower"),
])
def test_bad_parameter_spec_fails_before_simulation(tmp_path, small_data, param, field):
    spec = _spec(tmp_path, [param])
    with pytest.raises(InputError) as e:
        load_problem_inputs(SOLARINO, small_data, spec)
    assert field in str(e.value) and str(spec) in str(e.value)


def test_unknown_channel_and_mixed_sampling_fail_before_simulation(tmp_path, small_data):
    spec = _spec(tmp_path, [P_F0])
    csv = next((small_data.parent / "dataset").glob("*.csv"))
    text = csv.read_text().splitlines()
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "dataset").mkdir()
    (bad / "dataset.yaml").write_text(small_data.read_text())
    (bad / "dataset" / csv.name).write_text("\n".join([text[0] + ",ZZ"] + [r + ",0" for r in text[1:]]) + "\n")
    with pytest.raises(InputError) as e:
        load_problem_inputs(SOLARINO, bad / "dataset.yaml", spec)
    assert "ZZ" in str(e.value)
    two = _dataset(tmp_path / "two", [("a", 0.1)], rate_hz=50.0, duration=1.0)
    other = _dataset(tmp_path / "other", [("b", 0.1)], rate_hz=40.0, duration=1.0)
    manifest = two.read_text() + "".join(l + "\n" for l in other.read_text().splitlines()[2:]).replace(
        "file: dataset/", "file: ../../other/data/dataset/")
    two.write_text(manifest)
    with pytest.raises(InputError) as e:
        load_problem_inputs(SOLARINO, two, spec)
    assert "rate" in str(e.value) or "sampl" in str(e.value)


def test_resume_gives_the_same_result_as_an_uninterrupted_run(tmp_path, small_data):
    spec = _spec(tmp_path, [P_F0, P_U0], popsize=4, max_evaluations=12)
    full = identify(SOLARINO, small_data, spec, tmp_path / "full", workers=1, errors=False, plots=False)
    part = identify(SOLARINO, small_data, spec, tmp_path / "part", workers=1, errors=False, plots=False,
                    stop_after_generations=1)
    assert part is None and (tmp_path / "part" / "checkpoint.pkl").exists()
    resumed = identify(SOLARINO, small_data, spec, tmp_path / "part", resume=True, workers=1, errors=False,
                       plots=False)
    assert resumed.evaluations == full.evaluations == 12
    assert resumed.parameters == full.parameters
    assert resumed.objective == full.objective
    saved = json.loads((tmp_path / "part" / "result.json").read_text())
    assert saved["parameters"] == full.parameters


def test_stage1_recovers_isolation_parameters_noise_free(tmp_path):
    data = _dataset(tmp_path, [("t5", 0.113), ("t7", 0.086)], duration=6.0)
    spec = _spec(tmp_path, [P_UY, P_F0, P_UD0, P_U0], popsize=8, max_evaluations=400, sigma0=0.3)
    res = identify(SOLARINO, data, spec, tmp_path / "out", workers=2, plots=False)
    truth = dict(TRUTH, **{"u0[t5]": 0.113, "u0[t7]": 0.086})
    for k, v in truth.items():
        assert res.parameters[k] == pytest.approx(v, rel=0.02), (k, res.parameters)
    assert all(np.isfinite(list(res.standard_errors.values())))

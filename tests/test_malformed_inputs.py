"""The malformed-input suite: every format and command refuses nonsense with one line.

Each case of the table breaks one thing in a valid set of inputs (a copy of the Solarino
model and its stiffness, a small dataset, a parameter spec, a study, an AT2 record) or
passes one bad command-line argument, runs the command line (in-process through
``drakeiso.cli.main``, a few in a subprocess), and asserts: exit status 2, exactly one line
on stderr, the file and the field named, no traceback, and a bounded time.  The valid
inputs themselves are checked to pass, so a case fails only through what it breaks.
"""
from __future__ import annotations

import dataclasses as dc
import glob
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from drakeiso.io.at2 import GroundMotionRecord, write_at2
from drakeiso.io.dataset import Dataset, TestData, write_dataset

REPO = Path(__file__).resolve().parents[1]
MAX_CASE_S = 20.0
"""Longest time a refused input may take, s."""


# --------------------------------------------------------------------------- valid inputs
SPEC = """\
parameters:
  - {name: f0, path: isolation.lumped.hysteresis.f0_Hz, lower: 0.3, upper: 1.0}
  - {name: u0, path: test.initial_displacement, lower: 0.03, upper: 0.2, per_test: true}
options: {seed: 1, sigma0: 0.25}
"""

STUDY = """\
model: ../m/solarino_thm_ccfm.yaml
superstructure: rigid
parameters:
  - {name: u_d0, path: isolation.lumped.friction.u_d0_m, lower: 0.002, upper: 0.005}
random: {n: 2, seed: 1}
ground_motions:
  - {name: rec, file: ../gm/rec.AT2, scales: [1.0]}
duration_s: 1.0
output_dt_s: 0.01
"""

BOUC_WEN = ("hysteresis: {model: THM, u_y_m: 0.014, u_B_m: 0.080, f0_Hz: 0.540, f1_Hz: 0.416, f2_Hz: 0.323}",
            "hysteresis: {model: bouc_wen, k0_N_per_m: 1.6e7, u_y_m: 0.014, alpha: 0.1, "
            "beta: @BETA, gamma: @GAMMA, n: @EXP}")


def _build_valid(root: Path) -> None:
    shutil.copytree(REPO / "models" / "solarino", root / "m")
    shutil.copytree(REPO / "models" / "almazan_example2", root / "a2")
    rng = np.random.default_rng(0)
    t = np.arange(200) / 50.0
    tests = [TestData(name=n, kind="release", time_s=t, channel_names=["01", "02"],
                      accelerations_m_s2=rng.standard_normal((200, 2)), direction=[1.0, 0.0],
                      initial_displacement_m=0.1) for n in ("t1", "t2")]
    write_dataset(root / "d" / "dataset.yaml", Dataset(name="small", tests=tests))
    (root / "p.yaml").write_text(SPEC)
    (root / "gm").mkdir()
    write_at2(root / "gm" / "rec.AT2", GroundMotionRecord("rec", 0.01, 0.05 * np.sin(np.arange(300) * 0.1)))
    (root / "st").mkdir()
    (root / "st" / "study.yaml").write_text(STUDY)


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    root = tmp_path_factory.mktemp("valid")
    _build_valid(root)
    return root


@pytest.fixture
def work(valid, tmp_path):
    root = tmp_path / "w"
    shutil.copytree(valid, root)
    return root


# --------------------------------------------------------------------------- edit helpers
def edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (path, old)
    path.write_text(text.replace(old, new, 1))


def stiffness(root: Path) -> np.ndarray:
    return np.loadtxt(root / "m" / "stiffness.csv", delimiter=",", comments="#")


def write_stiffness(root: Path, K) -> None:
    (root / "m" / "stiffness.csv").write_text("\n".join(",".join(repr(float(v)) for v in r) for r in K) + "\n")


def set_cell(path: Path, line: int, col: int, text: str) -> None:
    """Replace the cell (0-based column) of a CSV line (0-based, header = 0)."""
    lines = path.read_text().splitlines()
    cells = lines[line].split(",")
    cells[col] = text
    lines[line] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


def at2(root: Path, line4: str, values: str) -> None:
    (root / "gm" / "rec.AT2").write_text("PEER NGA STRONG MOTION DATABASE RECORD\nsynthetic\n"
                                         f"ACCELERATION TIME SERIES IN UNITS OF G\n{line4}\n{values}\n")


ALIAS_BOMB = "\n".join(["name: bomb", "a: &a [x, x, x, x, x, x, x, x, x, x]"]
                       + [f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]"
                          for p, c in zip("abcdefgh", "bcdefghi")] + ["tests: *i"]) + "\n"


# --------------------------------------------------------------------------- the table
M = "{root}/m/solarino_thm_ccfm.yaml"
K = "{root}/m/stiffness.csv"
A2 = "{root}/a2/almazan_example2_ldm.yaml"
D = "{root}/d/dataset.yaml"
CSV1 = "{root}/d/dataset/t1.csv"
P = "{root}/p.yaml"
S = "{root}/st/study.yaml"
AT = "{root}/gm/rec.AT2"
MODES = ["modes", M]
SIM = ["simulate", M, "--release", "0.1", "--duration", "1", "--out", "{root}/o"]
SIM_GM = ["simulate", M, "--ground-motion", AT, "--duration", "1", "--out", "{root}/o"]
IDENT = ["identify", M, D, "--params", P, "--out", "{root}/o"]
DIAG = ["diagnose", M, D, "--out", "{root}/o"]
STUDY_DRY = ["study", S, "--out", "{root}/o", "--dry-run"]


def m_edit(old, new):
    return lambda r: edit(r / "m" / "solarino_thm_ccfm.yaml", old, new)


def a2_edit(old, new):
    return lambda r: edit(r / "a2" / "almazan_example2_ldm.yaml", old, new)


def bouc_wen(beta, gamma, n):
    return m_edit(BOUC_WEN[0], BOUC_WEN[1].replace("@BETA", beta).replace("@GAMMA", gamma).replace("@EXP", n))


def k_change(f):
    return lambda r: write_stiffness(r, f(stiffness(r)))


def chain_laplacian(n, k_N_per_m):
    """Free-free stiffness of n masses in a chain of springs k (N/m)."""
    L = np.zeros((n, n))
    for i in range(n - 1):
        L[i:i + 2, i:i + 2] += k_N_per_m * np.array([[1.0, -1.0], [-1.0, 1.0]])
    return L


def k_nan(r):
    K_ = stiffness(r).astype(object)
    K_[2, 3] = "nan"
    (r / "m" / "stiffness.csv").write_text("\n".join(",".join(str(v) for v in row) for row in K_) + "\n")


def k_huge(r):
    K_ = stiffness(r)
    K_[2, 3] = K_[3, 2] = 1e300
    write_stiffness(r, K_)


def d_edit(old, new):
    return lambda r: edit(r / "d" / "dataset.yaml", old, new)


def csv_cell(line, col, text):
    return lambda r: set_cell(r / "d" / "dataset" / "t1.csv", line, col, text)


def p_edit(old, new):
    return lambda r: edit(r / "p.yaml", old, new)


def s_edit(old, new):
    return lambda r: edit(r / "st" / "study.yaml", old, new)


def free_vibration(r):
    text = (r / "d" / "dataset.yaml").read_text()
    head, sep, tail = text.rpartition("- name: t2")
    tail = tail.replace("kind: release", "kind: free_vibration")
    tail = "\n".join(line for line in tail.splitlines() if "direction" not in line
                     and "initial_displacement" not in line) + "\n"
    (r / "d" / "dataset.yaml").write_text(head + sep + tail)


def touch(rel):
    return lambda r: (r / rel).write_text("x\n")


def mkdir(rel):
    return lambda r: (r / rel).mkdir(parents=True, exist_ok=True)


def nothing(r):
    return None


# (case id, mutation of the valid inputs, argv, substrings the one line must contain)
CASES = [
    # ---- model YAML
    ("model_mass_nan", m_edit("mass_kg: 255110.0", "mass_kg: .nan"), MODES, [M, "floors[1].mass_kg", "finite"]),
    ("model_mass_1e300", m_edit("mass_kg: 255110.0", "mass_kg: 1.0e300"), MODES, [M, "floors[1].mass_kg", "implausib"]),
    ("model_mass_negative", m_edit("mass_kg: 255110.0", "mass_kg: -1.0"), MODES, [M, "floors[1].mass_kg"]),
    ("model_inertia_inf", m_edit("rotational_inertia_kg_m2: 28748210.0", "rotational_inertia_kg_m2: .inf"), MODES,
     [M, "floors[0].rotational_inertia_kg_m2"]),
    ("model_elevation_nan", m_edit("elevation_m: 3.2", "elevation_m: .nan"), MODES, [M, "floors[1].elevation_m"]),
    ("model_elevation_huge", m_edit("elevation_m: 3.2", "elevation_m: 1.0e9"), MODES, [M, "floors[1].elevation_m"]),
    ("model_com_inf", m_edit("center_of_mass_m: [0.0, 0.1100]", "center_of_mass_m: [0.0, .inf]"), MODES,
     [M, "floors[1].center_of_mass_m"]),
    ("model_duplicate_floor", m_edit("name: first,", "name: ground,"), MODES, [M, "floors[1].name", "duplicate"]),
    ("model_duplicate_sensor", m_edit('name: "08"', 'name: "01"'), MODES, [M, "sensors[1].name", "duplicate"]),
    ("model_sensor_position_nan", m_edit("position_m: [-12.0, -5.0], direction: [0, 1]",
                                         "position_m: [.nan, -5.0], direction: [0, 1]"), MODES,
     [M, "sensors[1].position_m"]),
    ("model_u_y_negative", m_edit("u_y_m: 0.014", "u_y_m: -0.014"), MODES, [M, "isolation.lumped.hysteresis.u_y_m"]),
    ("model_f0_nan", m_edit("f0_Hz: 0.540", "f0_Hz: .nan"), MODES, [M, "isolation.lumped.hysteresis.f0_Hz"]),
    ("model_f0_huge", m_edit("f0_Hz: 0.540", "f0_Hz: 1.0e6"), MODES, [M, "isolation.lumped.hysteresis.f0_Hz"]),
    ("model_u_d0_inf", m_edit("u_d0_m: 0.0032", "u_d0_m: .inf"), MODES, [M, "isolation.lumped.friction.u_d0_m"]),
    ("model_lambda_k_inf", m_edit("lambda_k: 0.3387", "lambda_k: .inf"), MODES, [M, "superstructure.lambda_k"]),
    ("model_lambda_c_negative", m_edit("lambda_c: 0.0242", "lambda_c: -1.0"), MODES, [M, "superstructure.lambda_c"]),
    ("model_gravity_huge", m_edit("name: solarino-thm-ccfm", "name: solarino-thm-ccfm\ngravity_m_s2: 1.0e6"), MODES,
     [M, "gravity_m_s2"]),
    ("model_bad_dof", m_edit("dofs: [x, rz]", "dofs: [x, q]"), MODES, [M, "superstructure.dofs"]),
    ("model_yaml_syntax", m_edit("floors:", "floors: [\n"), MODES, [M, "YAML"]),
    ("model_alias", m_edit("name: solarino-thm-ccfm", "name: &n solarino-thm-ccfm"), MODES, [M, "anchor"]),
    ("model_is_directory", nothing, ["modes", "{root}/m"], ["{root}/m", "is a directory"]),
    ("model_missing", nothing, ["modes", "{root}/m/none.yaml"], ["{root}/m/none.yaml", "not found"]),
    ("model_bouc_wen_beta", bouc_wen("-0.5", "0.5", "2.0"), MODES, [M, "isolation.lumped.hysteresis.beta"]),
    ("model_bouc_wen_gamma", bouc_wen("0.5", "2.0", "2.0"), MODES, [M, "isolation.lumped.hysteresis.gamma"]),
    ("model_bouc_wen_n", bouc_wen("0.5", "0.5", "0.0"), MODES, [M, "isolation.lumped.hysteresis.n"]),
    ("model_duplicate_bearing", a2_edit("name: I2,", "name: I1,"), ["modes", A2],
     [A2, "isolation.bearings[1].name", "duplicate"]),
    ("model_fps_mu_negative", a2_edit("mu: 0.05", "mu: -0.05"), ["modes", A2], [A2, "isolation.bearings[0].fps.mu"]),
    ("model_slider_friction_negative",
     lambda r: edit(r / "m" / "solarino_bearings.yaml", "friction_force_N: 3923.484456", "friction_force_N: -3923.5"),
     ["modes", "{root}/m/solarino_bearings.yaml"],
     ["{root}/m/solarino_bearings.yaml", "isolation.bearings[0].friction.friction_force_N"]),
    ("model_fps_radius_nan", a2_edit("radius_m: 1.5", "radius_m: .nan"), ["modes", A2],
     [A2, "isolation.bearings[0].fps.radius_m"]),
    # ---- stiffness CSV
    ("stiffness_nan", k_nan, MODES, [K, "row 3, column 4"]),
    ("stiffness_1e300", k_huge, MODES, [K, "superstructure.stiffness_file"]),
    ("stiffness_negative_definite", k_change(lambda k: -k), MODES, [K, "positive semidefinite"]),
    ("stiffness_grounded", k_change(lambda k: k + 0.05 * np.max(np.abs(k)) * np.eye(len(k))), MODES,
     [K, "rigid-body"]),
    ("stiffness_zero", k_change(lambda k: 0 * k), MODES, [K, "not connected"]),
    ("stiffness_mechanism", k_change(lambda k: np.kron(np.diag([1.0, 0.0]), chain_laplacian(5, 1e9))), MODES,
     [K, "mechanism"]),
    ("stiffness_asymmetric", k_change(lambda k: k + np.triu(np.ones_like(k)) * 0.01 * np.max(np.abs(k))), MODES,
     [K, "not symmetric"]),
    ("stiffness_non_square", lambda r: (r / "m" / "stiffness.csv").write_text("1,2,3\n4,5,6\n"), MODES,
     [K, "not square"]),
    ("stiffness_text", lambda r: (r / "m" / "stiffness.csv").write_text("1,x" + "y" * 300 + "\n2,1\n"), MODES,
     [K, "row 1, column 2"]),
    ("stiffness_is_directory", lambda r: ((r / "m" / "stiffness.csv").unlink(), (r / "m" / "stiffness.csv").mkdir()),
     MODES, [M, "is a directory"]),
    # ---- dataset manifest
    ("dataset_outside_relative", d_edit("file: dataset/t1.csv", "file: ../../../../../../../../etc/passwd"), IDENT,
     [D, "tests[0].file", "outside"]),
    ("dataset_outside_absolute", d_edit("file: dataset/t1.csv", "file: /etc/passwd"), IDENT,
     [D, "tests[0].file", "outside"]),
    ("dataset_alias_bomb", lambda r: (r / "d" / "dataset.yaml").write_text(ALIAS_BOMB), IDENT, [D, "anchor"]),
    ("dataset_duplicate_test", d_edit("name: t2", "name: t1"), IDENT, [D, "tests[1].name", "duplicate"]),
    ("dataset_unknown_kind", d_edit("kind: release", "kind: " + "shake" * 40), IDENT, [D, "tests[0].kind"]),
    ("dataset_direction_nan", d_edit("direction: [1.0, 0.0]", "direction: [.nan, 0.0]"), IDENT,
     [D, "tests[0].direction"]),
    ("dataset_u0_inf", d_edit("initial_displacement: 0.1", "initial_displacement: .inf"), IDENT,
     [D, "tests[0].initial_displacement"]),
    ("dataset_u0_huge", d_edit("initial_displacement: 0.1", "initial_displacement: 1.0e6"), IDENT,
     [D, "tests[0].initial_displacement"]),
    ("dataset_u0_tolerance_negative", d_edit("initial_displacement: 0.1",
                                             "initial_displacement: 0.1\n  initial_displacement_tolerance: -0.01"),
     IDENT, [D, "tests[0].initial_displacement_tolerance", "> 0"]),
    ("dataset_u0_tolerance_above_reading", d_edit("initial_displacement: 0.1",
                                                  "initial_displacement: 0.1\n  initial_displacement_tolerance: 0.2"),
     IDENT, [D, "tests[0].initial_displacement_tolerance", "below the reading"]),
    ("dataset_file_is_directory", lambda r: (r / "d" / "dataset" / "t1.csv").unlink()
     or (r / "d" / "dataset" / "t1.csv").mkdir(), IDENT, [D, "tests[0].file", "is a directory"]),
    ("dataset_csv_missing", lambda r: (r / "d" / "dataset" / "t1.csv").unlink(), IDENT, [D, "tests[0].file"]),
    ("dataset_unknown_axis", d_edit("kind: release", "kind: release\n  ground_channels: {w: '01'}"), IDENT,
     [D, "tests[0].ground_channels.w"]),
    ("dataset_manifest_is_directory", nothing, ["identify", M, "{root}/d", "--params", P, "--out", "{root}/o"],
     ["{root}/d", "is a directory"]),
    # ---- dataset CSV
    ("csv_nan", csv_cell(3, 1, "nan"), IDENT, [CSV1, "column '01'", "line 4"]),
    ("csv_text_long", csv_cell(3, 2, "z" * 5000), IDENT, [CSV1, "column '02'", "non-numeric"]),
    ("csv_time_not_increasing", csv_cell(5, 0, "0.0"), IDENT, [CSV1, "time", "not strictly increasing"]),
    ("csv_time_non_uniform", csv_cell(5, 0, "0.081"), IDENT, [CSV1, "time", "non-uniform"]),
    ("csv_duplicate_column", csv_cell(0, 2, "01"), IDENT, [CSV1, "header", "duplicate"]),
    ("csv_unknown_channel", csv_cell(0, 2, "ZZ"), IDENT, [CSV1, "column 'ZZ'"]),
    ("csv_no_time", csv_cell(0, 0, "t"), IDENT, [CSV1, "header"]),
    # ---- AT2 record
    ("at2_dt_nan", lambda r: at2(r, "NPTS= 3, DT= nan SEC", "0.0 0.1 0.0"), SIM_GM, [AT, "DT"]),
    ("at2_dt_huge", lambda r: at2(r, "NPTS= 3, DT= 100.0 SEC", "0.0 0.1 0.0"), SIM_GM, [AT, "DT"]),
    ("at2_npts_mismatch", lambda r: at2(r, "NPTS= 4, DT= 0.01 SEC", "0.0 0.1 0.0"), SIM_GM, [AT, "NPTS"]),
    ("at2_npts_huge", lambda r: at2(r, "NPTS= 1000000000000, DT= 0.01 SEC", "0.0 0.1 0.0"), SIM_GM, [AT, "NPTS"]),
    ("at2_sample_inf", lambda r: at2(r, "NPTS= 3, DT= 0.01 SEC", "0.0 inf 0.0"), SIM_GM, [AT, "acceleration"]),
    ("at2_sample_huge", lambda r: at2(r, "NPTS= 3, DT= 0.01 SEC", "0.0 981.0 0.0"), SIM_GM,
     [AT, "acceleration", "in g"]),
    ("at2_is_directory", lambda r: ((r / "gm" / "rec.AT2").unlink(), (r / "gm" / "rec.AT2").mkdir()), SIM_GM,
     [AT, "is a directory"]),
    # ---- parameter spec
    ("spec_sigma0_negative", p_edit("sigma0: 0.25", "sigma0: -0.1"), IDENT, [P, "options.sigma0"]),
    ("spec_sigma0_nan", p_edit("sigma0: 0.25", "sigma0: .nan"), IDENT, [P, "options.sigma0"]),
    ("spec_lowpass_inf", p_edit("seed: 1", "seed: 1, lowpass_hz: .inf"), IDENT, [P, "options.lowpass_hz"]),
    ("spec_max_evaluations_zero", p_edit("seed: 1", "seed: 1, max_evaluations: 0"), IDENT,
     [P, "options.max_evaluations"]),
    ("spec_bounds_reversed", p_edit("lower: 0.3, upper: 1.0", "lower: 1.0, upper: 0.3"), IDENT,
     [P, "parameters[0].lower"]),
    ("spec_unknown_path", p_edit("hysteresis.f0_Hz", "hysteresis.f9_Hz"), IDENT, [P, "parameters[0].path"]),
    ("spec_duplicate_param", p_edit("name: u0", "name: f0"), IDENT, [P, "parameters[1].name", "duplicate"]),
    ("spec_weight_unknown_channel", p_edit("seed: 1", "seed: 1, weights: {ZZ: 1.0}"), IDENT,
     [P, "options.weights.ZZ", "unknown channel"]),
    ("spec_u0_free_vibration", free_vibration, IDENT, [P, "u0[t2]", "free_vibration"]),
    ("spec_alias", p_edit("options: {seed: 1", "options: {seed: &s 1"), IDENT, [P, "anchor"]),
    # ---- study file
    ("study_random_n_huge", s_edit("n: 2,", "n: 100000000,"), STUDY_DRY, [S, "random.n", "cases"]),
    ("study_duration_inf", s_edit("duration_s: 1.0", "duration_s: .inf"), STUDY_DRY, [S, "duration_s"]),
    ("study_output_dt_tiny", s_edit("output_dt_s: 0.01", "output_dt_s: 1.0e-12"), STUDY_DRY, [S, "output_dt_s"]),
    ("study_scheme_unknown", s_edit("output_dt_s: 0.01", "output_dt_s: 0.01\nintegrator: {scheme: rk99}"),
     STUDY_DRY, [S, "integrator.scheme", "rk99"]),
    ("study_scale_nan", s_edit("scales: [1.0]", "scales: [.nan]"), STUDY_DRY, [S, "ground_motions[0].scales"]),
    ("study_duplicate_axis", s_edit("random:", "  - {name: u_d0, path: isolation.lumped.hysteresis.u_y_m, "
                                    "values: [0.01]}\nrandom:"), STUDY_DRY, [S, "parameters[1].name", "duplicate"]),
    ("study_model_missing", s_edit("../m/solarino_thm_ccfm.yaml", "../m/none.yaml"), STUDY_DRY, [S, "model"]),
    ("study_workers_negative", nothing, STUDY_DRY + ["--workers", "-1"], ["--workers"]),
    # ---- simulate / modes arguments
    ("sim_duration_inf", nothing, SIM[:-4] + ["--duration", "inf", "--out", "{root}/o"], ["--duration"]),
    ("sim_duration_negative", nothing, SIM[:-4] + ["--duration", "-1", "--out", "{root}/o"], ["--duration"]),
    ("sim_release_nan", nothing, ["simulate", M, "--release", "nan", "--duration", "1", "--out", "{root}/o"],
     ["--release", "finite"]),
    ("sim_release_inf", nothing, ["simulate", M, "--release", "inf", "--duration", "1", "--out", "{root}/o"],
     ["--release", "finite"]),
    ("sim_output_rate_huge", nothing, SIM + ["--output-rate", "1e9"], ["--output-rate"]),
    ("sim_output_rate_zero", nothing, SIM + ["--output-rate", "0"], ["--output-rate"]),
    ("sim_memory", nothing, SIM[:-4] + ["--duration", "1e5", "--output-rate", "1000", "--out", "{root}/o"],
     ["--duration/--output-rate", "memory"]),
    ("sim_accuracy_negative", nothing, SIM + ["--accuracy=-1e-6"], ["--accuracy"]),
    ("sim_scale_nan", nothing, SIM_GM + ["--scale", "nan"], ["--scale"]),
    ("sim_integrator_unknown", nothing, SIM + ["--integrator", "rk99"], ["--integrator", "runge_kutta3"]),
    ("sim_out_is_file", touch("o"), SIM, ["--out", "existing file"]),
    ("sim_out_below_file", touch("o"), SIM[:-1] + ["{root}/o/sub"], ["--out"]),
    ("sim_direction_nan", nothing, SIM + ["--direction", "nan,1"], ["--direction"]),
    ("sim_lambda_k_inf", nothing, SIM + ["--lambda-k", "inf"], ["--lambda-k"]),
    ("modes_lambda_k_negative", nothing, MODES + ["--lambda-k", "-1"], ["--lambda-k"]),
    ("modes_lambda_c_nan", nothing, MODES + ["--lambda-c", "nan"], ["--lambda-c"]),
    # ---- identify arguments
    ("identify_workers_negative", nothing, IDENT + ["--workers", "-1"], ["--workers"]),
    ("identify_weights_unknown", nothing, IDENT + ["--weights", "01=1,ZZ=2"], ["--weights.ZZ", "unknown channel"]),
    ("identify_weights_nan", nothing, IDENT + ["--weights", "01=nan"], ["--weights.01"]),
    ("identify_out_is_file", touch("o"), IDENT, ["--out", "existing file"]),
    ("identify_unknown_test", nothing, IDENT + ["--tests", "t9"], [D, "tests"]),
    # ---- diagnose arguments
    ("diagnose_step_negative", nothing, DIAG + ["--step", "-0.005"], ["--step"]),
    ("diagnose_step_nan", nothing, DIAG + ["--step", "nan"], ["--step"]),
    ("diagnose_workers_negative", nothing, DIAG + ["--workers", "-2"], ["--workers"]),
    ("diagnose_max_candidates_zero", nothing, DIAG + ["--max-candidates", "0"], ["--max-candidates"]),
    ("diagnose_out_is_file", touch("o"), DIAG, ["--out", "existing file"]),
]

SUBPROCESS = ("sim_duration_inf", "dataset_alias_bomb", "stiffness_nan")
"""Cases also run as a separate process (a fresh interpreter, ~5 s each to import Drake)."""


def _fill(items, root):
    return [str(a).format(root=root) for a in items]


def _run_in_process(argv, capsys):
    from drakeiso.cli import main

    capsys.readouterr()
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse
        rc = e.code
    out, err = capsys.readouterr()
    return rc, err


def _run_subprocess(argv):
    env = dict(os.environ, DRAKEISO_QUIET="1")
    r = subprocess.run([sys.executable, "-m", "drakeiso.cli", *argv], capture_output=True, text=True,
                       env=env, timeout=120)
    return r.returncode, r.stderr


def test_table_has_at_least_60_cases_over_every_format_and_command():
    ids = [c[0] for c in CASES]
    assert len(ids) == len(set(ids)) and len(ids) >= 60
    for prefix in ("model", "stiffness", "dataset", "csv", "at2", "spec", "study", "sim", "modes", "identify",
                   "diagnose"):
        assert any(i.startswith(prefix + "_") for i in ids), prefix


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_malformed_input_is_one_line_exit_2(case, work, capsys):
    name, mutate, argv, expected = case
    mutate(work)
    argv = _fill(argv, work)
    t0 = time.perf_counter()
    rc, err = _run_in_process(argv, capsys)
    elapsed = time.perf_counter() - t0
    lines = err.strip().splitlines()
    errors = [ln for ln in lines if not ln.startswith("warning: ")]
    assert rc == 2, (rc, err[-2000:])
    assert "Traceback" not in err
    assert len(errors) == 1 and len(lines) <= 2, err[-2000:]
    line = errors[0]
    assert line.startswith("drakeiso: error: "), line
    for s in _fill(expected, work):
        assert s in line, (s, line)
    assert len(line) < 800, len(line)  # short excerpts of the input, never the input
    assert "np.float64" not in line
    assert elapsed < MAX_CASE_S, elapsed


@pytest.mark.integration
@pytest.mark.parametrize("name", SUBPROCESS)
def test_malformed_input_in_a_fresh_process(name, work):
    """The same refusal from ``python -m drakeiso.cli``: exit 2, one line, no traceback."""
    _, mutate, argv, expected = next(c for c in CASES if c[0] == name)
    mutate(work)
    t0 = time.perf_counter()
    rc, err = _run_subprocess(_fill(argv, work))
    assert time.perf_counter() - t0 < MAX_CASE_S + 10
    lines = err.strip().splitlines()
    assert rc == 2 and "Traceback" not in err and len(lines) == 1, err[-2000:]
    assert lines[0].startswith("drakeiso: error: ")
    for s in _fill(expected, work):
        assert s in lines[0], (s, lines[0])


# --------------------------------------------------------------------------- valid inputs pass
def test_the_valid_inputs_of_the_table_pass_every_check(valid, capsys):
    """The unbroken inputs load: the table's refusals come from what each case breaks."""
    from drakeiso.cli import main
    from drakeiso.identify.params import check_release_parameters, check_weights
    from drakeiso.identify.stage1 import load_problem_inputs

    assert main(_fill(MODES, valid)) == 0
    assert main(["modes", str(valid / "a2" / "almazan_example2_ldm.yaml")]) == 0
    assert main(_fill(STUDY_DRY, valid)) == 0
    _, model, ds, params, opts = load_problem_inputs(*_fill([M, D, P], valid))
    check_weights(None, "--weights", {"01": 1.0, "02": 0.5}, set(model.sensor_names()))
    check_release_parameters(P, params, ds)
    for bw in (("0.5", "0.5", "2.0"), ("0.7", "0.3", "1.5"), ("0.5", "-0.5", "1.0")):
        root = valid.parent / f"bw_{'_'.join(bw)}"
        shutil.copytree(valid / "m", root / "m")
        bouc_wen(*bw)(root)
        assert main(_fill(MODES, root)) == 0
    capsys.readouterr()


MODEL_FILES = sorted(p for p in glob.glob(str(REPO / "models" / "**" / "*.yaml"), recursive=True)
                     if "/studies/" not in p and not p.endswith("_params.yaml"))


@pytest.mark.parametrize("path", MODEL_FILES, ids=[Path(p).name for p in MODEL_FILES])
def test_every_bundled_model_loads(path):
    from drakeiso.io.model_file import load_model

    m = load_model(path)
    assert m.floors and m.bearings


def test_readme_example_inputs_load(tmp_path):
    """The README's commands: their model files, the parameter spec and the ground motion."""
    from drakeiso.identify.params import load_spec
    from drakeiso.io.at2 import read_at2
    from drakeiso.io.model_file import load_model, load_model_spec

    for name in ("solarino_thm_ccfm.yaml", "solarino_bhm_lcfm.yaml"):
        load_model(REPO / "models" / "solarino" / name)
    mspec = load_model_spec(REPO / "models" / "solarino" / "solarino_thm_ccfm.yaml")
    params, opts = load_spec(REPO / "models" / "solarino" / "stage1_params.yaml", mspec, ["t1"], {"t1": 0.1})
    assert params
    for at2_path in glob.glob(str(REPO / "models" / "ground_motions" / "*.AT2")):
        assert read_at2(at2_path).n_samples > 1


def test_outside_files_are_read_only_when_allowed(valid, tmp_path):
    """A manifest pointing outside its folder loads with allow_outside_files=True."""
    from drakeiso.errors import InputError
    from drakeiso.io.dataset import load_dataset

    d = tmp_path / "elsewhere"
    d.mkdir()
    text = (valid / "d" / "dataset.yaml").read_text().replace("file: dataset/", f"file: {valid / 'd' / 'dataset'}/")
    (d / "dataset.yaml").write_text(text)
    with pytest.raises(InputError, match="outside"):
        load_dataset(d / "dataset.yaml")
    ds = load_dataset(d / "dataset.yaml", allow_outside_files=True)
    assert [t.name for t in ds.tests] == ["t1", "t2"]

"""Shared fixtures and helpers of the drakeiso test suite."""
from __future__ import annotations

import os
import textwrap
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import SimulatorConfig

from drakeiso.io.model_file import load_model

REPO = Path(__file__).resolve().parents[1]
SOLARINO_DIR = REPO / "models" / "solarino"
SOLARINO_THM_CCFM = SOLARINO_DIR / "solarino_thm_ccfm.yaml"
SOLARINO_BHM_LCFM = SOLARINO_DIR / "solarino_bhm_lcfm.yaml"


def write_model(tmp_path, yaml_text: str, stiffness=None, name: str = "model.yaml"):
    """Write ``yaml_text`` (dedented) to ``tmp_path/name`` and load it.

    ``stiffness``: optional square matrix written as ``stiffness.csv`` next to the YAML
    (the YAML then refers to it as ``stiffness_file: stiffness.csv``)."""
    tmp_path = Path(tmp_path)
    tmp_path.mkdir(parents=True, exist_ok=True)
    if stiffness is not None:
        K = np.atleast_2d(np.asarray(stiffness, float))
        (tmp_path / "stiffness.csv").write_text(
            "\n".join(",".join(repr(float(v)) for v in row) for row in K) + "\n")
    path = tmp_path / name
    path.write_text(textwrap.dedent(yaml_text))
    return load_model(path)


def accurate_config(accuracy: float = 1e-9, max_step_size: float = 0.01) -> SimulatorConfig:
    """Error-controlled RK3 at a tight accuracy, dense output (no forced publishes)."""
    return SimulatorConfig(integration_scheme="runge_kutta3", accuracy=accuracy,
                           max_step_size=max_step_size, use_error_control=True,
                           publish_every_time_step=False)


@pytest.fixture
def model_writer(tmp_path):
    """``model_writer(yaml_text, stiffness=None)`` -> BuildingModel written under tmp_path."""
    def _write(yaml_text, stiffness=None, name="model.yaml"):
        return write_model(tmp_path, yaml_text, stiffness, name)
    return _write


@pytest.fixture(scope="session")
def solarino_thm_ccfm():
    return load_model(SOLARINO_THM_CCFM)


@pytest.fixture(scope="session")
def solarino_bhm_lcfm():
    return load_model(SOLARINO_BHM_LCFM)


# the longest tests, s (measured alone on this machine: the hidden-effect diagnoses)
LONG_TESTS = {"[large_deformation]": 176, "[superstructure_flexibility]": 177, "[coulomb_friction]": 153,
              "test_cli_finds_sensor_orientation": 117, "[trilinear_hysteresis]": 105, "[torsion]": 86, "[none]": 38,
              "[velocity_dependent_friction]": 300}


def _cost_s(item) -> float:
    if item.nodeid.startswith("tests/test_diagnose.py::"):
        for key, cost in LONG_TESTS.items():
            if key in item.nodeid:
                return cost
    return 0.0


def pytest_collection_modifyitems(config, items):
    """Balance ``-n N`` (pytest-xdist's load scheduling): it first hands each worker one
    consecutive chunk of max(2, len(items) // N // 4) tests, then the rest as workers free
    up.  Without help, every long diagnosis test sits in the first worker's chunk (measured:
    886 s wall for 1 235 s CPU on 2 workers).  Here the long tests are dealt to the N
    initial chunks longest first, each to the least loaded chunk, the chunks are topped up
    with the other tests in their collected order (module fixtures stay on one worker) and
    the rest follows unchanged.  No reordering without xdist workers."""
    try:
        n = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "0"))
    except ValueError:
        n = 0
    long_ = sorted((it for it in items if _cost_s(it) > 0), key=_cost_s, reverse=True)
    chunk = max(2, len(items) // max(n, 1) // 4)
    if n < 2 or not long_ or len(long_) > n * chunk:
        return
    rest = [it for it in items if _cost_s(it) == 0]
    bins, load = [[] for _ in range(n)], [0.0] * n
    for it in long_:
        j = min((j for j in range(n) if len(bins[j]) < chunk), key=lambda j: (load[j], j))
        bins[j].append(it)
        load[j] += _cost_s(it)
    ordered = []
    for b in bins:
        fill = chunk - len(b)
        ordered += b + rest[:fill]
        rest = rest[fill:]
    items[:] = ordered + rest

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


def accurate_config(accuracy: float = 1e-9, max_step_size: float = 0.01,
                    scheme: str = "runge_kutta3") -> SimulatorConfig:
    """Error-controlled ``scheme`` (Drake's name; RK3 by default) at a tight accuracy, dense
    output (no forced publishes); max_step_size in s."""
    return SimulatorConfig(integration_scheme=scheme, accuracy=accuracy,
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


def pytest_collection_modifyitems(config, items):
    """Spread the end-to-end tests (marker ``integration``) over the xdist workers.

    ``--dist worksteal`` (pyproject.toml) first gives each of the N workers one contiguous
    share of len(items) // N tests, then lets an idle worker take half of a busy one's
    queue.  Here each share starts with every N-th integration test (dealt in collected
    order), topped up with the other tests in their collected order, so that no worker
    starts with all the long tests and none of them starts last.  No reordering without
    xdist workers."""
    try:
        n = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "0"))
    except ValueError:
        n = 0
    long_ = [it for it in items if it.get_closest_marker("integration") is not None]
    if n < 2 or not long_:
        return
    ids = {id(it) for it in long_}
    rest = [it for it in items if id(it) not in ids]
    share = len(items) // n
    ordered = []
    for w in range(n):
        mine = long_[w::n]
        fill = len(rest) if w == n - 1 else max(share - len(mine), 0)
        ordered += mine + rest[:fill]
        rest = rest[fill:]
    items[:] = ordered + rest


@pytest.fixture(scope="session")
def solarino_bearings():
    """The Solarino building with 12 THM rubber bearings and 13 CCFM sliders at plan positions."""
    return load_model(REPO / "models" / "solarino" / "solarino_bearings.yaml")

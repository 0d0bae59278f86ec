"""Independent-implementation cross-checks of the simulation core (drakeiso.peers).

drakeiso (Drake diagram, error-controlled RK3) against a scipy solve_ivp implementation of
the same equations and against an OpenSeesPy model (Newmark, displacement-controlled push
then release), on the rigid lumped Solarino THM+CCFM release.  Metric: NRMSE =
RMS(a − b)/RMS(b) over all samples and sensor channels of the sensor accelerations.
"""
from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest

from drakeiso.peers import nrmse, opensees_available, opensees_release, scipy_release
from drakeiso.simulate import Excitation, Runner

from conftest import accurate_config

U0 = 0.110  # m (test 6)
T = 2.0  # s simulated (covers the release transient and the first reversal at ~0.9 s)
DT = 0.005


@pytest.fixture(scope="module")
def rigid():
    """Rigid lumped Solarino THM+CCFM with the device split in four quarters
    (torsional_radius_m = 8 m): OpenSees' static displacement-controlled push needs a
    rotational stiffness, which a single device at the centre of mass does not give."""
    from pathlib import Path

    from drakeiso.io.model_file import _load_spec, model_from_spec

    path = Path(__file__).resolve().parents[1] / "models" / "solarino" / "solarino_thm_ccfm.yaml"
    spec = _load_spec(path)
    spec.isolation.lumped.torsional_radius_m = 8.0
    spec.superstructure.model = "rigid"
    for f in spec.floors:  # centres of mass on one vertical line (as the peers assume)
        f.center_of_mass_m = [0.0, 0.0]
    return model_from_spec(spec, path)


@pytest.fixture(scope="module")
def drakeiso_rigid(rigid):
    runner = Runner(rigid, Excitation.release(U0), accurate_config(1e-6))
    res = runner.run(T, DT, energy=False)
    return res, res.base_displacement_m(runner.building.layout)[:, 0]


def test_scipy_peer_agrees_with_drakeiso_rigid_lumped(rigid, drakeiso_rigid):
    res, base = drakeiso_rigid
    s = scipy_release(rigid, U0, T, DT)
    assert s.sensor_accelerations_m_s2.shape == res.sensor_accelerations_m_s2.shape
    # initial acceleration is the push force over the mass, in both codes
    np.testing.assert_allclose(s.sensor_accelerations_m_s2[0], res.sensor_accelerations_m_s2[0], rtol=1e-6, atol=1e-9)
    e = nrmse(s.sensor_accelerations_m_s2, res.sensor_accelerations_m_s2)
    assert e <= 0.01, e
    assert nrmse(s.base_displacement_m[:, 0], base) <= 0.01


def test_opensees_peer_agrees_with_drakeiso_rigid_lumped(rigid, drakeiso_rigid):
    if not opensees_available():
        pytest.skip("openseespy.opensees cannot be imported")
    res, base = drakeiso_rigid
    o = opensees_release(rigid, U0, T, DT)
    assert o.info["push_force_N"] > 0
    e = nrmse(o.sensor_accelerations_m_s2, res.sensor_accelerations_m_s2)
    assert e <= 0.01, e
    assert nrmse(o.base_displacement_m[:, 0], base) <= 0.01

"""The building's centre-of-mass channels (identify.base_motion.centre_of_mass_map): exact for
rigid motion, equal to the mass-weighted floor accelerations of a flexible building, and the
isolation force over the total mass by momentum balance."""
import dataclasses as dc
from pathlib import Path

import numpy as np
import pytest

from drakeiso.errors import InputError
from drakeiso.identify.base_motion import centre_of_mass_map
from drakeiso.identify.stage1 import load_problem_inputs
from drakeiso.io.model_file import Sensor, load_model
from drakeiso.simulate import Excitation, simulate

MODELS = Path(__file__).resolve().parents[1] / "models"
PLAN = ("x", "y", "rz")


def _building_com(model):
    m = np.array([f.mass_kg for f in model.floors])
    return m @ np.array([np.asarray(f.com_m, float)[:2] for f in model.floors]) / m.sum()


def _rigid_readings(model, names, q):
    """Readings of ``names`` for rigid plan motion q = (n, 3) [a_x, a_y, α] at the building's
    centre of mass: a_p = a_G + α ẑ × (p − G), projected on each sensor's direction."""
    G = _building_com(model)
    by = {s.name: s for s in model.sensors}
    cols = []
    for n in names:
        r = by[n].position_m - G
        d = by[n].direction
        cols.append(d[0] * (q[:, 0] - q[:, 2] * r[1]) + d[1] * (q[:, 1] + q[:, 2] * r[0]))
    return np.column_stack(cols)


@pytest.mark.parametrize("path,exclude", [
    ("solarino/solarino_thm_ccfm.yaml", ()),
    ("solarino/solarino_thm_ccfm_s2x.yaml", ("07", "08", "13")),
    ("frame3/frame3.yaml", ()),  # x, y, rz: floors 1-2 have one x sensor (y and rz interpolated)
])
def test_combination_is_exact_for_rigid_motion(path, exclude):
    model = load_model(MODELS / path)
    rng = np.random.default_rng(4)
    q = rng.standard_normal((50, 3)) * [1.0, 0.7, 0.05]
    comps = [c for c in PLAN if c in model.dofs]
    q[:, [i for i, c in enumerate(PLAN) if c not in comps]] = 0.0
    names = [s.name for s in model.sensors]
    out, A = centre_of_mass_map(model, names, exclude=exclude)
    assert out == ["cm_" + c for c in comps]
    assert np.all(A[:, [names.index(c) for c in exclude]] == 0.0)
    combined = _rigid_readings(model, names, q) @ A.T
    np.testing.assert_allclose(combined, q[:, [PLAN.index(c) for c in comps]], atol=1e-12)


@pytest.fixture(scope="module")
def flexible_release():
    """Flexible Solarino building released from 0.11 m, with two extra x sensors on every
    floor (so each floor's plan motion is observed) and one at each floor's centre of mass."""
    model = load_model(MODELS / "solarino" / "solarino_thm_ccfm.yaml")
    extra = []
    for i, f in enumerate(model.floors):
        extra += [Sensor(f"a{i}", i, np.array([12.0, -5.0]), np.array([1.0, 0.0, 0.0])),
                  Sensor(f"b{i}", i, np.array([-12.0, 5.0]), np.array([1.0, 0.0, 0.0])),
                  Sensor(f"g{i}", i, np.asarray(f.com_m, float)[:2].copy(), np.array([1.0, 0.0, 0.0]))]
    wide = dc.replace(model, sensors=list(model.sensors) + extra)
    res = simulate(wide, Excitation.release(0.11), 2.0, output_dt_s=0.005)
    rigid = simulate(model.with_changes(rigid=True), Excitation.release(0.11), 0.05, output_dt_s=0.005)
    return model, wide, res, rigid


def test_flexible_building_combination_is_the_mass_weighted_floor_acceleration(flexible_release):
    model, wide, res, rigid = flexible_release
    names = list(res.sensor_names)
    y = res.sensor_accelerations_m_s2
    m = np.array([f.mass_kg for f in model.floors])
    exact = y[:, [names.index(f"g{i}") for i in range(len(m))]] @ m / m.sum()  # Σ m_f a_f / M
    # every floor observed (two x sensors each, plus the documented ones): exact up to the
    # simulator's finite-rotation sensor kinematics (the map is for small rotations)
    full, A = centre_of_mass_map(wide, names, exclude=[f"g{i}" for i in range(len(m))])
    np.testing.assert_allclose(y @ A[0], exact, atol=1e-6 * np.max(np.abs(exact)))
    # the post-release burst is in each floor's signal, not in the combination: the base slab's
    # first sample is 3.3x the rigid value, the combined one is the rigid value (isolation force
    # F(u0) over the total mass, the same for both models at the release)
    base = y[0, names.index("01")]
    a_rigid = rigid.sensor_accelerations_m_s2[0, list(rigid.sensor_names).index("01")]
    assert abs(base / a_rigid) > 3.0
    assert y[0] @ A[0] == pytest.approx(a_rigid, rel=2e-3)
    # the documented Solarino layout (rotation of floors 1-3 interpolated): close, not exact
    doc = [s.name for s in model.sensors]
    _, Ad = centre_of_mass_map(model, doc, exclude=["07", "08", "13"])
    est = y[:, [names.index(c) for c in doc]] @ Ad[0]
    assert np.sqrt(np.mean((est - exact) ** 2)) < 0.02 * np.std(exact)
    assert est[0] == pytest.approx(a_rigid, rel=2e-3)


def _spec(tmp_path, **options):
    lines = ["parameters:",
             "  - {name: f0, path: isolation.lumped.hysteresis.f0_Hz, lower: 0.45, upper: 0.7}",
             "options:", "  superstructure: rigid"] + [f"  {k}: {v}" for k, v in options.items()]
    path = tmp_path / "spec.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("options,problem", [
    (dict(channels="floors"), "must be sensors or centre_of_mass"),
    # the x sensors of the base and roof left out: no floor's sensors determine x and rz
    (dict(channels="centre_of_mass", weights='{"01": 0, "06": 0, "05": 0, "12": 0}'), "no floor"),
])
def test_bad_channels_option_fails_before_simulation(tmp_path, options, problem):
    from drakeiso.io.dataset import Dataset, TestData, write_dataset

    model = load_model(MODELS / "solarino" / "solarino_thm_ccfm.yaml")
    t = np.arange(0, 0.5, 0.005)
    names = model.sensor_names()
    data = write_dataset(tmp_path / "ds.yaml", Dataset("d", [TestData(
        "t", "release", t, names, np.zeros((len(t), len(names))), direction=[1.0, 0.0],
        initial_displacement_m=0.1)]))
    spec = _spec(tmp_path, **options)
    with pytest.raises(InputError) as e:
        load_problem_inputs(MODELS / "solarino" / "solarino_thm_ccfm.yaml", data, spec)
    assert "options.channels" in str(e.value) and problem in str(e.value) and str(spec) in str(e.value)

"""Parameter paths of identification specs (drakeiso.identify.params.apply_paths): tied,
factor, offset and bearing-group paths set the right fields, keep the documented ratios,
are checked when the spec is loaded, and identify a per-bearing model.

Model: one rigid floor (mass M = 1e5 kg, polar inertia 2e6 kg·m², plan DOFs x, y, rz) on
two THM rubber bearings of different documented stiffness (R0: k0 = 1e6 N/m, R1: 2e6 N/m,
k1 = 0.5·k0, k2 = 0.25·k0) and two CCFM sliders (F0 = 2e3 and 3e3 N), written in tmp_path.
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from drakeiso.errors import InputError
from drakeiso.identify.params import Parameter, apply_paths, expand_path, get_path
from drakeiso.identify.stage1 import DiagramProblem, load_problem_inputs
from drakeiso.io.dataset import Dataset, TestData, write_dataset
from drakeiso.io.model_file import load_model_spec, model_from_spec
from drakeiso.newmark import NewmarkConfig
from drakeiso.simulate import Excitation, simulate

os.environ.setdefault("DRAKEISO_QUIET", "1")
MASS_KG = 1.0e5
K0_N_PER_M = (1.0e6, 2.0e6)
F0_N = (2.0e3, 3.0e3)
U0_M = 0.08
DURATION_S = 4.0
RATE_HZ = 100.0


def _model(tmp_path, name="tiny", k_factor=1.0, f_factor=1.0, rubber_group="rubber"):
    g = f"group: {rubber_group}, " if rubber_group else ""
    rubber = [f"    - {{name: R{i}, position_m: [{x}, 0.0], {g}hysteresis: {{model: THM, "
              f"k0_N_per_m: {k_factor * k!r}, k1_N_per_m: {0.5 * k_factor * k!r}, "
              f"k2_N_per_m: {0.25 * k_factor * k!r}, u_y_m: 0.01, u_B_m: 0.05}}}}"
              for i, (x, k) in enumerate(zip((-4.0, 4.0), K0_N_PER_M))]
    sliders = [f"    - {{name: S{i}, position_m: [0.0, {y}], friction: {{model: CCFM, "
               f"friction_force_N: {f_factor * f!r}}}}}" for i, (y, f) in enumerate(zip((-3.0, 3.0), F0_N))]
    text = (f"name: {name}\nfloors:\n  - {{name: base, mass_kg: {MASS_KG!r}, rotational_inertia_kg_m2: 2.0e6}}\n"
            "superstructure: {model: rigid, dofs: [x, y, rz]}\nisolation:\n  bearings:\n"
            + "\n".join(rubber + sliders) + "\n"
            "sensors:\n  - {name: C, floor: base, position_m: [0.0, 0.0], direction: [1, 0]}\n")
    p = tmp_path / f"{name}.yaml"
    p.write_text(text)
    return p


def _param(path, lower=0.5, upper=2.0):
    return Parameter("p", path, lower, upper, False, None, 1.0)


def _spec_file(tmp_path, params, **options):
    lines = ["parameters:"] + [f"  - {p}" for p in params]
    if options:
        lines += ["options:"] + [f"  {k}: {v}" for k, v in options.items()]
    path = tmp_path / "spec.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _dataset(tmp_path, model_path):
    """One release along x from ``model_path``, Newmark at 0.1 ms, sampled at RATE_HZ."""
    spec = load_model_spec(model_path)
    res = simulate(model_from_spec(spec, model_path), Excitation.release(U0_M, (1.0, 0.0)), DURATION_S,
                   output_dt_s=1.0 / RATE_HZ, config=NewmarkConfig(time_step_s=1e-4))
    t = TestData("r1", "release", res.time_s, res.sensor_names, res.sensor_accelerations_m_s2.copy(),
                 direction=[1.0, 0.0], initial_displacement_m=round(1.1 * U0_M, 4))  # nominal, not the truth
    return write_dataset(tmp_path / "data" / "dataset.yaml", Dataset("tiny", [t]))


def test_factor_on_all_bearings_keeps_the_documented_ratios(tmp_path):
    spec = load_model_spec(_model(tmp_path))
    out = apply_paths(spec, [_param("*isolation.bearings[*].hysteresis.k0_N_per_m")], [1.3])
    k0 = [b.hysteresis.k0_N_per_m for b in out.isolation.bearings if b.hysteresis is not None]
    assert k0 == pytest.approx([1.3 * k for k in K0_N_PER_M], rel=1e-15)
    assert k0[1] / k0[0] == pytest.approx(K0_N_PER_M[1] / K0_N_PER_M[0], rel=1e-15)
    # the sliders, the other stiffnesses and the input spec are untouched
    assert [b.hysteresis.k1_N_per_m for b in out.isolation.bearings[:2]] == [0.5 * k for k in K0_N_PER_M]
    assert [b.hysteresis.k0_N_per_m for b in spec.isolation.bearings[:2]] == list(K0_N_PER_M)
    assert all(b.hysteresis is None for b in out.isolation.bearings[2:])


def test_tied_factor_over_three_fields_scales_the_whole_backbone(tmp_path):
    spec = load_model_spec(_model(tmp_path))
    path = ("*isolation.bearings[group=rubber].hysteresis.k0_N_per_m;isolation.bearings[group=rubber]."
            "hysteresis.k1_N_per_m;isolation.bearings[group=rubber].hysteresis.k2_N_per_m")
    m = model_from_spec(apply_paths(spec, [_param(path)], [0.8]), tmp_path / "tiny.yaml")
    for b, k in zip(m.bearings[:2], K0_N_PER_M):
        assert (b.hysteresis.k0, b.hysteresis.k1, b.hysteresis.k2) == pytest.approx((0.8 * k, 0.4 * k, 0.2 * k))
        assert b.hysteresis.u_y == 0.01  # displacements are not scaled


def test_value_and_offset_paths_on_groups(tmp_path):
    spec = load_model_spec(_model(tmp_path, rubber_group=""))  # default group names
    out = apply_paths(spec, [_param("isolation.bearings[group=hysteresis:THM].hysteresis.u_y_m", 0.001, 0.1),
                             _param("+isolation.bearings[group=friction].position_m[0]", -1, 1)], [0.02, 0.5])
    assert [b.hysteresis.u_y_m for b in out.isolation.bearings[:2]] == [0.02, 0.02]
    assert [b.position_m[0] for b in out.isolation.bearings] == [-4.0, 4.0, 0.5, 0.5]


def test_factors_on_one_field_compound_and_diagnosis_shares_the_code(tmp_path):
    from drakeiso.diagnose import problem

    assert problem.apply_paths is apply_paths
    spec = load_model_spec(_model(tmp_path))
    p = "*isolation.bearings[group=friction].friction.friction_force_N"
    out = apply_paths(spec, [_param(p), _param(p)], [2.0, 1.5])
    assert [b.friction.friction_force_N for b in out.isolation.bearings[2:]] == pytest.approx([3.0 * f for f in F0_N])


def test_weighted_factor_path_multiplies_each_field_by_its_own_factor(tmp_path):
    """``~a@w1;b@w2`` with value v: a ← a·(1 + v·w1), b ← b·(1 + v·w2); a part without a
    weight is a one-line ValueError."""
    from drakeiso.identify.params import model_fields

    spec = load_model_spec(_model(tmp_path))
    path = "~isolation.bearings[0].hysteresis.k0_N_per_m@0.25;isolation.bearings[1].hysteresis.k0_N_per_m@-0.125"
    out = apply_paths(spec, [_param(path, -2.0, 2.0)], [0.4])
    assert [b.hysteresis.k0_N_per_m for b in out.isolation.bearings[:2]] == pytest.approx(
        [K0_N_PER_M[0] * 1.1, K0_N_PER_M[1] * 0.95], rel=1e-15)
    assert [b.hysteresis.k0_N_per_m for b in spec.isolation.bearings[:2]] == list(K0_N_PER_M)
    assert model_fields(spec, path)[0] == "~"
    with pytest.raises(ValueError, match="needs '@weight'"):
        model_fields(spec, "~isolation.bearings[0].hysteresis.k0_N_per_m")
    from drakeiso.identify.params import load_spec

    params, _ = load_spec(_spec_file(tmp_path, [f"{{name: t, path: '{path}', lower: -2, upper: 2}}"]), spec, [], {})
    assert params[0].initial == 0.0  # the default start of a tilt is no tilt


def test_proportional_path_sets_the_first_field_and_carries_the_others(tmp_path):
    """``^a;b;c`` with value v: a ← v, b and c ← b·v/a₀ and c·v/a₀ (a₀: a's documented
    value), so they keep their documented proportion to a; a factor on b applied in the
    same candidate compounds with it; the default start is a₀."""
    from drakeiso.identify.params import load_spec

    spec = load_model_spec(_model(tmp_path))
    f = [f"isolation.bearings[{i}].friction.friction_force_N" for i in (2, 3)]
    path = "^" + ";".join(f)
    out = apply_paths(spec, [_param(path, 100.0, 1e4)], [5.0e3])
    assert [b.friction.friction_force_N for b in out.isolation.bearings[2:]] == pytest.approx(
        [5.0e3, 5.0e3 * F0_N[1] / F0_N[0]], rel=1e-15)
    out = apply_paths(spec, [_param(path, 100.0, 1e4), _param("*" + f[1])], [5.0e3, 2.0])
    assert out.isolation.bearings[3].friction.friction_force_N == pytest.approx(2 * 5.0e3 * F0_N[1] / F0_N[0])
    assert [b.friction.friction_force_N for b in spec.isolation.bearings[2:]] == list(F0_N)
    params, _ = load_spec(_spec_file(tmp_path, [f"{{name: F, path: '{path}', lower: 100, upper: 10000}}"]), spec, [], {})
    assert params[0].initial == F0_N[0]


def test_star_expands_to_the_bearings_that_have_the_field(tmp_path):
    spec = load_model_spec(_model(tmp_path))
    got = expand_path(spec, "isolation.bearings[*].friction.friction_force_N")
    assert got == ["isolation.bearings[2].friction.friction_force_N", "isolation.bearings[3].friction.friction_force_N"]
    assert [get_path(spec, g) for g in got] == list(F0_N)


@pytest.mark.parametrize("param,field,words", [
    ("{name: a, path: 'isolation.bearings[group=steel].hysteresis.k0_N_per_m', lower: 0.5, upper: 2}",
     "parameters[0].path", "unknown bearing group 'steel' (groups: rubber, friction)"),
    ("{name: a, path: 'isolation.bearings[group=friction].hysteresis.k0_N_per_m', lower: 0.5, upper: 2}",
     "parameters[0].path", "bearing 'S0' of group 'friction' has no 'hysteresis.k0_N_per_m'"),
    ("{name: a, path: '*isolation.bearings[*].hysteresis.k0_N_per_m', lower: 0, upper: 2}",
     "parameters[0].lower", "lower > 0"),
    ("{name: a, path: '*isolation.bearings[*].friction.slope_N_per_m', lower: 0.5, upper: 2}",
     "parameters[0].path", "documents it as 0"),
    ("{name: a, path: 'isolation.bearings[*].hysteresis.k9_N_per_m', lower: 0.5, upper: 2}",
     "parameters[0].path", "k9_N_per_m"),
    ("{name: a, path: 'isolation.bearings[*].hysteresis.model', lower: 0.5, upper: 2}",
     "parameters[0].path", "is not a number"),
    ("{name: a, path: 'floors[group=rubber].mass_kg', lower: 0.5, upper: 2}",
     "parameters[0].path", "only a list of bearings has groups"),
    ("{name: a, path: '*isolation.bearings[*].hysteresis.k0_N_per_m;', lower: 0.5, upper: 2}",
     "parameters[0].path", "empty path"),
    ("{name: a, path: '^isolation.bearings[*].friction.friction_force_N', lower: -5, upper: 2}",
     "parameters[0].lower", "needs bounds of the sign"),
    ("{name: a, path: '^isolation.bearings[*].friction.slope_N_per_m', lower: 0.5, upper: 2}",
     "parameters[0].lower", "(documented 0.0)"),
])
def test_bad_paths_fail_at_load_with_file_and_field(tmp_path, param, field, words):
    model = _model(tmp_path)
    spec = _spec_file(tmp_path, [param])
    data = tmp_path / "data" / "dataset.yaml"
    t = np.arange(0.0, 1.0 + 1e-9, 0.01)
    write_dataset(data, Dataset("d", [TestData("r1", "release", t, ["C"], np.zeros((len(t), 1)),
                                               direction=[1.0, 0.0], initial_displacement_m=U0_M)]))
    with pytest.raises(InputError) as e:
        load_problem_inputs(model, data, spec)
    msg = str(e.value)
    assert str(spec) in msg and field in msg and words in msg and "\n" not in msg


def test_model_for_writes_factor_paths_into_the_diagram_model(tmp_path):
    model = _model(tmp_path)
    data = _dataset(tmp_path, model)
    spec = _spec_file(tmp_path, ["{name: s_k, path: '*isolation.bearings[*].hysteresis.k0_N_per_m', "
                                 "lower: 0.5, upper: 2.0, scale: log}"])
    prob = DiagramProblem(model, data, spec)
    assert prob.params[0].initial == 1.0  # a factor starts at 1
    m = prob.model_for([1.25])
    assert [b.hysteresis.k0 for b in m.bearings[:2]] == pytest.approx([1.25 * k for k in K0_N_PER_M])


@pytest.mark.integration
def test_identification_recovers_bearing_factors_from_the_documented_start(tmp_path):
    """Data from a model whose rubber bearings are 20 % stiffer (k0, k1, k2) and whose
    sliders have 30 % less friction than the documented model the fit starts from (factors
    1); the fit (CMA-ES then Levenberg–Marquardt, Newmark at 1 ms; data at 0.1 ms) must find
    both factors within 1 %, and the release amplitude within 1 %."""
    from drakeiso.identify.cli import identify

    truth_model = _model(tmp_path, "truth", k_factor=1.2, f_factor=0.7)
    data = _dataset(tmp_path, truth_model)
    model = _model(tmp_path, "documented")
    k = "*" + ";".join(f"isolation.bearings[*].hysteresis.k{i}_N_per_m" for i in range(3))
    spec = _spec_file(tmp_path, [
        f"{{name: s_k, path: '{k}', lower: 0.5, upper: 2.0, scale: log}}",
        "{name: s_F, path: '*isolation.bearings[group=friction].friction.friction_force_N', "
        "lower: 0.3, upper: 3.0, scale: log}",
        "{name: u0, path: test.initial_displacement, lower: 0.04, upper: 0.16, per_test: true}"],
        seed=2, restarts=0, popsize=8, max_evaluations=64, tol_x=0.01, polish_iterations=15,
        polish_tol=1.0e-9, step_s=0.01, scheme="newmark", newmark_step_s=0.001)
    res = identify(model, data, spec, tmp_path / "out", workers=1, plots=False, errors=False)
    assert res.parameters["s_k"] == pytest.approx(1.2, rel=0.01)
    assert res.parameters["s_F"] == pytest.approx(0.7, rel=0.01)
    assert res.parameters["u0[r1]"] == pytest.approx(U0_M, rel=0.01)
    assert math.isfinite(res.objective)

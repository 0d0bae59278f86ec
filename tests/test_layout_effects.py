"""The diagnosis effects on models written bearing by bearing (isolation.bearings): frictionless
sliders, bearing groups, per-group friction and hysteresis coordinates, and a torsion
coordinate that moves the layout's centre of stiffness.

All models are one rigid floor (mass M = 1e5 kg, polar inertia J = 2e6 kg·m², plan DOFs
x, y, rz) on four elastic rubber bearings at (±6, ±4) m (BHM with u_y = 0.5 m, so a 5 cm
release stays on the k0 branch), written in tmp_path; the end-to-end cases use the
Solarino bearing layout.
"""
from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import SimulatorConfig

from drakeiso.diagnose.ladder import EXTENSIONS, Context, baseline
from drakeiso.diagnose.problem import FitProblem, apply_paths
from drakeiso.errors import InputError
from drakeiso.io.dataset import Dataset, TestData
from drakeiso.io.model_file import (FrictionSpec, bearing_groups, group_bearings, load_model, load_model_spec,
                                    model_from_spec, resolve_friction)
from drakeiso.simulate import Excitation, simulate

MASS_KG = 1.0e5
INERTIA_KG_M2 = 2.0e6
K0_N_PER_M = 1.0e6  # per rubber bearing
U0_M = 0.05
STEP_S = 2.0e-3
FIXED = SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=STEP_S, use_error_control=False,
                        publish_every_time_step=False)
RUBBER = [(-6.0, -4.0), (6.0, -4.0), (-6.0, 4.0), (6.0, 4.0)]
SENSORS = """\
sensors:
  - {name: C, floor: base, position_m: [0.0, 0.0], direction: [1, 0]}
  - {name: N, floor: base, position_m: [0.0, 5.0], direction: [1, 0]}
  - {name: S, floor: base, position_m: [0.0, -5.0], direction: [1, 0]}
"""


def _rubber(k0=K0_N_PER_M, group=""):
    g = f", group: {group}" if group else ""
    return [f"    - {{name: R{i}, position_m: [{x}, {y}], hysteresis: {{model: BHM, k0_N_per_m: {k0!r}, "
            f"k1_N_per_m: {0.5 * k0!r}, u_y_m: 0.5}}{g}}}" for i, (x, y) in enumerate(RUBBER)]


def _write(tmp_path, name, bearing_lines=None, lumped=None):
    iso = ("  lumped:\n" + lumped) if lumped else "  bearings:\n" + "\n".join(bearing_lines) + "\n"
    text = (f"name: {name}\nfloors:\n  - {{name: base, mass_kg: {MASS_KG!r}, rotational_inertia_kg_m2: "
            f"{INERTIA_KG_M2!r}}}\nsuperstructure: {{model: rigid, dofs: [x, y, rz]}}\nisolation:\n{iso}{SENSORS}")
    p = tmp_path / f"{name}.yaml"
    p.write_text(text)
    return p


def _release(model, duration_s=1.5):
    return simulate(model, Excitation.release(U0_M, (1.0, 0.0)), duration_s, output_dt_s=0.01,
                    config=FIXED).sensor_accelerations_m_s2


def _dataset(channels, duration_s=1.0):
    t = np.arange(0.0, duration_s + 1e-9, 0.01)
    return Dataset("layout", [TestData("r1", "release", t, list(channels), np.zeros((len(t), len(channels))),
                                       np.array([1.0, 0.0]), U0_M)])


def _context(path, **kw):
    return Context.of(load_model_spec(path), _dataset(["C", "N", "S"]), path, **kw)


# ---------------------------------------------------------------------------------------
def test_frictionless_slider_is_writable_and_adds_no_force(tmp_path):
    """A slider documented frictionless (``model: none``, or CCFM with 0 N) carries no force:
    the release equals the rubber-only model's to round-off (fixed step), and that response
    is the undamped oscillator's a(0) = −4·k0·u0/M."""
    sliders = ["    - {name: S0, position_m: [0.0, 0.0], friction: {model: none}}",
               "    - {name: S1, position_m: [3.0, 1.0], friction: {model: CCFM, friction_force_N: 0}}"]
    with_sliders = load_model(_write(tmp_path, "sliders", _rubber() + sliders))
    assert [b.friction.F0_N for b in with_sliders.bearings[4:]] == [0.0, 0.0]
    plain = load_model(_write(tmp_path, "plain", _rubber()))
    a, b = _release(with_sliders, 1.0), _release(plain, 1.0)
    assert np.all(np.isfinite(a))
    assert np.isclose(b[0, 0], -4 * K0_N_PER_M * U0_M / MASS_KG, rtol=1e-6)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.max(np.abs(b)))


def test_groups_default_to_the_law_and_unknown_groups_are_refused(tmp_path):
    """Bearings group by their ``group`` or, without one, by law; an effect naming an unknown
    group, a negative slider friction or a force on a frictionless slider is one InputError
    naming the file, the field and (for a bearing) its name."""
    sliders = ["    - {name: SA, position_m: [0.0, 0.0], friction: {model: CCFM, friction_force_N: 100.0}}",
               "    - {name: SB, position_m: [1.0, 0.0], friction: {model: CCFM, friction_force_N: 100.0}, "
               "group: east}"]
    path = _write(tmp_path, "groups", _rubber() + sliders)
    spec = load_model_spec(path)
    assert bearing_groups(spec) == {"hysteresis:BHM": [0, 1, 2, 3], "friction": [4], "east": [5]}
    assert bearing_groups(load_model(path)) == bearing_groups(spec)
    assert group_bearings(spec, "east", path, "f") == [5]
    with pytest.raises(InputError) as e:
        _context(path, effect_groups={"coulomb_friction": ["friction", "west"]})
    assert str(path) in str(e.value) and "effect_groups.coulomb_friction[1]" in str(e.value)
    assert "'west'" in str(e.value) and "east" in str(e.value) and "\n" not in str(e.value)

    bad = _write(tmp_path, "negative", _rubber() + [sliders[0], sliders[1].replace("100.0", "-5.0")])
    with pytest.raises(InputError) as e:
        load_model(bad)
    msg = str(e.value)
    assert str(bad) in msg and "isolation.bearings[5].friction.friction_force_N" in msg and "'SB'" in msg
    assert "\n" not in msg
    forced = _write(tmp_path, "forced", _rubber() + [
        "    - {name: SN, position_m: [0.0, 0.0], friction: {model: none, friction_force_N: 10.0}}"])
    with pytest.raises(InputError, match=r"isolation\.bearings\[4\]\.friction\.friction_force_N: bearing 'SN'"):
        load_model(forced)


def _per_group_layout(tmp_path):
    """Rubber plus two slider groups, each symmetric about the centre of mass (no torque in
    a translation): A at (±5, 0) m with 5 kN each, B at (0, ±3) m with 10 kN each."""
    sliders = [f"    - {{name: {n}, position_m: [{x}, {y}], friction: {{model: CCFM, friction_force_N: {F}}}, "
               f"group: {g}}}" for n, x, y, F, g in (("A1", 5.0, 0.0, 5000.0, "A"), ("A2", -5.0, 0.0, 5000.0, "A"),
                                                    ("B1", 0.0, 3.0, 10000.0, "B"), ("B2", 0.0, -3.0, 10000.0, "B"))]
    return _write(tmp_path, "layout", _rubber() + sliders)


@pytest.mark.integration
def test_per_group_friction_scale_equals_the_lumped_sum(tmp_path):
    """coulomb_friction on a layout: one scale per slider group on the documented forces.
    With s_A = 2, s_B = 0.75 the sliders carry 2·2·5 + 2·0.75·10 = 35 kN; in a rigid
    translation they act as ONE lumped slider of 35 kN on the lumped k = 4·k0 (every
    slider's stick stiffness is 1e3·F0/0.1 m, so all yield at the same 0.1 mm and their sum
    is one elastic–plastic element of 35 kN / 0.1 mm): the sensor accelerations agree to
    round-off, and a scale off by 10 % is far from them."""
    path = _per_group_layout(tmp_path)
    ctx = _context(path)
    rung = EXTENSIONS["coulomb_friction"].extend(baseline(ctx.file_spec, ctx, "stripped"), ctx)
    names = [p.name for p in rung.params]
    assert {"friction_scale[A]", "friction_scale[B]"} <= set(names)

    def layout(sA, sB):
        v = rung.values.copy()
        v[names.index("friction_scale[A]")], v[names.index("friction_scale[B]")] = sA, sB
        m = model_from_spec(apply_paths(rung.spec, rung.params, v), path)
        return m, _release(m, 2.0)
    m, a = layout(2.0, 0.75)
    F = {b.name: b.friction.F0_N for b in m.bearings if b.friction is not None}
    assert F == pytest.approx({"A1": 10000.0, "A2": 10000.0, "B1": 7500.0, "B2": 7500.0}, rel=1e-12)
    total = sum(F.values())
    lumped = load_model(_write(tmp_path, "lumped", lumped=(
        f"    hysteresis: {{model: BHM, k0_N_per_m: {4 * K0_N_PER_M!r}, k1_N_per_m: {2 * K0_N_PER_M!r}, u_y_m: 0.5}}\n"
        f"    friction: {{model: CCFM, friction_force_N: {total!r}, stick_stiffness_N_per_m: {total / 1e-4!r}}}\n")))
    b = _release(lumped, 2.0)
    scale = np.max(np.abs(b))
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * scale)
    # the friction shows: the 35 kN slider stops the release within 2 s (4F/k = 35 mm a cycle)
    _, off = layout(2.2, 0.75)
    assert np.max(np.abs(off - b)) > 0.01 * scale


def test_coulomb_starts_span_low_friction_sliders(tmp_path):
    """The Coulomb candidate of sliders documented frictionless starts at friction
    displacements (total slider force over the rubber's total k0) of 1 mm to 12 mm, the
    range of low-friction sliders under rubber (the Solarino layout's truth in the sweep:
    13 sliders at 14.7 kN over Σk0 = 15.7 MN/m, 12 mm), each with the stick stiffness that
    follows the force."""
    lines = _rubber() + [f"    - {{name: S{i}, position_m: [0.0, {y}], friction: {{model: none}}}}"
                         for i, y in enumerate((1.0, -1.0))]
    path = _write(tmp_path, "sliders", lines)
    ctx = _context(path)
    rung = EXTENSIONS["coulomb_friction"].extend(baseline(ctx.file_spec, ctx), ctx)
    names = [p.name for p in rung.params]
    starts = EXTENSIONS["coulomb_friction"].starts(rung, [rung.values], ctx)
    u_d = sorted(2 * v[names.index("F_slider")] / (4 * K0_N_PER_M) for v in starts)
    assert u_d[0] == pytest.approx(1e-3, rel=0.02) and u_d[-1] == pytest.approx(12e-3, rel=0.02)
    assert np.all(np.diff(u_d) > 0)
    for v in (starts[0], starts[-1]):
        by = {b.name: b for b in model_from_spec(apply_paths(rung.spec, rung.params, v), path).bearings}
        F = v[names.index("F_slider")]
        default = resolve_friction(path, "f", FrictionSpec(model="CCFM", friction_force_N=F), None).k_stick_N_per_m
        assert by["S0"].friction.F0_N == pytest.approx(F, rel=1e-12)
        assert by["S0"].friction.k_stick_N_per_m == pytest.approx(default * v[names.index("k_stick_scale")], rel=1e-9)


def test_frictionless_sliders_get_a_force_and_rubber_groups_keep_their_ratios(tmp_path):
    """A slider group documented frictionless gets one force per slider (equal over the
    group), with a stick stiffness that follows it as the model's default does (the law
    resolved from the same force with no stick stiffness given; a ``k_stick_scale``
    multiplies that) and a shift of its centre of friction; the baseline scales each rubber group's documented k0 and k1; trilinear_hysteresis
    gives each rubber group one u_B and one k2/k1, each bearing keeping its own k1
    (k2 = ratio·k1, also under a k1 scale)."""
    lines = _rubber(group="soft")[:2] + _rubber(k0=2 * K0_N_PER_M, group="stiff")[2:] + [
        "    - {name: S0, position_m: [0.0, 1.0], friction: {model: none}}",
        "    - {name: S1, position_m: [0.0, -1.0], friction: {model: CCFM, friction_force_N: 0}}"]
    path = _write(tmp_path, "mixed", lines)
    ctx = _context(path)
    rung = baseline(ctx.file_spec, ctx, "stripped")
    rung = EXTENSIONS["coulomb_friction"].extend(rung, ctx)
    rung = EXTENSIONS["trilinear_hysteresis"].extend(rung, ctx)
    names = [p.name for p in rung.params]
    assert "F_slider" in names and {"u_B[soft]", "u_B[stiff]", "k2_ratio[soft]", "k2_ratio[stiff]"} <= set(names)
    v = rung.values.copy()
    assert {"k0_scale[soft]", "k1_scale[soft]", "k0_scale[stiff]", "k1_scale[stiff]"} <= set(names)
    for n, x in (("F_slider", 1234.0), ("u_B[soft]", 0.6), ("u_B[stiff]", 0.9), ("k1_scale[soft]", 1.3),
                 ("k0_scale[stiff]", 0.8), ("k2_ratio[soft]", 0.7), ("k2_ratio[stiff]", 0.4)):
        v[names.index(n)] = x
    m = model_from_spec(apply_paths(rung.spec, rung.params, v), path)
    by = {b.name: b for b in m.bearings}
    assert by["S0"].friction.F0_N == by["S1"].friction.F0_N == 1234.0
    default = resolve_friction(path, "f", FrictionSpec(model="CCFM", friction_force_N=1234.0), None).k_stick_N_per_m
    ks = names.index("k_stick_scale")
    assert by["S0"].friction.k_stick_N_per_m == by["S1"].friction.k_stick_N_per_m == pytest.approx(
        default * v[ks], rel=1e-12)
    v[ks] = 7.0
    by = {b.name: b for b in model_from_spec(apply_paths(rung.spec, rung.params, v), path).bearings}
    assert by["S1"].friction.k_stick_N_per_m == pytest.approx(7.0 * default, rel=1e-12)
    # the centre of friction across the releases (S0 at y = 1 m, S1 at −1 m) moves by e with
    # the total force kept, each slider's stick stiffness following its force
    i = names.index("F_centre_y")
    e = 0.5 * rung.params[i].upper
    v[i] = e
    by = {b.name: b for b in model_from_spec(apply_paths(rung.spec, rung.params, v), path).bearings}
    F = np.array([by["S0"].friction.F0_N, by["S1"].friction.F0_N])
    assert F.sum() == pytest.approx(2 * 1234.0, rel=1e-12) and F[0] > F[1]
    assert (F[0] - F[1]) / F.sum() == pytest.approx(e, rel=1e-12)
    assert [by[n].friction.k_stick_N_per_m for n in ("S0", "S1")] == pytest.approx(7.0 * default * F / 1234.0)
    for name, k0, k1, uB, r in (("R0", 1e6, 0.65e6, 0.6, 0.7), ("R1", 1e6, 0.65e6, 0.6, 0.7),
                                ("R2", 1.6e6, 1e6, 0.9, 0.4), ("R3", 1.6e6, 1e6, 0.9, 0.4)):
        h = by[name].hysteresis
        assert h.model == "THM" and h.u_B == uB
        assert (h.k0, h.k1) == pytest.approx((k0, k1), rel=1e-12)
        assert h.k2 == pytest.approx(r * k1, rel=1e-8)
    assert EXTENSIONS["velocity_dependent_friction"].applies(rung, ctx)


def test_torsion_moves_the_layouts_centre_of_stiffness(tmp_path):
    """torsion on a bearing layout changes the batched predictions: with the four bearings
    shifted by e along y, a release u0 along x starts the plan rotation with
    α(0) = Σ k0·u0·r_y / J = 4·k0·u0·e / J, read as (a_S − a_N)/10 m from two x sensors at
    y = ∓5 m; at e = 0 the symmetric layout does not rotate."""
    path = _write(tmp_path, "torsion", _rubber())
    ctx = _context(path)
    rung = EXTENSIONS["torsion"].extend(baseline(ctx.file_spec, ctx), ctx)
    names = [p.name for p in rung.params]
    i = names.index("e_y")
    e = 0.5 * rung.params[i].upper
    problem = FitProblem(rung, path, _dataset(["C", "N", "S"]), STEP_S)
    v1 = rung.values.copy()
    v1[i] = e
    p0, p1 = problem.predict_many([rung.values, v1])
    ch = problem._channels(problem.dataset.tests[0])

    def alpha(p):
        return (p["r1"][:, ch.index("S")] - p["r1"][:, ch.index("N")]) / 10.0
    alpha0 = 4 * K0_N_PER_M * U0_M * e / INERTIA_KG_M2
    assert abs(alpha0) > 1e-3
    assert np.max(np.abs(alpha(p0))) < 1e-9 * abs(alpha0)
    assert alpha(p1)[0] == pytest.approx(alpha0, rel=0.02)
    assert np.max(np.abs(alpha(p1) - alpha(p0))) > 0.5 * abs(alpha0)


def test_torsion_starts_keep_each_bases_own_eccentricity(tmp_path):
    """The torsion candidate's starts from a base vector: the base as it is (its own
    eccentricity, e.g. a carried round-1 fit's; e = 0 for the current model), then the scanned
    eccentricities ±0.04 and ±0.08 of the plan extent, every other coordinate the base's."""
    path = _write(tmp_path, "torsion", _rubber())
    ctx = _context(path)
    ext = EXTENSIONS["torsion"]
    rung = ext.extend(baseline(ctx.file_spec, ctx), ctx)
    i = [p.name for p in rung.params].index("e_y")
    for e in (0.0, 0.3 * rung.params[i].upper):
        b = rung.values.copy()
        b[i] = e
        starts = ext.starts(rung, [b], ctx)
        assert [v[i] for v in starts] == pytest.approx([e] + [f * ctx.plan_extent_m for f in (-0.08, -0.04, 0.04, 0.08)])
        for v in starts:
            assert np.array_equal(np.delete(v, i), np.delete(b, i))


def _solarino_layout_case(effect):
    """The Solarino bearing layout (12 HDRBs, 13 sliders; rigid, BHM rubber as documented) with
    one hidden effect, two 4 s releases with 2 % noise (drakeiso.validation.synth.write_case)."""
    import copy
    from pathlib import Path

    from drakeiso.validation.synth import HiddenCase
    doc = load_model_spec(Path(__file__).resolve().parents[1] / "models" / "solarino" / "solarino_bearings.yaml")
    doc.superstructure.model, doc.superstructure.stiffness_file = "rigid", ""
    for b in doc.isolation.bearings:
        if b.hysteresis is not None:
            b.hysteresis.model, b.hysteresis.k2_N_per_m, b.hysteresis.u_B_m = "BHM", 0.0, 0.0
    doc.isolation.bearings = [b for b in doc.isolation.bearings if b.hysteresis is not None]  # the rubber
    truth, tp = copy.deepcopy(doc), {}
    for b in truth.isolation.bearings:
        if effect == "torsion":  # the layout's centre of stiffness 0.6 m off the documented one
            b.position_m = [b.position_m[0], b.position_m[1] + 0.6]
            tp["e_y"] = 0.6
        else:  # a third branch beyond 6 cm at 0.55·k1
            b.hysteresis.model, b.hysteresis.u_B_m, b.hysteresis.k2_N_per_m = "THM", 0.06, 0.55 * b.hysteresis.k1_N_per_m
            tp.update(u_B=0.06, k2_ratio=0.55)
    return HiddenCase("solarino", (effect,), 5, doc, truth, tp, [0.12, 0.08], (1.0, 0.0), 4.0, 100.0, 0.02, {})


@pytest.mark.integration
@pytest.mark.parametrize("effect, tol", [("torsion", {"e_y": 0.05}), ("trilinear_hysteresis", {"u_B": 0.1, "k2_ratio": 0.1})])
def test_hidden_effect_is_found_on_a_bearing_layout(effect, tol, tmp_path):
    """End to end on a layout: the diagnosis accepts the hidden effect first and its
    coordinates come back within ``tol`` (relative) of the truth; the residual is then at
    the noise (excess < 3×).  Measured: torsion e_y 0.600 m (truth 0.6, gain 0.97),
    trilinear u_B 0.060 m, k2/k1 0.550 (gain 0.83), 40–90 s each."""
    from drakeiso.diagnose.core import DiagnoseOptions, Diagnoser
    from drakeiso.validation.synth import write_case
    case = _solarino_layout_case(effect)
    model, data = write_case(case, tmp_path / "case")
    diag = Diagnoser(DiagnoseOptions(max_rounds=1, max_candidates=2, baseline="stripped"), log=None).fit(model, data)
    acc = [f for f in diag.findings if f.accepted]
    assert acc and acc[0].effect == effect, [(f.effect, f.accepted, f.gain) for f in diag.findings]
    for name, t in tol.items():
        assert acc[0].params[name] == pytest.approx(case.truth_params[name], rel=t), name
    assert diag.final["excess_over_noise"] < 3.0


def test_restored_sliders_get_a_stick_factor_per_group(tmp_path):
    """coulomb_friction on a layout whose sliders the baseline left out: the model's default
    stick stiffness (N/m) is written out for every slider and scaled with its group's
    friction factor, and each group gets a ``k_stick_scale`` factor; at the start every
    slider's stick stiffness is the default of the file's law."""
    path = _per_group_layout(tmp_path)
    ctx = _context(path)
    rung = EXTENSIONS["coulomb_friction"].extend(baseline(ctx.file_spec, ctx, "stripped"), ctx)
    names = [p.name for p in rung.params]
    assert {"k_stick_scale[A]", "k_stick_scale[B]"} <= set(names)
    default = {b.name: b.friction.k_stick_N_per_m for b in load_model(path).bearings if b.friction is not None}
    m0 = model_from_spec(apply_paths(rung.spec, rung.params, rung.values), path)
    assert {b.name: b.friction.k_stick_N_per_m for b in m0.bearings if b.friction is not None} == \
        pytest.approx(default, rel=1e-12)
    v = rung.values.copy()
    v[names.index("k_stick_scale[A]")], v[names.index("friction_scale[B]")] = 3.0, 0.5
    m = model_from_spec(apply_paths(rung.spec, rung.params, v), path)
    got = {b.name: b.friction.k_stick_N_per_m for b in m.bearings if b.friction is not None}
    assert got == pytest.approx({"A1": 3 * default["A1"], "A2": 3 * default["A2"],
                                 "B1": 0.5 * default["B1"], "B2": 0.5 * default["B2"]}, rel=1e-12)

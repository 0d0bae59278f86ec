"""The documented baseline of the diagnosis: the model as the file documents it, calibrated.

A rigid block (mass 2.0e5 kg, plan 8 m x 6 m, written here) on a small bearing layout:
four trilinear (THM) rubber bearings with viscous dampers (group ``hdrb``) and two
Coulomb sliders (group ``sliders``).  Its documented values are those of the truth times
per-group factors drawn (seeded) 5–10 % away from 1 on every calibrated quantity (k0, k1,
k2, u_y, viscous coefficient); friction and u_B are documented exactly.  Two 5 s releases
at 100 Hz with 2 % noise and channel offsets (drakeiso.validation.synth.write_case).
"""
import copy
import math
import dataclasses as dc
import json

import numpy as np
import pytest

from drakeiso.diagnose.core import DiagnoseOptions, Diagnoser, load_inputs
from drakeiso.diagnose.ladder import Context, baseline
from drakeiso.io.model_file import (BearingSpec, FloorSpec, FrictionSpec, HysteresisSpec, IsolationSpec,
                                    ModelSpec, SensorSpec, SuperstructureSpec, load_model_spec)
from drakeiso.validation.synth import BUILDINGS, HiddenCase, write_case

MASS_KG = 2.0e5
SLIDER_FORCE_N = 3.0e3
"""Friction force of each of the two sliders, N (0.3 % of the weight together)."""


def block_layout(sliders: bool = True) -> ModelSpec:
    """The truth: the block on its layout (module docstring); without ``sliders`` the
    rubber bearings alone (frictionless sliders carry no plan force)."""
    f = FrictionSpec(model="CCFM", friction_force_N=SLIDER_FORCE_N)
    rubber = [BearingSpec(name=f"R{i + 1}", position_m=list(p), group="hdrb", viscous_N_s_per_m=8.0e3,
                          hysteresis=HysteresisSpec(model="THM", k0_N_per_m=8.0e5, k1_N_per_m=4.8e5, k2_N_per_m=3.0e5,
                                                    u_y_m=0.012, u_B_m=0.06))
              for i, p in enumerate([(-3.5, -2.5), (3.5, -2.5), (3.5, 2.5), (-3.5, 2.5)])]
    slid = [BearingSpec(name=f"S{i + 1}", position_m=list(p), group="sliders", friction=copy.deepcopy(f))
            for i, p in enumerate([(0.0, -2.5), (0.0, 2.5)] if sliders else [])]
    return ModelSpec(
        name="block-layout",
        floors=[FloorSpec(name="block", mass_kg=MASS_KG, rotational_inertia_kg_m2=MASS_KG * (8 ** 2 + 6 ** 2) / 12,
                          elevation_m=0.0)],
        superstructure=SuperstructureSpec(model="rigid", dofs=["x", "y", "rz"]),
        isolation=IsolationSpec(bearings=rubber + slid),
        sensors=[SensorSpec("C1x", "block", [-3.8, -2.8], [1.0, 0.0]),
                 SensorSpec("C3x", "block", [3.8, 2.8], [1.0, 0.0]),
                 SensorSpec("C1y", "block", [-3.8, -2.8], [0.0, 1.0])])


CALIBRATED = ("k0_N_per_m", "k1_N_per_m", "k2_N_per_m", "u_y_m")


def documented_from(truth: ModelSpec, seed: int):
    """The model file: the truth with each calibrated quantity of the rubber group off by a
    factor 1 ± U(0.05, 0.10) (seeded); returns (documented spec, {quantity: factor})."""
    rng = np.random.default_rng(seed)
    doc = copy.deepcopy(truth)
    factors = {q: float(1 + rng.choice([-1, 1]) * rng.uniform(0.05, 0.10)) for q in CALIBRATED + ("viscous",)}
    for b in doc.isolation.bearings:
        if b.hysteresis is not None:
            for q in CALIBRATED:
                setattr(b.hysteresis, q, getattr(b.hysteresis, q) * factors[q])
            b.viscous_N_s_per_m *= factors["viscous"]
    return doc, factors


def write(doc, truth, tmp_path, seed=3, u0=(0.10, 0.07), duration_s=5.0):
    case = HiddenCase("fps_block", ("none",), seed, doc, truth, {}, list(u0), (1.0, 0.0), duration_s, 100.0, 0.02, {})
    return write_case(case, tmp_path / "case")


@pytest.mark.integration
def test_calibrated_documented_model_explains_the_data(tmp_path):
    """Nothing hidden, only the documented values 5–10 % off: the documented baseline,
    calibrated, leaves a residual at the noise (excess over noise ≤ 1.5) with its group
    factors at the truth's (documented × factor = truth within 2 %) and the outcome is
    ``none``; the stripped baseline (no THM, no friction, no dampers) on the same data does
    not come near the noise (> 1.5)."""
    from drakeiso.diagnose.outcome import of_fit
    from drakeiso.diagnose.problem import Fitter

    truth = block_layout()
    doc, factors = documented_from(truth, 5)
    model, data = write(doc, truth, tmp_path, duration_s=4.0)
    diag = Diagnoser(DiagnoseOptions(max_rounds=1, max_candidates=1), log=None).fit(model, data)
    assert diag.baseline["kind"] == "documented"
    assert diag.final["excess_over_noise"] <= 1.5, diag.final["residual"]["text"]
    assert diag.outcome == "none", [(f.effect, f.accepted, f.gain) for f in diag.findings]
    p = diag.baseline["params"]
    for name, q in (("k0_scale", "k0_N_per_m"), ("k1_scale", "k1_N_per_m"), ("u_y_scale", "u_y_m")):
        assert p[name] * factors[q] == pytest.approx(1.0, abs=0.02), name
    spec, _, ds = load_inputs(model, data)
    stripped = baseline(spec, Context.of(spec, ds, model), "stripped")
    f = Fitter(stripped, model, ds, 0.005)
    fit = f.fit(max_iter=4)
    assert of_fit(f, fit)["excess_over_noise"] > 1.5


@pytest.mark.integration
def test_documented_friction_the_data_contradict_is_reported(tmp_path):
    """The file documents Coulomb sliders (2 × 3 kN), the truth has no friction:
    the removal ``unsupported:coulomb_friction`` is the accepted finding (named in the
    answer, diagnosis.json and the report with the removal rule) and the final model, with
    frictionless sliders, explains the data to the noise."""
    from drakeiso.diagnose.report import write_report

    truth = block_layout(sliders=False)
    doc, _ = documented_from(block_layout(), 6)
    model, data = write(doc, truth, tmp_path, duration_s=4.0)
    diag = Diagnoser(DiagnoseOptions(max_rounds=1, max_candidates=0, always_fit_score=2.0), log=None).fit(model, data)
    acc = [f for f in diag.findings if f.accepted]
    assert acc and acc[0].effect == "unsupported:coulomb_friction" and acc[0].kind == "removal", \
        [(f.effect, f.accepted, f.gain, f.z, f.delta_bic) for f in diag.findings]
    assert acc[0].gain > 0 and acc[0].delta_bic < 0
    assert diag.baseline["excess_over_noise"] > 3.0
    assert diag.final["excess_over_noise"] <= 1.5 and diag.outcome == "finding"
    final = diag.fits["final"][1].rung.spec
    assert all(b.friction.model == "none" for b in final.isolation.bearings if b.hysteresis is None)
    assert "not supported by the data" in diag.answer and "unsupported:coulomb_friction" in diag.answer
    write_report(diag, tmp_path / "out", plots=False)
    j = json.loads((tmp_path / "out" / "diagnosis.json").read_text())
    assert j["baseline_kind"] == "documented" and "BIC" in j["removal_rule"]
    assert j["principal_effect"] == "unsupported:coulomb_friction"
    assert "removal rule" in (tmp_path / "out" / "report.md").read_text()


def _ctx(spec, path):
    return Context(spec, [], np.array([1.0, 0.0]), 20.0, 0.1, path)


def test_documented_baseline_keeps_documented_physics():
    """The documented rung is the file's model (THM, friction, eccentricity, flexibility,
    FPS μ and LDM) with calibration coordinates on it; the stripped one is not; the
    removals that apply are those of the documented effects, and each leaves a valid model."""
    from drakeiso.diagnose.ladder import REMOVALS
    from drakeiso.diagnose.problem import apply_paths
    from drakeiso.io.model_file import model_from_spec

    path = BUILDINGS["frame3"]
    spec = load_model_spec(path)
    L = spec.isolation.lumped
    L.hysteresis.model, L.hysteresis.u_B_m, L.hysteresis.f2_Hz = "THM", 0.08, 0.35
    L.friction = FrictionSpec(model="CCFM", u_d0_m=0.003)
    L.eccentricity_m, L.viscous_damping_ratio = [0.0, 0.4], 0.02
    doc = baseline(spec, _ctx(spec, path))
    D = doc.spec.isolation.lumped
    assert doc.spec.superstructure.model == "flexible" and D.hysteresis.model == "THM"
    assert D.friction.u_d0_m == 0.003 and D.eccentricity_m == [0.0, 0.4]
    named = doc.named()
    assert named.pop("release_ramp_s") < 1e-9  # an instant release to start from
    assert named == pytest.approx({"f0": 0.60, "f1": 0.45, "f2": 0.35, "u_y": 0.012, "zeta": 0.02})
    s = baseline(spec, _ctx(spec, path), "stripped").spec
    assert s.superstructure.model == "rigid" and s.isolation.lumped.hysteresis.model == "BHM"
    assert s.isolation.lumped.friction is None and s.isolation.lumped.eccentricity_m == [0.0, 0.0]
    ctx = _ctx(spec, path)
    applies = {k for k, r in REMOVALS.items() if r.applies(doc, ctx)}
    assert applies == {"coulomb_friction", "trilinear_hysteresis", "torsion", "superstructure_flexibility"}
    thm = REMOVALS["trilinear_hysteresis"].remove(doc, ctx)
    assert "f2" not in thm.named() and thm.spec.isolation.lumped.hysteresis.model == "BHM"
    for k in applies:
        model_from_spec(REMOVALS[k].remove(doc, ctx).spec, path)

    fps_path = BUILDINGS["fps_block"]
    fps = load_model_spec(fps_path)
    for b in fps.isolation.bearings:
        b.fps.mu, b.fps.model = 0.04, "LDM"
    doc = baseline(fps, _ctx(fps, fps_path))
    assert all(b.fps.mu == 0.04 and b.fps.model == "LDM" for b in doc.spec.isolation.bearings)
    assert {k: v for k, v in doc.named().items() if k != "release_ramp_s"} == pytest.approx({"R": 2.0})
    s = baseline(fps, _ctx(fps, fps_path), "stripped").spec
    assert all(b.fps.mu == 0.0 and b.fps.model == "SDM" for b in s.isolation.bearings)
    assert {k for k, r in REMOVALS.items() if r.applies(doc, _ctx(fps, fps_path))} == {"coulomb_friction",
                                                                                         "large_deformation"}

    layout = block_layout()
    layout.isolation.bearings[0].hysteresis.k0_N_per_m *= 2.0  # a documented difference within the group
    ctx = _ctx(layout, fps_path)
    doc = baseline(layout, ctx)
    assert set(doc.named()) == {"k0_scale", "k1_scale", "k2_scale", "u_y_scale", "c_scale", "k0_centre_y",
                                "k1_centre_y", "k_stick_scale", "release_ramp_s"}
    assert all(b.friction.friction_force_N == SLIDER_FORCE_N for b in doc.spec.isolation.bearings if b.friction)
    v = doc.values.copy()
    v[[p.name for p in doc.params].index("k0_scale")] = 1.5
    v[[p.name for p in doc.params].index("c_scale")] = 0.5
    out = apply_paths(doc.spec, doc.params, v).isolation.bearings
    assert out[0].hysteresis.k0_N_per_m == pytest.approx(2 * 1.5 * 8.0e5)
    assert out[1].hysteresis.k0_N_per_m == pytest.approx(1.5 * 8.0e5)
    assert out[1].hysteresis.k1_N_per_m == pytest.approx(4.8e5) and out[1].viscous_N_s_per_m == pytest.approx(4.0e3)
    s = baseline(layout, ctx, "stripped").spec
    assert len(s.isolation.bearings) == 4 and all(b.hysteresis.model == "BHM" for b in s.isolation.bearings)
    free = REMOVALS["coulomb_friction"].remove(doc, ctx)
    assert len(free.spec.isolation.bearings) == 6
    assert [b.friction.model for b in free.spec.isolation.bearings if b.friction] == ["none", "none"]
    model_from_spec(free.spec, fps_path)


def test_layout_calibration_moves_the_centres_of_stiffness_and_the_stick_stiffness():
    """On a layout the documented baseline also calibrates, per rubber group, the centre of
    k0 and of k1 across the releases (``k0_centre_y``, ``k1_centre_y``, m) and, per slider
    group, the stick stiffness (``k_stick_scale``).  A centre coordinate e moves the model's
    centre of stiffness Σk_i·y_i/Σk_i by exactly e and keeps Σk_i; its bound is
    3·(0.1/√3)·√(Σk_i²(y_i − ȳ)²)/Σk_i; the stick stiffness the file leaves at 0 is written
    out as the model's default and the factor multiplies it."""
    from drakeiso.diagnose.problem import apply_paths
    from drakeiso.io.model_file import model_from_spec

    layout = block_layout()
    layout.isolation.bearings[0].hysteresis.k0_N_per_m *= 2.0  # documented bearings of unequal stiffness
    layout.isolation.bearings[1].position_m = [3.5, -1.0]
    path = BUILDINGS["fps_block"]
    doc = baseline(layout, _ctx(layout, path))
    names = [p.name for p in doc.params]
    default = model_from_spec(layout, path).bearings
    ks_default = [b.friction.k_stick_N_per_m for b in default if b.hysteresis is None]
    assert [b.friction.stick_stiffness_N_per_m for b in doc.spec.isolation.bearings[4:]] == ks_default
    rubber = [b for b in layout.isolation.bearings if b.hysteresis is not None]
    y = np.array([b.position_m[1] for b in rubber])
    for q in ("k0", "k1"):
        k = np.array([getattr(b.hysteresis, f"{q}_N_per_m") for b in rubber])
        arm = y - np.sum(k * y) / np.sum(k)
        p = doc.params[names.index(f"{q}_centre_y")]
        assert p.upper == pytest.approx(-p.lower) == pytest.approx(
            3 * 0.1 / math.sqrt(3) * math.sqrt(np.sum((k * arm) ** 2)) / np.sum(k), rel=1e-12)
        v = doc.values.copy()
        v[names.index(f"{q}_centre_y")] = e = 0.8 * p.upper
        v[names.index("k_stick_scale")] = 3.0
        m = model_from_spec(apply_paths(doc.spec, doc.params, v), path).bearings
        k_new = np.array([getattr(b.hysteresis, q) for b in m if b.hysteresis is not None])
        assert np.sum(k_new) == pytest.approx(np.sum(k), rel=1e-12)
        assert np.sum(k_new * y) / np.sum(k_new) - np.sum(k * y) / np.sum(k) == pytest.approx(e, rel=1e-9)
        assert [b.friction.k_stick_N_per_m for b in m if b.hysteresis is None] == pytest.approx(
            [3.0 * ks for ks in ks_default], rel=1e-12)


def test_cli_baseline_option(tmp_path, monkeypatch, capsys):
    """``--baseline documented|stripped`` reaches DiagnoseOptions (default documented); a
    bad value, on the command line or in DiagnoseOptions, is a one-line error (exit 2)
    before anything is written."""
    import types

    import drakeiso.diagnose.cli as dcli
    from drakeiso.cli import main
    from drakeiso.errors import InputError

    seen = []

    def fake(model, data, out, options=None, quiet=False, plots=True):
        seen.append(options.baseline)
        return types.SimpleNamespace(findings=[], outcome="none", principal="none", baseline={"nrmse": 0.1},
                                     final={"explained": True, "excess_over_noise": 1.0, "nrmse": 0.1})
    monkeypatch.setattr(dcli, "diagnose", fake)
    model = str(BUILDINGS["frame3"])
    for extra, want in (([], "documented"), (["--baseline", "stripped"], "stripped"),
                        (["--baseline", "documented"], "documented")):
        assert main(["diagnose", model, "d.yaml", "--out", str(tmp_path / want), "--quiet"] + extra) == 0
        assert seen[-1] == want
        assert json.loads(capsys.readouterr().out)["baseline"] == want
    assert main(["diagnose", model, "d.yaml", "--out", str(tmp_path / "bad"), "--baseline", "rigid"]) == 2
    err = capsys.readouterr().err
    assert "--baseline" in err and "documented" in err and "stripped" in err
    assert len(err.strip().splitlines()) == 1 and not seen[3:] and not (tmp_path / "bad").exists()
    with pytest.raises(InputError, match="baseline"):
        Diagnoser(DiagnoseOptions(baseline="rigid"), log=None).fit(model, "d.yaml")


def test_answer_and_report_name_an_accepted_removal(tmp_path):
    """A Diagnosis (built by hand, white residual at the noise) whose accepted finding is a
    removal: the answer's first sentence names the documented effect the data contradict,
    the second says the final model explains the data; diagnosis.json carries the baseline
    kind and the removal rule, the report the removal rule; without the removal the answer
    is the extension wording."""
    import re

    from drakeiso.diagnose.core import REMOVAL_RULE, Diagnosis, Finding
    from drakeiso.diagnose.outcome import residual_outcome
    from drakeiso.diagnose.report import write_report

    rng = np.random.default_rng(2)
    sigma = np.array([0.02, 0.02])
    r = sigma * rng.standard_normal((3000, 2))
    o = residual_outcome({"t1": r}, {"t1": sigma}, {"t1": ["a", "b"]}, 100.0)
    summary = {"model": "rigid superstructure, THM rubber bearings, sliders", "effects": [], "nrmse": 0.2,
               "held_out_nrmse": 0.21, "params": {"k0_scale": 1.0}, "param_units": {"k0_scale": "-"},
               "channel_nrmse": {"t1": {"a": 0.02, "b": 0.02}}, "explained": True,
               "excess_over_noise": o["excess_over_noise"], "held_out_excess_over_noise": None, "residual": o,
               "kind": "documented"}
    rem = Finding("unsupported:coulomb_friction", "the documented friction is not supported by the data",
                  "the documented friction removed (friction → none)", 0.21, 0.03, 0.86, True, delta_bic=-900.0,
                  kind="removal")
    d = Diagnosis(dict(summary), [rem], dict(summary, nrmse=0.02, held_out_nrmse=0.03), [], {}, 1.0, 10)
    s = [x for x in re.split(r"(?<=[.])\s+(?=[A-Z])", d.answer) if x]
    assert len(s) == 2, d.answer
    assert "the documented friction is not supported by the data" in s[0] and "`unsupported:coulomb_friction`" in s[0]
    assert "0.2100" in s[0] and "0.0300" in s[0] and "explains the data to the noise" in s[1]
    assert d.outcome == "finding" and d.principal == "unsupported:coulomb_friction"
    write_report(d, tmp_path, plots=False)
    j = json.loads((tmp_path / "diagnosis.json").read_text())
    assert j["baseline_kind"] == "documented" and j["removal_rule"] == REMOVAL_RULE
    assert j["findings"][0]["kind"] == "removal"
    rep = (tmp_path / "report.md").read_text()
    assert "accepted by the removal rule" in rep and REMOVAL_RULE in rep
    d.findings = [dc.replace(rem, kind="extension", effect="coulomb_friction")]
    assert d.answer.startswith("The data show that the model misses `coulomb_friction`")


def _layout_case(tmp_path, building, seed=1, duration_s=6.0):
    """A building documented bearing by bearing, every rubber value 5–10 % off per bearing
    and quantity, nothing hidden (drakeiso.validation.layouts; drakeiso data, two releases
    at 100 Hz, 2 % noise, the transverse channels' noise at 2 % of the median channel RMS,
    offsets)."""
    from drakeiso.validation.layouts import draw_layout_case, write_layout_case

    case = draw_layout_case(building, ("none",), seed, n_tests=2, duration_s=duration_s, rate_hz=100.0)
    return write_layout_case(case, tmp_path / building, "drake")


def _calibrated(model, data, drop=()):
    """The documented baseline fitted as the diagnosis fits it (its starts, 12 LM
    iterations), without the coordinates whose names start with ``drop``; returns the
    excess of its residual over the noise power."""
    import dataclasses as dc

    from drakeiso.diagnose.ladder import BASELINE_POLISH, baseline_starts
    from drakeiso.diagnose.outcome import of_fit
    from drakeiso.diagnose.problem import Fitter

    spec, _, ds = load_inputs(model, data)
    rung = baseline(spec, Context.of(spec, ds, model))
    keep = [i for i, p in enumerate(rung.params) if not p.name.startswith(tuple(drop) or "\0")]
    rung = dc.replace(rung, params=[rung.params[i] for i in keep], values=rung.values[keep])
    f = Fitter(rung, model, ds, 0.001)
    starts = baseline_starts(rung)
    fit = f.fit(starts=starts, polish=BASELINE_POLISH if starts else 0, max_iter=12)
    return of_fit(f, fit)["excess_over_noise"]


@pytest.mark.integration
def test_per_bearing_errors_need_the_centres_of_stiffness(tmp_path):
    """frame3's four diaphragms on 8 rubber bearings and 6 sliders, each bearing documented
    with its own errors: the calibrated baseline leaves the residual within 1.5× the noise
    power, and the same fit without the centre-of-stiffness coordinates does not (the
    errors turn the building, which group factors cannot follow).  Measured: 0.98 and 4.0."""
    model, data = _layout_case(tmp_path, "frame3")
    assert _calibrated(model, data) <= 1.5
    assert _calibrated(model, data, drop=("k0_centre", "k1_centre")) > 1.5


@pytest.mark.integration
def test_calibrated_only_diagnosis_of_a_new_geometry_is_none(tmp_path):
    """models/office5 (a base slab and five storeys, stiffness and mass off-centre, 10 rubber
    bearings and 6 sliders), documented bearing by bearing with 5–10 % errors, nothing
    hidden: the diagnosis's baseline is within 1.5× the noise power and nothing is
    accepted (outcome ``none``).  Measured: 0.85 (1.84 without the centres of stiffness)."""
    model, data = _layout_case(tmp_path, "office5")
    diag = Diagnoser(DiagnoseOptions(max_rounds=1, max_candidates=1), log=None).fit(model, data)
    assert diag.baseline["excess_over_noise"] <= 1.5, diag.baseline["residual"]["text"]
    assert diag.outcome == "none", [(f.effect, f.accepted, f.gain) for f in diag.findings]

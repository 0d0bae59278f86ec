"""Hidden-effect cases of buildings documented bearing by bearing
(drakeiso.validation.layouts): the documentation's nominal errors, what each hidden effect
changes, the office5 geometry's stiffness and the datasets both sources write.  No diagnosis
runs here."""
from __future__ import annotations

import copy
import dataclasses as dc
import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from drakeiso.diagnose.core import load_inputs
from drakeiso.diagnose.ladder import Context, baseline
from drakeiso.io.dataset import load_dataset
from drakeiso.io.model_file import load_model, load_model_spec, model_from_spec, read_stiffness_csv
from drakeiso.validation import layouts, synth
from drakeiso.validation.layouts import APPLICABLE, BUILDINGS, draw_layout_case, write_layout_case

RUBBER_BUILDINGS = ("frame3", "solarino", "office5")
REPO = Path(__file__).resolve().parents[1]


def _flat(obj, prefix=""):
    """{dotted path: leaf value} of a spec."""
    if dc.is_dataclass(obj):
        obj = dc.asdict(obj)
    out = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.update(_flat(v, f"{prefix}.{k}" if prefix else k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out.update(_flat(v, f"{prefix}[{i}]"))
    else:
        out[prefix] = obj
    return out


def _changed(a, b) -> set:
    fa, fb = _flat(a), _flat(b)
    return {k for k in set(fa) | set(fb) if fa.get(k) != fb.get(k)}


def _bearing_fields(paths) -> set:
    """{(bearing index, field after the bearing)} of changed isolation.bearings paths."""
    out = set()
    for p in paths:
        assert p.startswith("isolation.bearings["), p
        i, rest = p[len("isolation.bearings["):].split("].", 1)
        out.add((int(i), rest))
    return out


# ------------------------------------------------------------------------ documentation
@pytest.mark.parametrize("building", RUBBER_BUILDINGS)
def test_documented_rubber_values_off_by_nominal_per_bearing(building):
    case = draw_layout_case(building, ("none",), seed=7)
    base = layouts.truth_base(building)
    assert not _changed(case.truth, base)  # nothing hidden: the truth is the building's own values
    tb, db = case.truth.isolation.bearings, case.documented.isolation.bearings
    rubber = [i for i, b in enumerate(tb) if b.hysteresis is not None]
    assert len(rubber) >= 8
    ratios = {}
    for i in rubber:
        pairs = [(tb[i].hysteresis.k0_N_per_m, db[i].hysteresis.k0_N_per_m, "k0"),
                 (tb[i].hysteresis.k1_N_per_m, db[i].hysteresis.k1_N_per_m, "k1"),
                 (tb[i].hysteresis.u_y_m, db[i].hysteresis.u_y_m, "u_y")]
        if tb[i].viscous_N_s_per_m:
            pairs.append((tb[i].viscous_N_s_per_m, db[i].viscous_N_s_per_m, "c"))
        for t, d, q in pairs:
            r = d / t - 1.0
            assert 0.05 - 1e-12 <= abs(r) <= 0.10 + 1e-12, (building, i, q, r)
            ratios.setdefault(q, []).append(r)
        assert db[i].hysteresis.k1_N_per_m < db[i].hysteresis.k0_N_per_m
    for q, r in ratios.items():  # bearings differ from one another, with both signs
        assert np.ptp(r) > 0.02 and min(r) < 0 < max(r), (building, q, r)
    # the calibration factors the ladder should find: the group means of truth/documented
    for q, name in (("k0", "k0_scale"), ("k1", "k1_scale"), ("u_y", "u_y_scale")):
        assert case.truth_params[name] == pytest.approx(np.mean([1 / (1 + r) for r in ratios[q]]), rel=1e-12)
    # the sliders documented exactly, the plan and superstructure untouched
    for i, b in enumerate(tb):
        if b.friction is not None:
            assert db[i].friction == b.friction
        assert db[i].position_m == b.position_m
    assert case.documented.superstructure == case.truth.superstructure
    assert case.documented.floors == case.truth.floors


def test_friction_nominal_and_fps_radius_documented_with_errors():
    case = draw_layout_case("office5", ("none",), seed=4, friction_nominal=True)
    tb, db = case.truth.isolation.bearings, case.documented.isolation.bearings
    r = [db[i].friction.friction_force_N / b.friction.friction_force_N - 1 for i, b in enumerate(tb) if b.friction]
    assert len(r) == 6 and all(0.05 - 1e-12 <= abs(v) <= 0.10 + 1e-12 for v in r)
    fps = draw_layout_case("fps_block", ("none",), seed=4)
    R_t = {b.fps.radius_m for b in fps.truth.isolation.bearings}
    R_d = {b.fps.radius_m for b in fps.documented.isolation.bearings}
    assert len(R_t) == len(R_d) == 1  # one radius, documented with one error
    assert 0.05 <= abs(R_d.pop() / R_t.pop() - 1) <= 0.10
    assert 0.8 * 2.0 <= fps.truth_params["R"] <= 1.25 * 2.0
    assert all(0.6 * 0.22 * fps.truth_params["R"] <= u <= 1.4 * 0.22 * fps.truth_params["R"] for u in fps.u0_m)


# ------------------------------------------------------------------------ hidden effects
def _expect(effect, case, none):
    """Assert the effect changed exactly its fields in the truth and the documentation."""
    t, d = _changed(case.truth, none.truth), _changed(case.documented, none.documented)
    tb = case.truth.isolation.bearings
    sliders = {i for i, b in enumerate(tb) if b.friction is not None and b.fps is None}
    rubber = {i for i, b in enumerate(tb) if b.hysteresis is not None}
    tp = case.truth_params
    if effect == "superstructure_flexibility":
        assert t == {"superstructure.lambda_k", "superstructure.lambda_c"}
        assert d == {"superstructure.model"} and case.documented.superstructure.model == "rigid"
        assert case.truth.superstructure.model == "flexible"
        assert 0.7 <= tp["lambda_k"] / none.truth.superstructure.lambda_k <= 1.3
        assert 0.5 <= tp["lambda_c"] / max(none.truth.superstructure.lambda_c, 0.005) <= 1.5
    elif effect == "torsion":
        assert d == set()
        assert t == {f"floors[{k}].center_of_mass_m[1]" for k in range(len(case.truth.floors))}
        shift = {f.center_of_mass_m[1] - g.center_of_mass_m[1] for f, g in zip(case.truth.floors, none.truth.floors)}
        s = shift.pop()
        assert not shift or max(abs(v - s) for v in shift) < 1e-9
        width = np.ptp([b.position_m[1] for b in tb])
        assert 0.04 <= abs(s) / width <= 0.08 and tp["e_y"] == pytest.approx(-s)
    elif effect == "coulomb_friction":
        if sliders:
            assert _bearing_fields(t) == {(i, "friction.friction_force_N") for i in sliders}
            assert _bearing_fields(d) <= {(i, f) for i in sliders for f in ("friction.model", "friction.friction_force_N")}
            assert all(case.documented.isolation.bearings[i].friction.model == "none" for i in sliders)
            weight = sum(f.mass_kg for f in case.truth.floors) * case.truth.gravity_m_s2
            total = sum(tb[i].friction.friction_force_N for i in sliders)
            assert 0.005 <= total / weight <= 0.02
            assert tp["F_slider"] == pytest.approx(total / len(sliders))
        else:  # pendulum bearings: μ hidden, documented 0
            assert _bearing_fields(t) == {(i, "fps.mu") for i in range(len(tb))} and d == set()
            assert 0.02 <= tp["mu"] <= 0.05
    elif effect == "velocity_dependent_friction":
        assert d == set() or not sliders
        if sliders:
            assert _bearing_fields(t) == {(i, f) for i in sliders
                                          for f in ("friction.slow_to_fast", "friction.velocity_scale_m_s")}
            assert all(0.25 <= tb[i].friction.slow_to_fast <= 0.45 for i in sliders)
    elif effect == "trilinear_hysteresis":
        assert d == set()
        assert _bearing_fields(t) == {(i, f) for i in rubber
                                      for f in ("hysteresis.model", "hysteresis.k2_N_per_m", "hysteresis.u_B_m")}
        for i in rubber:
            h = tb[i].hysteresis
            assert h.model == "THM" and 0.45 <= h.k2_N_per_m / h.k1_N_per_m <= 0.7
            assert 0.45 <= h.u_B_m / max(case.u0_m) <= 0.7 and h.u_B_m > h.u_y_m
    elif effect == "sensor_orientation":
        assert t == set() and d == set()
        (c, phi), = case.orientation.items()
        assert abs(abs(phi) - math.pi) < 1e-12 or abs(abs(phi) - math.pi / 2) < 1e-12
    elif effect == "large_deformation":
        assert d == set() and _bearing_fields(t) == {(i, "fps.model") for i in range(len(tb))}
        assert {b.fps.model for b in tb} == {"LDM"}
        assert {b.fps.model for b in case.documented.isolation.bearings} == {"SDM"}
    else:
        raise AssertionError(effect)


@pytest.mark.parametrize("building", ("frame3", "solarino", "office5", "fps_block"))
def test_each_hidden_effect_changes_what_it_should(building):
    none = draw_layout_case(building, ("none",), seed=11)
    for effect in APPLICABLE[building]:
        if effect == "none":
            continue
        case = draw_layout_case(building, (effect,), seed=11)
        assert case.u0_m == none.u0_m
        _expect(effect, case, none)
        model_from_spec(case.truth, case.model_file)  # both specs are valid model files
        model_from_spec(case.documented, case.model_file)


def test_pair_hides_both_effects():
    none = draw_layout_case("frame3", ("none",), seed=5)
    pair = draw_layout_case("frame3", ("torsion", "coulomb_friction"), seed=5)
    assert pair.effects == ("torsion", "coulomb_friction")
    assert {"e_y", "F_slider"} <= set(pair.truth_params)
    changed = _changed(pair.truth, none.truth)
    assert any(p.startswith("floors[") for p in changed) and any("friction_force_N" in p for p in changed)
    assert {b.friction.model for b in pair.documented.isolation.bearings if b.friction} == {"none"}


@pytest.mark.parametrize("building", ("frame3", "fps_block"))
def test_a_case_drawn_without_an_effect_has_the_documented_truth(building):
    """Exact nominal values (nominal 0): without its one effect, a case's truth is its
    documentation (name aside) and no channel is turned; with a pair, the truth differs from
    the pair's in the other effect alone, and keeps the releases."""
    for effect in APPLICABLE[building]:
        if effect == "none":
            continue
        case = draw_layout_case(building, (effect,), seed=11, nominal=(0.0, 0.0))
        rest = draw_layout_case(building, (effect,), seed=11, nominal=(0.0, 0.0), without=effect)
        assert _changed(rest.truth, case.documented) <= {"name"}, effect
        assert rest.orientation == {} and rest.u0_m == case.u0_m
        assert _changed(rest.truth, case.truth) or case.orientation, effect  # the effect is in the case
    pair = ("torsion", "coulomb_friction")
    full = draw_layout_case("frame3", pair, seed=5)
    no_torsion = draw_layout_case("frame3", pair, seed=5, without="torsion")
    no_coulomb = draw_layout_case("frame3", pair, seed=5, without="coulomb_friction")
    assert {p.split("]")[0] for p in _changed(no_torsion.truth, full.truth)} == \
        {f"floors[{i}" for i in range(len(full.truth.floors))}
    assert all("friction" in p for p in _changed(no_coulomb.truth, full.truth))
    assert {b.friction.model for b in no_coulomb.truth.isolation.bearings if b.friction} == {"none"}


def test_effect_size_of_a_flipped_channel_is_four_times_its_power():
    """sensor_orientation with a channel flipped (φ = 180°): the data differ from the
    unflipped ones on that channel alone, by 2·y, so the size is 4 Σ y² / Σ σ²; and σ is the
    noise write_layout_case adds (std of the data minus the noise-free channels)."""
    seed = next(s for s in range(40) if 180.0 in draw_layout_case(
        "frame3", ("sensor_orientation",), seed=s, n_tests=1, duration_s=2.0, rate_hz=100.0).truth_params.values())
    case = draw_layout_case("frame3", ("sensor_orientation",), seed=seed, n_tests=1, duration_s=2.0, rate_hz=100.0)
    (c,) = case.orientation
    names = [s.name for s in case.documented.sensors]
    quiet = np.array([n in layouts.quiet_channels(case.documented) for n in names])
    (_, y), = synth.measured_channels(case)
    rest = draw_layout_case("frame3", ("sensor_orientation",), seed=seed, n_tests=1, duration_s=2.0, rate_hz=100.0,
                            without="sensor_orientation")
    (_, ye), = synth.measured_channels(rest)
    i = names.index(c)
    np.testing.assert_allclose(y[:, i], -ye[:, i], rtol=0, atol=1e-12)
    sigma = layouts._noise_sigma(y, quiet, case.noise)
    expected = 4 * float(np.sum(ye[:, i] ** 2)) / (float(np.sum(sigma ** 2)) * len(y))
    assert layouts.effect_sizes(case) == {"sensor_orientation": pytest.approx(expected, rel=1e-9)}


def test_noise_level_of_the_effect_size_is_the_written_noise(tmp_path):
    case = draw_layout_case("frame3", ("none",), seed=3, n_tests=1, duration_s=6.0, rate_hz=200.0)
    _, ds_path = write_layout_case(case, tmp_path, "drake")
    (_, y), = synth.measured_channels(case)
    names = [s.name for s in case.documented.sensors]
    quiet = np.array([n in layouts.quiet_channels(case.documented) for n in names])
    data = load_dataset(ds_path).tests[0]
    noise = data.accelerations_m_s2[:, [data.channel_names.index(n) for n in names]] - y
    np.testing.assert_allclose(np.std(noise, axis=0), layouts._noise_sigma(y, quiet, case.noise), rtol=0.1)


@pytest.mark.parametrize("args, words", [
    (("tower9", ("none",)), "unknown building"),
    (("frame3", ("warp_drive",)), "unknown effect"),
    (("frame3", ("large_deformation",)), "cannot be hidden"),
    (("fps_block", ("trilinear_hysteresis",)), "cannot be hidden"),
    (("solarino", ("coulomb_friction", "velocity_dependent_friction")), "refines"),
    (("office5", ("torsion", "torsion")), "twice"),
])
def test_bad_input_one_line(args, words):
    with pytest.raises(ValueError) as e:
        draw_layout_case(*args)
    assert words in str(e.value) and "\n" not in str(e.value)


def test_bad_nominal_and_source(tmp_path):
    with pytest.raises(ValueError, match="nominal"):
        draw_layout_case("frame3", nominal=(0.2, 0.1))
    with pytest.raises(ValueError, match="unknown source"):
        write_layout_case(draw_layout_case("frame3"), tmp_path, "matlab")


# ------------------------------------------------------------------------ office5 geometry
def test_office5_stiffness_physical():
    spec = layouts.truth_base("office5")
    K = read_stiffness_csv(Path(spec.superstructure.stiffness_file), "office5", "stiffness_file")
    assert np.allclose(K, K.T, rtol=0, atol=1e-9 * np.abs(K).max())
    assert np.allclose(K, layouts.office5_stiffness(), rtol=1e-15, atol=1e-6)  # the CSV is the generator's
    n = len(spec.floors)
    com = np.array([f.center_of_mass_m for f in spec.floors])
    # rigid-body modes: translations and a rotation about the origin store no energy
    for r in (np.tile([1.0, 0, 0], n), np.tile([0, 1.0, 0], n),
              np.concatenate([[-c[1], c[0], 1.0] for c in com])):
        assert np.abs(K @ r).max() < 1e-9 * np.abs(K).max() * np.abs(r).max()
    mass = np.concatenate([[f.mass_kg, f.mass_kg, f.rotational_inertia_kg_m2] for f in spec.floors])
    s = 1 / np.sqrt(mass)
    lam = np.linalg.eigvalsh(K * np.outer(s, s))
    assert np.sum(np.abs(lam) < 1e-9 * lam[-1]) == 3 and lam[3] > 1e-3 * lam[-1]
    # fixed base: positive definite, first mode of a 5-storey building, highest below 50 Hz
    Kf, sf = K[3:, 3:], s[3:]
    assert np.all(np.linalg.eigvalsh(Kf) > 0)
    f = np.sqrt(np.linalg.eigvalsh(Kf * np.outer(sf, sf))) / (2 * np.pi)
    assert 1.0 < f[0] < 4.0 and f[-1] < 50.0
    # stiffness centres of an interior storey from the frames' shares (closed form)
    kx, ky = layouts.OFFICE5_KX_N_PER_M, layouts.OFFICE5_KY_RATIO * np.array(layouts.OFFICE5_KX_N_PER_M)
    i = 3 * 2  # floor "second": storeys 2 and 3 meet there
    assert K[i, i] == pytest.approx(kx[1] + kx[2]) and K[i + 1, i + 1] == pytest.approx(ky[1] + ky[2])
    y_cs = sum(y * w for y, w in layouts.OFFICE5_X_FRAMES)
    x_cs = sum(x * w for x, w in layouts.OFFICE5_Y_FRAMES)
    assert -K[i, i + 2] / K[i, i] == pytest.approx(y_cs - com[2, 1])  # -1.4 m: the south wall line
    assert K[i + 1, i + 2] / K[i + 1, i + 1] == pytest.approx(x_cs - com[2, 0])
    assert y_cs == pytest.approx(-1.4)


def test_office5_isolated_frequency():
    from drakeiso.modal import modal_analysis
    m = load_model(BUILDINGS["office5"])
    k0 = sum(b.hysteresis.k0 for b in m.bearings if b.hysteresis is not None)
    f_rigid = math.sqrt(k0 / m.total_mass_kg) / (2 * math.pi)  # rigid superstructure on the k0 branch
    f = modal_analysis(m).frequencies_hz
    assert 0.9 * f_rigid < f[0] <= f_rigid * (1 + 1e-9)
    assert f[3] > 2.0  # the first superstructure mode stays well above the isolation


# ------------------------------------------------------------------------ datasets
def _check_dataset(case, model_path, ds_path):
    spec, model, ds = load_inputs(model_path, ds_path)
    names = [s.name for s in case.documented.sensors]
    info = json.loads((Path(ds_path).parent / "case.json").read_text())
    assert len(ds.tests) == len(case.u0_m)
    for t, u in zip(ds.tests, case.u0_m):
        assert t.channel_names == names
        assert t.sample_rate_hz == pytest.approx(case.rate_hz)
        assert t.time_s[0] == 0.0 and t.time_s[-1] == pytest.approx(case.duration_s)
        assert 0.9 * u <= t.initial_displacement_m <= 1.1 * u and t.initial_displacement_m != u
        # the reading's stated tolerance holds the truth, and the baseline keeps u0 within it
        tol = t.initial_displacement_tolerance_m
        assert tol == pytest.approx(layouts.READING_TOLERANCE * t.initial_displacement_m, abs=1e-4)
        assert abs(u - t.initial_displacement_m) < tol
    u0 = {p.test: p for p in baseline(spec, Context.of(spec, ds, model_path)).params if p.test}
    for t in ds.tests:
        assert u0[t.name].lower == pytest.approx(t.initial_displacement_m - t.initial_displacement_tolerance_m)
        assert u0[t.name].upper == pytest.approx(t.initial_displacement_m + t.initial_displacement_tolerance_m)
    off = info["offset_m_s2"]
    assert set(off) == set(names) and all(0.01 <= abs(v) <= 0.03 for v in off.values())
    assert len({np.sign(v) for v in off.values()}) == 2
    return ds, off


def test_drake_source_dataset(tmp_path):
    case = draw_layout_case("frame3", ("none",), seed=3, n_tests=2, duration_s=3.0, rate_hz=100.0)
    model_path, ds_path = write_layout_case(case, tmp_path / "layout", "drake")
    ds, off = _check_dataset(case, model_path, ds_path)
    # the same truth without the offsets (synth writes it with the same noise): the
    # difference is the drawn offset, exactly, on every channel and sample
    _, plain = synth.write_case(case, tmp_path / "plain", "drake")
    quiet = ["B1y", "R2y"]
    assert layouts.quiet_channels(case.documented) == quiet
    for t, p in zip(ds.tests, load_dataset(plain).tests):
        diff = t.accelerations_m_s2 - p.accelerations_m_s2 - np.array([off[c] for c in t.channel_names])
        loud = [i for i, c in enumerate(t.channel_names) if c not in quiet]
        assert np.abs(diff[:, loud]).max() < 1e-12
        # the transverse channels get the noise floor: noise x the median RMS of the others
        floor = case.noise * np.median(np.sqrt(np.mean(p.accelerations_m_s2[:, loud] ** 2, axis=0)))
        for c in quiet:
            extra = diff[:, t.channel_names.index(c)]
            assert np.std(extra) == pytest.approx(floor, rel=0.2)
            assert np.std(p.channel(c)) < 0.3 * floor  # ... well above their own signal and synth's noise
            assert t.channel(c).mean() == pytest.approx(off[c], abs=0.003)  # their mean is the offset


def test_opensees_source_dataset(tmp_path):
    pytest.importorskip("openseespy.opensees")
    case = draw_layout_case("frame3", ("coulomb_friction",), seed=3, n_tests=2, duration_s=3.0, rate_hz=100.0)
    model_path, ds_path = write_layout_case(case, tmp_path, "opensees")
    ds, off = _check_dataset(case, model_path, ds_path)
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert truth["settings"]["release_ramp_s"] == layouts.RELEASE_RAMP_S
    assert truth["settings"]["antialias_hz"] == pytest.approx(40.0)  # 0.4 x the 100 Hz output rate
    assert set(truth["settings"]["quiet"]) == {"B1y", "R2y"}
    # the data come from the truth (sliders with friction), the documentation has none
    assert all(b.get("friction", {}).get("F0_N", 1) > 0 for b in truth["bearings"] if "friction" in b)
    doc = load_model_spec(model_path)
    assert {b.friction.model for b in doc.isolation.bearings if b.friction is not None} == {"none"}
    # the 1 s hold (building at rest): its mean is the drawn offset
    held = load_dataset(ds_path, keep_pre_release=True)
    for t in held.tests:
        hold = t.accelerations_m_s2[t.time_s < 0.7 * layouts.HOLD_S]
        assert np.allclose(hold.mean(axis=0), [off[c] for c in t.channel_names], rtol=0, atol=0.004)


@pytest.mark.parametrize("building, effect", [("frame3", "velocity_dependent_friction"),
                                              ("fps_block", "large_deformation")])
def test_opensees_refuses_laws_it_does_not_model(tmp_path, building, effect):
    pytest.importorskip("openseespy.opensees")
    case = draw_layout_case(building, (effect,), seed=1, n_tests=1, duration_s=2.0, rate_hz=100.0)
    with pytest.raises(NotImplementedError):
        write_layout_case(case, tmp_path, "opensees")
    assert not (tmp_path / "dataset.yaml").exists()


# ------------------------------------------------------------------------ sweep scoring
def _sweep():
    spec = importlib.util.spec_from_file_location("diagnose_sweep", REPO / "scripts" / "diagnose_sweep.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _finding(effect, rd, gain, acc=True, kind="extension"):
    """A stand-in for a diagnosis finding, as the sweep's score reads it."""
    return type("F", (), dict(effect=effect, round=rd, gain=gain, accepted=acc, kind=kind))


def test_sweep_scoring():
    sweep = _sweep()
    F = _finding
    # round 1: two accepted, the larger gain is applied; round 2: the secondary
    found = [F("coulomb_friction", 1, 0.2), F("torsion", 1, 0.5), F("trilinear_hysteresis", 1, 0.9, acc=False),
             F("coulomb_friction", 2, 0.1)]
    s = sweep.score(("torsion", "coulomb_friction"), found, 1.1, "finding")
    assert s["principal"] == "torsion" and s["principal_correct"] and s["secondary_found"]
    assert s["false_findings"] == [] and not s["excess_over_noise_gt3"]
    s = sweep.score(("none",), [F("flexibility", 1, 0.05, kind="removal")], 4.0, "unexplained")
    assert not s["principal_correct"] and s["false_findings"] == ["unsupported:flexibility"]
    assert s["excess_over_noise_gt3"] and s["unexplained_reported"]
    s = sweep.score(("none",), [F("torsion", 1, 0.3, acc=False)], 0.9, "none")
    assert s["principal_correct"] and s["principal"] == "none" and s["secondary_found"] is None
    assert sweep.layout_seed(("none",), 0) != sweep.layout_seed(("torsion",), 0) != \
        sweep.layout_seed(("torsion", "coulomb_friction"), 0)
    # a pair's primary is its larger effect in the data, whatever the listed order
    sizes = {"torsion": 80.0, "coulomb_friction": 800.0}
    found = [F("coulomb_friction", 1, 0.2), F("torsion", 2, 0.8)]
    s = sweep.score(("torsion", "coulomb_friction"), found, 1.3, "finding", sizes)
    assert s["primary"] == "coulomb_friction" and s["principal_correct"] and s["secondary_found"]
    s = sweep.score(("torsion", "coulomb_friction"), found, 1.3, "finding")  # no sizes: the listed order
    assert s["primary"] == "torsion" and not s["principal_correct"] and s["secondary_found"]
    s = sweep.score(("torsion", "coulomb_friction"), found[:1], 1.3, "finding", {"torsion": 9.0,
                                                                                 "coulomb_friction": 1.0})
    assert s["primary"] == "torsion" and not s["principal_correct"] and s["secondary_found"]
    # the diagnosis's principal (the larger contribution to the final model) is scored, not the
    # finding applied first; a removal is named as one
    pair = ("superstructure_flexibility", "trilinear_hysteresis")
    sizes = {"superstructure_flexibility": 162.0, "trilinear_hysteresis": 1027.0}
    found = [F("superstructure_flexibility", 1, 0.47), F("trilinear_hysteresis", 2, 0.54)]
    s = sweep.score(pair, found, 2.2, "unexplained", sizes, "trilinear_hysteresis")
    assert s["principal"] == "trilinear_hysteresis" and s["principal_correct"]
    assert s["applied"] == ["superstructure_flexibility", "trilinear_hysteresis"]
    assert not sweep.score(pair, found, 2.2, "unexplained", sizes)["principal_correct"]
    s = sweep.score(("none",), [F("unsupported:coulomb_friction", 1, 0.1, kind="removal")], 1.0, "finding", {},
                    "unsupported:coulomb_friction")
    assert s["principal"] == "unsupported:coulomb_friction" and not s["principal_correct"]


def test_sweep_case_line_names_the_primary_and_the_sizes():
    sweep = _sweep()
    F = _finding
    head = {"source": "drake", "case": "torsion+coulomb_friction", "building": "frame3", "seed": 2020,
            "wall_time_s": 61.0, "outcome": "finding", "final_excess_over_noise": 1.3}
    sizes = {"torsion": 84.4, "coulomb_friction": 836.9}
    r = {**head, "effect_sizes": sizes,
         **sweep.score(("torsion", "coulomb_friction"), [F("coulomb_friction", 1, 0.2), F("torsion", 2, 0.8)],
                       1.3, "finding", sizes)}
    line = sweep.case_line(r)
    assert "\n" not in line and "principal ok (primary coulomb_friction; sizes torsion 84, coulomb_friction 837" in line
    assert "secondary found" in line and line.endswith("(61 s)")
    single = {**head, "case": "none", **sweep.score(("none",), [], 1.0, "none"), "effect_sizes": {},
              "final_excess_over_noise": 1.0, "outcome": "none"}
    assert "applied nothing: principal ok, excess 1.00 none" in sweep.case_line(single)
    assert "not generated: FPS" in sweep.case_line({**head, "not_generated": "FPS"})


def test_sweep_summary_counts_a_pair_found_in_either_order(tmp_path):
    sweep = _sweep()
    F = _finding
    pair = ("torsion", "coulomb_friction")
    runs = [([F("coulomb_friction", 1, 0.6), F("torsion", 2, 0.2)], "finding"),  # both, secondary first
            ([F("coulomb_friction", 1, 0.6)], "finding"),  # the secondary only
            ([F("torsion", 1, 0.6)], "finding"),  # the secondary missed, the data explained
            ([F("torsion", 1, 0.6)], "unexplained")]  # the secondary missed, the data not explained
    folder = tmp_path / "layout" / "drake" / "+".join(pair)
    folder.mkdir(parents=True)
    for i, (found, outcome) in enumerate(runs):
        rec = {"effects": list(pair), "final_excess_over_noise": 1.0, "wall_time_s": 1.0, "outcome": outcome,
               **sweep.score(pair, found, 1.0, outcome)}
        (folder / f"{i}.json").write_text(json.dumps(rec))
    s = sweep.summarize_layout(tmp_path, [pair], ["drake"])["per_source"]["drake"]
    assert s["principal_correct_rate"] == 0.5 and s["secondary_found_rate"] == 0.5
    assert s["both_found_rate"] == 0.25 and s["secondary_missed_explained"] == 1


def test_sweep_resume_refuses_cases_run_under_other_conditions(tmp_path, capsys):
    sweep = _sweep()
    seed = sweep.layout_seed(("none",), 0)
    done = tmp_path / "layout" / "drake" / "none" / f"{seed}.json"
    done.parent.mkdir(parents=True)
    record = {"effects": ["none"], "source": "drake", "tests": 3, "duration_s": 20.0, "rate_hz": 200.0,
              "nominal": [0.05, 0.1], "max_rounds": 3, "final_excess_over_noise": 1.1, "wall_time_s": 60.0,
              "code": "abc1234", **sweep.score(("none",), [], 1.1, "none")}
    done.write_text(json.dumps(record))
    other = tmp_path / "layout" / "opensees" / "none" / f"{seed}.json"
    other.parent.mkdir(parents=True)
    other.write_text(json.dumps(record | {"source": "opensees", "code": "def5678"}))
    argv = ["--layout", "--effects", "none", "--sources", "drake,opensees", "--draws", "2", "--out", str(tmp_path)]
    # --summarize runs nothing (draw 1 is not run) and counts the finished cases, per source and pooled
    assert sweep.main(argv + ["--summarize"]) == 0
    s = json.loads((tmp_path / "layout" / "summary.json").read_text())["per_source"]
    assert s["drake"]["cases"] == 1 and s["drake"]["false_finding_rate_on_none"] == 0.0
    assert s["drake"]["code"] == ["abc1234"] and s["all"]["cases"] == 2 and s["all"]["code"] == ["abc1234", "def5678"]
    assert "0 layout cases to run" in capsys.readouterr().out
    # same conditions: the finished case is not run again
    assert sweep.resumed_mismatch(done, {"tests": 3, "duration_s": 20.0, "rate_hz": 200.0,
                                         "nominal": [0.05, 0.1], "max_rounds": 3}) is None
    assert sweep.main(argv + ["--tests", "2"]) == 2  # returns before any case is drawn
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(done) in err and "'tests' is 3" in err
    done.write_text("{")
    assert sweep.main(argv) == 2
    assert "not a readable case result" in capsys.readouterr().err


def test_sweep_reports_a_dead_worker_in_one_line(tmp_path, capsys):
    import os
    from concurrent.futures import ProcessPoolExecutor
    sweep = _sweep()
    with ProcessPoolExecutor(1) as pool:
        futs = {pool.submit(os._exit, 9): tmp_path / "case.json"}
        with pytest.raises(SystemExit) as e:
            list(sweep._finished(futs, tmp_path))
    assert e.value.code == 1 and not (tmp_path / "case.json").exists()
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "worker process died" in err and "run the same command again" in err


@pytest.mark.integration
def test_sweep_case_resumes_from_its_checkpoint(tmp_path, monkeypatch):
    """A layout case run with a checkpoint folder stores its fits there; run again, it
    returns the same scores without fitting anything (Fitter.fit raises if called)."""
    sweep = _sweep()
    ckpt = tmp_path / "2000.checkpoint"
    args = (("none",), "drake", 0, 2, 1.0, 100.0, (0.05, 0.10), 1)
    first = sweep.run_layout_one(*args, checkpoint=ckpt)
    assert "error" not in first, first.get("trace")
    assert any(ckpt.glob("*.pkl"))
    log = (tmp_path / "2000.log").read_text().splitlines()  # the progress, beside the checkpoint
    assert any("baseline:" in line for line in log) and any("final:" in line for line in log)
    from drakeiso.diagnose import problem

    def refit(*a, **k):
        raise AssertionError("a checkpointed fit was run again")
    monkeypatch.setattr(problem.Fitter, "fit", refit)
    again = sweep.run_layout_one(*args, checkpoint=ckpt)
    assert "error" not in again, again.get("trace")
    for k in ("principal", "accepted", "baseline_params", "final_params", "final_excess_over_noise"):
        assert again[k] == first[k], k


@pytest.mark.integration
@pytest.mark.parametrize("pair, seed", [(("superstructure_flexibility", "trilinear_hysteresis"), 2013),
                                        (("trilinear_hysteresis", "coulomb_friction"), 2036)])
def test_a_trilinear_branch_at_the_release_reads_as_a_smaller_release(pair, seed):
    """Iwan THM = k2 + EPP(k1 − k2, u_B) + EPP(k0 − k1, u_y): released from u0 > u_B, the
    u_B element unloads elastically while the motion stays within 2·u_B of u0, and the force
    is then k1·(u − s) + EPP(k0 − k1) with s = (1 − ρ)(u0 − u_B), ρ = k2/k1: a BHM released
    from u_B + ρ(u0 − u_B) about a shifted origin, which no accelerometer sees.  On these
    draws (short reverse yield aside) the BHM at that amplitude reads within 1 noise power of
    the THM truth, against the branch's full size (> 100) at the same amplitude."""
    case = draw_layout_case("frame3", pair, seed, n_tests=2, duration_s=6.0, rate_hz=200.0)
    uB, rho = case.truth_params["u_B"], case.truth_params["k2_ratio"]
    thm = synth.measured_channels(case)
    bhm = copy.deepcopy(case)
    for b in bhm.truth.isolation.bearings:
        if b.hysteresis is not None:
            b.hysteresis.model = "BHM"

    def size(c):
        return layouts.size_in_noise_powers(case, thm, synth.measured_channels(c))
    assert size(bhm) > 100
    smaller = dc.replace(bhm, u0_m=[uB + rho * (u - uB) if u > uB else u for u in case.u0_m])
    assert size(smaller) < 1.0


@pytest.mark.integration
def test_sweep_fills_in_the_sizes_of_a_case_finished_without_them(tmp_path):
    """A finished pair case without ``effect_sizes`` (scored in the listed order) gets the sizes
    of its redrawn case and its scores again: Coulomb applied first is then the principal."""
    sweep = _sweep()
    pair = ("torsion", "coulomb_friction")
    settings = dict(building="frame3", effects=list(pair), seed=2020, tests=1, duration_s=1.0, rate_hz=100.0,
                    nominal=[0.05, 0.1], final_excess_over_noise=1.1, outcome="finding")
    findings = [dict(effect="coulomb_friction", round=1, gain=0.2, accepted=True),
                dict(effect="torsion", round=2, gain=0.8, accepted=True)]
    found = [_finding(f["effect"], f["round"], f["gain"]) for f in findings]
    path = tmp_path / "2020.json"
    path.write_text(json.dumps({**settings, "findings": findings, **sweep.score(pair, found, 1.1, "finding")}))
    assert not json.loads(path.read_text())["principal_correct"]
    assert sweep.fill_sizes(path) and not sweep.fill_sizes(path)  # filled once
    r = json.loads(path.read_text())
    case = draw_layout_case("frame3", pair, 2020, n_tests=1, duration_s=1.0, rate_hz=100.0)
    assert r["effect_sizes"] == pytest.approx(layouts.effect_sizes(case), rel=1e-12)
    assert r["effect_sizes"]["coulomb_friction"] > r["effect_sizes"]["torsion"]
    assert r["primary"] == "coulomb_friction" and r["principal_correct"] and r["secondary_found"]


@pytest.mark.integration
def test_opensees_layout_data_are_drakeiso_with_the_ramp_simulated():
    """scripts/compare_sources.py on a flexible, eccentric frame3 case (one 3 s release):
    OpenSees's data (20 ms ramp, anti-alias filter, no noise) and drakeiso's simulation of
    the same truth at OpenSees's stick stiffness differ by less than half the noise power
    the case is given when the ramp is simulated (measured 0.08 on two 6 s releases), and by
    more than 20 noise powers with an instant release."""
    pytest.importorskip("openseespy.opensees")
    spec = importlib.util.spec_from_file_location("compare_sources", REPO / "scripts" / "compare_sources.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    res = mod.compare("frame3", ("superstructure_flexibility", "torsion"), 2011, n_tests=1, duration_s=3.0)
    assert res["ramped"][0] < 0.5 and res["instant"][0] > 20, res

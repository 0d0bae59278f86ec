"""Cheap exact checks of the diagnosis machinery (the hidden-effect tests are in
test_diagnose.py)."""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from drakeiso.diagnose.core import _block_z
from drakeiso.diagnose.ladder import Context, baseline
from drakeiso.diagnose.problem import FitPool, Fitter, noise_sigma
from drakeiso.validation.synth import draw_case, write_case
from drakeiso.diagnose.core import load_inputs


def test_noise_sigma_recovers_white_noise_under_a_slow_signal():
    rng = np.random.default_rng(0)
    t = np.arange(0, 20, 0.01)
    y = np.column_stack([np.sin(2 * np.pi * 0.5 * t) * np.exp(-0.1 * t), 0.3 * np.cos(2 * np.pi * 1.2 * t)])
    sig = np.array([0.02, 0.005])
    est = noise_sigma(y + sig * rng.standard_normal(y.shape))
    assert np.allclose(est, sig, rtol=0.06)


def test_block_z_separates_real_gain_from_noise():
    rng = np.random.default_rng(1)
    n, fs = 4000, 100.0
    noise = {"a": rng.standard_normal((n, 3)), "b": rng.standard_normal((n, 3))}
    other = {k: rng.standard_normal((n, 3)) for k in noise}
    assert abs(_block_z(noise, other, fs, 1.0)) < 3.0  # two equally good models
    worse = {k: v + 0.5 * np.sin(np.arange(n) / fs * 2 * np.pi * 0.5)[:, None] for k, v in noise.items()}
    assert _block_z(worse, noise, fs, 1.0) > 5.0


@pytest.fixture(scope="module")
def small_fitter(tmp_path_factory):
    case = draw_case("frame3", ["sensor_orientation"], 3, n_tests=2, duration_s=2.0)
    d = tmp_path_factory.mktemp("parts")
    model, data = write_case(case, d)
    spec, _, ds = load_inputs(model, data)
    ctx = Context.of(spec, ds, model)
    rung = baseline(spec, ctx, "stripped")
    return case, Fitter(rung, model, ds, 0.005), rung, (model, ds)


@pytest.mark.integration
def test_pool_batches_equal_the_serial_batch(small_fitter):
    """FitPool splits a batch over two processes: each candidate's prediction is the one
    of the serial batch (fixed step), for the whole dataset and for a subset of its tests."""
    import dataclasses as dc
    _, f, rung, (model, ds) = small_fitter
    x = np.array([p.to_unit(v) for p, v in zip(rung.params, rung.values)])
    xs = [np.clip(x + d, 0, 1) for d in (0.0, 0.01, -0.02, 0.03, 0.05)]
    serial, _ = f.predict_units(xs)
    sub = Fitter(rung, model, dc.replace(ds, tests=ds.tests[1:]), 0.005)
    serial_sub, _ = sub.predict_units(xs[:3])
    with FitPool(2, model, ds):
        pooled, _ = f.predict_units(xs)
        pooled_sub, _ = sub.predict_units(xs[:3])
    for a, b in zip(serial + serial_sub, pooled + pooled_sub):
        assert a.keys() == b.keys()
        for k in a:
            assert np.allclose(a[k], b[k], rtol=0, atol=1e-12 * np.max(np.abs(a[k]))), k
    assert FitPool.active is None


@pytest.mark.integration
def test_grouped_jacobian_equals_column_by_column_differences(small_fitter):
    """Per-test u0 share one perturbed candidate; the columns must equal separate runs."""
    _, f, rung, _ = small_fitter
    x = np.array([p.to_unit(v) for p, v in zip(rung.params, rung.values)])
    (pred0,), (v0,) = f.predict_units([x])
    J = f.jacobian(x, pred0)
    r0 = f.res.stack(f.residual_of(pred0, v0))
    for i in range(len(x)):
        xi = x.copy()
        h = 2e-3 if x[i] + 2e-3 <= 1 else -2e-3
        xi[i] += h
        (p,), (v,) = f.predict_units([xi])
        col = (f.res.stack(f.residual_of(p, v)) - r0) / h
        assert np.allclose(J[:, i], col, rtol=1e-9, atol=1e-9 * np.max(np.abs(col)) + 1e-12), rung.params[i].name


def test_orientation_correction_reads_the_perpendicular_direction(small_fitter):
    """ŷ = cos φ·a_d + sin φ·a_d⊥: φ = π flips the channel, φ = π/2 reads the shadow."""
    _, f, rung, _ = small_fitter
    x = np.array([p.to_unit(v) for p, v in zip(rung.params, rung.values)])
    (pred,), _ = f.predict_units([x])
    k = f.res.tests[0]
    own, perp = f.res.split(k, pred[k])
    c = f.res.channels[k][0]
    i = 0
    flip = f.res.oriented(pred, {c: math.pi})[k][:, i]
    quarter = f.res.oriented(pred, {c: math.pi / 2})[k][:, i]
    assert np.allclose(flip, -own[:, i], atol=1e-12 * np.max(np.abs(own[:, i])))
    assert np.allclose(quarter, perp[c], atol=1e-12 * np.max(np.abs(own[:, i])) + 1e-12)
    only = f.res.oriented(pred, {f"{c}@{k}": math.pi})
    assert np.allclose(only[k][:, i], -own[:, i])
    k2 = f.res.tests[1]
    assert np.allclose(only[k2][:, i], f.res.split(k2, pred[k2])[0][:, i])


def test_turned_channel_angle_from_a_quiet_channel():
    """The orientation evidence's angle: a quiet transverse channel whose own prediction is
    small and nearly proportional to the perpendicular one (torsion) and that reads the
    perpendicular motion (a sensor turned by 90°) is found turned by 90°, and a channel read
    as cos φ·a_d + sin φ·a_d⊥ by its φ, to the scan's step; a free regression of the residual
    on (own, perp) is ill-conditioned there and gives the wrong angle."""
    from drakeiso.diagnose.evidence import ORIENTATION_SCAN_DEG, _turned_fit

    rng = np.random.default_rng(4)
    t = np.arange(0, 12, 0.01)
    perp = 0.4 * np.exp(-0.2 * t) * np.sin(2 * np.pi * 0.5 * t)
    own = 0.003 * perp + 1e-4 * np.sin(2 * np.pi * 2.7 * t)
    meas = perp + 0.004 * rng.standard_normal(t.size)
    phi, r2 = _turned_fit(meas, own, perp, 10)
    assert abs(math.degrees(phi) - 90.0) <= ORIENTATION_SCAN_DEG and r2 > 0.99
    E = own - meas  # the residual's regression on both predictions (the angle from its coefficients)
    (a, b), *_ = np.linalg.lstsq(np.column_stack([own, perp]), E, rcond=None)
    assert abs(math.degrees(math.atan2(-b, 1.0 - a)) - 90.0) > 30.0
    own2 = 0.3 * np.exp(-0.2 * t) * np.cos(2 * np.pi * 0.5 * t + 0.4)
    for deg in (-135.0, -40.0, 25.0, 180.0):
        m = math.cos(math.radians(deg)) * own2 + math.sin(math.radians(deg)) * perp
        phi, r2 = _turned_fit(m + 0.002 * rng.standard_normal(t.size), own2, perp, 0)
        assert abs(math.remainder(math.degrees(phi) - deg, 360.0)) <= ORIENTATION_SCAN_DEG and r2 > 0.95


def test_a_flipped_channel_read_on_both_sides_of_180_degrees():
    """A sensor mounted backwards reads −a_d: in one test the scan's best angle can be +176°
    and in the other −180°.  The orientation evidence takes their median on the circle,
    178°, finds the channel turned in both tests, and scores it by r² (≈ 1, the channel
    carrying all the excess); the plain median of the two, −2°, is 178° from both."""
    from types import SimpleNamespace
    from drakeiso.diagnose.evidence import ORIENTATION_SCAN_DEG, _orientation

    rng = np.random.default_rng(7)
    t = np.arange(0, 8, 0.005)
    own = 0.3 * np.exp(-0.15 * t) * np.cos(2 * np.pi * 0.45 * t)
    perp = 0.3 * np.exp(-0.15 * t) * np.sin(2 * np.pi * 0.45 * t + 0.3)
    tests, meas = ["a", "b"], {}
    for k, deg in zip(tests, (176.0, -179.5)):
        m = math.cos(math.radians(deg)) * own + math.sin(math.radians(deg)) * perp
        meas[k] = (m + 0.002 * rng.standard_normal(t.size))[:, None]
    inp = SimpleNamespace(tests=tests, channels={k: ["c1"] for k in tests}, meas=meas,
                          pred={k: own[:, None] for k in tests}, perp={k: {"c1": perp} for k in tests},
                          guard={k: 0 for k in tests})
    S = SimpleNamespace(inp=inp, ex={k: np.array([1.0]) for k in tests}, total_ex=2.0)
    out = {}
    _orientation(S, out)
    ev = out["sensor_orientation"]
    assert ev.numbers["channel"] == "c1" and ev.numbers["tests"] == tests
    assert abs(math.remainder(ev.numbers["angle_deg"] - 178.0, 360.0)) <= ORIENTATION_SCAN_DEG
    assert ev.score > 0.99


@pytest.fixture(scope="module")
def layout_trilinear(tmp_path_factory):
    """A frame3 layout documented with per-bearing errors, its calibrated baseline with
    stiffness scales and centre shifts away from 1 and 0, and that rung extended by the
    trilinear hysteresis."""
    from drakeiso.diagnose.ladder import EXTENSIONS
    from drakeiso.validation.layouts import draw_layout_case, write_layout_case

    case = draw_layout_case("frame3", ("none",), 5, n_tests=2, duration_s=1.0, rate_hz=100.0)
    model, data = write_layout_case(case, tmp_path_factory.mktemp("tri"), "drake")
    spec, _, ds = load_inputs(model, data)
    ctx = Context.of(spec, ds, model)
    rung = baseline(spec, ctx)
    names = [p.name for p in rung.params]
    for n, v in (("k1_scale", 1.07), ("k0_scale", 0.95), ("u_y_scale", 1.1)):
        rung.values[names.index(n)] = v
    i = names.index("k1_centre_y")
    rung.values[i] = 0.8 * rung.params[i].upper
    return ctx, rung, EXTENSIONS["trilinear_hysteresis"].extend(rung, ctx)


def test_trilinear_layout_keeps_k2_over_k1_bearing_by_bearing(layout_trilinear):
    """The layout's trilinear extension: k2 = ρ·k1 in every rubber bearing, with k1 as the
    calibration made it (group scale and centre-of-stiffness shift), so a truth with one
    ratio per group is in the model."""
    from drakeiso.diagnose.ladder import K2_START_RATIO
    from drakeiso.identify.params import apply_paths

    _, _, rt = layout_trilinear
    names = [p.name for p in rt.params]
    v = rt.values.copy()
    v[names.index("k2_ratio")] = 0.6
    spec = apply_paths(rt.spec, rt.params, v)
    hs = [b.hysteresis for b in spec.isolation.bearings if b.hysteresis is not None and b.hysteresis.model == "THM"]
    k1 = np.array([h.k1_N_per_m for h in hs])
    assert len(hs) >= 4 and np.ptp(k1) > 0.01 * np.mean(k1)
    assert np.allclose([h.k2_N_per_m / h.k1_N_per_m for h in hs], 0.6 * K2_START_RATIO, rtol=1e-12)


def test_lumped_trilinear_starts_scan_k2(tmp_path):
    """The lumped device's trilinear starts: four u_B (three factors on its start and 0.9×
    the smallest release amplitude), each with k2/k1 at its start and at 0.65× it, the frequency f2 by the square root (k ∝ f²); each adjusted start's
    amplitudes keep the bilinear restoring force at the release, u0 = u_B + (u0_b − u_B)/ρ
    with ρ = (f2/f1)² of that start (or at their bound)."""
    from drakeiso.diagnose.ladder import EXTENSIONS
    from drakeiso.identify.params import TEST_U0_PATH

    case = draw_case("solarino", ["none"], 2, n_tests=2, duration_s=1.0)
    model, data = write_case(case, tmp_path)
    spec, _, ds = load_inputs(model, data)
    ctx = Context.of(spec, ds, model)
    rt = EXTENSIONS["trilinear_hysteresis"].extend(baseline(spec, ctx, "stripped"), ctx)
    names = [p.name for p in rt.params]
    f1, f2, ub = names.index("f1"), names.index("f2"), names.index("u_B")
    starts = EXTENSIONS["trilinear_hysteresis"].starts(rt, [rt.values], ctx)
    assert len(starts) == 16
    r0 = (rt.values[f2] / rt.values[f1]) ** 2
    assert 0.3 < r0 < 1.0
    ratios = sorted({round((v[f2] / v[f1]) ** 2, 9) for v in starts})
    assert ratios == pytest.approx([0.65 * r0, r0], rel=1e-8)
    u0 = [i for i, p in enumerate(rt.params) if p.path == TEST_U0_PATH]
    moved = 0
    for plain, adj in zip(starts[::2], starts[1::2]):
        rho = (plain[f2] / plain[f1]) ** 2
        for i in u0:
            want = plain[ub] + (plain[i] - plain[ub]) / rho if plain[i] > plain[ub] else plain[i]
            want = min(max(want, rt.params[i].lower), rt.params[i].upper)
            assert adj[i] == pytest.approx(want, rel=1e-12)
            moved += adj[i] != plain[i]
    assert moved > 0
    smallest = min(rt.values[i] for i in u0)
    assert {round(v[ub], 12) for v in starts} >= {round(0.9 * smallest, 12)}


def test_a_start_the_model_refuses_does_not_set_the_step(layout_trilinear):
    """_rung_step of a flexible trilinear rung from two starts, one valid and one whose u_B is
    below u_y (a model refuses it: InputError): the step is the valid start's alone, and no
    error escapes (the fit rejects the refused start unsimulated)."""
    from drakeiso.diagnose.core import _rung_step
    from drakeiso.diagnose.ladder import EXTENSIONS
    from drakeiso.errors import InputError
    from drakeiso.identify.params import apply_paths
    from drakeiso.io.model_file import model_from_spec

    ctx, rung, _ = layout_trilinear
    flex = EXTENSIONS["superstructure_flexibility"].extend(rung, ctx)
    rt = EXTENSIONS["trilinear_hysteresis"].extend(flex, ctx)
    names = [p.name for p in rt.params]
    bad = rt.values.copy()
    i = names.index("u_B")
    bad[i] = rt.params[i].lower
    bad[names.index("u_y_scale")] = rt.params[names.index("u_y_scale")].upper
    with pytest.raises(InputError, match="u_B"):
        model_from_spec(apply_paths(rt.spec, rt.params, bad), ctx.model_path)
    h = _rung_step(rt, ctx.model_path, 0.005, [rt.values])
    assert 0 < h <= 0.005
    assert _rung_step(rt, ctx.model_path, 0.005, [bad, rt.values]) == h


def test_trilinear_starts_keep_the_release_force(layout_trilinear):
    """Each adjusted trilinear start (four u_B, each with two k2/k1) has the bilinear
    start's restoring force at the release (Iwan backbones written here: BHM k1·u +
    (k0 − k1)·u_y, THM k2·u + (k1 − k2)·u_B + (k0 − k1)·u_y past u_B) in every rubber
    bearing, and is paired with the plain start; an amplitude that the reading's tolerance
    stops short is at its bound, with less force."""
    from drakeiso.diagnose.ladder import EXTENSIONS
    from drakeiso.identify.params import TEST_U0_PATH, apply_paths

    ctx, rung, rt = layout_trilinear
    starts = EXTENSIONS["trilinear_hysteresis"].starts(rt, [rt.values], ctx)
    assert len(starts) == 16  # u_B × 4, k2/k1 × 2, each plain and adjusted
    names = [p.name for p in rt.params]
    k2 = names.index("k2_ratio")
    assert sorted({round(v[k2], 12) for v in starts}) == [round(0.65 * rt.values[k2], 12), round(rt.values[k2], 12)]
    u0 = [i for i, p in enumerate(rt.params) if p.path == TEST_U0_PATH]
    moved = clipped = 0
    for plain, adj in zip(starts[::2], starts[1::2]):
        others = [i for i in range(len(names)) if i not in u0]
        assert np.array_equal(plain[others], adj[others])
        spec = apply_paths(rt.spec, rt.params, adj)
        for b in spec.isolation.bearings:
            h = b.hysteresis
            if h is None or h.model != "THM":
                continue
            for i in u0:
                ub, ua = plain[i], adj[i]
                if ub <= h.u_B_m:
                    assert ua == ub
                    continue
                f_bhm = h.k1_N_per_m * ub + (h.k0_N_per_m - h.k1_N_per_m) * h.u_y_m
                f_thm = (h.k2_N_per_m * ua + (h.k1_N_per_m - h.k2_N_per_m) * h.u_B_m
                         + (h.k0_N_per_m - h.k1_N_per_m) * h.u_y_m)
                if ua == rt.params[i].upper:
                    clipped += 1
                    assert f_thm < f_bhm
                else:
                    moved += 1
                    assert f_thm == pytest.approx(f_bhm, rel=1e-6)
    assert moved > 0 and clipped > 0


@pytest.mark.integration
def test_torsion_of_a_lumped_device_without_torsional_radius_batches(tmp_path):
    """The torsion extension of a lumped device documented with no torsional radius (the
    Solarino files) adds ρ, which makes the device four points: the rung's diagram must be
    built with them, so that a batch of candidates simulates, each as it does alone."""
    from drakeiso.diagnose.ladder import EXTENSIONS
    import re
    case = draw_case("solarino", ["none"], 2, n_tests=1, duration_s=1.0)
    model, data = write_case(case, tmp_path)
    text = Path(model).read_text()
    Path(model).write_text(re.sub(r"torsional_radius_m: [0-9.e+-]+", "torsional_radius_m: 0.0", text))
    spec, _, ds = load_inputs(model, data)
    assert spec.isolation.lumped.torsional_radius_m == 0
    ctx = Context.of(spec, ds, model)
    rt = EXTENSIONS["torsion"].extend(baseline(spec, ctx, "stripped"), ctx)
    f = Fitter(rt, model, ds, 0.005)
    x = np.array([p.to_unit(v) for p, v in zip(rt.params, rt.values)])
    i = [p.name for p in rt.params].index("e_y")
    xs = [x, np.where(np.arange(len(x)) == i, 0.8, x)]
    batch, _ = f.predict_units(xs)
    for xi, b in zip(xs, batch):
        (alone,), _ = f.predict_units([xi])
        for k in alone:
            assert np.allclose(b[k], alone[k], rtol=0, atol=1e-9 * np.max(np.abs(alone[k])))
    k = ds.tests[0].name
    assert not np.allclose(batch[0][k], batch[1][k])  # the eccentricity changes the prediction


def test_velocity_dependent_friction_starts_keep_the_mean_friction():
    """μ(v) starts: each scanned slow-to-fast ratio ρ comes with the Coulomb level scaled by
    2/(1 + ρ) (the cycle-mean friction (1 + ρ)/2·level unchanged); for pendulum bearings the
    scanned μ_slow keeps its ratio to the new μ."""
    import types

    from drakeiso.diagnose.ladder import EXTENSIONS

    ext = EXTENSIONS["velocity_dependent_friction"]

    def P(name, lo, hi):
        return types.SimpleNamespace(name=name, lower=lo, upper=hi)

    lumped = types.SimpleNamespace(params=[P("u_d0", 1e-4, 0.05), P("slow_to_fast", 0.1, 1.0), P("v_ref", 0.005, 0.5)])
    starts = ext.starts(lumped, [np.array([0.0028, 0.6, 0.05])], None)
    for v, rho in zip(starts, (0.3, 0.6, 0.84)):
        np.testing.assert_allclose(v, [0.0028 * 2 / (1 + rho), rho, 0.05], rtol=1e-12)
    fps = types.SimpleNamespace(params=[P("mu", 0.005, 0.3), P("mu_slow", 0.0, 0.3), P("v_ref", 0.005, 0.5)])
    v = ext.starts(fps, [np.array([0.03, 0.015, 0.05])], None)[0]  # μ_slow × 0.5: ρ = 0.25
    np.testing.assert_allclose(v, [0.03 * 2 / 1.25, 0.25 * 0.03 * 2 / 1.25, 0.05], rtol=1e-12)


def test_pool_worker_exits_with_its_parent(tmp_path):
    """A pool worker whose diagnosis is killed (SIGKILL: no shutdown) ends by itself within
    a few poll periods instead of simulating on for nobody."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path
    script = tmp_path / "parent.py"
    script.write_text(
        "import multiprocessing as mp, sys, time\n"
        "from drakeiso.optimize import _exit_with_parent\n"
        "def child(parent):\n"
        "    _exit_with_parent(parent, 0.1)\n"
        "    time.sleep(120)\n"
        "if __name__ == '__main__':\n"
        "    import os\n"
        "    p = mp.get_context('spawn').Process(target=child, args=(os.getpid(),))\n"
        "    p.start()\n"
        "    print(p.pid, flush=True)\n"
        "    time.sleep(120)\n")
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    child = int(parent.stdout.readline())
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()

    def alive():  # a zombie (exited, not yet reaped by whoever adopted it) counts as gone
        try:
            return Path(f"/proc/{child}/stat").read_text().split(")")[-1].split()[0] != "Z"
        except (FileNotFoundError, ProcessLookupError):
            return False
    for _ in range(150):
        if not alive():
            break
        time.sleep(0.1)
    else:
        os.kill(child, signal.SIGKILL)
        raise AssertionError("the worker outlived its parent by 15 s")


@pytest.mark.integration
def test_truth_runs_resolve_a_flexible_buildings_small_channels():
    """The hidden-effect data must be the truth's response, not its integration error: on
    the five-test benchmark's flexible draw (release 1, 4 s) every channel of the truth run
    (synth.truth_config: Newmark at 0.1 ms for this model) and of the error-controlled RK3
    truth of the models Newmark cannot step (synth.rk3_truth_config) is within 10 % of the
    2 % noise of scipy's RK45 at rtol 1e-8 (drakeiso.validation.peers.scipy_release, an
    independent integration of the continuous equations).  With a 5 ms step cap the RK3
    truth's base y channels are 15 % of their scale off (0.31 over 10 s)."""
    from drakeiso.validation.peers import scipy_release
    from drakeiso.validation.synth import BUILDINGS, rk3_truth_config, truth_config
    from drakeiso.diagnose.problem import perpendicular_sensors
    from drakeiso.io.model_file import model_from_spec
    from drakeiso.newmark import NewmarkConfig
    from drakeiso.simulate import Excitation, simulate
    case = draw_case("solarino", ["superstructure_flexibility"], 31, n_tests=5, duration_s=4.0)
    model = model_from_spec(perpendicular_sensors(case.truth), BUILDINGS["solarino"])
    assert isinstance(truth_config(model, 0.01), NewmarkConfig)
    real = [i for i, n in enumerate(model.sensor_names()) if "~" not in n]
    ref = scipy_release(model, case.u0_m[0], 4.0, 0.01, direction=case.direction).sensor_accelerations_m_s2[:, real]
    sd = ref.std(axis=0)
    scale = np.maximum(sd, 0.1 * sd.max())  # the diagnosis's normalisation (problem.Residuals)
    for config in (truth_config(model, 0.01), rk3_truth_config(model)):
        run = simulate(model, Excitation.release(case.u0_m[0], case.direction), 4.0, output_dt_s=0.01,
                       config=config).sensor_accelerations_m_s2[:, real]
        err = np.sqrt(np.mean((run - ref) ** 2, axis=0)) / scale
        assert err.max() < 0.1 * case.noise, (type(config).__name__,
                                             dict(zip([model.sensor_names()[i] for i in real], err.round(5))))


def test_evidence_sentences_are_well_formed(small_fitter):
    """Every effect of the vocabulary gets a score in [0, 1] and one sentence, without empty
    clauses ("; ;") between its parts."""
    from drakeiso.diagnose.evidence import evidence
    from drakeiso.diagnose.ladder import EXTENSIONS
    from drakeiso.io.model_file import load_model

    _, f, rung, (model, ds) = small_fitter
    fit = f.fit(max_iter=0)
    ev, feats = evidence(fit, f, Context.of(rung.spec, ds, model), load_model(model))
    assert set(ev) == set(EXTENSIONS)
    for e in ev.values():
        assert 0.0 <= e.score <= 1.0, e
        assert e.text and "; ;" not in e.text and ";;" not in e.text and "\n" not in e.text, e.text
    assert feats["dominant_frequency_hz"] > 0


def test_fitter_reads_a_recorded_hold_on_its_measured_channels(small_fitter):
    """A dataset whose tests carry the hold before the release (TestData.pre_release_m_s2,
    e.g. from the OpenSees generator's release_time_s): the diagnosis's problem has
    perpendicular shadow sensors with no record, and its hold is the recorded columns of
    the measured channels alone, sample for sample."""
    import dataclasses as dc
    _, _, rung, (model, ds) = small_fitter
    rng = np.random.default_rng(4)
    tests = [dc.replace(t, pre_release_m_s2=rng.standard_normal((7, len(t.channel_names)))) for t in ds.tests]
    f = Fitter(rung, model, dc.replace(ds, tests=tests), 0.005)
    for t in tests:
        held = f.problem.fit_held(t)
        measured = f.problem.fit_measured(t)
        assert held.shape == (7, measured.shape[1])
        cols = [t.channel_names.index(c) for c in f.problem.fit_channels(t) if not c.endswith("~perp")]
        assert np.array_equal(held, t.pre_release_m_s2[:, cols])
        assert np.array_equal(measured, t.accelerations_m_s2[:, cols])


def test_a_channel_without_noise_is_floored_at_the_arrays_noise():
    """A channel that carries no noise of its own (its record exactly smooth) gets the noise
    floor problem.NOISE_FLOOR × the median of the test's channels, not its own ~0: its
    residual cannot read as an excess of 1e25 over the noise."""
    import dataclasses as dc
    from drakeiso.diagnose.problem import NOISE_FLOOR, Residuals
    rng = np.random.default_rng(2)
    t = np.arange(0, 10, 0.01)
    y = np.column_stack([np.sin(2 * np.pi * 0.5 * t) + 0.02 * rng.standard_normal(t.size),
                         np.cos(2 * np.pi * 0.5 * t) + 0.03 * rng.standard_normal(t.size),
                         1e-6 * np.sin(2 * np.pi * 0.5 * t)])
    test = dc.make_dataclass("T", ["name", "channel_names", "accelerations_m_s2", "sample_rate_hz"])(
        "a", ["c1", "c2", "c3"], y, 100.0)
    ds = dc.make_dataclass("D", ["tests"])([test])
    res = Residuals(ds, {"a": ["c1", "c2", "c3"]}, set())
    raw = noise_sigma(y)
    sigma = res.sigma["a"] * res.scale["a"]
    assert raw[2] < 1e-6 * raw[0]
    assert sigma[:2] == pytest.approx(raw[:2], rel=1e-12)
    assert sigma[2] == pytest.approx(NOISE_FLOOR * np.median(raw), rel=1e-12)


BLOCK = """\
name: block
floors:
  - {name: base, mass_kg: 2.0e5, rotational_inertia_kg_m2: 1.7e6, elevation_m: 0.0}
superstructure: {model: rigid, dofs: [x, y, rz]}
isolation:
  bearings:
    - {name: R1, position_m: [-3.0, -2.0], viscous_N_s_per_m: 1.0e4, hysteresis: {model: BHM, k0_N_per_m: 1.0e6, k1_N_per_m: 4.0e5, u_y_m: 0.01}}
    - {name: R2, position_m: [3.0, -2.0], viscous_N_s_per_m: 1.0e4, hysteresis: {model: BHM, k0_N_per_m: 1.0e6, k1_N_per_m: 4.0e5, u_y_m: 0.01}}
    - {name: R3, position_m: [3.0, 2.0], viscous_N_s_per_m: 1.0e4, hysteresis: {model: BHM, k0_N_per_m: 1.0e6, k1_N_per_m: 4.0e5, u_y_m: 0.01}}
    - {name: R4, position_m: [-3.0, 2.0], viscous_N_s_per_m: 1.0e4, hysteresis: {model: BHM, k0_N_per_m: 1.0e6, k1_N_per_m: 4.0e5, u_y_m: 0.01}}
sensors:
  - {name: A1x, floor: base, position_m: [-3.5, -2.5], direction: [1, 0]}
  - {name: A2x, floor: base, position_m: [3.5, 2.5], direction: [1, 0]}
"""


BLOCK_SLIDERS = BLOCK.replace("sensors:", """\
    - {name: S1, position_m: [0.0, -2.0], friction: {model: CCFM, friction_force_N: 1.5e4, stick_stiffness_N_per_m: 2.0e9}}
    - {name: S2, position_m: [0.0, 2.0], friction: {model: CCFM, friction_force_N: 1.5e4, stick_stiffness_N_per_m: 2.0e9}}
sensors:""")
"""BLOCK with two Coulomb sliders (1.5 % of the weight each, stick stiffness 2e9 N/m: a
22 Hz stick mode of the block)."""


def _opensees_block(tmp_path, ramp_s=0.0, text=BLOCK, ramps=(0.0,), **opensees):
    """One OpenSees release of BLOCK (u0 0.08 m along x, 2 s after a 0.5 s hold, its own
    Newmark, an 80 Hz zero-phase anti-alias filter, 200 Hz, no noise, a linear release
    ramp of ``ramp_s`` s) and drakeiso's releases of the same truth with each ramp of
    ``ramps`` (s); returns (the dataset, {ramp: {test: drakeiso's predicted channels}})."""
    from drakeiso.validation.peers import opensees_available
    if not opensees_available():
        pytest.skip("openseespy.opensees cannot be imported")
    from drakeiso.io.dataset import load_dataset
    from drakeiso.io.model_file import load_model
    from drakeiso.simulate import Excitation, simulate
    from drakeiso.validation.opensees_data import make_opensees_release_dataset
    path = tmp_path / "block.yaml"
    path.write_text(text)
    model = load_model(path)
    man = make_opensees_release_dataset(path, tmp_path / "data", [(0.08, (1.0, 0.0))],
                                        duration_s=opensees.pop("duration_s", 2.0), antialias_hz=80.0,
                                        pre_release_s=0.5, release_ramp_s=ramp_s, **opensees)
    ds = load_dataset(man)
    (t,) = ds.tests
    cols = [model.sensor_names().index(c) for c in t.channel_names]
    pred = {}
    for T in ramps:
        sim = simulate(model, Excitation.release(0.08, (1.0, 0.0), ramp_s=T), (t.n_samples - 1) / t.sample_rate_hz,
                       output_dt_s=1.0 / t.sample_rate_hz).sensor_accelerations_m_s2
        pred[T] = {t.name: sim[:, cols]}
    return ds, pred


def test_ramped_release_matches_opensees_ramped_releases(tmp_path):
    """OpenSees releases of BLOCK with a 20 ms linear ramp of the holding force: drakeiso's
    release simulated with the same ramp (drakeiso.simulate.Excitation.release_ramp_s)
    matches them to NRMSE < 0.005, at least 5× closer than with no ramp or a 30 ms one."""
    from drakeiso.diagnose.problem import Residuals
    ds, pred = _opensees_block(tmp_path, ramp_s=0.02, ramps=(0.0, 0.02, 0.03))
    (t,) = ds.tests
    res = Residuals(ds, {t.name: list(t.channel_names)}, set())
    err = {T: res.nrmse(res.of(p, {})) for T, p in pred.items()}
    assert err[0.02] < 0.005, err
    assert err[0.0] > 5 * err[0.02] and err[0.03] > 5 * err[0.02], err


def test_ramped_release_matches_opensees_slider_transients(tmp_path):
    """OpenSees releases of BLOCK_SLIDERS with a 20 ms ramp of the holding force, both
    simulators at the same stick stiffness (with no ramp they agree to NRMSE 0.0045): the
    simulated ramp matches them to NRMSE < 0.012 at the true ramp (measured 0.0091; with no
    ramp 0.33).  The sliders hold the
    block until the force has dropped below their friction, and their stick–slip transients
    at the later reversals are the building's own, which no reading of an instant release
    through a ramp gives."""
    from drakeiso.diagnose.problem import Residuals
    ds, pred = _opensees_block(tmp_path, ramp_s=0.02, text=BLOCK_SLIDERS, duration_s=4.0, ramps=(0.0, 0.02),
                               stick_stiffness_N_per_m=2.0e9)
    (t,) = ds.tests
    res = Residuals(ds, {t.name: list(t.channel_names)}, set())
    err = {T: res.nrmse(res.of(p, {})) for T, p in pred.items()}
    assert err[0.02] < 0.012 and err[0.0] > 10 * err[0.02], err


def _block_slider_releases(tmp_path, truth, seed):
    """Two drakeiso releases (u0 0.08 and 0.06 m along x, 3 s at 200 Hz, 1 % noise, numpy
    seed ``seed``) of the model file ``truth``; returns the dataset manifest's path."""
    from drakeiso.io.dataset import Dataset, TestData, write_dataset
    from drakeiso.io.model_file import load_model
    from drakeiso.simulate import Excitation, simulate
    model = load_model(truth)
    rng = np.random.default_rng(seed)
    tests = []
    for name, u0 in (("r1", 0.08), ("r2", 0.06)):
        res = simulate(model, Excitation.release(u0, (1.0, 0.0)), 3.0, output_dt_s=0.005)
        y = res.sensor_accelerations_m_s2
        tests.append(TestData(name, "release", res.time_s, res.sensor_names,
                              y + 0.01 * np.std(y) * rng.standard_normal(y.shape), direction=[1.0, 0.0],
                              initial_displacement_m=u0))
    data = write_dataset(tmp_path / "data.yaml", Dataset("block-sliders", tests))
    return data


@pytest.mark.integration
def test_line_scan_continues_a_creeping_stick_stiffness(tmp_path):
    """Fitter's line scan (the baseline's, on k_stick_scale): drakeiso releases of
    BLOCK_SLIDERS with the true stick stiffness ρ = 5.33× the documented one; from a factor
    of 2, where LM is stopped, the scan's batch (the factor's range, 0.03–30) finds a lower
    cost, and the fit continued from it ends at ρ; at the truth it finds nothing better.
    The block's stick mode (22 Hz) is hardly damped, so the objective along the factor is a
    needle (cost 3.0 at the truth, 58–65 at ±12 %): ρ is a point of the scan's grid,
    0.03·1000^(15/20)."""
    from drakeiso.diagnose.ladder import stick_coordinates
    truth = tmp_path / "truth.yaml"
    truth.write_text(BLOCK_SLIDERS)
    doc = tmp_path / "block.yaml"
    rho = 0.03 * 1000.0 ** (15 / 20)
    doc.write_text(BLOCK_SLIDERS.replace("stick_stiffness_N_per_m: 2.0e9", f"stick_stiffness_N_per_m: {2.0e9 / rho!r}"))
    data = _block_slider_releases(tmp_path, truth, 7)
    spec, _, ds = load_inputs(doc, data)
    ctx = Context.of(spec, ds, doc)
    rung = baseline(spec, ctx)
    (i,) = stick_coordinates(rung)
    f = Fitter(rung, doc, ds, 0.005)

    def start(k):
        v = rung.values.copy()
        v[i] = k
        return v
    x2 = np.array([p.to_unit(v) for p, v in zip(rung.params, start(2.0))])
    (pred,), (val,) = f.predict_units([x2])
    r = f.res.stack(f.residual_of(pred, val))
    found = f._line_scan(i, 0.5 * float(r @ r), x2)
    assert found is not None and found[0] < 0.5 * float(r @ r)
    assert abs(math.log(rung.params[i].from_unit(found[1][i]) / rho)) < abs(math.log(2.0 / rho))
    stopped = f.fit(starts=[start(2.0)], max_iter=0)
    scanned = f.fit(starts=[start(2.0)], max_iter=0, line_scan=[i])
    k_stopped, k_scanned = stopped.rung.values[i], scanned.rung.values[i]
    assert k_stopped == pytest.approx(2.0) and abs(math.log(k_scanned / rho)) < 0.02, k_scanned
    assert scanned.cost < stopped.cost
    x4 = np.array([p.to_unit(v) for p, v in zip(rung.params, start(rho))])
    (pred,), (val,) = f.predict_units([x4])
    r = f.res.stack(f.residual_of(pred, val))
    assert f._line_scan(i, 0.5 * float(r @ r), x4) is None


def test_residuals_leave_out_the_anti_aliased_release_samples(tmp_path):
    """OpenSees-made releases (its own Newmark, an 80 Hz zero-phase anti-alias filter before
    200 Hz, no noise) of a block on four rubber bearings against drakeiso's simulation of
    the same truth: with the samples of problem.RELEASE_GUARD_S left out the residual is the
    two simulators' difference (NRMSE < 2e-3; measured 1.0e-3); with them the filter's smear
    of the release step makes it more than 10× that (measured 0.046)."""
    from drakeiso.diagnose.problem import RELEASE_GUARD_S, Residuals
    ds, pred = _opensees_block(tmp_path)
    pred = pred[0.0]
    (t,) = ds.tests
    assert int(np.ceil(RELEASE_GUARD_S * t.sample_rate_hz - 1e-9)) == 3
    guarded = Residuals(ds, {t.name: list(t.channel_names)}, set())
    nrmse_guarded = guarded.nrmse(guarded.of(pred, {}))
    unguarded = Residuals(ds, {t.name: list(t.channel_names)}, set())
    unguarded.guard = {t.name: 0}
    nrmse_unguarded = unguarded.nrmse(unguarded.of(pred, {}))
    assert nrmse_guarded < 2e-3, nrmse_guarded
    assert nrmse_unguarded > 10 * nrmse_guarded, (nrmse_unguarded, nrmse_guarded)


def _bare_diagnoser(model, data, tag):
    """A Diagnoser with its inputs loaded and no fit run (to call its steps one by one), and
    the fit context."""
    from drakeiso.diagnose.core import DiagnoseOptions, Diagnoser
    d = Diagnoser(DiagnoseOptions(workers=1), log=None)
    d.model_path = model
    d.file_spec, d.file_model, d.ds = load_inputs(model, data)
    d.input_hash, d.simulations = tag, 0
    return d, Context.of(d.file_spec, d.ds, model)


@pytest.mark.integration
def test_staged_start_fits_only_the_new_coordinates_and_the_amplitudes(tmp_path):
    """Diagnoser._staged on drakeiso releases of a frame3 layout with a trilinear truth: one
    staged start from the documented values and one with the stick factor at the current
    optimum's (4, not the default 1).  In each, only u_B, k2/k1, the release amplitudes and
    the ramp move, every other coordinate stays exactly at its start, and the staged cost is
    below the best of the scanned starts it came from."""
    from drakeiso.diagnose.core import _rung_step
    from drakeiso.diagnose.ladder import EXTENSIONS, stick_coordinates
    from drakeiso.identify.params import TEST_U0_PATH
    from drakeiso.diagnose.problem import RELEASE_RAMP_PATH
    from drakeiso.validation.layouts import draw_layout_case, write_layout_case

    case = draw_layout_case("frame3", ("trilinear_hysteresis",), 5, n_tests=2, duration_s=2.0, rate_hz=100.0)
    model, data = write_layout_case(case, tmp_path, "drake")
    d, ctx = _bare_diagnoser(model, data, "staged")
    doc = baseline(d.file_spec, ctx)
    cur = baseline(d.file_spec, ctx)
    (i_stick,) = stick_coordinates(cur)
    names = [p.name for p in cur.params]
    cur.values[i_stick] = 4.0
    cur.values[names.index("k1_scale")] = 1.07
    ext = EXTENSIONS["trilinear_hysteresis"]
    r_c = ext.extend(cur, ctx)
    known = set(names)
    nominal = np.array([doc.named().get(p.name, v) for p, v in zip(r_c.params, r_c.values)])
    staged = d._staged(ext, r_c, nominal, known, ctx)
    assert len(staged) == 2
    free = [i for i, p in enumerate(r_c.params)
            if p.name not in known or p.path in (TEST_U0_PATH, RELEASE_RAMP_PATH)]
    assert {r_c.params[i].name for i in free} >= {"u_B", "k2_ratio", "u0[release1]", "u0[release2]"}
    held = [i for i in range(len(r_c.params)) if i not in free]
    f = Fitter(r_c, model, d.ds, _rung_step(r_c, model, d.o.step_s, None))

    def costs(vs):
        preds, vals = f.predict_units([np.array([p.to_unit(x) for p, x in zip(r_c.params, v)]) for v in vs])
        return [0.5 * float(r @ r) for r in (f.res.stack(f.residual_of(q, w)) for q, w in zip(preds, vals))]
    for s, stick in zip(staged, (1.0, 4.0)):
        start = nominal.copy()
        start[i_stick] = stick
        assert np.allclose(s[held], start[held], rtol=1e-12, atol=0.0)
        assert costs([s])[0] < min(costs(ext.starts(r_c, [start], ctx)))


@pytest.mark.integration
def test_no_extension_wins_over_a_stopped_current_model(tmp_path):
    """Diagnoser._refit_current: drakeiso releases of BLOCK_SLIDERS (Coulomb sliders,
    documented exactly).  The current model is the documented baseline stopped where LM had
    not reached (u0 +8 %, stick factor 4); the μ(v) candidate at the truth with slow_to_fast = 1 (no velocity dependence) beats
    it by the acceptance test.  Refitted from that candidate's optimum, the current model
    reaches the truth too: the refit is returned, at least 3× closer than the stopped one,
    and the refinement (of the Coulomb friction the current model has) is rejected against
    it."""
    from drakeiso.diagnose.core import Candidate
    from drakeiso.diagnose.evidence import Evidence
    from drakeiso.diagnose.ladder import EXTENSIONS, stick_coordinates
    doc = tmp_path / "block.yaml"
    doc.write_text(BLOCK_SLIDERS)
    data = _block_slider_releases(tmp_path, doc, 3)
    d, ctx = _bare_diagnoser(doc, data, "refit")
    rung = baseline(d.file_spec, ctx)
    d.nominal = rung.named()
    names = [p.name for p in rung.params]
    (i_stick,) = stick_coordinates(rung)
    stopped = rung.values.copy()
    stopped[i_stick] = 4.0
    for name, u0 in (("u0[r1]", 0.08), ("u0[r2]", 0.06)):
        stopped[names.index(name)] = 1.08 * u0
    f0, fit0 = d._fit(rung, starts=[stopped], max_iter=0)
    cur = Candidate(None, f0, fit0, d._held_out(f0, fit0), screened=True)
    ext = EXTENSIONS["velocity_dependent_friction"]
    r_v = ext.extend(rung, ctx, None)
    truth = {"k_stick_scale": 1.0, "u0[r1]": 0.08, "u0[r2]": 0.06, "friction_scale": 1.0, "slow_to_fast": 1.0}
    start = np.array([truth.get(p.name, v) for p, v in zip(r_v.params, r_v.values)])
    f_v, fit_v = d._fit(r_v, starts=[start], max_iter=0)
    c_v = d._compare(Evidence(ext.effect, 1.0, ""), f_v, fit_v, d._held_out(f_v, fit_v), cur, True)
    assert c_v.accepted and c_v.gain > 0.5, c_v.gain
    results = {ext.effect: c_v}
    refit = d._refit_current(results, cur, ctx)
    assert refit is not None and refit.fit.nrmse < fit0.nrmse / 3, (refit, fit0.nrmse)
    assert abs(refit.fit.rung.named()["u0[r1]"] / 0.08 - 1) < 0.01
    assert not results[ext.effect].accepted


def test_checkpoint_keys_follow_what_the_inputs_say_not_where_they_are(tmp_path):
    """The same layout case in another folder, its stiffness file copied beside it and named
    relatively, has the same input hash; one changed stiffness entry changes it."""
    import shutil
    import yaml
    from drakeiso.diagnose.core import _input_hash
    from drakeiso.validation.layouts import draw_layout_case, write_layout_case

    case = draw_layout_case("frame3", ("none",), 5, n_tests=1, duration_s=0.5, rate_hz=100.0)
    model, data = write_layout_case(case, tmp_path / "a", "drake")
    moved = shutil.copytree(tmp_path / "a", tmp_path / "b")
    doc = yaml.safe_load(model.read_text())
    shutil.copy(doc["superstructure"]["stiffness_file"], moved / "stiffness.csv")
    doc["superstructure"]["stiffness_file"] = "stiffness.csv"
    (moved / "model.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))

    def key(m, d):
        spec, _, ds = load_inputs(m, d)
        return _input_hash(m, spec, d, ds)
    assert key(model, data) == key(moved / "model.yaml", moved / "dataset.yaml")
    rows = (moved / "stiffness.csv").read_text().splitlines()
    i = next(i for i, r in enumerate(rows) if r and r[0] in "-0123456789")
    cells = rows[i].split(",")
    cells[0] = repr(float(cells[0]) * (1 + 1e-9))
    rows[i] = ",".join(cells)
    (moved / "stiffness.csv").write_text("\n".join(rows) + "\n")
    assert key(model, data) != key(moved / "model.yaml", moved / "dataset.yaml")


def test_a_candidate_carries_its_earlier_fit_over(layout_trilinear):
    """Diagnoser._carried: the trilinear candidate of a flexible current model starts also
    from the trilinear fit of an earlier round (its u_B, k2/k1 and calibration) with λk, λc at
    the current optimum's; an effect never fitted, or a carried start equal to the current
    optimum, adds none."""
    from drakeiso.diagnose.core import DiagnoseOptions, Diagnoser
    from drakeiso.diagnose.ladder import EXTENSIONS

    ctx, rung, rt = layout_trilinear
    flex = EXTENSIONS["superstructure_flexibility"].extend(rung, ctx)
    names = [p.name for p in flex.params]
    flex.values[names.index("lambda_k")] = 0.42
    flex.values[names.index("k1_scale")] = 0.80  # bent by the flexible fit
    r_c = EXTENSIONS["trilinear_hysteresis"].extend(flex, ctx)
    d = Diagnoser(DiagnoseOptions(), log=None)
    d.tried = {}
    assert d._carried("trilinear_hysteresis", r_c) is None
    earlier = rt.named() | {"u_B": 0.0604, "k2_ratio": 0.497, "k1_scale": 1.006}
    d.tried = {"trilinear_hysteresis": earlier}
    v = dict(zip([p.name for p in r_c.params], d._carried("trilinear_hysteresis", r_c)))
    assert (v["u_B"], v["k2_ratio"], v["k1_scale"]) == (0.0604, 0.497, 1.006)
    assert v["lambda_k"] == 0.42 and v["lambda_c"] == r_c.value("lambda_c")
    d.tried = {"trilinear_hysteresis": r_c.named()}
    assert d._carried("trilinear_hysteresis", r_c) is None


def test_a_refinement_leaves_the_final_model_with_what_it_refines():
    """leave_out_groups: Coulomb friction (round 1), torsion (2), μ(v) (3, refining the
    Coulomb friction) and a removal: torsion leaves alone, Coulomb with its refinement, under
    it; the removal stays."""
    from drakeiso.diagnose.core import leave_out_groups
    chain = [("extension", "coulomb_friction", None), ("removal", "unsupported:torsion", None),
             ("extension", "torsion", None), ("extension", "velocity_dependent_friction", None)]
    assert leave_out_groups(chain) == {2: {2}, 3: {0, 3}}
    assert leave_out_groups(chain[:3]) == {0: {0}, 2: {2}}


def test_contributions_rank_the_effects_as_their_sizes_in_the_data(tmp_path):
    """Diagnoser._contributions on drakeiso releases of a frame3 layout documented exactly
    but for a flexible superstructure and a trilinear branch (λk 1.01, u_B 0.058 m, k2/k1
    0.55): the final model at the truth (its residual at the noise) rebuilt without each
    effect leaves the effect's size in the data (drakeiso.validation.layouts.effect_sizes,
    from the truth redrawn without it) within 35 % (the sizes use the true noise level and
    no offsets; the diagnosis estimates both from the records), in the same order, and
    Diagnosis.principal names the larger one."""
    from drakeiso.diagnose import outcome
    from drakeiso.diagnose.core import Candidate, Diagnosis, Finding
    from drakeiso.diagnose.ladder import EXTENSIONS
    from drakeiso.validation.layouts import draw_layout_case, effect_sizes, write_layout_case

    effects = ("superstructure_flexibility", "trilinear_hysteresis")
    case = draw_layout_case("frame3", effects, 5, n_tests=2, duration_s=3.0, rate_hz=200.0, nominal=(0.0, 0.0))
    model, data = write_layout_case(case, tmp_path, "drake")
    d, ctx = _bare_diagnoser(model, data, "contributions")
    base = baseline(d.file_spec, ctx)
    chain = [("extension", e, None) for e in effects]
    final = base
    for e in effects:
        final = EXTENSIONS[e].extend(final, ctx)
    truth = dict(case.truth_params) | {f"u0[release{i + 1}]": u for i, u in enumerate(case.u0_m)}
    f, fit = d._fit(final, starts=[np.array([truth.get(p.name, v) for p, v in zip(final.params, final.values)])],
                    max_iter=0)
    assert outcome.noise_powers(fit.residuals, f.res) < 1.2
    shares = d._contributions(base, chain, Candidate(None, f, fit, fit.residuals, screened=True), ctx)
    sizes = effect_sizes(case)
    assert set(shares) == set(effects)
    for e in effects:
        assert shares[e] == pytest.approx(sizes[e], rel=0.35), (shares, sizes)
    assert max(shares, key=shares.get) == max(sizes, key=sizes.get)
    found = [Finding(e, "", "", 0.0, 0.0, g, True, contribution=shares[e]) for e, g in zip(effects[::-1], (0.5, 0.1))]
    assert Diagnosis({}, found, {}, [], {}, 0.0, 0).principal == max(sizes, key=sizes.get)
    bare = [dataclasses.replace(f, contribution=None) for f in found]
    assert Diagnosis({}, bare, {}, [], {}, 0.0, 0).principal == effects[1]  # without: the larger gain


def test_backward_check_withdraws_what_a_later_effect_carries(layout_trilinear):
    """Diagnoser._backward on a chain flexibility → torsion → trilinear, with the acceptance
    test stubbed: flexibility passes against the final model without it, torsion fails.
    Torsion is withdrawn, the final model becomes the one rebuilt without it (flexibility and
    trilinear, at the final values), and trilinear, accepted last, is not tested again."""
    from types import SimpleNamespace
    from drakeiso.diagnose.core import Candidate, DiagnoseOptions, Diagnoser
    from drakeiso.diagnose.ladder import EXTENSIONS

    ctx, rung, _ = layout_trilinear
    chain = [("extension", e, None) for e in ("superstructure_flexibility", "torsion", "trilinear_hysteresis")]
    final = rung
    for _, e, _ in chain:
        final = EXTENSIONS[e].extend(final, ctx)
    d = Diagnoser(DiagnoseOptions(), log=None)
    tested = []

    def fit(r, starts=None, **_):
        return None, SimpleNamespace(rung=dataclasses.replace(r, values=np.asarray(starts[0], float)))

    def compare(ev, fitter, fit_, ho, against, screened, dropped=None):
        tested.append((ev.effect, against.fit.rung.effects))
        return Candidate(ev, fitter, fit_, ho, accepted=ev.effect != "torsion")

    one = {"t": np.ones((4, 2))}
    d._fit, d._held_out, d._compare = fit, (lambda f, fit_: one), compare
    cur = Candidate(None, None, SimpleNamespace(rung=final), one, screened=True)
    out, kept, withdrawn = d._backward(rung, chain, cur, ctx)
    assert [t[0] for t in tested] == ["superstructure_flexibility", "torsion"]
    assert tested[0][1] == ("torsion", "trilinear_hysteresis")
    assert tested[1][1] == ("superstructure_flexibility", "trilinear_hysteresis")
    assert withdrawn == ["torsion"] and [c[1] for c in kept] == ["superstructure_flexibility", "trilinear_hysteresis"]
    assert out.fit.rung.effects == ("superstructure_flexibility", "trilinear_hysteresis")
    assert out.fit.rung.named() == {k: v for k, v in final.named().items() if k != "e_y"}

"""Hidden-effect release-test datasets: a documented model file, a truth with one (or
more) effects the documentation does not mention, and the data the truth produces.

``draw_case(building, effects, seed)`` draws, from plausible ranges, the building's
isolation parameters (around the documented values), the release amplitudes and the
effect magnitudes; ``write_case(case, out_dir, source)`` writes the documented model YAML
(next to a copy-free reference to the building's stiffness CSV) and the dataset, simulated
by drakeiso (``source="drake"``, :func:`truth_config`: Newmark at a tenth of the fits' step, or error-controlled RK3)
or by the independent OpenSeesPy peer (``source="opensees"``, drakeiso.validation.peers), with white
noise of ``noise`` × each channel's RMS and a constant offset per channel.

Magnitude ranges (ours): flexibility λk ∈ [0.7, 1.3]·documented, λc ∈ [0.5, 1.5]·documented;
torsion: stiffness eccentricity 4–8 % of the plan width perpendicular to the release;
Coulomb friction u_d0 = F/k0 ∈ [2, 5] mm; trilinear u_B ∈ [0.45, 0.7]·max u0 with
k2/k1 ∈ [0.45, 0.7]; velocity-dependent friction μ_slow/μ_fast ∈ [0.25, 0.45] with
v_ref ∈ [0.03, 0.08] m/s on u_d0 ∈ [3, 5] mm; sensor orientation: one horizontal channel
flipped (φ = π) or turned by ±90°; large deformation: LDM pendulum bearings, R drawn
∈ [0.8, 1.25]·documented, u0 ∈ [0.15, 0.3]·R.
"""
from __future__ import annotations

import copy
import dataclasses as dc
import math
from pathlib import Path

import numpy as np
import yaml
from pydrake.systems.analysis import SimulatorConfig

from drakeiso.bearings import registry
from drakeiso.diagnose.ladder import EFFECTS
from drakeiso.diagnose.problem import SHADOW, perpendicular_sensors
from drakeiso.io.dataset import Dataset, TestData, write_dataset
from drakeiso.io.model_file import FrictionSpec, load_model_spec, model_from_spec
from drakeiso.modal import state_eigenvalues

MODELS = Path(__file__).resolve().parents[2] / "models"
BUILDINGS = {
    "solarino": MODELS / "solarino" / "solarino_thm_ccfm.yaml",
    "frame3": MODELS / "frame3" / "frame3.yaml",
    "fps_block": MODELS / "fps_block" / "fps_block.yaml",
}


@dc.dataclass
class HiddenCase:
    building: str
    effects: tuple
    seed: int
    documented: object  # ModelSpec given to the diagnosis
    truth: object  # ModelSpec that made the data
    truth_params: dict  # true values, named as the ladder names its coordinates
    u0_m: list
    direction: tuple
    duration_s: float
    rate_hz: float
    noise: float
    orientation: dict  # channel -> true angle (rad) of its sensitive axis from the metadata
    model_file: object = None  # file the specs' relative paths are read against (None: BUILDINGS[building])


def _model_file(case: HiddenCase) -> Path:
    """The model file a case's specs resolve their relative paths (stiffness_file) against."""
    return Path(case.model_file) if case.model_file is not None else BUILDINGS[case.building]


def _documented(building: str):
    spec = load_model_spec(BUILDINGS[building])
    if spec.isolation.lumped is not None:
        L = spec.isolation.lumped
        h = L.hysteresis
        h.model, h.u_B_m, h.f2_Hz = "BHM", 0.0, 0.0
        L.friction = None
        if building == "solarino":
            L.torsional_radius_m = 7.5  # documented layout of the Solarino bearings (ours)
    return spec


def draw_case(building: str, effects=("none",), seed: int = 0, n_tests: int = 3, duration_s: float = 10.0,
              rate_hz: float = 100.0, noise: float = 0.02) -> HiddenCase:
    effects = tuple(e for e in effects if e != "none") or ("none",)
    for e in effects:
        if e not in EFFECTS:
            raise ValueError(f"unknown effect {e!r}")
    rng = np.random.default_rng(seed)
    doc = _documented(building)
    truth = copy.deepcopy(doc)
    truth.superstructure.model = "rigid"
    tp = {}
    L = truth.isolation.lumped
    u0_scale = 0.1
    if L is not None:
        h = L.hysteresis
        h.f0_Hz *= rng.uniform(0.92, 1.08)
        h.f1_Hz = h.f0_Hz * rng.uniform(0.7, 0.8)
        h.u_y_m *= rng.uniform(0.8, 1.25)
        tp.update(u_y=h.u_y_m, f0=h.f0_Hz, f1=h.f1_Hz)
    else:
        fps = [b for b in truth.isolation.bearings if b.fps is not None]
        R = fps[0].fps.radius_m * rng.uniform(0.8, 1.25)
        for b in fps:
            b.fps.radius_m, b.fps.model, b.fps.mu = R, "SDM", 0.0
        tp["R"] = R
        u0_scale = 0.22 * R
    u0 = sorted(rng.uniform(0.6, 1.4, n_tests) * u0_scale, reverse=True)
    orientation = {}
    for e in effects:
        _HIDE[e](rng, doc, truth, tp, u0, orientation)
    return HiddenCase(building, effects, seed, doc, truth, tp, [float(u) for u in u0], (1.0, 0.0),
                      duration_s, rate_hz, noise, orientation)


def _hide_superstructure_flexibility(rng, doc, truth, tp, u0, orientation):
    ss = truth.superstructure
    ss.model = "flexible"
    ss.lambda_k = doc.superstructure.lambda_k * rng.uniform(0.7, 1.3)
    ss.lambda_c = max(doc.superstructure.lambda_c, 0.005) * rng.uniform(0.5, 1.5)
    tp.update(lambda_k=ss.lambda_k, lambda_c=ss.lambda_c)


def _hide_torsion(rng, doc, truth, tp, u0, orientation):
    L = truth.isolation.lumped
    pos = np.array([s.position_m for s in doc.sensors])
    width = float(np.ptp(pos[:, 1]))
    ey = float(rng.choice([-1, 1]) * rng.uniform(0.04, 0.08) * max(width, 1.0) / 0.5 * 0.5)
    if L is not None:
        L.eccentricity_m = [0.0, ey]
    else:
        for f in truth.floors:
            f.center_of_mass_m = [f.center_of_mass_m[0], f.center_of_mass_m[1] + ey]
    tp["e_y"] = ey


def _hide_coulomb_friction(rng, doc, truth, tp, u0, orientation):
    L = truth.isolation.lumped
    if L is not None:
        L.friction = FrictionSpec(model="CCFM", u_d0_m=float(rng.uniform(0.002, 0.005)))
        tp["u_d0"] = L.friction.u_d0_m
    else:
        mu = float(rng.uniform(0.02, 0.05))
        for b in truth.isolation.bearings:
            if b.fps is not None:
                b.fps.mu = mu
        tp["mu"] = mu


def _hide_velocity_dependent_friction(rng, doc, truth, tp, u0, orientation):
    L = truth.isolation.lumped
    ratio, vref = float(rng.uniform(0.25, 0.45)), float(rng.uniform(0.03, 0.08))
    if L is not None:
        L.friction = FrictionSpec(model="CCFM", u_d0_m=float(rng.uniform(0.003, 0.005)),
                                  slow_to_fast=ratio, velocity_scale_m_s=vref)
        tp.update(u_d0=L.friction.u_d0_m, slow_to_fast=ratio, v_ref=vref)
    else:
        mu = float(rng.uniform(0.03, 0.06))
        for b in truth.isolation.bearings:
            if b.fps is not None:
                b.fps.mu, b.fps.mu_slow, b.fps.velocity_scale_m_s = mu, ratio * mu, vref
        tp.update(mu=mu, mu_slow=ratio * mu, v_ref=vref)


def _hide_trilinear_hysteresis(rng, doc, truth, tp, u0, orientation):
    L = truth.isolation.lumped
    h = L.hysteresis
    h.model = "THM"
    h.u_B_m = float(rng.uniform(0.45, 0.7) * max(u0))
    h.f2_Hz = h.f1_Hz * math.sqrt(rng.uniform(0.45, 0.7))
    tp.update(u_B=h.u_B_m, f2=h.f2_Hz)


def _hide_large_deformation(rng, doc, truth, tp, u0, orientation):
    for b in truth.isolation.bearings:
        if b.fps is not None:
            b.fps.model = "LDM"


def _hide_sensor_orientation(rng, doc, truth, tp, u0, orientation):
    # a channel along the release flipped, or one across it actually turned towards it
    # (as transducer 07 of Oliveto et al. (2017): documented Y, pointing X); a channel across the
    # release turned away from it would read almost nothing, and its sign could not be told
    d = np.array([1.0, 0.0])  # the release direction of the drawn tests
    horiz = [s for s in doc.sensors if len(s.direction) == 2 or abs(s.direction[2]) < 1e-9]
    along = [s.name for s in horiz if abs(np.dot(s.direction[:2], d)) > 0.7]
    across = [s for s in horiz if abs(np.dot(s.direction[:2], d)) < 0.3]
    if across and rng.uniform() < 0.5:
        s = across[int(rng.integers(len(across)))]
        c = s.name
        # turn the axis by ±90° so that it points along the release
        cross = s.direction[0] * d[1] - s.direction[1] * d[0]
        orientation[c] = -math.copysign(math.pi / 2, cross)
    else:
        c = str(rng.choice(along))
        orientation[c] = math.pi
    tp[f"phi[{c}]"] = math.degrees(orientation[c])


_HIDE = {
    "none": lambda *args: None,
    "superstructure_flexibility": _hide_superstructure_flexibility,
    "torsion": _hide_torsion,
    "coulomb_friction": _hide_coulomb_friction,
    "velocity_dependent_friction": _hide_velocity_dependent_friction,
    "trilinear_hysteresis": _hide_trilinear_hysteresis,
    "large_deformation": _hide_large_deformation,
    "sensor_orientation": _hide_sensor_orientation,
}
"""Effect -> how draw_case hides it in the truth: (rng, documented spec, truth spec, true
parameters, release amplitudes, orientation errors) -> None (edits the truth, the true
parameters and the orientation errors in place; draws from rng in a fixed order)."""


def _dump_spec(spec, path: Path, stiffness_dir: Path):
    d = dc.asdict(spec)
    if d["superstructure"]["stiffness_file"]:
        d["superstructure"]["stiffness_file"] = str((stiffness_dir / spec.superstructure.stiffness_file).resolve())
    iso = d["isolation"]
    if iso["lumped"] is None:
        del iso["lumped"]
    path.write_text(yaml.safe_dump(d, sort_keys=False))


TRUTH_ACCURACY = 1e-5
TRUTH_MAX_STEP_S = 0.005
TRUTH_RESOLUTION = 0.5
"""ω·h of the fastest mode at the largest truth step (12 steps per period)."""


TRUTH_NEWMARK_STEP_S = 1.0e-4
"""Largest Newmark step of the truth runs (s), a tenth of the fits' 1 ms: the scheme's error
is second order, so the data carry ~1 % of the fits' discretisation error.  Measured on the
velocity-dependent-friction draw of tests/test_diagnose.py (Solarino, seed 16, two 6 s
releases) against scipy's RK45 at rtol 1e-10 (drakeiso.validation.peers.scipy_release),
largest channel NRMSE on the diagnosis's scale: 2.5–2.7e-6 at 0.1 ms (scipy at rtol 1e-8:
2e-5–6e-5), 8–9e-5 at 1 ms, and 1.4–1.6e-3 for error-controlled RK3 at TRUTH_ACCURACY."""


def truth_config(model, output_dt_s: float = 0.01):
    """Integrator of the truth runs.  Models the Newmark scheme steps
    (drakeiso.newmark.newmark_supported): Newmark at the largest step ≤ TRUTH_NEWMARK_STEP_S
    that divides ``output_dt_s`` (s).  Other models (FPS, TFP, Bouc–Wen):
    :func:`rk3_truth_config`."""
    from drakeiso.diagram import MakeIsolatedBuildingDiagram
    from drakeiso.newmark import NewmarkConfig, newmark_supported
    if newmark_supported(MakeIsolatedBuildingDiagram(model)):
        n = max(1, int(math.ceil(output_dt_s / TRUTH_NEWMARK_STEP_S - 1e-9)))
        return NewmarkConfig(time_step_s=output_dt_s / n)
    return rk3_truth_config(model)


def rk3_truth_config(model) -> SimulatorConfig:
    """Error-controlled RK3 at TRUTH_ACCURACY, with the step capped at TRUTH_RESOLUTION/ω_max
    (s): ω_max (rad/s) the model's fastest mode — the flexible superstructure's largest state
    eigenvalue (its overdamped top modes, drakeiso.modal.state_eigenvalues) and the FPS
    normal/stick/rocking modes (drakeiso.bearings.registry.fastest_mode_rad_s) — and
    TRUTH_MAX_STEP_S otherwise.  Why the cap: Drake's error estimate weighs the state as a
    whole and let the small transverse and torsional response of a flexible building drift.
    Measured on the five-test benchmark case (solarino, flexibility, seed 31, 10 s release)
    against a fixed 0.25 ms run: with 5 ms steps the base's y channels were off by 31 % of
    their normalising scale (15× the 2 % noise; no model could fit them), 24 % at 1/ω_max
    (3.9 ms), 3e-4 at 2 ms and 2e-4 at 1.5 ms, also faster (15 s against 16–25 s)."""
    w = registry.fastest_mode_rad_s(model)
    if not model.rigid and len(model.floors) > 1:
        w = max(w, float(np.max(np.abs(state_eigenvalues(model)))))
    h = min(TRUTH_MAX_STEP_S, TRUTH_RESOLUTION / w) if w > 0 else TRUTH_MAX_STEP_S
    return SimulatorConfig(integration_scheme="runge_kutta3", accuracy=TRUTH_ACCURACY, max_step_size=h,
                           use_error_control=True, publish_every_time_step=False)


def simulate_truth(case: HiddenCase, source: str = "drake"):
    """Sensor accelerations (n, n_sensors) per test of the truth, and the sensor names."""
    from drakeiso.simulate import Excitation, simulate
    spec = perpendicular_sensors(case.truth)
    model = model_from_spec(spec, _model_file(case))
    dt = 1.0 / case.rate_hz
    out = []
    config = truth_config(model, dt)
    for u0 in case.u0_m:
        if source == "drake":
            r = simulate(model, Excitation.release(u0, case.direction), case.duration_s, output_dt_s=dt,
                         config=config)
            out.append((r.time_s, r.sensor_accelerations_m_s2))
        elif source == "opensees":
            from drakeiso.validation.peers import opensees_release
            r = opensees_release(model, u0, case.duration_s, dt_out_s=dt, direction=case.direction)
            out.append((r.time_s, r.sensor_accelerations_m_s2))
        else:
            raise ValueError(f"unknown source {source!r}")
    return model.sensor_names(), out


def measured_channels(case: HiddenCase, source: str = "drake") -> list:
    """Per test, (time s, noise-free channels (n, n_channels) m/s²): the truth's accelerations
    read by the documented sensors as they truly point (a channel turned by φ reads
    cos φ·a + sin φ·a⊥)."""
    names, runs = simulate_truth(case, source)
    real = [s.name for s in case.documented.sensors]
    out = []
    for t, a in runs:
        y = np.zeros((len(t), len(real)))
        for i, c in enumerate(real):
            phi = case.orientation.get(c, 0.0)
            perp = a[:, names.index(c + SHADOW)] if c + SHADOW in names else 0.0
            y[:, i] = math.cos(phi) * a[:, names.index(c)] + math.sin(phi) * perp
        out.append((t, y))
    return out


def write_case(case: HiddenCase, out_dir, source: str = "drake"):
    """Write ``model.yaml`` (documented) and ``dataset.yaml`` (+ CSVs); returns both paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model_path = out / "model.yaml"
    _dump_spec(case.documented, model_path, _model_file(case).parent)
    real = [s.name for s in case.documented.sensors]
    rng = np.random.default_rng(10_000 + case.seed)
    tests = []
    for j, ((t, y), u0) in enumerate(zip(measured_channels(case, source), case.u0_m)):
        rms = np.sqrt(np.mean(y ** 2, axis=0))
        rms = np.maximum(rms, 0.1 * np.median(rms))  # sensor noise floor for quiet channels
        y += case.noise * rms * rng.standard_normal(y.shape)
        y += case.noise * rms * rng.uniform(-1, 1, len(real))
        nominal = round(u0 * rng.uniform(0.9, 1.1), 4)  # the operator's reading, not the truth
        tests.append(TestData(f"release{j + 1}", "release", t, real, y, direction=list(case.direction),
                              initial_displacement_m=nominal))
    ds_path = write_dataset(out / "dataset.yaml", Dataset(f"hidden-{'+'.join(case.effects)}-{source}", tests))
    return model_path, ds_path

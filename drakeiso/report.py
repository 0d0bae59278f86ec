"""Outputs of a simulation run: dataset CSV (to feed back as "measured"), JSON summary, PNGs."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from drakeiso.io.atomic import atomic_path, atomic_write_json
from drakeiso.io.dataset import Dataset, TestData, write_dataset
from drakeiso.simulate import Excitation, SimulationResult


def result_to_test(result: SimulationResult, excitation: Excitation, name: str) -> TestData:
    """The run's sensor accelerations as one test of the dataset format (REFERENCE.md)."""
    kind = {"release": "release", "ground_motion": "ground_motion"}.get(excitation.kind, "free_vibration")
    return TestData(
        name=name, kind=kind, time_s=result.time_s, channel_names=result.sensor_names,
        accelerations_m_s2=result.sensor_accelerations_m_s2,
        direction=np.asarray(excitation.direction) if kind == "release" else None,
        initial_displacement_m=excitation.initial_displacement_m if kind == "release" else None,
        ground_m_s2=result.ground_acceleration_m_s2 if kind == "ground_motion" else None)


def isolation_force_N(result: SimulationResult) -> np.ndarray:
    """(n, 2) total plan force of the isolation system on the base, N."""
    tot = np.zeros((len(result.time_s), 2))
    for f in result.bearing_force_N.values():
        tot += f.sum(axis=1)
    return tot


def summary(result: SimulationResult, layout, model_name: str, excitation: Excitation) -> dict:
    """Peaks, isolator extremes and energy terms (SI units in every key)."""
    acc = result.sensor_accelerations_m_s2
    d = result.base_displacement_m(layout)
    F = isolation_force_N(result)
    e = result.energy_J
    bearings = {}
    for kind, dd in result.bearing_deformation_m.items():
        ff = result.bearing_force_N[kind]
        for j, name in enumerate(result.bearing_names[kind]):
            b = bearings.setdefault(name, {})
            b[f"{kind}_max_deformation_m"] = float(np.max(np.hypot(dd[:, j, 0], dd[:, j, 1])))
            b[f"{kind}_max_force_N"] = float(np.max(np.hypot(ff[:, j, 0], ff[:, j, 1])))
    return {
        "model": model_name,
        "excitation": excitation.kind,
        "duration_s": float(result.time_s[-1]),
        "output_samples": int(len(result.time_s)),
        "integrator_steps": int(result.steps),
        "derivative_evaluations": int(result.derivative_evaluations),
        "peak_abs_acceleration_m_s2": {n: float(np.max(np.abs(acc[:, i]))) for i, n in enumerate(result.sensor_names)},
        "base_displacement_m": {"max_x": float(d[:, 0].max()), "min_x": float(d[:, 0].min()),
                                "max_y": float(d[:, 1].max()), "min_y": float(d[:, 1].min()),
                                "final_x": float(d[-1, 0]), "final_y": float(d[-1, 1])},
        "isolation_force_N": {"max_x": float(F[:, 0].max()), "min_x": float(F[:, 0].min()),
                              "max_y": float(F[:, 1].max()), "min_y": float(F[:, 1].min())},
        "bearings": bearings,
        "energy_J": {
            "input": float(e["input_total"][-1]),
            "kinetic_final": float(e["kinetic"][-1]),
            "strain_final": float(e["stiffness_stored"][-1] + e["bearing_stored"][-1]),
            "potential_change": float(e["potential"][-1] - e["potential"][0]),
            "dissipated": {k[: -len("_dissipated")] if k.endswith("_dissipated") else k: float(v[-1])
                           for k, v in e.items() if k.endswith("_dissipated") or k == "superstructure_damping"},
            "balance_error_relative": result.energy_balance_error,
        },
    }


def plot_result(result: SimulationResult, layout, out: Path, title: str) -> list:
    """sensor_accelerations.png, base_displacement.png, isolation_loop.png; returns paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    t = result.time_s
    n = len(result.sensor_names)
    fig, axes = plt.subplots(n, 1, figsize=(9, 1.4 * n + 1), sharex=True, squeeze=False)
    for i, name in enumerate(result.sensor_names):
        ax = axes[i, 0]
        ax.plot(t, result.sensor_accelerations_m_s2[:, i], lw=0.7)
        ax.set_ylabel(f"{name}\n[m/s²]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(f"{title}: sensor accelerations")
    fig.tight_layout()
    paths.append(_save(fig, out / "sensor_accelerations.png"))

    d = result.base_displacement_m(layout)
    fig, ax = plt.subplots(figsize=(9, 3))
    ax.plot(t, d[:, 0] * 1e3, label="x")
    if np.any(d[:, 1]):
        ax.plot(t, d[:, 1] * 1e3, label="y")
    ax.set_xlabel("time [s]"), ax.set_ylabel("base displacement [mm]"), ax.grid(alpha=0.3), ax.legend()
    ax.set_title(f"{title}: base centre of mass")
    fig.tight_layout()
    paths.append(_save(fig, out / "base_displacement.png"))

    fig, ax = plt.subplots(figsize=(6, 5))
    dx = np.zeros_like(t)
    total = np.zeros_like(t)
    for kind, f in result.bearing_force_N.items():
        comp = -f[:, :, 0].sum(axis=1) / 1e3
        ax.plot(result.bearing_deformation_m[kind][:, :, 0].mean(axis=1) * 1e3, comp, lw=0.7, label=kind)
        total += comp
        dx = result.bearing_deformation_m[kind][:, :, 0].mean(axis=1)
    ax.plot(dx * 1e3, total, "k", lw=0.9, label="total")
    ax.set_xlabel("isolator deformation x [mm]"), ax.set_ylabel("isolation force x [kN]")
    ax.grid(alpha=0.3), ax.legend()
    ax.set_title(f"{title}: force–displacement loop (cf. seed 000 Fig. 5)")
    fig.tight_layout()
    paths.append(_save(fig, out / "isolation_loop.png"))
    return paths


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def write_outputs(result: SimulationResult, building, excitation: Excitation, out: Path,
                  test_name: str = "run") -> dict:
    """Write dataset.yaml + CSV, summary.json and the PNGs into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    test = result_to_test(result, excitation, test_name)
    write_dataset(out / "dataset.yaml", Dataset(name=f"{building.model.name}-simulated", tests=[test]))
    summ = summary(result, building.layout, building.model.name, excitation)
    summ["figures"] = [p.name for p in plot_result(result, building.layout, out, building.model.name)]
    atomic_write_json(out / "summary.json", summ)
    return summ


def dumps(obj) -> str:
    return json.dumps(obj, indent=2)

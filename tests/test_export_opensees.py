"""The exported OpenSeesPy script, run as a subprocess, against drakeiso on a release."""
from __future__ import annotations

import dataclasses as dc
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("openseespy.opensees")

from drakeiso.cli import main  # noqa: E402
from drakeiso.io.model_file import load_model  # noqa: E402
from drakeiso.simulate import Excitation, simulate  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SOLARINO = REPO / "models" / "solarino" / "solarino_thm_ccfm.yaml"


def _run_script(script: Path, csv: Path, *args):
    r = subprocess.run([sys.executable, str(script), "--out", str(csv), *map(str, args)], cwd=script.parent,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return np.loadtxt(csv, delimiter=",", skiprows=1)


@pytest.mark.integration
def test_rigid_release_agrees_with_drakeiso(tmp_path):
    """Solarino THM + CCFM, rigid superstructure, released from 0.113 m along x for 5 s:
    the base displacement of the exported model stays within 2e-4·u0 of drakeiso's at every
    output sample (measured 4.6e-5·u0: Newmark at 1 ms against RK3 at accuracy 1e-6)."""
    script = tmp_path / "solarino_rigid.py"
    assert main(["export-opensees", str(SOLARINO), "--rigid", "--out", str(script), "--release", "0.113",
                 "--duration", "5"]) == 0
    text = script.read_text()
    assert "ElasticPP" in text and "Parallel" in text and "What this model represents" in text
    d = _run_script(script, tmp_path / "base.csv")
    model = dc.replace(load_model(SOLARINO), rigid=True)
    res = simulate(model, Excitation.release(0.113), 5.0, 0.005)
    ub = res.plant_state[:, 0]
    uo = np.interp(res.time_s, d[:, 0], d[:, 1])
    assert np.max(np.abs(ub - uo)) <= 2e-4 * 0.113
    assert np.max(np.abs(d[:, 2])) < 1e-12  # no y motion in an x release
    # the release is a real one: the base swings back through zero
    assert ub.min() < -0.05 and uo.min() < -0.05


@pytest.mark.integration
def test_flexible_release_agrees_with_drakeiso(tmp_path):
    """Solarino THM + CCFM with its condensed flexible superstructure (λk·K, a·K as
    zeroLength springs on rigid-linked auxiliary nodes), released from 0.113 m along x for
    5 s: the exported model's base displacement equals drakeiso's (Newmark average
    acceleration at 1 ms in both) within 1e-8·u0 at every output sample (measured
    4.4e-12·u0), while the rigid model differs from the flexible one by 5.2e-3·u0, so the
    springs carry the superstructure."""
    script = tmp_path / "solarino_flexible.py"
    assert main(["export-opensees", str(SOLARINO), "--out", str(script), "--release", "0.113",
                 "--duration", "5"]) == 0
    assert "zeroLength" in script.read_text()
    d = _run_script(script, tmp_path / "base.csv")
    model = load_model(SOLARINO)
    assert not model.rigid
    ub = simulate(model, Excitation.release(0.113), 5.0, 0.005).plant_state[:, 0]
    t = np.arange(len(ub)) * 0.005
    assert np.max(np.abs(ub - np.interp(t, d[:, 0], d[:, 1]))) <= 1e-8 * 0.113
    rigid = simulate(dc.replace(model, rigid=True), Excitation.release(0.113), 5.0, 0.005).plant_state[:, 0]
    assert np.max(np.abs(rigid - ub)) > 2e-3 * 0.113


def test_export_refuses_what_it_cannot_represent(tmp_path, capsys):
    fps2 = REPO / "models" / "almazan_example2" / "almazan_example2_sdm.yaml"
    rc = main(["export-opensees", str(fps2), "--out", str(tmp_path / "m.py")])
    assert rc == 2
    assert "export with --rigid" in capsys.readouterr().err
    assert not (tmp_path / "m.py").exists()


BOUC_WEN_BLOCK = """\
name: bw-block
floors:
  - {name: block, mass_kg: 100000.0, rotational_inertia_kg_m2: 600000.0, elevation_m: 1.0}
superstructure: {model: rigid, dofs: [x, y, rz]}
isolation:
  bearings:
    - {name: B1, position_m: [-3.0, -3.0], hysteresis: {model: bouc_wen, k0_N_per_m: 2.0e6, alpha: 0.1, u_y_m: 0.01, beta: 0.5, gamma: 0.5, n: 2.0}}
    - {name: B2, position_m: [3.0, 3.0], hysteresis: {model: bouc_wen, k0_N_per_m: 2.0e6, alpha: 0.1, u_y_m: 0.01, beta: 0.7, gamma: 0.3, n: 1.5}}
"""


@pytest.mark.integration
def test_bouc_wen_mapping_agrees_with_drakeiso(tmp_path):
    """Bouc–Wen bearings (one with β ≠ γ, so swapping their roles would show: unloading from
    the push has sgn(z·u̇) = −1) on an eccentric pair of arms, released from 0.1 m along x for
    3 s: within 5e-3·u0 (measured 1.2e-3·u0)."""
    path = tmp_path / "bw.yaml"
    path.write_text(BOUC_WEN_BLOCK)
    script = tmp_path / "bw.py"
    assert main(["export-opensees", str(path), "--out", str(script), "--release", "0.1", "--duration", "3"]) == 0
    d = _run_script(script, tmp_path / "base.csv")
    res = simulate(load_model(path), Excitation.release(0.1), 3.0, 0.005)
    uo = np.interp(res.time_s, d[:, 0], d[:, 1])
    assert np.max(np.abs(res.plant_state[:, 0] - uo)) <= 5e-3 * 0.1

"""Cross-check of the FPS small-deformation model (SDM) against OpenSeesPy's singleFPBearing.

A rigid mass (Example 1's block, m = 1000 kg, R = 1 m, μ = 0.05) under the first 10 s of the
Newhall record (x).  drakeiso: the block on two SDM bearings (plane + spring N/R, Coulomb
friction with stick–slip; N1 + N2 = W).  OpenSees: one singleFPBearing (Reff = R, Coulomb
friction model, the same stick stiffness) carrying N = W, the mass free in x only.  Both are
the SDM restoring law F = (W/R)·u + μW·sgn: peak displacements agree within 3 % (measured:
0.3455 m vs 0.3383 m, +2.1 %; drakeiso's block also rocks on its two bearings, which
redistributes N1, N2 while N1 + N2 = W).
Skipped without OpenSeesPy (optional extra ``opensees``: pip install -e ".[opensees]"; it
needs Debian's libblas3 liblapack3) or without ../shared/ground_motions.
"""
from __future__ import annotations

import dataclasses as dc
import os
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import SimulatorConfig

from drakeiso.io.at2 import read_at2
from drakeiso.io.model_file import load_model
from drakeiso.simulate import Excitation, Runner

ops = pytest.importorskip("openseespy.opensees")
ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT.parent / "shared" / "ground_motions" / "RSN1044_NORTHR_NWH360.AT2"
MU, DURATION = 0.05, 10.0
CONFIG = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-4, max_step_size=0.01,
                         use_error_control=True, publish_every_time_step=False)


def opensees_fps(mass_kg, R, mu, k_stick, t, ag, g=9.81):
    """Peak-resolving OpenSees run: displacement history of the mass (m) at the record's times."""
    W = mass_kg * g
    ops.wipe()
    ops.logFile(os.devnull, "-noEcho")
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    ops.node(1, 0.0, 0.0, 0.0)
    ops.fix(1, 1, 1, 1, 1, 1, 1)
    ops.node(2, 0.0, 0.0, 0.0)
    ops.fix(2, 0, 1, 1, 1, 1, 1)
    ops.mass(2, mass_kg, 0.0, 0.0, 0.0, 0.0, 0.0)
    ops.uniaxialMaterial("Elastic", 1, 1e3 * W)
    ops.uniaxialMaterial("InitStrainMaterial", 2, 1, -1e-3)  # N = W at zero axial deformation
    ops.uniaxialMaterial("Elastic", 3, 0.0)
    ops.frictionModel("Coulomb", 1, mu)
    ops.element("singleFPBearing", 1, 1, 2, 1, R, k_stick, "-P", 2, "-T", 3, "-My", 3, "-Mz", 3,
                "-orient", 0, 0, 1, 1, 0, 0)
    dt = float(t[1] - t[0])
    ops.timeSeries("Path", 1, "-dt", dt, "-values", *ag.tolist())
    ops.pattern("UniformExcitation", 1, 1, "-accel", 1)
    ops.constraints("Plain")
    ops.numberer("Plain")
    ops.system("BandGeneral")
    ops.test("NormDispIncr", 1e-12, 50)
    ops.algorithm("Newton")
    ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis("Transient")
    sub = 10
    u = [0.0]
    for _ in range(len(t) - 1):
        if ops.analyze(sub, dt / sub) != 0:
            raise RuntimeError("OpenSees transient failed")
        u.append(ops.nodeDisp(2, 1))
    ops.wipe()
    return np.array(u)


@pytest.mark.slow  # ~30 s CPU (the Drake run: 11 000 RK3 steps through stick–slip phases)
@pytest.mark.skipif(not RECORD.is_file(), reason="../shared/ground_motions is absent")
def test_sdm_matches_opensees_single_fp_bearing():
    rec = read_at2(RECORD)
    t = np.arange(0.0, DURATION + rec.dt_s / 2, rec.dt_s)
    ag = np.interp(t, rec.time_s, rec.acceleration_m_s2)
    m = load_model(ROOT / "models" / "almazan_example1" / "almazan_example1_sdm.yaml")
    m = m.with_changes(bearings=[dc.replace(b, fps=dc.replace(b.fps, mu=MU)) for b in m.bearings])
    r = Runner(m, Excitation.ground_motion(t, ag), CONFIG)
    res = r.run(DURATION, rec.dt_s)
    x = res.plant_state[:, r.building.layout.base.q_index["x"]]
    bank = r.building.banks["fps"]
    ks = bank.params(bank.CreateDefaultContext())[:, bank.param_names.index("k_stick_N_per_m")].sum()
    u = opensees_fps(m.total_mass_kg, 1.0, MU, ks, t, ag)
    assert np.max(np.abs(x)) > 0.05  # the record makes it slide
    assert np.max(np.abs(x)) == pytest.approx(np.max(np.abs(u)), rel=0.03)
    assert res.energy_balance_error < 5e-3

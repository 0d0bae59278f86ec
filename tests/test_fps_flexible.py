"""FPS under a flexible multi-floor superstructure (Example 2 model, four upward FPS): the
upper floor rides on the base through drakeiso.bearings.fps.SuperstructureTie, so the
bearings carry the whole weight and the whole building's centripetal load of the LDM."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import SimulatorConfig

from drakeiso.bearings.fps import fps_history
from drakeiso.io.model_file import load_model
from drakeiso.simulate import Excitation, Runner

# max step 2 ms: RK3 stays stable for the stiff normal/tie modes (|λ| ≈ 900 1/s); with larger
# steps error control lets them grow to its tolerance (N drifts at rest).
MODEL = Path(__file__).resolve().parents[1] / "models" / "almazan_example2" / "almazan_example2_ldm.yaml"
CONFIG = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-4, max_step_size=2e-3,
                         use_error_control=True, publish_every_time_step=False)
R, G = 1.5, 9.81


def test_whole_weight_and_centripetal_load_on_the_bearings():
    m = load_model(MODEL)
    W = m.total_mass_kg * G
    r = Runner(m, Excitation("free"), CONFIG)
    res = r.run(0.2, 0.01)
    N = fps_history(r.building, res)["N"]
    assert np.max(np.abs(N - W / 4)) < 1e-6 * W  # symmetric: each carries a quarter, at rest
    # sliding start at 0.5 m/s (every floor): N_t = W + M·v²/R at the vertex (LDM, Eq. 24)
    v0 = 0.5
    r = Runner(m, Excitation.impulse((v0, 0.0)), CONFIG)
    res = r.run(0.3, 0.01)
    N = fps_history(r.building, res)["N"]
    assert N[0].sum() / W == pytest.approx(1.0 + v0 ** 2 / (G * R), rel=1e-3)
    e = res.energy_J
    assert np.max(np.abs(e["balance_residual"])) < 5e-3 * e["kinetic"][0]

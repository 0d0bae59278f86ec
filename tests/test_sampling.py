"""Fixed-step runs sampled on integrator steps read accelerations from the dense output's
derivative (exact there); they must equal the per-sample diagram evaluation."""
import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from drakeiso.diagram import MakeIsolatedBuildingDiagram
from drakeiso.simulate import Excitation, Runner


def test_knot_sampling_equals_per_sample_evaluation(solarino_thm_ccfm):
    model = solarino_thm_ccfm.with_changes(rigid=True)
    cfg = SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.005, use_error_control=False,
                          publish_every_time_step=False)
    runner = Runner(MakeIsolatedBuildingDiagram(model, copies=2), [Excitation.release(0.1), Excitation.release(0.05)], cfg)
    times = np.arange(0, 1.0 + 1e-9, 0.01)
    assert runner._knot_sampling(times)
    fast = runner.run(1.0, 0.01, energy=False)
    runner._knot_sampling = lambda t: False
    slow = runner.run(1.0, 0.01, energy=False)
    scale = np.max(np.abs(slow.sensor_accelerations_m_s2))
    assert np.max(np.abs(fast.sensor_accelerations_m_s2 - slow.sensor_accelerations_m_s2)) < 1e-9 * scale
    assert np.allclose(fast.plant_state, slow.plant_state, rtol=0, atol=1e-12)

"""Linear viscous damping of the isolation layer."""
from __future__ import annotations

import numpy as np

from drakeiso.bearings.base import BearingBank


class ViscousBearings(BearingBank):
    """Linear viscous dampers: f = −c·ḋ (N), dissipating c·|ḋ|² (W).  No internal state."""

    param_names = ("c_N_s_per_m",)
    n_states_per_bearing = 0

    def _evaluate(self, d, ddot, z, P):
        c = P[:, 0]
        f = -c[:, None] * ddot
        return f, np.zeros((self.nb, 0)), np.sum(c * np.sum(ddot * ddot, 1)), 0.0

    def elements(self, P):
        """Per bearing: one VISCOUS element c."""
        from drakeiso.bearings.elements import VISCOUS, Elements
        return Elements.make(np.arange(self.nb), VISCOUS, c_N_s_per_m=P[:, 0])

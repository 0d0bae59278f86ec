"""Slider friction (CCFM, LCFM, optional velocity dependence) with real stick–slip.

Stick–slip is REGULARISED, not event-detected: each slider is an elastic–perfectly-plastic
element (drakeiso.bearings.plasticity) whose elastic branch is a stiff stick spring k_s.
While sticking, the slider's plastic displacement p does not move, so the base is held
where it stopped (to within F_f/k_s, e.g. 3 µm for the Solarino defaults) and cannot
creep however long it sticks; sliding starts when the other forces exceed F_f and then
the friction force is exactly F_f opposing the slip.  Default k_s = 1e3·k0 (drakeiso.io.model_file.STICK_STIFFNESS_FACTOR).

    CCFM:  F_f = F0                     (Table 1: F0 = k0·u_d0)
    LCFM:  F_f = F0 + k_r·|d|           (Table 1: k_r = k0·r_d0)
    velocity dependence (optional):  F_f·[1 − (1 − ρ)·exp(−|ḋ|/v_ref)],  ρ = μ_slow/μ_fast.

Reading left open by the papers: the velocity factor uses the bearing velocity |ḋ|; its
time derivative is not fed into the flow rule (the per-step projection keeps the element on
its yield surface instead).
"""
from __future__ import annotations

import numpy as np

from drakeiso.bearings.base import BearingBank
from drakeiso.bearings.elements import FRICTION, Elements
from drakeiso.bearings.plasticity import epp_evaluate, epp_monotonic_push, epp_project_with_slip


def friction_params(fr) -> list:
    """Parameter row [F0, k_r, k_s, ρ, v_ref] (N, N/m, N/m, -, m/s) of a resolved Friction."""
    return [fr.F0_N, fr.k_r_N_per_m, fr.k_stick_N_per_m, fr.slow_to_fast, fr.v_ref_m_s]


class FrictionBearings(BearingBank):
    """Coulomb sliders; state per bearing: slip (plastic) displacement [p_x, p_y] (m)."""

    param_names = ("F0_N", "k_r_N_per_m", "k_stick_N_per_m", "slow_to_fast", "v_ref_m_s")
    n_states_per_bearing = 2

    def __init__(self, kinematics, positions_m, params, names=None):
        super().__init__(kinematics, positions_m, params, names, project_every_step=True)

    @staticmethod
    def friction_force(d, ddot, P):
        """F_f (N) and its rate from displacement (N/s, velocity factor frozen)."""
        F0, kr, _, rho, vref = P.T
        if not (np.any(kr) or np.any(rho != 1.0)):  # CCFM without velocity dependence
            return F0, 0.0
        dn = np.hypot(d[:, 0], d[:, 1])
        phi = 1.0 - (1.0 - rho) * np.exp(-np.hypot(ddot[:, 0], ddot[:, 1]) / vref)
        dn_rate = (d[:, 0] * ddot[:, 0] + d[:, 1] * ddot[:, 1]) / np.maximum(dn, 1e-300)
        return (F0 + kr * dn) * phi, kr * dn_rate * phi

    def _evaluate(self, d, ddot, z, P):
        ks = P[:, 2]
        Ff, Ff_rate = self.friction_force(d, ddot, P)
        f, pdot, power, stored = epp_evaluate(d, ddot, z, ks, Ff / ks, Ff_rate / ks)
        return -f, pdot, np.sum(power), np.sum(stored)

    def elements(self, P):
        """Per bearing: one FRICTION element (stick stiffness k_s, slip force F_f(d, ḋ)) on [p]."""
        F0, kr, ks, rho, vref = P.T
        i = np.arange(self.nb)
        return Elements.make(i, FRICTION, 2 * i, k_N_per_m=ks, F0_N=F0, k_r_N_per_m=kr, slow_to_fast=rho,
                             v_ref_m_s=vref)

    def _project(self, d, ddot, z, P):
        Ff, _ = self.friction_force(d, ddot, P)
        p2, slip = epp_project_with_slip(d, z, Ff / P[:, 2])
        return p2, float(np.sum(Ff * slip))

    def _push_state(self, d0, P):
        Ff, _ = self.friction_force(d0, np.zeros_like(d0), P)  # static friction, φ(0) = ρ
        return epp_monotonic_push(d0, Ff / P[:, 2])

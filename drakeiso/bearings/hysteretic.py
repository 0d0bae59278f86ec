"""Rubber bearings: bilinear/trilinear hysteresis (BHM/THM) and a smooth Bouc–Wen option.

BHM and THM (Oliveto et al. 2017, Section 2; readings in docs/modelling.md) are Masing/Iwan models built
from parallel elastic–perfectly-plastic elements (drakeiso.bearings.plasticity), so their
backbone and unloading branches are piecewise linear with exact breakpoints:

    THM:  f = k2·d + EPP(k1 − k2, u_B) + EPP(k0 − k1, u_y)
          slopes k0 (|Δd| < u_y), k1 (u_y < |Δd| < u_B), k2 beyond; unloading at 2×.
    BHM:  the same with k2 = k1 (the second element carries no force).

The plan behaviour is isotropic (circular yield surfaces, radial return).
"""
from __future__ import annotations

import numpy as np

from drakeiso.bearings.base import BearingBank
from drakeiso.bearings.elements import ELASTIC, EPP, Elements
from drakeiso.bearings.plasticity import epp_evaluate, epp_monotonic_push, epp_project_with_slip

BHM_NO_SECOND_BREAK_M = 1.0e3
"""u_B used for BHM bearings (m): the second EPP element has zero stiffness anyway."""


def hysteretic_params(h) -> list:
    """Parameter row [k0, k1, k2, u_y, u_B] (N/m, m) of a resolved Hysteresis."""
    if h.model == "linear":
        return [h.k0, h.k0, h.k0, BHM_NO_SECOND_BREAK_M, BHM_NO_SECOND_BREAK_M]
    if h.model == "BHM":
        return [h.k0, h.k1, h.k1, h.u_y, BHM_NO_SECOND_BREAK_M]
    return [h.k0, h.k1, h.k2, h.u_y, h.u_B]


class HystereticBearings(BearingBank):
    """BHM/THM rubber bearings; state per bearing: plastic displacements of the two EPP
    elements, [p1x, p1y, p2x, p2y] (m)."""

    param_names = ("k0_N_per_m", "k1_N_per_m", "k2_N_per_m", "u_y_m", "u_B_m")
    n_states_per_bearing = 4

    def __init__(self, kinematics, positions_m, params, names=None):
        super().__init__(kinematics, positions_m, params, names, project_every_step=True)

    @staticmethod
    def _elements(P):
        k0, k1, k2, uy, uB = P.T
        k = np.column_stack([k0 - k1, k1 - k2])  # (nb, 2 elements)
        u = np.column_stack([uy, uB])
        return k2, k, u

    def _evaluate(self, d, ddot, z, P):
        k2, k, u = self._elements(P)
        p = z.reshape(self.nb, 2, 2)
        f_el, pdot, power, stored = epp_evaluate(d[:, None, :], ddot[:, None, :], p, k, u, 0.0)
        f = k2[:, None] * d + f_el[:, 0] + f_el[:, 1]
        stored_total = stored.sum() + 0.5 * (k2 * (d[:, 0] ** 2 + d[:, 1] ** 2)).sum()
        return -f, pdot.reshape(self.nb, 4), power.sum(), stored_total

    def elements(self, P):
        """Per bearing: ELASTIC k2, EPP(k0 − k1, u_y) on state [p1], EPP(k1 − k2, u_B) on [p2]."""
        k2, k, u = self._elements(P)
        i = np.arange(self.nb)
        return Elements.concatenate([
            Elements.make(i, ELASTIC, k_N_per_m=k2),
            Elements.make(i, EPP, 4 * i, k_N_per_m=k[:, 0], u_y_m=u[:, 0]),
            Elements.make(i, EPP, 4 * i + 2, k_N_per_m=k[:, 1], u_y_m=u[:, 1])])

    def _project(self, d, ddot, z, P):
        _, k, u = self._elements(P)
        p = z.reshape(self.nb, 2, 2)
        p2, slip = epp_project_with_slip(np.broadcast_to(d[:, None, :], p.shape), p, u)
        return p2.reshape(self.nb, 4), float(np.sum(k * u * slip))

    def _push_state(self, d0, P):
        _, _, u = self._elements(P)
        return epp_monotonic_push(np.broadcast_to(d0[:, None, :], (self.nb, 2, 2)), u).reshape(self.nb, 4)


class BoucWenBearings(BearingBank):
    """Smooth Bouc–Wen rubber bearings, isotropic in the plan (n-power form):

        f = α·k0·d + (1 − α)·k0·u_y·z,
        ż = [A·ḋ − (β·sgn(z·ḋ) + γ)·|z|^(n−2)·(z·ḋ)·z] / u_y,   A = 1,

    which for 1-D motion is Wen's ż = (A u̇ − β|u̇||z|^(n−1) z − γ u̇ |z|^n)/u_y.  Stored
    energy ½αk0|d|² + ½(1−α)k0 u_y²|z|²; the rest of the work is dissipated.  State z (2,)."""

    param_names = ("k0_N_per_m", "alpha", "u_y_m", "beta", "gamma", "n")
    n_states_per_bearing = 2

    def _zdot(self, z, ddot, P):
        _, _, uy, beta, gamma, n = P.T
        zd = np.einsum("ij,ij->i", z, ddot)
        zn = np.sqrt(np.einsum("ij,ij->i", z, z))
        mag = np.where(zn > 0, np.maximum(zn, 1e-300) ** (n - 2.0), 0.0)
        return (ddot - ((beta * np.sign(zd) + gamma) * mag * zd)[:, None] * z) / uy[:, None]

    def _evaluate(self, d, ddot, z, P):
        k0, alpha, uy = P[:, 0], P[:, 1], P[:, 2]
        zdot = self._zdot(z, ddot, P)
        f = (alpha * k0)[:, None] * d + ((1 - alpha) * k0 * uy)[:, None] * z
        kz = (1 - alpha) * k0 * uy
        power = np.sum(kz * (np.einsum("ij,ij->i", z, ddot) - uy * np.einsum("ij,ij->i", z, zdot)))
        stored = 0.5 * np.sum(alpha * k0 * np.sum(d * d, 1) + kz * uy * np.sum(z * z, 1))
        return -f, zdot, power, stored

    def _push_state(self, d0, P):
        """Integrate dz/ds along the straight push path s ∈ [0, 1] (RK4, 2000 steps)."""
        z = np.zeros((self.nb, 2))
        h = 1.0 / 2000
        for _ in range(2000):
            k1 = self._zdot(z, d0, P)
            k2 = self._zdot(z + 0.5 * h * k1, d0, P)
            k3 = self._zdot(z + 0.5 * h * k2, d0, P)
            k4 = self._zdot(z + h * k3, d0, P)
            z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return z


def bouc_wen_params(h) -> list:
    return [h.k0, h.alpha, h.u_y, h.beta, h.gamma, h.n]

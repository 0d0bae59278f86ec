"""Bearing laws as generic plan elements, the form the fixed-step kernel steps
(drakeiso.newmark, drakeiso.newmark_kernel).

Every law that a bank can write as a parallel set of these elements runs at a fixed
implicit step; a bank provides them with ``BearingBank.elements(P)``.  Each element acts
at its bearing's plan point, on the bearing deformation d and rate ḋ (m, m/s):

    ELASTIC   f = k·d
    EPP       elastic–perfectly-plastic, yield at |d − p| = u_y (drakeiso.bearings.plasticity)
    FRICTION  EPP with the stick stiffness k and the slip force
              F_f = (F0 + k_r·|d|)·[1 − (1 − ρ)·exp(−|ḋ|/v_ref)]   (drakeiso.bearings.friction)
    VISCOUS   f = c·ḋ

(f the force the element carries; the base receives −f).  EPP and FRICTION elements own a
plastic displacement p (2, m) in the bank's state vector, at offset ``state``.
"""
from __future__ import annotations

import dataclasses as dc

import numpy as np

ELASTIC, EPP, FRICTION, VISCOUS = 0, 1, 2, 3


@dc.dataclass
class Elements:
    """Elements of one bank (one entry each).

    bearing: index of the bearing in the bank; kind: ELASTIC | EPP | FRICTION | VISCOUS;
    k_N_per_m: stiffness (the stick stiffness for FRICTION); u_y_m: yield displacement
    (EPP); F0_N, k_r_N_per_m, slow_to_fast, v_ref_m_s: the slip force of FRICTION;
    c_N_s_per_m: viscous coefficient; state: offset of [p_x, p_y] in the bank's flattened
    internal state (−1: none)."""

    bearing: np.ndarray
    kind: np.ndarray
    k_N_per_m: np.ndarray
    u_y_m: np.ndarray
    F0_N: np.ndarray
    k_r_N_per_m: np.ndarray
    slow_to_fast: np.ndarray
    v_ref_m_s: np.ndarray
    c_N_s_per_m: np.ndarray
    state: np.ndarray

    @staticmethod
    def make(bearing, kind, state=None, **values) -> "Elements":
        """Elements of the given bearings and kinds; absent values are 0 (ρ, v_ref: 1)."""
        bearing = np.asarray(bearing, int).ravel()
        n = len(bearing)

        def col(name, default=0.0):
            return np.broadcast_to(np.asarray(values.get(name, default), float), (n,)).copy()

        return Elements(bearing, np.broadcast_to(np.asarray(kind, int), (n,)).copy(), col("k_N_per_m"),
                        col("u_y_m"), col("F0_N"), col("k_r_N_per_m"), col("slow_to_fast", 1.0),
                        col("v_ref_m_s", 1.0), col("c_N_s_per_m"),
                        np.full(n, -1, int) if state is None else np.asarray(state, int).ravel())

    @staticmethod
    def concatenate(parts) -> "Elements":
        return Elements(*(np.concatenate([getattr(p, f.name) for p in parts]) for f in dc.fields(Elements)))

"""Vectorised elastic–perfectly-plastic (EPP) elements in the plan (2-D, isotropic).

One EPP element is a spring of stiffness k in series with a slider that yields at a
displacement u_y (force k·u_y).  State: the plastic displacement p (2-vector, m).
With the elastic part e = d − p (d the bearing deformation):

    force      f = k·e·min(1, u_y/|e|)                      (return mapping, N)
    flow rule  ṗ = n·max(0, n·ḋ − u̇_y)  when |e| ≥ u_y,     n = e/|e|      (m/s)
    dissipation  P = f·ṗ ≥ 0,  stored energy  ½·k·min(|e|, u_y)²

For motion along one axis this is exactly the 1-D EPP spring, and a parallel bank of them
is the Masing/Iwan model: BHM = k1 + EPP(k0 − k1, u_y); THM = k2 + EPP(k1 − k2, u_B) +
EPP(k0 − k1, u_y) (the reading of Oliveto et al. 2017 in docs/modelling.md).  Coulomb friction is the same element
with a stiff stick branch (see friction.py).  The force is the clipped return map, so it
never exceeds the yield force even between integrator steps; ``project`` puts any state that
drifted outside the yield surface back onto it (called once per integrator step).
"""
from __future__ import annotations

import numpy as np

# |e| ≥ u_y·(1 − YIELD_TOL) counts as "on the yield surface" so that the flow rule does not
# chatter on round-off after a projection.
YIELD_TOL = 1e-9


def _dot(a, b):
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]


def _norm(v):
    return np.hypot(v[..., 0], v[..., 1])


def epp_evaluate(d, ddot, p, k, uy, uy_rate):
    """Forces, flow rates, dissipated power and stored energy of EPP elements.

    d, ddot: (..., 2) deformation (m) and its rate (m/s) of the element ends;
    p: (..., 2) plastic displacement (m); k: (...) stiffness (N/m); uy: (...) yield
    displacement (m); uy_rate: (...) its time derivative (m/s).
    Returns f (..., 2) N (force the element carries, along +e), pdot (..., 2) m/s,
    power (...) W, stored (...) J."""
    e = d - p
    en = _norm(e)
    inv = 1.0 / np.maximum(en, 1e-300)
    f = (k * np.minimum(1.0, uy * inv))[..., None] * e
    rate = _dot(e, ddot) * inv - uy_rate
    lam = np.where((en >= uy * (1.0 - YIELD_TOL)) & (rate > 0), rate * inv, 0.0)
    pdot = lam[..., None] * e
    power = _dot(f, pdot)
    stored = 0.5 * k * np.minimum(en, uy) ** 2
    return f, pdot, power, stored


def epp_project(d, p, uy):
    """Return p moved so that |d − p| ≤ u_y (radial return), elementwise."""
    return epp_project_with_slip(d, p, uy)[0]


def epp_project_with_slip(d, p, uy):
    """(p moved so that |d − p| ≤ u_y, the slip |Δp| of each element in m).  The slip
    happens at the yield force k·u_y, so it dissipates k·u_y·|Δp|."""
    e = d - p
    en = _norm(e)
    over = en > uy
    if not np.any(over):
        return p, np.zeros_like(en)
    n = e / np.maximum(en, 1e-300)[..., None]
    return np.where(over[..., None], d - uy[..., None] * n, p), np.where(over, en - uy, 0.0)


def epp_monotonic_push(d, uy):
    """Plastic displacement after a monotonic push from 0 to d along a straight line."""
    dn = _norm(d)
    n = d / np.maximum(dn, 1e-300)[..., None]
    return np.maximum(dn - uy, 0.0)[..., None] * n


"""Accelerometers: absolute acceleration of floor points along a direction fixed in the floor.

One model, :class:`Accelerometers`, serves both the diagram's output port
(:class:`SensorSystem`, one sample) and the vectorised sampling of drakeiso.simulate (many
samples at once).  Each floor body moves through the joint chain of drakeiso.superstructure:
translation t = [x, y, z] (m) and rotation R = Rz(θz)·Ry(θy)·Rx(θx), with the world joint
axes e_z, a_y = Rz·e_y, a_x = Rz·Ry·e_x.  For a sensor at body-frame point p (m), r = R·p:

    ω = θ̇z·e_z + θ̇y·a_y + θ̇x·a_x
    α = θ̈z·e_z + θ̈y·a_y + θ̈x·a_x + θ̇y·(θ̇z·e_z × a_y) + θ̇x·((θ̇z·e_z + θ̇y·a_y) × a_x)
    a_P = ẗ + α × r + ω × (ω × r) + a_g        (m/s²)

read along d' = R·d (d the sensitive direction in the floor frame).  The plant moves
relative to the ground, so the ground acceleration a_g is added; gravity is not measured:
the outputs are kinematic accelerations, as a baseline-corrected record would be.
"""
from __future__ import annotations

import numba
import numpy as np
from pydrake.systems.framework import LeafSystem

from drakeiso.io.model_file import BuildingModel
from drakeiso.superstructure import PlantLayout

_DOFS = ("x", "y", "z", "rz", "ry", "rx")


class Accelerometers:
    """The sensors of every copy of ``model`` on the plant ``layout``:
    ``acc(q, v, vdot, ag)`` with q (T, nq), v and vdot (T, nv), ag (T, 3) returns (T, n)
    accelerations (m/s², one column per sensor and copy, copy-major)."""

    def __init__(self, layout: PlantLayout, model: BuildingModel):
        qi, vi, pts, dirs = [], [], [], []
        for c in range(layout.n_copies):
            for s in model.sensors:
                b = layout.body_of(c, s.floor)
                dofs = layout.body_dofs[b]
                qi.append([dofs[d][0] if d in dofs else -1 for d in _DOFS])
                vi.append([dofs[d][1] if d in dofs else -1 for d in _DOFS])
                pts.append(np.array([*(s.position_m - model.floors[s.floor].com_m), 0.0]) + layout.floor_offset_m[s.floor])
                dirs.append(np.asarray(s.direction, float))
        self.n = len(qi)
        self.qi, self.vi = np.array(qi, int).reshape(-1, 6), np.array(vi, int).reshape(-1, 6)
        self.p = np.array(pts, float).reshape(-1, 3)
        self.d = np.array(dirs, float).reshape(-1, 3)

    def __call__(self, q, v, vdot, ag):
        q, v, vdot, ag = (np.ascontiguousarray(np.atleast_2d(np.asarray(a, float))) for a in (q, v, vdot, ag))
        return _sensor_block(q, v, vdot, ag, self.qi, self.vi, self.p, self.d)


@numba.njit(cache=True)
def _sensor_block(q, v, vdot, ag, qi, vi, p, d):
    """(T, n) accelerations of the module docstring's formula, one sample and sensor at a
    time (q (T, nq), v and vdot (T, nv), ag (T, 3); qi, vi (n, 6) indices of x, y, z, rz, ry,
    rx, −1 where the body has no such DOF; p, d (n, 3) point, m, and direction)."""
    T, n = q.shape[0], qi.shape[0]
    out = np.empty((T, n))
    Q = np.zeros(6)
    V = np.zeros(6)
    A = np.zeros(6)
    for t in range(T):
        for i in range(n):
            for k in range(6):
                Q[k] = q[t, qi[i, k]] if qi[i, k] >= 0 else 0.0
                V[k] = v[t, vi[i, k]] if vi[i, k] >= 0 else 0.0
                A[k] = vdot[t, vi[i, k]] if vi[i, k] >= 0 else 0.0
            ca, sa, cb, sb, cc, sc = np.cos(Q[3]), np.sin(Q[3]), np.cos(Q[4]), np.sin(Q[4]), np.cos(Q[5]), np.sin(Q[5])
            # R = Rz·Ry·Rx; joint axes e_z, a_y = Rz·e_y, a_x = Rz·Ry·e_x
            ayx, ayy, ayz = -sa, ca, 0.0
            axx, axy, axz = ca * cb, sa * cb, -sb
            R00, R01, R02 = ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc
            R10, R11, R12 = sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc
            R20, R21, R22 = -sb, cb * sc, cb * cc
            wz, wy, wx = V[3], V[4], V[5]
            w0 = wy * ayx + wx * axx
            w1 = wy * ayy + wx * axy
            w2 = wz + wy * ayz + wx * axz
            # θ̇y·(θ̇z·e_z × a_y) + θ̇x·((θ̇z·e_z + θ̇y·a_y) × a_x)
            c1x, c1y, c1z = -wz * ayy, wz * ayx, 0.0
            bx, by, bz = wy * ayx, wy * ayy, wz + wy * ayz
            c2x, c2y, c2z = by * axz - bz * axy, bz * axx - bx * axz, bx * axy - by * axx
            al0 = A[4] * ayx + A[5] * axx + wy * c1x + wx * c2x
            al1 = A[4] * ayy + A[5] * axy + wy * c1y + wx * c2y
            al2 = A[3] + A[4] * ayz + A[5] * axz + wy * c1z + wx * c2z
            px, py, pz = p[i, 0], p[i, 1], p[i, 2]
            r0 = R00 * px + R01 * py + R02 * pz
            r1 = R10 * px + R11 * py + R12 * pz
            r2 = R20 * px + R21 * py + R22 * pz
            # ω × r, then ω × (ω × r)
            u0, u1, u2 = w1 * r2 - w2 * r1, w2 * r0 - w0 * r2, w0 * r1 - w1 * r0
            a0 = A[0] + (al1 * r2 - al2 * r1) + (w1 * u2 - w2 * u1) + ag[t, 0]
            a1 = A[1] + (al2 * r0 - al0 * r2) + (w2 * u0 - w0 * u2) + ag[t, 1]
            a2 = A[2] + (al0 * r1 - al1 * r0) + (w0 * u1 - w1 * u0) + ag[t, 2]
            dx, dy, dz = d[i, 0], d[i, 1], d[i, 2]
            e0 = R00 * dx + R01 * dy + R02 * dz
            e1 = R10 * dx + R11 * dy + R12 * dz
            e2 = R20 * dx + R21 * dy + R22 * dz
            out[t, i] = a0 * e0 + a1 * e1 + a2 * e2
    return out


class SensorSystem(LeafSystem):
    """Inputs ``plant_state``, ``generalized_acceleration``, ``ground_acceleration``;
    output ``sensor_accelerations`` (one entry per sensor of the model and copy, m/s²),
    computed by :class:`Accelerometers` (``self.model``)."""

    def __init__(self, layout: PlantLayout, model: BuildingModel):
        super().__init__()
        self.nq, nv = layout.nq, layout.nv
        self.model = Accelerometers(layout, model)
        self.n = self.model.n
        self._state = self.DeclareVectorInputPort("plant_state", self.nq + nv)
        self._vdot = self.DeclareVectorInputPort("generalized_acceleration", nv)
        self._ag = self.DeclareVectorInputPort("ground_acceleration", 3)
        self.DeclareVectorOutputPort("sensor_accelerations", self.n, self._calc)

    def _calc(self, context, out):
        x = self._state.Eval(context)
        out.SetFromVector(self.model(x[: self.nq], x[self.nq:], self._vdot.Eval(context), self._ag.Eval(context))[0])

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

import numpy as np
from pydrake.systems.framework import LeafSystem

from drakeiso.io.model_file import BuildingModel
from drakeiso.superstructure import PlantLayout

_DOFS = ("x", "y", "z", "rz", "ry", "rx")


def _cross(a, b):
    """Element-wise a × b over the last axis (length 3)."""
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], -1)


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

    @staticmethod
    def _take(a, idx):
        return np.where(idx >= 0, np.take(a, np.maximum(idx, 0), axis=1), 0.0)

    CHUNK = 256
    """Samples per block of :meth:`__call__` (its rotation matrices are (T, n, 3, 3): blocks
    keep the memory of long batched records bounded)."""

    def __call__(self, q, v, vdot, ag):
        q, v, vdot, ag = (np.atleast_2d(np.asarray(a, float)) for a in (q, v, vdot, ag))
        if len(q) > self.CHUNK:
            return np.concatenate([self._block(q[i:i + self.CHUNK], v[i:i + self.CHUNK], vdot[i:i + self.CHUNK],
                                               ag[i:i + self.CHUNK]) for i in range(0, len(q), self.CHUNK)])
        return self._block(q, v, vdot, ag)

    def _block(self, q, v, vdot, ag):
        Q = [self._take(q, self.qi[:, k]) for k in range(6)]        # (T, n) each
        V = [self._take(v, self.vi[:, k]) for k in range(6)]
        A = [self._take(vdot, self.vi[:, k]) for k in range(6)]
        ca, sa, cb, sb, cc, sc = np.cos(Q[3]), np.sin(Q[3]), np.cos(Q[4]), np.sin(Q[4]), np.cos(Q[5]), np.sin(Q[5])
        o, z = np.ones_like(ca), np.zeros_like(ca)
        Rz = np.stack([np.stack([ca, -sa, z], -1), np.stack([sa, ca, z], -1), np.stack([z, z, o], -1)], -2)
        Ry = np.stack([np.stack([cb, z, sb], -1), np.stack([z, o, z], -1), np.stack([-sb, z, cb], -1)], -2)
        Rx = np.stack([np.stack([o, z, z], -1), np.stack([z, cc, -sc], -1), np.stack([z, sc, cc], -1)], -2)
        RzRy = Rz @ Ry
        R = RzRy @ Rx                                               # (T, n, 3, 3)
        ez = np.stack([z, z, o], -1)
        ay, ax = Rz[..., :, 1], RzRy[..., :, 0]
        wz, wy, wx = V[3][..., None], V[4][..., None], V[5][..., None]
        w = wz * ez + wy * ay + wx * ax
        alpha = (A[3][..., None] * ez + A[4][..., None] * ay + A[5][..., None] * ax
                 + wy * _cross(wz * ez, ay) + wx * _cross(wz * ez + wy * ay, ax))
        r = np.einsum("tnij,nj->tni", R, self.p)
        a = np.stack([A[0], A[1], A[2]], -1) + _cross(alpha, r) + _cross(w, _cross(w, r)) + ag[:, None, :]
        d = np.einsum("tnij,nj->tni", R, self.d)
        return np.einsum("tni,tni->tn", a, d)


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

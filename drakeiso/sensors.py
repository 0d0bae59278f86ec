"""Accelerometers: absolute acceleration of floor points along a fixed direction.

a_P = a_P,rel + a_g with a_P,rel = J_P·v̇ + J̇_P·v (the plant's translational Jacobian and
bias at the sensor point, so rotation, centripetal and rocking terms are exact) and a_g the
ground acceleration (the plant moves relative to the ground).  Gravity is not measured:
the outputs are kinematic accelerations, m/s², as a baseline-corrected record would be.
The sensitive direction is fixed in the floor's frame (it turns with the floor).
"""
from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem

from drakeiso.io.model_file import BuildingModel
from drakeiso.superstructure import PlantLayout


class SensorSystem(LeafSystem):
    """Inputs ``plant_state``, ``generalized_acceleration``, ``ground_acceleration``;
    output ``sensor_accelerations`` (one entry per sensor of the model and copy, m/s²)."""

    def __init__(self, layout: PlantLayout, model: BuildingModel):
        super().__init__()
        self.plant = layout.plant
        self._pctx = self.plant.CreateDefaultContext()
        nq, nv = layout.nq, layout.nv
        self._state = self.DeclareVectorInputPort("plant_state", nq + nv)
        self._vdot = self.DeclareVectorInputPort("generalized_acceleration", nv)
        self._ag = self.DeclareVectorInputPort("ground_acceleration", 3)
        self.groups = []  # (body, sensor indices, points in body frame (3,k), directions (k,3))
        by_body = {}
        ns = len(model.sensors)
        for c in range(layout.n_copies):
            for i, s in enumerate(model.sensors):
                b = layout.body_of(c, s.floor)
                p = np.array([*(s.position_m - model.floors[s.floor].com_m), 0.0]) + layout.floor_offset_m[s.floor]
                by_body.setdefault(b, []).append((c * ns + i, p, s.direction))
        for b, items in by_body.items():
            self.groups.append((layout.bodies[b], np.array([i for i, _, _ in items]),
                                np.array([p for _, p, _ in items]).T, np.array([d for _, _, d in items])))
        self.n = ns * layout.n_copies
        self.DeclareVectorOutputPort("sensor_accelerations", self.n, self._calc)

    def _calc(self, context, out):
        plant, pc = self.plant, self._pctx
        plant.SetPositionsAndVelocities(pc, self._state.Eval(context))
        vdot = self._vdot.Eval(context)
        ag = self._ag.Eval(context)
        W = plant.world_frame()
        y = np.zeros(self.n)
        for body, idx, pts, dirs in self.groups:
            F = body.body_frame()
            J = plant.CalcJacobianTranslationalVelocity(pc, JacobianWrtVariable.kV, F, pts, W, W)
            bias = plant.CalcBiasTranslationalAcceleration(pc, JacobianWrtVariable.kV, F, pts, W, W)
            a = (J @ vdot).reshape(-1, 3) + bias.T + ag  # (k, 3)
            R = plant.CalcRelativeRotationMatrix(pc, W, F).matrix()
            y[idx] = np.einsum("ij,ij->i", a, dirs @ R.T)
        out.SetFromVector(y)

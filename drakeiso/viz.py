"""3-D view of a building in Drake's Meshcat: box geometry for the floors and bearings.

The building plant registers no geometry (it has no SceneGraph).  :class:`BuildingGeometry`
is a separate geometry source: a ``LeafSystem`` that registers one frame per floor body and
per bearing with a ``SceneGraph``, hangs boxes on them (``illustration`` role) and outputs
their poses (a ``FramePoseVector``) computed from the building's ``plant_state``.
:func:`MakeViewerDiagram` wraps it with a ``SceneGraph`` and a ``MeshcatVisualizer`` in a
diagram whose one input is ``plant_state``, so it can sit next to the diagram of
``MakeIsolatedBuildingDiagram`` (connect its ``plant_state`` output) or be driven from
sampled states (:func:`replay`, :func:`save_html`).

Geometry (the model file has no plan geometry; a view only, not used by the physics):

* each floor: a slab box of thickness ``SLAB_THICKNESS_M`` centred on the floor's centre
  of mass; its plan size covers the bearings and sensors of the model (their positions
  relative to the centre of mass, + 1 m), or, without any, a square of side √(6·I_z/m)
  (the square slab of the floor's mass and inertia);
* each bearing: a ``BEARING_SIZE_M`` box under the base slab at its plan position, placed
  midway between its fixed bottom and its top (which moves with the base), so it shows
  the bearing's deformation;
* a fixed ground slab under the bearings.

Poses are the plant's own body poses (``EvalBodyPoseInWorld``) at positions scaled by
``magnification`` (1: true displacements; > 1 magnifies translations and rotations alike).
"""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (Box, FramePoseVector, GeometryFrame, GeometryInstance,
                              MakePhongIllustrationProperties, MeshcatVisualizer,
                              MeshcatVisualizerParams, Role, SceneGraph)
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder, LeafSystem

SLAB_THICKNESS_M = 0.3
"""Thickness of the floor slab boxes, m."""
BEARING_SIZE_M = (0.8, 0.8, 0.4)
"""Plan x, plan y and height of a bearing box, m."""
FLOOR_RGBA = (0.75, 0.75, 0.78, 0.9)
BEARING_RGBA = (0.85, 0.35, 0.15, 1.0)
GROUND_RGBA = (0.35, 0.5, 0.35, 1.0)


def _bearing_arms(building) -> np.ndarray:
    """(nb, 2) plan arms of the model's bearings from the base body's centre of mass, m
    (as drakeiso.diagram places them)."""
    model, layout = building.model, building.layout
    base_com = layout.body_com_m[0][:2]
    return np.array([b.position_m - (model.floors[0].com_m if b.lumped else base_com)
                     for b in model.bearings]).reshape(-1, 2)


def _slab_size(model, floor) -> tuple:
    """Plan size (x, y) of a floor slab box, m (see the module docstring)."""
    pts = [b.position_m for b in model.bearings if not b.lumped]
    pts += [s.position_m for s in model.sensors]
    if pts:
        r = np.abs(np.array(pts) - floor.com_m)
        half = np.max(r, axis=0) + 1.0
        return float(2 * half[0]), float(2 * half[1])
    side = float(np.sqrt(6.0 * floor.inertia_z_kg_m2 / floor.mass_kg))
    return side, side


class BuildingGeometry(LeafSystem):
    """Geometry source of a building: input ``plant_state`` (nq + nv), output
    ``geometry_pose`` (FramePoseVector for the SceneGraph's source pose port)."""

    def __init__(self, building, scene_graph: SceneGraph, magnification: float = 1.0):
        super().__init__()
        self.building = building
        self.plant = building.plant
        self._pctx = self.plant.CreateDefaultContext()
        self.magnification = float(magnification)
        layout, model = building.layout, building.model
        self.nq = layout.nq
        self._state = self.DeclareVectorInputPort("plant_state", layout.nq + layout.nv)
        sg = scene_graph
        self.source_id = sg.RegisterSource(f"drakeiso_{model.name}")
        self.frames = []  # (FrameId, body)
        for b, body in enumerate(layout.bodies):
            fid = sg.RegisterFrame(self.source_id, GeometryFrame(body.name()))
            self.frames.append((fid, body))
            for f, floor in enumerate(model.floors):
                if layout.body_of(b // layout.bodies_per_copy, f) != b:
                    continue
                sx, sy = _slab_size(model, floor)
                g = GeometryInstance(RigidTransform(np.asarray(layout.floor_offset_m[f], float)),
                                     Box(sx, sy, SLAB_THICKNESS_M), f"floor_{floor.name}")
                g.set_illustration_properties(MakePhongIllustrationProperties(np.array(FLOOR_RGBA)))
                sg.RegisterGeometry(self.source_id, fid, g)
        base_com = layout.body_com_m[0]
        z_top = model.floors[0].elevation_m - SLAB_THICKNESS_M / 2  # underside of the base slab
        hb = BEARING_SIZE_M[2]
        self.arms = _bearing_arms(building)
        # bearing top point in the base body frame, and the fixed bottom in the world
        self.top_B = np.column_stack([self.arms, np.full(len(self.arms), z_top - (base_com[2]))])
        self.bottom_W = np.column_stack([base_com[0] + self.arms[:, 0], base_com[1] + self.arms[:, 1],
                                         np.full(len(self.arms), z_top - hb)])
        self.bearing_frames = []
        for i, b in enumerate(model.bearings):
            fid = sg.RegisterFrame(self.source_id, GeometryFrame(f"bearing_{b.name}"))
            g = GeometryInstance(RigidTransform(), Box(*BEARING_SIZE_M), f"bearing_{b.name}")
            g.set_illustration_properties(MakePhongIllustrationProperties(np.array(BEARING_RGBA)))
            sg.RegisterGeometry(self.source_id, fid, g)
            self.bearing_frames.append(fid)
        # fixed ground slab under the bearings
        span = np.array(_slab_size(model, model.floors[0])) + 2.0
        g = GeometryInstance(RigidTransform([base_com[0], base_com[1], z_top - hb - 0.15]),
                             Box(span[0], span[1], 0.3), "ground")
        g.set_illustration_properties(MakePhongIllustrationProperties(np.array(GROUND_RGBA)))
        sg.RegisterAnchoredGeometry(self.source_id, g)
        self.DeclareAbstractOutputPort("geometry_pose", lambda: AbstractValue.Make(FramePoseVector()),
                                       self._calc_poses)

    def _calc_poses(self, context, output):
        x = self._state.Eval(context)
        self.plant.SetPositions(self._pctx, self.magnification * np.asarray(x[: self.nq]))
        poses = output.get_mutable_value()
        poses.clear()
        X_base = None
        for k, (fid, body) in enumerate(self.frames):
            X = self.plant.EvalBodyPoseInWorld(self._pctx, body)
            poses.set_value(fid, X)
            if k == 0:
                X_base = X
        for i, fid in enumerate(self.bearing_frames):
            top = X_base.multiply(self.top_B[i])
            mid = 0.5 * (top + self.bottom_W[i])
            mid[2] = 0.5 * (self.top_B[i][2] + X_base.translation()[2] + self.bottom_W[i][2])
            poses.set_value(fid, RigidTransform(mid))


class ViewerDiagram:
    """A diagram SceneGraph + BuildingGeometry + MeshcatVisualizer with one exported input
    ``plant_state``; ``context`` is its own root context."""

    def __init__(self, building, meshcat, magnification: float = 1.0, publish_period_s: float = 1 / 32):
        builder = DiagramBuilder()
        sg = builder.AddSystem(SceneGraph())
        sg.set_name("scene_graph")
        geom = builder.AddSystem(BuildingGeometry(building, sg, magnification))
        geom.set_name("building_geometry")
        builder.Connect(geom.get_output_port(), sg.get_source_pose_port(geom.source_id))
        builder.ExportInput(geom.get_input_port(), "plant_state")
        params = MeshcatVisualizerParams()
        params.role = Role.kIllustration
        params.publish_period = publish_period_s
        self.visualizer = MeshcatVisualizer.AddToBuilder(builder, sg, meshcat, params)
        self.diagram = builder.Build()
        self.diagram.set_name("building_viewer")
        self.geometry = geom
        self.meshcat = meshcat
        self.context = self.diagram.CreateDefaultContext()
        self._vis_ctx = self.visualizer.GetMyContextFromRoot(self.context)
        self._input = self.diagram.get_input_port(0)

    def show(self, time_s: float, plant_state) -> None:
        """Publish the building at ``plant_state`` (nq + nv) and time ``time_s`` (s)."""
        self.context.SetTime(float(time_s))
        self._input.FixValue(self.context, np.asarray(plant_state, float))
        self.visualizer.ForcedPublish(self._vis_ctx)


def MakeViewerDiagram(building, meshcat, magnification: float = 1.0) -> ViewerDiagram:
    """The viewer of ``building`` (an IsolatedBuilding) on ``meshcat``; see ViewerDiagram."""
    return ViewerDiagram(building, meshcat, magnification)


def replay(viewer: ViewerDiagram, time_s, plant_states, frames_per_second: float = 30.0) -> None:
    """Record the sampled run (times (n,) s, states (n, nq + nv)) as a Meshcat animation
    and publish it (``frames_per_second``: animation frame rate)."""
    t = np.asarray(time_s, float)
    X = np.asarray(plant_states, float)
    viewer.meshcat.DeleteRecording()
    viewer.meshcat.StartRecording(frames_per_second=frames_per_second, set_visualizations_while_recording=False)
    step = max(1, int(round(1.0 / (frames_per_second * max(np.median(np.diff(t)) if len(t) > 1 else 1.0,
                                                           1e-12)))))
    idx = list(range(0, len(t), step))
    if idx[-1] != len(t) - 1:
        idx.append(len(t) - 1)
    for i in idx:
        viewer.show(t[i], X[i])
    viewer.meshcat.StopRecording()
    viewer.meshcat.PublishRecording()


def save_html(building, result, path, magnification: float = 1.0, meshcat=None) -> str:
    """A self-contained HTML replay of ``result`` (a SimulationResult of ``building``) at
    ``path`` (Meshcat's StaticHtml: opens offline in a browser).  Returns the path."""
    from pydrake.geometry import Meshcat

    from drakeiso.io.atomic import atomic_write_text

    meshcat = meshcat or Meshcat()
    viewer = ViewerDiagram(building, meshcat, magnification)
    replay(viewer, result.time_s, result.plant_state)
    atomic_write_text(path, meshcat.StaticHtml())
    return str(path)


class LiveView:
    """Simulator monitor that shows a running simulation: every ``period_s`` of simulated
    time it publishes the plant state of the Runner's root context to the viewer
    (``state_of(root_context)`` -> [q; v], e.g. ``Runner.plant_state_of``)."""

    def __init__(self, viewer: ViewerDiagram, state_of, period_s: float = 1 / 32):
        self.viewer, self.state_of, self.period_s = viewer, state_of, period_s
        self._next = 0.0

    def __call__(self, root_context) -> None:
        t = root_context.get_time()
        if t + 1e-12 < self._next:
            return
        self._next = t + self.period_s
        self.viewer.show(t, self.state_of(root_context))

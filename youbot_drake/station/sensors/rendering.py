"""The RGB-D camera's renderer: one private VTK render engine that sees the world but not the
robot, and the pinhole model of a rendered pixel (the lidar's rays follow it too).

Why a private engine: a renderer added to the SceneGraph (`AddRenderer`) has its poses brought
up to date at every plant step, rendered or not; in the driving scene that alone took the
station from about 14x to 8x real time. `SensorRenderer` holds its own RenderEngineVtk, not in
the SceneGraph, and brings it up to date only when a sensor renders, and only for what moved:
the house is registered once, an object is registered again (pydrake does not bind
`RenderEngine.UpdatePoses`; removing it and registering it at its new pose does the same) only
when it has moved since it was last registered, so sleeping or resting objects cost nothing.
The youBot's own geometry is left out, so no sensor sees the robot's body; the robot keeps all
its SceneGraph roles (Meshcat shows it, contact uses it).

Pixel rays, as measured on RenderEngineVtk (drake 1.51.1) against exact ray casts: pixel (u, v)
looks along ((u + 0.5 - cx) / fx, (v + 0.5 - cy) / fy, 1) in the camera frame, i.e. the pixel's
centre sits half a pixel from where CameraInfo's documentation puts it (it says (u - cx) / fx).
So a principal point at (width / 2, height / 2) gives a symmetric image; CameraInfo's own
(width, height, fov_y) constructor, with cx = width / 2 - 0.5, gives one shifted by half a pixel.
"""

from __future__ import annotations

import os

import numpy as np
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    LightParameter,
    MakeRenderEngineVtk,
    PerceptionProperties,
    RenderCameraCore,
    RenderEngineVtkParams,
    RenderLabel,
    Role,
)
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.sensors import CameraInfo, ImageDepth32F, ImageRgba8U

# The renderer name in the sensors' render cameras (an engine rendering directly ignores it).
RENDERER = "sensors"

# Drake's camera frame C (z forward, x right, y down) in a sensor frame S (x forward, y left,
# z up): C's axes are S's -y, -z and x.
R_SENSOR_CAMERA = RotationMatrix(RollPitchYaw(-np.pi / 2, 0.0, -np.pi / 2))


def _make_engine():
    # Mesa's llvmpipe (the CPU renderer here) splits each frame over worker threads; for small
    # frames on 2 cores the hand-off costs more than it saves. Measured when the lidar still
    # rendered 256 x 2 strips here: on the calling thread 8.1-8.3x real time for the driving
    # scene against 6.4-7.7x (benchmarks/station_speed.py's route, A/B in one session). It must be set before the
    # first GL context; a value the user set wins.
    os.environ.setdefault("LP_NUM_THREADS", "0")
    return MakeRenderEngineVtk(render_params())


def render_params() -> RenderEngineVtkParams:
    """VTK's default light is one headlight along the optical axis, which leaves every
    horizontal face (the floor, the objects' tops) black to a camera with a horizontal axis,
    as the youBot's is. So: a weaker headlight and a light from above, fixed in the world."""
    return RenderEngineVtkParams(lights=[
        LightParameter(type="directional", frame="camera", direction=[0.0, 0.0, 1.0], intensity=0.8),
        LightParameter(type="directional", frame="world", direction=[0.2, 0.1, -1.0], intensity=0.5),
    ])


class SensorRenderer:
    """The sensors' render engine: every geometry with the perception role except the youBot's,
    kept at the poses of the last `update`. A plain object (not a system) that cameras can
    share; build it after `plant.Finalize()`, once every geometry is registered (geometry added
    later is not seen). `hide_robot=False` keeps the robot in view (for tests).

    A sensor calls `update(query_object)` once per reading, then `render_depth` / `render_color`
    with its camera's pose in the world.
    """

    # A geometry is registered again when its pose has changed by more than this since it was
    # last registered (each element of the rotation matrix, and the translation in m).
    POSE_TOLERANCE = 1e-6

    def __init__(self, plant, scene_graph, youbot, hide_robot: bool = True):
        inspector = scene_graph.model_inspector()
        self.engine = _make_engine()
        hidden = set()
        if hide_robot:
            hidden = {plant.GetBodyFrameIdIfExists(b) for b in plant.GetBodyIndices(youbot)} - {None}
        world = inspector.world_frame_id()
        # The geometry that may move: (id, shape, properties); and the pose each was last
        # registered at (none yet: the first update registers them all). The house is on a body
        # welded to the world, not anchored: checked at each update (1-2 us a geometry), it is
        # never registered again.
        self._dynamic = []
        self._registered_at = {}
        for geometry in inspector.GetAllGeometryIds(Role.kPerception):
            frame = inspector.GetFrameId(geometry)
            if frame in hidden:
                continue
            # Copies: the inspector's are SceneGraph's own.
            shape = inspector.GetShape(geometry).Clone()
            properties = _labelled(PerceptionProperties(inspector.GetPerceptionProperties(geometry)))
            if frame == world:  # anchored: its pose in its frame is its pose in the world
                self.engine.RegisterVisual(geometry, shape, properties, inspector.GetPoseInFrame(geometry),
                                           needs_updates=False)
            else:
                self._dynamic.append((geometry, shape, properties))

    def update(self, query_object) -> int:
        """Brings the engine to the poses in `query_object` (a SceneGraph query): registers
        again each geometry that has moved since it was last registered. Returns how many."""
        moved = 0
        for geometry, shape, properties in self._dynamic:
            X_WG = query_object.GetPoseInWorld(geometry)
            last = self._registered_at.get(geometry)
            if last is not None:
                if last.IsNearlyEqualTo(X_WG, self.POSE_TOLERANCE):
                    continue
                self.engine.RemoveGeometry(geometry)
            self.engine.RegisterVisual(geometry, shape, properties, X_WG, needs_updates=False)
            self._registered_at[geometry] = RigidTransform(X_WG)
            moved += 1
        return moved

    def has_geometry(self, geometry) -> bool:
        """Whether the engine draws this geometry (dynamic geometry: after the first update)."""
        return self.engine.has_geometry(geometry)

    def render_depth(self, camera: DepthRenderCamera, X_WC: RigidTransform, image: ImageDepth32F) -> ImageDepth32F:
        """Renders a depth image from camera pose X_WC (Drake's camera frame: z forward, x
        right, y down) into `image` (its size the camera's) and returns it."""
        self.engine.UpdateViewpoint(X_WC @ camera.core().sensor_pose_in_camera_body())
        self.engine.RenderDepthImage(camera, image)
        return image

    def render_color(self, camera: ColorRenderCamera, X_WC: RigidTransform, image: ImageRgba8U) -> ImageRgba8U:
        """As render_depth, for a colour image."""
        self.engine.UpdateViewpoint(X_WC @ camera.core().sensor_pose_in_camera_body())
        self.engine.RenderColorImage(camera, image)
        return image


def _labelled(properties: PerceptionProperties) -> PerceptionProperties:
    """The engine refuses a geometry without a render label. SceneGraph gives one when it
    assigns the perception role (measured: every geometry here has one); this is for safety."""
    if not properties.HasProperty("label", "id"):
        properties.AddProperty("label", "id", RenderLabel.kDontCare)
    return properties


def pinhole(width: int, height: int, focal_px: float, center_x: float | None = None,
            center_y: float | None = None) -> CameraInfo:
    """Square pixels; the principal point defaults to the image's middle (see the module)."""
    cx = width / 2 if center_x is None else center_x
    cy = height / 2 if center_y is None else center_y
    return CameraInfo(width, height, focal_px, focal_px, cx, cy)


def pixel_rays(info: CameraInfo) -> tuple[np.ndarray, np.ndarray]:
    """(x / z, y / z) of each pixel's ray in the camera frame, as two (height, width) arrays."""
    u = (np.arange(info.width()) + 0.5 - info.center_x()) / info.focal_x()
    v = (np.arange(info.height()) + 0.5 - info.center_y()) / info.focal_y()
    return np.meshgrid(u, v)


def depth_camera(info: CameraInfo, depth_min_m: float, depth_max_m: float) -> DepthRenderCamera:
    """A depth camera: depths outside [min, max] (along the optical axis) come
    back as 0 (too close) or inf (too far, or nothing there)."""
    core = RenderCameraCore(RENDERER, info, ClippingRange(depth_min_m, depth_max_m), RigidTransform())
    return DepthRenderCamera(core, DepthRange(depth_min_m, depth_max_m))


def color_camera(info: CameraInfo, near_m: float, far_m: float) -> ColorRenderCamera:
    core = RenderCameraCore(RENDERER, info, ClippingRange(near_m, far_m), RigidTransform())
    return ColorRenderCamera(core, show_window=False)

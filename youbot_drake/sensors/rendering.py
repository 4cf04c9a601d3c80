"""What the render-based sensors (lidar, RGB-D camera) share: one VTK renderer, the robot hidden
from it, and the pinhole model of a rendered pixel.

Pixel rays, as measured on RenderEngineVtk (drake 1.51.1) against exact ray casts: pixel (u, v)
looks along ((u + 0.5 - cx) / fx, (v + 0.5 - cy) / fy, 1) in the camera frame, i.e. the pixel's
centre sits half a pixel from where CameraInfo's documentation puts it (it says (u - cx) / fx).
So a principal point at (width / 2, height / 2) gives a symmetric image; CameraInfo's own
(width, height, fov_y) constructor, with cx = width / 2 - 0.5, gives one shifted by half a pixel.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    LightParameter,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
    Role,
)
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.sensors import CameraInfo

# The one renderer both sensors draw with.
RENDERER = "sensors"

# Drake's camera frame C (z forward, x right, y down) in a sensor frame S (x forward, y left,
# z up): C's axes are S's -y, -z and x.
R_SENSOR_CAMERA = RotationMatrix(RollPitchYaw(-np.pi / 2, 0.0, -np.pi / 2))


def render_params() -> RenderEngineVtkParams:
    """VTK's default light is one headlight along the optical axis, which leaves every
    horizontal face (the floor, the objects' tops) black to a camera with a horizontal axis,
    as the youBot's is. So: a weaker headlight and a light from above, fixed in the world."""
    return RenderEngineVtkParams(lights=[
        LightParameter(type="directional", frame="camera", direction=[0.0, 0.0, 1.0], intensity=0.8),
        LightParameter(type="directional", frame="world", direction=[0.2, 0.1, -1.0], intensity=0.5),
    ])


def add_renderer(scene_graph) -> None:
    """Adds the sensors' VTK renderer (headless; EGL on the CPU here) unless it is there."""
    if not scene_graph.HasRenderer(RENDERER):
        scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(render_params()))


def hide_robot_from_sensors(plant, scene_graph, youbot) -> int:
    """Takes the perception role from every geometry of the youBot, so no sensor sees the
    robot's own body; its illustration (Meshcat) and proximity (contact) roles stay. Call it
    before a context is made. Returns how many geometries lost the role (0 the second time)."""
    source = plant.get_source_id()
    removed = 0
    for body in plant.GetBodyIndices(youbot):
        frame = plant.GetBodyFrameIdIfExists(body)
        if frame is not None:
            removed += scene_graph.RemoveRole(source, frame, Role.kPerception)
    return removed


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
    """A depth camera on RENDERER: depths outside [min, max] (along the optical axis) come
    back as 0 (too close) or inf (too far, or nothing there)."""
    core = RenderCameraCore(RENDERER, info, ClippingRange(depth_min_m, depth_max_m), RigidTransform())
    return DepthRenderCamera(core, DepthRange(depth_min_m, depth_max_m))


def color_camera(info: CameraInfo, near_m: float, far_m: float) -> ColorRenderCamera:
    core = RenderCameraCore(RENDERER, info, ClippingRange(near_m, far_m), RigidTransform())
    return ColorRenderCamera(core, show_window=False)

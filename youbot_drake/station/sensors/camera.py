"""The youBot's RGB-D camera (the course's "rgbdSensor": xyzSensor + rgbSensor).

The camera sits in the casing that turns with the `camera_yaw` joint; it renders from the
`camera_optical` frame relative to the casing's body, so every capture follows the joint, on
the sensors' shared `SensorRenderer` (rendering.py: the world without the robot, brought up to
date from the `query_object` input at each capture).
A capture renders a depth image (32 x 32 by default) into 3-D points and, if the settings ask
for colour, a colour image (512 x 512 by default) with the same view angle. The view angle can
change at run time (the course went down to pi/64 for precise looks): the render cameras are
rebuilt when it changes.

When it captures, on each tick (every period_s at ticks.SENSORS_S after the period's start, and on
a forced unrestricted update, which tools and tests use through `ExecuteForcedEvents`):
- mode "continuous": every tick;
- mode "on_request": on a tick where the `capture` input's value differs from its value at the
  previous tick (0 before the first tick): a counter the robot's program increments is a
  request per increment (two increments between ticks make one capture). Unconnected, the
  camera never captures.

Ports (sensor frame S: x forward along the optical axis, y left, z up; the camera's frame
`camera_optical` is Drake's convention, z forward, x right, y down):
- input `query_object` (SceneGraph's query output);
- input `view_angle` [1] rad (optional; unconnected = settings.view_angle_rad): the field of view
  across the image's larger side; outside [pi/64, 120 deg) a capture raises an error naming it;
- input `capture` [1] (optional; see above);
- output `points` [3 N] m, N = depth_width_px * depth_height_px, flattened row by row:
  `points.reshape(3, N)` gives rows x, y, z; point k is pixel (u, v) = (k % width, k // width),
  row v = 0 at the top. NaN where nothing lies within [range_min_m, range_max_m] of depth
  (distance along the optical axis, the clipping planes of the course's vision sensor);
- output `color_image` (ImageRgba8U; only when settings.color): the last capture's colours;
- output `capture_count` [1]: how many captures so far (a consumer sees a fresh frame when
  it changes); output `capture_time` [1] s: the time of the last capture (NaN before the first).
All outputs are the system's state (the plant's steps never call into Python); `color_image`
copies the state's pixels into an image when read after a capture.
"""

# No `from __future__ import annotations`: yaml_load_typed reads CameraSettings' real field types.

import dataclasses as dc
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from youbot_drake import ticks
from youbot_drake import youbot_model as ym
from youbot_drake.station.sensors.rendering import (
    SensorRenderer,
    color_camera,
    depth_camera,
    pinhole,
    pixel_rays,
)

VIEW_ANGLE_MIN_RAD = math.pi / 64
VIEW_ANGLE_MAX_RAD = math.radians(120.0)  # excluded
MODES = ("on_request", "continuous")


@dc.dataclass
class CameraSettings:
    """The RGB-D camera; the defaults are the course's rgbdSensor."""

    depth_width_px: int = 32
    depth_height_px: int = 32
    color_width_px: int = 512
    color_height_px: int = 512
    # Field of view across the larger side of each image, at start and when `view_angle` is
    # not connected; allowed from pi/64 up to (not including) 120 deg.
    view_angle_rad: float = math.pi / 4
    range_min_m: float = 0.01
    range_max_m: float = 5.0
    # Render colour images too (navigation runs need only the points).
    color: bool = True
    # "on_request" or "continuous" (see the module).
    mode: str = "on_request"
    period_s: float = 0.05

    def problems(self) -> list[tuple[str, str, object]]:
        """(field, what was expected, what it got) for every unusable value; [] when all is well."""
        out = []
        for name in ("depth_width_px", "depth_height_px", "color_width_px", "color_height_px"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                out.append((name, "a whole number of pixels >= 1", value))
        if not VIEW_ANGLE_MIN_RAD <= self.view_angle_rad < VIEW_ANGLE_MAX_RAD:
            out.append(("view_angle_rad", view_angle_expected(), self.view_angle_rad))
        if not self.range_min_m > 0:
            out.append(("range_min_m", "a positive range in m", self.range_min_m))
        if not (self.range_max_m > self.range_min_m and math.isfinite(self.range_max_m)):
            out.append(("range_max_m", f"a finite range greater than range_min_m ({self.range_min_m})",
                        self.range_max_m))
        if not isinstance(self.color, bool):
            out.append(("color", "true or false", self.color))
        if self.mode not in MODES:
            out.append(("mode", " or ".join(MODES), self.mode))
        if not (self.period_s > 0 and math.isfinite(self.period_s)):
            out.append(("period_s", "a positive period in s", self.period_s))
        return out


def view_angle_expected() -> str:
    return (f"a view angle from pi/64 ({VIEW_ANGLE_MIN_RAD:.4f} rad) up to, not including, "
            f"120 deg ({VIEW_ANGLE_MAX_RAD:.4f} rad)")


def _check(settings, what: str) -> None:
    problems = settings.problems()
    if problems:
        raise ValueError("; ".join(f"{what}.{f}: expected {e}, got {g!r}" for f, e, g in problems))


def _focal_px(width: int, height: int, view_angle_rad: float) -> float:
    return (max(width, height) / 2) / math.tan(view_angle_rad / 2)


class _Renders:
    """The render cameras and pixel rays for one view angle."""

    def __init__(self, s: CameraSettings, view_angle_rad: float):
        self.view_angle_rad = view_angle_rad
        w, h = s.depth_width_px, s.depth_height_px
        info = pinhole(w, h, _focal_px(w, h, view_angle_rad))
        self.depth = depth_camera(info, s.range_min_m, s.range_max_m)
        self.depth_image = ImageDepth32F(w, h)  # what it renders into
        x_over_z, y_over_z = pixel_rays(info)
        # The point at unit depth on each pixel's ray, in the sensor frame (x fwd, y left, z up).
        self.rays = np.vstack([np.ones(w * h), -x_over_z.ravel(), -y_over_z.ravel()])
        self.color = None
        if s.color:
            w, h = s.color_width_px, s.color_height_px
            self.color = color_camera(pinhole(w, h, _focal_px(w, h, view_angle_rad)), s.range_min_m, s.range_max_m)
            self.color_image = ImageRgba8U(w, h)


class _Frame:
    """The last colour capture's pixels (h, w, 4), never changed once captured: the copies of
    the state that Drake makes at every tick (twice, captured or not) share them. An image in
    the state was copied whole each time: 1 MB, 71 us a copy at 512 x 512."""

    __slots__ = ("pixels",)

    def __init__(self, pixels: np.ndarray):
        pixels.flags.writeable = False
        self.pixels = pixels

    def __deepcopy__(self, memo):
        return self


class RgbdCamera(LeafSystem):
    """The course's RGB-D camera on the youBot's turning casing; see the module for its ports."""

    def __init__(self, plant, youbot, renderer: SensorRenderer, settings: CameraSettings | None = None):
        super().__init__()
        self._settings = s = settings or CameraSettings()
        _check(s, "camera settings")
        self._renderer = renderer
        frame = plant.GetFrameByName(ym.CAMERA_FRAME, youbot)
        self._parent = plant.GetBodyFrameIdOrThrow(frame.body().index())
        self._X_PC = frame.GetFixedPoseInBodyFrame()
        self._renders = _Renders(s, s.view_angle_rad)

        n = s.depth_width_px * s.depth_height_px
        self._query = self.DeclareAbstractInputPort("query_object", AbstractValue.Make(QueryObject()))
        self._view_angle = self.DeclareVectorInputPort("view_angle", 1)
        self._capture = self.DeclareVectorInputPort("capture", 1)
        self._points = self.DeclareDiscreteState(np.full(3 * n, np.nan))
        self._count = self.DeclareDiscreteState(np.zeros(1))
        self._time = self.DeclareDiscreteState(np.full(1, np.nan))
        self._last_request = self.DeclareDiscreteState(np.zeros(1))
        self.DeclareStateOutputPort("points", self._points)
        self._image = None
        if s.color:
            w, h = s.color_width_px, s.color_height_px
            self._image = self.DeclareAbstractState(AbstractValue.Make(_Frame(np.zeros((h, w, 4), np.uint8))))
            # The frame's pixels as an image, copied when a consumer reads it after a capture.
            self.DeclareAbstractOutputPort(
                "color_image", lambda: AbstractValue.Make(ImageRgba8U(w, h)), self._calc_color,
                prerequisites_of_calc={self.abstract_state_ticket(self._image)})
        self.DeclareStateOutputPort("capture_count", self._count)
        self.DeclareStateOutputPort("capture_time", self._time)
        self.DeclarePeriodicUnrestrictedUpdateEvent(s.period_s, ticks.SENSORS_S, self._tick)
        self.DeclareForcedUnrestrictedUpdateEvent(self._tick)

    @property
    def settings(self) -> CameraSettings:
        return self._settings

    def _requested(self, context, state) -> bool:
        if self._settings.mode == "continuous":
            return True
        if not self._capture.HasValue(context):
            return False
        value = self._capture.Eval(context)[0]
        last = state.get_mutable_discrete_state().get_mutable_vector(self._last_request)
        changed = value != last.GetAtIndex(0)
        last.SetAtIndex(0, value)
        return changed

    def _current_view_angle(self, context) -> float:
        if not self._view_angle.HasValue(context):
            return self._settings.view_angle_rad
        angle = float(self._view_angle.Eval(context)[0])
        if not VIEW_ANGLE_MIN_RAD <= angle < VIEW_ANGLE_MAX_RAD:
            raise ValueError(f"{self.get_name() or 'camera'}: input view_angle: expected "
                             f"{view_angle_expected()}, got {angle!r}")
        return angle

    def _tick(self, context, state):
        if not self._requested(context, state):
            return EventStatus.DidNothing()
        angle = self._current_view_angle(context)
        if angle != self._renders.view_angle_rad:
            # A cache, not state: the render cameras are a function of the angle alone.
            self._renders = _Renders(self._settings, angle)
        renders = self._renders
        query = self._query.Eval(context)
        self._renderer.update(query)
        X_WC = query.GetPoseInWorld(self._parent) @ self._X_PC
        depth = np.asarray(self._renderer.render_depth(renders.depth, X_WC, renders.depth_image).data)[:, :, 0].ravel()
        # 0 (too close) and inf (too far, or nothing) are no returns.
        depth = np.where((depth > 0) & np.isfinite(depth), depth, np.nan)
        discrete = state.get_mutable_discrete_state()
        discrete.get_mutable_vector(self._points).SetFromVector((depth * renders.rays).ravel())
        count = discrete.get_mutable_vector(self._count)
        count.SetAtIndex(0, count.GetAtIndex(0) + 1)
        discrete.get_mutable_vector(self._time).SetAtIndex(0, context.get_time())
        if renders.color is not None:
            image = self._renderer.render_color(renders.color, X_WC, renders.color_image)
            state.get_mutable_abstract_state(self._image).set_value(_Frame(np.array(image.data)))

    def _calc_color(self, context, output):
        output.get_mutable_value().mutable_data[:] = context.get_abstract_state(self._image).get_value().pixels


def add_camera(builder, plant, scene_graph, youbot, settings: CameraSettings | None = None,
               name: str = "youbot.camera", renderer: SensorRenderer | None = None) -> RgbdCamera:
    """Adds the camera, rendering on `renderer` (a new SensorRenderer without the robot if None;
    pass one to share it between cameras), and feeds it the scene graph's queries (`view_angle`
    and `capture` are left for the caller). Call after plant.Finalize() and before building."""
    if renderer is None:
        renderer = SensorRenderer(plant, scene_graph, youbot)
    camera = builder.AddNamedSystem(name, RgbdCamera(plant, youbot, renderer, settings))
    builder.Connect(scene_graph.get_query_output_port(), camera.GetInputPort("query_object"))
    return camera

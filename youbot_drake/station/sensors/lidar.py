"""The Hokuyo lidar (the course's "fastHokuyo"): depth strips rendered from the hokuyo frame.

The course's sensor is two pinhole vision sensors side by side, each a strip of 256 pixels over
120 deg, aimed at +60 and -60 deg: 512 rays over 240 deg, the 120 deg behind blind. Here each
strip is a depth image of height 2 (VTK rejects height 1) whose principal point sits on the
centre of row 0, so row 0 is exactly the scan plane; the system keeps that row.

`HokuyoLidar` renders the strips on the sensors' shared `SensorRenderer` (rendering.py: a
private render engine without the robot, brought up to date from the `query_object` input at
each scan) in a periodic discrete update, and keeps the scan in its discrete state; the outputs
are that state, so the plant's steps never call into Python.

Ports (sensor frame S = the `hokuyo` frame: x forward, y left, z up; the scan plane is z = 0,
0.174 m above the floor, 0.23 m forward of the base centre):
- input `query_object` (SceneGraph's query output);
- output `ranges` [N] m: range along each ray; a ray with no return within
  [range_min_m, range_max_m] reads range_max_m;
- output `angles` [N] rad: each ray's angle about S's z axis (0 = straight ahead), from its
  pixel with the pinhole model; increasing, i.e. ordered from right to left. A strip's rays are
  not evenly spaced in angle: 0.78 deg apart on its axis, 0.19 deg at its edges (default strips);
- output `hit` [N]: 1.0 where the ray returned within range, 0.0 where not;
- output `points` [3 N] m: the hit points in S, flattened row by row: `points.reshape(3, N)`
  gives rows x, y, z (z = 0); NaN where a ray has no return.
N = len(strip_yaws_deg) * pixels_per_strip (512 by default).

Timing: a scan every period_s, ticks.SENSORS_S (0.5 ms) after each
period's start, when the plant and the driver have updated (ticks.py). A discrete system
updating at the same instant reads the scan of the previous tick; the robot's program ticks later.
A forced discrete update also scans (for tools and tests: `ExecuteForcedEvents`).
"""

# No `from __future__ import annotations`: yaml_load_typed reads LidarSettings' real field types.

import dataclasses as dc
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageDepth32F

from youbot_drake import ticks
from youbot_drake import youbot_model as ym
from youbot_drake.station.sensors.rendering import (
    R_SENSOR_CAMERA,
    SensorRenderer,
    depth_camera,
    pinhole,
    pixel_rays,
)


@dc.dataclass
class LidarSettings:
    """The lidar's strips and range; the defaults are the course's fastHokuyo."""

    pixels_per_strip: int = 256
    # Horizontal field of view of each strip (pinhole: strictly between 0 and 180 deg).
    strip_fov_deg: float = 120.0
    # Where each strip's optical axis points, about the sensor's z axis (0 = forward, + = left).
    strip_yaws_deg: list[float] = dc.field(default_factory=lambda: [60.0, -60.0])
    range_min_m: float = 0.01
    range_max_m: float = 5.0
    period_s: float = 0.05

    @property
    def num_rays(self) -> int:
        return self.pixels_per_strip * len(self.strip_yaws_deg)

    def problems(self) -> list[tuple[str, str, object]]:
        """(field, what was expected, what it got) for every unusable value; [] when all is well."""
        out = []
        if not (isinstance(self.pixels_per_strip, int) and self.pixels_per_strip >= 1):
            out.append(("pixels_per_strip", "a whole number of pixels >= 1", self.pixels_per_strip))
        if not 0 < self.strip_fov_deg < 180:
            out.append(("strip_fov_deg", "a field of view strictly between 0 and 180 deg", self.strip_fov_deg))
        if not self.strip_yaws_deg or not all(-180 <= a <= 180 for a in self.strip_yaws_deg):
            out.append(("strip_yaws_deg", "one or more yaws between -180 and 180 deg", self.strip_yaws_deg))
        if not self.range_min_m > 0:
            out.append(("range_min_m", "a positive range in m", self.range_min_m))
        if not (self.range_max_m > self.range_min_m and math.isfinite(self.range_max_m)):
            out.append(("range_max_m", f"a finite range greater than range_min_m ({self.range_min_m})",
                        self.range_max_m))
        if not (self.period_s > 0 and math.isfinite(self.period_s)):
            out.append(("period_s", "a positive period in s", self.period_s))
        return out


def _check(settings, what: str) -> None:
    problems = settings.problems()
    if problems:
        raise ValueError("; ".join(f"{what}.{f}: expected {e}, got {g!r}" for f, e, g in problems))


class _Strip:
    """One depth strip: its render camera, its pose on the body, and its rays in the sensor frame."""

    def __init__(self, settings: LidarSettings, yaw_deg: float, X_BS: RigidTransform):
        width = settings.pixels_per_strip
        focal = (width / 2) / math.tan(math.radians(settings.strip_fov_deg) / 2)
        # Row 0's centre on the optical axis: its rays lie in the scan plane.
        info = pinhole(width, 2, focal, center_y=0.5)
        # Depth along the axis is range * cos(angle off the axis): ask for what the range allows.
        half_fov = math.radians(settings.strip_fov_deg) / 2
        self.camera = depth_camera(info, settings.range_min_m * math.cos(half_fov), settings.range_max_m)
        self.image = ImageDepth32F(width, 2)  # what it renders into
        yaw = math.radians(yaw_deg)
        self.X_BC = X_BS @ RigidTransform(RotationMatrix.MakeZRotation(yaw) @ R_SENSOR_CAMERA)
        x_over_z = pixel_rays(info)[0][0]
        # Camera x is the sensor's right: a pixel right of centre turns the ray clockwise.
        self.angles = yaw - np.arctan(x_over_z)
        self.range_per_depth = np.sqrt(1.0 + x_over_z**2)


class HokuyoLidar(LeafSystem):
    """The course's fastHokuyo on the youBot's `hokuyo` frame; see the module for its ports."""

    def __init__(self, plant, youbot, renderer: SensorRenderer, settings: LidarSettings | None = None):
        super().__init__()
        self._settings = settings = settings or LidarSettings()
        _check(settings, "lidar settings")
        self._renderer = renderer
        frame = plant.GetFrameByName(ym.HOKUYO_FRAME, youbot)
        self._parent = plant.GetBodyFrameIdOrThrow(frame.body().index())
        X_BS = frame.GetFixedPoseInBodyFrame()
        self._strips = [_Strip(settings, yaw, X_BS) for yaw in settings.strip_yaws_deg]
        angles = np.concatenate([s.angles for s in self._strips])
        # Right to left over all strips, whatever order the settings list them in.
        self._order = np.argsort(angles, kind="stable")
        self._angles = angles[self._order]
        self._range_per_depth = np.concatenate([s.range_per_depth for s in self._strips])[self._order]
        self._direction = np.vstack([np.cos(self._angles), np.sin(self._angles), np.zeros_like(self._angles)])

        n = settings.num_rays
        self._query = self.DeclareAbstractInputPort("query_object", AbstractValue.Make(QueryObject()))
        self._ranges = self.DeclareDiscreteState(np.full(n, settings.range_max_m))
        self._hit = self.DeclareDiscreteState(np.zeros(n))
        self._points = self.DeclareDiscreteState(np.full(3 * n, np.nan))
        self.DeclareStateOutputPort("ranges", self._ranges)
        self.DeclareStateOutputPort("hit", self._hit)
        self.DeclareStateOutputPort("points", self._points)
        self.DeclareVectorOutputPort(
            "angles", n, lambda context, out: out.SetFromVector(self._angles),
            prerequisites_of_calc={self.nothing_ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(settings.period_s, ticks.SENSORS_S, self._scan)
        self.DeclareForcedDiscreteUpdateEvent(self._scan)

    @property
    def settings(self) -> LidarSettings:
        return self._settings

    def ray_angles(self) -> np.ndarray:
        """The `angles` output's values (constant)."""
        return self._angles.copy()

    def _scan(self, context, discrete_state):
        query = self._query.Eval(context)
        self._renderer.update(query)
        X_WB = query.GetPoseInWorld(self._parent)
        depth = np.concatenate([
            np.asarray(self._renderer.render_depth(s.camera, X_WB @ s.X_BC, s.image).data)[0, :, 0]
            for s in self._strips
        ])[self._order]
        s = self._settings
        with np.errstate(invalid="ignore"):  # inf (nothing within range) times the scale
            ranges = depth * self._range_per_depth
        hit = np.isfinite(ranges) & (ranges >= s.range_min_m) & (ranges <= s.range_max_m)
        discrete_state.get_mutable_vector(self._ranges).SetFromVector(np.where(hit, ranges, s.range_max_m))
        discrete_state.get_mutable_vector(self._hit).SetFromVector(hit.astype(float))
        points = np.where(hit, ranges, np.nan) * self._direction
        discrete_state.get_mutable_vector(self._points).SetFromVector(points.ravel())


def add_lidar(builder, plant, scene_graph, youbot, settings: LidarSettings | None = None,
              name: str = "youbot.lidar", renderer: SensorRenderer | None = None) -> HokuyoLidar:
    """Adds the lidar, rendering on `renderer` (a new SensorRenderer without the robot if None;
    pass one to share it with the camera), and feeds it the scene graph's queries. Call after
    plant.Finalize() and before building."""
    if renderer is None:
        renderer = SensorRenderer(plant, scene_graph, youbot)
    lidar = builder.AddNamedSystem(name, HokuyoLidar(plant, youbot, renderer, settings))
    builder.Connect(scene_graph.get_query_output_port(), lidar.GetInputPort("query_object"))
    return lidar

"""The Hokuyo lidar (the course's "fastHokuyo"): rays cast in the scan plane of the hokuyo frame.

The course's sensor is two pinhole vision sensors side by side, each a strip of 256 pixels over
120 deg, aimed at +60 and -60 deg: 512 rays over 240 deg, the 120 deg behind blind. Here each
ray is a pixel's of such a strip, atan((u - cx + 0.5) / fx) off the strip's axis (the pinhole
model of rendering.py), cast exactly against the scene's boxes, cylinders and spheres
(ray_cast.py: every perceived geometry but the robot's, posed from the `query_object` input at
each scan). It reads what a depth render of the strips read, without pixels: measured against
the rendered strips at the same poses, the same rays return and their ranges agree to the
renderer's tessellation of cylinders (tests/test_lidar.py: on house_2022, 95 % within 1.1 mm,
all within 4.2 mm). A scan took 0.39-0.55 ms against 1.0-1.2 ms for the two rendered strips
(benchmarks/sensor_speed.py, old and new in one session).

`HokuyoLidar` casts in a periodic discrete update and keeps the scan in its discrete state; the
outputs are that state, so the plant's steps never call into Python.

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
from pydrake.systems.framework import LeafSystem

from youbot_drake import ticks
from youbot_drake import youbot_model as ym
from youbot_drake.station.sensors.ray_cast import SceneShapes
from youbot_drake.station.sensors.rendering import pinhole, pixel_rays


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


def strip_angles(settings: LidarSettings, yaw_deg: float) -> np.ndarray:
    """Each pixel's ray angle (rad, about the sensor's z, + = left) in the strip aimed at yaw_deg."""
    width = settings.pixels_per_strip
    focal = (width / 2) / math.tan(math.radians(settings.strip_fov_deg) / 2)
    # Camera x is the sensor's right: a pixel right of centre turns the ray clockwise.
    x_over_z = pixel_rays(pinhole(width, 2, focal, center_y=0.5))[0][0]
    return math.radians(yaw_deg) - np.arctan(x_over_z)


class HokuyoLidar(LeafSystem):
    """The course's fastHokuyo on the youBot's `hokuyo` frame; see the module for its ports."""

    def __init__(self, plant, scene_graph, youbot, settings: LidarSettings | None = None):
        super().__init__()
        self._settings = settings = settings or LidarSettings()
        _check(settings, "lidar settings")
        robot = {plant.GetBodyFrameIdIfExists(b) for b in plant.GetBodyIndices(youbot)} - {None}
        self._scene = SceneShapes(scene_graph.model_inspector(), hidden_frames=robot)
        frame = plant.GetFrameByName(ym.HOKUYO_FRAME, youbot)
        self._parent = plant.GetBodyFrameIdOrThrow(frame.body().index())
        self._X_BS = frame.GetFixedPoseInBodyFrame()
        # Right to left over all strips, whatever order the settings list them in.
        angles = np.concatenate([strip_angles(settings, yaw) for yaw in settings.strip_yaws_deg])
        self._angles = np.sort(angles, kind="stable")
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

    def _scan(self, context, discrete_state):
        query = self._query.Eval(context)
        X_WS = query.GetPoseInWorld(self._parent) @ self._X_BS
        s = self._settings
        R_WS = X_WS.rotation().matrix()
        ranges = self._scene.cast(query, X_WS.translation(), (R_WS @ self._direction).T,
                                  plane_normal=R_WS[:, 2], max_range=s.range_max_m)
        hit = (ranges >= s.range_min_m) & (ranges <= s.range_max_m)
        discrete_state.get_mutable_vector(self._ranges).SetFromVector(np.where(hit, ranges, s.range_max_m))
        discrete_state.get_mutable_vector(self._hit).SetFromVector(hit.astype(float))
        points = np.where(hit, ranges, np.nan) * self._direction
        discrete_state.get_mutable_vector(self._points).SetFromVector(points.ravel())


def add_lidar(builder, plant, scene_graph, youbot, settings: LidarSettings | None = None,
              name: str = "youbot.lidar") -> HokuyoLidar:
    """Adds the lidar and feeds it the scene graph's queries. Call after plant.Finalize() and
    before building."""
    lidar = builder.AddNamedSystem(name, HokuyoLidar(plant, scene_graph, youbot, settings))
    builder.Connect(scene_graph.get_query_output_port(), lidar.GetInputPort("query_object"))
    return lidar

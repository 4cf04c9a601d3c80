"""The manipulation phases' small steps: look with the camera, drive, move the arm.

Each is a piece of a phase's memory stepped once a control tick. The mission steers the camera
itself (`CameraCommand`, part of its state); the base and the arm are the planner's and the
grasp controller's: a `Drive` or a `Grasp` step waits for their status on the request it made.

Looking: a series of shots (mission/shots.py), each a camera yaw and a view angle. The
camera turns on its own yaw joint and its view angle can narrow (the course's `rgbdSensor`:
pi/4 wide, down to pi/64 for precise looks). A shot waits for the joint to
settle on its yaw, asks for a capture (the camera's `capture` counter), waits for the frame
and turns its points into the world frame with the robot's estimated pose, which is held
still meanwhile. The 32 x 32 depth image of a narrow shot is dense: at pi/12 and 1 m a pixel
spans about 8 mm.
"""

import dataclasses as dc
import math

import numpy as np

from youbot_drake.autonomy.perception.registration import point_colors
from youbot_drake.autonomy.values import Shared


@dc.dataclass(frozen=True)
class LookSettings:
    settle_rad: float = math.radians(0.5)
    # The joint and the base come to rest for at least this long before a capture (s).
    settle_s: float = 0.3
    # A shot that gets no frame in this long is given up (s).
    timeout_s: float = 3.0


@dc.dataclass
class CameraCommand:
    yaw_rad: float = 0.0
    view_angle_rad: float = math.pi / 4
    capture: int = 0


class Look:
    """Takes `shots` (mission.shots.Shot) in turn; `step` returns True when all are taken; `points_W` (k, 3) holds
    what they saw (NaN-free). Given the colour image at each step, it also keeps each point's
    colour (`colors`, (k, 3) in [0, 1], NaN where not known: perception.registration) and
    where the camera stood when it saw it (`views_W`, (k, 3)); without it those stay NaN."""

    def __init__(self, shots, started_at: float):
        self.shots = list(shots)
        self.index = 0
        self.shot_started = started_at
        self.requested_count = None
        self.points_W = np.zeros((0, 3))
        self.colors = np.zeros((0, 3))
        self.views_W = np.zeros((0, 3))
        self.camera_xy = None  # where the camera stood at the last shot (world)

    @property
    def done(self) -> bool:
        return self.index >= len(self.shots)

    def step(self, t: float, camera: CameraCommand, camera_yaw_measured: float, capture_count: float, points_S,
             pose, kinematics, s: LookSettings = LookSettings(), color_image=None) -> bool:
        """One tick: steer the camera (mutates `camera`), capture, collect. `pose` is the
        estimated base pose (x, y, yaw); `kinematics.camera_in_world(yaw, pose)` the camera's.
        `color_image`: None, or a function giving the camera's colour image (called only when a
        frame has come: the image is large)."""
        if self.done:
            return True
        shot = self.shots[self.index]
        camera.yaw_rad, camera.view_angle_rad = shot.camera_yaw_rad, shot.view_angle_rad
        if self.requested_count is None:
            still = abs(camera_yaw_measured - shot.camera_yaw_rad) < s.settle_rad
            if still and t - self.shot_started >= s.settle_s:
                camera.capture += 1
                self.requested_count = capture_count
            elif t - self.shot_started > s.timeout_s + s.settle_s:
                self._next(t)
            return self.done
        if capture_count != self.requested_count:
            points = np.asarray(points_S, dtype=float).reshape(3, -1).T
            seen = np.all(np.isfinite(points), axis=1)
            colors = np.full((len(points), 3), np.nan)
            if color_image is not None:
                colors = point_colors(points, color_image(), shot.view_angle_rad)
            points = points[seen]
            X_WS = kinematics.camera_in_world(camera_yaw_measured, pose)
            self.points_W = np.vstack([self.points_W, X_WS.multiply(points.T).T])
            self.colors = np.vstack([self.colors, colors[seen]])
            self.views_W = np.vstack([self.views_W, np.tile(X_WS.translation(), (len(points), 1))])
            self.camera_xy = X_WS.translation()[:2].copy()
            self._next(t)
        elif t - self.shot_started > s.timeout_s + s.settle_s:
            self._next(t)
        return self.done

    def _next(self, t: float) -> None:
        self.index += 1
        self.shot_started = t
        self.requested_count = None


@dc.dataclass(frozen=True)
class Drive(Shared):
    """The base is on its way to the mission's pose goal `goal_id` (the planner drives it;
    the mission reads the planner's status)."""

    goal_id: int


@dc.dataclass(frozen=True)
class Grasp(Shared):
    """The arm is at the mission's grasp request `request_id` (the grasp controller moves it;
    the mission reads its status)."""

    request_id: int

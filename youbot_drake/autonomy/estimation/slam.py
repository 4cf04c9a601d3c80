"""Milestone 1.iv's estimator: SLAM from the lidar and the wheel odometry alone.

The map frame is the robot's start pose: the estimate starts at (0, 0, 0), exactly, and the
robot never learns where that is in the house.

Every control period (`Slam.step`):
1. Predict: the odometry's increment since the previous period (the motion prior).
2. Track: refine the prediction against the SLAM map (slam_matching.refine: the scan's
   endpoints onto the map's wall faces, with the prediction as a prior). Where the refined scan
   fits badly (a jump, a slip), the correlative search (slam_matching.match) looks around the
   prediction first.
3. Keyframes: every keyframe_distance_m or keyframe_yaw_rad of travel, the pose and its scan
   become a node of the pose graph (slam_graph.py), joined to the previous node by the tracked
   relative pose; the scan is drawn into the SLAM map and the map's likelihood field rebuilt.
   The SLAM map holds keyframe scans only, so it is a function of the keyframes' poses.
4. Loop closures: at a keyframe near an old one (closure_radius_m, and at least
   closure_min_path_m of driving since), the scan is matched by the correlative search over a
   wide window against a submap drawn from the old keyframes around it alone. A match that is
   tight in every direction, refined, and explaining most endpoints becomes an edge between the
   two. One that disagrees with the graph by more than optimize_above_m / optimize_above_rad
   waits for the next closure to confirm it (the same correction); then the graph is
   optimised, the keyframes move, the current pose moves with the newest, and the SLAM map is
   rebuilt from the corrected keyframes. `keyframes` (a KeyframeMap with a version counter)
   then changes, and the mapper (mapping/mapper.py) rebuilds its grid from it.

Tracking against the whole map already holds most loops: on house_2022 the closures found
agreed with the tracked pose to within a centimetre (benchmarks/slam_replay.py), and the graph
was optimised at most once a run.

Costs: tracking is a few Gauss-Newton steps on max_rays endpoints (about 0.5-1 ms a period
in replays on a shared machine); keyframes and closure attempts cost tens of milliseconds
each, once a second or less; a rebuild after a closure some hundreds.
"""

from __future__ import annotations

import dataclasses as dc
import math
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from youbot_drake import ticks
from youbot_drake.autonomy.estimation.particle_filter import relative_pose
from youbot_drake.autonomy.estimation.scan_matching import (
    LikelihoodField,
    LikelihoodFieldSettings,
    scan_endpoints_base,
    scan_rays,
)
from youbot_drake.autonomy.estimation.slam_graph import Edge, optimize
from youbot_drake.autonomy.estimation.slam_matching import MatchSettings, PooledField, match, refine
from youbot_drake.autonomy.mapping.mapper import sensor_pose
from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid
from youbot_drake.autonomy.values import shallow_copy
from youbot_drake.planar import compose, relative

# The course's house is 15 x 15 m; centred on a start anywhere in it, the map must reach 15 m
# each way (GridSettings.size_m), plus the lidar's range past a wall seen from a doorway.
SLAM_GRID_SIZE_M = 2 * 15.0 + 2.0
# The mapper's MapperSettings.ray_interleave in 1.iv: every other ray a period, in turn. The
# SLAM estimator's tracking shares the control tick with the mapper, whose scan drawing is most
# of it. Drawn at the true poses of a recorded run (house_2022, seed 0), every ray and every
# other ray gave the same coverage, precision and recall (benchmarks/slam_replay.py mapper);
# the mapper's CPU time a tick fell from 1.46 to 1.16 ms in a whole run (seed 1).
SLAM_RAY_INTERLEAVE = 2


# The grids' surface margin in 1.iv (GridSettings.surface_margin_cells): in the start frame, wall
# faces fall anywhere in their cells, and a pose a few millimetres off across a face let rays
# grazing it clear its cells (house_2022 seed 1, the run's scans redrawn at the SLAM poses:
# occupied recall 0.945 without, 0.976 with half a cell). With GPS it gained nothing (recall
# 0.986, 0.985) and changed the exploration's path (house_2022 seed 0: done at 97 s, 107 s).
SLAM_SURFACE_MARGIN_CELLS = 0.5


def slam_grid_settings(track_hits: bool = False) -> GridSettings:
    """The grid of a map centred on the start pose (the SLAM map, its closure submaps (resized),
    and the mapper's in 1.iv)."""
    return GridSettings(size_m=SLAM_GRID_SIZE_M, track_hits=track_hits,
                        surface_margin_cells=SLAM_SURFACE_MARGIN_CELLS)


@dc.dataclass
class SlamSettings:
    field: LikelihoodFieldSettings = dc.field(default_factory=lambda: LikelihoodFieldSettings(sigma_m=0.03))
    max_rays: int = 96
    # Tracking matches against the map's part this wide around the robot, cut at each keyframe:
    # the lidar's reach each way, and a margin for the driving until the next.
    field_window_m: float = 12.0
    range_max_m: float = 5.0  # the lidar's (docs/robot.md)
    # Tracking: a few Gauss-Newton steps from the odometry's prediction, which is its prior
    # (3 % wheel slip: a millimetre or two a period).
    # An endpoint further than max_residual_m from its face is left out: the prediction is a few
    # millimetres off, so it hit something the map does not hold yet; a wall's far face, say,
    # whose near face lies 10 cm away (at 0.15 m, such endpoints pulled the pose 10 cm back
    # within 0.3 s: house_2022 replay, seed 0).
    # An endpoint within 4 cm of a mapped hit point where the map shows no straight face counts
    # as explained: a thin diagonal wall seen from both sides has no straight face in the map,
    # and its endpoints put the fit under track_min_inliers for seconds on end (house_diagonal
    # seed 0: 1 deg of yaw lost on odometry alone, pose RMSE 4.7 cm; 0.3 cm with it, the run's
    # readings replayed). Closures keep the strict count.
    track: MatchSettings = dc.field(default_factory=lambda: MatchSettings(
        window_xy_m=0.15, window_yaw_rad=math.radians(4.0), refine_iterations=3,
        prior_xy_std_m=0.02, prior_yaw_std_rad=math.radians(1.0), huber_m=0.01, max_residual_m=0.05,
        point_inlier_m=0.04))
    # Below this share of explained endpoints the refined pose is not trusted: the search runs.
    track_min_inliers: float = 0.6
    keyframe_distance_m: float = 0.3
    keyframe_yaw_rad: float = math.radians(15.0)
    # The sequential edges: the tracked relative pose between consecutive keyframes, this sure.
    sequential_std: tuple[float, float, float] = (0.01, 0.01, math.radians(0.3))
    # Loop closures (see the module).
    closure_radius_m: float = 2.0
    closure_min_path_m: float = 8.0
    closure_every_keyframes: int = 3  # at most one attempt per this many keyframes
    closure_submap_keyframes: int = 12  # each side of the old keyframe
    closure_submap_size_m: float = 14.0
    closure: MatchSettings = dc.field(default_factory=lambda: MatchSettings(
        window_xy_m=0.5, window_yaw_rad=math.radians(6.0), step_yaw_rad=math.radians(0.5)))
    closure_min_inliers: float = 0.85
    closure_min_std_ratio: float = 0.25  # the match must hold in every direction (not a corridor)
    closure_std: tuple[float, float, float] = (0.01, 0.01, math.radians(0.3))
    optimize_above_m: float = 0.01
    optimize_above_rad: float = math.radians(0.2)
    confirm_m: float = 0.015
    confirm_rad: float = math.radians(0.3)
    # The published covariance: what tracking holds (m, rad); the mapper and the mission read it.
    published_std: tuple[float, float, float] = (0.02, 0.02, math.radians(0.5))


@dc.dataclass(frozen=True)
class Keyframe:
    pose: np.ndarray  # (3,) the base in the map, as last optimised
    ranges: np.ndarray  # the scan (float32), with the shared angles of KeyframeMap
    hit: np.ndarray  # bool
    path_m: float  # distance driven (odometry) when it was taken


@dc.dataclass(frozen=True)
class KeyframeMap:
    """What the mapper rebuilds its grid from: the keyframes' poses and scans. `version` changes
    when the poses do (after a loop closure's optimisation)."""

    version: int
    angles: np.ndarray
    keyframes: tuple[Keyframe, ...]


class Slam:
    """The SLAM core (see the module). Plain numpy; `step` once per control period."""

    def __init__(self, settings: SlamSettings = SlamSettings(), angles=None):
        self.settings = settings
        self.pose = np.zeros(3)
        self.last_odometry: np.ndarray | None = None
        self.path_m = 0.0
        self.keyframes: tuple[Keyframe, ...] = ()
        self.edges: tuple[Edge, ...] = ()
        self.grid = OccupancyGrid(slam_grid_settings(track_hits=True), (0.0, 0.0))
        self.field: LikelihoodField | None = None
        self._pooled: PooledField | None = None
        self.version = 0
        self.loop_closures = 0  # closure edges in the graph
        self.optimizations = 0
        self.searches = 0  # tracking periods that needed the correlative search
        self.angles = None if angles is None else np.asarray(angles, dtype=float)
        self._last_closure_keyframe = -10**9
        self._pending: tuple[Edge, np.ndarray] | None = None  # a closure waiting for its confirmation
        self.published = KeyframeMap(0, np.zeros(0), ())

    # Drake copies abstract state at every unrestricted update: the copy shares what is never
    # written in place (tuples of keyframes and edges, the field), and the grid copies on write.
    def __deepcopy__(self, memo):
        twin = shallow_copy(self)
        twin.pose = self.pose.copy()
        twin.last_odometry = None if self.last_odometry is None else self.last_odometry.copy()
        twin.grid = self.grid.__deepcopy__(memo)
        return twin

    def _endpoints(self, ranges, hit):
        rays = scan_rays(self.angles, ranges, hit, self.settings.max_rays)
        return scan_endpoints_base(self.angles, ranges, rays)

    def step(self, odometry, angles, ranges, hit) -> np.ndarray:
        """One control period: odometry pose [3] (its own frame), the scan; returns the pose."""
        s = self.settings
        odometry = np.asarray(odometry, dtype=float).copy()
        if self.angles is None:
            self.angles = np.asarray(angles, dtype=float).copy()
        ranges = np.asarray(ranges, dtype=float)
        hit = np.asarray(hit) > 0.5
        if self.last_odometry is None:
            self.last_odometry = odometry
        delta = relative_pose(self.last_odometry, odometry)
        self.last_odometry = odometry
        self.path_m += float(math.hypot(delta[0], delta[1]))
        predicted = compose(self.pose, delta)
        if self.field is None:
            self.pose = predicted
        else:
            self.pose = self._track(predicted, self._endpoints(ranges, hit))
        if self._keyframe_due():
            self._add_keyframe(ranges, hit)
        return self.pose

    def _track(self, predicted, endpoints):
        s = self.settings
        pose, _, inliers = refine(self.field, predicted, endpoints, s.track)
        if inliers >= s.track_min_inliers:
            return pose
        self.searches += 1
        found = match(self.pooled(), predicted, endpoints, s.track)
        return found.pose if found.inlier_fraction >= s.track_min_inliers else predicted

    def pooled(self) -> PooledField:
        """The SLAM map's field at two resolutions, built when the search first needs it."""
        if self._pooled is None:
            border = int(math.ceil(max(self.settings.track.window_xy_m, 0.0) / self.field.resolution_m))
            self._pooled = PooledField(self.field, self.settings.track.pool_cells, border)
        return self._pooled

    def _keyframe_due(self) -> bool:
        if not self.keyframes:
            return True
        last = self.keyframes[-1].pose
        d = relative_pose(last, self.pose)
        return math.hypot(d[0], d[1]) >= self.settings.keyframe_distance_m or abs(d[2]) >= self.settings.keyframe_yaw_rad

    def _add_keyframe(self, ranges, hit) -> None:
        s = self.settings
        frame = Keyframe(self.pose.copy(), ranges.astype(np.float32), hit.copy(), self.path_m)
        if self.keyframes:
            i = len(self.keyframes) - 1
            z = relative_pose(self.keyframes[-1].pose, self.pose)
            self.edges = self.edges + (Edge(i, i + 1, z, np.diag(np.array(s.sequential_std) ** -2.0)),)
        self.keyframes = self.keyframes + (frame,)
        self.grid.update_scan(sensor_pose(frame.pose), self.angles, ranges, hit, s.range_max_m)
        if not self._try_closure():
            self._rebuild_field()
        self.published = KeyframeMap(self.version, self.angles, self.keyframes)

    def _rebuild_field(self) -> None:
        """The likelihood field of the SLAM map's part around the robot (field_window_m)."""
        self.field = LikelihoodField(self.grid.window(self.pose[:2], self.settings.field_window_m),
                                     self.settings.field)
        self._pooled = None

    # --- loop closures ---

    def _try_closure(self) -> bool:
        """Looks for a loop closure at the newest keyframe; True if it optimised (and rebuilt)."""
        s = self.settings
        k = len(self.keyframes) - 1
        if k - self._last_closure_keyframe < s.closure_every_keyframes:
            return False
        newest = self.keyframes[k]
        old = [j for j, f in enumerate(self.keyframes[:k]) if newest.path_m - f.path_m >= s.closure_min_path_m]
        if not old:
            return False
        poses = np.array([self.keyframes[j].pose[:2] for j in old])
        distance = np.hypot(*(poses - newest.pose[:2]).T)
        if distance.min() > s.closure_radius_m:
            return False
        self._last_closure_keyframe = k
        j = old[int(np.argmin(distance))]
        submap = [i for i in range(max(0, j - s.closure_submap_keyframes), j + s.closure_submap_keyframes + 1)
                  if i in set(old)]
        grid = OccupancyGrid(dc.replace(slam_grid_settings(track_hits=True), size_m=s.closure_submap_size_m),
                             tuple(np.round(self.keyframes[j].pose[:2] / 0.05) * 0.05))
        for i in submap:
            f = self.keyframes[i]
            grid.update_scan(sensor_pose(f.pose), self.angles, f.ranges, f.hit, s.range_max_m)
        field = LikelihoodField(grid, s.field)
        border = int(math.ceil(s.closure.window_xy_m / field.resolution_m))
        found = match(PooledField(field, s.closure.pool_cells, border), newest.pose,
                      self._endpoints(newest.ranges, newest.hit), s.closure)
        # Only a refined match: the search's pose alone is exact to a cell (5 cm), and the
        # tracking is better than that.
        if (not found.refined or found.inlier_fraction < s.closure_min_inliers
                or found.min_std_ratio < s.closure_min_std_ratio):
            return False
        z = relative(self.keyframes[j].pose, found.pose)
        edge = Edge(j, k, z, np.diag(np.array(s.closure_std) ** -2.0), loop=True)
        # The correction in the map frame (a drift's displacement stays put there as the robot turns).
        error = np.array([*(found.pose[:2] - newest.pose[:2]),
                          math.remainder(found.pose[2] - newest.pose[2], 2 * math.pi)])
        if math.hypot(error[0], error[1]) < s.optimize_above_m and abs(error[2]) < s.optimize_above_rad:
            self.edges, self._pending = self.edges + (edge,), None  # the graph agrees already
            self.loop_closures += 1
            return False
        # A closure that would move the graph waits for a second one to say the same (within
        # confirm_m / confirm_rad or half the correction): tracking is good to a centimetre
        # or so, and one closure alone, before this rule and the one above, moved the pose
        # 5 cm off (house_2022 seed 2; not re-run since).
        pending, self._pending = self._pending, (edge, error)
        if pending is None or not _agree(pending[1], error, s):
            return False
        self.edges, self._pending = self.edges + (pending[0], edge), None
        self.loop_closures += 2
        self._optimize()
        return True

    def _optimize(self) -> None:
        before = np.array([f.pose for f in self.keyframes])
        after = optimize(before, list(self.edges))
        self.keyframes = tuple(dc.replace(f, pose=p) for f, p in zip(self.keyframes, after))
        # The current pose moves with the newest keyframe (taken at this very period).
        self.pose = compose(after[-1], relative(before[-1], self.pose))
        self.grid = OccupancyGrid(self.grid.settings, self.grid.center_xy)
        for f in self.keyframes:
            self.grid.update_scan(sensor_pose(f.pose), self.angles, f.ranges, f.hit, self.settings.range_max_m)
        self._rebuild_field()
        self.version += 1
        self.optimizations += 1

    def keyframe_poses(self) -> np.ndarray:
        return np.array([f.pose for f in self.keyframes]).reshape(-1, 3)


def _agree(first, second, s: SlamSettings) -> bool:
    """Whether two closures' corrections (x, y, yaw) say the same (see _try_closure)."""
    d = np.asarray(second) - np.asarray(first)
    return (math.hypot(d[0], d[1]) < max(s.confirm_m, 0.5 * math.hypot(second[0], second[1]))
            and abs(math.remainder(d[2], 2 * math.pi)) < max(s.confirm_rad, 0.5 * abs(second[2])))


class SlamPoseEstimator(LeafSystem):
    """Inputs `odometry.pose` [3], `hokuyo.angles`, `hokuyo.ranges`, `hokuyo.hit` [num_rays].
    Outputs `pose` [x, y, yaw] in the map frame (the start pose), `covariance` [9] (the
    settings' published_std) and `keyframes` (a KeyframeMap, for the mapper's rebuilds)."""

    def __init__(self, period_s: float, settings: SlamSettings = SlamSettings(), num_rays: int = 512):
        super().__init__()
        self._settings = settings
        self._odometry = self.DeclareVectorInputPort("odometry.pose", 3)
        self._scan = [self.DeclareVectorInputPort(f"hokuyo.{n}", num_rays) for n in ("angles", "ranges", "hit")]
        self._slam = self.DeclareAbstractState(AbstractValue.Make(Slam(settings)))
        self._pose = self.DeclareDiscreteState(np.zeros(3))
        covariance = np.diag(np.array(settings.published_std) ** 2).ravel()
        self._covariance = self.DeclareDiscreteState(covariance)
        self._timer = ticks.TickTimer(self)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, ticks.ESTIMATOR_S, self._update)
        self.DeclareStateOutputPort("pose", self._pose)
        self.DeclareStateOutputPort("covariance", self._covariance)
        self.DeclareAbstractOutputPort(
            "keyframes", lambda: AbstractValue.Make(KeyframeMap(0, np.zeros(0), ())),
            lambda context, out: out.set_value(self.slam(context).published),
            prerequisites_of_calc={self.abstract_state_ticket(self._slam)})

    def slam(self, context) -> Slam:
        """The SLAM core in this system's context (for the harness: closures, keyframes)."""
        return context.get_abstract_state(self._slam).get_value()

    def _update(self, context, state):
        start = time.perf_counter()
        slam = state.get_mutable_abstract_state(self._slam).get_value()
        angles, ranges, hit = (port.Eval(context) for port in self._scan)
        pose = slam.step(self._odometry.Eval(context), angles, ranges, hit)
        state.get_mutable_discrete_state(self._pose).SetFromVector(pose)
        self._timer.record(state, start)

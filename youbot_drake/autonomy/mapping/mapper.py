"""The Mapper system: the occupancy grid, updated from each lidar scan at the estimated pose."""

import dataclasses as dc
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from youbot_drake import ticks
from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid
from youbot_drake.planar import compose, position_std
from youbot_drake.youbot_model import HOKUYO_OFFSET_XY


@dc.dataclass
class MapperSettings:
    grid: GridSettings = dc.field(default_factory=GridSettings)
    max_range_m: float = 5.0
    # The robot stands on its footprint, so that floor is free (the lidar never sees it).
    footprint_radius_m: float = 0.3
    # No scan is drawn while the estimate's position standard deviation (m) is above this:
    # a scan at a wrong pose would draw walls where there are none.
    max_position_std_m: float = 0.15
    # Each period draws every ray_interleave-th ray of its scan, starting one ray further on each
    # period, so that ray_interleave periods draw every ray once (1: every ray, every period).
    # The course's 512 rays are a few millimetres apart near the robot, where consecutive
    # scans overlap all but a centimetre or two; the scan's drawing is most of the mapper's tick.
    ray_interleave: int = 1


def sensor_pose(base_pose) -> np.ndarray:
    """The lidar's pose in the map from the base's (x, y, yaw)."""
    return compose(base_pose, (*HOKUYO_OFFSET_XY, 0.0))


class Mapper(LeafSystem):
    """Inputs `pose` [x, y, yaw], `covariance` [9] and the lidar's `hokuyo.ranges`,
    `hokuyo.angles`, `hokuyo.hit`. Output `grid` (an OccupancyGrid, centred at `center_xy`),
    updated every control period while the estimate is sharp enough (with the settings'
    ray_interleave k > 1, from every k-th ray of the scan in turn). `initial_grid` (say, a
    map saved by an earlier run) is the map it starts from, instead of an unknown one.
    With `keyframes` (SLAM, 1.iv), an input `keyframes` (estimation.slam.KeyframeMap): when its
    version changes (the keyframes' poses were corrected), the grid is drawn afresh from the
    keyframes' scans at their poses before the period's scan."""

    def __init__(self, period_s: float, center_xy=(0.0, 0.0), settings: MapperSettings = MapperSettings(),
                 num_rays: int = 512, initial_grid: OccupancyGrid | None = None, keyframes: bool = False):
        super().__init__()
        if not (isinstance(settings.ray_interleave, int) and settings.ray_interleave >= 1):
            raise ValueError("mapper settings.ray_interleave: expected a whole number >= 1, "
                             f"got {settings.ray_interleave!r}")
        self._settings = settings
        self._pose = self.DeclareVectorInputPort("pose", 3)
        self._covariance = self.DeclareVectorInputPort("covariance", 9)
        self._ranges = self.DeclareVectorInputPort("hokuyo.ranges", num_rays)
        self._angles = self.DeclareVectorInputPort("hokuyo.angles", num_rays)
        self._hit = self.DeclareVectorInputPort("hokuyo.hit", num_rays)
        start = initial_grid if initial_grid is not None else OccupancyGrid(settings.grid, center_xy)
        self._grid = self.DeclareAbstractState(AbstractValue.Make(start))
        self._center_xy = center_xy
        self._keyframes = None
        if keyframes:
            self._keyframes = self.DeclareAbstractInputPort("keyframes", AbstractValue.Make(object()))
            self._version = self.DeclareDiscreteState(1)  # the keyframes' version the grid was drawn from
        self._period = self.DeclareDiscreteState(1)  # periods drawn so far (for ray_interleave)
        self._timer = ticks.TickTimer(self)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, ticks.MAPPER_S, self._update)
        # A copy of the state, which is cheap: grids share their cells until one of them writes.
        self.DeclareStateOutputPort("grid", self._grid)

    def _update(self, context, state):
        start = time.perf_counter()
        pose = self._pose.Eval(context)
        if self._keyframes is not None:
            self._rebuild_if_moved(context, state)
        if (np.all(np.isfinite(pose))
                and position_std(self._covariance.Eval(context)) <= self._settings.max_position_std_m):
            grid = state.get_mutable_abstract_state(self._grid).get_value()
            angles, ranges, hit = self._angles.Eval(context), self._ranges.Eval(context), self._hit.Eval(context) > 0.5
            k = self._settings.ray_interleave
            if k > 1:
                periods = state.get_mutable_discrete_state(self._period)
                first = int(periods.GetAtIndex(0)) % k
                periods.SetAtIndex(0, periods.GetAtIndex(0) + 1)
                angles, ranges, hit = angles[first::k], ranges[first::k], hit[first::k]
            grid.update_scan(sensor_pose(pose), angles, ranges, hit, self._settings.max_range_m)
            grid.clear_disc(pose[:2], self._settings.footprint_radius_m)
        # Every tick, drawn or not, so the run's tick times add up the same tick's stages.
        self._timer.record(state, start)

    def _rebuild_if_moved(self, context, state) -> None:
        frames = self._keyframes.Eval(context)
        if frames.version == context.get_discrete_state(self._version).GetAtIndex(0):
            return
        grid = OccupancyGrid(self._settings.grid, self._center_xy)
        for frame in frames.keyframes:
            grid.update_scan(sensor_pose(frame.pose), frames.angles, frame.ranges, frame.hit,
                             self._settings.max_range_m)
            grid.clear_disc(frame.pose[:2], self._settings.footprint_radius_m)
        state.get_mutable_abstract_state(self._grid).set_value(grid)
        state.get_mutable_discrete_state(self._version).SetAtIndex(0, frames.version)

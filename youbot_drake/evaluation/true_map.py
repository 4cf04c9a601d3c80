"""The true occupancy map of a scenario, in the scan plane, and the map-quality metrics.

What the lidar can see is what stands in its scan plane (0.174 m above the floor): walls and
tables; objects (on the tables) and beacons (0.1 m high) are not in it. The grid follows the
robot's occupancy grid's convention: a square of size_m centred at center_xy, indexed
[row = y, col = x], cell (r, c) centred at lower_left + ((c + 0.5) res, (r + 0.5) res).
"""

import dataclasses as dc

import numpy as np
from scipy import ndimage

from youbot_drake.planar import to_local, to_world
from youbot_drake.station.scenario import Scenario
from youbot_drake.youbot_model import CHASSIS_RADIUS_M

SCAN_PLANE_HEIGHT_M = 0.174
# The disc the chassis sweeps when it turns: where it can turn, it can go.
ROBOT_RADIUS_M = CHASSIS_RADIUS_M


@dc.dataclass
class TrueMap:
    occupied: np.ndarray  # bool [rows, cols]: an obstacle stands on the cell's centre
    reachable_free: np.ndarray  # bool: the floor the robot's footprint can sweep from its start
    lower_left_xy: tuple[float, float]
    resolution_m: float

    @property
    def surface(self) -> np.ndarray:
        """Occupied cells that touch the reachable free space: what a lidar can see."""
        return self.occupied & ndimage.binary_dilation(self.reachable_free, structure=np.ones((3, 3), bool))


def cell_centres(center_xy, size_m: float, resolution_m: float):
    n = int(round(size_m / resolution_m))
    x0 = center_xy[0] - size_m / 2
    y0 = center_xy[1] - size_m / 2
    xs = x0 + (np.arange(n) + 0.5) * resolution_m
    ys = y0 + (np.arange(n) + 0.5) * resolution_m
    return np.meshgrid(xs, ys), (x0, y0)


def true_map(scenario: Scenario, center_xy=(0.0, 0.0), size_m: float = 16.0, resolution_m: float = 0.05,
             robot_radius_m: float = ROBOT_RADIUS_M, frame=None) -> TrueMap:
    """The true map; its reachable floor is what a disc of robot_radius_m sweeps from the start
    (a room behind a gap narrower than the robot is not reachable, though cells connect).
    `frame`: the pose (x, y, yaw) in the world of the frame the grid is laid out in (SLAM's map
    frame is the robot's start pose); default the world's. The cells are then the robot's map's
    own, and scoring needs no resampling of the robot's map."""
    (x, y), lower_left = cell_centres(center_xy, size_m, resolution_m)
    start = np.asarray(scenario.robot_start.xy_m, dtype=float)
    if frame is not None:
        world = to_world(frame, np.stack([x, y], axis=-1))
        x, y = world[..., 0], world[..., 1]
        start = to_local(frame, start)
    occupied = np.zeros(x.shape, dtype=bool)
    for thing in [*scenario.house.walls, *scenario.house.tables]:
        if thing.height_m >= SCAN_PLANE_HEIGHT_M:
            occupied |= thing.contains(x, y)
    half = scenario.house.size_m / 2
    inside = (np.abs(x) < half) & (np.abs(y) < half)
    floor = ~occupied & inside
    r = int(np.floor((start[1] - lower_left[1]) / resolution_m))
    c = int(np.floor((start[0] - lower_left[0]) / resolution_m))
    if not (0 <= r < x.shape[0] and 0 <= c < x.shape[1]):
        raise ValueError(f"scenario {scenario.name!r}: the robot's start {start} is not on free floor of the map: "
                         f"the map covers x [{lower_left[0]:g}, {lower_left[0] + size_m:g}], "
                         f"y [{lower_left[1]:g}, {lower_left[1] + size_m:g}] m")
    if not floor[r, c]:
        raise ValueError(f"scenario {scenario.name!r}: the robot's start {start} is not on free floor of the map")
    # Where the robot's centre can be (clear of obstacles by its radius), connected to the start
    # (which is clear: the scenario loader checks the chassis), then the floor its disc sweeps.
    clear = ndimage.distance_transform_edt(floor, sampling=resolution_m) > robot_radius_m
    clear[r, c] = True
    labels, _ = ndimage.label(clear)
    centres = labels == labels[r, c]
    swept = ndimage.distance_transform_edt(~centres, sampling=resolution_m) <= robot_radius_m
    return TrueMap(occupied, swept & floor, lower_left, resolution_m)


def map_quality(truth: TrueMap, known_free: np.ndarray, known_occupied: np.ndarray) -> dict:
    """Coverage of the reachable free area, and occupied precision/recall, all with a one-cell
    tolerance: at 5 cm a wall's face may lie anywhere in the cell beside it, so a free cell
    touching an obstacle's cell may rightly be mapped either way. `coverage_strict` counts
    those cells too."""
    near = np.ones((3, 3), bool)
    reachable = truth.reachable_free
    true_near = ndimage.binary_dilation(truth.occupied, structure=near)
    clear = reachable & ~true_near
    coverage = float((known_free & clear).sum() / clear.sum())
    mapped_near = ndimage.binary_dilation(known_occupied, structure=near)
    mapped = known_occupied.sum()
    surface = truth.surface
    return {
        "coverage": coverage,
        "coverage_strict": float((known_free & reachable).sum() / reachable.sum()),
        "occupied_precision": float((known_occupied & true_near).sum() / mapped) if mapped else 0.0,
        "occupied_recall": float((surface & mapped_near).sum() / surface.sum()),
    }

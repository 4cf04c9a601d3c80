"""What a generated house must show, measured: the floor rasterised, every room and door
reachable by a disc the robot's size, the tables' rims within reach, the objects on the tops,
the beacons on the outer walls.

Each check returns problems as (key, what was expected, what it got), [] when all is well, as
`station/validation.py` does; `generate.py` draws a house again while any is left. The robot's
disc here is larger than the planner's (`CLEARANCE_RADIUS_M`), so a passage the generator
makes is one the planner can use.
"""

from __future__ import annotations

import dataclasses as dc
import math
import typing

import numpy as np
from scipy import ndimage

from youbot_drake.autonomy.planning.grid_planner import PLANNING_RADIUS_M
from youbot_drake.station import validation

if typing.TYPE_CHECKING:
    from youbot_drake.houses.layout import Layout
    from youbot_drake.station.scenario import House, Scenario

Problem = validation.Problem

# The disc (m) that must fit wherever the robot is to go: the planner's (the chassis' turning
# radius and 0.05 m) and 0.05 m more, so what is passable here the planner passes.
CLEARANCE_RADIUS_M = PLANNING_RADIUS_M + 0.05
RESOLUTION_M = 0.025
# The doors: 1.0 m wide at least.
MIN_DOOR_WIDTH_M = 1.0
# Reachable: this share of a room's floor swept by the disc (its corners are not), and every
# free patch of floor larger than this (a sliver behind a table in a corner is not a room).
MIN_ROOM_SWEPT = 0.9
MIN_REGION_M2 = 0.5
# A source table must be reachable from all round (the mission docks anywhere around it), the
# target table on a quarter of its rim at least (the course: "part of its rim can be reached").
MIN_TARGET_ARC_DEG = 90.0
ARC_STEP_DEG = 5.0
# An object's footprint stays inside its table's rim by this much at least (the course's
# table 1 boxes stand 0.3-0.36 m from the centre: up to 0.395 m with their corners).
RIM_MARGIN_M = 0.002


def approach_distance_m(table_radius_m: float) -> float:
    """How far from a table's centre the robot's disc reaches its rim: from there the
    mission's docking move (base_placement: the chassis side-on, its side a few centimetres
    from the rim) is a short straight slide in."""
    # Two cells more: the raster's clearance errs short by up to about that.
    return table_radius_m + CLEARANCE_RADIUS_M + 2 * RESOLUTION_M


@dc.dataclass
class Floor:
    """The house's floor on a raster: cell (r, c) centred at lower_left + ((c, r) + 0.5) res."""

    resolution_m: float
    lower_left: np.ndarray
    free: np.ndarray  # bool [rows, cols]: floor not under a wall or table
    clearance_m: np.ndarray  # distance to the nearest obstacle or the floor's edge (0 off the floor)

    def cell(self, xy) -> tuple[int, int]:
        c, r = np.floor((np.asarray(xy, float) - self.lower_left) / self.resolution_m).astype(int)
        return int(np.clip(r, 0, self.free.shape[0] - 1)), int(np.clip(c, 0, self.free.shape[1] - 1))


def rasterise(house: "House", resolution_m: float = RESOLUTION_M) -> Floor:
    """Walls and tables as obstacles on the house's square floor (each drawn in its own
    bounding box: a wall across the house touches few cells)."""
    half = house.size_m / 2
    n = int(round(house.size_m / resolution_m))
    lower_left = np.array([-half, -half])
    occupied = np.zeros((n, n), bool)
    xs = -half + (np.arange(n) + 0.5) * resolution_m

    def draw(thing, lo, hi):
        c0, r0 = np.clip(np.floor((np.asarray(lo) + half) / resolution_m).astype(int), 0, n)
        c1, r1 = np.clip(np.ceil((np.asarray(hi) + half) / resolution_m).astype(int) + 1, 0, n)
        x, y = np.meshgrid(xs[c0:c1], xs[r0:r1])
        occupied[r0:r1, c0:c1] |= thing.contains(x, y)

    for w in house.walls:
        corners = validation.wall_corners(w)
        draw(w, corners.min(axis=0), corners.max(axis=0))
    for t in house.tables:
        r = t.diameter_m / 2
        draw(t, np.subtract(t.center_xy, r), np.add(t.center_xy, r))
    free = ~occupied
    # The floor's edge counts as an obstacle: pad the raster with occupied cells.
    padded = np.pad(free, 1, constant_values=False)
    clearance = ndimage.distance_transform_edt(padded, sampling=resolution_m)[1:-1, 1:-1]
    # A cell's centre is up to half a cell further from an obstacle's surface than its own.
    return Floor(resolution_m, lower_left, free, np.where(free, clearance - resolution_m / 2, 0.0))


def reachable(floor: Floor, start_xy, radius_m: float = CLEARANCE_RADIUS_M):
    """(where the disc's centre can go from the start, the floor the disc sweeps from there)."""
    clear = floor.clearance_m > radius_m
    labels, _ = ndimage.label(clear, structure=np.ones((3, 3), bool))
    label = labels[floor.cell(start_xy)]
    if label == 0:
        empty = np.zeros_like(clear)
        return empty, empty
    centres = labels == label
    swept = ndimage.distance_transform_edt(~centres, sampling=floor.resolution_m) <= radius_m
    return centres, swept & floor.free


def polygon_mask(floor: Floor, poly: np.ndarray) -> np.ndarray:
    """Cells whose centres lie inside a convex, counter-clockwise polygon."""
    res, (x0, y0) = floor.resolution_m, floor.lower_left
    n_rows, n_cols = floor.free.shape
    c0, r0 = np.clip(np.floor((poly.min(axis=0) - (x0, y0)) / res).astype(int), 0, (n_cols, n_rows))
    c1, r1 = np.clip(np.ceil((poly.max(axis=0) - (x0, y0)) / res).astype(int) + 1, 0, (n_cols, n_rows))
    x, y = np.meshgrid(x0 + (np.arange(c0, c1) + 0.5) * res, y0 + (np.arange(r0, r1) + 0.5) * res)
    inside = np.ones(x.shape, bool)
    for p, q in zip(poly, np.roll(poly, -1, axis=0)):
        inside &= (q[0] - p[0]) * (y - p[1]) - (q[1] - p[1]) * (x - p[0]) >= 0
    mask = np.zeros(floor.free.shape, bool)
    mask[r0:r1, c0:c1] = inside
    return mask


def reachable_arc_deg(centres: np.ndarray, floor: Floor, table_xy, distance_m: float) -> float:
    """The longest arc (deg) of the circle of distance_m round a table whose points the robot's
    centre can reach (where it comes up to the rim)."""
    angles = np.radians(np.arange(0.0, 360.0, ARC_STEP_DEG))
    points = np.asarray(table_xy) + distance_m * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    ok = np.array([centres[floor.cell(p)] for p in points])
    if ok.all():
        return 360.0
    # The longest circular run of reachable points.
    run, best = 0, 0
    for value in np.concatenate([ok, ok]):
        run = run + 1 if value else 0
        best = max(best, run)
    return min(best, len(ok)) * ARC_STEP_DEG


def door_problems(layout: "Layout", centres: np.ndarray, floor: Floor) -> list[Problem]:
    out = []
    for i, cut in enumerate(layout.cuts):
        if cut.door_width_m < MIN_DOOR_WIDTH_M - 1e-9:
            out.append((f"doors[{i}]", f"a door at least {MIN_DOOR_WIDTH_M:g} m wide", round(cut.door_width_m, 3)))
        elif not centres[floor.cell(cut.door_middle)]:
            out.append((f"doors[{i}]", f"a doorway a {CLEARANCE_RADIUS_M:.3f} m disc passes from the start",
                        cut.door_middle.round(2).tolist()))
    return out


def room_problems(layout: "Layout", swept: np.ndarray, floor: Floor) -> list[Problem]:
    out = []
    for i, room in enumerate(layout.rooms):
        inside = polygon_mask(floor, room) & floor.free
        share = swept[inside].sum() / max(inside.sum(), 1)
        if share < MIN_ROOM_SWEPT:
            out.append((f"rooms[{i}]", f"at least {MIN_ROOM_SWEPT:.0%} of the room's floor reachable",
                        round(float(share), 3)))
    regions, count = ndimage.label(floor.free)
    sizes = ndimage.sum(np.ones_like(regions), regions, index=np.arange(1, count + 1)) * floor.resolution_m**2
    touched = ndimage.maximum(swept, regions, index=np.arange(1, count + 1))
    for size, hit in zip(sizes, touched):
        if size >= MIN_REGION_M2 and not hit:
            out.append(("house", f"every free region of the floor reachable (one of {size:.1f} m2 is not)", size))
    return out


def table_problems(house: "House", centres: np.ndarray, floor: Floor) -> list[Problem]:
    out = []
    for i, t in enumerate(house.tables):
        need = 360.0 if t.role in ("easy", "hard") else MIN_TARGET_ARC_DEG
        arc = reachable_arc_deg(centres, floor, t.center_xy, approach_distance_m(t.diameter_m / 2))
        if arc < need:
            out.append((f"house.tables[{i}]", f"a table whose rim the robot reaches over {need:g} deg at least",
                        arc))
    return out


def object_top_problems(house: "House", min_gap_m: float) -> list[Problem]:
    """Objects wholly on their table's top; on the spread (easy) table, min_gap_m apart."""
    out = validation.object_problems(house)
    tables = {t.name: t for t in house.tables}
    for i, o in enumerate(house.objects):
        t = tables[o.table]
        # Upright boxes reach out by their half diagonal, cylinders by their radius; a lying
        # or tilted box by at most half its longest diagonal.
        half = (o.size_m[0] / 2 if o.shape == "cylinder" and o.rpy_deg[:2] == [0.0, 0.0]
                else math.hypot(*o.size_m[:2]) / 2 if o.rpy_deg[:2] == [0.0, 0.0] else math.hypot(*o.size_m) / 2)
        reach = math.dist(o.xyz_m[:2], t.center_xy) + half
        if reach > t.diameter_m / 2 - RIM_MARGIN_M:
            out.append((f"house.objects[{i}].xyz_m", f"an object wholly on {t.name}'s top", o.xyz_m))
    easy = [o for o in house.objects if tables[o.table].role == "easy"]
    for j, o in enumerate(easy):
        for other in easy[:j]:
            if math.dist(o.xyz_m[:2], other.xyz_m[:2]) < min_gap_m - 1e-9:
                out.append((f"house.objects.{o.name}", f"spread objects at least {min_gap_m:g} m apart",
                            other.name))
    return out


def beacon_wall_problems(house: "House", inset_max_m: float) -> list[Problem]:
    """Beacons against the outer walls: within inset_max_m of the floor's edge."""
    half = house.size_m / 2
    return [(f"house.beacons[{i}].xyz_m", f"a beacon on an outer wall (within {inset_max_m:g} m of the edge)",
             b.xyz_m) for i, b in enumerate(house.beacons)
            if half - max(abs(b.xyz_m[0]), abs(b.xyz_m[1])) > inset_max_m + 1e-6]


def house_problems(scenario: "Scenario", layout: "Layout", spread_gap_m: float, beacon_inset_max_m: float, floor: Floor | None = None) -> list[Problem]:
    """Everything a generated house must show, beyond what every scenario passes."""
    floor = floor or rasterise(scenario.house)
    centres, swept = reachable(floor, scenario.robot_start.xy_m)
    if not centres.any():
        return [("robot_start", f"a start where a {CLEARANCE_RADIUS_M:.3f} m disc fits", scenario.robot_start.xy_m)]
    return (door_problems(layout, centres, floor) + room_problems(layout, swept, floor)
            + table_problems(scenario.house, centres, floor)
            + object_top_problems(scenario.house, spread_gap_m)
            + beacon_wall_problems(scenario.house, beacon_inset_max_m))

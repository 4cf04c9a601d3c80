"""Furnishing a floor plan as the course did: three 0.8 m tables, the course's two object sets
on the source tables, three beacons on the outer walls, and a free start.

The object sets are the course's own, read from house_2022's scenario (one home for their
shapes, sizes, masses and colours): table 1's five objects stand upright, spread near the
rim, at new places each time; table 2's five are packed together (two boxes lying, one tilted
at 45 deg, two upright cylinders, touching), and keep the course's arrangement, turned,
mirrored and moved on the top. Plain numpy; the scenario's dataclasses hold the result.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from scipy import ndimage

from youbot_drake.houses.checks import CLEARANCE_RADIUS_M, Floor
from youbot_drake.station import validation
from youbot_drake.station.scenario import Beacon, GraspObject, Table, Wall, load_scenario

# The course's tables: cylinders 0.8 m across.
TABLE_DIAMETER_M = 0.8


@dc.dataclass(frozen=True)
class FurnishSettings:
    # A source table's rim stays this far from any wall and door (house_2022's: 1.0 m), so the
    # robot docks all round it.
    source_rim_to_wall_m: float = 1.0
    # Rim to rim between any two tables (house_2022's tables 1 and 2: 1.2 m).
    table_gap_m: float = 1.2
    # The target table stands anywhere, even near a wall: this chance of a rim-to-wall gap in
    # the near range, else at least the far one.
    target_near_wall_chance: float = 0.4
    target_near_wall_gap_m: tuple[float, float] = (0.15, 0.4)
    target_rim_to_wall_m: float = 0.4
    # A table's rim stays this far from a door's opening, so it does not close the doorway.
    table_to_door_m: float = 1.0
    # Table 1 (the course's): objects 0.31-0.36 m from the centre, at least 0.2 m apart.
    spread_radius_m: tuple[float, float] = (0.31, 0.36)
    spread_gap_m: float = 0.2
    # Table 2's packed group moves on the top by up to this much (house_2022's: 0.25 m).
    packed_offset_m: float = 0.25
    # Beacons: 0.15 m inside the outer walls' centre lines (house_2022's, at 7.3 m), at least
    # this far from the house's corners and from an interior wall's end.
    beacon_inset_m: float = 0.15
    beacon_corner_clear_m: float = 1.0
    beacon_wall_clear_m: float = 0.4
    # The start: this much room beyond the robot's disc, and away from the tables.
    start_margin_m: float = 0.2
    attempts: int = 400


def course_object_sets() -> tuple[list[GraspObject], list[GraspObject]]:
    """The course's spread set (table 1, "easy") and packed set (table 2, "hard")."""
    course = load_scenario("house_2022").house
    roles = {t.name: t.role for t in course.tables}
    centres = {t.name: np.array(t.center_xy) for t in course.tables}
    spread = [o for o in course.objects if roles[o.table] == "easy"]
    packed = [o for o in course.objects if roles[o.table] == "hard"]
    # The packed set's arrangement about its own middle (its offset from its table's centre is
    # drawn anew).
    middle = np.mean([o.xyz_m[:2] for o in packed], axis=0)
    packed = [dc.replace(o, xyz_m=[*(np.array(o.xyz_m[:2]) - middle), o.xyz_m[2]]) for o in packed]
    spread = [dc.replace(o, xyz_m=[*(np.array(o.xyz_m[:2]) - centres[o.table]), o.xyz_m[2]]) for o in spread]
    return spread, packed


def _distance_to_segments(xy, segments) -> float:
    best = math.inf
    for a, b in segments:
        ab = b - a
        t = np.clip(np.dot(xy - a, ab) / np.dot(ab, ab), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(xy - (a + t * ab))))
    return best


def place_tables(rng: np.random.Generator, walls: list[Wall], doors, half_m: float,
                 s: FurnishSettings = FurnishSettings()) -> list[Table] | None:
    """The easy and hard (source) tables with room all round, then the target table anywhere
    (near a wall by chance); None when no place was found."""
    r = TABLE_DIAMETER_M / 2
    near = rng.random() < s.target_near_wall_chance
    wanted = [("Table1", "easy", s.source_rim_to_wall_m, math.inf), ("Table2", "hard", s.source_rim_to_wall_m, math.inf),
              ("TargetTable", "target", *(s.target_near_wall_gap_m if near else (s.target_rim_to_wall_m, math.inf)))]
    tables: list[Table] = []
    for name, role, gap_lo, gap_hi in wanted:
        for _ in range(s.attempts):
            xy = rng.uniform(-half_m + r, half_m - r, size=2)
            gap = min(validation.wall_distance(xy, w) for w in walls) - r
            if not gap_lo <= gap <= gap_hi:
                continue
            if _distance_to_segments(xy, doors) - r < max(s.table_to_door_m, gap_lo):
                continue
            if any(math.dist(xy, t.center_xy) < 2 * r + s.table_gap_m for t in tables):
                continue
            tables.append(Table(name=name, center_xy=[round(float(v), 3) for v in xy], role=role))
            break
        else:
            return None
    return tables


def spread_objects(rng: np.random.Generator, table: Table, course: list[GraspObject],
                   s: FurnishSettings = FurnishSettings()) -> list[GraspObject] | None:
    """The course's spread set upright near the table's rim, at random angles and yaws."""
    placed: list[GraspObject] = []
    for o in course:
        for _ in range(s.attempts):
            angle, radius = rng.uniform(0, 2 * math.pi), rng.uniform(*s.spread_radius_m)
            xy = np.array(table.center_xy) + radius * np.array([math.cos(angle), math.sin(angle)])
            if all(math.dist(xy, p.xyz_m[:2]) >= s.spread_gap_m for p in placed):
                break
        else:
            return None
        yaw = rng.uniform(0.0, 90.0) if o.shape == "box" else 0.0
        placed.append(dc.replace(o, table=table.name, xyz_m=[*(round(float(v), 4) for v in xy), o.xyz_m[2]],
                                 rpy_deg=[0.0, 0.0, round(yaw, 2)]))
    return placed


def packed_objects(rng: np.random.Generator, table: Table, course: list[GraspObject],
                   s: FurnishSettings = FurnishSettings()) -> list[GraspObject]:
    """The course's packed set as the course packed it, turned by a random yaw, mirrored by
    chance, and moved on the top."""
    turn = rng.uniform(-180.0, 180.0)
    mirror = rng.random() < 0.5
    offset_angle, offset = rng.uniform(0, 2 * math.pi), s.packed_offset_m * math.sqrt(rng.random())
    middle = np.array(table.center_xy) + offset * np.array([math.cos(offset_angle), math.sin(offset_angle)])
    c, si = math.cos(math.radians(turn)), math.sin(math.radians(turn))
    placed = []
    for o in course:
        x, y = o.xyz_m[:2]
        roll, pitch, yaw = o.rpy_deg
        if mirror:
            # Reflected across the group's x axis: a box or cylinder, symmetric about its own
            # planes, is then the rotation M R M (M = diag(1, -1, 1)): roll and yaw change sign.
            y, roll, yaw = -y, -roll, -yaw
        xy = middle + [c * x - si * y, si * x + c * y]
        placed.append(dc.replace(o, table=table.name, xyz_m=[*(round(float(v), 4) for v in xy), o.xyz_m[2]],
                                 rpy_deg=[roll, pitch, round(math.remainder(yaw + turn, 360.0), 2)]))
    return placed


def place_beacons(rng: np.random.Generator, interior_walls: list[Wall], half_m: float,
                  s: FurnishSettings = FurnishSettings()) -> list[Beacon] | None:
    """Three beacons on three different outer walls (their centre lines at +/-half_m), clear of
    the corners and of the interior walls' ends (spread so that they localise: validation
    checks it)."""
    sides = rng.choice(4, size=3, replace=False)
    inner = half_m - s.beacon_inset_m
    beacons = []
    for k, side in enumerate(sides):
        for _ in range(s.attempts):
            along = rng.uniform(-half_m + s.beacon_corner_clear_m, half_m - s.beacon_corner_clear_m)
            xy = {0: (along, -inner), 1: (inner, along), 2: (along, inner), 3: (-inner, along)}[int(side)]
            if all(validation.wall_distance(xy, w) >= s.beacon_wall_clear_m for w in interior_walls):
                beacons.append(Beacon(name=f"Beacon{k + 1}", xyz_m=[round(xy[0], 3), round(xy[1], 3), 0.05]))
                break
        else:
            return None
    return beacons


def place_start(rng: np.random.Generator, floor: Floor, s: FurnishSettings = FurnishSettings()):
    """A start (xy, yaw deg) with room to spare in the largest region the robot's disc can
    roam (a smaller one would be a closed pocket); None when there is no room."""
    labels, count = ndimage.label(floor.clearance_m > CLEARANCE_RADIUS_M, structure=np.ones((3, 3), bool))
    if count == 0:
        return None
    largest = 1 + int(np.argmax(ndimage.sum(np.ones_like(labels), labels, index=np.arange(1, count + 1))))
    cells = np.argwhere((labels == largest) & (floor.clearance_m > CLEARANCE_RADIUS_M + s.start_margin_m))
    if not len(cells):
        return None
    r, c = cells[rng.integers(len(cells))]
    xy = floor.lower_left + (np.array([c, r]) + 0.5) * floor.resolution_m
    return [round(float(v), 3) for v in xy], round(float(rng.uniform(-180.0, 180.0)), 1)


def outer_walls(half_m: float, thickness_m: float) -> list[Wall]:
    """The course's four outer walls (house_2022's)."""
    centre, length = half_m - thickness_m / 2, 2 * half_m
    return [Wall(name="Wall1", center_xy=[0.0, centre], yaw_deg=0.0, length_m=length),
            Wall(name="Wall2", center_xy=[0.0, -centre], yaw_deg=0.0, length_m=length),
            Wall(name="Wall3", center_xy=[centre, 0.0], yaw_deg=90.0, length_m=length),
            Wall(name="Wall4", center_xy=[-centre, 0.0], yaw_deg=90.0, length_m=length)]


def segment_wall(name: str, a, b) -> Wall:
    """A wall whose centre line runs from a to b (its yaw in [0, 180) deg)."""
    d = np.subtract(b, a)
    yaw = round(math.degrees(math.atan2(d[1], d[0])), 4) % 180.0
    middle = (np.asarray(a) + np.asarray(b)) / 2
    return Wall(name=name, center_xy=[round(float(v), 4) for v in middle], yaw_deg=yaw,
                length_m=round(float(np.linalg.norm(d)), 4))

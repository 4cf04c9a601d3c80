"""The place plan: the spots on the target table where the objects are put down, the order they
are filled in, and, for each, the approach of the gripper, the docked base pose the arm
reaches it from and the staging point the docking move starts at.

Two ways, the first that gives every object a spot:
- spread: evenly round one ring (`PlaceSettings.spread_radius_m`), the pattern turned until
  every spot has a clear base pose (base_placement.place_spots): a table with room all round;
- packed: a table near walls, whose rim the base reaches only in part: candidate spots on
  rings over the top, each with approaches at a slant as well as straight in, taken greedily
  from one end of the reachable arc, the outer ring first, as far apart as still gives every
  object a spot (`packed_spacings_m`, the widest first).

What a spot keeps clear: the footprint any object can take there, a capsule along the
approach (`footprint`): the gripper closes across the approach on an object's 0.05 m sides, so a
lying box's 0.14 m length lies along it, and an upright object turned any way stays within
0.036 m of the spot. No two footprints come within `gap_m`.

The order: the arm moves in on a spot in the vertical plane from its J0 axis to the spot,
low over the top (the held object's bottom 0.105 m above it before it is lowered; the open
fingers on the way out), so a spot whose footprint lies within `reach_over_m` of that path
(`reaches_over`) is filled after it. A candidate that would make the order circular is left
out; among the spots free to go next, the innermost goes first.

The base's reach is the arm's: base_placement.base_pose_beside stands the J0 axis
SIDE_REACH_M (0.44 m) from the spot, in the middle of the 0.40-0.46 m at which plan_place
solves for objects 0.05-0.12 m tall, and refuses a chassis nearer the table than the
clearance asked for, which keeps spots at least 0.2 m from the centre.
"""

import dataclasses as dc
import math
from typing import NamedTuple

import numpy as np

from youbot_drake.autonomy.manipulation import base_placement
from youbot_drake.autonomy.mission.base_poses import Surroundings, docking
from youbot_drake.autonomy.values import read_only
from youbot_drake.planar import wrap_angle


@dc.dataclass(frozen=True)
class PlaceSettings:
    # Spread: the ring's distance from the table's centre (m), and the pattern's turns tried.
    spread_radius_m: float = 0.28
    spread_turns: int = 12
    # Packed: the rings (m from the centre), outer first. At 0.30 m a lying 0.14 m box reaches
    # 0.37 m, 3 cm inside the rim; at 0.21 m the chassis stands 0.06 m off the rim (0.44 m
    # reach less the 0.19 m from the J0 axis to the chassis' side).
    ring_radii_m: tuple[float, ...] = (0.30, 0.27, 0.24, 0.21)
    # Candidate spots this far apart round each ring (deg).
    bearing_step_deg: float = 3.0
    # The approaches tried at a spot, the first clear one taken: straight in from its bearing,
    # then at these slants (deg). A slant lets a base on the open side reach round towards a wall.
    approach_offsets_deg: tuple[float, ...] = (0.0, 20.0, -20.0, 40.0, -40.0)
    # An object's footprint: a capsule, its axis this long either side of the spot along the
    # approach and this wide about it (m): a lying 0.05 x 0.14 m box and an upright 0.05 m one
    # turned any way both fit.
    footprint_half_length_m: float = 0.045
    footprint_radius_m: float = 0.036
    # No two footprints come closer than this (m): room for a couple of cm of placing error.
    gap_m: float = 0.02
    # The arm's path keeps this far (m) from another spot's footprint or it goes first: half the
    # held object's or the open fingers' width (0.035-0.045 m) and 1 cm.
    reach_over_m: float = 0.055
    # Packed: how much further apart than `gap_m` the spots are tried, the widest first (m).
    packed_spacings_m: tuple[float, ...] = (0.08, 0.04, 0.0)


class PlaceSpot(NamedTuple):
    """One spot of the plan: where the object's centre goes (world xy, m), the gripper's
    approach (world yaw, rad), the docked base pose (x m, y m, yaw rad) and its staging point.
    Its arrays are read-only (`place_spot`): the copies of the mission's state share it."""

    spot_xy: np.ndarray
    approach_yaw_rad: float
    base: np.ndarray
    staging_xy: np.ndarray

    def __deepcopy__(self, memo):
        return self


def place_spot(spot_xy, approach_yaw_rad: float, base, staging_xy) -> PlaceSpot:
    """A PlaceSpot, its arrays read-only copies."""
    return PlaceSpot(read_only(spot_xy), float(approach_yaw_rad), read_only(base), read_only(staging_xy))


def footprint(spot_xy, approach_yaw_rad: float, s: PlaceSettings = PlaceSettings()) -> np.ndarray:
    """The axis of an object's footprint at a spot: its two ends (2 x 2, world m)."""
    half = s.footprint_half_length_m * np.array([math.cos(approach_yaw_rad), math.sin(approach_yaw_rad)])
    return np.array([spot_xy - half, spot_xy + half])


def segment_distance(a, b) -> float:
    """The distance (m) between segments a and b (each 2 x 2: its two ends)."""
    (p, q), (r, t) = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    d1, d2 = q - p, t - r
    cross = lambda u, v: u[0] * v[1] - u[1] * v[0]  # noqa: E731
    denom = cross(d1, d2)
    if abs(denom) > 1e-12:
        u, v = cross(r - p, d2) / denom, cross(r - p, d1) / denom
        if 0.0 <= u <= 1.0 and 0.0 <= v <= 1.0:
            return 0.0  # they cross

    def to_segment(x, e0, e1):
        d = e1 - e0
        k = float(np.clip((x - e0) @ d / (d @ d), 0.0, 1.0)) if d @ d > 0 else 0.0
        return float(np.linalg.norm(x - (e0 + k * d)))

    return min(to_segment(p, r, t), to_segment(q, r, t), to_segment(r, p, q), to_segment(t, p, q))


def touching(a: PlaceSpot, b: PlaceSpot, s: PlaceSettings = PlaceSettings(), extra_m: float = 0.0) -> bool:
    """Whether two spots' footprints come within `gap_m` (+ `extra_m`) of each other."""
    apart = 2 * s.footprint_radius_m + s.gap_m + extra_m
    if np.linalg.norm(np.subtract(a.spot_xy, b.spot_xy)) >= apart + 2 * s.footprint_half_length_m:
        return False  # the axes' ends cannot come nearer than the centres less their lengths
    return segment_distance(footprint(a.spot_xy, a.approach_yaw_rad, s), footprint(b.spot_xy, b.approach_yaw_rad, s)) \
        < apart


def arm_path(spot: PlaceSpot) -> np.ndarray:
    """The horizontal path of the arm to a spot: from its J0 axis to the spot (2 x 2, world m)."""
    j0 = base_placement.BasePose(*(float(v) for v in spot.base)).arm_base_xy()
    return np.array([j0, spot.spot_xy])


def reaches_over(spot: PlaceSpot, other: PlaceSpot, s: PlaceSettings = PlaceSettings()) -> bool:
    """Whether the arm's path to `spot` passes over `other`'s footprint (so `spot` goes first)."""
    return segment_distance(arm_path(spot), footprint(other.spot_xy, other.approach_yaw_rad, s)) \
        < s.footprint_radius_m + s.reach_over_m


def place_order(spots: list, table_xy, s: PlaceSettings = PlaceSettings()) -> list | None:
    """The indices of `spots` in an order in which no place reaches over a spot filled
    before it, the innermost of those free to go first; None if there is none (a cycle)."""
    n = len(spots)
    before = {i: {j for j in range(n) if j != i and reaches_over(spots[j], spots[i], s)} for i in range(n)}
    radius = [float(np.linalg.norm(np.asarray(p.spot_xy) - table_xy)) for p in spots]
    order, left = [], set(range(n))
    while left:
        ready = [i for i in left if not (before[i] & left)]
        if not ready:
            return None
        i = min(ready, key=lambda k: (round(radius[k], 3), k))
        order.append(i)
        left.remove(i)
    return order


def _clear_pose(table_xy, spot_xy, yaw: float, surroundings: Surroundings, min_clearance_m: float):
    """The docked pose (x, y, yaw) beside the table for a spot and an approach, the table's side
    to it left then right, whose chassis keeps `min_clearance_m` from the surroundings; or None."""
    for side in ("left", "right"):
        try:
            base = base_placement.base_pose_beside(table_xy, spot_xy, yaw, side=side, table_radius_m=surroundings.table_radius_m,
                                                   min_clearance_m=min_clearance_m).as_array()
        except ValueError:
            continue
        if surroundings.clearance_m(base) >= min_clearance_m:
            return base
    return None


def _spread(grid, passable, table_xy, count, staging_m, min_clearance_m, surroundings, s) -> list | None:
    """Spots evenly round the spread ring, every one with a clear base pose; or None."""
    for k in range(s.spread_turns):
        plan = []
        try:
            spots = base_placement.place_spots(table_xy, count, s.spread_radius_m,
                                               first_bearing_rad=2 * math.pi * k / (s.spread_turns * count),
                                               table_radius_m=surroundings.table_radius_m)
        except ValueError:  # too many for one ring
            return None
        for spot in spots:
            yaw = math.atan2(table_xy[1] - spot[1], table_xy[0] - spot[0])
            base = _clear_pose(table_xy, spot, yaw, surroundings, min_clearance_m)
            staging = None if base is None else docking(grid, passable, base, table_xy, staging_m, min_clearance_m,
                                                        surroundings)
            if staging is None:
                break
            plan.append(place_spot(spot, yaw, base, staging))
        if len(plan) == count:
            return plan
    return None


class Candidates:
    """The candidate spots: for ring `i` of `ring_radii_m` (outer first) and bearing `k` (of
    360 / bearing_step_deg round it), `spot(i, k)` (world xy) and `options(i, k)`, its clear
    (approach yaw, base pose) pairs, the straight approach first ([] if none). Options are
    worked out when first asked for: an inner ring is often never needed."""

    def __init__(self, table_xy, surroundings: Surroundings, min_clearance_m: float, s: PlaceSettings = PlaceSettings()):
        self.table_xy, self.surroundings, self.min_clearance_m, self.s = table_xy, surroundings, min_clearance_m, s
        self.bearings_rad = np.radians(np.arange(0.0, 360.0, s.bearing_step_deg))
        self._options = {}

    def spot(self, i: int, k: int) -> np.ndarray:
        b = self.bearings_rad[k]
        return self.table_xy + self.s.ring_radii_m[i] * np.array([math.cos(b), math.sin(b)])

    def options(self, i: int, k: int) -> list:
        if (i, k) not in self._options:
            spot, out = self.spot(i, k), []
            for offset in self.s.approach_offsets_deg:
                yaw = wrap_angle(self.bearings_rad[k] + math.pi + math.radians(offset))
                base = _clear_pose(self.table_xy, spot, yaw, self.surroundings, self.min_clearance_m)
                if base is not None:
                    out.append((yaw, base))
            self._options[(i, k)] = out
        return self._options[(i, k)]


def sweep_start(reachable) -> int:
    """Where a sweep round a ring starts: the first bearing (index) after its longest run of
    unreachable ones (0 if all are reachable or none is)."""
    reachable = np.asarray(reachable, dtype=bool)
    if reachable.all() or not reachable.any():
        return 0
    n = len(reachable)
    best_end, best_len, run = 0, -1, 0
    for k in range(2 * n):  # twice round, so a run across index 0 counts whole
        run = run + 1 if not reachable[k % n] else 0
        if run > best_len and run <= n:
            best_end, best_len = k % n, run
    return (best_end + 1) % n


def _packed(grid, passable, table_xy, count, staging_m, min_clearance_m, surroundings, s) -> list:
    """The packed plan at each spacing in turn, the first with `count` spots (else the last)."""
    c = Candidates(table_xy, surroundings, min_clearance_m, s)
    n = len(c.bearings_rad)
    start = sweep_start([bool(c.options(0, k)) for k in range(n)])
    staged = {}  # (ring, bearing, option) -> staging point or None: docking is the slow check

    def staging_of(key, base):
        if key not in staged:
            staged[key] = docking(grid, passable, base, table_xy, staging_m, min_clearance_m, surroundings)
        return staged[key]

    plan = []
    for extra in s.packed_spacings_m:
        plan = []
        for i in range(len(s.ring_radii_m)):
            for step in range(n):
                k = (start + step) % n
                for option_index, (yaw, base) in enumerate(c.options(i, k)):
                    if len(plan) == count:
                        break
                    candidate = place_spot(c.spot(i, k), yaw, base, None)
                    if any(touching(candidate, p, s, extra) for p in plan):
                        continue
                    if place_order(plan + [candidate], table_xy, s) is None:
                        continue
                    staging = staging_of((i, k, option_index), base)
                    if staging is None:
                        continue
                    plan.append(candidate._replace(staging_xy=read_only(staging)))
                    break
        if len(plan) >= count:
            break
    order = place_order(plan, table_xy, s)
    return [plan[i] for i in order]


def place_plan(grid, passable, table_xy, count: int, staging_m: float, min_clearance_m: float,
               s: PlaceSettings = PlaceSettings()) -> list:
    """Up to `count` PlaceSpots on the round table at `table_xy`, in the order they are to be
    filled (see the module): spread round it if every spot then has a clear base pose, else
    packed on the part of its top the base reaches. `passable` is base_poses.passable_floor."""
    table_xy = np.asarray(table_xy, dtype=float)[:2]
    surroundings = Surroundings.beside(grid, table_xy)
    spread = _spread(grid, passable, table_xy, count, staging_m, min_clearance_m, surroundings, s)
    if spread is not None:
        return spread
    return _packed(grid, passable, table_xy, count, staging_m, min_clearance_m, surroundings, s)

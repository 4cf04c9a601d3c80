"""Random floor plans: the course's closed square house cut into convex rooms by straight
interior walls, each cut with one door.

The plan is a binary space partition of the square of the outer walls' centre lines: a room
(a convex polygon) is cut by a straight line into two convex rooms; the cut's wall runs from
one side of the room to the other, ending on the centre lines of the walls it meets (its end
face then lies inside their slab, whatever the angle), and leaves one door open. Some cuts are
diagonal. Every cut joins its two rooms through its door, so every room is reachable: the
partition is a tree of doors (`checks.py` measures it on a raster all the same).

Everything is plain numpy on 2-D points (metres, world frame); `furnish.py` adds the tables,
objects, beacons and the start; `generate.py` makes scenarios of them.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np


@dc.dataclass(frozen=True)
class LayoutSettings:
    # The course's house: a 15 m square floor closed by 0.1 m walls (outer walls' centre lines
    # 0.05 m inside the floor's edge, as house_2022's).
    size_m: float = 15.0
    wall_thickness_m: float = 0.1
    rooms: tuple[int, int] = (4, 7)  # how many rooms, both ends included
    # A cut is diagonal with this chance (and one cut of every house is): the course's final
    # demo had a diagonal wall.
    diagonal_chance: float = 0.3
    diagonal_deg: tuple[float, float] = (20.0, 70.0)  # a diagonal cut's angle to the nearest axis cut
    # The course's doors are 1.9-2 m wide; the issue asks for 1.0 m at least.
    door_width_m: tuple[float, float] = (1.0, 2.0)
    min_room_area_m2: float = 9.0
    min_room_width_m: float = 2.5  # a room's narrowest extent
    min_piece_m: float = 0.5  # the shortest wall piece beside a door
    # Where a cut meets a wall: this far from any door's edge and from the room's corners, at
    # this angle at least (a sharper wedge is floor the robot cannot sweep).
    junction_clear_of_doors_m: float = 0.8
    junction_clear_of_corners_m: float = 1.0
    min_junction_deg: float = 30.0
    attempts_per_cut: int = 40


@dc.dataclass
class Cut:
    """One interior wall's centre line from a to b, with its door from door_a to door_b."""

    a: np.ndarray
    b: np.ndarray
    door_a: np.ndarray
    door_b: np.ndarray
    diagonal: bool

    @property
    def door_width_m(self) -> float:
        return float(np.linalg.norm(self.door_b - self.door_a))

    @property
    def door_middle(self) -> np.ndarray:
        return (self.door_a + self.door_b) / 2

    def pieces(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The wall's two solid pieces, beside its door."""
        return [(self.a, self.door_a), (self.door_b, self.b)]


@dc.dataclass
class Layout:
    outer: np.ndarray  # the outer walls' centre lines, a square (4 x 2, counter-clockwise)
    rooms: list[np.ndarray]  # convex polygons on wall centre lines (n x 2, counter-clockwise)
    cuts: list[Cut]


def polygon_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return float(0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def polygon_width(poly: np.ndarray) -> float:
    """A convex polygon's narrowest extent: across one of its edges' normals."""
    edges = np.roll(poly, -1, axis=0) - poly
    normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1) / np.linalg.norm(edges, axis=1, keepdims=True)
    spans = poly @ normals.T
    return float(np.min(spans.max(axis=0) - spans.min(axis=0)))


def split_polygon(poly: np.ndarray, point, direction):
    """The convex polygon cut by the line through point along direction: (left part, right
    part, chord's two ends), or None when the line misses it."""
    d = np.asarray(direction, float)
    side = (poly[:, 0] - point[0]) * d[1] - (poly[:, 1] - point[1]) * d[0]  # > 0: right of the line
    left, right, chord = [], [], []
    n = len(poly)
    for i in range(n):
        p, q, sp, sq = poly[i], poly[(i + 1) % n], side[i], side[(i + 1) % n]
        (right if sp > 0 else left).append(p)
        if (sp > 0) != (sq > 0):
            x = p + (q - p) * (sp / (sp - sq))
            left.append(x)
            right.append(x)
            chord.append((x, i))
    if len(chord) != 2 or len(left) < 3 or len(right) < 3:
        return None
    return np.array(left), np.array(right), chord


def _segment_distance(p, a, b) -> float:
    ab = b - a
    t = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + t * ab)))


def _try_cut(poly: np.ndarray, doors: list[tuple[np.ndarray, np.ndarray]], diagonal: bool,
             rng: np.random.Generator, s: LayoutSettings):
    """One random cut of a room that keeps to the settings, or None."""
    centre = poly.mean(axis=0)
    spans = np.ptp(poly, axis=0)
    if diagonal:
        angle = math.radians(rng.uniform(*s.diagonal_deg)) + rng.integers(2) * math.pi / 2
    else:
        # Mostly across the room's longer side, so rooms do not become corridors.
        across_x = rng.random() < (0.75 if spans[0] >= spans[1] else 0.25)
        angle = math.pi / 2 if across_x else 0.0
    direction = np.array([math.cos(angle), math.sin(angle)])
    normal = np.array([-direction[1], direction[0]])
    extent = np.ptp(poly @ normal)
    point = centre + normal * rng.uniform(-0.3, 0.3) * extent
    parts = split_polygon(poly, point, direction)
    if parts is None:
        return None
    left, right, chord = parts
    for part in (left, right):
        if abs(polygon_area(part)) < s.min_room_area_m2 or polygon_width(part) < s.min_room_width_m:
            return None
    (a, edge_a), (b, edge_b) = chord
    length = float(np.linalg.norm(b - a))
    if length < s.door_width_m[0] + 2 * s.min_piece_m:
        return None
    n = len(poly)
    for end, edge in ((a, edge_a), (b, edge_b)):
        along = poly[(edge + 1) % n] - poly[edge]
        cut_dir = b - a
        sine = abs(along[0] * cut_dir[1] - along[1] * cut_dir[0]) / (np.linalg.norm(along) * length)
        if sine < math.sin(math.radians(s.min_junction_deg)):
            return None
        if np.min(np.linalg.norm(poly - end, axis=1)) < s.junction_clear_of_corners_m:
            return None
        if any(_segment_distance(end, da, db) < s.junction_clear_of_doors_m for da, db in doors):
            return None
    width = min(rng.uniform(*s.door_width_m), length - 2 * s.min_piece_m)
    if width < s.door_width_m[0]:
        return None
    start = rng.uniform(s.min_piece_m, length - s.min_piece_m - width)
    unit = (b - a) / length
    cut = Cut(a, b, a + unit * start, a + unit * (start + width), diagonal)
    return left, right, cut


def make_layout(rng: np.random.Generator, s: LayoutSettings = LayoutSettings()) -> Layout | None:
    """A random plan of s.rooms rooms, or None when the cuts could not be placed (the caller
    draws again)."""
    half = s.size_m / 2 - s.wall_thickness_m / 2
    outer = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    rooms = [outer]
    cuts: list[Cut] = []
    count = int(rng.integers(s.rooms[0], s.rooms[1] + 1))
    must_be_diagonal = int(rng.integers(count - 1))
    for k in range(count - 1):
        diagonal = k == must_be_diagonal or rng.random() < s.diagonal_chance
        areas = np.array([abs(polygon_area(r)) for r in rooms])
        # The larger rooms first, by chance: a room of twice the area is four times as likely.
        order = rng.choice(len(rooms), size=len(rooms), replace=False, p=areas**2 / np.sum(areas**2))
        doors = [(c.door_a, c.door_b) for c in cuts]
        for i in order:
            made = next((c for c in (_try_cut(rooms[i], doors, diagonal, rng, s) for _ in range(s.attempts_per_cut))
                         if c is not None), None)
            if made is not None:
                left, right, cut = made
                rooms[i:i + 1] = [left, right]
                cuts.append(cut)
                break
        else:
            return None
    return Layout(outer, rooms, cuts)

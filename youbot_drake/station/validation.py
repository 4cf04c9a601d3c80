"""Checks that a scenario's world can exist, before anything is built from it.

Each function returns problems as (key path, what was expected, what it got), [] when all is
well, in the style of the sensors' `problems()`; `scenario.load_scenario` raises the first one
as a ScenarioError naming the file. The geometry is plain numpy in the floor plane: a wall is
an oriented box, a table a disc, an object a box or cylinder posed by its rpy, the house the
square floor of size_m centred at the origin. `world_problems` is what every scenario must
pass (the station could build it and the physics would mean something); `mission_problems`
is what a robot's mission needs on top (a closed house inside its map, beacons that localise).
"""

from __future__ import annotations

import dataclasses as dc
import math
import re
import typing

import numpy as np

from youbot_drake import planar
from youbot_drake import youbot_model as ym

if typing.TYPE_CHECKING:
    from youbot_drake.station.scenario import House, Scenario

Problem = tuple[str, str, object]

# Names become SDFormat element names, Drake body names and Meshcat paths: XML's special
# characters, '/' and Drake's '::' scope separator would break one of them.
NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")
NAME_EXPECTED = "a name of letters, digits, '_', '-' or '.'"
# The house's static model holds the floor and every wall, table and beacon as `{name}_visual`
# and `{name}_collision`; objects are models of their own, and the explorer looks their bodies
# up by name, so an object must not be named like the house or a body of the robot.
FLOOR_NAME = "floor"
RESERVED_OBJECT_NAMES = frozenset({"house", "world", ym.MODEL_NAME, ym.BASE_LINK, *ym.ARM_LINKS,
                                   *ym.FINGER_LINKS, ym.CAMERA_LINK})
# Geometry given to the millimetre (house_2022's outer walls end exactly on the floor's edge).
TOLERANCE_M = 1e-3
# The simulation's step: the grasps were measured to hold at 5 ms; at 1 s the contact solver
# cannot hold anything. Twice the measured step is the most accepted.
MAX_TIME_STEP_S = 0.01
# The control period must hold the ticks' five stages (ticks.py, 0.5-4 ms after the period's
# start); above 1 s the robot cannot react to anything it drives into.
MIN_CONTROL_PERIOD_S = 0.005
MAX_CONTROL_PERIOD_S = 1.0
# Each wall is a hydroelastic box and a lidar target: the course's houses have ten, and 2000
# ran at 0.01x real time in 1.3 GB. Two hundred is a generous house.
MAX_WALLS = 200
# Beacons that localise: spread over at least this much of the floor, and as wide across
# their best-fit line (collinear beacons leave a mirror ambiguity).
MIN_BEACON_SPREAD_M = 1.0


def nonfinite_problems(value, key: str) -> list[Problem]:
    """Every NaN or infinite number in a dataclass (its fields, lists, nested dataclasses)."""
    if dc.is_dataclass(value) and not isinstance(value, type):
        out = []
        for f in dc.fields(value):
            out += nonfinite_problems(getattr(value, f.name), f"{key}.{f.name}" if key else f.name)
        return out
    if isinstance(value, (list, tuple)):
        return [p for i, v in enumerate(value) for p in nonfinite_problems(v, f"{key}[{i}]")]
    if isinstance(value, float) and not math.isfinite(value):
        return [(key, "a finite number", value)]
    return []


def simulation_problems(scenario: "Scenario") -> list[Problem]:
    out = []
    step = scenario.plant_config.time_step
    if not 0 < step <= MAX_TIME_STEP_S:
        out.append(("plant_config.time_step", f"a step in (0, {MAX_TIME_STEP_S}] s", step))
    period = scenario.control_period_s
    if not MIN_CONTROL_PERIOD_S <= period <= MAX_CONTROL_PERIOD_S:
        out.append(("control_period_s", f"a period in [{MIN_CONTROL_PERIOD_S}, {MAX_CONTROL_PERIOD_S}] s", period))
    if scenario.seed < 0:
        out.append(("seed", "a whole number >= 0", scenario.seed))
    return out


def name_problems(house: "House") -> list[Problem]:
    """Names of walls, tables and beacons unique among them all (one SDFormat link holds
    them); objects' names unique and not the house's or the robot's."""
    out = []
    seen = {FLOOR_NAME: "the floor"}
    for group in ("walls", "tables", "beacons"):
        for i, thing in enumerate(getattr(house, group)):
            key = f"house.{group}[{i}].name"
            if not NAME_PATTERN.fullmatch(thing.name):
                out.append((key, NAME_EXPECTED, thing.name))
            elif thing.name in seen:
                out.append((key, f"a name no other wall, table or beacon has (taken by {seen[thing.name]})",
                            thing.name))
            seen.setdefault(thing.name, f"house.{group}[{i}]")
    objects = {}
    for i, o in enumerate(house.objects):
        key = f"house.objects[{i}].name"
        if not NAME_PATTERN.fullmatch(o.name):
            out.append((key, NAME_EXPECTED, o.name))
        elif o.name in objects:
            out.append((key, f"a name no other object has (taken by {objects[o.name]})", o.name))
        elif o.name in RESERVED_OBJECT_NAMES:
            out.append((key, f"a name other than {', '.join(sorted(RESERVED_OBJECT_NAMES))}", o.name))
        objects.setdefault(o.name, f"house.objects[{i}]")
    return out


def color_problems(house: "House") -> list[Problem]:
    return [(f"house.objects[{i}].color_rgba", "four numbers in [0, 1]", o.color_rgba)
            for i, o in enumerate(house.objects) if not all(0 <= c <= 1 for c in o.color_rgba)]


# ---------------------------------------------------------------------------------------
# Plane geometry


def box_distance(xy, center_xy, yaw_rad: float, half_extents) -> float:
    """Distance (m) from a point to an oriented rectangle, 0 inside it."""
    local = planar.to_local((center_xy[0], center_xy[1], yaw_rad), np.asarray(xy, dtype=float))
    return float(np.linalg.norm(np.maximum(np.abs(local) - half_extents, 0.0)))


def wall_distance(xy, wall) -> float:
    return box_distance(xy, wall.center_xy, math.radians(wall.yaw_deg), (wall.length_m / 2, wall.thickness_m / 2))


def wall_corners(wall) -> np.ndarray:
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * (wall.length_m / 2, wall.thickness_m / 2)
    return planar.to_world((*wall.center_xy, math.radians(wall.yaw_deg)), corners)


def rotation_rpy_deg(rpy_deg) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), Drake's RollPitchYaw convention."""
    r, p, y = np.radians(rpy_deg)
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def object_half_height(obj) -> float:
    """Half the vertical extent (m) of a posed box or upright-in-its-frame cylinder."""
    row = rotation_rpy_deg(obj.rpy_deg)[2]
    x, y, z = obj.size_m
    if obj.shape == "box":
        return float(np.abs(row) @ (np.array([x, y, z]) / 2))
    return float(abs(row[2]) * z / 2 + math.hypot(row[0], row[1]) * x / 2)


def inside_house(xy, half_m: float, margin_m: float = 0.0) -> bool:
    return bool(np.all(np.abs(xy) <= half_m - margin_m + TOLERANCE_M))


def wall_problems(house: "House") -> list[Problem]:
    out = []
    if len(house.walls) > MAX_WALLS:
        out.append(("house.walls", f"at most {MAX_WALLS} walls (each is a contact and lidar shape)",
                    len(house.walls)))
    half = house.size_m / 2
    for i, w in enumerate(house.walls):
        if not all(inside_house(corner, half) for corner in wall_corners(w)):
            out.append((f"house.walls[{i}]", f"a wall on the {house.size_m:g} m floor (|x|, |y| <= {half:g})",
                        {"name": w.name, "center_xy": w.center_xy, "yaw_deg": w.yaw_deg, "length_m": w.length_m}))
    return out


def table_problems(house: "House") -> list[Problem]:
    out = []
    half = house.size_m / 2
    for i, t in enumerate(house.tables):
        key, r = f"house.tables[{i}]", t.diameter_m / 2
        if not inside_house(t.center_xy, half, r):
            out.append((f"{key}.center_xy", f"a table wholly on the {house.size_m:g} m floor", t.center_xy))
            continue
        for w in house.walls:
            if wall_distance(t.center_xy, w) < r - TOLERANCE_M:
                out.append((f"{key}.center_xy", f"a table clear of the walls, not in {w.name}", t.center_xy))
                break
        for j, other in enumerate(house.tables[:i]):
            if math.dist(t.center_xy, other.center_xy) < r + other.diameter_m / 2 - TOLERANCE_M:
                out.append((f"{key}.center_xy", f"a table clear of the other tables, not overlapping {other.name}",
                            t.center_xy))
    return out


def object_problems(house: "House") -> list[Problem]:
    """Each object on its table's top or on the floor, inside the house, not in a wall."""
    out = []
    half = house.size_m / 2
    tables = {t.name: t for t in house.tables}
    for i, o in enumerate(house.objects):
        key = f"house.objects[{i}].xyz_m"
        xy, bottom = o.xyz_m[:2], o.xyz_m[2] - object_half_height(o)
        inner_r = min(o.size_m) / 2  # a clear overlap, not a graze, is refused
        under = [t for t in house.tables if math.dist(xy, t.center_xy) <= t.diameter_m / 2 + TOLERANCE_M]
        if o.table and tables[o.table] not in under:
            out.append((key, f"a point over its table {o.table} (centre {tables[o.table].center_xy}, "
                             f"diameter {tables[o.table].diameter_m:g} m)", o.xyz_m))
            continue
        if not inside_house(xy, half, inner_r):
            out.append((key, f"a point inside the {house.size_m:g} m house", o.xyz_m))
            continue
        support, what = (under[0].height_m, f"table {under[0].name}'s top") if under else (0.0, "the floor")
        if bottom < support - TOLERANCE_M:
            out.append((key, f"an object resting on or above {what} (z = {support:g} m; its lowest point "
                             f"is at {bottom:.3f} m)", o.xyz_m))
            continue
        wall = next((w for w in house.walls if wall_distance(xy, w) < inner_r and bottom < w.height_m), None)
        if wall is not None:
            out.append((key, f"an object clear of the walls, not in {wall.name}", o.xyz_m))
            continue
        table = next((t for t in house.tables if t not in under and bottom < t.height_m
                      and math.dist(xy, t.center_xy) < t.diameter_m / 2 + inner_r), None)
        if table is not None:
            out.append((key, f"an object clear of the tables, not in {table.name}", o.xyz_m))
    return out


def beacon_problems(house: "House") -> list[Problem]:
    half = house.size_m / 2
    out = []
    for i, b in enumerate(house.beacons):
        if not inside_house(b.xyz_m[:2], half):
            out.append((f"house.beacons[{i}].xyz_m", f"a point inside or on the {house.size_m:g} m house", b.xyz_m))
        elif not b.size_m > 0:
            out.append((f"house.beacons[{i}].size_m", "a positive size", b.size_m))
    return out


def beacon_geometry_problems(beacons_xy) -> list[Problem]:
    """Beacons from which ranges give one position: spread out and not on one line."""
    xy = np.asarray(beacons_xy, dtype=float).reshape(-1, 2)
    if len(xy) < 3:
        return [("house.beacons", "at least 3 beacons for beacon localization", len(xy))]
    centred = xy - xy.mean(axis=0)
    _, _, axes = np.linalg.svd(centred)
    along, across = (np.ptp(centred @ axis) for axis in axes)
    if along < MIN_BEACON_SPREAD_M:
        return [("house.beacons", f"beacons spread over at least {MIN_BEACON_SPREAD_M:g} m (they cannot "
                                  "localise from one spot)", xy.round(3).tolist())]
    if across < MIN_BEACON_SPREAD_M:
        return [("house.beacons", f"beacons not on one line (at least {MIN_BEACON_SPREAD_M:g} m across it; "
                                  "on a line they cannot tell its two sides apart)", xy.round(3).tolist())]
    return []


def start_problems(scenario: "Scenario") -> list[Problem]:
    r = scenario.robot_start
    out = []
    for j, (deg, (lo, hi)) in enumerate(zip(r.arm_deg, ym.ARM_LIMITS_RAD)):
        if not math.radians(deg) - 1e-9 <= hi or not math.radians(deg) + 1e-9 >= lo:
            out.append((f"robot_start.arm_deg[{j}]", f"an angle within joint {j}'s limits "
                                                     f"[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg", deg))
    return out


def finite_problems(scenario: "Scenario") -> list[Problem]:
    """NaN and infinities in the house, the start and the simulation's numbers: checked first,
    so that every later check may compute with the numbers."""
    out = nonfinite_problems(scenario.house, "house") + nonfinite_problems(scenario.robot_start, "robot_start")
    if not math.isfinite(scenario.control_period_s):
        out.append(("control_period_s", "a finite number", scenario.control_period_s))
    config = scenario.plant_config
    for field in type(config).__fields__:
        value = getattr(config, field.name)
        if field.type is float and not math.isfinite(value):
            out.append((f"plant_config.{field.name}", "a finite number", value))
    return out


def world_problems(scenario: "Scenario") -> list[Problem]:
    """What every scenario must pass (with finite numbers) for the world to make sense."""
    h = scenario.house
    return (simulation_problems(scenario) + name_problems(h) + color_problems(h) + start_problems(scenario)
            + wall_problems(h) + table_problems(h) + object_problems(h) + beacon_problems(h))


def mission_problems(scenario: "Scenario", map_size_m: float, beacons: bool) -> list[Problem]:
    """What the robot's mission needs beyond a valid world: walls closing the house, a house
    its map (map_size_m square, centred at the origin) holds, and, with beacon localization,
    beacons that localise."""
    h = scenario.house
    out = []
    if not h.walls:
        out.append(("house.walls", "walls around the house (the robot would drive off the floor)", []))
    if h.size_m > map_size_m + TOLERANCE_M:
        out.append(("house.size_m", f"a house of at most {map_size_m:g} m (the robot's map is a "
                                    f"{map_size_m:g} m square centred on the house)", h.size_m))
    if beacons:
        out += beacon_geometry_problems([b.xyz_m[:2] for b in h.beacons])
    return out

"""Random houses that follow the course's assumptions, as scenario files.

`generate_house(seed, index)` draws house `index` of a seed from its own random generator
(`default_rng([seed, index])`: the same seed gives the same houses, whatever the count):
a floor plan (layout.py), its tables, objects, beacons and start (furnish.py). It writes the
house as scenario YAML, reads it back with `parse_scenario` (so every check that any scenario
passes is passed by the very text written), then measures what the course promised
(checks.py); a house that fails any check is drawn again from the same generator.
`write_houses` writes N of them, each with its picture.

Everything here is ground truth: the robot's program never reads these files.
"""

from __future__ import annotations

import dataclasses as dc
import functools
from pathlib import Path

import numpy as np
import yaml

from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings
from youbot_drake.houses.checks import house_problems, rasterise
from youbot_drake.houses.furnish import (FurnishSettings, course_object_sets, outer_walls, packed_objects,
                                         place_beacons, place_start, place_tables, segment_wall, spread_objects)
from youbot_drake.houses.layout import Layout, LayoutSettings, make_layout
from youbot_drake.station import validation
from youbot_drake.station.scenario import House, RobotStart, Scenario, ScenarioError, parse_scenario


@dc.dataclass(frozen=True)
class GeneratorSettings:
    layout: LayoutSettings = LayoutSettings()
    furnish: FurnishSettings = FurnishSettings()
    # Draws of one house before giving up (measured: 192 of the 200 houses of seed 11 took one
    # draw, 8 two; of 40 houses of seed 0, one took 8).
    attempts: int = 60
    # A beacon counts as on an outer wall within this distance of the floor's edge.
    beacon_on_wall_m: float = 0.2


@dc.dataclass
class GeneratedHouse:
    scenario: Scenario
    layout: Layout
    text: str  # the scenario file's YAML
    attempts: int  # draws it took


def house_name(seed: int, index: int) -> str:
    return f"house_s{seed}_{index:03d}"


@functools.lru_cache(maxsize=1)
def _course_sets():
    return course_object_sets()


def _plain(value):
    """numpy scalars and arrays as plain Python, for YAML."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _flow(item: dict) -> str:
    return yaml.safe_dump(_plain(item), default_flow_style=True, sort_keys=False, width=1000).strip()


def scenario_yaml(scenario: Scenario, header: str) -> str:
    """The scenario as a file in house_2022's style: one line per wall, table, object and
    beacon (only the keys a house needs)."""
    h = scenario.house
    groups = {
        "walls": [{"name": w.name, "center_xy": w.center_xy, "yaw_deg": w.yaw_deg, "length_m": w.length_m}
                  for w in h.walls],
        "tables": [{"name": t.name, "center_xy": t.center_xy, "role": t.role} for t in h.tables],
        "objects": [{"name": o.name, "table": o.table, "shape": o.shape, "size_m": o.size_m, "mass_kg": o.mass_kg,
                     "color_rgba": o.color_rgba, "xyz_m": o.xyz_m, "rpy_deg": o.rpy_deg} for o in h.objects],
        "beacons": [{"name": b.name, "xyz_m": b.xyz_m} for b in h.beacons],
    }
    lines = [f"# {line}" for line in header.splitlines()]
    lines += [f"name: {scenario.name}", _flow({"description": scenario.description})[1:-1], "house:",
              f"  size_m: {h.size_m}"]
    for key, items in groups.items():
        lines.append(f"  {key}:")
        lines += [f"  - {_flow(item)}" for item in items]
    start = scenario.robot_start
    lines += ["robot_start:", f"  xy_m: {_flow(start.xy_m)}", f"  yaw_deg: {_plain(start.yaw_deg)}"]
    return "\n".join(lines) + "\n"


def _draw(rng: np.random.Generator, name: str, header: str, s: GeneratorSettings):
    """One draw: (the parsed scenario, its layout, its text, its problems), or None when a
    part could not be placed."""
    lay, fur = s.layout, s.furnish
    layout = make_layout(rng, lay)
    if layout is None:
        return None
    half = lay.size_m / 2
    interior = [segment_wall(f"Wall{5 + k}", a, b) for k, (a, b) in enumerate(p for c in layout.cuts for p in c.pieces())]
    walls = outer_walls(half, lay.wall_thickness_m) + interior
    doors = [(c.door_a, c.door_b) for c in layout.cuts]
    tables = place_tables(rng, walls, doors, half - lay.wall_thickness_m, fur)
    if tables is None:
        return None
    spread_set, packed_set = _course_sets()
    easy, hard = (next(t for t in tables if t.role == role) for role in ("easy", "hard"))
    spread = spread_objects(rng, easy, spread_set, fur)
    beacons = place_beacons(rng, interior, half - lay.wall_thickness_m / 2, fur)
    if spread is None or beacons is None:
        return None
    house = House(size_m=lay.size_m, walls=walls, tables=tables, objects=spread + packed_objects(rng, hard, packed_set, fur),
                  beacons=beacons)
    start = place_start(rng, rasterise(house), fur)
    if start is None:
        return None
    widths = [c.door_width_m for c in layout.cuts]
    target = next(t for t in tables if t.role == "target")
    gap = min(validation.wall_distance(target.center_xy, w) for w in walls) - target.diameter_m / 2
    description = (f"{len(layout.rooms)} rooms, {sum(c.diagonal for c in layout.cuts)} of {len(layout.cuts)} interior "
                   f"cuts diagonal, doors {min(widths):.2f}-{max(widths):.2f} m wide; the target table's rim "
                   f"{gap:.2f} m from the nearest wall.")
    scenario = Scenario(name=name, description=description, house=house,
                        robot_start=RobotStart(xy_m=start[0], yaw_deg=start[1]))
    text = scenario_yaml(scenario, header)
    try:
        parsed = parse_scenario(text, source=name)
    except ScenarioError as e:
        return None, layout, text, [("scenario", "a scenario that loads", str(e))]
    problems = validation.mission_problems(parsed, GridSettings().size_m, beacons=True)
    problems += house_problems(parsed, layout, fur.spread_gap_m, s.beacon_on_wall_m)
    return parsed, layout, text, problems


def generate_house(seed: int, index: int, settings: GeneratorSettings = GeneratorSettings()) -> GeneratedHouse:
    """House `index` of `seed`; raises RuntimeError (with the last draw's problem) when no
    draw passes, which the settings are chosen never to do."""
    rng = np.random.default_rng([seed, index])
    name = house_name(seed, index)
    header = (f"A random house: `youbot-drake houses --seed {seed}`, house {index} (youbot_drake/houses/).\n"
              "It follows the course's assumptions; ground truth only: the robot's program never reads it.")
    last = None
    for attempt in range(1, settings.attempts + 1):
        drawn = _draw(rng, name, header, settings)
        if drawn is None:
            continue
        scenario, layout, text, problems = drawn
        if not problems:
            return GeneratedHouse(scenario, layout, text, attempt)
        last = problems[0]
    raise RuntimeError(f"{name}: no draw passed the house's checks in {settings.attempts} attempts"
                       + (f" (the last: {last[0]}: expected {last[1]}, got {last[2]!r})" if last else ""))


def write_houses(count: int, seed: int, folder: Path, report=print) -> list[Path]:
    """Writes houses 0..count-1 of seed into folder as NAME.yaml and NAME.png (the plan)."""
    from youbot_drake.outputs import staged_folder
    from youbot_drake.pictures import save_house_plan

    paths = []
    with staged_folder(folder) as scratch:
        for index in range(count):
            house = generate_house(seed, index)
            name = house.scenario.name
            (scratch / f"{name}.yaml").write_text(house.text, encoding="utf-8")
            save_house_plan(house.scenario, scratch / f"{name}.png")
            paths.append(Path(folder) / f"{name}.yaml")
            report(f"  {name}: {house.scenario.description} ({house.attempts} draws)")
    return paths

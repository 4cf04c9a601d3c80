"""Scenario files: the world (house, tables, objects, beacons, robot start) as data.

A scenario is a YAML file read with Drake's `yaml_load_typed` into the `Scenario` dataclass
below, so a new house is a new file, not code. `load_scenario` checks the file first and
raises one `ScenarioError` that names the file, the key and what was expected.
Everything here is ground truth: the station builds the world from it and the evaluator
scores against it; the robot's program never reads it.
"""

# No `from __future__ import annotations`: yaml_load_typed reads the real field types.

import dataclasses as dc
import math
import typing
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.parsing import ModelDirective, PackageMap
from pydrake.multibody.plant import MultibodyPlantConfig

from youbot_drake.station import validation
from youbot_drake.station.sensors.beacons import BeaconSettings
from youbot_drake.station.sensors.camera import CameraSettings
from youbot_drake.station.sensors.lidar import LidarSettings
from youbot_drake.station.sensors.odometry import OdometrySettings
from youbot_drake import planar
from youbot_drake import youbot_model as ym
from youbot_drake.youbot_model import REST_POSE_DEG

MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
HOUSES_DIR = MODELS_DIR / "house"


class ScenarioError(ValueError):
    """A scenario file the user gave cannot be used; the message says where and why."""


def _default_plant_config() -> MultibodyPlantConfig:
    # SAP: PD-controlled actuators need it (TAMSI ignores them). 5 ms: measured grasps
    # hold with 0.1 mm slip up to 5 ms; it keeps the station well above real time.
    # Unsampled output ports: the step is a plain discrete update, and the contact results
    # are those of the step about to be taken, computed when read (and reused by that step);
    # sampled, every step also computed and stored reaction forces and contact results no
    # one reads. The states stepped are the same to the bit; the station ran 8 % fewer
    # instructions (callgrind, house_2022, the robot driving).
    return MultibodyPlantConfig(
        time_step=0.005,
        discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback",
        use_sampled_output_ports=False,
    )


@dc.dataclass
class Wall:
    """A straight wall: a box standing on the floor."""

    name: str = ""
    center_xy: list[float] = dc.field(default_factory=lambda: [0.0, 0.0])
    yaw_deg: float = 0.0
    length_m: float = 1.0
    thickness_m: float = 0.1
    height_m: float = 0.4

    def contains(self, x, y):
        """Whether world points (arrays) are inside the wall's footprint."""
        points = np.stack(np.broadcast_arrays(x, y), axis=-1)
        local = planar.to_local((*self.center_xy, math.radians(self.yaw_deg)), points)
        return (np.abs(local[..., 0]) <= self.length_m / 2) & (np.abs(local[..., 1]) <= self.thickness_m / 2)


@dc.dataclass
class Table:
    """A round table (a static cylinder on the floor)."""

    name: str = ""
    center_xy: list[float] = dc.field(default_factory=lambda: [0.0, 0.0])
    diameter_m: float = 0.8
    height_m: float = 0.185
    # "easy", "hard" or "target": ground truth for the evaluator; the robot finds out.
    role: str = ""

    def contains(self, x, y):
        return np.hypot(np.subtract(x, self.center_xy[0]), np.subtract(y, self.center_xy[1])) <= self.diameter_m / 2


@dc.dataclass
class GraspObject:
    """A free object to be carried: a box or an upright cylinder in its own frame."""

    name: str = ""
    table: str = ""
    shape: str = "box"
    # Box: [x, y, z] edge lengths. Cylinder: [diameter, diameter, height].
    size_m: list[float] = dc.field(default_factory=lambda: [0.05, 0.05, 0.05])
    mass_kg: float = 0.1
    color_rgba: list[float] = dc.field(default_factory=lambda: [0.8, 0.8, 0.8, 1.0])
    xyz_m: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])


@dc.dataclass
class Beacon:
    """A radio beacon (visual only: it is too low for the lidar and not an obstacle)."""

    name: str = ""
    xyz_m: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.05])
    size_m: float = 0.1


@dc.dataclass
class House:
    """The closed square house: its floor is size_m x size_m centred at the origin."""

    size_m: float = 15.0
    walls: list[Wall] = dc.field(default_factory=list)
    tables: list[Table] = dc.field(default_factory=list)
    objects: list[GraspObject] = dc.field(default_factory=list)
    beacons: list[Beacon] = dc.field(default_factory=list)


@dc.dataclass
class RobotStart:
    """Where the youBot stands at t = 0 (base centre in the world, body x forward)."""

    xy_m: list[float] = dc.field(default_factory=lambda: [0.0, 0.0])
    yaw_deg: float = 0.0
    arm_deg: list[float] = dc.field(default_factory=lambda: list(REST_POSE_DEG))


@dc.dataclass
class Sensors:
    """The sensors' settings (the course's values by default)."""

    lidar: LidarSettings = dc.field(default_factory=LidarSettings)
    camera: CameraSettings = dc.field(default_factory=CameraSettings)
    beacons: BeaconSettings = dc.field(default_factory=BeaconSettings)
    odometry: OdometrySettings = dc.field(default_factory=OdometrySettings)


@dc.dataclass
class Scenario:
    name: str = ""
    description: str = ""
    # Seeds every random draw (sensor noise): same scenario and seed, same run.
    seed: int = 0
    plant_config: MultibodyPlantConfig = dc.field(default_factory=_default_plant_config)
    # The robot program's rate: the course ran it synchronously every 50 ms.
    control_period_s: float = 0.05
    house: House = dc.field(default_factory=House)
    robot_start: RobotStart = dc.field(default_factory=RobotStart)
    sensors: Sensors = dc.field(default_factory=Sensors)
    # Anything else to add to the world (furniture, say), as Drake model directives.
    extra_models: list[ModelDirective] = dc.field(default_factory=list)


# ---------------------------------------------------------------------------------------
# Loading and checking


def scenario_path(name_or_path: str | Path) -> Path:
    """A bare name (`house_2022`) is a file in models/house/; anything else is a path."""
    text = str(name_or_path)
    if text.endswith((".yaml", ".yml")) or "/" in text:
        return Path(text)
    return HOUSES_DIR / f"{text}.yaml"


def available_scenarios() -> list[str]:
    return sorted(p.stem for p in HOUSES_DIR.glob("*.yaml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Reads, checks and returns a scenario; raises ScenarioError naming file and key."""
    path = scenario_path(name_or_path)
    if not path.is_file():
        known = ", ".join(available_scenarios())
        raise ScenarioError(f"{path}: no such scenario file (known scenarios: {known})")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{path}: expected UTF-8 text, got a byte {e.object[e.start]:#04x} "
                            f"at offset {e.start} that is not") from None
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read the scenario file ({e.strerror})") from None
    return parse_scenario(text, source=str(path))


def parse_scenario(text: str, source: str = "<scenario>") -> Scenario:
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(e, "problem", None) or "cannot be parsed"
        raise ScenarioError(f"{source}: not valid YAML{where}: {problem}") from None
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: expected a mapping of scenario keys at the top level")
    missing: list[str] = []
    _check_keys(raw, Scenario, "", source, missing)
    try:
        scenario = yaml_load_typed(schema=Scenario, data=text)
    except Exception as e:  # Drake's loader: the key checks above catch most first
        raise ScenarioError(f"{source}: {e}") from None
    if not scenario.name:
        scenario.name = Path(source).stem
    _check_values(scenario, source, missing)
    return scenario


# Keys a house's parts must give: a default would put them at the origin, unnamed.
_REQUIRED_KEYS = {Wall: ("name", "center_xy", "length_m"), Table: ("name", "center_xy"),
                  GraspObject: ("name", "xyz_m"), Beacon: ("name", "xyz_m")}


def _check_keys(data, schema, where: str, source: str, missing: list[str]) -> None:
    """Unknown keys and wrong kinds of values, with the dotted key path of each; the paths of
    required keys left out are added to `missing` (reported after the values' own checks)."""
    if dc.is_dataclass(schema):
        if not isinstance(data, dict):
            raise ScenarioError(f"{source}: {where or 'top level'}: expected a mapping, got {data!r}")
        hints = typing.get_type_hints(schema)
        for key, value in data.items():
            if key not in hints:
                known = ", ".join(hints)
                raise ScenarioError(
                    f"{source}: {_join(where, key)}: unknown key (expected one of: {known})"
                )
            _check_keys(value, hints[key], _join(where, key), source, missing)
        missing += [_join(where, key) for key in _REQUIRED_KEYS.get(schema, ()) if key not in data]
        return
    origin = typing.get_origin(schema)
    if origin is list:
        if not isinstance(data, list):
            raise ScenarioError(f"{source}: {where}: expected a list, got {data!r}")
        (item,) = typing.get_args(schema)
        for i, value in enumerate(data):
            _check_keys(value, item, f"{where}[{i}]", source, missing)
        return
    if schema is float:
        if isinstance(data, bool) or not isinstance(data, (int, float)):
            raise ScenarioError(f"{source}: {where}: expected a number, got {data!r}")
        return
    if schema is bool:
        if not isinstance(data, bool):
            raise ScenarioError(f"{source}: {where}: expected true or false, got {data!r}")
        return
    if schema is int:
        if isinstance(data, bool) or not isinstance(data, int):
            raise ScenarioError(f"{source}: {where}: expected a whole number, got {data!r}")
        return
    if schema is str:
        if not isinstance(data, str):
            raise ScenarioError(f"{source}: {where}: expected a string, got {data!r}")
        return
    # A Drake struct (plant config, model directive): let Drake's loader check it alone.
    try:
        yaml_load_typed(schema=schema, data=yaml.safe_dump(data))
    except Exception as e:
        raise ScenarioError(f"{source}: {where}: {e}") from None


def footprint_points(xy, yaw: float, step_m: float = 0.02):
    """Points covering the youBot's chassis rectangle at a base pose (world x, y arrays)."""
    half_length, half_width = ym.CHASSIS_HALF_LENGTH_M, ym.CHASSIS_HALF_WIDTH_M
    u, v = np.meshgrid(np.linspace(-half_length, half_length, int(2 * half_length / step_m) + 1),
                       np.linspace(-half_width, half_width, int(2 * half_width / step_m) + 1))
    world = planar.to_world((xy[0], xy[1], yaw), np.stack([u, v], axis=-1))
    return world[..., 0], world[..., 1]


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _check_values(s: Scenario, source: str, missing: list[str]) -> None:
    def fail(key: str, expected: str, got) -> typing.NoReturn:
        raise ScenarioError(f"{source}: {key}: expected {expected}, got {got!r}")

    for key, expected, got in validation.finite_problems(s):
        fail(key, expected, got)

    def check_len(key, values, n):
        if len(values) != n:
            fail(key, f"{n} numbers", values)

    if s.plant_config.time_step <= 0:
        fail("plant_config.time_step", "a discrete plant (time_step > 0)", s.plant_config.time_step)
    if s.plant_config.discrete_contact_approximation != "sap":
        fail(
            "plant_config.discrete_contact_approximation",
            "'sap' (the PD-controlled actuators need it)",
            s.plant_config.discrete_contact_approximation,
        )
    if not s.control_period_s > 0:
        fail("control_period_s", "a positive period in seconds", s.control_period_s)
    h = s.house
    if not h.size_m > 0:
        fail("house.size_m", "a positive size", h.size_m)
    for i, w in enumerate(h.walls):
        key = f"house.walls[{i}]"
        check_len(f"{key}.center_xy", w.center_xy, 2)
        for field in ("length_m", "thickness_m", "height_m"):
            if not getattr(w, field) > 0:
                fail(f"{key}.{field}", "a positive length", getattr(w, field))
    table_names = set()
    for i, t in enumerate(h.tables):
        key = f"house.tables[{i}]"
        check_len(f"{key}.center_xy", t.center_xy, 2)
        if not (t.diameter_m > 0 and t.height_m > 0):
            fail(f"{key}", "a positive diameter_m and height_m", (t.diameter_m, t.height_m))
        if t.role not in ("easy", "hard", "target", ""):
            fail(f"{key}.role", "one of easy, hard, target", t.role)
        table_names.add(t.name)
    names = set()
    for i, o in enumerate(h.objects):
        key = f"house.objects[{i}]"
        if not o.name or o.name in names:
            fail(f"{key}.name", "a unique, non-empty name", o.name)
        names.add(o.name)
        if o.shape not in ("box", "cylinder"):
            fail(f"{key}.shape", "box or cylinder", o.shape)
        check_len(f"{key}.size_m", o.size_m, 3)
        if min(o.size_m) <= 0:
            fail(f"{key}.size_m", "positive sizes", o.size_m)
        if o.shape == "cylinder" and not math.isclose(o.size_m[0], o.size_m[1]):
            fail(f"{key}.size_m", "[diameter, diameter, height] for a cylinder", o.size_m)
        if not o.mass_kg > 0:
            fail(f"{key}.mass_kg", "a positive mass", o.mass_kg)
        check_len(f"{key}.color_rgba", o.color_rgba, 4)
        check_len(f"{key}.xyz_m", o.xyz_m, 3)
        check_len(f"{key}.rpy_deg", o.rpy_deg, 3)
        if o.table and o.table not in table_names:
            fail(f"{key}.table", f"one of the tables {sorted(table_names)}", o.table)
    for i, b in enumerate(h.beacons):
        check_len(f"house.beacons[{i}].xyz_m", b.xyz_m, 3)
    r = s.robot_start
    check_len("robot_start.xy_m", r.xy_m, 2)
    check_len("robot_start.arm_deg", r.arm_deg, 5)
    for key in missing:
        raise ScenarioError(f"{source}: {key}: missing (expected a value: its default would mean nothing here)")
    for key, expected, got in validation.world_problems(s):
        fail(key, expected, got)
    half = h.size_m / 2
    if not all(abs(c) < half for c in r.xy_m):
        fail("robot_start.xy_m", f"a point inside the {h.size_m} m house", r.xy_m)
    x, y = footprint_points(r.xy_m, math.radians(r.yaw_deg))
    if not (np.all(np.abs(x) <= half) and np.all(np.abs(y) <= half)):
        fail("robot_start", f"a pose where the robot's chassis is on the {h.size_m:g} m floor",
             {"xy_m": r.xy_m, "yaw_deg": r.yaw_deg})
    for thing in [*h.walls, *h.tables]:
        if np.any(thing.contains(x, y)):
            fail("robot_start", f"a pose where the robot's chassis is clear of walls and tables, not on {thing.name}",
                 {"xy_m": r.xy_m, "yaw_deg": r.yaw_deg})
    for name in (f.name for f in dc.fields(Sensors)):
        for field, expected, got in getattr(s.sensors, name).problems():
            fail(f"sensors.{name}.{field}", expected, got)
    packages = PackageMap()
    packages.AddPackageXml(str(MODELS_DIR / "package.xml"))
    for i, directive in enumerate(s.extra_models):
        if directive.add_model is None:
            continue
        try:
            packages.ResolveUrl(directive.add_model.file)
        except RuntimeError:
            fail(f"extra_models[{i}].add_model.file", "a model file that exists", directive.add_model.file)

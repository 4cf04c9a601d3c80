"""The house of a scenario as SDFormat models: one static model and one model per object.

Everything here is rigid hydroelastic, so an object between the youBot's compliant finger
pads gets a hydroelastic contact patch. An object rests on a table through small support
spheres at its corners (box) or around its rims (cylinder): rigid against rigid falls back
to point contact, and one point per pair (a box's own shape on the table) lets objects walk
off the table, while several support points hold them still. Measured on house_2022 at a
5 ms step: compliant objects ran at 2-4x real time, support spheres at 11x, both still to
0.2 mm. The station filters each object's own shape against the house, so only its
support spheres touch the furniture and the floor.
"""

from __future__ import annotations

import math

from youbot_drake.station.scenario import GraspObject, House

FLOOR_THICKNESS_M = 0.1
# Friction: furniture and floor (wood), the objects (painted wood/plastic on pads).
FURNITURE_MU = 0.6
OBJECT_MU = 0.8
SUPPORT_RADIUS_M = 0.002
SUPPORTS_PER_RIM = 6


def _rigid(mu: float, resolution_m: float | None = None) -> str:
    hint = f"<drake:mesh_resolution_hint>{resolution_m}</drake:mesh_resolution_hint>" if resolution_m else ""
    return f"""<drake:proximity_properties>
        <drake:rigid_hydroelastic/>{hint}
        <drake:mu_dynamic>{mu}</drake:mu_dynamic><drake:mu_static>{mu}</drake:mu_static>
      </drake:proximity_properties>"""


def _material(rgba) -> str:
    values = " ".join(f"{c:g}" for c in rgba)
    return f"<material><diffuse>{values}</diffuse></material>"


def _box(x, y, z) -> str:
    return f"<box><size>{x:g} {y:g} {z:g}</size></box>"


def _cylinder(radius, length) -> str:
    return f"<cylinder><radius>{radius:g}</radius><length>{length:g}</length></cylinder>"


def _element(name, pose, geometry, rgba, proximity: str | None) -> str:
    """A visual, and a collision with `proximity` properties unless that is None."""
    pose_text = " ".join(f"{v:g}" for v in pose)
    out = f"""
    <visual name="{name}_visual"><pose>{pose_text}</pose>
      <geometry>{geometry}</geometry>{_material(rgba)}</visual>"""
    if proximity is not None:
        out += f"""
    <collision name="{name}_collision"><pose>{pose_text}</pose>
      <geometry>{geometry}</geometry>{proximity}</collision>"""
    return out


def wall_yaw_and_size(wall) -> tuple[float, tuple[float, float]]:
    """A wall box's yaw (rad) and its (x, y) size in that yaw. A wall along a multiple of
    90 deg is the same box unrotated, its size swapped if it runs north-south: the collision
    broadphase bounds a rotated shape by its bounding sphere (a 15 m wall at 90 deg was a
    15 m cube there, and every part of the robot a candidate against it at every step),
    an unrotated one by its box."""
    quarter_turns = wall.yaw_deg / 90.0
    if abs(quarter_turns - round(quarter_turns)) < 1e-9:
        along_y = round(quarter_turns) % 2 == 1
        return 0.0, ((wall.thickness_m, wall.length_m) if along_y else (wall.length_m, wall.thickness_m))
    return math.radians(wall.yaw_deg), (wall.length_m, wall.thickness_m)


def house_sdf(house: House) -> str:
    """The static world: floor, walls, tables and the beacons (visual only)."""
    elements = [
        _element(
            "floor",
            (0, 0, -FLOOR_THICKNESS_M / 2, 0, 0, 0),
            _box(house.size_m, house.size_m, FLOOR_THICKNESS_M),
            (0.82, 0.80, 0.76, 1),
            _rigid(FURNITURE_MU),
        )
    ]
    for w in house.walls:
        yaw_rad, size_xy = wall_yaw_and_size(w)
        elements.append(
            _element(
                w.name,
                (w.center_xy[0], w.center_xy[1], w.height_m / 2, 0, 0, yaw_rad),
                _box(*size_xy, w.height_m),
                (0.93, 0.93, 0.90, 1),
                _rigid(FURNITURE_MU),
            )
        )
    for t in house.tables:
        elements.append(
            _element(
                t.name,
                (t.center_xy[0], t.center_xy[1], t.height_m / 2, 0, 0, 0),
                _cylinder(t.diameter_m / 2, t.height_m),
                (0.55, 0.36, 0.20, 1),
                _rigid(FURNITURE_MU, resolution_m=0.05),
            )
        )
    for b in house.beacons:
        elements.append(
            _element(b.name, (*b.xyz_m, 0, 0, 0), _box(b.size_m, b.size_m, b.size_m), (0.1, 0.8, 0.9, 1), None)
        )
    return f"""<?xml version="1.0"?>
<sdf version="1.9">
  <model name="house">
    <static>true</static>
    <link name="house">{"".join(elements)}
    </link>
  </model>
</sdf>
"""


def object_inertia(obj: GraspObject) -> tuple[float, float, float]:
    """Principal moments (ixx, iyy, izz) of a solid box or cylinder in its own frame."""
    m = obj.mass_kg
    x, y, z = obj.size_m
    if obj.shape == "box":
        return (m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12)
    r = x / 2
    side = m * (3 * r * r + z * z) / 12
    return (side, side, m * r * r / 2)


def object_shape_collision_name(obj: GraspObject) -> str:
    """The collision of the object's own shape (the one the gripper's pads touch)."""
    return f"{obj.name}_collision"


def support_points(obj: GraspObject) -> list[tuple[float, float, float]]:
    """Centres of the support spheres in the object's frame, tangent to its faces."""
    x, y, z = (size / 2 - SUPPORT_RADIUS_M for size in obj.size_m)
    if obj.shape == "box":
        return [(sx * x, sy * y, sz * z) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    angles = [2 * math.pi * k / SUPPORTS_PER_RIM for k in range(SUPPORTS_PER_RIM)]
    return [(x * math.cos(a), x * math.sin(a), sz * z) for sz in (-1, 1) for a in angles]


def object_sdf(obj: GraspObject) -> str:
    """One free object; its model and body are both named after the object."""
    x, y, z = obj.size_m
    geometry = _box(x, y, z) if obj.shape == "box" else _cylinder(x / 2, z)
    ixx, iyy, izz = object_inertia(obj)
    friction = f"<drake:mu_dynamic>{OBJECT_MU}</drake:mu_dynamic><drake:mu_static>{OBJECT_MU}</drake:mu_static>"
    supports = "".join(
        f"""
    <collision name="{obj.name}_support_{i}"><pose>{px:.6g} {py:.6g} {pz:.6g} 0 0 0</pose>
      <geometry><sphere><radius>{SUPPORT_RADIUS_M:g}</radius></sphere></geometry>
      <drake:proximity_properties>{friction}</drake:proximity_properties></collision>"""
        for i, (px, py, pz) in enumerate(support_points(obj))
    )
    proximity = _rigid(OBJECT_MU, resolution_m=None if obj.shape == "box" else 0.01)
    return f"""<?xml version="1.0"?>
<sdf version="1.9">
  <model name="{obj.name}">
    <link name="{obj.name}">
      <inertial><mass>{obj.mass_kg:g}</mass>
        <inertia><ixx>{ixx:.6g}</ixx><iyy>{iyy:.6g}</iyy><izz>{izz:.6g}</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>{_element(obj.name, (0, 0, 0, 0, 0, 0), geometry, obj.color_rgba, proximity)}{supports}
    </link>
  </model>
</sdf>
"""

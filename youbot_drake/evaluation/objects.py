"""Where the objects ended (ground truth): the manipulation milestone's score.

An object counts as placed when it rests on the target table's top: its centre above the
table's disc and between the top and the top plus its own height, and upright (its long
axis within 15 deg of vertical). It is dropped when its centre is below every table top
(on the floor); knocked over when it is tilted more than 45 deg from how it started.
"""

import math

import numpy as np

UPRIGHT_RAD = math.radians(15.0)
KNOCKED_OVER_RAD = math.radians(45.0)


def object_outcomes(plant, plant_context, scenario, start_poses: dict) -> dict:
    """Per object name: {"table" (where it started), "where": "target" | "floor" | a table name
    | "elsewhere", "upright", "tilt_deg", "xyz"}."""
    tables = scenario.house.tables
    outcomes = {}
    for o in scenario.house.objects:
        X = plant.GetBodyByName(o.name).EvalPoseInWorld(plant_context)
        xyz = X.translation()
        z_axis = X.rotation().col(2)
        start_z_axis = start_poses[o.name].rotation().col(2)
        tilt = float(np.arccos(np.clip(z_axis @ start_z_axis, -1.0, 1.0)))
        upright = float(np.arccos(np.clip(abs(z_axis[2]), -1.0, 1.0))) < UPRIGHT_RAD
        where = "elsewhere"
        for t in tables:
            inside = np.hypot(xyz[0] - t.center_xy[0], xyz[1] - t.center_xy[1]) < t.diameter_m / 2
            if inside and t.height_m < xyz[2] < t.height_m + max(o.size_m) + 0.01:
                where = "target" if t.role == "target" else t.name
        if xyz[2] < min(t.height_m for t in tables):
            where = "floor"
        outcomes[o.name] = {"table": o.table, "where": where, "upright": bool(upright),
                            "tilt_deg": math.degrees(tilt), "xyz": [float(v) for v in xyz]}
    return outcomes


def manipulation_score(outcomes: dict, scenario, source_role: str = "easy") -> dict:
    """The milestone's figures over the objects that started on the source table(s)."""
    sources = {t.name for t in scenario.house.tables if t.role == source_role}
    mine = {name: o for name, o in outcomes.items() if o["table"] in sources}
    return {
        "objects_total": len(mine),
        "objects_placed": sum(o["where"] == "target" and o["upright"] for o in mine.values()),
        "objects_on_target_not_upright": sum(o["where"] == "target" and not o["upright"] for o in mine.values()),
        "objects_dropped": sum(o["where"] == "floor" for o in outcomes.values()),
        "objects_knocked_over": sum(o["tilt_deg"] > math.degrees(KNOCKED_OVER_RAD) for o in outcomes.values()),
    }

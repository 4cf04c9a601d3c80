"""Where the objects ended (ground truth): the manipulation milestone's score, per object and
in all, and what the mission did with each.

An object rests on a table when its centre is over the table's disc and its lowest point is
within RESTING_M of the top (so an object held above a table does not count); it is placed
when it rests on the target table, in any orientation, and upright when, placed, it stands on
its base (its own z axis within 15 deg of vertical: a box put down lying is placed, not
upright). It is dropped when its centre is below every table top (on the floor); knocked over
when it is tilted more than 60 deg from how it started: the side facing up has changed (the
world's up seen in the object's frame has turned by that much; a lying box put down lying, its
length turned about the vertical, is not knocked over, nor a box leaning 45 deg that ends on
either face it leaned between).
"""

import math

import numpy as np

UPRIGHT_RAD = math.radians(15.0)
# An object knocked from standing or lying turns 90 deg. A box leaning 45 deg (table 2's
# tilted box) turns exactly 45 deg when it settles on either face it leans between, whether
# put down so or pushed: a 45 deg threshold left that to the last bit of a float.
KNOCKED_OVER_RAD = math.radians(60.0)
# An object's lowest point within this of a table top (m) rests on it: the contact's
# penetration is well under a millimetre, a held object's gap to the top 5 mm or more.
RESTING_M = 0.004
# A mission's object estimate is that object when their centres are this close (m) at the start.
SAME_OBJECT_M = 0.06


def lowest_point_z(obj, X_WO) -> float:
    """The world z (m) of the lowest point of a scenario object (box or cylinder) at pose X_WO."""
    R, z = X_WO.rotation().matrix(), X_WO.translation()[2]
    half = np.asarray(obj.size_m, dtype=float) / 2
    if obj.shape == "cylinder":  # axis along its own z, radius half its diameter
        c = abs(R[2, 2])
        return float(z - half[2] * c - half[0] * math.sqrt(max(0.0, 1.0 - c * c)))
    return float(z - np.abs(R[2, :]) @ half)


def object_outcomes(plant, plant_context, scenario, start_poses: dict) -> dict:
    """Per object name: {"table" (where it started), "where": "target" | "floor" | the name of
    the table it rests on | "elsewhere" (held, on the robot, leaning), "upright", "tilt_deg"
    (from how it started), "xyz", "lowest_z"}."""
    tables = scenario.house.tables
    lowest_top = min((t.height_m for t in tables), default=0.0)
    outcomes = {}
    for o in scenario.house.objects:
        X = plant.GetBodyByName(o.name).EvalPoseInWorld(plant_context)
        xyz = X.translation()
        z_axis = X.rotation().col(2)
        up_now = X.rotation().matrix().T[:, 2]  # the world's up in the object's frame
        up_then = start_poses[o.name].rotation().matrix().T[:, 2]
        tilt = float(np.arccos(np.clip(up_now @ up_then, -1.0, 1.0)))
        upright = float(np.arccos(np.clip(abs(z_axis[2]), -1.0, 1.0))) < UPRIGHT_RAD
        bottom = lowest_point_z(o, X)
        where = "elsewhere"
        for t in tables:
            over = np.hypot(xyz[0] - t.center_xy[0], xyz[1] - t.center_xy[1]) < t.diameter_m / 2
            if over and abs(bottom - t.height_m) < RESTING_M:
                where = "target" if t.role == "target" else t.name
        if xyz[2] < lowest_top:
            where = "floor"
        outcomes[o.name] = {"table": o.table, "where": where, "upright": bool(upright),
                            "tilt_deg": math.degrees(tilt), "xyz": [float(v) for v in xyz], "lowest_z": bottom}
    return outcomes


def manipulation_score(outcomes: dict, scenario, source_role="easy") -> dict:
    """The milestone's figures: placed and upright over the objects that started on the source
    table(s) (`source_role`: a table role, or several: ("easy", "hard") for both tables);
    dropped and knocked over over every object."""
    roles = {source_role} if isinstance(source_role, str) else set(source_role)
    sources = {t.name for t in scenario.house.tables if t.role in roles}
    mine = {name: o for name, o in outcomes.items() if o["table"] in sources}
    placed = [o for o in mine.values() if o["where"] == "target"]
    upright = sum(o["upright"] for o in placed)
    return {
        "objects_total": len(mine),
        "objects_placed": len(placed),
        "objects_upright": upright,
        "objects_on_target_not_upright": len(placed) - upright,
        "objects_dropped": sum(o["where"] == "floor" for o in outcomes.values()),
        "objects_knocked_over": sum(o["tilt_deg"] > math.degrees(KNOCKED_OVER_RAD) for o in outcomes.values()),
    }


def mission_record(manipulation, outcomes: dict, start_poses: dict) -> dict:
    """What the mission did with each object, beside where it ended: each of the mission's
    objects (`manipulation.objects_seen`, by index) is matched to the scenario object that
    started nearest it (within SAME_OBJECT_M). An object may have several estimates near it
    (a phantom: a part of it taken for another object); its record is the one the mission
    dealt with (`_dealt_with_first`). `outcomes[name]["mission"]` gets that estimate's index,
    grasp attempts, the reasons of its failed grasps and why the mission left it ("placed",
    "knocked over", ...; None if it never did). Returns "grasp_failures" ([t, object name or
    None, index, why] for every grasp that did not hold: named by the object its estimate was
    near, whichever), "objects_put_back" and "objects_unmatched" (ghosts of perception:
    estimates near no object, and the other estimates of an object)."""
    m = manipulation
    names = list(start_poses)
    starts = np.array([start_poses[n].translation()[:2] for n in names]).reshape(-1, 2)
    near = {}  # estimate index -> (the object's name, how far from its start)
    for i, estimate in enumerate(m.objects_seen):
        if len(starts) == 0:
            break
        d = np.linalg.norm(starts - np.asarray(estimate.center_xyz[:2]), axis=1)
        if d.min() < SAME_OBJECT_M:
            near[i] = names[int(np.argmin(d))], float(d.min())
    chosen = {}  # object name -> the index of its record
    for i in sorted(near, key=lambda i: _dealt_with_first(m, i, near[i][1])):
        chosen.setdefault(near[i][0], i)
    failures = [[float(t), near.get(i, (None,))[0], int(i), why] for t, i, why in m.grasp_failures]
    for name, i in chosen.items():
        outcomes[name]["mission"] = {
            "index": i,
            "grasp_attempts": int(m.attempts.get(i, 0)),
            "grasp_failures": [why for _, j, why in m.grasp_failures if j == i],
            "left_because": m.given_up.get(i),
        }
    return {"grasp_failures": failures, "objects_put_back": len(m.put_back),
            "objects_unmatched": len(m.objects_seen) - len(chosen)}


def _dealt_with_first(m, i: int, distance_m: float) -> tuple:
    """The order in which an object's estimates speak for it: placed, then grasped at (the more
    attempts the sooner), then left for a reason, then the nearest to its start."""
    return (m.given_up.get(i) != "placed", -m.attempts.get(i, 0), m.given_up.get(i) is None, distance_m)

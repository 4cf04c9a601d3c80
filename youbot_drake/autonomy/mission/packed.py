"""The packed table (milestone 2.ii, `ManipulationSettings.tables == "all"`): after the easy
table's objects, those of the table whose objects stand packed together.

The steps, on the manipulation phases' memory (`Manipulation`, mission/manipulate.py, which
calls in here where the source is the packed table):
- next_table: once the easy table is done or the platform full, the packed table becomes the
  source (the easy table's index kept, for trips back to it): view poses evenly round it
  (`base_poses.model_view_poses`), the first on the robot's side;
- model_table: a Look from each, keeping each point's colour and where the camera stood, and
  the points segmented into objects with their full poses (perception.segmentation: touching
  objects fall apart by colour and geometry; boxes upright, lying or tilted). Modelled again
  after a pick that may have moved the neighbours (its pads pushed some aside, or the grasp
  missed; `after_pick`):
  `match_objects` keeps each object's index, an object not seen again is given up, a new one
  added;
- fetch: the pick order of the objects on the table (manipulation.grasps: the most accessible
  first), each object's box from its estimate and its neighbours' boxes; the first free grasp
  option with a clear docked base pose at the option's reach; the drive there. When no object
  left has a free option, each is given up with the reason (which neighbours block it, or that
  the base cannot stand for its free options) and the mission goes on to its end;
  Where no object has a free option, an option whose open pads only push upright cylinders
  aside on their way in (grasps.pushed_aside: table 2's tilted box between its two cylinders);
  then an option nothing blocks for which the base stands with its rear to the table, the
  arm reaching back (grasps.stance "back": table 2's long lying box, taken from the west near
  its end, too far inside the rim for the base side-on), the chassis kept
  `back_min_clearance_m` off the table;
- pick: the grasp controller's pick of that option (its kind, approach, target and width),
  with the other objects' boxes as obstacles (but those pushed aside) and the object's own box. A plan the controller
  refuses (state "failed": no arm motion was made) marks that option failed and the next is
  tried without modelling again.
Carrying and placing are the easy table's (the place spots are planned for any object). An
object that stands upright and was taken as the easy table's are (`stageable`) rides on the
platform while another object left has an option (`pickable_left`); the rest go in hand.

Only the side grasp by default (`ManipulationSettings.packed_grasp_kinds`): the place plan's
base poses stand at the side grasp's reach, and an object held with the top grasp keeps that
grasp's pitch down to its place, which those poses do not reach.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation import grasps
from youbot_drake.autonomy.manipulation.kinematics import ObstacleBox, world_from_base
from youbot_drake.autonomy.manipulation.pick_and_place import GRASP_KINDS
from youbot_drake.autonomy.mission.base_poses import (
    Surroundings,
    docked_pose,
    docked_reaching_back,
    model_view_poses,
    passable_floor,
)
from youbot_drake.autonomy.mission.shots import table_shots
from youbot_drake.autonomy.mission.steps import Grasp
from youbot_drake.autonomy.perception.segmentation import match_objects, segment_objects
from youbot_drake.autonomy.perception.tables import TABLE_DIAMETER_M, TABLE_HEIGHT_M

# The points a model keeps: within this of the table's centre (m; its rim and a few cm for the
# views' error), and no higher than this above its top (m; the tallest object is 0.14 m).
MODEL_RADIUS_M = TABLE_DIAMETER_M / 2 + 0.03
MODEL_MAX_HEIGHT_M = 0.3


# The objects that may ride on the platform: upright ones taken with the side grasp, as the
# easy table's are (the pockets and the unstage's grasp were made and tested for those, not for
# a lying or tilted box held across its faces), closed on their centre or at most this far
# short of it (m): a cylinder taken 10 mm short (grasps.CYLINDER_STOP_SHORT_M) stands that far
# out in its pocket, whose 0.086 m along the approach leave a 0.05 m cylinder 18 mm either way,
# and the unstage closes on it 10 mm short again.
STAGE_KINDS = ("cylinder", "upright_box")
STAGE_OFF_CENTRE_M = 0.012


def estimate_box(o) -> ObstacleBox:
    """An ObjectEstimate's box (world): its fitted sizes and rotation when it has them, else its
    footprint along its yaw and its height."""
    size = o.size_m if o.size_m is not None else (*o.footprint_m, o.height_m)
    R = o.rotation if o.rotation is not None else RotationMatrix.MakeZRotation(o.yaw_rad).matrix()
    return ObstacleBox.of(o.center_xyz, R, np.asarray(size, dtype=float) / 2)


def docked_for(grid, passable, table_xy, option, staging_m: float, min_clearance_m: float, surroundings=None):
    """A base pose (x, y, yaw) for a grasp option, the arm's J0 axis at the option's kind's reach
    back along its approach, and its staging point; None if none is clear (base_poses.docked_pose).
    The chassis keeps clear of the table as the disc it is and of the map's other cells
    (base_poses.Surroundings): the rim's cells, up to a cell and a half outside it, took the
    clearance of a base side-on to an object 0.17 m inside it to 36 mm (house_2022, beacons,
    seed 0: the yellow cylinder's one free grasp had no clear base pose, which cost a trip);
    `surroundings`: theirs, if made already."""
    return docked_pose(grid, passable, table_xy, option.target_W[:2], [option.approach_yaw_rad], staging_m,
                       min_clearance_m, reach_m=GRASP_KINDS[option.kind][0].base_reach_m,
                       surroundings=surroundings or Surroundings.beside(grid, table_xy))


def docked_back_for(grid, passable, table_xy, option, staging_m: float, min_clearance_m: float, surroundings=None):
    """The same for an option the base stands for reaching back over its rear, at the kind's
    back reach (base_poses.docked_reaching_back); None if none is clear."""
    return docked_reaching_back(grid, passable, table_xy, option.target_W[:2], option.approach_yaw_rad, staging_m,
                                min_clearance_m, GRASP_KINDS[option.kind][0].back_reach_m, surroundings)


def describe(m, i: int) -> str:
    o = m.objects[i]
    return f"{i} ({o.kind or o.shape})"


def comes_next(m, s) -> bool:
    """Whether the packed table is still to come after the current source (both tables asked
    for, one found and not yet the source)."""
    return s.tables == "all" and m.packed is not None and m.source != m.packed


def next_table(m, t, r, tools) -> bool:
    """Whether the packed table comes next (`comes_next`); if so it becomes the source, with
    its view poses planned, and the source before it is kept as the easy table (`m.easy`)."""
    s = tools.settings
    if not comes_next(m, s):
        return False
    table = m.tables[m.packed]
    views = model_view_poses(r.grid, r.pose, table.center_xy, s.view_distance_m, s.model_views, here=True)
    if not views:
        m._note(t, f"packed table {m.packed}: no view point reachable: its objects stay there")
        return False
    m.easy, m.source = m.source, m.packed
    m._views = views
    m._packed_points = None
    m._option = None
    m._note(t, f"the easy table is done: on to the packed table {m.packed}, modelled from {len(views)} sides")
    return True


def model_table(m, t, r, tools, mission):
    """The packed table's model_table phase (see the module)."""
    s = tools.settings
    table = m.tables[m.source]
    if m._step is None:
        if not m._views:
            return _build_model(m, t)
        m._step = m._go(mission, m._views.pop(0))
    visit = m._visit(t, r, mission, tools, lambda pose: table_shots(pose, table.center_xy, s.table_view_angle_rad))
    if visit == "unreachable":
        m._note(t, f"packed table {m.source}: a view point is unreachable")
    elif visit == "seen":
        look = m._step
        d = np.hypot(*(look.points_W[:, :2] - np.asarray(table.center_xy)).T)
        keep = (d <= MODEL_RADIUS_M) & (look.points_W[:, 2] <= TABLE_HEIGHT_M + MODEL_MAX_HEIGHT_M)
        seen = (look.points_W[keep], look.colors[keep], look.views_W[keep])
        m._packed_points = seen if m._packed_points is None else tuple(
            np.vstack([a, b]) for a, b in zip(m._packed_points, seen))
        m._step = None
    return None


def _build_model(m, t):
    """The objects in the points the views gathered, matched with the last model's."""
    if m._packed_points is None:
        current = []
    else:
        points, colors, views = m._packed_points
        current = segment_objects(points, colors, TABLE_HEIGHT_M, views_W=views)
    m._packed_points = None
    m._stale = False
    m.packed_models += 1
    if m.packed_models == 1:
        m._packed_first = len(m.objects)
        m._packed_present = set(range(len(m.objects), len(m.objects) + len(current)))
        m.objects.extend(current)
        m.objects_seen.extend(current)
        new = sorted(m._packed_present)
    else:
        present = {i for i in m._packed_present if m.objects[i] is not None}
        previous = [o if i in present else None for i, o in enumerate(m.objects)]
        pairs = match_objects(previous, current)
        matched = {i for i, _ in pairs}
        for i, j in pairs:
            m.objects[i] = current[j]
        for i in sorted(present - matched):
            m._note(t, f"object {describe(m, i)}: not seen where it was when the table was modelled again: given up")
            m._give_up(i, "not seen when the packed table was modelled again")
        new = []
        for j in sorted(set(range(len(current))) - {j for _, j in pairs}):
            m.objects.append(current[j])
            m.objects_seen.append(current[j])
            new.append(len(m.objects) - 1)
        m._packed_present = matched | set(new)
        # An object no model before saw, on a table the robot only takes from, is most likely
        # one seen where nothing stands (house_diagonal, corner_table: a tilted box beside a
        # cylinder pushed aside, after the picks of its neighbours): this model may be wrong,
        # so it is made again before objects are given up (_choose), once: the next one
        # matches what it sees again.
        m._stale = bool(new)
    m._note(t, f"packed table (model {m.packed_models}): {len(current)} objects: " + "; ".join(
        f"{describe(m, i)} at ({m.objects[i].center_xyz[0]:.3f}, {m.objects[i].center_xyz[1]:.3f})"
        for i in sorted(m._packed_present)) + (f" (new: {new})" if m.packed_models > 1 and new else ""))
    if m.packed_models == 1 and not current:
        return "no_objects"
    return "objects_found" if m.target is not None else "modelled"


def fetch(m, t, r, tools, mission):
    """The packed table's fetch phase (see the module)."""
    s = tools.settings
    if m._step is None:
        if s.max_objects is not None and m.placed + len(m.staged) >= s.max_objects:
            return "nothing_left" if m._arm_rested(r) else None
        if m._remodel:
            m._remodel = False
            table = m.tables[m.source]
            m._views = model_view_poses(r.grid, r.pose, table.center_xy, s.view_distance_m, s.model_views, here=True)
            m._packed_points = None
            if m._views:
                return "remodel"
            m._note(t, "packed table: no view point reachable to model it again: going on with the last model")
        choice = _choose(m, t, r, tools)
        if choice == "remodel":
            m._remodel = True
            return None
        if choice is None:
            if m.staged:
                return "unload"
            return "nothing_left" if m._arm_rested(r) else None
        m._object, m._option, m._pushed, (base, staging) = choice
        m._step = m._go(mission, base, staging)
    status = m._drive(r)
    if status is None:
        return None
    m._step = None
    if status == "unreachable":
        m._note(t, f"object {describe(m, m._object)}: the base pose of its {m._option.kind} grasp from "
                   f"{math.degrees(m._option.approach_yaw_rad):.0f} deg is unreachable")
        m._failed_options.setdefault(m._object, []).append(m._option)
        return None
    return "at_object"


def _choose(m, t, r, tools):
    """(index, GraspOption, indices of the neighbours its pads push aside, (base, staging)) of
    the next object to pick, or None (the objects left given up, each with its reason). A free
    option first; where no object left has one, an option whose pads push upright cylinders
    aside (grasps.pushed_aside); then one nothing blocks with the base reaching back over its
    rear (Accessibility.reaching_back). "remodel" instead of giving up objects blocked by their
    neighbours or with no clear base pose for their free options when picks were made since
    the last model, or it found a new object (`m._stale`)."""
    s = tools.settings
    if m._nothing_more(t, s):
        return None
    table = m.tables[m.source]
    candidates = _pick_order(m, s)
    passable = passable_floor(r.grid)
    surroundings = Surroundings.beside(r.grid, table.center_xy)
    unplaceable = {}
    for i, e in candidates:
        failed = m._failed_options.get(i, [])
        free = [o for o in e.free if o not in failed]
        for option in free:
            docked = docked_for(r.grid, passable, table.center_xy, option, s.staging_m, s.min_clearance_m,
                                surroundings)
            if docked is not None:
                return i, option, (), docked
        if free:
            unplaceable[i] = len(free)
    for i, e in candidates:
        failed = m._failed_options.get(i, [])
        for option, pushed in e.pushing:
            if option in failed:
                continue
            docked = docked_for(r.grid, passable, table.center_xy, option, s.staging_m, s.min_clearance_m,
                                surroundings)
            if docked is not None:
                pushed = tuple(sorted(pushed))
                m._note(t, f"object {describe(m, i)}: no object has a free grasp: its pads push "
                           f"{', '.join(describe(m, j) for j in pushed)} aside")
                return i, option, pushed, docked
            unplaceable[i] = unplaceable.get(i, 0) + 1
    # Reaching back, the options that let the object ride on the platform first (stable): the one
    # that cannot goes last, in hand, and one trip carries them all (house_2022, beacons, seed 0:
    # the long lying box taken before the cylinder it blocked cost a trip of 76 s for the cylinder).
    back = sorted(((i, e, o) for i, e in candidates for o in e.reaching_back),
                  key=lambda c: not _stageable_with(m.objects[c[0]], c[2]))
    for i, e, option in back:
        if option in m._failed_options.get(i, []):
            continue
        docked = docked_back_for(r.grid, passable, table.center_xy, option, s.staging_m, s.back_min_clearance_m,
                                 surroundings)
        if docked is not None:
            m._note(t, f"object {describe(m, i)}: the base reaches back over its rear for its "
                       f"{option.kind} grasp from {math.degrees(option.approach_yaw_rad):.0f} deg")
            return i, option, (), docked
        unplaceable[i] = unplaceable.get(i, 0) + 1
    if m._stale and any(i in unplaceable or (e.blocking and not m._failed_options.get(i)) for i, e in candidates):
        # Blocked by neighbours, or free only where the base cannot stand, as a model made
        # before the last picks has them: a neighbour may have moved since, or be a part of
        # another seen twice, and a few mm decide which options are free; model it again first.
        m._note(t, "packed table: no object left has a grasp on the last model: modelling it again before giving up")
        return "remodel"
    for i, e in candidates:
        if i in unplaceable:
            why = f"no clear base pose for any of its {unplaceable[i]} free grasps"
        elif m._failed_options.get(i):
            why = f"every free grasp failed ({len(m._failed_options[i])} tried)"
        elif e.blocking:
            why = "no free grasp: blocked by " + ", ".join(describe(m, j) for j in sorted(e.blocking))
        else:
            why = "no grasp the base can stand beside the table for"
        m._note(t, f"object {describe(m, i)}: {why}: given up")
        m._give_up(i, why)
    return None


def stageable(m) -> bool:
    """Whether the object in hand (m._object, taken with m._option) may go on the platform."""
    return _stageable_with(m.objects[m._object], m._option)


def _stageable_with(o, option) -> bool:
    """Whether object estimate `o` taken with grasp option `option` may go on the platform."""
    return (option is not None and option.kind == "side" and o.kind in STAGE_KINDS
            and float(np.hypot(*(np.asarray(option.target_W[:2]) - o.center_xyz[:2]))) <= STAGE_OFF_CENTRE_M)


def pickable_left(m, tools, besides) -> list[int]:
    """The objects left on the packed table (but `besides`, the one in hand) that the last model
    gives a free, a pushing or a reaching-back grasp option not yet refused (grasps.pick_order; the base poses'
    clearance on the map is left to `_choose`)."""
    out = []
    for i, e in _pick_order(m, tools.settings, besides):
        failed = m._failed_options.get(i, [])
        if (any(o not in failed for o in e.free + e.reaching_back)
                or any(o not in failed for o, _ in e.pushing)):
            out.append(i)
    return out


def _pick_order(m, s, besides=None) -> list:
    """(index, grasps.Accessibility) of each object left to fetch from the packed table, in its
    pick order on the last model, the Accessibility's indices (its own, its blocking and pushed
    neighbours') the objects' indices in the mission; `besides` (the object in hand) is
    neither picked nor an obstacle."""
    left = set(m._left(s)) - {besides}
    table = m.tables[m.source]
    present = sorted(i for i in m._packed_present if m.objects[i] is not None and i != besides)
    objects = [(estimate_box(m.objects[i]), m.objects[i].shape) for i in present]
    order = grasps.pick_order(objects, table.center_xy, TABLE_HEIGHT_M, TABLE_DIAMETER_M / 2, s.packed_grasp_kinds)
    return [(present[e.index], dc.replace(e, index=present[e.index],
                                          blocking=frozenset(present[j] for j in e.blocking),
                                          pushing=tuple((o, frozenset(present[j] for j in p)) for o, p in e.pushing)))
            for e in order if present[e.index] in left]


# A staged object's box starts this far above its pocket's floor (m): over the pocket's 0.010 m
# rim, which is the robot's own body (the arm's plans keep the robot clear of obstacles, and
# a box touching the pocket would leave no plan at all).
STAGED_BOX_FLOOR_M = 0.015


def staged_boxes(m, pose) -> tuple:
    """The boxes (world) of the objects standing in the platform's slots, the base at `pose`
    (x, y, yaw): each upright in its pocket (ym.PLATFORM_SLOTS_B), from
    STAGED_BOX_FLOOR_M over its floor to the object's top (its estimated height,
    ym.PLATFORM_MAX_OBJECT_HEIGHT_M at most, as it was staged), as wide as its footprint's
    longer side."""
    X_WB = world_from_base(pose)
    boxes = []
    for slot, j in sorted(m.staged.items()):
        o = m.objects[j]
        top = min(o.height_m, ym.PLATFORM_MAX_OBJECT_HEIGHT_M)
        half = max(o.footprint_m) / 2
        x, y, z, yaw = ym.PLATFORM_SLOTS_B[slot]
        X_WS = X_WB @ RigidTransform(RotationMatrix.MakeZRotation(yaw), [x, y, z])
        centre = X_WS @ np.array([0.0, 0.0, (top + STAGED_BOX_FLOOR_M) / 2])
        boxes.append(ObstacleBox.of(centre, X_WS.rotation(), (half, half, (top - STAGED_BOX_FLOOR_M) / 2)))
    return tuple(boxes)


def start_pick(m, t, r, tools, mission) -> None:
    """The grasp controller's pick of the chosen option, the other objects on the table and
    those on the platform as obstacles (a long box held near its end reaches out past the
    pockets' inner edge as the arm turns over them to the carry pose)."""
    i, option = m._object, m._option
    m.grasp_attempts += 1
    m.attempts[i] = m.attempts.get(i, 0) + 1
    # The neighbours the pads push aside are no obstacles: the pads touch them.
    obstacles = tuple(estimate_box(m.objects[j]) for j in sorted(m._packed_present)
                      if j != i and j not in m._pushed and m.objects[j] is not None)
    obstacles += staged_boxes(m, r.pose)
    m._note(t, f"object {describe(m, i)}: {option.kind} grasp from {math.degrees(option.approach_yaw_rad):.0f} deg, "
               f"{option.width_m * 1e3:.0f} mm across, {len(obstacles) - len(m.staged)} neighbours and "
               f"{len(m.staged)} staged objects as obstacles")
    m._step = Grasp(mission.grasp("pick", base_pose=r.pose, target_xyz=option.target_W,
                                  approach_yaw_rad=option.approach_yaw_rad, object_width_m=option.width_m,
                                  table_top_z_m=TABLE_HEIGHT_M, grasp_kind=option.kind, obstacles=obstacles,
                                  object_box=estimate_box(m.objects[i])))


def after_pick(m, outcome) -> None:
    """A pick of the packed table is over: model the table again before the next where the
    pick may have moved the neighbours: its pads pushed some aside, or the grasp missed (the
    fingers closed on nothing, or the object slipped back out). After a clean pick the last
    model holds: its plan kept the arm and the open fingers 3 mm clear of every neighbour
    (house_2022's table 2: the models made after the clean picks of the short lying box and
    of a cylinder put every object left within 1 mm of where the model before had it; after
    the tilted box's pick, which pushes the cylinders aside, they had moved 19-21 mm). A plan
    the controller refused (state "failed": no arm motion) marks that option failed. A held
    object leaves the table's model."""
    if outcome.state == "failed":
        m._failed_options.setdefault(m._object, []).append(m._option)
        m._remodel = False
    else:
        m._remodel = outcome.state != "held" or bool(m._pushed)
        m._stale = True
    if outcome.state == "held":
        # Off the table: no obstacle, no option, not looked for in the next model (an object
        # staged on the platform is not on the table either).
        m._packed_present.discard(m._object)

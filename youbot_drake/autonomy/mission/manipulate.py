"""The manipulation phases: find the tables, find the target, model the source table, then
fetch, pick, carry and place each object.

Everything here reads the robot's own sensors through `Readings` and its own body through
`YoubotKinematics`; the tables and objects are what perception found on the map and in the
depth camera's points. `Manipulation` is the phases' memory (it lives in the mission
system's abstract state, which Drake copies every tick: plain data only); `Tools` holds what
is not state (the robot's kinematic model, the settings).

The phases, in order (transitions.py has the table):
- find_tables: three round tables on the occupancy map (perception.tables);
- inspect_tables: drive to a view point of each table, nearest first, sweep the camera over
  it with a narrow view angle and classify its points: empty (the target), objects spread
  (the source, table 1) or packed (table 2); until both the target and the source are known;
- model_table: as soon as the source is found, views of it from other sides; the points above
  its top are clustered into objects (perception.objects); back to inspect_tables if the
  target is still unknown;
- fetch: the next object (nearest first): a base pose beside the table from which the arm
  reaches it sideways, a route there, then a close narrow look that refines its estimate;
- pick: to pre-grasp, approach, close, check the fingers' opening (a miss goes back to fetch
  and tries again), lift, to the carry pose;
- carry: to a base pose beside the target table for the next free place spot;
- place: above the spot, lower, open, back out, arm to rest; then fetch the next object.
"""

import dataclasses as dc
import math

import numpy as np

from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation import base_placement, pick_and_place
from youbot_drake.autonomy.manipulation.kinematics import IkFailure
from youbot_drake.autonomy.mission.goto import GoTo, GoToSettings, footprint_clearance_m
from youbot_drake.autonomy.mission.look import CameraCommand, Look, LookSettings, Shot, sweep
from youbot_drake.autonomy.perception.objects import classify_table, cluster_objects, points_on_table
from youbot_drake.autonomy.perception.tables import TABLE_HEIGHT_M, TableDetectionError, find_tables
from youbot_drake.planar import wrap_angle
from youbot_drake.autonomy.planning.grid_planner import cost_to_go


@dc.dataclass(frozen=True)
class ManipulationSettings:
    goto: GoToSettings = dc.field(default_factory=GoToSettings)
    look: LookSettings = dc.field(default_factory=LookSettings)
    # Where the robot stands to look at a table: this far from its centre (m), facing it.
    view_distance_m: float = 1.1
    # Narrow shots side by side over the table (rad): about 8 mm a pixel at 1 m.
    table_view_angle_rad: float = math.pi / 12
    # The source table is modelled from this many sides (the first view included).
    model_views: int = 3
    # The close look before a grasp (rad).
    close_view_angle_rad: float = math.pi / 16
    # The route ends this far (m) outside a grasp or place pose, where the base can turn.
    staging_m: float = 0.3
    # A base pose is used only if the chassis keeps this far (m) from everything mapped.
    min_clearance_m: float = 0.05
    # Tries at each object before it is given up.
    max_attempts: int = 3
    # The gripper closes (opens) for this long before the check (the retreat) (s).
    close_s: float = 1.2
    open_s: float = 0.8
    # Place spots on the target table: this far from its centre (m).
    place_radius_m: float = 0.28
    # Stop after placing this many objects (None: all); tests move one.
    max_objects: int | None = None


@dc.dataclass
class Tools:
    """What the manipulation phases use that is not state: the robot's kinematic model."""

    kinematics: object
    settings: ManipulationSettings = dc.field(default_factory=ManipulationSettings)


@dc.dataclass
class Commands:
    """The robot's commands besides the drive: arm angles, gripper opening, camera."""

    arm: np.ndarray = dc.field(default_factory=lambda: np.array(ym.REST_POSE_RAD))
    gripper_m: float = ym.GRIPPER_OPEN_M
    camera: CameraCommand = dc.field(default_factory=CameraCommand)


class ArmPlay:
    """Plays arm motions one after the other, then holds the last pose for `settle_s`."""

    def __init__(self, motions, t0: float, settle_s: float = 0.3):
        self.motions = list(motions)
        self.t0 = t0
        self.settle_s = settle_s

    def step(self, t: float, commands: Commands) -> bool:
        elapsed = t - self.t0
        for motion in self.motions:
            if elapsed <= motion.duration_s:
                commands.arm = motion.arm_at(elapsed)
                commands.gripper_m = motion.gripper_m
                return False
            elapsed -= motion.duration_s
        last = self.motions[-1]
        commands.arm = last.arm_at(last.duration_s)
        commands.gripper_m = last.gripper_m
        return elapsed > self.settle_s


@dc.dataclass
class Wait:
    until: float

    def step(self, t: float) -> bool:
        return t >= self.until


class Manipulation:
    """The manipulation phases' memory and handlers; see the module."""

    def __init__(self):
        self.tables = []          # TableSighting, as found on the map
        self.roles = {}           # table index -> "target" | "spread" | "packed"
        self.table_points = {}    # table index -> (k, 3) points seen above its top
        self.target = None        # table index
        self.source = None        # table index
        self.objects = []         # ObjectEstimate of the source table's objects (None once placed)
        self.objects_seen = []    # the source table's model as first built (for pictures)
        self.attempts = {}        # object index -> grasp attempts so far
        self.placed = 0
        self.grasp_attempts = 0
        self.knocked_over = []    # objects the robot saw lying where they had stood
        self.failure = None       # why the mission failed, if it did
        self.log = []             # (t, message): what happened, for the run's report
        self._step = None         # the current step: GoTo | Look | ArmPlay | Wait
        self._todo = []           # what is left of the current phase, in order
        self._object = None       # the object being fetched / carried (index into objects)
        self._views = []          # view poses still to visit in model_table
        self._place = None        # (spot xy, approach yaw) of the object in hand
        self._spots = None        # the target table's place plan (place_plan), made at the first carry
        self._plan = None         # the pick or place plan being played
        self._undock_xy = None    # where to back out to from the pose the base is docked at
        self._arm_background = None  # an arm motion played while the base drives (ArmPlay)

    # -- helpers --------------------------------------------------------------------------

    def _note(self, t, message):
        self.log.append((float(t), message))

    def _look_step(self, t, r, commands, tools) -> bool:
        return self._step.step(t, commands.camera, r.camera_yaw, r.capture_count, r.camera_points,
                               r.pose, tools.kinematics, tools.settings.look)

    def _drive(self, t, r, tools, commands):
        """Steps the current GoTo: (twist, status); and the background arm motion, if any
        (the GoTo does not arrive before that motion is over)."""
        twist, status = self._step.step(r.grid, r.pose, t, tools.settings.goto)
        if self._arm_background is not None:
            if self._arm_background.step(t, commands):
                self._arm_background = None
            elif status == "arrived":
                return np.zeros(3), None
        return twist, status

    def _go(self, goal, staging_xy=None) -> GoTo:
        """A GoTo that first backs out of where the base is docked, if it is; a goal with a
        staging point is a docked pose, left the same way."""
        goto = GoTo(goal, staging_xy, undock_xy=self._undock_xy)
        self._undock_xy = None if staging_xy is None else np.asarray(staging_xy, dtype=float)
        return goto

    # -- find_tables ----------------------------------------------------------------------

    def find_tables(self, t, r, commands, tools):
        try:
            self.tables = find_tables(r.grid)
        except TableDetectionError as e:
            self.failure = f"no three tables on the map: {e}"
            self._note(t, self.failure)
            return np.zeros(3), "no_tables"
        where = ", ".join(f"({s.center_xy[0]:.2f}, {s.center_xy[1]:.2f})" for s in self.tables)
        self._note(t, f"tables found at {where}")
        self._todo = list(range(len(self.tables)))
        return np.zeros(3), "tables_found"

    # -- inspect_tables -------------------------------------------------------------------

    def inspect_tables(self, t, r, commands, tools):
        s = tools.settings
        if self._step is None:
            if self.target is not None and self.source is not None:
                return np.zeros(3), "target_found"
            if not self._todo:
                if self.target is None:
                    self.failure = "no empty table seen: no target table"
                else:
                    self.failure = "no table with objects spread on it seen: no source table"
                self._note(t, self.failure)
                return np.zeros(3), "no_target"
            # The nearest table left along the floor, from where the robot is now.
            costs = _costs_from(r.grid, r.pose, s.goto)
            views = {i: _cheapest(r.grid, costs, _around(self.tables[i].center_xy, s.view_distance_m))
                     for i in self._todo}
            index = min(self._todo, key=lambda i: views[i][1])
            self._todo.remove(index)
            self._todo.insert(0, index)
            if views[index][0] is None:
                self._note(t, f"table {index}: no view point reachable")
                self._todo.pop(0)
                return np.zeros(3), None
            self._step = self._go(_facing(views[index][0], self.tables[index].center_xy))
        if isinstance(self._step, GoTo):
            twist, status = self._drive(t, r, tools, commands)
            if status is None:
                return twist, None
            if status == "unreachable":
                self._note(t, f"table {self._todo[0]}: view point unreachable")
                self._todo.pop(0)
                self._step = None
                return np.zeros(3), None
            self._step = Look(table_shots(r.pose, self.tables[self._todo[0]].center_xy, s), t)
        if not self._look_step(t, r, commands, tools):
            return np.zeros(3), None
        index = self._todo.pop(0)
        table = self.tables[index]
        points = points_on_table(self._step.points_W, table.center_xy, top_z_m=TABLE_HEIGHT_M)
        role = classify_table(points, table.center_xy)
        self.roles[index] = role
        self.table_points[index] = points
        self._note(t, f"table {index} at ({table.center_xy[0]:.2f}, {table.center_xy[1]:.2f}): {role} "
                      f"({len(points)} points above its top)")
        self._step = None
        if role == "empty" and self.target is None:
            self.target = index
        elif role == "spread" and self.source is None:
            # Model it now, while the robot is there.
            self.source = index
            self._views = model_view_poses(r.grid, r.pose, table.center_xy, s)
            return np.zeros(3), "source_found"
        return np.zeros(3), None

    # -- model_table ----------------------------------------------------------------------

    def model_table(self, t, r, commands, tools):
        s = tools.settings
        table = self.tables[self.source]
        if self._step is None:
            if not self._views:
                points = self.table_points[self.source]
                self.objects = cluster_objects(points, table_top_z_m=TABLE_HEIGHT_M)
                self.objects_seen = list(self.objects)
                self._note(t, f"source table: {len(self.objects)} objects: " + "; ".join(
                    f"{o.shape} h {o.height_m:.3f} at ({o.center_xyz[0]:.3f}, {o.center_xyz[1]:.3f})"
                    for o in self.objects))
                if not self.objects:
                    return np.zeros(3), "no_objects"
                return np.zeros(3), ("objects_found" if self.target is not None else "modelled")
            self._step = self._go(self._views.pop(0))
        if isinstance(self._step, GoTo):
            twist, status = self._drive(t, r, tools, commands)
            if status is None:
                return twist, None
            if status == "unreachable":
                self._step = None
                return np.zeros(3), None
            self._step = Look(table_shots(r.pose, table.center_xy, s), t)
        if self._look_step(t, r, commands, tools):
            seen = points_on_table(self._step.points_W, table.center_xy, top_z_m=TABLE_HEIGHT_M)
            self.table_points[self.source] = np.vstack([self.table_points[self.source], seen])
            self._step = None
        return np.zeros(3), None

    # -- fetch ----------------------------------------------------------------------------

    def fetch(self, t, r, commands, tools):
        s = tools.settings
        if self._step is None:
            if self._arm_background is None:
                commands.arm, commands.gripper_m = np.array(ym.REST_POSE_RAD), ym.GRIPPER_OPEN_M
            choice = self._choose_object(t, r, tools)
            if choice is None:
                if self._arm_background is not None and not self._arm_background.step(t, commands):
                    return np.zeros(3), None  # the arm's last motion first
                return np.zeros(3), "nothing_left"
            self._object, (base, staging) = choice
            self._step = self._go(base, staging)
        if isinstance(self._step, GoTo):
            twist, status = self._drive(t, r, tools, commands)
            if status is None:
                return twist, None
            if status == "unreachable":
                self._note(t, f"object {self._object}: grasp pose unreachable")
                self._give_up(self._object)
                self._step = None
                return np.zeros(3), None
            self._step = Look(close_shots(r.pose, self.objects[self._object], tools.kinematics, s), t)
        if not self._look_step(t, r, commands, tools):
            return np.zeros(3), None
        standing = self._refine(self._object, self._step.points_W, self._step.camera_xy, t)
        self._step = None
        return np.zeros(3), ("at_object" if standing else None)

    def _choose_object(self, t, r, tools):
        """The nearest object not given up that has a clear base pose: (index, base pose)."""
        s = tools.settings
        table = self.tables[self.source]
        if s.max_objects is not None and self.placed >= s.max_objects:
            return None
        left = [i for i, o in enumerate(self.objects) if o is not None and self.attempts.get(i, 0) < s.max_attempts]
        passable = np.isfinite(r.grid.costmap(s.goto.robot_radius_m))
        for i in sorted(left, key=lambda i: np.linalg.norm(self.objects[i].center_xyz[:2] - r.pose[:2])):
            obj = self.objects[i]
            docked = docked_pose(r.grid, passable, table.center_xy, obj.center_xyz[:2],
                                 grasp_approaches(obj, table.center_xy), s)
            if docked is not None:
                return i, docked
            self._note(t, f"object {i}: no clear base pose beside the table")
            self._give_up(i)
        return None

    def _give_up(self, i):
        self.attempts[i] = 10**6

    def _refine(self, i, points_W, camera_xy, t) -> bool:
        """The close look's estimate of where the object stands now (it may have been nudged).
        One view sees one side: its shape and height come from the table's model, and so
        does a cylinder's yaw; a box's yaw from the faces seen now. False if the object was
        knocked over (lying, or lower than it stood) or not there: it is reported and given up."""
        old = self.objects[i]
        near = points_W[np.linalg.norm(points_W[:, :2] - old.center_xyz[:2], axis=1) < 0.06]
        found = cluster_objects(near, table_top_z_m=TABLE_HEIGHT_M, camera_xy=camera_xy) if len(near) else []
        if not found:
            # Nothing where the model has it: it was moved or knocked off, or it never was
            # (a ghost of a badly merged view). Grasping there would close on air.
            self._note(t, f"object {i}: the close look sees nothing where it should stand: giving it up")
            self._give_up(i)
            return False
        new = min(found, key=lambda o: np.linalg.norm(o.center_xyz[:2] - old.center_xyz[:2]))
        # Knocked over: now as low as a lying object (0.05 m) and lying, or well lower than it
        # stood. The close look's narrow view may cut off a tall object's top, so a lower
        # height alone is no sign.
        if new.height_m < 0.055 and (new.lying or new.height_m < old.height_m - 0.02):
            self._note(t, f"object {i} was knocked over (now {new.height_m * 100:.0f} cm high, "
                          f"{old.height_m * 100:.0f} cm before): giving it up")
            self.knocked_over.append(i)
            self._give_up(i)
            return False
        yaw = new.yaw_rad if (old.shape == "box" and new.shape == "box") else old.yaw_rad
        centre = np.array([new.center_xyz[0], new.center_xyz[1], old.center_xyz[2]])
        moved = np.linalg.norm(centre[:2] - old.center_xyz[:2])
        self._note(t, f"object {i}: the close look puts it {moved * 1e3:.0f} mm from the model's estimate, "
                      f"yaw {math.degrees(yaw - old.yaw_rad):+.1f} deg")
        self.objects[i] = dc.replace(old, center_xyz=centre, yaw_rad=yaw)
        return True

    # -- pick -----------------------------------------------------------------------------

    def pick(self, t, r, commands, tools):
        s = tools.settings
        obj = self.objects[self._object]
        table = self.tables[self.source]
        if self._step is None:
            self.grasp_attempts += 1
            self.attempts[self._object] = self.attempts.get(self._object, 0) + 1
            yaw = base_placement.approach_yaw(obj.center_xyz[:2], obj.shape, obj.yaw_rad, table.center_xy)
            try:
                self._plan = pick_and_place.plan_pick(tools.kinematics, r.pose, obj.center_xyz, yaw, TABLE_HEIGHT_M,
                                                r.arm_q)
            except IkFailure as e:
                self._note(t, f"object {self._object}: no arm motion reaches it ({e})")
                self._step = None
                return np.zeros(3), "missed"
            self._todo = ["reach", "close"]
            self._step = ArmPlay([self._plan.to_pre_grasp, self._plan.approach], t)
        stage = self._todo[0]
        if stage == "reach":
            if self._step.step(t, commands):
                self._todo.pop(0)
                commands.gripper_m = ym.GRIPPER_CLOSED_M
                self._step = Wait(t + s.close_s)
            return np.zeros(3), None
        if stage == "close":  # then the check, from the fingers' opening
            commands.gripper_m = ym.GRIPPER_CLOSED_M
            if not self._step.step(t):
                return np.zeros(3), None
            verdict = pick_and_place.grasp_check(r.gripper_opening, min(obj.footprint_m))
            self._note(t, f"object {self._object}: fingers at {r.gripper_opening * 1e3:.1f} mm: {verdict}")
            if verdict != "held":
                self._todo = ["back_out"]
                self._step = ArmPlay([self._plan.retreat], t)
                commands.gripper_m = ym.GRIPPER_OPEN_M
                return np.zeros(3), None
            self._todo = ["lift"]
            self._step = ArmPlay([self._plan.lift, self._plan.to_carry], t)
            return np.zeros(3), None
        done = self._step.step(t, commands)
        if stage == "back_out":
            commands.gripper_m = ym.GRIPPER_OPEN_M
            if done:
                self._step = None
                return np.zeros(3), "missed"
            return np.zeros(3), None
        if done:  # lifted and in the carry pose
            if r.gripper_opening < pick_and_place.HELD_MIN_OPENING_M:
                self._note(t, f"object {self._object}: slipped out while lifting")
                self._step = None
                commands.gripper_m = ym.GRIPPER_OPEN_M
                return np.zeros(3), "missed"
            self._step = None
            return np.zeros(3), "grasped"
        return np.zeros(3), None

    # -- carry ----------------------------------------------------------------------------

    def carry(self, t, r, commands, tools):
        s = tools.settings
        target = self.tables[self.target]
        if self._step is None:
            if self._spots is None:
                passable = np.isfinite(r.grid.costmap(s.goto.robot_radius_m))
                self._spots = place_plan(r.grid, passable, target.center_xy, len(self.objects), s)
                self._note(t, f"target table: {len(self._spots)} place spots with a clear base pose")
            if self.placed >= len(self._spots):
                self.failure = "no clear base pose beside the target table for another object"
                self._note(t, self.failure)
                return np.zeros(3), "unreachable"
            spot, yaw, base, staging = self._spots[self.placed]
            self._place = (spot, yaw)
            self._step = self._go(base, staging)
        twist, status = self._drive(t, r, tools, commands)
        if status == "arrived":
            self._step = None
            return np.zeros(3), "at_place"
        if status == "unreachable":
            self.failure = "the target table's place pose is unreachable"
            self._note(t, self.failure)
            return np.zeros(3), "unreachable"
        return twist, None

    # -- place ----------------------------------------------------------------------------

    def place(self, t, r, commands, tools):
        s = tools.settings
        obj = self.objects[self._object]
        if self._step is None:
            spot, yaw = self._place
            centre = np.array([spot[0], spot[1], TABLE_HEIGHT_M + obj.height_m / 2])
            try:
                self._plan = pick_and_place.plan_place(tools.kinematics, r.pose, centre, yaw, TABLE_HEIGHT_M, r.arm_q,
                                                 grasp_offset_z_m=self._plan.grasp_offset_z_m)
            except IkFailure as e:
                self.failure = f"no arm motion places the object: {e}"
                self._note(t, self.failure)
                return np.zeros(3), "unreachable"
            self._todo = ["lower", "open", "leave"]
            self._step = ArmPlay([self._plan.to_pre_place, self._plan.lower], t)
        stage = self._todo[0]
        if stage == "lower":
            commands.gripper_m = ym.GRIPPER_CLOSED_M
            if self._step.step(t, commands):
                self._todo.pop(0)
                commands.gripper_m = ym.GRIPPER_OPEN_M
                self._step = Wait(t + s.open_s)
            return np.zeros(3), None
        if stage == "open":
            commands.gripper_m = ym.GRIPPER_OPEN_M
            if self._step.step(t):
                self._todo.pop(0)
                self._step = ArmPlay([self._plan.retreat], t, settle_s=0.0)
            return np.zeros(3), None
        if self._step.step(t, commands):
            # The arm goes to rest while the base backs out and drives on (the base moves away
            # from the table, so the arm's clearance only grows).
            self._arm_background = ArmPlay([self._plan.to_rest], t, settle_s=0.0)
            self.placed += 1
            self._note(t, f"object {self._object} placed ({self.placed} so far)")
            self.objects[self._object] = None
            self._give_up(self._object)
            self._step = None
            return np.zeros(3), "placed"
        return np.zeros(3), None


# ---------------------------------------------------------------------------------------
# Where to stand and where to look


def _costs_from(grid, pose, s: GoToSettings):
    return cost_to_go(grid.costmap(s.robot_radius_m), grid.world_to_cell(pose[:2]), grid.resolution_m).costs


def _around(table_xy, distance_m: float, count: int = 24) -> np.ndarray:
    """Points evenly around a table's centre, `distance_m` from it."""
    a = np.linspace(-math.pi, math.pi, count, endpoint=False)
    return np.asarray(table_xy) + distance_m * np.stack([np.cos(a), np.sin(a)], axis=1)


def _cheapest(grid, costs, points):
    """The point of the cheapest reachable cell and its cost, or (None, inf)."""
    cells = grid.world_to_cell(points)
    inside = grid.contains(cells)
    cost = np.full(len(points), math.inf)
    cost[inside] = costs[cells[inside, 0], cells[inside, 1]]
    best = int(np.argmin(cost))
    return (points[best], float(cost[best])) if np.isfinite(cost[best]) else (None, math.inf)


def _facing(p, table_xy) -> np.ndarray:
    return np.array([p[0], p[1], math.atan2(table_xy[1] - p[1], table_xy[0] - p[0])])


def model_view_poses(grid, pose, table_xy, s: ManipulationSettings) -> list:
    """View poses at the other sides of a table (evenly around it from where the robot is),
    those on reachable floor."""
    costs = _costs_from(grid, pose, s.goto)
    a0 = math.atan2(pose[1] - table_xy[1], pose[0] - table_xy[0])
    poses = []
    for k in range(1, s.model_views):
        for da in (0.0, 0.3, -0.3, 0.6, -0.6):  # the side itself, or as near it as is reachable
            a = a0 + 2 * math.pi * k / s.model_views + da
            p = np.asarray(table_xy) + s.view_distance_m * np.array([math.cos(a), math.sin(a)])
            if _cheapest(grid, costs, p[None])[0] is not None:
                poses.append(_facing(p, table_xy))
                break
    return poses


def table_shots(pose, table_xy, s: ManipulationSettings) -> list[Shot]:
    """Narrow shots side by side across a table, from where the robot stands."""
    d = table_xy - np.asarray(pose[:2])
    distance = float(np.linalg.norm(d))
    bearing = wrap_angle(math.atan2(d[1], d[0]) - pose[2])
    half = math.asin(min(1.0, 0.45 / max(distance, 0.46)))
    return sweep(float(bearing), half, s.table_view_angle_rad)


def close_shots(pose, obj, kinematics, s: ManipulationSettings) -> list[Shot]:
    """One narrow shot at an object, and one each side of it."""
    camera_B = kinematics.camera_in_base(0.0).translation()
    c, sn = math.cos(pose[2]), math.sin(pose[2])
    d = obj.center_xyz[:2] - np.asarray(pose[:2])
    local = np.array([c * d[0] + sn * d[1], -sn * d[0] + c * d[1]]) - camera_B[:2]
    yaw = math.atan2(local[1], local[0])
    a = s.close_view_angle_rad
    return [Shot(float(wrap_angle(yaw + k * 0.6 * a)), a) for k in (0, -1, 1)]


def docking(grid, passable, base, table_xy, s: ManipulationSettings):
    """Where the base turns before it docks at `base` (x, y, yaw) beside a table: a point on
    passable floor (the route can end there and the base can turn there) from which the
    straight docking move keeps the chassis, at the docked yaw, `min_clearance_m` from
    everything mapped. Straight out from the table first; beside a wall, out at a slant or
    along the table's side (a sideways or a forward docking move). None if none is clear."""
    out = np.asarray(base[:2]) - np.asarray(table_xy)
    out /= np.linalg.norm(out)
    for turn in np.radians([0, 45, -45, 90, -90]):
        c, sn = math.cos(turn), math.sin(turn)
        direction = np.array([c * out[0] - sn * out[1], sn * out[0] + c * out[1]])
        for distance in (s.staging_m, s.staging_m + 0.1, s.staging_m + 0.2, s.staging_m + 0.3):
            staging = np.asarray(base[:2]) + distance * direction
            cell = grid.world_to_cell(staging)
            if not (grid.contains(cell) and passable[tuple(cell)]):
                continue
            line = [np.array([*(base[:2] + k / 4 * (staging - base[:2])), base[2]]) for k in range(5)]
            if min(footprint_clearance_m(grid, p) for p in line) >= s.min_clearance_m:
                return staging
    return None


def docked_pose(grid, passable, table_xy, object_xy, approach_yaws, s: ManipulationSettings):
    """A base pose (x, y, yaw) beside the table from which the arm reaches object_xy sideways
    along one of `approach_yaws` (tried in order, left side then right), and its staging
    point (see `docking`); None if none is clear."""
    for yaw in approach_yaws:
        for side in ("left", "right"):
            try:
                base = base_placement.base_pose_beside(table_xy, object_xy, yaw, side=side)
            except ValueError:
                continue
            pose = base.as_array()
            staging = docking(grid, passable, pose, table_xy, s)
            if staging is not None:
                return pose, staging
    return None


def grasp_approaches(obj, table_xy) -> list[float]:
    """Approach yaws for an object, the best first: a box along one of its face normals (the
    nearest to the table's centre first), a cylinder towards the table's centre or up to 40
    deg either side of it (a wall may stand behind the straight way)."""
    first = base_placement.approach_yaw(obj.center_xyz[:2], obj.shape, obj.yaw_rad, table_xy)
    if obj.shape == "box":
        return sorted((first + k * math.pi / 2 for k in range(4)),
                      key=lambda a: abs(wrap_angle(a - base_placement.approach_yaw(obj.center_xyz[:2], "cylinder", None,
                                                                             table_xy))))[:3]
    return [first + math.radians(d) for d in (0, 20, -20, 40, -40)]


def place_plan(grid, passable, table_xy, count: int, s: ManipulationSettings) -> list:
    """(spot, approach yaw, base pose, staging) for up to `count` objects on the target table:
    spots spread evenly round it (base_placement.place_spots), the pattern turned so that as many
    as can be have a clear docked pose (walls may stand near a side of the table)."""
    best = []
    for k in range(12):
        plan = []
        for spot in base_placement.place_spots(table_xy, count, s.place_radius_m, first_bearing_rad=2 * math.pi * k / (12 * count)):
            yaw = math.atan2(table_xy[1] - spot[1], table_xy[0] - spot[0])
            docked = docked_pose(grid, passable, table_xy, spot, [yaw], s)
            if docked is not None:
                plan.append((np.asarray(spot, dtype=float), yaw, *docked))
        if len(plan) > len(best):
            best = plan
        if len(best) == count:
            break
    return best

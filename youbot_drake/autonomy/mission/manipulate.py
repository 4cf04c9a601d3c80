"""The manipulation phases: find the tables, find the target, model the source table, then
fetch, pick, carry and place each object.

Everything here reads the robot's own sensors through `Readings` and its own body through
`YoubotKinematics`; the tables and objects are what perception found on the map and in the
depth camera's points. `Manipulation` is the phases' memory (it lives in the mission
system's abstract state, which Drake copies every tick: plain data only); `Tools` holds what
is not state (the robot's kinematic model, the settings). A handler returns its phase's event
(or None). It moves the base by giving the planner a pose goal (`mission.go`) and waiting for
the planner's "arrived" (`Readings.status`), the arm by giving the grasp controller a request
(`mission.grasp`) and waiting for its outcome (`Readings.grasp`), and it steers the camera
itself (`mission.camera`; mission/steps.py has the steps). Where the base stands is planned in mission/base_poses.py,
where the camera looks in mission/shots.py.

The phases, in order (transitions.py has the table):
- find_tables: three round tables on the occupancy map (perception.tables);
- inspect_tables: drive to a view point of each table, nearest first, sweep the camera over
  it with a narrow view angle and classify its points: empty (the target), objects spread
  (the source, table 1) or packed (table 2); until both the target and the source are known
  (with three tables on the map, once one is seen spread and one packed, the third is the
  target, unvisited);
- model_table: as soon as the source is found, views of it from other sides; the points above
  its top are clustered into objects (perception.objects); back to inspect_tables if the
  target is still unknown;
- fetch: the next object (nearest first): a base pose beside the table from which the arm
  reaches it sideways, a route there, then a close narrow look that refines its estimate;
- pick: the grasp controller's pick (pre-grasp, approach, close, the check of the fingers'
  opening, lift, carry pose); a miss goes back to fetch and tries again;
- stage: while a platform slot is free and another object is left to fetch, the object in
  hand goes into a slot (the grasp controller's stage) while the base drives on to the next
  one: a trip carries up to four objects, three on the platform and one in hand. With both
  tables, the packed table still to visit, the easy table's objects only ride on the platform
  (its hand stays free for the packed table's next object, which may go in hand only), and
  a trip starts at the easy table while it has objects left; from there, the platform full
  or the easy table done, on to the packed table (its fetch goes on from its last model);
- carry: to a base pose beside the target table for the next free place spot (the place plan,
  mission/place_plan.py, made at the first carry; a spot whose base pose turns out unreachable
  is passed over);
- place: the grasp controller's place (above the spot, lower, open, back out); then, if
  objects are on the platform, unstage: the next one into the hand (the grasp controller's
  unstage) while the base drives on to the next spot; else the arm goes to rest while the
  base drives on to fetch the next object. When nothing is left to fetch and objects are on the platform,
  fetch unloads them the same way. If the arm cannot reach a spot, the base drives on to the
  next one. When no spot is left the object in hand goes back where it was picked from on the
  source table, the log says so, and the mission ends there (the robot never ends holding an
  object it could put down).
An unstage that makes no arm motion leaves the object in its slot: the other slots are
unstaged first and it is tried again, up to `max_attempts` times; then it stays on the
platform (`left_on_platform`) and the log says so. The arm goes to rest only while the
platform is empty (the rest pose's gripper hangs under the middle slot:
models/youbot/youbot.sdf).
"""

import dataclasses as dc
import math

import numpy as np

from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation import base_placement
from youbot_drake.autonomy.manipulation.grasp_controller import graspable
from youbot_drake.autonomy.mission.base_poses import (
    Surroundings,
    around,
    cheapest,
    costs_from,
    docked_pose,
    docking,
    facing,
    grasp_approaches,
    model_view_poses,
    passable_floor,
)
from youbot_drake.autonomy.mission import packed
from youbot_drake.autonomy.mission.place_plan import PlaceSettings, place_plan
from youbot_drake.autonomy.mission.shots import close_shots, table_shots
from youbot_drake.autonomy.mission.steps import Drive, Grasp, Look, LookSettings
from youbot_drake.autonomy.perception.objects import classify_table, cluster_objects, points_on_table
from youbot_drake.autonomy.perception.tables import TABLE_HEIGHT_M, TableDetectionError, find_tables


# The tables the mission can work with: the target and the source.
MIN_TABLES = 2
# ManipulationSettings.tables: the easy table only, both source tables, or (for tests) the
# packed table only.
TABLES = ("easy", "all", "packed")


@dc.dataclass(frozen=True)
class ManipulationSettings:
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
    # The same for a pose reaching back over the chassis' rear (mission/packed.py), from the
    # table as the disc it is: the arm reaches only 0.01 m past that pose's J0 axis
    # (SideGrasp.back_reach_m), where the chassis clears table 2 by 47 mm.
    back_min_clearance_m: float = 0.03
    # Tries at each object before it is given up.
    max_attempts: int = 3
    # Where the objects go on the target table (mission/place_plan.py).
    place: PlaceSettings = dc.field(default_factory=PlaceSettings)
    # Stop after placing this many objects (None: all); tests move one.
    max_objects: int | None = None
    # Stage objects on the platform and carry several a trip (False: one at a time, in hand;
    # `run --no-platform`).
    use_platform: bool = True
    # Which source tables: "easy" (the table with its objects spread, milestone 2.i), "all"
    # (then also the packed table, 2.ii: mission/packed.py) or "packed" (that one alone).
    tables: str = "easy"
    # The grasp kinds tried on the packed table, the preferred first (pick_and_place.GRASP_KINDS;
    # mission/packed.py says why only the side grasp).
    packed_grasp_kinds: tuple[str, ...] = ("side",)
    # With both tables, the place plan (made at the first carry, before the packed table is
    # modelled) holds at least this many spots: the course's ten objects.
    min_place_spots_all: int = 10

    def __post_init__(self):
        if self.tables not in TABLES:
            raise ValueError(f"ManipulationSettings.tables: expected one of {', '.join(TABLES)}, got {self.tables!r}")


@dc.dataclass
class Tools:
    """What the manipulation phases use that is not state: the robot's kinematic model."""

    kinematics: object
    settings: ManipulationSettings = dc.field(default_factory=ManipulationSettings)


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
        self.put_back = []        # objects put back on the source table: no place spot was left
        self.grasp_attempts = 0
        self.grasp_failures = []  # (t, object index, why) of each grasp that did not hold
        self.given_up = {}        # object index -> why it was left (placed ones: "placed")
        self.knocked_over = []    # objects the robot saw lying where they had stood
        self.failure = None       # why the mission failed, if it did
        self.log = []             # (t, message): what happened, for the run's report
        self._step = None         # the current step: Drive | Look | Grasp
        self._todo = []           # what is left of the current phase, in order
        self._object = None       # the object being fetched / carried (index into objects)
        self._views = []          # view poses still to visit in model_table
        self._place = None        # (spot xy, approach yaw, plan index; None: back on the source) of the object in hand
        self._spots = None        # the target table's place plan (PlaceSpots in filling order), made at the first carry
        self._next_spot = 0       # the plan's next spot to try
        self._undock_xy = None    # where to back out to from the pose the base is docked at
        self._resting = None      # the arm's rest request while the base drives on (Grasp)
        self.staged = {}          # platform slot -> index of the object standing in it
        self.unstage_failures = {}  # platform slot -> unstages of it that made no arm motion
        self.left_on_platform = {}  # platform slot -> object that could not be unstaged: it stays there
        self._slot = None         # the slot being staged into or unstaged from
        self._then = None         # the Drive started while the arm stages or unstages
        self._then_object = None  # the object that Drive goes to fetch (a stage's)
        self._then_undock_xy = None  # a stage's: where the pick's docked pose is left from
        self._at_place = False    # an unstage's drive arrived at the next spot: carry is there
        # The packed table (tables "all", mission/packed.py).
        self.packed = None        # its table index
        self.packed_models = 0    # how many times it was modelled
        self._packed_present = set()  # indices of the objects its last model holds
        self._packed_points = None    # (points, colours, camera positions) of the views so far
        self._option = None       # the GraspOption of the object fetched from it
        self._pushed = ()         # the neighbours its pads push aside (indices)
        self._failed_options = {}  # object index -> options the grasp controller refused
        self._remodel = False     # model it again before the next pick
        self._stale = False       # picks were made since the last model
        self.easy = None          # the easy table's index, once the packed table is the source
        self._packed_first = None  # the index of the packed table's first object (its first model)

    # -- helpers --------------------------------------------------------------------------

    def _note(self, t, message):
        self.log.append((float(t), message))

    def _look_step(self, t, r, mission, tools) -> bool:
        return self._step.step(t, mission.camera, r.camera_yaw, r.capture_count, r.camera_points,
                               r.pose, tools.kinematics, tools.settings.look, color_image=r.camera_color)

    def _drive(self, r):
        """How the current Drive stands: None while under way, "arrived" or "unreachable".
        The drive has not arrived before the arm is at rest, if it was sent there."""
        mine = r.status.goal_id == self._step.goal_id  # not a status of the goal before
        status = r.status.state if mine and r.status.state in ("arrived", "unreachable") else None
        if status == "arrived" and not self._arm_rested(r):
            return None
        return status

    def _grasped(self, r):
        """The grasp controller's outcome of the current Grasp step (a GraspStatus), or None
        while it is not over."""
        g = r.grasp
        return g if g.request_id == self._step.request_id and g.state not in ("idle", "busy") else None

    def _arm_rested(self, r) -> bool:
        """Whether the arm has come to rest from where the last pick or place left it."""
        if self._resting is not None:
            if r.grasp.request_id != self._resting.request_id or r.grasp.state in ("idle", "busy"):
                return False
            self._resting = None
        return True

    def _to_rest(self, mission) -> None:
        """The arm to rest, while the base drives on (the base moves away from the table, so
        the arm's clearance only grows)."""
        self._resting = Grasp(mission.grasp("rest"))

    def _go(self, mission, goal, staging_xy=None) -> Drive:
        """A pose goal for the planner that first backs out of where the base is docked, if it
        is; a goal with a staging point is a docked pose, left the same way."""
        goal_id = mission.go(goal, staging_xy, undock_xy=self._undock_xy)
        self._undock_xy = None if staging_xy is None else np.asarray(staging_xy, dtype=float)
        return Drive(goal_id)

    def _visit(self, t, r, mission, tools, shots) -> str:
        """Steps a visit: the Drive to a view point, then a Look with the shots `shots(pose)`
        plans from where the base stands. "driving", "unreachable", "looking" or "seen"
        (the Look's points_W then hold what it saw)."""
        if isinstance(self._step, Drive):
            status = self._drive(r)
            if status is None:
                return "driving"
            if status == "unreachable":
                self._step = None
                return "unreachable"
            self._step = Look(shots(r.pose), t)
        return "seen" if self._look_step(t, r, mission, tools) else "looking"

    # -- find_tables ----------------------------------------------------------------------

    def find_tables(self, t, r, tools, mission):
        # The course's three tables; two do for the easy table's mission (the target and the
        # source), if the map shows only two (a rim seen too little to tell it from clutter).
        try:
            self.tables = find_tables(r.grid)
        except TableDetectionError as e:
            try:
                self.tables = find_tables(r.grid, count=MIN_TABLES)
            except TableDetectionError:
                self.failure = f"fewer than {MIN_TABLES} tables on the map: {e}"
                self._note(t, self.failure)
                return "no_tables"
            self._note(t, f"only {len(self.tables)} tables on the map ({e}): inspecting those")
        where = ", ".join(f"({s.center_xy[0]:.2f}, {s.center_xy[1]:.2f})" for s in self.tables)
        self._note(t, f"tables found at {where}")
        self._todo = list(range(len(self.tables)))
        return "tables_found"

    # -- inspect_tables -------------------------------------------------------------------

    def inspect_tables(self, t, r, tools, mission):
        s = tools.settings
        if self._step is None:
            if self.target is not None and self.source is not None and self._packed_known(s):
                return "target_found"
            if not self._todo:
                if self.target is None:
                    self.failure = "no empty table seen: no target table"
                else:
                    self.failure = "no table with objects spread on it seen: no source table"
                self._note(t, self.failure)
                return "no_target"
            # The nearest table left along the floor, from where the robot is now.
            costs = costs_from(r.grid, r.pose)
            views = {i: cheapest(r.grid, costs, around(self.tables[i].center_xy, s.view_distance_m))
                     for i in self._todo}
            index = min(self._todo, key=lambda i: views[i][1])
            self._todo.remove(index)
            self._todo.insert(0, index)
            if views[index][0] is None:
                self._note(t, f"table {index}: no view point reachable")
                self._todo.pop(0)
                return None
            self._step = self._go(mission, facing(views[index][0], self.tables[index].center_xy))
        table_xy = self.tables[self._todo[0]].center_xy
        visit = self._visit(t, r, mission, tools, lambda pose: table_shots(pose, table_xy, s.table_view_angle_rad))
        if visit == "unreachable":
            self._note(t, f"table {self._todo[0]}: view point unreachable")
            self._todo.pop(0)
            return None
        if visit != "seen":
            return None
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
        elif role == "packed" and self.packed is None:
            self.packed = index
        self._target_by_elimination(t)
        if index == self.packed and s.tables == "packed" and self.source is None:
            self.source = index
            self._views = model_view_poses(r.grid, r.pose, table.center_xy, s.view_distance_m, s.model_views, here=True)
            return "source_found"
        if role == "spread" and self.source is None and s.tables != "packed":
            # Model it now, while the robot is there.
            self.source = index
            self._views = model_view_poses(r.grid, r.pose, table.center_xy, s.view_distance_m, s.model_views)
            return "source_found"
        return None

    def _target_by_elimination(self, t) -> None:
        """The course has three tables, the target empty: with three on the map, one seen with
        objects spread on it and one packed, the third is the target, and the trip to look
        at it is saved."""
        unseen = [i for i in range(len(self.tables)) if i not in self.roles]
        if (self.target is None and len(self.tables) == 3 and len(unseen) == 1
                and {"spread", "packed"} <= set(self.roles.values())):
            self.target = unseen[0]
            self.roles[self.target] = "empty"  # as the course has it (not seen: no points of it)
            self._todo = [i for i in self._todo if i != self.target]
            xy = self.tables[self.target].center_xy
            self._note(t, f"table {self.target} at ({xy[0]:.2f}, {xy[1]:.2f}): the target, the only table not seen "
                          f"(the others are spread and packed)")

    # -- model_table ----------------------------------------------------------------------

    def model_table(self, t, r, tools, mission):
        if self.source is not None and self.source == self.packed:
            return packed.model_table(self, t, r, tools, mission)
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
                    return "no_objects"
                return "objects_found" if self.target is not None and self._packed_known(s) else "modelled"
            self._step = self._go(mission, self._views.pop(0))
        visit = self._visit(t, r, mission, tools,
                            lambda pose: table_shots(pose, table.center_xy, s.table_view_angle_rad))
        if visit == "seen":
            seen = points_on_table(self._step.points_W, table.center_xy, top_z_m=TABLE_HEIGHT_M)
            self.table_points[self.source] = np.vstack([self.table_points[self.source], seen])
            self._step = None
        return None

    # -- fetch ----------------------------------------------------------------------------

    def fetch(self, t, r, tools, mission):
        s = tools.settings
        if self.source is not None and self.source == self.packed:
            if (self._step is None and self.easy is not None and not self.staged and self._easy_left(s)
                    and not self._nothing_more(t, s)):
                # A trip starts at the easy table while it has objects: they ride on the
                # platform to the packed table, whose next object goes in hand (packed_pending).
                self.source = self.easy
                self._option = None
                self._note(t, f"back to the easy table {self.easy} for its {len(self._easy_left(s))} objects left")
            else:
                return packed.fetch(self, t, r, tools, mission)
        if self._step is None:
            choice = self._choose_object(t, r, tools)
            if choice is None:
                if self.packed_models > 0:
                    # Modelled already: its fetch goes on from its last model (and unloads the
                    # platform, or ends, when nothing is left there).
                    self.source = self.packed
                    self._note(t, f"on to the packed table {self.packed} with {len(self.staged)} objects staged")
                    return None
                if self.staged:  # on to the packed table with them if it comes next (_free_slot)
                    return "next_table" if packed.next_table(self, t, r, tools) else "unload"
                if not self._arm_rested(r):
                    return None  # the arm's last motion first
                return "next_table" if packed.next_table(self, t, r, tools) else "nothing_left"
            self._object, (base, staging) = choice
            self._step = self._go(mission, base, staging)
        obj = self.objects[self._object]
        visit = self._visit(t, r, mission, tools,
                            lambda pose: close_shots(pose, obj, tools.kinematics, s.close_view_angle_rad))
        if visit == "unreachable":
            self._note(t, f"object {self._object}: grasp pose unreachable")
            self._give_up(self._object, "grasp pose unreachable")
            return None
        if visit != "seen":
            return None
        standing = self._refine(self._object, self._step.points_W, self._step.camera_xy, t)
        self._step = None
        return "at_object" if standing else None

    def _choose_object(self, t, r, tools, besides=None):
        """The nearest object not given up that has a clear base pose: (index, base pose);
        `besides`: the object in hand, not to choose (and counted as moved)."""
        s = tools.settings
        table = self.tables[self.source]
        if self._nothing_more(t, s, besides):
            return None
        left = [i for i in self._easy_left(s) if i != besides]
        slots = len(ym.PLATFORM_SLOTS_B) - len(self.left_on_platform)
        if left and self._packed_pending(s) and len(self.staged) + (besides is not None) >= slots:
            # The platform full and the packed table still to visit: the hand stays free for
            # its next object (house_diagonal: its short lying box, its tilted box and its long
            # lying box go in hand only, each on a trip of its own; the easy table's objects
            # share those trips on the platform).
            return None
        passable = passable_floor(r.grid)
        for i in sorted(left, key=lambda i: np.linalg.norm(self.objects[i].center_xyz[:2] - r.pose[:2])):
            obj = self.objects[i]
            docked = docked_pose(r.grid, passable, table.center_xy, obj.center_xyz[:2],
                                 grasp_approaches(obj, table.center_xy), s.staging_m, s.min_clearance_m)
            if docked is not None:
                return i, docked
            self._note(t, f"object {i}: no clear base pose beside the table")
            self._give_up(i, "no clear base pose beside the table")
        return None

    def _nothing_more(self, t, s, besides=None) -> bool:
        """Whether no more objects are to be fetched: max_objects are placed or held, or the
        place plan has no spot left (the objects left are then given up, and the log says so).
        `besides`: the object in hand (counted as moved, not given up)."""
        moving = self.placed + len(self.staged) + (besides is not None)
        if s.max_objects is not None and moving >= s.max_objects:
            return True
        if self._spots is None or self._next_spot < len(self._spots):
            return False
        left = [i for i in self._left(s) if i != besides]
        if left:
            self._note(t, f"no place spot left on the target table: {len(left)} objects stay on the source table")
            for i in left:
                self._give_up(i, "no place spot left on the target table")
        return True

    def _easy_left(self, s) -> list[int]:
        """The easy table's objects still to fetch (`_left`, the packed table's objects aside)."""
        return [i for i in self._left(s) if self._packed_first is None or i < self._packed_first]

    def _packed_pending(self, s) -> bool:
        """Whether the packed table is still to visit: it comes next, or its last model holds
        objects still to fetch."""
        if packed.comes_next(self, s) and self.packed_models == 0:
            return True
        return self.packed is not None and self._packed_first is not None and any(
            i >= self._packed_first for i in self._left(s))

    def _left(self, s) -> list[int]:
        """The objects still to fetch: not placed, not given up, not on the platform."""
        return [i for i, o in enumerate(self.objects) if o is not None and i not in self.given_up
                and self.attempts.get(i, 0) < s.max_attempts and i not in self.staged.values()]

    def _packed_known(self, s) -> bool:
        """With both tables, whether the packed one is found (or no table is left to look at)."""
        return s.tables == "easy" or self.packed is not None or not self._todo

    def _give_up(self, i, why: str):
        self.given_up.setdefault(i, why)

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
            self._give_up(i, "not where the model has it")
            return False
        new = min(found, key=lambda o: np.linalg.norm(o.center_xyz[:2] - old.center_xyz[:2]))
        # Knocked over: now as low as a lying object (0.05 m) and lying, or well lower than it
        # stood. The close look's narrow view may cut off a tall object's top, so a lower
        # height alone is no sign.
        if new.height_m < 0.055 and (new.lying or new.height_m < old.height_m - 0.02):
            self._note(t, f"object {i} was knocked over (now {new.height_m * 100:.0f} cm high, "
                          f"{old.height_m * 100:.0f} cm before): giving it up")
            self.knocked_over.append(i)
            self._give_up(i, "knocked over")
            return False
        yaw = new.yaw_rad if (old.shape == "box" and new.shape == "box") else old.yaw_rad
        centre = np.array([new.center_xyz[0], new.center_xyz[1], old.center_xyz[2]])
        moved = np.linalg.norm(centre[:2] - old.center_xyz[:2])
        self._note(t, f"object {i}: the close look puts it {moved * 1e3:.0f} mm from the model's estimate, "
                      f"yaw {math.degrees(yaw - old.yaw_rad):+.1f} deg")
        self.objects[i] = dc.replace(old, center_xyz=centre, yaw_rad=yaw)
        return True

    # -- pick -----------------------------------------------------------------------------

    def pick(self, t, r, tools, mission):
        obj = self.objects[self._object]
        if self._step is None and self._option is not None:
            packed.start_pick(self, t, r, tools, mission)
        if self._step is None:
            self.grasp_attempts += 1
            self.attempts[self._object] = self.attempts.get(self._object, 0) + 1
            width = min(obj.footprint_m)
            if not graspable(width):
                why = f"{width * 1e3:.0f} mm across, wider than the gripper opens"
                self._note(t, f"object {self._object}: {why}")
                self.grasp_failures.append((float(t), self._object, why))
                self._give_up(self._object, why)
                return "missed"
            table_xy = self.tables[self.source].center_xy
            yaw = base_placement.approach_yaw(obj.center_xyz[:2], obj.shape, obj.yaw_rad, table_xy)
            self._step = Grasp(mission.grasp("pick", base_pose=r.pose, target_xyz=obj.center_xyz, approach_yaw_rad=yaw,
                                           object_width_m=width, table_top_z_m=TABLE_HEIGHT_M))
        outcome = self._grasped(r)
        if outcome is None:
            return None
        self._step = None
        self._note(t, f"object {self._object}: {outcome.message}")
        if self._option is not None:
            packed.after_pick(self, outcome)
        if outcome.state == "held":
            return "to_platform" if self._free_slot(tools) is not None else "grasped"
        self.grasp_failures.append((float(t), self._object, f"{outcome.state}: {outcome.message}"))
        if self.attempts[self._object] >= tools.settings.max_attempts:
            self._give_up(self._object, f"{self.attempts[self._object]} grasps missed")
        if not self.staged and not self.left_on_platform:
            self._to_rest(mission)  # from where the miss left the arm
        return "missed"

    def _free_slot(self, tools):
        """The slot the object in hand goes into, or None to carry it now: the platform is in
        use, a slot is free, the object fits one, and another object is left to fetch (within
        max_objects): on this table, or the packed table's while it is still to visit
        (`_packed_pending`: the easy table's objects ride there on the platform, and on with
        the first of its own).
        Of the packed table's objects only those `packed.stageable` (upright, taken with the
        side grasp on their centre), while another has a grasp option left
        (`packed.pickable_left`)."""
        s = tools.settings
        obj = self.objects[self._object]
        if not s.use_platform or obj.height_m > ym.PLATFORM_MAX_OBJECT_HEIGHT_M + 0.01:
            return None
        if self.source == self.packed and not packed.stageable(self):
            return None
        free = [k for k in range(len(ym.PLATFORM_SLOTS_B)) if k not in self.staged and k not in self.left_on_platform]
        if self.source == self.packed:
            others = packed.pickable_left(self, tools, self._object)
        else:
            others = [i for i in self._easy_left(s) if i != self._object] or (
                [self.packed] if self._packed_pending(s) else [])
        room = s.max_objects is None or self.placed + len(self.staged) + 1 < s.max_objects
        return free[0] if free and others and room else None

    def _platform_request(self, kind, mission, i):
        obj = self.objects[i]
        height = min(obj.height_m, ym.PLATFORM_MAX_OBJECT_HEIGHT_M)  # a few mm over: the view's noise
        return Grasp(mission.grasp(kind, slot=self._slot, object_height_m=height, object_width_m=min(obj.footprint_m)))

    # -- stage ----------------------------------------------------------------------------

    def stage(self, t, r, tools, mission):
        if isinstance(self._step, Drive):  # staged; the base on its way to the next object
            return self._drive_on_to_object(t, r, tools)
        if self._step is None:
            self._slot = self._free_slot(tools)
            self._step = self._platform_request("stage", mission, self._object)
            # The base drives on to the next object meanwhile: the stage's motions stay over
            # the chassis, and the base leaving the table only gives the arm more room. From
            # the packed table it waits: the next choice there is packed.fetch's.
            choice = None if self.source == self.packed else self._choose_object(t, r, tools, besides=self._object)
            if choice is not None:
                self._then_object, (base, staging) = choice
                self._then_undock_xy = self._undock_xy  # the way out of the pick's pose, if the stage fails
                self._then = self._go(mission, base, staging)
        outcome = self._grasped(r)
        if outcome is None:
            return None
        self._step = None
        if outcome.state != "staged":
            self._note(t, f"object {self._object}: not staged in slot {self._slot} ({outcome.message}): carrying it")
            if self._then is not None:  # carry gives the planner its own goal, leaving as the pick's pose is left
                self._undock_xy = self._then_undock_xy
            self._then = self._then_object = None
            return "not_staged"
        self.staged[self._slot] = self._object
        self._note(t, f"object {self._object} staged in platform slot {self._slot}")
        # The phase ends when the drive does (a new phase stops the base): fetch then looks.
        self._object, self._step = self._then_object, self._then
        self._then = self._then_object = None
        return None if self._step is not None else "staged"

    def _drive_on_to_object(self, t, r, tools):
        status = self._drive(r)
        if status is None:
            return None
        if status == "unreachable":
            self._note(t, f"object {self._object}: grasp pose unreachable")
            self._give_up(self._object, "grasp pose unreachable")
            self._object, self._step = None, None
            return "staged"
        obj = self.objects[self._object]
        self._step = Look(close_shots(r.pose, obj, tools.kinematics, tools.settings.close_view_angle_rad), t)
        return "staged"

    # -- unstage --------------------------------------------------------------------------

    def unstage(self, t, r, tools, mission):
        if isinstance(self._step, Drive):  # in hand; the base on its way to the next spot
            status = self._drive(r)
            if status is None:
                return None
            self._step = None
            self._at_place = status == "arrived"
            if not self._at_place:
                self._note(t, f"place spot {self._place[2]}: its base pose is unreachable: on to the next")
            return "unstaged"
        if self._step is None:
            tries = tools.settings.max_attempts
            for slot in [k for k in self.staged if self.unstage_failures.get(k, 0) >= tries]:
                # Still standing in its slot, but no arm motion takes it out: it stays on the
                # robot, and the log and the object's record say so.
                i = self.staged.pop(slot)
                self.left_on_platform[slot] = i
                self._note(t, f"object {i} stays on the platform in slot {slot}: {tries} unstages made no arm motion")
                self._give_up(i, "left on the platform: no arm motion to unstage it")
            if not self.staged:
                if self._then is not None:  # driving to a spot for an object no longer there
                    self._next_spot, self._place, self._then = self._place[2], None, None
                return "emptied"
            # The slot tried least often first: after one that made no arm motion, the others
            # are tried before it again (each ends in the carry pose, so the next try starts there).
            self._slot = min(self.staged, key=lambda k: (self.unstage_failures.get(k, 0), k))
            self._object = self.staged[self._slot]
            self._step = self._platform_request("unstage", mission, self._object)
            # The base drives on to the next spot of the plan meanwhile: the arm starts from
            # the place's retreat, above the table, and goes up over the chassis while the
            # base leaves the table.
            if self._then is None and self._spots is not None and self._next_spot < len(self._spots):
                self._then = self._next_place(t, r, tools, mission)
        outcome = self._grasped(r)
        if outcome is None:
            return None
        self._step = None
        self._note(t, f"object {self._object} from platform slot {self._slot}: {outcome.message}")
        if outcome.state == "failed":  # no arm motion: the object is still in its slot
            self.unstage_failures[self._slot] = self.unstage_failures.get(self._slot, 0) + 1
            self._object = None
            return None
        del self.staged[self._slot]
        if outcome.state == "held":
            # The phase ends when the drive does (a new phase stops the base).
            self._step, self._then = self._then, None
            return None if self._step is not None else "unstaged"
        self._give_up(self._object, "not in its platform slot when unstaged")
        return None

    # -- carry ----------------------------------------------------------------------------

    def carry(self, t, r, tools, mission):
        if self._at_place:  # the unstage's drive got there
            self._at_place = False
            return "at_place"
        drive = self._drive_to_place(t, r, tools, mission)
        if drive == "arrived":
            return "at_place"
        return "unreachable" if drive == "stuck" else None

    def _drive_to_place(self, t, r, tools, mission):
        """Steps the drive to where the object in hand goes next (the next spot of the place
        plan, or back on the source table when none is left): "arrived", None on the way, or
        "stuck" (`failure` says why) when not even the way back is open."""
        if self._step is None:
            self._step = self._next_place(t, r, tools, mission)
            if self._step is None:
                return "stuck"
        status = self._drive(r)
        if status == "arrived":
            self._step = None
            return "arrived"
        if status == "unreachable":
            self._step = None
            if self._place[2] is None:
                self.failure = f"object {self._object}: the way back to the source table is unreachable: it is still held"
                self._note(t, self.failure)
                return "stuck"
            self._note(t, f"place spot {self._place[2]}: its base pose is unreachable: on to the next")
        return None

    def _next_place(self, t, r, tools, mission):
        """The Drive to where the object in hand goes next; None if nowhere (`failure` says why)."""
        s = tools.settings
        target = self.tables[self.target]
        if self._spots is None:
            count = len(self.objects)
            if s.tables == "all" and self.packed_models == 0:
                count = max(count, s.min_place_spots_all)
            self._spots = place_plan(r.grid, passable_floor(r.grid), target.center_xy, count,
                                     s.staging_m, s.min_clearance_m, s.place)
            self._note(t, f"target table: {len(self._spots)} place spots with a clear base pose")
        while self._next_spot < len(self._spots):
            spot, k = self._spots[self._next_spot], self._next_spot
            self._next_spot += 1
            # The plan was made on the map of the first carry: the cells by a wall near the
            # table may have filled since (house_diagonal, beacons, seed 1: a staging point
            # left the passable floor, and the drive to it circled the table until its
            # timeout), so the docking is checked again on the map as it is now.
            staging = docking(r.grid, passable_floor(r.grid), spot.base, target.center_xy, s.staging_m,
                              s.min_clearance_m, Surroundings.beside(r.grid, target.center_xy))
            if staging is None:
                self._note(t, f"place spot {k}: no clear docking move to its base pose on the map now: on to the next")
                continue
            self._place = (spot.spot_xy, spot.approach_yaw_rad, k)
            return self._go(mission, spot.base, staging)
        if self._place is not None and self._place[2] is None:
            return None  # the way back was tried already
        # No spot left: back where it was picked from, approached from a clear side.
        obj, table = self.objects[self._object], self.tables[self.source]
        docked = docked_pose(r.grid, passable_floor(r.grid), table.center_xy, obj.center_xyz[:2],
                             grasp_approaches(obj, table.center_xy), s.staging_m, s.min_clearance_m)
        if docked is None:
            self.failure = (f"object {self._object}: no place spot left on the target table and no clear base pose "
                            f"to put it back on the source table: it is still held")
            self._note(t, self.failure)
            return None
        base, staging = docked
        arm = base_placement.BasePose(*(float(v) for v in base)).arm_base_xy()
        yaw = math.atan2(obj.center_xyz[1] - arm[1], obj.center_xyz[0] - arm[0])
        self._note(t, f"no place spot left on the target table: object {self._object} goes back where it was "
                      f"on the source table")
        self._place = (np.array(obj.center_xyz[:2], dtype=float), yaw, None)
        return self._go(mission, base, staging)

    # -- place ----------------------------------------------------------------------------

    def place(self, t, r, tools, mission):
        obj = self.objects[self._object]
        if isinstance(self._step, Drive) or (self._step is None and self._place is None):
            # After a place the arm could not make: on to the next spot (or back).
            drive = self._drive_to_place(t, r, tools, mission)
            if drive == "stuck":
                return "unreachable"
            if drive != "arrived":
                return None
        if self._step is None:
            spot, yaw, _ = self._place
            centre = (spot[0], spot[1], TABLE_HEIGHT_M + obj.height_m / 2)
            self._step = Grasp(mission.grasp("place", base_pose=r.pose, target_xyz=centre, approach_yaw_rad=yaw,
                                           table_top_z_m=TABLE_HEIGHT_M))
        outcome = self._grasped(r)
        if outcome is None:
            return None
        self._step = None
        where = "back on the source table" if self._place[2] is None else f"at place spot {self._place[2]}"
        if outcome.state != "placed":
            # No arm motion was made: the object is still held, the arm in the carry pose.
            self._note(t, f"object {self._object}: no place {where}: {outcome.message}")
            if self._place[2] is None:
                self.failure = f"object {self._object} could not be put back: {outcome.message}: it is still held"
                self._note(t, self.failure)
                return "unreachable"
            self._place = None  # the next tick drives on to the next spot
            return None
        if self._place[2] is None:
            self.put_back.append(self._object)
            self._note(t, f"object {self._object} put back on the source table")
            self._give_up(self._object, "put back on the source table: no place spot left")
        else:
            self.placed += 1
            self._note(t, f"object {self._object} placed ({self.placed} so far)")
            self._give_up(self._object, "placed")
        self.objects[self._object] = None
        self._place = None
        if self.staged:
            return "placed_more"
        if not self.left_on_platform:
            self._to_rest(mission)
        return "placed"

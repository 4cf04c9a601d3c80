"""Running a station: a simulator stepped at the control rate, with resting objects asleep.

Contact between the ten objects and their tables costs most of a plant step, while for most
of a mission no part of the robot is anywhere near them. So, as game physics engines do, an
object that has come to rest with no part of the robot near is put to sleep: its floating
joint is locked (SAP leaves its degrees of freedom out of the problem) and its collision
geometry leaves the contact problem (its proximity role is removed in the scene graph's
context, and given back with its collision filters on waking), until part of the robot comes
near again or an awake object moves close to it. Locking alone left the geometry queries of
its support points in every step. Sleeping is physics bookkeeping on the world side; the
robot's program knows nothing of it.
"""

from __future__ import annotations

import ctypes
import dataclasses as dc
import sys

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, ProximityProperties, Role
from pydrake.systems.analysis import Simulator

from youbot_drake import youbot_model as ym


@dc.dataclass(frozen=True)
class SleepSettings:
    # Any youBot body origin this close (m) to an object wakes it: the arm reaches ~0.5 m.
    wake_distance_m: float = 0.6
    # An awake moving object wakes objects this close to it (m).
    neighbour_distance_m: float = 0.3
    # Objects whose bounding spheres come this close (m) are one island: they push on each
    # other, so they sleep and wake together (one woken alone beside a sleeping neighbour
    # that is out of contact was measured to jump, 80 mm/s, when the neighbour woke).
    island_gap_m: float = 0.01
    rest_speed_m_s: float = 0.005
    rest_angular_speed_rad_s: float = 0.05
    # How long an object must rest before it sleeps (s).
    rest_time_s: float = 0.5


class ObjectSleep:
    """Puts resting objects far from the robot to sleep (locked, out of contact) and wakes them
    when it comes near, an island of touching objects at a time. What it changes lives in the
    plant's and the scene graph's contexts: one ObjectSleep serves one simulation's context."""

    def __init__(self, plant, scene_graph, objects, settings: SleepSettings = SleepSettings()):
        self._plant = plant
        self._scene_graph = scene_graph
        self._source = plant.get_source_id()
        self._settings = settings
        self._objects = [plant.GetBodyByName(o.name) for o in objects]
        self._radius = np.array([np.linalg.norm(o.size_m) / 2 for o in objects])
        youbot = plant.GetModelInstanceByName(ym.MODEL_NAME)
        self._robot = [plant.get_body(i) for i in plant.GetBodyIndices(youbot)]
        # The robot's bodies, then the objects, in the body poses' list.
        self._pose_index = [int(b.index()) for b in self._robot + self._objects]
        self._rest_since = [None] * len(self._objects)
        # What a woken object's geometry gets back: its proximity properties, and the model's
        # collision filters between it and the geometry of other frames (an object's own shape
        # against the furniture: station.rest_objects_on_supports), which leave with the role.
        inspector = scene_graph.model_inspector()
        proximity = inspector.GetAllGeometryIds(Role.kProximity)
        self._geometry = []
        for body in self._objects:
            mine = []
            for g in plant.GetCollisionGeometriesForBody(body):
                frame = inspector.GetFrameId(g)
                filtered = [h for h in proximity if inspector.GetFrameId(h) != frame and inspector.CollisionFiltered(g, h)]
                mine.append((g, ProximityProperties(inspector.GetProximityProperties(g)), filtered))
            self._geometry.append(mine)
        self._out = set()  # the geometry out of contact now

    def asleep(self, plant_context) -> list[bool]:
        return [body.is_locked(plant_context) for body in self._objects]

    def out_of_contact(self, scene_graph_context) -> list[bool]:
        """Whether each object's geometry is out of the contact problem (no proximity role) in
        this context."""
        inspector = self._scene_graph.get_query_output_port().Eval(scene_graph_context).inspector()
        return [all(inspector.GetProximityProperties(g) is None for g, _, _ in mine) for mine in self._geometry]

    def _sleep(self, i, plant_context, scene_graph_context) -> None:
        self._objects[i].Lock(plant_context)
        for g, _, _ in self._geometry[i]:
            self._scene_graph.RemoveRole(scene_graph_context, self._source, g, Role.kProximity)
            self._out.add(g)

    def _wake(self, i, plant_context, scene_graph_context) -> None:
        self._objects[i].Unlock(plant_context)
        for g, properties, _ in self._geometry[i]:
            self._scene_graph.AssignRole(scene_graph_context, self._source, g, properties)
            self._out.discard(g)
        manager = self._scene_graph.collision_filter_manager(scene_graph_context)
        for g, _, filtered in self._geometry[i]:
            partners = [h for h in filtered if h not in self._out]  # a sleeper gets its own back
            if partners:
                manager.Apply(CollisionFilterDeclaration().ExcludeBetween(GeometrySet(g), GeometrySet(partners)))

    def islands(self, where: np.ndarray) -> list[np.ndarray]:
        """The objects (indices) in groups whose bounding spheres are within island_gap_m."""
        gap = np.linalg.norm(where[:, None] - where[None], axis=2) - self._radius[:, None] - self._radius[None]
        # Who reaches whom through touching neighbours: square the adjacency until it settles.
        reach = (gap < self._settings.island_gap_m) | np.eye(len(where), dtype=bool)
        if reach.sum() == len(where):  # no two touch (most tables): each its own island
            return [np.array([i]) for i in range(len(where))]
        for _ in range(len(where)):
            wider = (reach.astype(np.int32) @ reach.astype(np.int32)) > 0
            if np.array_equal(wider, reach):
                break
            reach = wider
        label = reach.argmax(axis=1)  # each object's island by its first member
        return [np.flatnonzero(label == k) for k in np.unique(label)]

    def update(self, plant_context, scene_graph_context) -> None:
        plant, s = self._plant, self._settings
        t = plant_context.get_time()
        poses = plant.get_body_poses_output_port().Eval(plant_context)
        points = np.array([poses[i].translation() for i in self._pose_index])
        robot, where = points[:len(self._robot)], points[len(self._robot):]
        locked = np.array(self.asleep(plant_context))
        moving = np.zeros(len(self._objects), dtype=bool)
        for i, body in enumerate(self._objects):
            if locked[i]:
                continue
            v = plant.EvalBodySpatialVelocityInWorld(plant_context, body)
            moving[i] = (np.linalg.norm(v.translational()) >= s.rest_speed_m_s
                         or np.linalg.norm(v.rotational()) >= s.rest_angular_speed_rad_s)
            if moving[i]:
                self._rest_since[i] = None
            elif self._rest_since[i] is None:
                self._rest_since[i] = t
        robot_near = np.min(np.linalg.norm(where[:, None] - robot[None], axis=2), axis=1) < s.wake_distance_m
        mover_near = np.zeros(len(self._objects), dtype=bool)
        if moving.any():
            gap = np.linalg.norm(where[:, None] - where[moving][None], axis=2)
            mover_near = np.min(gap, axis=1) < s.neighbour_distance_m
        if locked.all() and not (robot_near | mover_near).any():
            return  # all asleep, nothing near: most of a run
        for island in self.islands(where):
            if (robot_near[island] | mover_near[island]).any():
                for i in island[locked[island]]:
                    self._wake(i, plant_context, scene_graph_context)
                    self._rest_since[i] = t
            elif all(locked[i] or (self._rest_since[i] is not None and t - self._rest_since[i] >= s.rest_time_s)
                     for i in island):
                for i in island[~locked[island]]:
                    self._sleep(i, plant_context, scene_graph_context)


# glibc's malloc gives a freed block of more than its mmap threshold (128 kB at first, then as
# big as the largest freed so far) back to the kernel, and the heap's free top beyond 128 kB,
# and the next block is fresh zeroed pages: every control tick frees and allocates arrays of
# a few hundred kB (the grid's copies, the costmap, the planner's searches). Measured on a
# GPS exploration of house_2022: 410 000 page faults and 0.65-0.9 s of system time, against
# 58 000 and 0.26-0.33 s with freed memory kept for reuse (these settings: mmap above 64 MB
# only, trim a free top above 256 MB, grow the heap 16 MB at a time).
_MALLOPT = ((-3, 64 << 20), (-1, 256 << 20), (-2, 16 << 20))  # M_MMAP_THRESHOLD, M_TRIM_THRESHOLD, M_TOP_PAD


def keep_freed_memory() -> None:
    """Sets glibc's malloc to keep freed memory in the process (see _MALLOPT); nothing elsewhere."""
    if not sys.platform.startswith("linux"):
        return
    mallopt = getattr(ctypes.CDLL(None), "mallopt", None)
    if mallopt is not None:
        for option, value in _MALLOPT:
            mallopt(option, value)


class StationSimulation:
    """A simulator for a diagram holding the station, stepped one control period at a time.

    `advance_to(t)` runs in steps of the scenario's control period; between steps it lets
    resting objects sleep (unless `sleep_objects=False`, for the purest physics) and calls
    `on_step(self)` if given, e.g. to fix inputs or print progress. Making one sets the
    process's malloc to keep freed memory (keep_freed_memory).
    """

    def __init__(self, diagram, station, scenario, sleep_objects: bool = True):
        keep_freed_memory()
        self.diagram = diagram
        self.station = station
        self.scenario = scenario
        self.plant = station.GetSubsystemByName("plant")
        self.scene_graph = station.GetSubsystemByName("scene_graph")
        self.simulator = Simulator(diagram)
        self.context = self.simulator.get_mutable_context()
        self.station_context = station.GetMyMutableContextFromRoot(self.context)
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self.scene_graph_context = self.scene_graph.GetMyMutableContextFromRoot(self.context)
        objects = scenario.house.objects
        self.sleep = ObjectSleep(self.plant, self.scene_graph, objects) if (sleep_objects and objects) else None
        self.simulator.Initialize()

    @property
    def time(self) -> float:
        return self.context.get_time()

    def advance_to(self, t_end: float, on_step=None) -> None:
        period = self.scenario.control_period_s
        while self.time < t_end - 1e-9:
            if on_step is not None:
                on_step(self)
            step_end = min(t_end, (np.floor(self.time / period + 1e-9) + 1) * period)
            self.simulator.AdvanceTo(step_end)
            if self.sleep is not None:
                self.sleep.update(self.plant_context, self.scene_graph_context)

"""Running a station: a simulator stepped at the control rate, with resting objects asleep.

Contact between the ten objects and their tables costs most of a plant step (measured on
house_2022: 5x real time with them, 16x with them locked), while for most of a mission no
part of the robot is anywhere near them. So, as game physics engines do, an object that has
come to rest with no part of the robot near is put to sleep: its floating joint is locked
(SAP then leaves it out of the problem) until part of the robot comes near again or an
awake object moves close to it. Sleeping is physics bookkeeping on the world side; the
robot's program knows nothing of it.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.systems.analysis import Simulator

from youbot_drake import youbot_model as ym


@dc.dataclass(frozen=True)
class SleepSettings:
    # Any youBot body origin this close (m) to an object wakes it: the arm reaches ~0.5 m.
    wake_distance_m: float = 0.6
    # An awake moving object wakes objects this close to it (m).
    neighbour_distance_m: float = 0.3
    rest_speed_m_s: float = 0.005
    rest_angular_speed_rad_s: float = 0.05
    # How long an object must rest before it sleeps (s).
    rest_time_s: float = 0.5


class ObjectSleep:
    """Locks resting objects far from the robot and unlocks them when it comes near."""

    def __init__(self, plant, object_names, settings: SleepSettings = SleepSettings()):
        self._plant = plant
        self._settings = settings
        self._objects = [plant.GetBodyByName(name) for name in object_names]
        youbot = plant.GetModelInstanceByName(ym.MODEL_NAME)
        self._robot = [plant.get_body(i) for i in plant.GetBodyIndices(youbot)]
        self._rest_since = [None] * len(self._objects)

    def asleep(self, plant_context) -> list[bool]:
        return [body.is_locked(plant_context) for body in self._objects]

    def update(self, plant_context) -> None:
        plant, s = self._plant, self._settings
        t = plant_context.get_time()
        robot = np.array([plant.EvalBodyPoseInWorld(plant_context, b).translation() for b in self._robot])
        where = np.array([plant.EvalBodyPoseInWorld(plant_context, b).translation() for b in self._objects])
        moving = []
        for i, body in enumerate(self._objects):
            if body.is_locked(plant_context):
                continue
            v = plant.EvalBodySpatialVelocityInWorld(plant_context, body)
            resting = (np.linalg.norm(v.translational()) < s.rest_speed_m_s
                       and np.linalg.norm(v.rotational()) < s.rest_angular_speed_rad_s)
            if not resting:
                moving.append(where[i])
                self._rest_since[i] = None
            elif self._rest_since[i] is None:
                self._rest_since[i] = t
        robot_near = np.min(np.linalg.norm(where[:, None] - robot[None], axis=2), axis=1) < s.wake_distance_m
        if moving:
            mover_near = np.min(np.linalg.norm(where[:, None] - np.array(moving)[None], axis=2), axis=1)
            mover_near = mover_near < s.neighbour_distance_m
        else:
            mover_near = np.zeros(len(self._objects), dtype=bool)
        for i, body in enumerate(self._objects):
            if body.is_locked(plant_context):
                if robot_near[i] or mover_near[i]:
                    body.Unlock(plant_context)
                    self._rest_since[i] = t
            elif (not robot_near[i] and self._rest_since[i] is not None
                  and t - self._rest_since[i] >= s.rest_time_s):
                body.Lock(plant_context)


class StationSimulation:
    """A simulator for a diagram holding the station, stepped one control period at a time.

    `advance_to(t)` runs in steps of the scenario's control period; between steps it lets
    resting objects sleep (unless `sleep_objects=False`, for the purest physics) and calls
    `on_step(self)` if given, e.g. to fix inputs or print progress.
    """

    def __init__(self, diagram, station, scenario, sleep_objects: bool = True):
        self.diagram = diagram
        self.station = station
        self.scenario = scenario
        self.plant = station.GetSubsystemByName("plant")
        self.simulator = Simulator(diagram)
        self.context = self.simulator.get_mutable_context()
        self.station_context = station.GetMyMutableContextFromRoot(self.context)
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        names = [o.name for o in scenario.house.objects]
        self.sleep = ObjectSleep(self.plant, names) if (sleep_objects and names) else None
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
                self.sleep.update(self.plant_context)

"""What a second thread can take from a run: measured (docs/speed.md, "The second core").

    python -m benchmarks.second_core [--runs 3] [--duration 40] [--localization gps] [--mission]
                                     [--out out/bench]

1. `gil`: a plant of 30 boxes on a floor (C++ systems only) stepped 1 s at 1 ms alone, then
   beside a Python thread that counts; then the same with one Python LeafSystem added (an
   update every 50 ms). Simulator.AdvanceTo(interruptible=False) lets the other thread run,
   but pydrake's LeafSystem takes Python's GIL at every step of the simulator (its
   DoGetWitnessFunctions trampoline), so with a Python system in the diagram each step
   waits for the other thread's Python (up to sys.getswitchinterval(), 5 ms).
2. `core`: house_2022's plant and scene graph alone (no Python system: the youBot's desired
   state fixed, standing at its start, the objects asleep) stepped 20 s alone, then beside a
   GPS exploration of 90 s on a thread (from 4 s after its start: its station is built): what
   the two cores' shared hardware costs each.
3. `lockstep`: house_2022's run (`explore`, or the whole mission with --mission) for
   --duration simulated seconds three ways, alternated: as one Diagram (as every run is); as
   two simulators, the station and the autonomy, in lockstep a control period at a time; and
   the same with the station's steps after its sensors' samples on a thread while the
   autonomy's ticks run. What the autonomy works out in a period reaches the driver at the
   next period's start (ticks.py), so the two can overlap without changing the run: the
   three end with the same true pose, to the bit, or the benchmark fails.
"""

import argparse
import functools
import statistics
import sys
import threading
import time
from pathlib import Path

import numpy as np
from pydrake.geometry import Box
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from youbot_drake import ticks
from youbot_drake.autonomy.diagram import (BEACON_RANGE_M, LOCALIZATION_MILESTONE, check_wiring, connect_autonomy,
                                           make_autonomy)
from youbot_drake.autonomy.mission.manipulate import ManipulationSettings
from youbot_drake.runs.explore import ExploreOptions, run_exploration
from youbot_drake.station.scenario import load_scenario
from youbot_drake.station.simulation import ObjectSleep, StationSimulation
from youbot_drake.station.station import add_plant, make_station

from benchmarks.report import write_report


class _Tick(LeafSystem):
    """A Python system that does next to nothing: one number updated every 50 ms."""

    def __init__(self):
        super().__init__()
        state = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(0.05, 0.0, self._update)
        self.DeclareStateOutputPort("t", state)

    def _update(self, context, discrete_state):
        discrete_state.get_mutable_vector(0).SetAtIndex(0, context.get_time())


def _boxes(python_system: bool) -> Simulator:
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.001)
    friction = CoulombFriction(0.5, 0.5)
    for i in range(30):
        body = plant.AddRigidBody(f"box{i}", SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1))
        plant.RegisterCollisionGeometry(body, RigidTransform(), Box(0.1, 0.1, 0.1), f"box{i}", friction)
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform([0, 0, -0.5]), Box(10, 10, 1), "floor", friction)
    plant.Finalize()
    if python_system:
        builder.AddSystem(_Tick())
    sim = Simulator(builder.Build())
    context = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    for i in range(30):
        plant.SetFreeBodyPose(context, plant.GetBodyByName(f"box{i}"), RigidTransform([0.3 * (i % 6), 0.3 * (i // 6), 0.05]))
    sim.Initialize()
    return sim


def gil() -> dict:
    """Wall time (s) of 1 s of the boxes' steps, alone and beside a counting Python thread."""
    out = {}
    for python_system in (False, True):
        sim = _boxes(python_system)
        start = time.perf_counter()
        sim.AdvanceTo(1.0, interruptible=False)
        alone = time.perf_counter() - start
        stop = threading.Event()

        def count():
            n = 0
            while not stop.is_set():
                n += 1

        counter = threading.Thread(target=count)
        counter.start()
        start = time.perf_counter()
        sim.AdvanceTo(2.0, interruptible=False)
        beside = time.perf_counter() - start
        stop.set()
        counter.join()
        name = "with one Python system" if python_system else "C++ systems only"
        out[name] = {"alone_s": alone, "beside_a_python_thread_s": beside}
        print(f"  {name}: 1 s of steps in {alone:.3f} s alone, {beside:.3f} s beside a Python thread", flush=True)
    return out


def core(out_dir) -> dict:
    """ms a step of house_2022's plant and scene graph alone, then beside an exploration."""
    scenario = load_scenario("house_2022")
    builder = DiagramBuilder()
    plant, scene_graph, youbot = add_plant(builder, scenario)
    sim = Simulator(builder.Build())
    context = sim.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    scene_graph_context = scene_graph.GetMyMutableContextFromRoot(context)
    # Standing where it starts: its actuated joints held where they are, at rest.
    joints = [plant.get_joint_actuator(a).joint() for a in plant.GetJointActuatorIndices(youbot)]
    held = [joint.GetOnePosition(plant_context) for joint in joints]
    plant.get_desired_state_input_port(youbot).FixValue(plant_context, np.concatenate([held, np.zeros(len(joints))]))
    sleep = ObjectSleep(plant, scene_graph, scenario.house.objects)
    sim.Initialize()
    for _ in range(60):  # 3 s: the objects settle and sleep
        sim.AdvanceTo(context.get_time() + scenario.control_period_s, interruptible=False)
        sleep.update(plant_context, scene_graph_context)
    steps = round(20.0 / scenario.plant_config.time_step)

    def ms_a_step():
        start = time.perf_counter()
        sim.AdvanceTo(context.get_time() + 20.0, interruptible=False)
        return (time.perf_counter() - start) / steps * 1e3

    alone = ms_a_step()
    done = {}
    explore = threading.Thread(target=lambda: done.update(run_exploration(
        load_scenario("house_2022"), out_dir, ExploreOptions(localization="gps", max_sim_time_s=90.0, quiet=True))))
    explore.start()
    time.sleep(4.0)  # the station is built, the exploration under way
    beside = ms_a_step()
    explore.join()
    print(f"  the plant alone: {alone:.3f} ms a step; beside a GPS exploration on a thread {beside:.3f} ms "
          f"(the exploration: 90 s in {done['wall_time_s']:.1f} s)", flush=True)
    return {"alone_ms_a_step": alone, "beside_an_exploration_ms_a_step": beside,
            "exploration_wall_s": done["wall_time_s"]}


def _scenario(localization: str):
    scenario = load_scenario("house_2022")
    scenario.seed = 0
    scenario.sensors.beacons.max_range_m = BEACON_RANGE_M[localization]
    return scenario


def _autonomy(scenario, localization: str, mission: bool):
    camera = scenario.sensors.camera
    return make_autonomy(localization, scenario.control_period_s, seed=0, num_beacons=len(scenario.house.beacons),
                         manipulation=ManipulationSettings() if mission else None,
                         num_camera_points=camera.depth_width_px * camera.depth_height_px)


def one_diagram(localization: str, mission: bool, duration_s: float):
    """The run as runs/explore.py steps it: one Diagram, the contact results read each period."""
    scenario = _scenario(localization)
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario))
    autonomy = builder.AddSystem(_autonomy(scenario, localization, mission))
    connect_autonomy(builder, station, autonomy, LOCALIZATION_MILESTONE[localization], manipulation=mission)
    sim = StationSimulation(builder.Build(), station, scenario)
    contacts = station.GetOutputPort("ground_truth.contact_results")
    start = time.perf_counter()
    sim.advance_to(duration_s, lambda s: contacts.Eval(s.station_context))
    wall = time.perf_counter() - start
    return wall, station.GetOutputPort("ground_truth.youbot_pose").Eval(sim.station_context).copy()


def _fixer(port, context, value):
    """Fixes `port` in `context` to `value`; returns a setter for the next values."""
    fixed = port.FixValue(context, value)
    if isinstance(value, np.ndarray):
        return lambda v: fixed.GetMutableData().get_mutable_value().SetFromVector(v)
    return lambda v: fixed.GetMutableData().set_value(v)


class _Stepper:
    """A thread that advances `simulator` to the time given to `start` (its GIL released but
    for pydrake's calls into the Python systems); `join` waits for it and raises what it raised."""

    def __init__(self, simulator):
        self._simulator = simulator
        self._go, self._done = threading.Event(), threading.Event()
        self._until, self._error = None, None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while True:
            self._go.wait()
            self._go.clear()
            if self._until is None:
                return
            try:
                self._simulator.AdvanceTo(self._until, interruptible=False)
            except BaseException as error:  # raised again by join, in the caller's thread
                self._error = error
            self._done.set()

    def start(self, until: float) -> None:
        self._until = until
        self._go.set()

    def join(self) -> None:
        self._done.wait()
        self._done.clear()
        if self._error is not None:
            raise self._error

    def close(self) -> None:
        self._until = None
        self._go.set()
        self._thread.join()


def lockstep(localization: str, mission: bool, duration_s: float, threaded: bool):
    """The station and the autonomy as two simulators, a control period at a time: the
    station up to its sensors' samples, their readings into the autonomy's inputs, then the
    station's remaining steps of the period (on a thread if `threaded`) and the autonomy's
    ticks, then the autonomy's commands into the station's inputs for the next period."""
    scenario = _scenario(localization)
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario))
    for i in range(station.num_input_ports()):
        builder.ExportInput(station.get_input_port(i), station.get_input_port(i).get_name())
    world_diagram = builder.Build()
    autonomy = _autonomy(scenario, localization, mission)
    check_wiring(autonomy, LOCALIZATION_MILESTONE[localization], manipulation=mission)
    world = StationSimulation(world_diagram, station, scenario)
    robot = Simulator(autonomy)
    robot_context = robot.get_mutable_context()
    readings = []
    for i in range(autonomy.num_input_ports()):
        port = autonomy.get_input_port(i)
        source = station.GetOutputPort(port.get_name())
        readings.append((source, _fixer(port, robot_context, source.Eval(world.station_context))))
    commands = []
    for i in range(autonomy.num_output_ports()):
        port = autonomy.get_output_port(i)
        if world_diagram.HasInputPort(port.get_name()):
            target = world_diagram.GetInputPort(port.get_name())
            commands.append((port, _fixer(target, world.context, port.Eval(robot_context))))
    robot.Initialize()
    contacts = station.GetOutputPort("ground_truth.contact_results")
    period = scenario.control_period_s
    steps = _Stepper(world.simulator) if threaded else None
    start = time.perf_counter()
    k = 0
    try:
        while k * period < duration_s - 1e-9:
            contacts.Eval(world.station_context)
            world.simulator.AdvanceTo(k * period + (ticks.SENSORS_S + ticks.ESTIMATOR_S) / 2)
            for source, fix in readings:
                fix(source.Eval(world.station_context))
            k += 1
            if threaded:
                steps.start(k * period)
                robot.AdvanceTo(k * period)
                steps.join()
            else:
                world.simulator.AdvanceTo(k * period)
                robot.AdvanceTo(k * period)
            for port, fix in commands:
                fix(port.Eval(robot_context))
            if world.sleep is not None:
                world.sleep.update(world.plant_context, world.scene_graph_context)
    finally:
        if steps is not None:
            steps.close()
    wall = time.perf_counter() - start
    return wall, station.GetOutputPort("ground_truth.youbot_pose").Eval(world.station_context).copy()


WAYS = {
    "one Diagram": one_diagram,
    "two simulators in lockstep": functools.partial(lockstep, threaded=False),
    "the same, the station's steps on a thread": functools.partial(lockstep, threaded=True),
}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--duration", type=float, default=40.0, help="simulated seconds of each run")
    parser.add_argument("--localization", default="gps", choices=sorted(LOCALIZATION_MILESTONE))
    parser.add_argument("--mission", action="store_true", help="the whole mission's autonomy (`run`), not `explore`'s")
    parser.add_argument("--switch-interval", type=float, help="sys.setswitchinterval (s) for the runs")
    parser.add_argument("--out", default="out/bench")
    args = parser.parse_args(argv)
    if args.switch_interval:
        sys.setswitchinterval(args.switch_interval)
    print("the plant's steps beside a Python thread:", flush=True)
    report = {"gil": gil(), "switch_interval_s": sys.getswitchinterval()}
    print("the plant without Python systems beside a run:", flush=True)
    report["core"] = core(Path(args.out) / "second_core_explore")
    walls, poses = {name: [] for name in WAYS}, {}
    for r in range(args.runs):
        for name, way in WAYS.items():
            wall, pose = way(args.localization, args.mission, args.duration)
            walls[name].append(wall)
            poses[name] = pose
            print(f"  run {r + 1}, {name}: {args.duration:g} s simulated in {wall:.2f} s", flush=True)
    same = all(np.array_equal(pose, poses["one Diagram"]) for pose in poses.values())
    report["lockstep"] = {
        "localization": args.localization, "mission": args.mission, "duration_s": args.duration,
        "same_run": same, "walls_s": walls,
        "median_wall_s": {name: statistics.median(w) for name, w in walls.items()},
    }
    for name, w in walls.items():
        print(f"{name}: median {statistics.median(w):.2f} s ({args.duration / statistics.median(w):.2f}x real time)")
    print("the three runs end at the same true pose, to the bit" if same else f"the runs differ: {poses}")
    write_report(args.out, "second_core", report)
    if not same:
        raise SystemExit(1)


if __name__ == "__main__":
    main()

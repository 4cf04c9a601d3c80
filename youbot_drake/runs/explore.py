"""A run: the station, the robot's program and the evaluator in one diagram.

`run_exploration(...)` builds them, steps the simulation with progress reports until the
mission says it is over (or the time limit), scores the map against the scenario's true map
and writes the run's outputs: metrics.json, map.png (the map with the driven path),
map.pgm + map.yaml (ROS map_server format) and, if asked, a Meshcat replay. Files are
written into a scratch folder first and moved into place at the end, so a failed run leaves
nothing half-written. metrics.json is strict JSON: a figure that is not a finite number (a
pose error never measured, a realtime factor of a 0 s run) is written as null.

With `manipulate` it is the whole mission (exploration, then the tables and the objects):
the metrics then also score where the objects ended (evaluation/objects.py), and
tables.png shows the tables found on the map and the objects the camera saw. With
`initial_grid` (a saved map) the robot starts from that map: exploring it finds nothing
left to explore, and the mission goes straight on to the tables.
"""

import dataclasses as dc
import math
import time
from pathlib import Path

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.diagram import (BEACON_RANGE_M, LOCALIZATION_MILESTONE, START_FRAME_MODES, connect_autonomy,
                                           make_autonomy)
from youbot_drake.autonomy.estimation.slam import SLAM_GRID_SIZE_M
from youbot_drake.autonomy.planning import plan_worker
from youbot_drake.autonomy.planning.explore import ExploreSettings
from youbot_drake.autonomy.planning.planner import PlannerSettings
from youbot_drake.evaluation.objects import manipulation_score, mission_record, object_outcomes
from youbot_drake.evaluation.true_map import map_quality, true_map
from youbot_drake.outputs import staged_folder, write_metrics
from youbot_drake.planar import compose, to_world, wrap_angle
from youbot_drake.station.scenario import Scenario
from youbot_drake.station.simulation import StationSimulation
from youbot_drake.station.station import make_station


MISSION_FRAME_S = 0.1


@dc.dataclass
class ExploreOptions:
    localization: str = "gps"
    seed: int = 0
    max_sim_time_s: float = 600.0
    progress_every_s: float = 10.0
    record: str | None = None
    meshcat: object = None  # a Meshcat to show the run live (or to record)
    # With a Meshcat: what the robot thinks (map, estimate, particles, path, ...) drawn beside
    # the world (overlays.py).
    overlays: bool = True
    # With a Meshcat: a pause/resume button and a real-time-rate slider (visualization.py).
    interactive: bool = False
    quiet: bool = False
    # The whole mission: after exploring, move the source table's objects to the target table
    # (True, or the mission.manipulate.ManipulationSettings to do it with).
    manipulate: object = False
    # A map to start from (an OccupancyGrid, e.g. OccupancyGrid.from_ros_map of a saved map).
    initial_grid: object = None
    # Exploration's plans on the second core, taken this long (s) after they are asked for
    # (ExploreSettings.plan_latency_s; 0: in the planner's tick).
    plan_latency_s: float = 0.0


class RobotWallContacts:
    """Counts the episodes in which the robot touches the house's walls or tables."""

    def __init__(self, plant, inspector):
        self._plant = plant
        self._inspector = inspector
        self._robot = set(plant.GetBodyIndices(plant.GetModelInstanceByName(ym.MODEL_NAME)))
        self._house = set(plant.GetBodyIndices(plant.GetModelInstanceByName("house")))
        self.episodes = 0
        self.starts: list[float] = []  # when each episode began (s)
        self._touching = False

    def _body(self, geometry_id):
        return self._plant.GetBodyFromFrameId(self._inspector.GetFrameId(geometry_id)).index()

    def update(self, contact_results, t: float) -> None:
        pairs = [{info.bodyA_index(), info.bodyB_index()}
                 for info in map(contact_results.point_pair_contact_info, range(contact_results.num_point_pair_contacts()))]
        for i in range(contact_results.num_hydroelastic_contacts()):
            surface = contact_results.hydroelastic_contact_info(i).contact_surface()
            pairs.append({self._body(surface.id_M()), self._body(surface.id_N())})
        touching = any(pair & self._robot and pair & self._house for pair in pairs)
        if touching and not self._touching:
            self.episodes += 1
            self.starts.append(t)
        self._touching = touching


def run_exploration(scenario: Scenario, out: Path, options: ExploreOptions) -> dict:
    if options.plan_latency_s > 0:
        plan_worker.shared()  # started first: it imports its modules while the station is built
    milestone = LOCALIZATION_MILESTONE[options.localization]
    scenario.seed = options.seed
    scenario.sensors.beacons.max_range_m = BEACON_RANGE_M[options.localization]
    # The robot's map frame in the world: the house's (the world's own) or, in SLAM, the
    # robot's start pose, which the evaluator knows and the robot never reads. The truth is
    # laid out in that frame, cell for cell with the robot's map, and the estimates are taken
    # through it into the world.
    map_frame = None
    if options.localization in START_FRAME_MODES:
        map_frame = np.array([*scenario.robot_start.xy_m, math.radians(scenario.robot_start.yaw_deg)])
    start = options.initial_grid
    if start is not None:
        truth = true_map(scenario, start.center_xy, start.settings.size_m, start.resolution_m, frame=map_frame)
    elif map_frame is not None:
        truth = true_map(scenario, (0.0, 0.0), SLAM_GRID_SIZE_M, frame=map_frame)
    else:
        truth = true_map(scenario)
    builder = DiagramBuilder()
    # A whole mission's replay at 20 frames a second would weigh about 50 MB: 10 are plenty.
    station = builder.AddSystem(make_station(scenario, options.meshcat,
                                             meshcat_period_s=MISSION_FRAME_S if options.manipulate else None))
    camera = scenario.sensors.camera
    planner = PlannerSettings(explore=ExploreSettings(plan_latency_s=options.plan_latency_s))
    autonomy = builder.AddSystem(make_autonomy(options.localization, scenario.control_period_s, seed=options.seed,
                                                planner=planner,
                                                num_beacons=len(scenario.house.beacons),
                                                manipulation=options.manipulate,
                                                num_camera_points=camera.depth_width_px * camera.depth_height_px,
                                                initial_grid=options.initial_grid))
    connect_autonomy(builder, station, autonomy, milestone, manipulation=bool(options.manipulate))
    if options.meshcat is not None and options.overlays:
        from youbot_drake.overlays import add_overlays

        add_overlays(builder, options.meshcat, station, autonomy, recording=bool(options.record), map_in_world=map_frame)
    period = scenario.control_period_s
    true_log = builder.AddSystem(VectorLogSink(3, publish_period=period))
    estimate_log = builder.AddSystem(VectorLogSink(3, publish_period=period))
    builder.Connect(station.GetOutputPort("ground_truth.youbot_pose"), true_log.get_input_port())
    builder.Connect(autonomy.GetOutputPort("estimate.pose"), estimate_log.get_input_port())
    trilateration_log = None
    if autonomy.HasOutputPort("estimate.trilateration"):
        trilateration_log = builder.AddSystem(VectorLogSink(2, publish_period=period))
        builder.Connect(autonomy.GetOutputPort("estimate.trilateration"), trilateration_log.get_input_port())
    tick_logs = []  # each stage's wall time per tick (estimator, mapper, mission, planner, grasp controller)
    for port in (autonomy.get_output_port(i) for i in range(autonomy.num_output_ports())):
        if port.get_name().endswith(".tick_seconds"):
            tick_logs.append(builder.AddSystem(VectorLogSink(1, publish_period=period)))
            builder.Connect(port, tick_logs[-1].get_input_port())
    sim = StationSimulation(builder.Build(), station, scenario)
    replay = None
    if options.record:
        from youbot_drake.visualization import Replay

        replay = Replay(station, options.meshcat)
    mission_system = autonomy.GetSubsystemByName("mission")
    mission_context = mission_system.GetMyContextFromRoot(sim.context)
    planner_system = autonomy.GetSubsystemByName("planner")
    planner_context = planner_system.GetMyContextFromRoot(sim.context)
    autonomy_context = autonomy.GetMyContextFromRoot(sim.context)
    contacts = RobotWallContacts(sim.plant, station.GetSubsystemByName("scene_graph").model_inspector())
    objects_start = {o.name: sim.plant.GetBodyByName(o.name).EvalPoseInWorld(sim.plant_context)
                     for o in scenario.house.objects}
    contact_port = station.GetOutputPort("ground_truth.contact_results")

    def grid():
        return autonomy.GetOutputPort("map.grid").Eval(autonomy_context)

    controls = None
    if options.meshcat is not None and options.interactive:
        from youbot_drake.visualization import InteractiveControls, Panel

        controls = InteractiveControls(Panel(options.meshcat))

    def on_step(sim):
        contacts.update(contact_port.Eval(sim.station_context), sim.time)
        if controls is not None:
            controls.on_step(sim)

    wall_start = time.perf_counter()
    next_report = options.progress_every_s
    while sim.time < options.max_sim_time_s - 1e-9:
        sim.advance_to(min(sim.time + 1.0, options.max_sim_time_s), on_step)
        mission = mission_system.mission(mission_context)
        if not options.quiet and (sim.time >= next_report - 1e-9 or mission.finished):
            next_report += options.progress_every_s
            g = grid()
            quality = map_quality(truth, g.free(), g.occupied())
            placed = f"  placed {mission.manipulation.placed}" if options.manipulate else ""
            print(f"  t {sim.time:6.1f} s  {mission.phase:20s} coverage {quality['coverage']:.3f}{placed}  "
                  f"{sim.time / (time.perf_counter() - wall_start):5.1f}x real time", flush=True)
        if mission.finished:
            break
    wall = time.perf_counter() - wall_start
    if controls is not None:
        controls.close()

    mission = mission_system.mission(mission_context)
    explorer = planner_system.navigation(planner_context).explorer
    g = grid()
    true_path = true_log.FindLog(sim.context).data()
    estimated = estimate_log.FindLog(sim.context).data()
    if map_frame is not None:  # from the map frame into the world
        estimated = np.array([compose(map_frame, p) for p in estimated.T]).reshape(-1, 3).T
    # Both logs sample at the start of each control period, the estimator 1 ms after it
    # (ticks.py): the estimate logged at period k + 1 is of the pose logged at period k.
    truth_then = true_path[:, :-1]
    errors = np.linalg.norm(truth_then[:2] - estimated[:2, 1:], axis=0)
    yaw_errors = wrap_angle(estimated[2, 1:] - truth_then[2])
    localization = {"pose_rmse_m": _rms(errors), "pose_p95_m": _p95(errors), "yaw_rmse_deg": math.degrees(_rms(yaw_errors))}
    # Once the localize phase is over (at once with GPS or three beacons; 1.iii starts on a ring).
    localized_at = next((t for t, p in mission.history if p != "localize"), math.inf)
    after = np.arange(errors.size) * period >= localized_at
    localization |= {"localized_at_s": localized_at, "pose_rmse_localized_m": _rms(errors[after]),
                     "pose_max_localized_m": float(np.max(errors[after])) if after.any() else math.nan}
    if trilateration_log is not None:
        tri = trilateration_log.FindLog(sim.context).data()[:, 1:]
        heard = np.all(np.isfinite(tri), axis=0)
        localization["trilateration_rmse_m"] = _rms(np.linalg.norm(tri[:, heard] - truth_then[:2, heard], axis=0))
        localization["trilateration_steps"] = int(heard.sum())
    # A log at the start of period k holds the stages' ticks of period k - 1 (the first: none).
    ticks = sum(log.FindLog(sim.context).data()[0, 1:] for log in tick_logs)
    metrics = {
        "milestone": _manipulation_milestone(options.manipulate) or milestone,
        "navigation_milestone": milestone,
        "localization": options.localization,
        "scenario": scenario.name,
        "seed": options.seed,
        "finished": bool(mission.finished),
        "sim_time_s": sim.time,
        "wall_time_s": wall,
        "realtime_factor": sim.time / wall if wall > 0 else math.inf,
        **map_quality(truth, g.free(), g.occupied()),
        "path_length_m": float(np.sum(np.linalg.norm(np.diff(true_path[:2], axis=1), axis=0))),
        "collisions": contacts.episodes,
        "collision_times_s": contacts.starts,
        "tick_ms_median": float(np.median(ticks) * 1e3),
        "tick_ms_p95": float(np.percentile(ticks, 95) * 1e3),
        **localization,
        # The planner's latest exploration (its frontier plans, and the goals it gave up).
        "plans": explorer.plans if explorer is not None else 0,
        "blacklisted_goals": len(explorer.blacklist) if explorer is not None else 0,
        "phases": [[float(t), p] for t, p in mission.history],
    }
    estimator = autonomy.GetSubsystemByName("estimator")
    if hasattr(estimator, "slam"):
        slam = estimator.slam(estimator.GetMyContextFromRoot(sim.context))
        metrics |= {"loop_closures": slam.loop_closures, "graph_optimizations": slam.optimizations,
                    "keyframes": len(slam.keyframes), "tracking_searches": slam.searches}
    if options.manipulate:
        metrics |= _manipulation_metrics(mission, sim, scenario, objects_start, _both_tables(options.manipulate))
        if map_frame is not None:  # where the robot found its tables, in the world
            metrics["tables_found"] = [[float(v) for v in to_world(map_frame, xy)] for xy in metrics["tables_found"]]
    pose_errors = (np.arange(errors.size) * period, errors, yaw_errors) if map_frame is not None else None
    _write_outputs(out, metrics, g, truth, scenario, true_path, estimated, replay, mission.manipulation,
                   map_frame, pose_errors)
    return metrics


def _both_tables(manipulate) -> bool:
    return getattr(manipulate, "tables", "easy") == "all"


def _manipulation_milestone(manipulate) -> str | None:
    """2.i (the easy table) or 2.ii (both tables) for a whole mission; None for exploring."""
    if not manipulate:
        return None
    return "2.ii" if _both_tables(manipulate) else "2.i"


def _manipulation_metrics(mission, sim, scenario, objects_start, both_tables: bool = False) -> dict:
    m = mission.manipulation
    outcomes = object_outcomes(sim.plant, sim.plant_context, scenario, objects_start)
    return {
        **manipulation_score(outcomes, scenario, ("easy", "hard") if both_tables else "easy"),
        "packed_table_models": m.packed_models,
        **mission_record(m, outcomes, objects_start),
        "grasp_attempts": m.grasp_attempts,
        "objects_placed_believed": m.placed,
        "objects_seen_knocked_over": len(m.knocked_over),
        "failure": m.failure,
        "tables_found": [[float(v) for v in t.center_xy] for t in m.tables],
        "table_roles": {str(i): role for i, role in m.roles.items()},
        "objects_seen": len(m.objects),
        "object_outcomes": outcomes,
        "mission_log": [[t, text] for t, text in m.log],
    }


def _rms(values) -> float:
    values = np.asarray(values)
    values = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan


def _p95(values) -> float:
    values = np.asarray(values)
    values = values[np.isfinite(values)]
    return float(np.percentile(values, 95)) if values.size else math.nan


def _write_outputs(out: Path, metrics, grid, truth, scenario, true_path, estimated, replay, manipulation=None,
                   map_frame=None, pose_errors=None) -> None:
    """Writes the outputs into a scratch folder beside `out`, then moves them in (outputs.py):
    a failure (OutputError for a full disk, say) or a signal leaves nothing half-written.
    With `map_frame` (the map's frame in the world) the map is drawn through it against the true
    walls; `pose_errors` (times, position errors, yaw errors) draws pose_error.png."""
    from youbot_drake.pictures import save_map_picture, save_pose_error_picture, save_tables_picture

    with staged_folder(out) as scratch:
        write_metrics(scratch / "metrics.json", metrics)
        grid.to_ros_map(scratch / "map")
        save_map_picture(grid, scenario, true_path, estimated, scratch / "map.png",
                         title=f"{scenario.name}, {metrics['localization']}: coverage {metrics['coverage']:.3f}",
                         map_frame=map_frame)
        if pose_errors is not None:
            save_pose_error_picture(*pose_errors, scratch / "pose_error.png",
                                    title=f"{scenario.name}, {metrics['localization']}: pose error "
                                          f"(RMSE {metrics['pose_rmse_m'] * 100:.1f} cm, {metrics['yaw_rmse_deg']:.2f} deg)")
        if manipulation is not None:
            save_tables_picture(grid, manipulation, scratch / "tables.png",
                                title=f"{scenario.name}: tables found and objects seen")
        if replay is not None:
            replay.write(scratch / "replay.html")

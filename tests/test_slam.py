"""Milestone 1.iv's SLAM system (estimation/slam.py), its wiring, and the map window it tracks on."""

import dataclasses as dc
import math

import numpy as np
import pytest

from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid


def test_a_window_holds_the_grids_cells_and_hits_where_they_are():
    grid = OccupancyGrid(GridSettings(size_m=4.0, track_hits=True))
    angles = np.linspace(-2.0, 2.0, 200)
    grid.update_scan((0.1, -0.2, 0.3), angles, np.full(200, 1.3), np.ones(200, bool), 5.0)
    part = grid.window((0.6, -0.1), 2.0)
    assert part.shape == (40, 40)
    points = grid.cell_to_world(np.argwhere(grid.occupied()))
    inside = np.all(np.abs(points - np.array(part.lower_left_xy) - 1.0) < 1.0, axis=1)
    assert 0 < inside.sum() < len(points)
    np.testing.assert_allclose(part.cell_to_world(np.argwhere(part.occupied())), points[inside])
    np.testing.assert_allclose(part.hit_points()[part.occupied()], grid.hit_points()[grid.occupied()][inside])
    edge = grid.window((1.9, 1.9), 2.0)  # half of it past the grid's corner: unknown there
    assert edge.logodds[-5:, -5:].max() == 0 and edge.shape == (40, 40)


# --- the estimator through its ports, on a synthetic room (exact scans, drifting odometry) ---

from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402
from pydrake.systems.primitives import PassThrough  # noqa: E402

from tests.test_scan_matching import ANGLES, ROOM, cast  # noqa: E402
from youbot_drake import ticks  # noqa: E402
from youbot_drake.autonomy.diagram import (  # noqa: E402
    ALLOWED_SENSORS, CAMERA, ENCODERS, LIDAR, ODOMETRY, WiringError, check_wiring, make_autonomy)
from youbot_drake.autonomy.estimation.slam import Keyframe, KeyframeMap, SlamPoseEstimator  # noqa: E402
from youbot_drake.autonomy.mapping.mapper import Mapper, MapperSettings  # noqa: E402
from youbot_drake.planar import compose, relative, wrap_angle  # noqa: E402

PERIOD = 0.05


def room_drive(n=240):
    """A drive round the synthetic room (tests/test_scan_matching.py's), starting at the map
    frame's origin: true poses in that frame, at 20 Hz, about 0.15 m/s and turning."""
    t = np.arange(n) * PERIOD
    start = np.array([-1.5, -0.5, 0.0])  # in the room's frame
    path = np.column_stack([-1.5 + 1.2 * np.sin(0.35 * t), -0.5 + 0.8 * (1 - np.cos(0.35 * t)), 0.6 * np.sin(0.2 * t)])
    return start, np.array([relative(start, p) for p in path])


def drifting_odometry(true, yaw_drift_per_step=math.radians(0.15), scale=1.03):
    """Odometry of the true poses: each increment 3 % long and turned a little more."""
    odo = [np.zeros(3)]
    for a, b in zip(true[:-1], true[1:]):
        step = relative(a, b)
        odo.append(compose(odo[-1], np.array([step[0] * scale, step[1] * scale, step[2] + yaw_drift_per_step])))
    return np.array(odo)


def test_the_estimator_holds_the_pose_on_the_lidar_while_odometry_drifts():
    start, true = room_drive()
    odometry = drifting_odometry(true)
    estimator = SlamPoseEstimator(PERIOD)
    simulator = Simulator(estimator)
    context = simulator.get_mutable_context()
    estimator.GetInputPort("hokuyo.angles").FixValue(context, ANGLES)
    errors, drift = [], []
    for k, pose in enumerate(true):
        ranges, hit = cast(ROOM, compose(start, pose))  # the room in its own frame
        estimator.GetInputPort("hokuyo.ranges").FixValue(context, ranges)
        estimator.GetInputPort("hokuyo.hit").FixValue(context, hit.astype(float))
        estimator.GetInputPort("odometry.pose").FixValue(context, odometry[k])
        simulator.AdvanceTo(k * PERIOD + ticks.ESTIMATOR_S + 1e-4)
        estimate = estimator.GetOutputPort("pose").Eval(context)
        errors.append([np.hypot(*(estimate[:2] - pose[:2])), abs(wrap_angle(estimate[2] - pose[2]))])
        drift.append(np.hypot(*(odometry[k][:2] - pose[:2])))
    errors = np.array(errors)
    assert max(drift) > 0.1  # odometry alone would be 10 cm off
    assert errors[:, 0].max() < 0.01 and errors[:, 1].max() < math.radians(0.3)
    slam = estimator.slam(context)
    frames = estimator.GetOutputPort("keyframes").Eval(context)
    assert len(frames.keyframes) == len(slam.keyframes) > 5 and frames.version == 0
    np.testing.assert_array_equal(slam.keyframes[0].pose, np.zeros(3))  # the map frame is the start


def test_the_estimators_outputs_come_from_state_only():
    estimator = SlamPoseEstimator(PERIOD)
    for i in range(estimator.num_input_ports()):
        for j in range(estimator.num_output_ports()):
            assert not estimator.HasDirectFeedthrough(i, j)
    names = {estimator.get_input_port(i).get_name() for i in range(estimator.num_input_ports())}
    assert names == {"odometry.pose", "hokuyo.angles", "hokuyo.ranges", "hokuyo.hit"}


def test_the_mapper_redraws_its_grid_when_the_keyframes_move():
    mapper = Mapper(PERIOD, settings=MapperSettings(), keyframes=True)
    simulator = Simulator(mapper)
    context = simulator.get_mutable_context()
    pose = np.array([0.3, 0.2, 0.4])
    ranges, hit = cast(ROOM, pose)
    for name, value in (("pose", pose), ("covariance", np.diag([1.0, 1.0, 1.0]).ravel()),  # too wide to draw
                        ("hokuyo.ranges", ranges), ("hokuyo.angles", ANGLES), ("hokuyo.hit", hit.astype(float))):
        mapper.GetInputPort(name).FixValue(context, value)

    def frames(version, at):
        return KeyframeMap(version, ANGLES, (Keyframe(at, ranges.astype(np.float32), hit, 0.0),))

    mapper.GetInputPort("keyframes").FixValue(context, frames(0, pose))
    simulator.AdvanceTo(ticks.MAPPER_S + 1e-4)
    assert mapper.GetOutputPort("grid").Eval(context).unknown().all()  # version 0: nothing to redraw
    mapper.GetInputPort("keyframes").FixValue(context, frames(1, pose))
    simulator.AdvanceTo(PERIOD + ticks.MAPPER_S + 1e-4)
    first = mapper.GetOutputPort("grid").Eval(context).occupied().copy()
    assert first.sum() > 100
    moved = pose + np.array([0.5, 0.0, 0.0])
    mapper.GetInputPort("keyframes").FixValue(context, frames(2, moved))
    simulator.AdvanceTo(2 * PERIOD + ticks.MAPPER_S + 1e-4)
    second = mapper.GetOutputPort("grid").Eval(context).occupied()
    # Drawn afresh at the moved pose: the same walls, ten cells east.
    assert second.sum() == pytest.approx(first.sum(), rel=0.1)
    assert np.mean(second[:, 10:] & first[:, :-10]) > 0.9 * np.mean(first)


# --- the wiring ---


def input_names(system):
    return {system.get_input_port(i).get_name() for i in range(system.num_input_ports())}


def test_slam_reads_only_the_lidar_odometry_and_encoders():
    names = input_names(make_autonomy("slam", PERIOD))
    assert names <= {*LIDAR, *ODOMETRY, *ENCODERS} and "odometry.pose" in names and "hokuyo.ranges" in names
    assert ALLOWED_SENSORS["1.iv"] == {*LIDAR, *ODOMETRY, *ENCODERS}
    mission = make_autonomy("slam", PERIOD, manipulation=True)
    check_wiring(mission, "1.iv", manipulation=True)  # and the camera for the mission
    assert "camera.points" in input_names(mission) and input_names(mission) <= {*ALLOWED_SENSORS["1.iv"], *CAMERA}


@pytest.mark.parametrize("name", ["gps.position", "compass.yaw", "beacons.ranges", "beacons.positions",
                                  "ground_truth.youbot_pose"])
def test_the_wiring_refuses_gps_compass_and_beacons_in_1_iv(name):
    builder = DiagramBuilder()
    reader = builder.AddSystem(PassThrough(3))
    builder.ExportInput(reader.get_input_port(), name)
    builder.ExportOutput(reader.get_output_port(), "out")
    with pytest.raises(WiringError, match=f"1.iv does not let the robot read '{name}'"):
        check_wiring(builder.Build(), "1.iv", manipulation=True)


def test_the_1_iv_map_is_drawn_with_the_surface_margin_and_the_others_without():
    from youbot_drake.autonomy.estimation.slam import SLAM_SURFACE_MARGIN_CELLS

    assert SLAM_SURFACE_MARGIN_CELLS > 0
    for localization, margin in (("slam", SLAM_SURFACE_MARGIN_CELLS), ("gps", 0.0), ("beacons", 0.0)):
        grid = make_autonomy(localization, PERIOD).GetSubsystemByName("mapper").GetOutputPort("grid").Allocate()
        assert grid.get_value().settings.surface_margin_cells == margin, localization


def test_a_saved_map_goes_on_with_the_surface_margin_in_1_iv():
    from youbot_drake.autonomy.estimation.slam import SLAM_SURFACE_MARGIN_CELLS

    saved = OccupancyGrid(GridSettings(size_m=4.0), (0.0, 0.0))  # as read from a file: no margin
    mapper = make_autonomy("slam", PERIOD, initial_grid=saved).GetSubsystemByName("mapper")
    grid = mapper.CreateDefaultContext().get_abstract_state(0).get_value()
    assert grid.settings.surface_margin_cells == SLAM_SURFACE_MARGIN_CELLS
    assert saved.settings.surface_margin_cells == 0.0  # the caller's grid is its own


def test_the_other_modes_autonomies_are_refused_in_1_iv():
    for localization in ("gps", "beacons", "beacons-5m"):
        with pytest.raises(WiringError, match="1.iv does not let"):
            check_wiring(make_autonomy(localization, PERIOD), "1.iv")


# --- the core's loop closure ---

from youbot_drake.autonomy.estimation.slam import Slam, SlamSettings  # noqa: E402
from youbot_drake.autonomy.estimation.slam_matching import MatchSettings  # noqa: E402


def test_a_loop_closure_pulls_a_drifted_pose_back_and_redraws_the_map():
    # A first lap tracked as usual draws the room. Then tracking is switched off (no refinement
    # steps, no search): the pose is the drifting odometry's, and so are the new keyframes,
    # until a closure matches a scan against the first lap's keyframes.
    start, true = room_drive(n=720)
    odometry = drifting_odometry(true, yaw_drift_per_step=math.radians(0.01), scale=1.03)
    # Closures tried at every keyframe: between two, this odometry drifts a centimetre or more,
    # and a correction must be confirmed by the next closure (see Slam._try_closure).
    settings = SlamSettings(closure_min_path_m=4.0, closure_radius_m=1.0, closure_every_keyframes=1)
    slam = Slam(settings)
    errors, versions = [], []
    for k, pose in enumerate(true):
        if k == 300:
            slam.settings = dc.replace(settings, track=MatchSettings(refine_iterations=0), track_min_inliers=0.0)
        ranges, hit = cast(ROOM, compose(start, pose))
        estimate = slam.step(odometry[k], ANGLES, ranges, hit)
        errors.append(np.hypot(*(estimate[:2] - pose[:2])))
        versions.append(slam.published.version)
    errors = np.array(errors)
    assert errors[:300].max() < 0.01  # tracked
    assert slam.loop_closures >= 1 and slam.optimizations >= 1
    first = versions.index(1)
    assert errors[first - 1] > 0.02  # drifted before the first optimisation ...
    # ... and each optimisation pulls the pose back (the graph spreads the correction over the
    # drifted chain, so not all the way).
    for k in np.flatnonzero(np.diff(versions)) + 1:
        assert errors[k] < 0.8 * errors[k - 1] or errors[k - 1] < 0.01, (k, errors[k - 1], errors[k])
    # Odometry alone, from where tracking stopped, drifts further.
    dead_reckoned = np.array([compose(true[299], relative(odometry[299], o)) for o in odometry[300:]])
    alone = np.hypot(*(dead_reckoned[:, :2] - true[300:, :2]).T)
    assert errors[300:].mean() < 0.8 * alone.mean() and errors[-1] < 0.5 * alone[-1]
    assert slam.published.version == slam.version == slam.optimizations
    # The map was redrawn from the corrected keyframes.
    redrawn = OccupancyGrid(slam.grid.settings)
    for f in slam.keyframes:
        redrawn.update_scan(sensor_pose_of(f.pose), ANGLES, f.ranges, f.hit, 5.0)
    np.testing.assert_array_equal(redrawn.occupied(), slam.grid.occupied())


def sensor_pose_of(pose):
    from youbot_drake.autonomy.mapping.mapper import sensor_pose

    return sensor_pose(pose)


# --- a short exploration, end to end ---


def test_a_short_slam_exploration_of_the_small_house_keeps_its_pose_within_5_cm(tmp_path):
    from youbot_drake.runs.explore import ExploreOptions, run_exploration
    from youbot_drake.station.scenario import load_scenario

    m = run_exploration(load_scenario("small_house"), tmp_path, ExploreOptions(localization="slam", max_sim_time_s=60,
                                                                               quiet=True))
    assert m["milestone"] == "1.iv" and m["finished"]
    assert m["pose_rmse_m"] < 0.05 and m["pose_p95_m"] < 0.05 and m["yaw_rmse_deg"] < 1.0
    # Scored through the true start pose: the map lies on the true walls.
    assert m["coverage"] > 0.95 and m["occupied_precision"] > 0.95 and m["occupied_recall"] > 0.95
    assert m["collisions"] == 0 and m["keyframes"] > 10
    assert (tmp_path / "pose_error.png").is_file()

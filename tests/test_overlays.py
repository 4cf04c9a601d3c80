"""The autonomy's overlays in Meshcat (overlays.py): every layer drawn after a short run, the
map redrawn as it grows, and the plain helpers they draw with."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from youbot_drake.autonomy.diagram import BEACON_RANGE_M, LOCALIZATION_MILESTONE, connect_autonomy, make_autonomy
from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid
from youbot_drake.overlays import FREE_RGB, LAYERS, OCCUPIED_RGB, UNKNOWN_RGB, add_overlays, hits_in_world, map_image, thin
from youbot_drake.station.scenario import load_scenario
from youbot_drake.station.simulation import StationSimulation
from youbot_drake.station.station import make_station
from youbot_drake.visualization import make_meshcat


def build(localization="beacons", recording=False, manipulation=False):
    scenario = load_scenario("house_2022")
    scenario.sensors.beacons.max_range_m = BEACON_RANGE_M[localization]
    meshcat = make_meshcat()
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario, meshcat))
    autonomy = builder.AddSystem(make_autonomy(localization, scenario.control_period_s,
                                               num_beacons=len(scenario.house.beacons), manipulation=manipulation))
    connect_autonomy(builder, station, autonomy, LOCALIZATION_MILESTONE[localization], manipulation=manipulation)
    overlay = add_overlays(builder, meshcat, station, autonomy, recording=recording)
    return meshcat, overlay, StationSimulation(builder.Build(), station, scenario)


@pytest.fixture(scope="module")
def short_run():
    meshcat, overlay, sim = build()
    sim.advance_to(2.0)
    early = overlay._layers["map"].key.copy()
    sim.advance_to(4.0)
    return meshcat, overlay, early


def test_every_layer_is_under_autonomy_after_a_short_run(short_run):
    meshcat, overlay, _ = short_run
    for name in LAYERS:
        assert meshcat.HasPath(f"/autonomy/{name}"), name
    # Drawn, not only declared: the layers that have something to show after 4 s of exploring.
    for name in ("map", "particles", "path", "goal", "lidar", "phase"):
        assert meshcat.HasPath(f"/autonomy/{name}/now"), name
    for name in ("estimate", "truth"):
        assert meshcat.HasPath(f"/autonomy/{name}/marker/disc"), name
    assert "phase: explore" in meshcat.GetButtonNames()


def test_the_map_layer_changes_as_the_robot_maps(short_run):
    _, overlay, early = short_run
    late = overlay._layers["map"].key
    assert early.shape == late.shape
    # More cells known at 4 s than at 2 s (0 = unknown).
    assert np.count_nonzero(late) > np.count_nonzero(early) + 100


def test_a_recording_keeps_each_drawing_of_a_layer():
    meshcat, overlay, sim = build(recording=True)
    sim.advance_to(2.5)
    # Drawn at 0, 1 and 2 s (the map changed each second), each an object of its own.
    for k in range(3):
        assert meshcat.HasPath(f"/autonomy/map/{k:04d}"), k
    assert not meshcat.HasPath("/autonomy/map/now")


def test_the_map_image_has_the_grids_cells_north_up():
    grid = OccupancyGrid(GridSettings(size_m=1.0, resolution_m=0.1))
    grid.logodds[0, 0] = -5.0  # south-west cell: free
    grid.logodds[9, 9] = 5.0   # north-east cell: occupied
    image = np.asarray(map_image(grid).convert("RGB"))
    assert image.shape == (10, 10, 3)
    assert tuple(image[9, 0]) == FREE_RGB and tuple(image[0, 9]) == OCCUPIED_RGB
    assert tuple(image[5, 5]) == UNKNOWN_RGB


def test_hits_are_placed_at_the_base_pose_through_the_lidars_mount():
    points = np.full((3, 4), np.nan)
    points[:, 0] = (1.0, 0.0, 0.0)  # 1 m straight ahead of the lidar
    xy = hits_in_world(points.ravel(), (2.0, 3.0, np.pi / 2))
    assert xy.shape == (1, 2)
    # The lidar sits 0.23 m ahead of the base centre (youbot_model.HOKUYO_OFFSET_XY).
    np.testing.assert_allclose(xy[0], (2.0, 3.0 + 0.23 + 1.0), atol=1e-12)


def test_thin_keeps_the_first_and_last_and_at_most_k():
    rows = np.arange(10)[:, None]
    assert thin(rows, 20).shape == (10, 1)
    kept = thin(rows, 4)
    assert len(kept) == 4 and kept[0, 0] == 0 and kept[-1, 0] == 9


def test_the_missions_view_port_says_its_phase_and_what_it_found():
    from youbot_drake.autonomy.mission.state_machine import MissionStateMachine, MissionView

    mission = MissionStateMachine(0.05)
    context = mission.CreateDefaultContext()
    view = mission.GetOutputPort("view").Eval(context)
    assert view == MissionView("localize")
    for i in range(mission.num_input_ports()):
        assert not mission.HasDirectFeedthrough(i, mission.GetOutputPort("view").get_index())


def _transform(meshcat, path):
    import msgpack  # comes with Ray

    packed = meshcat._GetPackedTransform(path)
    return None if not packed else np.array(msgpack.unpackb(packed)["matrix"]).reshape(4, 4).T


def test_in_slam_the_map_frame_layers_are_placed_at_the_start_pose_and_the_truth_is_not():
    from youbot_drake.overlays import WORLD_FRAME_LAYERS, AutonomyOverlay

    meshcat = make_meshcat()
    AutonomyOverlay(meshcat, ["estimate.pose", "ground_truth.youbot_pose"], map_in_world=(1.0, -2.0, 0.5))
    for name in LAYERS:
        X = _transform(meshcat, f"/autonomy/{name}")
        if name in WORLD_FRAME_LAYERS:
            assert X is None, name
        else:
            assert np.allclose(X[:3, 3], [1.0, -2.0, 0.0]), name
            assert np.isclose(np.arctan2(X[1, 0], X[0, 0]), 0.5), name
    meshcat = make_meshcat()
    AutonomyOverlay(meshcat, ["estimate.pose"])  # the map frame is the world's: nothing moved
    assert _transform(meshcat, "/autonomy/map") is None

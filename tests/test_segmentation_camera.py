"""Segmentation on the station's own RGB-D camera: house_2022 built, its objects settled, the
robot put where the mission stands to model a table (1.1 m from its centre, facing it, three
sides), the camera's narrow shots swept over the table as mission/shots.py plans them, each
capture's colours registered to its points (perception.registration) and the points put in the
world with the robot's own kinematics at its true pose (ground truth is the test's: the robot
would use its estimate). The settled poses of the objects judge the estimates."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.mission.shots import table_shots
from youbot_drake.autonomy.perception.box_fit import box_rotation_error_rad
from youbot_drake.autonomy.perception.objects import points_on_table
from youbot_drake.autonomy.perception.registration import point_colors
from youbot_drake.autonomy.perception.segmentation import segment_objects
from youbot_drake.station.station import make_station

VIEW_DISTANCE_M = 1.1
VIEW_ANGLE_RAD = math.pi / 12


class TableViews:
    """The station, settled, and a way to look at a table from poses around it."""

    def __init__(self, scenario, kin):
        self.scenario, self.kin = scenario, kin
        self.station = make_station(scenario)
        self.simulator = Simulator(self.station)
        self.simulator.AdvanceTo(1.0)  # the objects settle
        context = self.simulator.get_mutable_context()
        self.plant = self.station.GetSubsystemByName("plant")
        self.plant_context = self.plant.GetMyMutableContextFromRoot(context)
        self.camera = self.station.GetSubsystemByName("camera")
        self.camera_context = self.camera.GetMyMutableContextFromRoot(context)
        self.youbot = self.plant.GetModelInstanceByName(ym.MODEL_NAME)
        self.requests = 0

    def truth(self, table_name):
        """(name, centre (3,), rotation (3, 3), object) of the table's objects as settled."""
        out = []
        for obj in self.scenario.house.objects:
            if obj.table == table_name:
                X = self.plant.GetBodyByName(obj.name).EvalPoseInWorld(self.plant_context)
                out.append((obj.name, X.translation(), X.rotation().matrix(), obj))
        return out

    def look(self, table_xy, azimuths_deg, pose_errors=None):
        """(points (N, 3), colours (N, 3), camera positions (N, 3)) of the sweeps from each side,
        put in the world at the true base pose plus pose_errors[k] (dx m, dy m, dyaw rad) for
        side k: the robot's estimate, a few mm off, as a localisation gives it."""
        points, colors, views = [], [], []
        for k, azimuth in enumerate(np.radians(azimuths_deg)):
            xy = np.asarray(table_xy) + VIEW_DISTANCE_M * np.array([math.cos(azimuth), math.sin(azimuth)])
            pose = np.array([*xy, azimuth + math.pi])  # facing the table
            for joint, value in zip(ym.BASE_JOINTS, pose):
                j = self.plant.GetJointByName(joint, self.youbot)
                (j.set_angle if joint == ym.BASE_YAW else j.set_translation)(self.plant_context, value)
            for shot in table_shots(pose, np.asarray(table_xy), VIEW_ANGLE_RAD):
                self.plant.GetJointByName(ym.CAMERA_YAW, self.youbot).set_angle(self.plant_context, shot.camera_yaw_rad)
                self.camera.GetInputPort("view_angle").FixValue(self.camera_context, [shot.view_angle_rad])
                self.requests += 1
                self.camera.GetInputPort("capture").FixValue(self.camera_context, [self.requests])
                self.camera.ExecuteForcedEvents(self.camera_context)
                points_S = self.camera.GetOutputPort("points").Eval(self.camera_context).copy()
                image = np.asarray(self.camera.GetOutputPort("color_image").Eval(self.camera_context).data).copy()
                estimate = pose if pose_errors is None else pose + np.asarray(pose_errors[k])
                X_WS = self.kin.camera_in_world(shot.camera_yaw_rad, estimate)
                p_W = (X_WS.rotation().matrix() @ points_S.reshape(3, -1) + X_WS.translation()[:, None]).T
                points.append(p_W)
                colors.append(point_colors(points_S, image, shot.view_angle_rad))
                views.append(np.tile(X_WS.translation(), (len(p_W), 1)))
        return np.vstack(points), np.vstack(colors), np.vstack(views)


@pytest.fixture(scope="module")
def views(house, kin):
    return TableViews(house, kin)


def table_xy(scenario, name):
    (table,) = (t for t in scenario.house.tables if t.name == name)
    return np.array(table.center_xy)


def kind_of(rotation, shape) -> str:
    if shape == "cylinder":
        return "cylinder"
    tilt = math.degrees(math.acos(min(1.0, abs(rotation[2, 2]))))
    return "upright_box" if tilt < 15 else "lying_box" if tilt > 75 else "tilted_box"


def segmented(views, scenario, table_name, azimuths_deg, pose_errors=None):
    centre = table_xy(scenario, table_name)
    points, colors, eyes = views.look(centre, azimuths_deg, pose_errors)
    near = np.all(np.isfinite(points), axis=1) & (np.hypot(*(points[:, :2] - centre).T) <= 0.43)
    assert len(points_on_table(points[near], centre)) > 300  # the shots saw the objects
    return segment_objects(points[near], colors[near], views_W=eyes[near])


def assert_matches(estimates, truth, centre_m=0.01, rotation_deg=5.0):
    assert len(estimates) == len(truth) == 5, estimates
    matched = set()
    for name, centre, rotation, obj in truth:
        est = min(estimates, key=lambda e: np.linalg.norm(e.center_xyz - centre))
        matched.add(id(est))
        assert np.linalg.norm(est.center_xyz - centre) <= centre_m, (name, est.center_xyz - centre)
        assert est.kind == kind_of(rotation, obj.shape), (name, est.kind)
        if obj.shape == "box":
            assert math.degrees(box_rotation_error_rad(est.rotation, rotation)) <= rotation_deg, (name, est.rotation)
            assert abs(est.rotation[:, 2] @ rotation[:, 2]) > math.cos(math.radians(rotation_deg)), name
    assert len(matched) == 5


def test_table_2_packed_lying_and_tilted_from_three_sides(views, house):
    """The five touching objects of the hard table: five estimates, centres within 1 cm."""
    estimates = segmented(views, house, "Table2", (135, 255, 15))
    assert_matches(estimates, views.truth("Table2"))


def test_table_1_spread_from_three_sides(views, house):
    estimates = segmented(views, house, "Table1", (90, 210, 330))
    assert_matches(estimates, views.truth("Table1"))


@pytest.mark.parametrize("table_name, azimuths", [("Table2", (135, 255, 15)), ("Table1", (90, 210, 330))])
def test_views_a_little_out_of_register_still_give_the_objects(views, house, table_name, azimuths):
    """Each side's points put in the world with a base pose 2 mm and 0.1 deg off (each side its
    own error): the five objects and their kinds, centres within 5 mm, boxes within 8 deg.
    (Measured in the session this was written in: at 5 mm and 0.3 deg, objects split and
    cylinders pass for boxes; the views must be registered that well.)"""
    errors = [(0.002, -0.002, math.radians(0.1)), (-0.002, 0.0, math.radians(-0.1)), (0.0, 0.002, math.radians(0.1))]
    estimates = segmented(views, house, table_name, azimuths, errors)
    assert_matches(estimates, views.truth(table_name), centre_m=0.005, rotation_deg=8.0)

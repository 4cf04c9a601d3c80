"""The robot's knowledge of its own body: arm forward kinematics, inverse kinematics, the
camera's mount and the platform's slots, all in the BASE frame.

`YoubotKinematics` loads models/youbot/youbot.sdf alone (no house, no objects) into a plant
of its own and locks every joint but the arm's, so it knows nothing of the world: the robot's
program may use it freely (docs/architecture.md, the ground-truth firewall). What it is told of
the world comes as obstacles: boxes the robot estimated (the other objects by the one to take),
registered in its scene graph's context for the IK's distance constraint and the clearance
checks of a plan (`set_obstacles`, `clearance_m`); the robot's own geometry never counts
against itself.

The BASE frame B is the model's `base_link`: at the base centre, x forward, y left, z up.
The model hangs base_link from the world through base_x, base_y, base_yaw, and base_link
sits 0.096 m (ym.BASE_HEIGHT_M) above those joints' origin, which is the floor. So with
the base joints at zero base_link is at (0, 0, 0.096) in this plant's world; every query
here is expressed relative to base_link, not to that world, and `world_from_base` puts B at
(x, y, 0.096) with yaw for an estimated pose (x, y, yaw).
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from pydrake.geometry import (
    Box,
    CollisionFilterDeclaration,
    GeometryInstance,
    GeometrySet,
    ProximityProperties,
)
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.solvers import Solve
from pydrake.systems.framework import DiagramBuilder

from youbot_drake import youbot_model as ym

# The camera's sensor frame S (sensors/camera.py's `points`: x forward along the optical axis,
# y left, z up) in its optical frame C (Drake's convention: z forward, x right, y down):
# S's x is C's z, S's y is C's -x, S's z is C's -y.
R_OPTICAL_SENSOR = RotationMatrix(np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]))


class IkFailure(RuntimeError):
    """No arm configuration reaches the requested gripper pose."""


@dc.dataclass(frozen=True)
class ObstacleBox:
    """A box the arm keeps clear of: its centre (m), its rotation (3 x 3, row-major as 9 numbers)
    and its half sizes along its own axes (m), in the frame the caller says (world for a
    request, base frame for `YoubotKinematics.set_obstacles`). Tuples, so a request holding
    some stays a small, comparable value."""

    center: tuple
    rotation: tuple
    half_sizes_m: tuple

    def __post_init__(self):
        for name, size in (("center", 3), ("rotation", 9), ("half_sizes_m", 3)):
            value = np.asarray(getattr(self, name), dtype=float).ravel()
            if value.shape != (size,) or not np.all(np.isfinite(value)):
                raise ValueError(f"ObstacleBox.{name}: expected {size} finite numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, tuple(float(v) for v in value))
        if min(self.half_sizes_m) <= 0:
            raise ValueError(f"ObstacleBox.half_sizes_m: expected positive sizes, got {self.half_sizes_m}")

    @classmethod
    def of(cls, center, rotation, half_sizes_m) -> ObstacleBox:
        """From a centre, a 3 x 3 rotation (a RotationMatrix will do) and half sizes."""
        R = rotation.matrix() if isinstance(rotation, RotationMatrix) else np.asarray(rotation, dtype=float)
        return cls(tuple(center), tuple(R.ravel()), tuple(half_sizes_m))

    def pose(self) -> RigidTransform:
        R = RotationMatrix.ProjectToRotationMatrix(np.reshape(self.rotation, (3, 3)))
        return RigidTransform(R, np.array(self.center))

    def moved(self, X_AF: RigidTransform) -> ObstacleBox:
        """The same box, given in frame F, expressed in frame A."""
        X = X_AF @ self.pose()
        return ObstacleBox.of(X.translation(), X.rotation(), self.half_sizes_m)


def world_from_base(pose_xyyaw) -> RigidTransform:
    """X_WB: the base frame in the world for a base pose (x m, y m, yaw rad); the base frame
    is ym.BASE_HEIGHT_M above the floor."""
    x, y, yaw = (float(v) for v in pose_xyyaw)
    return RigidTransform(RollPitchYaw(0.0, 0.0, yaw), [x, y, ym.BASE_HEIGHT_M])


class YoubotKinematics:
    """The youBot's arm and camera kinematics on a plant of its own, in the base frame.

    IK holds the tip within `position_tolerance_m` of its target on each axis and its
    directions within `angle_tolerance_rad`. The angle is tight on purpose: the pull towards
    the seed puts each solution on the edge of the allowed cone, so a 2 deg tolerance left
    the grasp and the carry pose up to 4 deg apart in pitch, and a held object tilted by that.
    Its plant context is scratch space: each query sets the joints it reads first, so no
    answer depends on the ones before (a system holding it keeps no run's state in it). The
    obstacles, the held object and the fingers' opening are the exception: they stay as the
    last `set_obstacles`, `set_held` and `set_fingers` left them, and the plans that set them
    (pick_and_place) take them off again (none, nothing held, fingers shut) when done.
    """

    def __init__(self, position_tolerance_m: float = 5e-4, angle_tolerance_rad: float = math.radians(0.2)):
        self.position_tolerance_m = position_tolerance_m
        self.angle_tolerance_rad = angle_tolerance_rad
        # Continuous (time step 0): only kinematics and distances are asked of it.
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        instance = ym.add_youbot(plant)
        plant.Finalize()
        self._robot_geometry = GeometrySet(
            [g for b in plant.GetBodyIndices(instance) for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))])
        # Only the robot against what it is told of: never the robot against itself.
        scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(self._robot_geometry))
        self._diagram = builder.Build()
        self._diagram_context = self._diagram.CreateDefaultContext()
        context = plant.GetMyMutableContextFromRoot(self._diagram_context)
        self._scene_graph = scene_graph
        self._scene_graph_context = scene_graph.GetMyMutableContextFromRoot(self._diagram_context)
        arm = set(ym.ARM_JOINTS)
        for index in plant.GetJointIndices(instance):
            joint = plant.get_joint(index)
            if joint.num_positions() > 0 and joint.name() not in arm:
                # Base joints at 0, camera straight ahead, fingers shut; InverseKinematics
                # holds locked joints where the context has them.
                joint.Lock(context)
        self.plant, self.context = plant, context
        self._arm_index = [plant.GetJointByName(n, instance).position_start() for n in ym.ARM_JOINTS]
        self._fingers = [plant.GetJointByName(n, instance) for n in ym.FINGER_JOINTS]
        self._camera_yaw = plant.GetJointByName(ym.CAMERA_YAW, instance)
        self.base_frame = plant.GetFrameByName(ym.BASE_LINK, instance)
        self.tip_frame = plant.GetFrameByName(ym.GRIPPER_TIP_FRAME, instance)
        self._camera_frame = plant.GetFrameByName(ym.CAMERA_FRAME, instance)
        self._palm_body = plant.GetBodyByName(ym.ARM_LINKS[5], instance)
        # The J0 axis in B (the arm base frame's origin): where seeds aim from.
        self.arm_base_in_base = plant.GetFrameByName(ym.ARM_BASE_FRAME, instance).CalcPose(
            context, self.base_frame).translation()
        # B in this plant's world (the base joints locked at 0): 0.096 m up, unturned.
        self._X_PB = self.base_frame.CalcPoseInWorld(context)
        self._obstacle_ids: list = []
        self._held_id = None
        self.obstacles: tuple[ObstacleBox, ...] = ()
        # The platform's slots (X_BS: on each pocket's floor, x away from the J0 axis), from the
        # model's frames: the platform is the robot's own body (ym.PLATFORM_SLOTS_B).
        self.slots_in_base = tuple(plant.GetFrameByName(name, instance).CalcPose(context, self.base_frame)
                                   for name in ym.PLATFORM_SLOT_FRAMES)

    # The module's function, at hand wherever a YoubotKinematics is.
    world_from_base = staticmethod(world_from_base)

    # ------------------------------------------------------------------ forward kinematics

    def _set_arm(self, q_arm) -> None:
        q = self.plant.GetPositions(self.context)
        q[self._arm_index] = np.asarray(q_arm, dtype=float)
        self.plant.SetPositions(self.context, q)

    def tip_in_base(self, q_arm) -> RigidTransform:
        """X_BG: the gripper_tip frame (between the pads; z the approach direction, y the
        fingers' travel) in the base frame, for arm angles J0..J4 (rad)."""
        self._set_arm(q_arm)
        return self.tip_frame.CalcPose(self.context, self.base_frame)

    def camera_in_base(self, camera_yaw_rad: float) -> RigidTransform:
        """X_BS: the camera's sensor frame S (the frame of its `points` output: x forward along
        the optical axis, y left, z up) in the base frame, with the casing turned by
        `camera_yaw_rad`. World points of a capture: world_from_base(pose) @ X_BS @ p_S."""
        self._camera_yaw.set_angle(self.context, float(camera_yaw_rad))
        X_BC = self._camera_frame.CalcPose(self.context, self.base_frame)
        return X_BC @ RigidTransform(R_OPTICAL_SENSOR, np.zeros(3))

    def camera_in_world(self, camera_yaw_rad: float, pose_xyyaw) -> RigidTransform:
        """X_WS: the camera's sensor frame in the world for the casing's yaw and a base pose."""
        return world_from_base(pose_xyyaw) @ self.camera_in_base(camera_yaw_rad)

    def camera_points_in_world(self, points_S, camera_yaw_rad: float, pose_xyyaw) -> np.ndarray:
        """The camera's `points` output (flat 3 N or 3 x N, sensor frame) in the world (3 x N)
        for the casing's yaw and an estimated base pose (x, y, yaw); NaN (no return) stays NaN."""
        p_S = np.asarray(points_S, dtype=float).reshape(3, -1)
        X_WS = self.camera_in_world(camera_yaw_rad, pose_xyyaw)
        return X_WS.rotation().matrix() @ p_S + X_WS.translation()[:, None]

    # ------------------------------------------------------------------ obstacles and fingers

    def set_fingers(self, opening_m: float) -> None:
        """The opening between the pads (m) the distance queries and IK solves see (the finger
        joints are locked: IK does not move them)."""
        half = float(np.clip(opening_m, ym.GRIPPER_CLOSED_M, ym.GRIPPER_OPEN_M)) / 2
        for joint in self._fingers:
            joint.set_translation(self.context, min(half, ym.FINGER_TRAVEL_M))

    def set_obstacles(self, boxes_B=()) -> None:
        """The boxes (ObstacleBox, base frame) the arm keeps clear of from now on, replacing the
        ones before; () for none. They live in this object's scene-graph context only."""
        source = self.plant.get_source_id()
        for g in self._obstacle_ids:
            self._scene_graph.RemoveGeometry(self._scene_graph_context, source, g)
        self._obstacle_ids = []
        world = self._scene_graph.world_frame_id()
        for k, box in enumerate(boxes_B):
            instance = GeometryInstance(self._X_PB @ box.pose(), Box(*(2 * np.array(box.half_sizes_m))),
                                        f"obstacle_{k}")
            instance.set_proximity_properties(ProximityProperties())
            self._obstacle_ids.append(self._scene_graph.RegisterGeometry(self._scene_graph_context, source, world,
                                                                         instance))
        self.obstacles = tuple(boxes_B)

    def set_held(self, box_G: ObstacleBox | None) -> None:
        """An object in the gripper (a box in the gripper_tip frame; None for none): it moves with
        the palm and is kept clear of the obstacles like the arm; the robot's own geometry
        (the fingers holding it) does not count against it."""
        source = self.plant.get_source_id()
        if self._held_id is not None:
            self._scene_graph.RemoveGeometry(self._scene_graph_context, source, self._held_id)
            self._held_id = None
        if box_G is None:
            return
        X_LG = self.tip_frame.GetFixedPoseInBodyFrame()
        instance = GeometryInstance(X_LG @ box_G.pose(), Box(*(2 * np.array(box_G.half_sizes_m))), "held")
        instance.set_proximity_properties(ProximityProperties())
        frame = self.plant.GetBodyFrameIdOrThrow(self._palm_body.index())
        self._held_id = self._scene_graph.RegisterGeometry(self._scene_graph_context, source, frame, instance)
        self._scene_graph.collision_filter_manager(self._scene_graph_context).Apply(
            CollisionFilterDeclaration().ExcludeBetween(self._robot_geometry, GeometrySet(self._held_id)))

    def clearance_m(self, q_arm, max_m: float = 0.05) -> float:
        """The smallest signed distance (m) between the robot (and what it holds) and the
        obstacles, with the arm at `q_arm`; negative: they overlap; `max_m` if nothing is that
        close (or there are no obstacles)."""
        if not self._obstacle_ids:
            return max_m
        self._set_arm(q_arm)
        query = self._scene_graph.get_query_output_port().Eval(self._scene_graph_context)
        pairs = query.ComputeSignedDistancePairwiseClosestPoints(max_m)
        return min([max_m] + [p.distance for p in pairs])

    # ------------------------------------------------------------------ inverse kinematics

    def default_seed(self, tip_target_B, approach_B=None) -> np.ndarray:
        """A bent arm turned towards the target, gripper pointing out and a little down: from
        the straight-up pose SNOPT mostly fails (docs/architecture.md). For an approach pitched
        further down than the side grasp's 20 deg, J3 bends that much more (J1 + J2 + J3 is
        90 deg plus the pitch): from the side grasp's seed a 60 deg approach failed to solve."""
        d = np.asarray(tip_target_B, dtype=float)[:2] - self.arm_base_in_base[:2]
        j0 = float(np.clip(math.atan2(d[1], d[0]), *ym.ARM_LIMITS_RAD[0]))
        j3 = 0.3
        if approach_B is not None:
            a = np.asarray(approach_B, dtype=float)
            pitch = math.atan2(-a[2], math.hypot(a[0], a[1]))
            j3 += max(0.0, pitch - math.radians(20.0))
        return np.array([j0, 0.3, 1.2, min(j3, ym.ARM_LIMITS_RAD[3][1]), 0.0])

    def solve(self, tip_target_B, approach_B, finger_axis_B=None, seed_q=None,
              min_clearance_m: float | None = None) -> np.ndarray:
        """Arm angles (rad, J0..J4) that put the gripper tip at a point of the base frame, its z
        (approach) along `approach_B` and, if given, its y (the fingers' travel) along
        `finger_axis_B`, each within the angle tolerance, inside the joint limits.
        Of the solutions it prefers the one nearest `seed_q` (default `default_seed`), so
        successive targets along a path move the arm smoothly.

        A 5-joint arm reaches a given approach direction only in the vertical plane through
        its J0 axis, and its fingers close across that plane at J4 = 0: pass the approach's
        left (-a_y, a_x, 0) as the finger axis for the arm leaning out towards the target
        (the tip's y is then J1's pitch axis). Raises IkFailure naming the target when no
        solution is found. With `min_clearance_m` and obstacles set, the robot (fingers as
        `set_fingers` left them, and what it holds) stays that far from every obstacle.
        """
        target = np.asarray(tip_target_B, dtype=float)
        approach = np.asarray(approach_B, dtype=float)
        plant, B, tol = self.plant, self.base_frame, self.position_tolerance_m
        ik = InverseKinematics(plant, self.context)
        ik.AddPositionConstraint(self.tip_frame, np.zeros(3), B, target - tol, target + tol)
        ik.AddAngleBetweenVectorsConstraint(B, approach, self.tip_frame, [0.0, 0.0, 1.0],
                                            0.0, self.angle_tolerance_rad)
        if finger_axis_B is not None:
            ik.AddAngleBetweenVectorsConstraint(B, np.asarray(finger_axis_B, dtype=float), self.tip_frame,
                                                [0.0, 1.0, 0.0], 0.0, self.angle_tolerance_rad)
        if min_clearance_m is not None and self._obstacle_ids:
            ik.AddMinimumDistanceLowerBoundConstraint(min_clearance_m, 0.01)
        seed = self.default_seed(target, approach) if seed_q is None else np.asarray(seed_q, dtype=float)
        guess = plant.GetPositions(self.context).copy()
        guess[self._arm_index] = seed
        prog = ik.get_mutable_prog()
        q_arm = ik.q()[self._arm_index]
        prog.AddQuadraticErrorCost(np.eye(5) * 1e-3, seed, q_arm)
        prog.SetInitialGuess(ik.q(), guess)
        result = Solve(prog)
        if not result.is_success():
            raise IkFailure(f"no arm configuration puts the gripper tip at {np.round(target, 3).tolist()} "
                            f"(base frame) approaching along {np.round(approach, 2).tolist()} "
                            f"({result.get_solver_id().name()}: {result.get_solution_result()})")
        return result.GetSolution(q_arm)

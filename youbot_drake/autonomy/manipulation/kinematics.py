"""The robot's knowledge of its own body: arm forward kinematics, inverse kinematics, the
camera's mount and the platform's slots, all in the BASE frame.

`YoubotKinematics` loads models/youbot/youbot.sdf alone (no house, no objects) into a plant
of its own and locks every joint but the arm's, so it knows nothing of the world: the robot's
program may use it freely (docs/architecture.md, the ground-truth firewall).

The BASE frame B is the model's `base_link`: at the base centre, x forward, y left, z up.
The model hangs base_link from the world through base_x, base_y, base_yaw, and base_link
sits 0.096 m (ym.BASE_HEIGHT_M) above those joints' origin, which is the floor. So with
the base joints at zero base_link is at (0, 0, 0.096) in this plant's world; every query
here is expressed relative to base_link, not to that world, and `world_from_base` puts B at
(x, y, 0.096) with yaw for an estimated pose (x, y, yaw).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.solvers import Solve

from youbot_drake import youbot_model as ym

# The camera's sensor frame S (sensors/camera.py's `points`: x forward along the optical axis,
# y left, z up) in its optical frame C (Drake's convention: z forward, x right, y down):
# S's x is C's z, S's y is C's -x, S's z is C's -y.
R_OPTICAL_SENSOR = RotationMatrix(np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]))


class IkFailure(RuntimeError):
    """No arm configuration reaches the requested gripper pose."""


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
    answer depends on the ones before (a system holding it keeps no run's state in it).
    """

    def __init__(self, position_tolerance_m: float = 5e-4, angle_tolerance_rad: float = math.radians(0.2)):
        self.position_tolerance_m = position_tolerance_m
        self.angle_tolerance_rad = angle_tolerance_rad
        # Continuous (time step 0) and without a scene graph: only kinematics is asked of it.
        plant = MultibodyPlant(0.0)
        instance = ym.add_youbot(plant)
        plant.Finalize()
        context = plant.CreateDefaultContext()
        arm = set(ym.ARM_JOINTS)
        for index in plant.GetJointIndices(instance):
            joint = plant.get_joint(index)
            if joint.num_positions() > 0 and joint.name() not in arm:
                # Base joints at 0, camera straight ahead, fingers shut; InverseKinematics
                # holds locked joints where the context has them.
                joint.Lock(context)
        self.plant, self.context = plant, context
        self._arm_index = [plant.GetJointByName(n, instance).position_start() for n in ym.ARM_JOINTS]
        self._camera_yaw = plant.GetJointByName(ym.CAMERA_YAW, instance)
        self.base_frame = plant.GetFrameByName(ym.BASE_LINK, instance)
        self.tip_frame = plant.GetFrameByName(ym.GRIPPER_TIP_FRAME, instance)
        self._camera_frame = plant.GetFrameByName(ym.CAMERA_FRAME, instance)
        # The J0 axis in B (the arm base frame's origin): where seeds aim from.
        self.arm_base_in_base = plant.GetFrameByName(ym.ARM_BASE_FRAME, instance).CalcPose(
            context, self.base_frame).translation()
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

    # ------------------------------------------------------------------ inverse kinematics

    def default_seed(self, tip_target_B) -> np.ndarray:
        """A bent arm turned towards the target, gripper pointing out and a little down: from
        the straight-up pose SNOPT mostly fails (docs/architecture.md)."""
        d = np.asarray(tip_target_B, dtype=float)[:2] - self.arm_base_in_base[:2]
        j0 = float(np.clip(math.atan2(d[1], d[0]), *ym.ARM_LIMITS_RAD[0]))
        return np.array([j0, 0.3, 1.2, 0.3, 0.0])

    def solve(self, tip_target_B, approach_B, finger_axis_B=None, seed_q=None) -> np.ndarray:
        """Arm angles (rad, J0..J4) that put the gripper tip at a point of the base frame, its z
        (approach) along `approach_B` and, if given, its y (the fingers' travel) along
        `finger_axis_B`, each within the angle tolerance, inside the joint limits.
        Of the solutions it prefers the one nearest `seed_q` (default `default_seed`), so
        successive targets along a path move the arm smoothly.

        A 5-joint arm reaches a given approach direction only in the vertical plane through
        its J0 axis, and its fingers close across that plane at J4 = 0: pass the approach's
        left (-a_y, a_x, 0) as the finger axis for the arm leaning out towards the target
        (the tip's y is then J1's pitch axis). Raises IkFailure naming the target when no
        solution is found.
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
        seed = self.default_seed(target) if seed_q is None else np.asarray(seed_q, dtype=float)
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

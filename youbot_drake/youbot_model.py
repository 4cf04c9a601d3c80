"""The youBot model's names (joints, links, frames), its rest pose, and how to add it to a plant.

The model itself is models/youbot/youbot.sdf; these constants are the one place the rest of
the code spells its names.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pydrake.multibody.parsing import Parser

MODELS_DIR = Path(__file__).resolve().parents[1] / "models"
YOUBOT_URL = "package://youbot_drake/youbot/youbot.sdf"
MODEL_NAME = "youbot"

# Joints. The base hangs from the world on x, y (prismatic, world axes) and yaw (revolute);
# its actuators have zero position gain: the plant's PD makes them velocity servos.
BASE_X, BASE_Y, BASE_YAW = "base_x", "base_y", "base_yaw"
BASE_JOINTS = (BASE_X, BASE_Y, BASE_YAW)
ARM_JOINTS = tuple(f"arm_joint_{i}" for i in range(5))
FINGER_LEFT, FINGER_RIGHT = "gripper_finger_left_joint", "gripper_finger_right_joint"
FINGER_JOINTS = (FINGER_LEFT, FINGER_RIGHT)
CAMERA_YAW = "camera_yaw"

# Links. arm_link_0 is the fixed arm base (welded to base_link); arm_link_5 carries the palm.
BASE_LINK = "base_link"
ARM_LINKS = tuple(f"arm_link_{i}" for i in range(6))
FINGER_LINKS = ("gripper_finger_left", "gripper_finger_right")
CAMERA_LINK = "camera_link"

# Frames. gripper_tip: between the pads, z out of the gripper; camera_optical: Drake's camera
# convention (z forward, x right, y down); hokuyo: the scan plane's centre, x forward.
GRIPPER_TIP_FRAME = "gripper_tip"
HOKUYO_FRAME = "hokuyo"
CAMERA_FRAME = "camera_optical"
ARM_BASE_FRAME = "arm_base"

# The chassis (m): 0.58 x 0.38, centred on the base frame, x forward.
CHASSIS_HALF_LENGTH_M = 0.29
CHASSIS_HALF_WIDTH_M = 0.19
# The disc the chassis sweeps when it turns on the spot (m): 0.347.
CHASSIS_RADIUS_M = math.hypot(CHASSIS_HALF_LENGTH_M, CHASSIS_HALF_WIDTH_M)
# The J0 axis (the arm's mount) in the base frame (m): behind the base centre, on the centre
# line (docs/robot.md; the model's arm_base frame agrees, tests/test_manipulation.py).
ARM_BASE_X_M = -0.166
# Base-centre frame above the floor (m).
BASE_HEIGHT_M = 0.096
# The base's drive caps (docs/robot.md): each wheel at most 0.6 m/s at the rim (12 rad/s on its
# 0.05 m radius), the yaw rate at most 0.5 rad/s. A wheel of the mecanum mix turns at
# |forward| + |leftward| + BASE_LEVER_M * |yaw rate|, the lever being half the wheelbase plus
# half the track (0.228 + 0.158 m).
BASE_MAX_RIM_SPEED_M_S = 0.6
BASE_MAX_YAW_RATE_RAD_S = 0.5
BASE_LEVER_M = 0.386
# Where the lidar sits on the base (m, base frame): the robot knows its own build.
HOKUYO_OFFSET_XY = (0.23, 0.0)
# The course's folded arm pose (deg), J0..J4.
REST_POSE_DEG = (0.0, 30.91, 52.42, 72.68, 0.0)
REST_POSE_RAD = tuple(np.radians(REST_POSE_DEG))
# The arm's joint limits (rad), J0..J4, as in the model.
ARM_LIMITS_RAD = ((-2.95, 2.95), (-1.5708, 1.309), (-2.2864, 2.2864), (-1.7802, 1.7802), (-1.5708, 1.5708))
# Opening between the finger pads (m). Each finger joint's position is half the opening
# (its pad's distance from the gripper's centre plane), from 0 to FINGER_TRAVEL_M.
GRIPPER_OPEN_M = 0.07
GRIPPER_CLOSED_M = 0.0
FINGER_TRAVEL_M = 0.0375

# The platform: three pockets on a tray over the chassis' front, where the robot stages objects
# it carries (models/youbot/youbot.sdf says why there). Slot k is where a staged object's bottom
# centre sits, on its pocket's floor: PLATFORM_SLOTS_POLAR[k] = (m out from the J0 axis, J0
# angle rad), PLATFORM_FLOOR_Z_M above the base frame, the pocket turned to face the J0 axis, as
# an object held in the side grasp is. The model's platform_slot_k frames agree
# (tests/test_platform.py).
PLATFORM_SLOTS_POLAR = ((0.34, math.radians(23.0)), (0.40, 0.0), (0.34, math.radians(-23.0)))
PLATFORM_FLOOR_Z_M = 0.165
# Each slot as (x m, y m, z m, yaw rad) in the base frame.
PLATFORM_SLOTS_B = tuple((ARM_BASE_X_M + r * math.cos(a), r * math.sin(a), PLATFORM_FLOOR_Z_M, a)
                         for r, a in PLATFORM_SLOTS_POLAR)
# The pocket inside (m) along the slot frame's x (the bearing from the J0 axis: the play for
# the error along the grasp's approach) and across it (y: the fingers centre the object), and
# its rim's height above the floor (m); its collision geometries are named
# PLATFORM_SLOT_FRAMES[k] + "_floor", "_front", "_back", "_left", "_right".
PLATFORM_POCKET_INSIDE_XY_M = (0.086, 0.062)
PLATFORM_RIM_HEIGHT_M = 0.010
PLATFORM_SLOT_FRAMES = tuple(f"platform_slot_{k}" for k in range(len(PLATFORM_SLOTS_B)))
# The tallest object a slot is meant for (m): the course's objects are 0.06-0.14 m high.
PLATFORM_MAX_OBJECT_HEIGHT_M = 0.14


def make_parser(plant) -> Parser:
    """A parser that knows the project's models as package://youbot_drake/..."""
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(MODELS_DIR / "package.xml"))
    return parser


def add_youbot(plant, parser: Parser | None = None):
    """Adds the youBot (not welded: its base joints hang from the world) and returns its instance."""
    parser = parser or make_parser(plant)
    (instance,) = parser.AddModels(url=YOUBOT_URL)
    return instance


def instance_position_index(plant, instance, joint_name: str) -> int:
    """Where a one-dof joint's position sits in the instance's own position vector."""
    joint = plant.GetJointByName(joint_name, instance)
    full = np.arange(plant.num_positions(), dtype=float)
    own = plant.GetPositionsFromArray(instance, full)
    return int(np.flatnonzero(own == joint.position_start())[0])


def actuated_joint_names(plant, instance) -> list[str]:
    """The instance's actuated joints in actuator order: the order of q_d (and of v_d) in the
    plant's desired-state input port for the instance. Call it after Finalize()."""
    indices = plant.GetJointActuatorIndices(instance)
    if not indices:
        raise RuntimeError("no actuators found: was the plant finalized?")
    return [plant.get_joint_actuator(i).joint().name() for i in indices]

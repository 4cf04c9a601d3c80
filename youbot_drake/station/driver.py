"""The youBot's drive: the course's body-twist command through the mecanum wheels' caps.

Two parts:
- `BaseLimits` and the plain functions `wheel_speeds`, `body_twist` and `next_wheel_speeds`:
  the mecanum mix of docs/robot.md with the 12 rad/s wheel cap, the 0.5 rad/s yaw cap and the
  0.6 rad/s-per-step wheel acceleration cap, so exploration times compare with the course's.
- `YoubotDriver`, a 20 Hz discrete system that applies them to the commands it is given and
  holds the arm, gripper and camera targets (a zero-order hold, as the course's synchronous
  50 ms loop did). `desired_state_mixer` then turns its output into the plant's desired
  state at every plant step: it rotates the body twist into the world with the current yaw
  in compiled (symbolic) code, so no Python runs at the plant's rate.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.symbolic import Variable, cos, sin
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.primitives import SymbolicVectorSystem

from youbot_drake import youbot_model as ym


@dc.dataclass(frozen=True)
class BaseLimits:
    """The base's geometry and the course's caps (docs/robot.md)."""

    wheel_radius_m: float = 0.05
    # Half the wheelbase (x) plus half the track (y): the mecanum mix's lever arm.
    lever_m: float = 0.228 + 0.158
    max_wheel_speed_rad_s: float = 12.0
    max_yaw_rate_rad_s: float = 0.5
    # Largest change of any wheel's speed in one control step.
    max_wheel_speed_step_rad_s: float = 0.6


# Rows: wheels front-left, front-right, rear-left, rear-right; columns: vx, vy, L * wz.
_MIX = np.array([[1.0, -1.0, -1.0], [1.0, 1.0, 1.0], [1.0, 1.0, -1.0], [1.0, -1.0, 1.0]])


def wheel_speeds(twist, limits: BaseLimits = BaseLimits()) -> np.ndarray:
    """Wheel speeds (rad/s; fl, fr, rl, rr) for a body twist (forward, leftward m/s, yaw rad/s)."""
    vx, vy, wz = twist
    return _MIX @ np.array([vx, vy, limits.lever_m * wz]) / limits.wheel_radius_m


def body_twist(speeds, limits: BaseLimits = BaseLimits()) -> np.ndarray:
    """The body twist that four wheel speeds drive (the forward mecanum mix)."""
    vx, vy, lwz = _MIX.T @ np.asarray(speeds) * limits.wheel_radius_m / 4
    return np.array([vx, vy, lwz / limits.lever_m])


def next_wheel_speeds(previous, command, limits: BaseLimits = BaseLimits()) -> np.ndarray:
    """One control step: the commanded twist, capped, reached as far as the accel cap allows.

    Caps scale the whole wheel vector rather than clip wheels one by one, so the direction
    of travel is kept: a command beyond a cap drives the same way, more slowly.
    """
    vx, vy, wz = command
    wz = float(np.clip(wz, -limits.max_yaw_rate_rad_s, limits.max_yaw_rate_rad_s))
    target = wheel_speeds((vx, vy, wz), limits)
    peak = np.max(np.abs(target))
    if peak > limits.max_wheel_speed_rad_s:
        target *= limits.max_wheel_speed_rad_s / peak
    step = target - np.asarray(previous)
    peak_step = np.max(np.abs(step))
    if peak_step > limits.max_wheel_speed_step_rad_s:
        step *= limits.max_wheel_speed_step_rad_s / peak_step
    return np.asarray(previous) + step


class YoubotDriver(LeafSystem):
    """The commands' 20 Hz hold and the wheel caps.

    Inputs (each optional: an unconnected one holds its last value, so a bare station
    stands still): `drive_command` [forward m/s, leftward m/s, yaw rate rad/s],
    `arm_command` [5 joint angles rad], `gripper_command` [opening between the pads m;
    0 closes with the constant squeeze force], `camera_yaw_command` [rad].
    Outputs: `body_twist` (what the capped wheels drive), `wheel_speeds`, `wheel_angles`
    (integrated, rad), `joint_targets` [arm 5, gripper opening, camera yaw].
    """

    def __init__(self, period_s: float, arm_rad, gripper_opening_m: float, camera_yaw_rad: float = 0.0,
                 limits: BaseLimits = BaseLimits()):
        super().__init__()
        self._period = period_s
        self._limits = limits
        self._drive = self.DeclareVectorInputPort("drive_command", 3)
        self._arm = self.DeclareVectorInputPort("arm_command", 5)
        self._gripper = self.DeclareVectorInputPort("gripper_command", 1)
        self._camera = self.DeclareVectorInputPort("camera_yaw_command", 1)
        self._speeds = self.DeclareDiscreteState(4)
        self._angles = self.DeclareDiscreteState(4)
        self._targets = self.DeclareDiscreteState(
            BasicVector(np.concatenate([arm_rad, [gripper_opening_m, camera_yaw_rad]]))
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "body_twist", 3, self._calc_twist, prerequisites_of_calc={self.discrete_state_ticket(self._speeds)}
        )
        for name, group, size in (("wheel_speeds", self._speeds, 4), ("wheel_angles", self._angles, 4),
                                  ("joint_targets", self._targets, 7)):
            self.DeclareVectorOutputPort(
                name, size, self._copier(group), prerequisites_of_calc={self.discrete_state_ticket(group)}
            )

    def _update(self, context, discrete_state):
        speeds = context.get_discrete_state(self._speeds).value()
        angles = context.get_discrete_state(self._angles).value()
        # The speeds held over the step just ended turned the wheels; then the new command.
        discrete_state.set_value(self._angles, angles + speeds * self._period)
        if self._drive.HasValue(context):
            command = self._drive.Eval(context)
            discrete_state.set_value(self._speeds, next_wheel_speeds(speeds, command, self._limits))
        targets = context.get_discrete_state(self._targets).value().copy()
        for port, where in ((self._arm, slice(0, 5)), (self._gripper, slice(5, 6)), (self._camera, slice(6, 7))):
            if port.HasValue(context):
                targets[where] = port.Eval(context)
        discrete_state.set_value(self._targets, targets)

    def _calc_twist(self, context, output):
        output.SetFromVector(body_twist(context.get_discrete_state(self._speeds).value(), self._limits))

    def _copier(self, group):
        def calc(context, output):
            output.SetFromVector(context.get_discrete_state(group).value())

        return calc


def desired_state_mixer(plant, youbot) -> SymbolicVectorSystem:
    """The plant's desired state for the youBot's PD actuators, from [youbot state, driver].

    Input: the youBot instance's state [q, v] followed by the driver's `body_twist` (3) and
    `joint_targets` (7). Output: [q_d, v_d] in the plant's actuator order. The base joints
    have zero position gain (velocity servos): only their v_d matters.
    """
    nq = plant.num_positions(youbot)
    state = [Variable(f"x{i}") for i in range(nq + plant.num_velocities(youbot))]
    vx, vy, wz = (Variable(n) for n in ("vx", "vy", "wz"))
    targets = [Variable(f"target{i}") for i in range(7)]
    # The velocity held over a plant step turns with the base: rotate it by the yaw at the
    # step's middle, or a base that drives while turning drifts sideways by v wz dt / 2.
    yaw = state[ym.instance_position_index(plant, youbot, ym.BASE_YAW)] + wz * plant.time_step() / 2
    c, s = cos(yaw), sin(yaw)
    wanted = {
        ym.BASE_X: (0.0, c * vx - s * vy),
        ym.BASE_Y: (0.0, s * vx + c * vy),
        ym.BASE_YAW: (0.0, wz),
        ym.CAMERA_YAW: (targets[6], 0.0),
        ym.FINGER_LEFT: (targets[5] / 2, 0.0),
        ym.FINGER_RIGHT: (targets[5] / 2, 0.0),
    }
    for i, name in enumerate(ym.ARM_JOINTS):
        wanted[name] = (targets[i], 0.0)
    joints = [plant.get_joint_actuator(a).joint().name() for a in plant.GetJointActuatorIndices(youbot)]
    missing = set(joints) ^ set(wanted)
    if missing:
        raise RuntimeError(f"youBot model and driver disagree on the actuated joints: {sorted(missing)}")
    output = [wanted[j][0] for j in joints] + [wanted[j][1] for j in joints]
    return SymbolicVectorSystem(input=state + [vx, vy, wz] + targets, output=output)

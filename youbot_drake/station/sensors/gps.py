"""GPS and compass: the course's exact position and orientation of the robot.

One compiled Drake system on the youBot's state (no Python at the plant's rate): `position`
[x, y, z] of the base centre in the world, and `yaw` [rad, wrapped to (-pi, pi]]. Whoever
reads them samples them: the robot's program does so at its control rate.
"""

import numpy as np
from pydrake.symbolic import Variable, atan2, cos, sin
from pydrake.systems.primitives import MatrixGain, SymbolicVectorSystem

from youbot_drake import youbot_model as ym


def gps_and_compass(builder, plant, youbot):
    """Adds the two sensors; returns their output ports (position [3], yaw [1])."""
    nx = plant.num_positions(youbot) + plant.num_velocities(youbot)
    state = [Variable(f"x{i}") for i in range(nx)]
    x, y, yaw = (state[ym.instance_position_index(plant, youbot, j)] for j in ym.BASE_JOINTS)
    reading = builder.AddNamedSystem(
        "gps_compass",
        SymbolicVectorSystem(input=state, output=[x, y, 0.0 * x + ym.BASE_HEIGHT_M, atan2(sin(yaw), cos(yaw))]),
    )
    builder.Connect(plant.get_state_output_port(youbot), reading.get_input_port())
    ports = []
    for name, rows in (("gps", np.eye(4)[:3]), ("compass", np.eye(4)[3:])):
        select = builder.AddNamedSystem(name, MatrixGain(rows))
        builder.Connect(reading.get_output_port(), select.get_input_port())
        ports.append(select.get_output_port())
    return tuple(ports)

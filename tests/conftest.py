"""Fixtures shared by the tests: the course's house as a scenario, the robot's own kinematics."""

import pytest

from youbot_drake.autonomy.manipulation.kinematics import YoubotKinematics
from youbot_drake.station.scenario import load_scenario


@pytest.fixture(scope="module")
def house():
    """house_2022 (ground truth: for setting scenes up and judging, never for the robot)."""
    return load_scenario("house_2022")


@pytest.fixture(scope="module")
def kin():
    return YoubotKinematics()

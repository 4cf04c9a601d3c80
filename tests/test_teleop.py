"""Driving by hand (teleop.py): key presses move the base, the sliders the arm, the buttons the
gripper, and the map builds as it drives. The presses go through visualization.Panel, the
counts the Meshcat buttons feed."""

import numpy as np
import pytest

from youbot_drake import youbot_model as ym
from youbot_drake.station.scenario import load_scenario
from youbot_drake.teleop import CLOSE, JOINT_SLIDERS, KEYS, bindings, build_teleop
from youbot_drake.visualization import make_meshcat


@pytest.fixture
def teleop():
    meshcat = make_meshcat()
    sim, system = build_teleop(load_scenario("house_2022"), meshcat)
    return meshcat, sim, system


def pose(sim):
    return sim.station.GetOutputPort("ground_truth.youbot_pose").Eval(sim.station_context).copy()


def test_holding_forward_drives_the_base_forward_and_letting_go_stops_it(teleop):
    meshcat, sim, system = teleop
    start = pose(sim)
    panel = system._panel
    for k in range(10):  # a held key: its autorepeat presses it again and again
        panel.press("forward (W)")
        sim.advance_to(0.1 * (k + 1))
    sim.advance_to(2.0)  # let go: it stops after hold_s
    moved = pose(sim) - start
    heading = np.array([np.cos(start[2]), np.sin(start[2])])
    assert moved[:2] @ heading > 0.2  # forward, along its heading
    assert abs(moved[2]) < 0.05
    stopped = pose(sim)
    sim.advance_to(3.0)
    np.testing.assert_allclose(pose(sim)[:2], stopped[:2], atol=5e-3)


def test_a_turn_key_turns_it(teleop):
    _, sim, system = teleop
    start = pose(sim)
    for k in range(10):
        system._panel.press("turn left (Q)")
        sim.advance_to(0.1 * (k + 1))
    assert pose(sim)[2] - start[2] > 0.2


def test_the_map_builds_as_it_drives(teleop):
    meshcat, sim, system = teleop
    sim.advance_to(1.0)
    grid = sim.diagram.GetSubsystemByName("mapping").GetOutputPort("map.grid").Eval(
        sim.diagram.GetSubsystemByName("mapping").GetMyContextFromRoot(sim.context))
    assert grid.free().sum() > 1000
    assert meshcat.HasPath("/autonomy/map/now")


def test_a_joint_slider_moves_the_arm_and_close_closes_the_gripper(teleop):
    meshcat, sim, system = teleop
    meshcat.SetSliderValue(JOINT_SLIDERS[0], 40.0)
    system._panel.press(CLOSE)
    sim.advance_to(2.0)
    arm = sim.station.GetOutputPort("youbot.arm_position_measured").Eval(sim.station_context)
    opening = sim.station.GetOutputPort("youbot.gripper_opening_measured").Eval(sim.station_context)[0]
    assert abs(np.degrees(arm[0]) - 40.0) < 2.0
    assert opening < ym.GRIPPER_OPEN_M / 2


def test_every_key_has_a_button_and_the_bindings_name_them(teleop):
    meshcat, _, _ = teleop
    names = meshcat.GetButtonNames()
    for name in KEYS:
        assert name in names
    assert "W forward" in bindings() and "Ctrl" not in bindings()


def test_in_tip_mode_the_sliders_place_the_gripper_tip_by_ik(teleop):
    from youbot_drake.teleop import ARM_MODE, TIP_SLIDERS

    meshcat, sim, system = teleop
    target = (0.3, 0.1, 0.1)  # base frame, m: in front of the robot
    system._panel.press(ARM_MODE)
    for name, value in zip(TIP_SLIDERS, target):
        meshcat.SetSliderValue(name, value)
    sim.advance_to(3.0)
    state = system.teleop_state(system.GetMyContextFromRoot(sim.context))
    assert state.tip_mode and state.message == ""
    arm = sim.station.GetOutputPort("youbot.arm_position_measured").Eval(sim.station_context)
    tip = system._kinematics.tip_in_base(arm)
    np.testing.assert_allclose(tip.translation(), target, atol=0.01)
    assert tip.rotation().matrix()[2, 2] <= 1e-3  # the approach points out or down, never up


def test_the_teleop_command_prints_the_url_and_the_keys(tmp_path):
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-m", "youbot_drake", "teleop", "--duration", "0.5"],
                            stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "Meshcat: http://" in result.stdout and "W forward" in result.stdout
    assert "0.5 s driven" in result.stdout

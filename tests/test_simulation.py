"""Stepping the station, and resting objects asleep while the robot is far."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from youbot_drake.station.scenario import load_scenario
from youbot_drake.station.simulation import StationSimulation
from youbot_drake.station.station import make_station


def simulation(scenario, **kwargs):
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario))
    return StationSimulation(builder.Build(), station, scenario, **kwargs)


def object_positions(sim):
    return np.array([
        sim.plant.EvalBodyPoseInWorld(sim.plant_context, sim.plant.GetBodyByName(o.name)).translation()
        for o in sim.scenario.house.objects
    ])


def test_advance_to_steps_at_the_control_period():
    scenario = load_scenario("house_2022")
    sim = simulation(scenario)
    times = []
    sim.advance_to(0.3, on_step=lambda s: times.append(round(s.time, 9)))
    assert times == pytest.approx([0.0, 0.05, 0.1, 0.15, 0.2, 0.25])
    assert sim.time == pytest.approx(0.3)


def test_resting_objects_sleep_far_from_the_robot_and_agree_with_full_physics():
    scenario = load_scenario("house_2022")
    asleep, awake = simulation(scenario), simulation(scenario, sleep_objects=False)
    asleep.advance_to(3.0)
    awake.advance_to(3.0)
    assert all(asleep.sleep.asleep(asleep.plant_context))  # the start is > 1 m from the tables
    np.testing.assert_allclose(object_positions(asleep), object_positions(awake), atol=1e-3)


def test_robot_near_a_table_keeps_its_objects_awake():
    scenario = load_scenario("house_2022")
    scenario.robot_start.xy_m = [-3.0, -5.2]  # beside table 1, facing east
    scenario.robot_start.yaw_deg = 0.0
    sim = simulation(scenario)
    sim.advance_to(2.0)
    states = dict(zip((o.name for o in scenario.house.objects), sim.sleep.asleep(sim.plant_context)))
    near = ["yellowRectangle", "redCylinder", "redRectangle"]  # table 1's north rim, < 0.5 m away
    assert not any(states[n] for n in near), states
    assert states["greenRectangle"], states  # table 1's south rim, 0.95 m away
    table2 = [o.name for o in scenario.house.objects if o.table == "Table2"]
    assert all(states[n] for n in table2), states


def test_sleeping_objects_wake_when_the_robot_comes():
    scenario = load_scenario("house_2022")
    sim = simulation(scenario)
    sim.advance_to(1.0)
    assert all(sim.sleep.asleep(sim.plant_context))
    drive = sim.station.GetInputPort("youbot.drive_command")
    drive.FixValue(sim.station_context, [0.0, 0.3, 0.0])  # leftward: east along the tables
    sim.advance_to(6.0)
    states = dict(zip((o.name for o in scenario.house.objects), sim.sleep.asleep(sim.plant_context)))
    assert not states["yellowCylinder"], states  # on table 2, now beside the robot
    assert states["greenRectangle"], states  # table 1's far side, left behind


def contact_bodies(sim):
    """The bodies with geometry within 1 mm of another's that contact may use (with the
    proximity role, unfiltered)."""
    query = sim.scene_graph.get_query_output_port().Eval(sim.scene_graph_context)
    inspector = query.inspector()
    ids = [g for p in query.ComputeSignedDistancePairwiseClosestPoints(1e-3) for g in (p.id_A, p.id_B)]
    return {sim.plant.GetBodyFromFrameId(inspector.GetFrameId(g)).name() for g in ids}


def test_a_sleeping_object_is_out_of_contact_until_it_wakes():
    scenario = load_scenario("house_2022")
    sim = simulation(scenario)
    names = {o.name for o in scenario.house.objects}
    sim.advance_to(0.3)
    assert not any(sim.sleep.asleep(sim.plant_context))
    assert names <= contact_bodies(sim)  # settled on their supports
    sim.advance_to(1.0)
    assert all(sim.sleep.asleep(sim.plant_context))
    assert all(sim.sleep.out_of_contact(sim.scene_graph_context))
    assert not names & contact_bodies(sim)
    drive = sim.station.GetInputPort("youbot.drive_command")
    drive.FixValue(sim.station_context, [0.0, 0.3, 0.0])  # leftward: east along the tables
    sim.advance_to(6.0)
    states = dict(zip((o.name for o in scenario.house.objects), sim.sleep.out_of_contact(sim.scene_graph_context)))
    assert not states["yellowCylinder"] and states["greenRectangle"], states
    assert "yellowCylinder" in contact_bodies(sim)  # back on its supports
    assert "greenRectangle" not in contact_bodies(sim)
    # Woken, its own shape is filtered against the furniture again, as the station set it up.
    inspector = sim.scene_graph.get_query_output_port().Eval(sim.scene_graph_context).inspector()
    plant = sim.plant
    house = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("house"))
    (shape,) = [g for g in plant.GetCollisionGeometriesForBody(plant.GetBodyByName("yellowCylinder"))
                if inspector.GetName(g).endswith("yellowCylinder_collision")]
    assert inspector.GetProximityProperties(shape) is not None
    assert all(inspector.CollisionFiltered(shape, g) for g in house)

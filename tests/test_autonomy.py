"""The robot's program reads only the sensor ports its milestone allows."""

import pytest
from pydrake.systems.framework import DiagramBuilder

from youbot_drake.autonomy.diagram import (
    ALLOWED_SENSORS,
    LOCALIZATION_MILESTONE,
    WiringError,
    check_wiring,
    connect_autonomy,
    make_autonomy,
)
from youbot_drake.station.scenario import load_scenario
from youbot_drake.station.station import make_station


def inputs_of(system):
    return [system.get_input_port(i).get_name() for i in range(system.num_input_ports())]


@pytest.mark.parametrize("localization", sorted(LOCALIZATION_MILESTONE))
def test_the_autonomy_reads_only_what_its_milestone_allows(localization):
    milestone = LOCALIZATION_MILESTONE[localization]
    autonomy = make_autonomy(localization, 0.05)
    names = inputs_of(autonomy)
    assert names and set(names) <= ALLOWED_SENSORS[milestone]
    assert not any(n.startswith("ground_truth.") for n in names)
    if milestone != "1.i":
        assert "gps.position" not in names


def test_in_the_whole_diagram_every_autonomy_input_comes_from_an_allowed_station_port():
    scenario = load_scenario("house_2022")
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_station(scenario))
    autonomy = builder.AddNamedSystem("autonomy", make_autonomy("gps", scenario.control_period_s))
    connect_autonomy(builder, station, autonomy, "1.i")
    sources = {}
    for (in_system, in_index), (out_system, out_index) in builder.connection_map().items():
        if in_system.get_name() == "autonomy":
            port = in_system.get_input_port(in_index).get_name()
            sources[port] = (out_system.get_name(), out_system.get_output_port(out_index).get_name())
    assert set(sources) == set(inputs_of(autonomy))
    for port, (system, source) in sources.items():
        assert system == "station" and source == port and source in ALLOWED_SENSORS["1.i"]


def test_a_forbidden_port_is_refused():
    autonomy = make_autonomy("gps", 0.05)
    with pytest.raises(WiringError, match="1.ii does not let the robot read 'gps.position'"):
        check_wiring(autonomy, "1.ii")


def test_an_unknown_localization_is_refused():
    with pytest.raises(ValueError, match="unknown localization 'telepathy'.*gps"):
        make_autonomy("telepathy", 0.05)

"""The robot's program: estimation, mapping, planning, perception, manipulation and the
mission, and `diagram.make_autonomy`, which wires them into one Diagram. It reads only the
sensor ports the milestone allows; nothing here imports the station, the scenario, the
evaluation or the runs (tests/test_firewall.py checks)."""

"""Driving the youBot by hand in Meshcat, with the map building live as you drive.

`run_teleop(scenario, ...)` builds the station with Meshcat, the GPS milestone's estimator and
the mapper (the autonomy's own, on the sensors milestone 1.i allows) and the overlays, and
runs in real time until Ctrl-C (or `duration_s`). The `Teleop` system turns Meshcat's control
panel into the station's commands:

- the base: a key press drives it for `hold_s` (holding a key repeats it), at the speed of
  the "speed" slider; `KEYS` lists the keys;
- the arm: five joint sliders, or, after the mode button (M), the gripper tip's position in
  the base frame (x, y, z sliders), solved with Drake's InverseKinematics on the robot's own
  model (autonomy/manipulation/kinematics.py): the gripper pointing down where the arm can,
  else out and down at 45 deg, else straight out (`TIP_PITCHES_DEG`);
- the gripper: open (O) and close (C).

The panel is read through `visualization.Panel`, whose `press` counts a click as a browser's
key press would: tests drive the teleop through it.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.diagram import check_wiring, connect_autonomy, export_sensor_inputs, make_estimator
from youbot_drake.autonomy.manipulation.kinematics import IkFailure, YoubotKinematics
from youbot_drake.autonomy.mapping.mapper import Mapper

# Button name -> (JavaScript key code, the body twist's direction [forward, left, yaw]).
KEYS = {
    "forward (W)": ("KeyW", (1.0, 0.0, 0.0)),
    "back (S)": ("KeyS", (-1.0, 0.0, 0.0)),
    "left (A)": ("KeyA", (0.0, 1.0, 0.0)),
    "right (D)": ("KeyD", (0.0, -1.0, 0.0)),
    "turn left (Q)": ("KeyQ", (0.0, 0.0, 1.0)),
    "turn right (E)": ("KeyE", (0.0, 0.0, -1.0)),
}
STOP = "stop (X)"
OPEN, CLOSE = "gripper open (O)", "gripper close (C)"
ARM_MODE = "arm: joints / gripper tip (M)"
SPEED = "speed (m/s; turning: x 2 rad/s)"
JOINT_SLIDERS = tuple(f"arm joint {i} (deg)" for i in range(5))
TIP_SLIDERS = ("tip x (m, base)", "tip y (m, base)", "tip z (m, base)")
# The gripper's approach below the horizontal, tried in turn: a 5-joint arm points straight
# down only close in front of the base.
TIP_PITCHES_DEG = (90.0, 45.0, 0.0)


@dc.dataclass(frozen=True)
class TeleopSettings:
    hold_s: float = 0.6  # a key's autorepeat starts after about 0.5 s: holding it drives on
    speed_m_s: float = 0.3
    max_speed_m_s: float = 0.8


@dc.dataclass
class TeleopState:
    """The teleop's memory: click counts already acted on, the twist and until when it holds,
    the arm's mode and the last tip target, and the commands."""

    clicks: dict = dc.field(default_factory=dict)
    twist: np.ndarray = dc.field(default_factory=lambda: np.zeros(3))
    until_s: float = -math.inf
    tip_mode: bool = False
    tip: tuple | None = None
    arm: np.ndarray = dc.field(default_factory=lambda: np.array(ym.REST_POSE_RAD))
    gripper_m: float = ym.GRIPPER_OPEN_M
    message: str = ""


def add_controls(panel, settings: TeleopSettings, kinematics: YoubotKinematics) -> None:
    for name, (key, _) in KEYS.items():
        panel.add_button(name, key)
    for name, key in ((STOP, "KeyX"), (OPEN, "KeyO"), (CLOSE, "KeyC"), (ARM_MODE, "KeyM")):
        panel.add_button(name, key)
    panel.add_slider(SPEED, 0.05, settings.max_speed_m_s, 0.05, settings.speed_m_s)
    for name, value, (low, high) in zip(JOINT_SLIDERS, ym.REST_POSE_DEG, ym.ARM_LIMITS_RAD):
        panel.add_slider(name, math.degrees(low), math.degrees(high), 1.0, value)
    tip = kinematics.tip_in_base(ym.REST_POSE_RAD).translation()
    for name, value, (low, high) in zip(TIP_SLIDERS, tip, ((0.0, 0.7), (-0.5, 0.5), (-0.1, 0.7))):
        panel.add_slider(name, low, high, 0.01, float(np.clip(value, low, high)))


def _new_clicks(state: TeleopState, panel, name: str) -> int:
    count = panel.clicks(name)
    new = count - state.clicks.get(name, 0)
    state.clicks[name] = count
    return new


def step(state: TeleopState, t: float, panel, kinematics: YoubotKinematics,
         settings: TeleopSettings = TeleopSettings()) -> None:
    """One control period: the panel's new presses and slider values into the commands."""
    speed = panel.value(SPEED)
    for name, (_, direction) in KEYS.items():
        if _new_clicks(state, panel, name):
            state.twist = np.array(direction) * np.array([speed, speed, 2.0 * speed])
            state.until_s = t + settings.hold_s
    if _new_clicks(state, panel, STOP) or t > state.until_s:
        state.twist = np.zeros(3)
    if _new_clicks(state, panel, OPEN):
        state.gripper_m = ym.GRIPPER_OPEN_M
    if _new_clicks(state, panel, CLOSE):
        state.gripper_m = 0.0
    if _new_clicks(state, panel, ARM_MODE) % 2:
        state.tip_mode = not state.tip_mode
        state.tip = None
    if not state.tip_mode:
        state.arm = np.radians([panel.value(name) for name in JOINT_SLIDERS])
        return
    tip = tuple(panel.value(name) for name in TIP_SLIDERS)
    if tip == state.tip:
        return
    state.tip = tip
    q = tip_ik(kinematics, tip, state.arm)
    if q is None:
        state.message = f"the arm cannot put the gripper tip at {tip} m (base frame), pointing down, out or between"
    else:
        state.arm, state.message = q, ""


def tip_ik(kinematics: YoubotKinematics, tip, seed_q) -> np.ndarray | None:
    """Arm angles putting the gripper tip at `tip` (base frame), its approach turned towards the
    tip from the arm's J0 axis and pitched down by the first of TIP_PITCHES_DEG that solves."""
    d = np.asarray(tip, dtype=float)[:2] - kinematics.arm_base_in_base[:2]
    azimuth = math.atan2(d[1], d[0])
    for pitch in np.radians(TIP_PITCHES_DEG):
        approach = (math.cos(azimuth) * math.cos(pitch), math.sin(azimuth) * math.cos(pitch), -math.sin(pitch))
        # The fingers close across the arm's vertical plane (kinematics.solve); straight down,
        # any finger axis will do.
        fingers = (-approach[1], approach[0], 0.0) if math.hypot(*approach[:2]) > 1e-6 else None
        try:
            return kinematics.solve(tip, approach, fingers, seed_q=seed_q)
        except IkFailure:
            continue
    return None


class Teleop(LeafSystem):
    """Meshcat's panel (a visualization.Panel) in, the station's commands out:
    `youbot.drive_command` [3], `youbot.arm_command` [5], `youbot.gripper_command` [1], each a
    copy of its state, updated every control period."""

    def __init__(self, panel, period_s: float, kinematics: YoubotKinematics | None = None,
                 settings: TeleopSettings = TeleopSettings()):
        super().__init__()
        self._panel = panel
        self._kinematics = kinematics or YoubotKinematics()
        self._settings = settings
        add_controls(panel, settings, self._kinematics)
        self._state = self.DeclareAbstractState(AbstractValue.Make(TeleopState()))
        self._commands = {name: self.DeclareDiscreteState(value) for name, value in (
            ("drive_command", np.zeros(3)), ("arm_command", np.array(ym.REST_POSE_RAD)),
            ("gripper_command", [ym.GRIPPER_OPEN_M]))}
        for name, index in self._commands.items():
            self.DeclareStateOutputPort(f"youbot.{name}", index)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, 0.0, self._update)

    def teleop_state(self, context) -> TeleopState:
        return context.get_abstract_state(self._state).get_value()

    def _update(self, context, state):
        teleop = state.get_mutable_abstract_state(self._state).get_value()
        message = teleop.message
        step(teleop, context.get_time(), self._panel, self._kinematics, self._settings)
        if teleop.message and teleop.message != message:
            print(teleop.message, flush=True)
        for name, value in (("drive_command", teleop.twist), ("arm_command", teleop.arm),
                            ("gripper_command", [teleop.gripper_m])):
            state.get_mutable_discrete_state(self._commands[name]).SetFromVector(value)


def make_mapping(period_s: float):
    """The autonomy's estimator (GPS, 1.i) and mapper as one diagram, its inputs named like
    the station's sensors and its outputs like the autonomy's (`estimate.pose`, `map.grid`)."""
    builder = DiagramBuilder()
    estimator = builder.AddNamedSystem("estimator", make_estimator("gps", period_s))
    mapper = builder.AddNamedSystem("mapper", Mapper(period_s))
    for port in ("pose", "covariance"):
        builder.Connect(estimator.GetOutputPort(port), mapper.GetInputPort(port))
    export_sensor_inputs(builder, (estimator, mapper))
    builder.ExportOutput(estimator.GetOutputPort("pose"), "estimate.pose")
    builder.ExportOutput(mapper.GetOutputPort("grid"), "map.grid")
    diagram = builder.Build()
    diagram.set_name("mapping")
    return diagram


def build_teleop(scenario, meshcat, panel=None):
    """The station, the mapping, the overlays and the teleop in one simulation; returns
    (StationSimulation, Teleop)."""
    from youbot_drake.overlays import add_overlays
    from youbot_drake.station.simulation import StationSimulation
    from youbot_drake.station.station import make_station
    from youbot_drake.visualization import Panel

    panel = panel or Panel(meshcat)
    builder = DiagramBuilder()
    period = scenario.control_period_s
    station = builder.AddSystem(make_station(scenario, meshcat))
    mapping = builder.AddSystem(make_mapping(period))
    check_wiring(mapping, "1.i")
    connect_autonomy(builder, station, mapping, "1.i")
    add_overlays(builder, meshcat, station, mapping)
    teleop = builder.AddNamedSystem("teleop", Teleop(panel, period))
    for i in range(teleop.num_output_ports()):
        port = teleop.get_output_port(i)
        builder.Connect(port, station.GetInputPort(port.get_name()))
    return StationSimulation(builder.Build(), station, scenario), teleop


def bindings() -> str:
    keys = ", ".join(f"{code[-1]} {name.split(' (')[0]}" for name, (code, _) in KEYS.items())
    return (f"keys (click the 3D view first): {keys}, X stop; O / C open / close the gripper; M switches the arm "
            f"between joint sliders and the gripper tip's x, y, z (IK); the speed slider sets the speed")


def run_teleop(scenario, meshcat, duration_s: float | None = None, realtime_rate: float = 1.0) -> float:
    """Runs in real time until Ctrl-C (or duration_s simulated); returns the simulated time."""
    sim, _ = build_teleop(scenario, meshcat)
    sim.simulator.set_target_realtime_rate(realtime_rate)
    end = math.inf if duration_s is None else duration_s
    try:
        while sim.time < end - 1e-9:
            sim.advance_to(min(sim.time + 0.5, end))
    except KeyboardInterrupt:
        pass
    return sim.time


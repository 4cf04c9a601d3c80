"""Meshcat: the live view, its controls (pause, real-time rate) and the recorded replay
(one self-contained HTML file). What the robot thinks is drawn beside the world by
overlays.py."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer


# Where the view starts: above the south edge of a 15 m house, looking at its middle, so the
# whole house is in sight (the default camera sits at the origin, inside the walls).
OVERVIEW_CAMERA_M = ((0.0, -13.0, 14.0), (0.0, -1.0, 0.0))


def make_meshcat() -> Meshcat:
    """A Meshcat server on a free local port (so parallel runs and tests don't collide)."""
    meshcat = Meshcat(MeshcatParams(host="localhost", port=0))
    camera, target = OVERVIEW_CAMERA_M
    meshcat.SetCameraPose(camera, target)
    return meshcat


def visualizer_of(diagram) -> MeshcatVisualizer:
    (visualizer,) = [s for s in diagram.GetSystems() if isinstance(s, MeshcatVisualizer)]
    return visualizer


class Replay:
    """Records what a diagram's MeshcatVisualizer shows and writes it as one HTML file."""

    def __init__(self, diagram, meshcat: Meshcat):
        self._visualizer = visualizer_of(diagram)
        self._meshcat = meshcat
        self._visualizer.StartRecording(set_transforms_while_recording=False)

    def write(self, path: str | Path) -> Path:
        self._visualizer.StopRecording()
        self._visualizer.PublishRecording()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self._meshcat.StaticHtml())
        return path


class Panel:
    """Meshcat's control panel as the harness reads it: buttons (with their keys) by their
    click counts, sliders by their values. `press(name)` counts a click as the browser's would
    (for scripts and tests: Meshcat has no public way to click a button from Python)."""

    def __init__(self, meshcat: Meshcat):
        self.meshcat = meshcat
        self._pressed: dict[str, int] = {}

    def add_button(self, name: str, keycode: str = "") -> None:
        self.meshcat.AddButton(name, keycode)
        self._pressed[name] = 0

    def add_slider(self, name: str, low: float, high: float, step: float, value: float) -> float:
        return self.meshcat.AddSlider(name, low, high, step, value)

    def press(self, name: str, times: int = 1) -> None:
        self._pressed[name] += times

    def clicks(self, name: str) -> int:
        return self.meshcat.GetButtonClicks(name) + self._pressed[name]

    def value(self, name: str) -> float:
        return self.meshcat.GetSliderValue(name)

    def remove(self, *names: str) -> None:
        for name in names:
            if name in self._pressed:
                self.meshcat.DeleteButton(name, strict=False)
                del self._pressed[name]
            else:
                self.meshcat.DeleteSlider(name, strict=False)


PAUSE_BUTTON = "Pause / resume (space)"
RATE_SLIDER = "Real-time rate (0: as fast as it goes)"


class InteractiveControls:
    """A pause/resume button and a real-time-rate slider in Meshcat's control panel, for a
    live run: `on_step(sim)` (a StationSimulation's hook, called every control period) holds
    the run while it is paused and paces it at the slider's rate."""

    def __init__(self, panel: Panel, max_rate: float = 4.0):
        self.panel = panel
        panel.add_button(PAUSE_BUTTON, "Space")
        panel.add_slider(RATE_SLIDER, 0.0, max_rate, 0.1, 0.0)
        self._rate = 0.0

    def paused(self) -> bool:
        """An odd number of clicks so far: paused."""
        return self.panel.clicks(PAUSE_BUTTON) % 2 == 1

    def on_step(self, sim) -> None:
        if self.paused():
            while self.paused():
                time.sleep(0.05)
            sim.simulator.ResetStatistics()  # pace from now, not from before the pause
        rate = self.panel.value(RATE_SLIDER)
        if rate != self._rate:
            self._rate = rate
            sim.simulator.set_target_realtime_rate(rate)
            sim.simulator.ResetStatistics()

    def close(self) -> None:
        self.panel.remove(PAUSE_BUTTON, RATE_SLIDER)


def keep_serving(meshcat: Meshcat, stdin=None) -> bool:
    """After a live run: keeps the Meshcat server up until Ctrl-C, so a person can look
    around, if there is a terminal to press it in (never waits without one). Returns whether
    it waited."""
    stdin = sys.stdin if stdin is None else stdin
    if not stdin.isatty():
        return False
    print(f"Meshcat is still at {meshcat.web_url()}: press Ctrl-C to quit", flush=True)
    try:
        while True:
            time.sleep(0.2)
    except KeyboardInterrupt:
        print("", flush=True)
    return True

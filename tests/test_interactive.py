"""Live runs in Meshcat: the pause button, the real-time-rate slider, and staying up at the end
only when there is a terminal (visualization.py)."""

import io
import subprocess
import sys
import threading
import time
import types

from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import ConstantVectorSource

from youbot_drake import visualization
from youbot_drake.visualization import PAUSE_BUTTON, RATE_SLIDER, InteractiveControls, Panel, keep_serving, make_meshcat


def controls():
    meshcat = make_meshcat()
    sim = types.SimpleNamespace(simulator=Simulator(ConstantVectorSource([0.0])))
    return meshcat, InteractiveControls(Panel(meshcat)), sim


def test_the_panel_has_the_pause_button_and_the_rate_slider():
    meshcat, _, _ = controls()
    assert PAUSE_BUTTON in meshcat.GetButtonNames() and RATE_SLIDER in meshcat.GetSliderNames()


def test_the_rate_slider_paces_the_simulator():
    meshcat, c, sim = controls()
    c.on_step(sim)
    assert sim.simulator.get_target_realtime_rate() == 0.0  # as fast as it goes
    meshcat.SetSliderValue(RATE_SLIDER, 2.0)
    c.on_step(sim)
    assert sim.simulator.get_target_realtime_rate() == 2.0


def test_a_click_pauses_the_run_and_the_next_resumes_it():
    _, c, sim = controls()
    c.panel.press(PAUSE_BUTTON)
    assert c.paused()
    resumed = []

    def resume():  # a person clicking again a moment later (Meshcat itself is called only here)
        time.sleep(0.3)
        resumed.append(True)
        c.panel.press(PAUSE_BUTTON)

    threading.Thread(target=resume).start()
    c.on_step(sim)  # held until the second click
    assert resumed and not c.paused()


def test_it_never_waits_without_a_terminal(capsys):
    assert keep_serving(make_meshcat(), stdin=io.StringIO()) is False
    assert capsys.readouterr().out == ""


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_with_a_terminal_it_stays_up_until_ctrl_c_and_says_so(capsys, monkeypatch):
    def ctrl_c(seconds):
        raise KeyboardInterrupt

    monkeypatch.setattr(visualization.time, "sleep", ctrl_c)
    meshcat = make_meshcat()
    assert keep_serving(meshcat, stdin=_Terminal()) is True
    out = capsys.readouterr().out
    assert meshcat.web_url() in out and "Ctrl-C" in out


def test_explore_with_meshcat_and_no_terminal_exits_at_the_end(tmp_path):
    result = subprocess.run([sys.executable, "-m", "youbot_drake", "explore", "--max-sim-time", "1", "--meshcat",
                             "--out", str(tmp_path / "out")], stdin=subprocess.DEVNULL, capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 1, result.stderr  # stopped at the time limit, as asked
    assert "Meshcat: http://" in result.stdout and "Ctrl-C" not in result.stdout

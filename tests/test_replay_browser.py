"""A recorded replay, opened in headless Chromium, shows the overlays: the map from above.

Chromium comes from Debian's packages (`.ci/run` installs it on a fresh machine); WebGL runs
in software (SwiftShader). The replay's animation plays during Chromium's virtual time.
"""

import shutil
import subprocess
import sys
import tempfile

import numpy as np
import pytest
from PIL import Image

from youbot_drake.overlays import FREE_RGB

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


WINDOW = (800, 600)


def screenshot(html, png, virtual_time_ms=6000):
    """Chromium's screenshot of html after virtual_time_ms of its clock. The timeout only
    guards against a hang: alone on this machine a shot takes under a minute, while sharing
    two cores with four other runs it took over five."""
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run([CHROMIUM, "--headless=new", "--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
                        "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                        "--disable-sync", "--no-first-run", f"--user-data-dir={profile}", f"--window-size={WINDOW[0]},{WINDOW[1]}",
                        f"--virtual-time-budget={virtual_time_ms}", f"--screenshot={png}", html.as_uri()],
                       capture_output=True, timeout=1800, check=True)


def map_coloured(rgb: np.ndarray) -> np.ndarray:
    """Pixels of the map's free colour (light blue, however lit): blue well above red."""
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    return (b - r > 40) & (b > 120) & (g > r)


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (.ci/run installs it: apt-get install chromium)")
def test_a_recorded_replay_renders_the_map_from_above(tmp_path):
    replay = tmp_path / "replay.html"
    run = subprocess.run([sys.executable, "-m", "youbot_drake", "explore", "--localization", "gps", "--max-sim-time",
                          "12", "--out", str(tmp_path / "out"), "--record", str(replay)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode in (0, 1), run.stderr  # 1: stopped at the time limit, as asked
    shot = tmp_path / "shot.png"
    screenshot(replay, shot)
    rgb = np.asarray(Image.open(shot).convert("RGB"))
    assert rgb.shape == (WINDOW[1], WINDOW[0], 3)
    assert rgb.std() > 10  # not blank
    # The map's free cells seen from the overview camera above the house: thousands of pixels
    # (the world alone is grey: 24 of 1200 x 800 in the replay without overlays).
    assert map_coloured(rgb).sum() > 2000, map_coloured(rgb).sum()
    assert FREE_RGB[2] - FREE_RGB[0] > 40  # the test's colour rule holds for the map's colour

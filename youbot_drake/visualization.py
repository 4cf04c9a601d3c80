"""Meshcat: the live view and the recorded replay (one self-contained HTML file)."""

from __future__ import annotations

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

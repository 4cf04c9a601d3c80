"""Meshcat: the live view and the recorded replay (one self-contained HTML file)."""

from __future__ import annotations

from pathlib import Path

from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer


def make_meshcat() -> Meshcat:
    """A Meshcat server on a free local port (so parallel runs and tests don't collide)."""
    return Meshcat(MeshcatParams(host="localhost", port=0))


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

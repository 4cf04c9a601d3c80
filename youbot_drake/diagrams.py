"""Drawings of the built systems, for diagrams/: `python -m youbot_drake.diagrams DIR`.

Each drawing is Graphviz text from Drake's `GetGraphvizString`, with Drake's per-process
system ids renumbered in order of appearance and the connections sorted, so that the same
diagram gives the same text;
a test compares the committed files with freshly built ones. Where Graphviz's `dot` is
installed, an SVG is written beside each .dot file. The drawings: the station (the world), the
autonomy (the robot's program for the whole mission: estimator, mapper, planner, mission) and
the mission's transition table. Each scenario's house plan is drawn too.
"""

import re
import shutil
import subprocess
import sys
from pathlib import Path

from youbot_drake.autonomy.diagram import make_autonomy
from youbot_drake.autonomy.mission.transitions import graphviz as mission_graphviz
from youbot_drake.pictures import save_house_plan
from youbot_drake.station.scenario import available_scenarios, load_scenario
from youbot_drake.station.station import make_station


def stable_graphviz(diagram, max_depth: int = 1) -> str:
    text = diagram.GetGraphvizString(max_depth=max_depth)
    ids: dict[str, str] = {}

    def renumber(match: re.Match) -> str:
        return match.group(1) + ids.setdefault(match.group(2), str(len(ids)))

    text = re.sub(r"(\b_|\bs|clusters|cluster)(\d+)(?=\D)", renumber, text)
    # Drake lists a diagram's connections in no fixed order: sort each run of edges.
    lines, out, edges = text.splitlines(keepends=True), [], []
    for line in lines:
        if " -> " in line:
            edges.append(line)
            continue
        out += sorted(edges) + [line]
        edges = []
    return "".join(out + sorted(edges))


def drawings() -> dict[str, str]:
    """File stem -> Graphviz text, for every drawing in diagrams/."""
    scenario = load_scenario("house_2022")
    camera = scenario.sensors.camera
    autonomy = make_autonomy("gps", scenario.control_period_s, manipulation=True,
                             num_camera_points=camera.depth_width_px * camera.depth_height_px)
    return {
        "station": stable_graphviz(make_station(scenario)),
        "autonomy": stable_graphviz(autonomy),
        "mission": mission_graphviz(),
    }


def write(folder: Path) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    dot = shutil.which("dot")
    for stem, text in drawings().items():
        path = folder / f"{stem}.dot"
        path.write_text(text)
        written.append(path)
        if dot:
            svg = path.with_suffix(".svg")
            subprocess.run([dot, "-Tsvg", str(path), "-o", str(svg)], check=True)
            written.append(svg)
    if not dot:
        print("(Graphviz's dot is not installed: wrote .dot files only)")
    for name in available_scenarios():
        path = folder / f"{name}.png"
        save_house_plan(load_scenario(name), path)
        written.append(path)
    return written


if __name__ == "__main__":
    for p in write(Path(sys.argv[1] if len(sys.argv) > 1 else "diagrams")):
        print(f"wrote {p}")

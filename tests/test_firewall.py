"""The firewall in the tree: the robot's program imports nothing of the world it is dropped in.

Nothing under youbot_drake/autonomy/ may import the station (the simulated world, the scenario
file, the house), the evaluation (ground truth) or the runs (the harness). Checked on the
source, so an import inside a function counts as much as one at the top.
"""

import ast
from pathlib import Path

import pytest

AUTONOMY = Path(__file__).resolve().parents[1] / "youbot_drake" / "autonomy"
FORBIDDEN = ("youbot_drake.station", "youbot_drake.evaluation", "youbot_drake.runs", "youbot_drake.cli",
             "youbot_drake.scripted", "youbot_drake.visualization", "youbot_drake.pictures",
             "youbot_drake.diagrams", "youbot_drake.overlays", "youbot_drake.teleop")


def imported_modules(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            if node.level:  # a relative import: resolve it against the module's package
                package = path.relative_to(AUTONOMY.parents[1]).with_suffix("").parts[:-node.level]
                names.append(".".join((*package, node.module)))
            else:
                names.append(node.module)
            names += [f"{node.module}.{alias.name}" for alias in node.names]
    return names


def forbidden_imports(path: Path) -> list[str]:
    return [n for n in imported_modules(path) if any(n == f or n.startswith(f + ".") for f in FORBIDDEN)]


SOURCES = sorted(AUTONOMY.rglob("*.py"))


def test_autonomy_has_modules():
    assert len(SOURCES) > 20


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(AUTONOMY)))
def test_autonomy_imports_no_world(path):
    assert forbidden_imports(path) == []


def test_the_check_catches_a_forbidden_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from youbot_drake.station.scenario import load_scenario\n"
                   "import youbot_drake.evaluation.true_map\nimport numpy\n")
    assert set(forbidden_imports(bad)) == {"youbot_drake.station.scenario",
                                           "youbot_drake.station.scenario.load_scenario",
                                           "youbot_drake.evaluation.true_map"}

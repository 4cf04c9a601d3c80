"""The drawings in diagrams/ are the diagrams the code builds (`make diagrams` redraws them)."""

from pathlib import Path

import pytest

from youbot_drake.diagrams import drawings

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"


@pytest.mark.parametrize("stem, text", sorted(drawings().items()))
def test_committed_drawing_matches_the_built_diagram(stem, text):
    committed = DIAGRAMS / f"{stem}.dot"
    assert committed.is_file(), f"{committed} is missing: run `make diagrams`"
    assert committed.read_text() == text, f"{committed} is out of date: run `make diagrams`"

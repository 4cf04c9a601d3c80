"""The mission's transition table."""

import pytest

from youbot_drake.autonomy.mission.transitions import (
    FINAL_PHASES,
    INITIAL_PHASE,
    TRANSITIONS,
    UnknownTransition,
    graphviz,
    next_phase,
    phases,
)


def test_exploration_ends_when_no_frontier_is_left():
    assert next_phase("explore", "no_reachable_frontier") == "navigation_finished"


def test_an_event_a_phase_does_not_expect_is_an_error():
    with pytest.raises(UnknownTransition, match="'navigation_finished'.*'no_reachable_frontier'"):
        next_phase("navigation_finished", "no_reachable_frontier")


def test_every_phase_is_reachable_from_the_start_and_every_non_final_phase_can_leave():
    reachable, frontier = {INITIAL_PHASE}, [INITIAL_PHASE]
    while frontier:
        p = frontier.pop()
        for t in TRANSITIONS:
            if t.source == p and t.target not in reachable:
                reachable.add(t.target)
                frontier.append(t.target)
    assert reachable == set(phases())
    sources = {t.source for t in TRANSITIONS}
    assert all(p in sources for p in phases() if p not in FINAL_PHASES)


def test_the_drawing_shows_every_transition():
    text = graphviz()
    for t in TRANSITIONS:
        assert f'"{t.source}" -> "{t.target}"' in text

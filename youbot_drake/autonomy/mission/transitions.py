"""The mission's phases and transitions, as data.

A phase handler returns an event name; the table says where each (phase, event) leads.
`make diagrams` draws this table (diagrams/mission.dot), so the picture is the code.
"""

import dataclasses as dc


@dc.dataclass(frozen=True)
class Transition:
    source: str
    event: str
    target: str


# The course's seed mission: explore -> navigation finished -> find tables -> find target ->
# model tables -> grasp/place loop -> done; the loop stages objects on the platform (pick ->
# stage -> fetch -> pick ...) and carries them all at once (carry -> place -> unstage -> carry ...). An exploration run ends at navigation_finished;
# the whole mission goes on from there (mission/manipulate.py has the later phases).
TRANSITIONS = (
    Transition("localize", "localized", "explore"),
    Transition("explore", "no_reachable_frontier", "navigation_finished"),
    Transition("navigation_finished", "manipulate", "find_tables"),
    Transition("find_tables", "tables_found", "inspect_tables"),
    Transition("find_tables", "no_tables", "failed"),
    Transition("inspect_tables", "source_found", "model_table"),
    Transition("inspect_tables", "target_found", "fetch"),
    Transition("inspect_tables", "no_target", "failed"),
    Transition("model_table", "modelled", "inspect_tables"),
    Transition("model_table", "objects_found", "fetch"),
    Transition("model_table", "no_objects", "done"),
    Transition("fetch", "at_object", "pick"),
    Transition("fetch", "nothing_left", "done"),
    Transition("fetch", "unload", "unstage"),
    # Both tables (mission/packed.py): the easy table done, the packed one is modelled next,
    # and again after a pick from it that may have moved the neighbours (packed.after_pick).
    Transition("fetch", "next_table", "model_table"),
    Transition("fetch", "remodel", "model_table"),
    Transition("pick", "grasped", "carry"),
    Transition("pick", "to_platform", "stage"),
    Transition("pick", "missed", "fetch"),
    Transition("stage", "staged", "fetch"),
    Transition("stage", "not_staged", "carry"),
    Transition("carry", "at_place", "place"),
    Transition("carry", "unreachable", "failed"),
    Transition("place", "placed", "fetch"),
    Transition("place", "placed_more", "unstage"),
    Transition("place", "unreachable", "failed"),
    Transition("unstage", "unstaged", "carry"),
    Transition("unstage", "emptied", "fetch"),
)
INITIAL_PHASE = "localize"
FINAL_PHASES = ("navigation_finished", "done", "failed")


class UnknownTransition(RuntimeError):
    pass


def next_phase(phase: str, event: str, transitions=TRANSITIONS) -> str:
    for t in transitions:
        if t.source == phase and t.event == event:
            return t.target
    raise UnknownTransition(f"no transition from phase {phase!r} on event {event!r}")


def phases(transitions=TRANSITIONS) -> list[str]:
    seen = [INITIAL_PHASE]
    for t in transitions:
        for p in (t.source, t.target):
            if p not in seen:
                seen.append(p)
    return seen


def graphviz(transitions=TRANSITIONS) -> str:
    lines = ["digraph mission {", "  rankdir=LR;", '  node [shape=box, style=rounded, fontname="Helvetica"];',
             '  start [shape=point];', f'  start -> "{INITIAL_PHASE}";']
    for p in phases(transitions):
        shape = ", peripheries=2" if p in FINAL_PHASES else ""
        lines.append(f'  "{p}" [label="{p.replace("_", " ")}"{shape}];')
    for t in transitions:
        lines.append(f'  "{t.source}" -> "{t.target}" [label="{t.event.replace("_", " ")}", fontsize=10];')
    lines.append("}")
    return "\n".join(lines) + "\n"

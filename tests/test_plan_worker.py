"""Plans on the second core (planning/plan_worker.py): the worker process runs jobs and hands back
their results or their failures, the map goes there as its classes, and a plan asked for at one
tick is taken at a later one, the same as if it were worked out at once."""

import math
import pickle

import numpy as np
import pytest

from synthetic_maps import room_with_table
from youbot_drake.autonomy.mapping.occupancy_grid import OccupancyGrid
from youbot_drake.autonomy.planning import plan_worker
from youbot_drake.autonomy.planning.explore import Explorer, ExploreSettings, route_to_next_goal
from youbot_drake.autonomy.planning.frontiers import frontier_mask
from youbot_drake.planar import compose


def test_the_worker_hands_back_results_in_any_order_asked_and_again():
    worker = plan_worker.shared()
    first = worker.submit(math.hypot, 3.0, 4.0)
    second = worker.submit(divmod, 17, 5)
    assert worker.result(second) == (3, 2)
    assert worker.result(first) == 5.0
    assert worker.result(first) == 5.0  # a copy of a state may take its ticket again
    with pytest.raises(plan_worker.PlanWorkerError, match="no planning job"):
        worker.result(second + 1)


def test_a_job_that_fails_raises_in_the_simulation_with_the_workers_traceback():
    worker = plan_worker.shared()
    ticket = worker.submit(math.sqrt, -1.0)
    with pytest.raises(plan_worker.PlanWorkerError, match="math domain error"):
        worker.result(ticket)
    assert worker.result(worker.submit(math.sqrt, 4.0)) == 2.0  # the worker goes on


def test_a_dead_worker_is_named_and_the_next_planner_gets_another(monkeypatch):
    worker = plan_worker.PlanWorker()
    worker._process.kill()
    worker._process.wait()
    with pytest.raises(plan_worker.PlanWorkerError, match="planning worker"):
        worker.result(worker.submit(math.sqrt, 4.0))
    monkeypatch.setattr(plan_worker, "_shared", worker)
    assert plan_worker.shared() is not worker


def test_the_maps_classes_are_the_maps_and_a_sixteenth_of_its_bytes():
    grid = OccupancyGrid()
    rng = np.random.default_rng(0)
    grid.logodds[:] = rng.uniform(grid.settings.min_logodds, grid.settings.max_logodds, grid.shape)
    twin = grid.classes().grid()
    for kind in ("occupied", "free", "unknown"):
        np.testing.assert_array_equal(getattr(twin, kind)(), getattr(grid, kind)())
    assert twin.lower_left_xy == grid.lower_left_xy
    assert len(pickle.dumps(grid.classes())) < len(pickle.dumps(grid)) / 12


def test_a_plan_is_taken_at_its_latency_and_is_the_plan_of_the_tick_it_was_asked_at():
    grid = room_with_table(unknown_corner=True)
    pose = np.array([0.5, -1.0, 0.0])
    s = ExploreSettings(plan_latency_s=0.4)
    explorer = Explorer(s, grid.resolution_m)
    twist, finished = explorer.step(grid, pose, 0.0, s)
    # Asked for, not taken: the robot waits for its first plan.
    assert explorer.goal_cell is None and not finished and not np.any(twist)
    frontier = frontier_mask(grid) & ~explorer.seen(grid.shape)
    expected = route_to_next_goal(grid, pose, s, explorer.blacklist, frontier, None)
    t = 0.05
    while t < s.plan_latency_s - 1e-9:
        explorer.step(grid, pose, t, s)
        assert explorer.goal_cell is None
        t += 0.05
    twist, finished = explorer.step(grid, pose, t, s)
    assert explorer.goal_cell == expected.goal_cell and not finished and np.any(twist)
    np.testing.assert_array_equal(explorer.waypoints, expected.waypoints)
    # Worked out at once (latency 0, the default), the same plan in the first tick.
    at_once = ExploreSettings()
    inline = Explorer(at_once, grid.resolution_m)
    inline.step(grid, pose, 0.0, at_once)
    assert inline.goal_cell == expected.goal_cell
    np.testing.assert_array_equal(inline.waypoints, expected.waypoints)


def test_a_plan_is_planned_from_where_the_robot_will_be_when_it_lands():
    grid = room_with_table(unknown_corner=True)
    pose = np.array([0.5, -1.0, 0.3])
    s = ExploreSettings(plan_latency_s=0.4)
    explorer = Explorer(s, grid.resolution_m)
    explorer.twist = np.array([0.4, 0.1, 0.5])  # what it was doing: held for the latency
    explorer.step(grid, pose, 0.0, s)
    ahead = compose(pose, np.array([0.4, 0.1, 0.5]) * s.plan_latency_s)
    t = 0.0
    while explorer.goal_cell is None:
        t += 0.05
        explorer.step(grid, pose, t, s)
    assert t == pytest.approx(s.plan_latency_s)
    np.testing.assert_allclose(explorer.waypoints[0], ahead[:2])
    assert np.linalg.norm(ahead[:2] - pose[:2]) == pytest.approx(np.hypot(0.4, 0.1) * s.plan_latency_s)
    # The next plan is asked for a latency before the replan period is up, and lands on time.
    landed = t
    while explorer.pending is None:
        t += 0.05
        explorer.step(grid, pose, t, s)
    assert t == pytest.approx(landed + s.replan_period_s - s.plan_latency_s)

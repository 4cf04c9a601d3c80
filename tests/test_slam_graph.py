"""Milestone 1.iv's pose graph (estimation/slam_graph.py): a synthetic loop with drift."""

import math

import numpy as np
import pytest

from youbot_drake.autonomy.estimation.slam_graph import Edge, chi2, optimize
from youbot_drake.planar import compose, relative, wrap_angle


def square_loop(side_m=4.0, step_m=0.5):
    """The true poses of a robot driving a square and back to its start, facing along its path."""
    poses = []
    for k, heading in enumerate([0.0, math.pi / 2, math.pi, -math.pi / 2]):
        corner = np.array([[0, 0], [side_m, 0], [side_m, side_m], [0, side_m]][k], float)
        for t in np.arange(0.0, side_m, step_m):
            poses.append([corner[0] + t * math.cos(heading), corner[1] + t * math.sin(heading), heading])
    poses.append([0.0, 0.0, 2 * math.pi])
    return np.array(poses)


def test_the_graph_closes_a_loop_that_odometry_drifted_around():
    rng = np.random.default_rng(3)
    true = square_loop()
    n = len(true)
    odometry_std = np.array([0.01, 0.01, math.radians(1.0)])
    steps = [relative(true[k], true[k + 1]) + rng.normal(0, 1, 3) * odometry_std for k in range(n - 1)]
    # A bias too: the wheels slip the same way on every turn.
    steps = [s + np.array([0.0, 0.0, math.radians(0.8)]) for s in steps]
    drifted = [true[0]]
    for s in steps:
        drifted.append(compose(drifted[-1], s))
    drifted = np.array(drifted)
    info = np.diag(1 / odometry_std**2)
    edges = [Edge(k, k + 1, s, info) for k, s in enumerate(steps)]
    drift_before = np.linalg.norm(drifted[-1, :2] - true[-1, :2])
    assert drift_before > 0.5  # the loop does not close by itself
    # The closure: the last pose matched against the map at the start, to a centimetre.
    closure = Edge(0, n - 1, relative(true[0], true[-1]), np.diag([1e4, 1e4, 1e4]), loop=True)
    optimized = optimize(drifted, edges + [closure])
    errors = np.linalg.norm(optimized[:, :2] - true[:, :2], axis=1)
    assert errors[-1] < 0.02
    assert errors.max() < 0.25 * drift_before
    yaw_before = np.abs(wrap_angle(drifted[:, 2] - true[:, 2])).max()
    assert np.abs(wrap_angle(optimized[:, 2] - true[:, 2])).max() < 0.25 * yaw_before
    np.testing.assert_array_equal(optimized[0], true[0])  # the start is held
    assert chi2(optimized, edges + [closure]) < 0.01 * chi2(drifted, edges + [closure])


def test_a_graph_without_a_closure_keeps_its_chain():
    true = square_loop()
    edges = [Edge(k, k + 1, relative(true[k], true[k + 1]), np.eye(3) * 100) for k in range(len(true) - 1)]
    np.testing.assert_allclose(optimize(true, edges), true, atol=1e-9)


@pytest.mark.parametrize("n", [1, 2])
def test_tiny_graphs(n):
    poses = np.zeros((n, 3))
    assert optimize(poses, []).shape == (n, 3)

"""Milestone 1.iv's pose graph: keyframe poses as nodes, relative-pose measurements as edges
(odometry and scan matches between consecutive keyframes, loop closures between distant ones),
optimised by sparse nonlinear least squares (scipy.optimize.least_squares, trust region
reflective, with the Jacobian's sparsity given).

An edge (i, j, z, information) says that node j seen from node i is z = (dx, dy, dyaw) in i's
frame (planar.relative), with that 3 x 3 information; its residual is
L^T (relative(x_i, x_j) - z), yaw wrapped, L L^T = information. Node 0 is held where it is:
the map frame is the start pose, known exactly.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from scipy import sparse
from scipy.optimize import least_squares

from youbot_drake.planar import relative, wrap_angle


@dc.dataclass(frozen=True)
class Edge:
    i: int
    j: int
    z: np.ndarray  # (3,) node j in node i's frame
    information: np.ndarray  # (3, 3)
    loop: bool = False  # a loop closure (not between consecutive keyframes)


def edge_residual(xi, xj, edge: Edge, root: np.ndarray) -> np.ndarray:
    """root^T (relative(xi, xj) - z), yaw wrapped."""
    e = relative(xi, xj) - edge.z
    e[2] = wrap_angle(e[2])
    return root.T @ e


def _root(information) -> np.ndarray:
    """L with L L^T = information (a tiny floor keeps an unobserved direction from being singular)."""
    info = np.asarray(information, dtype=float)
    return np.linalg.cholesky(info + 1e-9 * np.eye(3) * max(np.trace(info), 1.0))


def optimize(poses, edges: list[Edge], max_nfev: int = 50) -> np.ndarray:
    """The node poses (N, 3) that best satisfy the edges, node 0 fixed; from poses (N, 3)."""
    poses = np.asarray(poses, dtype=float)
    n = len(poses)
    if n < 2 or not edges:
        return poses.copy()
    roots = [_root(e.information) for e in edges]
    pairs = np.array([(e.i, e.j) for e in edges])
    z = np.array([e.z for e in edges])
    lower = np.array([r.T for r in roots])  # (m, 3, 3): the residual is lower @ error

    def unpack(v):
        return np.vstack([poses[:1], v.reshape(n - 1, 3)])

    def residuals(v):
        x = unpack(v)
        xi, xj = x[pairs[:, 0]], x[pairs[:, 1]]
        c, s = np.cos(xi[:, 2]), np.sin(xi[:, 2])
        dx, dy = xj[:, 0] - xi[:, 0], xj[:, 1] - xi[:, 1]
        err = np.column_stack([c * dx + s * dy, -s * dx + c * dy, xj[:, 2] - xi[:, 2]]) - z
        err[:, 2] = wrap_angle(err[:, 2])
        return np.einsum("mab,mb->ma", lower, err).ravel()

    def jacobian(v):
        x = unpack(v)
        xi, xj = x[pairs[:, 0]], x[pairs[:, 1]]
        c, s = np.cos(xi[:, 2]), np.sin(xi[:, 2])
        dx, dy = xj[:, 0] - xi[:, 0], xj[:, 1] - xi[:, 1]
        m = len(edges)
        # d err / d xi and d err / d xj, (m, 3, 3).
        a = np.zeros((m, 3, 3))
        a[:, 0, 0], a[:, 0, 1], a[:, 0, 2] = -c, -s, -s * dx + c * dy
        a[:, 1, 0], a[:, 1, 1], a[:, 1, 2] = s, -c, -c * dx - s * dy
        a[:, 2, 2] = -1.0
        b = np.zeros((m, 3, 3))
        b[:, 0, 0], b[:, 0, 1] = c, s
        b[:, 1, 0], b[:, 1, 1] = -s, c
        b[:, 2, 2] = 1.0
        a, b = lower @ a, lower @ b
        rows, cols, values = [], [], []
        base_rows = (np.arange(m) * 3)[:, None, None] + np.arange(3)[None, :, None]
        for block, nodes in ((a, pairs[:, 0]), (b, pairs[:, 1])):
            keep = nodes > 0  # node 0 is fixed
            col = ((nodes - 1) * 3)[:, None, None] + np.arange(3)[None, None, :]
            r = np.broadcast_to(base_rows, block.shape)[keep]
            cc = np.broadcast_to(col, block.shape)[keep]
            rows.append(r.ravel()), cols.append(cc.ravel()), values.append(block[keep].ravel())
        return sparse.csr_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))),
                                 shape=(3 * m, 3 * (n - 1)))

    result = least_squares(residuals, poses[1:].ravel(), jac=jacobian, method="trf", x_scale="jac",
                           max_nfev=max_nfev, tr_solver="lsmr")
    return unpack(result.x)


def chi2(poses, edges: list[Edge]) -> float:
    """The sum of squared residuals of all edges at poses."""
    return float(sum(np.sum(edge_residual(poses[e.i], poses[e.j], e, _root(e.information)) ** 2) for e in edges))

"""Where one step's beacon ranges put the robot, alone: least-squares trilateration.

This is the baseline the particle filter is measured against, and the filter's way to place
particles from scratch (at the start, and when it has lost the robot).

The beacons give 3-D ranges from the base centre (BASE_HEIGHT_M above the floor) to beacons
at their own height, so a planar solution works with horizontal ranges
sqrt(r^2 - dz^2): without that correction a 2-D estimate is biased (docs/robot.md). The least
squares itself runs on the 3-D ranges (a few Gauss-Newton steps from a linear solution).

How many beacons are needed:
- 3 or more heard: a unique solution when they are not collinear.
- 2 heard: the two range circles cross twice; with `guess_xy` the crossing nearer the guess is
  returned (the filter's estimate picks the side), without one there is no answer.
- fewer: no answer.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from youbot_drake.youbot_model import BASE_HEIGHT_M

GAUSS_NEWTON_STEPS = 3


class Trilateration(NamedTuple):
    xy: np.ndarray  # [2] (m)
    covariance: np.ndarray  # [2, 2] (m^2), from the range noise and the beacons' geometry
    residual_rms_m: float  # RMS of the 3-D range residuals (0 with 2 beacons: no redundancy)


def height_offsets(beacons_xyz, base_height_m: float = BASE_HEIGHT_M) -> np.ndarray:
    """dz [n] (m) between the base centre and each beacon."""
    return base_height_m - np.asarray(beacons_xyz, dtype=float).reshape(-1, 3)[:, 2]


def horizontal_ranges(ranges, beacons_xyz, base_height_m: float = BASE_HEIGHT_M) -> np.ndarray:
    """sqrt(r^2 - dz^2) per beacon (NaN stays NaN; a range shorter than dz gives 0)."""
    dz = height_offsets(beacons_xyz, base_height_m)
    r = np.asarray(ranges, dtype=float)
    return np.sqrt(np.maximum(r * r - dz * dz, 0.0))


def predicted_ranges(xy, beacons_xyz, base_height_m: float = BASE_HEIGHT_M) -> np.ndarray:
    """3-D ranges [..., n] from base centres at xy [..., 2] to every beacon."""
    beacons = np.asarray(beacons_xyz, dtype=float).reshape(-1, 3)
    dz = base_height_m - beacons[:, 2]
    d = np.asarray(xy, dtype=float)[..., None, :] - beacons[:, :2]
    return np.sqrt(np.einsum("...i,...i->...", d, d) + dz * dz)


def circle_intersections(c0, r0: float, c1, r1: float) -> np.ndarray:
    """The crossings [2, 2] of two circles; the closest approach (twice) when they miss."""
    c0, c1 = np.asarray(c0, dtype=float), np.asarray(c1, dtype=float)
    d_vec = c1 - c0
    d = float(np.hypot(*d_vec))
    if d == 0.0:
        raise ValueError("two beacons at the same place")
    u = d_vec / d
    along = (d * d + r0 * r0 - r1 * r1) / (2 * d)
    across = np.sqrt(max(r0 * r0 - along * along, 0.0))
    base = c0 + along * u
    normal = np.array([-u[1], u[0]])
    return np.stack([base + across * normal, base - across * normal])


def trilaterate(ranges, beacons_xyz, base_height_m: float = BASE_HEIGHT_M, guess_xy=None,
                range_std_m: float = 0.01) -> Trilateration | None:
    """Least-squares position from one step's ranges [n] (NaN = not heard); None if the heard
    beacons do not fix it (fewer than 3, or 2 without a guess, or all in a line)."""
    ranges = np.asarray(ranges, dtype=float)
    beacons = np.asarray(beacons_xyz, dtype=float).reshape(-1, 3)
    heard = np.isfinite(ranges)
    r, b = ranges[heard], beacons[heard]
    rho = horizontal_ranges(r, b, base_height_m)
    centres = b[:, :2]
    if len(r) >= 3:
        # Differences of the circle equations |p - c_i|^2 = rho_i^2 are linear in p.
        a = 2.0 * (centres[1:] - centres[0])
        c = rho[0] ** 2 - rho[1:] ** 2 + np.sum(centres[1:] ** 2, axis=1) - np.sum(centres[0] ** 2)
        inverse = _inverse_2x2(a.T @ a)
        if inverse is None:  # the beacons stand in a line
            return None
        xy = inverse @ (a.T @ c)
    elif len(r) == 2 and guess_xy is not None:
        crossings = circle_intersections(centres[0], rho[0], centres[1], rho[1])
        xy = crossings[np.argmin(np.linalg.norm(crossings - np.asarray(guess_xy, dtype=float), axis=1))]
    else:
        return None
    dz = base_height_m - b[:, 2]
    for step in range(GAUSS_NEWTON_STEPS + 1):  # the last pass: the Jacobian at the solution
        d = xy - centres
        predicted = np.sqrt(np.sum(d * d, axis=1) + dz * dz)
        jacobian = d / predicted[:, None]  # d predicted / d xy
        inverse = _inverse_2x2(jacobian.T @ jacobian)
        if inverse is None:
            return None
        if step == GAUSS_NEWTON_STEPS:
            break
        xy = xy + inverse @ (jacobian.T @ (r - predicted))
    covariance = range_std_m**2 * inverse
    residual = float(np.sqrt(np.mean((r - predicted) ** 2)))
    return Trilateration(xy, covariance, residual)


def _inverse_2x2(m: np.ndarray) -> np.ndarray | None:
    """The inverse of a 2 x 2 normal matrix; None when it is too close to singular."""
    (a, b), (c, d) = m
    det = a * d - b * c
    if abs(det) <= 1e-12 * (a + d) ** 2:
        return None
    return np.array([[d, -b], [-c, a]]) / det

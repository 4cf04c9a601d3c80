"""The planar pose helpers against Drake's own 3-D transforms."""

import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from youbot_drake.planar import compose, inverse, relative, rotate, to_local, to_world, wrap_angle


def transform(pose) -> RigidTransform:
    return RigidTransform(RotationMatrix.MakeZRotation(pose[2]), [pose[0], pose[1], 0.0])


def planar(X: RigidTransform) -> np.ndarray:
    R = X.rotation().matrix()
    return np.array([*X.translation()[:2], math.atan2(R[1, 0], R[0, 0])])


A = np.array([1.0, -2.0, 0.7])
B = np.array([-0.3, 0.5, -2.1])


def test_to_world_and_to_local_match_a_transform_and_invert_each_other():
    points = np.array([[0.2, 0.1], [-1.0, 3.0], [0.0, 0.0]])
    expected = transform(A).multiply(np.vstack([points.T, np.zeros(3)]))[:2].T
    np.testing.assert_allclose(to_world(A, points), expected, atol=1e-12)
    np.testing.assert_allclose(to_local(A, to_world(A, points)), points, atol=1e-12)
    np.testing.assert_allclose(to_world(A, points[0]), expected[0], atol=1e-12)  # one point


def test_compose_inverse_relative_match_transforms():
    np.testing.assert_allclose(planar(transform(A) @ transform(B)), [*compose(A, B)[:2], wrap_angle(A[2] + B[2])],
                               atol=1e-12)
    np.testing.assert_allclose(planar(transform(A).inverse()), inverse(A), atol=1e-12)
    np.testing.assert_allclose(compose(A, relative(A, B)), B, atol=1e-12)
    np.testing.assert_allclose(compose(A, inverse(A)), [0.0, 0.0, 0.0], atol=1e-12)


def test_rotate_turns_counter_clockwise():
    np.testing.assert_allclose(rotate([1.0, 0.0], math.pi / 2), [0.0, 1.0], atol=1e-12)
    assert rotate(np.zeros((4, 7, 2)), 0.3).shape == (4, 7, 2)

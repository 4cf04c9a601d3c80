"""The localize phase's test (mission/localize.py), and the planner's careful wander until then
(planning/wander.py)."""

import math

import numpy as np

from youbot_drake.autonomy.mission.localize import is_localized
from youbot_drake.autonomy.planning.wander import WanderSettings, wander
from youbot_drake.planar import position_std

ANGLES = np.linspace(-2 * math.pi / 3, 2 * math.pi / 3, 512)


def test_localized_when_the_position_spread_is_small():
    sharp, ring = np.diag([1e-4, 1e-4, 1e-6]), np.diag([2.0, 2.0, 1e-6])
    assert position_std(sharp) < 0.02 and position_std(ring) == 2.0
    assert is_localized([1.0, 2.0, 0.0], sharp.ravel())
    assert not is_localized([1.0, 2.0, 0.0], ring.ravel())
    assert not is_localized([np.nan, np.nan, np.nan], sharp.ravel())


def test_wander_heads_for_the_open_side_and_stops_short_of_a_wall():
    # Open (no hit) to the left, a wall 2 m away elsewhere.
    ranges = np.where(ANGLES > 0.6, 5.0, 2.0)
    hit = (ANGLES <= 0.6).astype(float)
    twist = wander(ANGLES, ranges, hit)
    assert twist[0] > 0 and twist[2] > 0  # forward, turning left
    # A wall 0.5 m straight ahead: turn on the spot, always the same way (no dithering),
    # whichever side is open.
    for open_side in (1.0, -1.0):
        near = np.where(np.abs(ANGLES) < 0.6, 0.5, np.where(open_side * ANGLES > 0.6, 5.0, 2.0))
        twist = wander(ANGLES, near, np.ones_like(ANGLES))
        assert twist[0] == 0.0 and twist[1] == 0.0
        assert twist[2] == WanderSettings().max_yaw_rate_rad_s

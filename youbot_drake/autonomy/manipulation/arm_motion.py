"""The arm's trajectories: timed motions of the five arm joints (`ArmMotion`), made as cubic
joint-space moves from rest to rest, as straight lines of the gripper tip (IK at every sample,
joined by a spline), and strung together; and the checks that a motion keeps the tip clear
of a table top wherever it leaves the chassis' footprint, and the arm clear of the obstacles
the kinematics holds.

Points and heights are in the base frame B (kinematics.py).
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation.kinematics import IkFailure, YoubotKinematics


@dc.dataclass(frozen=True)
class MotionTiming:
    """How fast the planned motions go. A joint-space move lasts its largest joint travel over
    `joint_speed_rad_s` (its mean speed; a cubic peaks at 1.5 times that, 1.5 rad/s, under
    the arm's 1.57 rad/s), a straight line its length over `line_speed_m_s`; never shorter
    than `min_duration_s`. Straight lines are solved by IK every `sample_m` along them."""

    joint_speed_rad_s: float = 1.0
    line_speed_m_s: float = 0.10
    min_duration_s: float = 0.5
    # 6 mm: each IK seeded from the last one lands within its tolerance (1 mm) of the line.
    sample_m: float = 0.006


class PlanFailure(IkFailure):
    """The arm cannot do it from where the base stands, though each pose may solve: the
    approach is off its bearing, or a move would dip towards the table top. An IkFailure, so
    catching IkFailure catches every "not from here"."""


@dc.dataclass
class ArmMotion:
    """One stage of a pick or a place: the five arm angles (rad) over [0, duration_s] and the
    gripper opening command (m) to hold during it. Play it by elapsed time: `arm_at(t)`
    (held at the end once t passes duration_s)."""

    name: str
    arm: PiecewisePolynomial
    gripper_m: float

    @property
    def duration_s(self) -> float:
        return self.arm.end_time()

    def arm_at(self, t: float) -> np.ndarray:
        return self.arm.value(min(max(t, 0.0), self.arm.end_time())).ravel()

    @property
    def start_q(self) -> np.ndarray:
        return self.arm_at(0.0)

    @property
    def end_q(self) -> np.ndarray:
        return self.arm_at(self.duration_s)

    @classmethod
    def joined(cls, name: str, pieces, hold_q, gripper_m: float, timing: MotionTiming) -> ArmMotion:
        """The pieces (trajectories, None for "nowhere to go") played one after the other; if
        none is left the arm is already there, and holds still at `hold_q` for the shortest move."""
        arm = join(pieces)
        if arm is None:
            hold = np.column_stack([hold_q, hold_q])
            arm = PiecewisePolynomial.FirstOrderHold([0.0, timing.min_duration_s], hold)
        return cls(name, arm, gripper_m)


def _smoothstep(s):
    return s * s * (3.0 - 2.0 * s)


def joint_move(q0, q1, timing: MotionTiming) -> PiecewisePolynomial | None:
    """A cubic from rest to rest (None if there is nowhere to go)."""
    q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    travel = float(np.max(np.abs(q1 - q0)))
    if travel < 1e-6:
        return None
    duration = max(timing.min_duration_s, travel / timing.joint_speed_rad_s)
    return PiecewisePolynomial.CubicHermite([0.0, duration], np.column_stack([q0, q1]), np.zeros((5, 2)))


def tip_line(kin: YoubotKinematics, p0_B, p1_B, approach_B, fingers_B, q0, timing: MotionTiming,
             min_clearance_m: float | None = None):
    """The tip along a straight line (base frame), from rest to rest: IK at every sample,
    each seeded from the one before (and `min_clearance_m` from the kinematics' obstacles, if
    given), joined by a cubic spline. Returns (trajectory, end q)."""
    p0_B, p1_B = np.asarray(p0_B, dtype=float), np.asarray(p1_B, dtype=float)
    length = float(np.linalg.norm(p1_B - p0_B))
    duration = max(timing.min_duration_s, length / timing.line_speed_m_s)
    n = max(2, int(round(length / timing.sample_m)))
    q = np.asarray(q0, dtype=float)
    samples = [q]
    for k in range(1, n + 1):
        q = kin.solve(p0_B + _smoothstep(k / n) * (p1_B - p0_B), approach_B, fingers_B, seed_q=q,
                      min_clearance_m=min_clearance_m)
        samples.append(q)
    times = [duration * k / n for k in range(n + 1)]
    arm = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        times, np.column_stack(samples), np.zeros((5, 1)), np.zeros((5, 1)))
    return arm, q


def join(pieces) -> PiecewisePolynomial | None:
    """Trajectories played one after the other, as one (the Nones left out; None if none is left)."""
    pieces = [p for p in pieces if p is not None]
    if not pieces:
        return None
    whole = pieces[0].Clone()
    for piece in pieces[1:]:
        piece = piece.Clone()
        piece.shiftRight(whole.end_time())
        whole.ConcatenateInTime(piece)
    return whole


def joint_path(waypoints, timing: MotionTiming, merge_rad: float = 0.02):
    """Joint moves from the first waypoint to the last through the others, stopping at each;
    a waypoint within `merge_rad` of the one before is left out (the start is already at the
    tuck, say), the last one replacing it."""
    kept = [np.asarray(waypoints[0], dtype=float)]
    for q in waypoints[1:]:
        q = np.asarray(q, dtype=float)
        if np.max(np.abs(q - kept[-1])) >= merge_rad:
            kept.append(q)
        elif len(kept) > 1:
            kept[-1] = q
    final = np.asarray(waypoints[-1], dtype=float)
    if not np.array_equal(kept[-1], final):
        kept.append(final)
    return [joint_move(a, b, timing) for a, b in zip(kept[:-1], kept[1:])]


def outside_footprint(p_B) -> bool:
    """Whether a point of the base frame is outside the chassis' footprint (seen from above)."""
    return abs(p_B[0]) > ym.CHASSIS_HALF_LENGTH_M or abs(p_B[1]) > ym.CHASSIS_HALF_WIDTH_M


def lowest_tip_outside_footprint_m(kin: YoubotKinematics, motion: ArmMotion, step_s: float = 0.05) -> float:
    """The lowest height (base frame) of the tip along a motion where it is outside the
    chassis' footprint (+inf if it never leaves it)."""
    lowest = math.inf
    for t in np.arange(0.0, motion.duration_s + step_s / 2, step_s):
        p = kin.tip_in_base(motion.arm_at(t)).translation()
        if outside_footprint(p):
            lowest = min(lowest, float(p[2]))
    return lowest


def check_clear(kin: YoubotKinematics, motion: ArmMotion, floor_B: float, what: str) -> None:
    """Raises PlanFailure if the tip comes lower than `floor_B` (base frame) anywhere along the
    motion outside the chassis' footprint; `what` names the thing kept clear."""
    lowest = lowest_tip_outside_footprint_m(kin, motion)
    if lowest < floor_B:
        raise PlanFailure(f"{motion.name}: {what} dips to {(lowest - floor_B) * 1e3:+.0f} mm from the "
                          f"lowest it may go outside the chassis")


def lowest_clearance_m(kin: YoubotKinematics, motion: ArmMotion, step_s: float = 0.02) -> tuple[float, float]:
    """The smallest distance (m) between the robot (fingers and held object as the kinematics
    has them) and its obstacles along a motion, sampled every `step_s` and at its end, and
    when (s) it came."""
    times = np.append(np.arange(0.0, motion.duration_s, step_s), motion.duration_s)
    distances = [kin.clearance_m(motion.arm_at(t)) for t in times]
    k = int(np.argmin(distances))
    return float(distances[k]), float(times[k])


def check_obstacles(kin: YoubotKinematics, motion: ArmMotion, min_clearance_m: float, step_s: float = 0.02) -> None:
    """Raises PlanFailure if the robot comes closer than `min_clearance_m` to an obstacle of the
    kinematics anywhere along the motion (a finer sampling than the IK's: a joint-space move
    between clear poses may still sweep through a box)."""
    if not kin.obstacles:
        return
    lowest, at_s = lowest_clearance_m(kin, motion, step_s)
    if lowest < min_clearance_m:
        raise PlanFailure(f"{motion.name}: the arm comes {lowest * 1e3:.1f} mm from an obstacle at "
                          f"t = {at_s:.2f} s ({min_clearance_m * 1e3:.0f} mm wanted)")

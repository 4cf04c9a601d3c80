"""The localize phase's test: is the estimate sharp enough to map and plan on?

With short-range beacons (1.iii) the start hears one beacon: the filter knows a ring, not a
place, and a map drawn at a wrong pose would be wrong for good. So the mission neither maps
nor plans until the estimate's position spread is small; meanwhile it asks the planner to
wander on the raw scan (planning/wander.py). With GPS or three beacons the estimate is sharp
at once and the phase ends on its first tick.
"""

import dataclasses as dc

import numpy as np

from youbot_drake.planar import position_std


@dc.dataclass(frozen=True)
class LocalizeSettings:
    # Localized when the estimate's position standard deviation (m) is below this.
    position_std_m: float = 0.1


def is_localized(pose, covariance, settings: LocalizeSettings = LocalizeSettings()) -> bool:
    return bool(np.all(np.isfinite(pose)) and position_std(covariance) < settings.position_std_m)

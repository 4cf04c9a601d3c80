"""Values the copies of Drake's abstract state share (autonomy/values.py): a deep copy is the
value itself, and a write in place into one of its arrays fails instead of changing every copy."""

import copy

import numpy as np
import pytest

from youbot_drake.autonomy.mission.place_plan import place_spot
from youbot_drake.autonomy.mission.steps import Drive, Grasp
from youbot_drake.autonomy.perception.objects import ObjectEstimate
from youbot_drake.autonomy.perception.tables import TableSighting
from youbot_drake.autonomy.planning.planner import PlannerStatus
from youbot_drake.autonomy.values import read_only


def test_read_only_copies_and_keeps_none():
    values = np.array([1.0, 2.0])
    frozen = read_only(values)
    values[0] = 5.0  # the caller's array stays its own
    assert frozen.tolist() == [1.0, 2.0] and not frozen.flags.writeable
    assert read_only(None) is None


@pytest.mark.parametrize("value, array", [
    (ObjectEstimate(np.array([1.0, 2.0, 0.2]), 0.06, (0.05, 0.05), "box", 0.0, 40, rotation=np.eye(3)), "center_xyz"),
    (TableSighting(np.array([-3.0, -6.0]), 0.4, 0.01, 120, 300.0), "center_xy"),
    (place_spot([-4.5, 2.2], 0.3, [-4.5, 2.8, -1.57], [-4.5, 3.1]), "base"),
    (PlannerStatus(3, "moving", path_xy=[[0.0, 0.0], [1.0, 0.0]]), "path_xy"),
    (Drive(4), None), (Grasp(5), None),
])
def test_a_copy_of_the_state_shares_the_value_whose_arrays_are_read_only(value, array):
    assert copy.deepcopy([value])[0] is value
    if array is not None:
        with pytest.raises(ValueError, match="read-only"):
            getattr(value, array)[0] = 7.0

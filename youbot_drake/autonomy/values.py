"""Values the copies of Drake's abstract state share.

Drake deep-copies a system's abstract state at every unrestricted update, and the mission's,
planner's and grasp controller's states hold many small values (object estimates, table
sightings, place spots, steps). A value that never changes in place need not be copied: its
`__deepcopy__` returns itself (`Shared`), and the arrays it holds are read-only copies
(`read_only`), or its own arrays made read-only (`frozen`), so that a write in place fails
loudly instead of changing every copy.
"""

import numpy as np


def frozen(array: np.ndarray) -> np.ndarray:
    """The array itself, made read-only (for an array nothing else holds)."""
    array.flags.writeable = False
    return array


def read_only(values, dtype=float) -> np.ndarray | None:
    """A read-only copy of `values` as an array (None stays None)."""
    return None if values is None else frozen(np.array(values, dtype=dtype))


class Shared:
    """A value the copies of the state share: frozen, and its arrays read-only."""

    __slots__ = ()

    def __deepcopy__(self, memo):
        return self

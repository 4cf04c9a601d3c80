"""Values the copies of Drake's abstract state share.

Drake deep-copies a system's abstract state at every unrestricted update, and the mission's,
planner's and grasp controller's states hold many small values (object estimates, table
sightings, place spots, steps). A value that never changes in place need not be copied: its
`__deepcopy__` returns itself (`Shared`), and the arrays it holds are read-only copies
(`read_only`), or its own arrays made read-only (`frozen`), so that a write in place fails
loudly instead of changing every copy. An object that changes by binding new values, never
writing its arrays in place, is copied sharing its attributes (`shallow_copy`).
"""

import numpy as np


def shallow_copy(value):
    """A new object of value's type whose attributes are value's own (what copy.copy gives a
    plain object, without its __reduce_ex__ walk: about 5 us, against well under 1): the start
    of a `__deepcopy__` that shares what its object never writes in place."""
    twin = object.__new__(type(value))
    twin.__dict__.update(value.__dict__)
    return twin


def frozen(array: np.ndarray) -> np.ndarray:
    """The array itself, made read-only (for an array nothing else holds)."""
    array.flags.writeable = False
    return array


def unpacked(bits: np.ndarray, shape) -> np.ndarray:
    """The bool array of `shape` that np.packbits(mask) gave `bits` for (a new, writable array):
    a mask kept packed so that Drake's copies of a state, or a pipe, carry 1/8 of its bytes."""
    return np.unpackbits(bits, count=int(np.prod(shape))).view(bool).reshape(shape)


def read_only(values, dtype=float) -> np.ndarray | None:
    """A read-only copy of `values` as an array (None stays None)."""
    return None if values is None else frozen(np.array(values, dtype=dtype))


class Shared:
    """A value the copies of the state share: frozen, and its arrays read-only."""

    __slots__ = ()

    def __deepcopy__(self, memo):
        return self

"""A sensor's random stream as numeric state: numpy's PCG64 generator, held in ten floats.

Drake deep-copies abstract state at every unrestricted update; a `numpy.random.Generator`
pickles on each copy (about 90 us, twice a tick, for each noisy sensor). Its PCG64 state is
two 128-bit integers (and a cached 32-bit half-draw): split into 32-bit words it is exact in
float64 discrete state, which Drake copies as a plain vector. The draws are the generator's
own: bit for bit the stream of `numpy.random.default_rng(seed)`.
"""

from __future__ import annotations

import numpy as np

WORDS = 4  # 32-bit words in a 128-bit integer
SIZE = 2 * WORDS + 2  # state, increment, has_uint32, uinteger
_MASK = (1 << 32) - 1


def _words(value: int) -> list[float]:
    return [float((value >> (32 * k)) & _MASK) for k in range(WORDS)]


def _integer(words) -> int:
    return sum(int(w) << (32 * k) for k, w in enumerate(words))


def _as_vector(state: dict) -> np.ndarray:
    if state["bit_generator"] != "PCG64":
        raise ValueError(f"a PCG64 generator is expected, not {state['bit_generator']}")
    inner = state["state"]
    return np.array(_words(inner["state"]) + _words(inner["inc"]) + [float(state["has_uint32"]), float(state["uinteger"])])


def stream_state(seed) -> np.ndarray:
    """The state (SIZE floats) of `numpy.random.default_rng(seed)`, for a system's discrete state."""
    return _as_vector(np.random.default_rng(seed).bit_generator.state)


class NoiseStream:
    """A system's scratch generator: `load` a stream's state from the context, draw from the
    generator it returns, `store` the state back. Nothing carries over between loads."""

    def __init__(self):
        self._bits = np.random.PCG64(0)
        self._rng = np.random.Generator(self._bits)

    def load(self, state) -> np.random.Generator:
        self._bits.state = {
            "bit_generator": "PCG64",
            "state": {"state": _integer(state[:WORDS]), "inc": _integer(state[WORDS:2 * WORDS])},
            "has_uint32": int(state[2 * WORDS]),
            "uinteger": int(state[2 * WORDS + 1]),
        }
        return self._rng

    def store(self) -> np.ndarray:
        return _as_vector(self._bits.state)

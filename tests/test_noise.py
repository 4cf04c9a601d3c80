"""A sensor's noise stream in discrete state draws what numpy's default_rng draws."""

import numpy as np

from youbot_drake.station.sensors.noise import SIZE, NoiseStream, stream_state


def test_the_stream_in_floats_continues_default_rng_bit_for_bit():
    seed = np.random.SeedSequence([7, 12345])
    reference = np.random.default_rng(seed)
    state = stream_state(seed)
    assert state.shape == (SIZE,) and np.all(state == np.floor(state)) and np.all(state < 2**32)
    stream = NoiseStream()
    for k in range(50):
        rng = stream.load(state)
        drawn = rng.normal(0.0, 1.0, 4) if k % 2 else rng.integers(0, 2**31, 3, dtype=np.int32)
        expected = reference.normal(0.0, 1.0, 4) if k % 2 else reference.integers(0, 2**31, 3, dtype=np.int32)
        np.testing.assert_array_equal(drawn, expected)
        state = stream.store()
        # Another stream's load in between changes nothing: the scratch holds no state of its own.
        stream.load(stream_state(3)).normal()


def test_two_seeds_give_two_streams():
    a, b = NoiseStream(), NoiseStream()
    assert a.load(stream_state(1)).normal() != b.load(stream_state(2)).normal()

"""pssim.fast.rng.uniforms: numpy's PCG64 uniforms drawn by the compiled library, the same numbers
and the same final generator state as rng.random (float64 and float32, numpy's buffered half)."""

from __future__ import annotations

import numpy as np
import pytest

from pssim.fast.rng import uniforms

SHAPES = [(7,), (1,), (0,), (3, 5), (4096, 20), (9,), (13, 3), (2,), (8,), (17,), (5, 1)]


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_uniforms_are_numpys_numbers_and_state(dtype):
    for seed in range(4):
        a, b = np.random.default_rng(seed), np.random.default_rng(seed)
        for shape in SHAPES:  # odd float32 counts leave numpy's kept half: the next call starts with it
            x, y = uniforms(a, shape, dtype), b.random(shape, dtype=dtype)
            assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y)
            assert a.bit_generator.state == b.bit_generator.state
        assert np.array_equal(a.random(6), b.random(6))  # numpy continues the same stream
        assert np.array_equal(uniforms(a, (6,), np.float32), b.random(6, dtype=np.float32))


def test_other_generators_fall_back_to_numpy():
    a, b = np.random.Generator(np.random.SFC64(3)), np.random.Generator(np.random.SFC64(3))
    assert np.array_equal(uniforms(a, (10,)), b.random(10))

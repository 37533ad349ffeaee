import numpy as np
import pytest

from specfuse.core.numerics import uniform_gradient


@pytest.mark.parametrize("shape", [(27, 3), (2, 3), (5,)])
def test_uniform_gradient_gives_numpys_numbers(shape):
    f = np.random.default_rng(7).normal(size=shape) * 10.0
    assert np.array_equal(uniform_gradient(f, 0.02), np.gradient(f, 0.02, axis=0))

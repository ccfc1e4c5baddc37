"""Tests run in float64 (the library itself never flips global config)."""

import jax
import numpy as np
import pytest

jax.config.update("jax_enable_x64", True)


@pytest.fixture(scope="session")
def kcs():
    import rudderjax

    return rudderjax.load_ship("kcs")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)

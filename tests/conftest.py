"""Tests run in float64 (the library itself never flips global config), and never touch the user's
compilation cache: ``RUDDERJAX_NO_CACHE=1`` keeps the command line (``main``, in this process or a
child) from turning JAX's persistent cache on, so the test process's JAX config stays as set here;
``RUDDERJAX_CACHE_DIR`` points at a temporary folder for a test that removes the switch.

The suite runs on pytest-xdist's workers (``-n auto`` in pyproject.toml, a test file per worker at a
time). The workers share one persistent compilation cache in the session's temporary folder, so that a
program one worker compiled is loaded, not compiled again, by the other: the programs of the model, the
fit and the steering are the same in many files (docs/performance.md, "The test suite")."""

import os

import jax
import numpy as np
import pytest

from rudderjax.app.compilation_cache import use_cache_folder

jax.config.update("jax_enable_x64", True)


@pytest.fixture(scope="session", autouse=True)
def _shared_compilation_cache(tmp_path_factory):
    """JAX's persistent cache in a folder of this session that every xdist worker shares (its base
    temporary folder's parent under xdist), never the user's."""
    base = tmp_path_factory.getbasetemp()
    folder = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "jax-compilation-cache"
    folder.mkdir(exist_ok=True)
    use_cache_folder(folder)
    yield


@pytest.fixture(scope="session", autouse=True)
def _no_user_cache(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RUDDERJAX_NO_CACHE", "1")
        mp.setenv("RUDDERJAX_CACHE_DIR", str(tmp_path_factory.mktemp("rudderjax-cache")))
        yield


@pytest.fixture(scope="session")
def kcs():
    import rudderjax

    return rudderjax.load_ship("kcs")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)

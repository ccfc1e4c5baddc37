"""Periodic tables: interpolation, wrap-around, null values, mirroring, validation."""

import jax
import numpy as np
import pytest

from rudderjax.tables import Table


def test_periodic_interpolation_and_wrap():
    t = Table.from_degrees([-180, -90, 0, 90, 180], [0.0, -1.0, 0.0, 1.0, 0.0])
    x = np.deg2rad(np.array([45.0, 135.0, -45.0, 225.0, 405.0, -180.0, 180.0]))
    np.testing.assert_allclose(np.asarray(t(x)), [0.5, 0.5, -0.5, -0.5, 0.5, 0.0, 0.0], atol=1e-14)


def test_wrap_between_last_and_first_knot():
    t = Table.from_degrees([-10.0, 10.0], [1.0, 3.0])
    # from +10 deg going up, the table returns to -10 deg (= 350 deg) linearly
    assert float(t(np.deg2rad(180.0))) == pytest.approx(2.0)
    assert float(t(np.deg2rad(0.0))) == pytest.approx(2.0)


def test_constant_table_is_the_null_value():
    t = Table.constant(0.6)
    np.testing.assert_allclose(np.asarray(t(np.linspace(-10, 10, 7))), 0.6)
    g = jax.grad(lambda tab: tab(0.3))(t)
    assert float(g.values[0]) == pytest.approx(1.0)


def test_mirrored():
    t = Table.from_degrees([-150, -20, 0, 30, 100], [1.0, 2.0, 3.0, 4.0, 5.0])
    m = t.mirrored()
    o = t.mirrored(odd=True)
    x = np.linspace(-7, 7, 301)
    np.testing.assert_allclose(np.asarray(m(x)), np.asarray(t(-x)), atol=1e-13)
    np.testing.assert_allclose(np.asarray(o(x)), -np.asarray(t(-x)), atol=1e-13)


def test_validation():
    with pytest.raises(ValueError, match="increasing"):
        Table.from_degrees([0, 10, 5], [1, 2, 3])
    with pytest.raises(ValueError, match="same angle"):
        Table.from_degrees([-180, 0, 180], [1, 2, 3])
    with pytest.raises(ValueError, match="values"):
        Table.from_degrees([0, 10], [1, 2, 3])
    with pytest.raises(ValueError, match="finite"):
        Table.from_degrees([0, 10], [1, np.nan])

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


def test_knots_outside_the_principal_range_are_normalised():
    """A table given on 0..270 deg (or mirrored to -270..0) is the same function, also on the fast path."""
    k = np.array([0.0, 100.0, 190.0, 270.0])
    v = np.array([1.0, 3.0, 2.0, 4.0])
    t = Table.from_degrees(k, v)
    x = np.deg2rad(np.linspace(-180, 180, 721))
    want = np.interp(np.rad2deg(x), np.r_[k - 360, k, k + 360], np.r_[v, v, v])
    np.testing.assert_allclose(np.asarray(t(x)), want, atol=1e-12)
    np.testing.assert_allclose(np.asarray(t(x, principal=True)), want, atol=1e-12)
    m = t.mirrored()
    np.testing.assert_allclose(np.asarray(m(x, principal=True)), np.asarray(t(-x)), atol=1e-12)
    assert min(t.knots) >= -np.pi and max(t.knots) < np.pi


def test_many_knot_and_irregular_tables_match_numpy():
    rng = np.random.default_rng(5)
    for n in (13, 40, 360):
        k = np.sort(rng.choice(np.arange(-180.0, 180.0, 0.5), n, replace=False))
        v = rng.normal(size=n)
        t = Table.from_degrees(k, v)
        x = rng.uniform(-20, 20, 2000)
        wrapped = np.mod(np.rad2deg(x) + 180.0, 360.0) - 180.0
        want = np.interp(wrapped, np.r_[k - 360, k, k + 360], np.r_[v, v, v])
        np.testing.assert_allclose(np.asarray(t(x)), want, atol=1e-10)


@pytest.mark.parametrize(
    "knots_deg",
    [[0.0], [-90.0, 0.0, 45.0], list(range(-180, 180, 15)), [-170.0, -20.0, 0.0, 5.0, 60.0] + list(range(70, 180, 8))],
)
def test_shift_is_the_table_of_shifted_values(knots_deg):
    """A table's ``shift`` is the table of values + shift on every code path (constant, hinges,
    uniform and irregular lookups), its derivative is one everywhere, and mirroring keeps it."""
    rng = np.random.default_rng(3)
    v = rng.standard_normal(len(knots_deg))
    x = rng.uniform(-7.0, 7.0, 50)
    t = Table.from_degrees(knots_deg, v)
    shifted = Table(knots=t.knots, values=t.values, shift=0.37)
    np.testing.assert_allclose(np.asarray(shifted(x)), np.asarray(Table(knots=t.knots, values=t.values + 0.37)(x)), atol=1e-14)
    d = jax.jacfwd(lambda s: Table(knots=t.knots, values=t.values, shift=s)(x))(0.0)
    np.testing.assert_allclose(np.asarray(d), 1.0, atol=1e-14)
    from rudderjax.coefficient_files import to_json

    np.testing.assert_allclose(to_json(shifted)["values"], v + 0.37, atol=1e-14)  # a file folds it in
    for odd in (False, True):
        np.testing.assert_allclose(
            np.asarray(shifted.mirrored(odd=odd)(x)),
            np.asarray(Table(knots=t.knots, values=t.values + 0.37).mirrored(odd=odd)(x)),
            atol=1e-14,
        )


@pytest.mark.parametrize(
    "knots_deg",
    [[30.0], [-90.0, 0.0, 45.0], list(np.arange(-180.0, 180.0, 0.5)), [-170.0, -20.0, 0.0, 5.0, 60.0] + list(range(70, 180, 8))],
    ids=["constant", "hinges", "uniform", "irregular"],
)
@pytest.mark.parametrize("shift", [None, -0.21])
def test_numpy_evaluation_is_the_same_function(knots_deg, shift):
    """``table(x, xp=np)`` (NumPy, no JAX: used when a file is read) equals ``table(x)`` on every code path,
    at the knots, between them, across the wrap and outside [-pi, pi], for any shape of ``x`` (to rounding: the
    lookups locate x differently, and 720 random values have slopes of ~100 per rad)."""
    rng = np.random.default_rng(17)
    t = Table(knots=np.deg2rad(knots_deg), values=rng.standard_normal(len(knots_deg)), shift=shift)
    x = np.concatenate([rng.uniform(-9.0, 9.0, 400), np.asarray(t.knots), np.asarray(t.knots) + 2 * np.pi, [-np.pi, np.pi]])
    got = t(x, xp=np)
    assert isinstance(got, np.ndarray) and got.dtype == np.float64
    np.testing.assert_allclose(got, np.asarray(t(x)), rtol=0, atol=1e-12)
    np.testing.assert_allclose(t(x.reshape(2, -1), xp=np), np.asarray(t(x.reshape(2, -1))), rtol=0, atol=1e-12)
    assert np.shape(t(0.3, xp=np)) == () and float(t(0.3, xp=np)) == pytest.approx(float(t(0.3)), abs=1e-13)

"""Starts of the grown model's final fit: refit it from several points until two agree (issue 14, item 8).

The null (the growth's own fit, from the plain model), the ship's coefficient set projected onto the
model's directions, then sets perturbed along those directions, at most :data:`MAX_STARTS`, until two
reach the same *lowest* loss (relative 1e-3): two starts in a higher minimum than another start's
are not an agreement. Where none do, restarts from the lowest fit, slightly perturbed (:data:`RESTARTS`):
the lowest reached again is a reproducible minimum, one below it is kept. :func:`rudderjax.fit_ukc`
reports them (``starts``, ``same_loss``); a restart's name says it started from the lowest.
"""

from __future__ import annotations

import numpy as np

from ..parameters import parameters, relayout
from .grower import graduated_fit

__all__ = ["MAX_STARTS", "RESTARTS", "grown_starts"]

MAX_STARTS = 5
"""The most starts of the grown model's final fit (:func:`grown_starts`), restarts from the lowest not counted."""
RESTARTS = 2
"""Where no two of the starts agree at the lowest loss: at most this many restarts from the lowest fit,
perturbed along the model's directions by :data:`RESTART_SCALE` and fitted at the final smoothness only.
One that comes back to the lowest loss shows it a reproducible minimum; one that goes below it is kept
(basin hopping). The piecewise-linear tables make the loss piecewise smooth (c_P(alpha) is looked up at
the fitted alpha), so independent starts can end in minima a few tenths of a percent apart
(docs/validation.md, "Constants")."""
RESTART_SCALE = 0.05
_SAME = 1e-3  # relative loss difference within which two starts reached the same loss


def _same(a: float, b: float) -> bool:
    return bool(abs(a - b) <= _SAME * max(min(a, b), 1e-12))


def grown_starts(problem, g, args, ship_set, *, solve, max_iter, max_starts=MAX_STARTS, flags=None):
    """Starts of the grown model's final fit (module docstring), each fitted with the growth's graduated
    smoothing.

    Args:
        problem, g, args: the grown model's problem, its :class:`rudderjax.calibration.growth.GrownModel` and
            the residual arguments of all fitting samples.
        ship_set: the ship's coefficient set for this fit (None: perturbed starts only).
        solve: the optimiser, :func:`rudderjax.calibration.levenberg_marquardt`'s signature.
        flags: None, or a function of z giving the values no ship has that the growth's own fit did not
            have ({name: why}); a start whose fit has any is reported ("unphysical") and not kept.

    Returns:
        (starts, z): per start its name, loss and whether it agrees with an earlier one at the lowest
        loss of the starts kept ("agrees"), and z of the lowest loss among them.
    """
    fits = [("null (plain model, grown)", g.z, g.loss)]

    def candidates():
        if ship_set is not None:
            try:
                dz = problem.inverse(np.asarray(parameters(relayout(problem.layout, ship_set))[0])) - g.z
                dz = np.where(np.isfinite(dz), dz, 0.0)  # a value at a bound of its constraint: the null's
                yield "ship coefficients", g.z + g.P @ np.linalg.lstsq(g.P, dz, rcond=None)[0]
            except (ValueError, KeyError):  # a set on another layout: perturbed starts only
                pass
        rng = np.random.default_rng(1)
        for k in range(1, max_starts):
            yield f"perturbed {k}", g.z + g.P @ (0.3 * rng.standard_normal(g.P.shape[1]))

    def at_lowest(n_fits):  # how many of the first n_fits starts reached the lowest loss among them
        best = min(f[2] for f in fits[:n_fits])
        return sum(_same(f[2], best) for f in fits[:n_fits])

    for label, z0 in candidates():
        if at_lowest(len(fits)) >= 2 or len(fits) >= max_starts:
            break
        if not np.all(np.isfinite(z0)):  # a start outside the constraints (a set at a bound): not a start
            continue
        z1, loss = graduated_fit(
            problem, np.asarray(z0, float), g.P, lambda f: args[:4] + (f * args[4],), solve=solve, max_iter=max_iter
        )
        fits.append((label, z1, loss))
    rng = np.random.default_rng(2)
    for k in range(1, RESTARTS + 1):
        if at_lowest(len(fits)) >= 2:
            break
        best = min(fits, key=lambda f: f[2])
        z0 = best[1] + g.P @ (RESTART_SCALE * rng.standard_normal(g.P.shape[1]))
        z1, loss = graduated_fit(
            problem, z0, g.P, lambda f: args[:4] + (f * args[4],), solve=solve, max_iter=max_iter, steps=(1.0,)
        )
        fits.append((f"restart {k} from the lowest", z1, loss))
    bad = {i: flags(z) for i, (_, z, _) in enumerate(fits) if i > 0} if flags is not None else {}
    kept = [f for i, f in enumerate(fits) if not bad.get(i)]
    lowest = min(f[2] for f in kept)
    starts = []
    for i, (label, _, loss) in enumerate(fits):
        record = {"start": label, "loss": loss}
        if bad.get(i):
            record |= {"agrees": False, "unphysical": "; ".join(bad[i].values())}
        else:
            record["agrees"] = _same(loss, lowest) and any(_same(loss, f[2]) for f in fits[:i] if f in kept)
        starts.append(record)
    return starts, min(kept, key=lambda f: f[2])[1]

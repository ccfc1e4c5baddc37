"""The grower: fits and cross-validation of any model (the plain model plus a list of effects) at one ukc,
cached, for the model growth (:mod:`rudderjax.calibration.growth`) and the discovery that uses it.

Every fit is Levenberg-Marquardt along the model's directions (:func:`graduated_fit`), the samples padded
to one length so that every fold shares one compilation.
"""

from __future__ import annotations

import functools

import jax.numpy as jnp
import numpy as np

from ..effects import base_directions, effect_directions
from ..kinematics import apparent_loading_angle
from ..model import select_coefficients
from ..parameters import parameters, unphysical
from .arrays import campaign_arrays, component_scales
from .crossval import CVSummary, cv_summary, fold_ids, median_over_tests
from .probes import sparsity
from .problem import Problem
from .score import directions_matrix, score_tests
from .solver import levenberg_marquardt
from .statistics import noise_error
from .wake import informed, thrust_prior, wake_from_thrust

__all__ = ["Grower", "graduated_fit", "SELECTION_TOL"]

_STEPS = (100.0, 10.0, 1.0)  # graduated smoothing of every fit
SELECTION_TOL = 1e-7
"""Relative loss improvement per iteration that stops the fits of model selection (the final fit: 1e-10)."""


class _Data:
    """Padded arrays of a subset of the samples (one length for every fold)."""

    def __init__(self, campaign, mask, length, scale):
        self.pts, self.meas, self.w, self.sub = campaign_arrays(campaign, mask, length)
        self.scale = scale
        self.n = int(mask.sum())

    def args(self, factor):
        return tuple(jnp.asarray(a) for a in (self.pts, self.meas, self.w, self.scale, factor))


class Grower:
    """Fits and cross-validation of any model (a list of effects added to the plain model) at one ukc.

    The problem on the plain model's layout, the folds (:func:`fold_ids`), and per model (the set of
    effects and a smoothness multiplier), cached:

    * :meth:`full`: its fit on all samples, the better of two: from the plain model's null with graduated
      smoothing, and from the nearest model already fitted (fewest effects apart; one it contains first:
      the added effects at their null make it that model exactly), projected onto its directions;
    * :meth:`cv`: its cross-validated error (:class:`CVSummary`), the fold fits started from that fit;
    * :meth:`refit`: its residuals after refitting to some components only;
    * :meth:`noise_level`: the noise's share of its residuals;
    * :meth:`ranked`: the score tests of candidate effects at its fit.

    Selection fits stop at a relative improvement of :data:`SELECTION_TOL` per iteration.

    Args:
        ship, campaign: the ship and the campaign; sel: the samples used (one ukc).
        layout: the plain model on the fit's knot layout (:func:`rudderjax.calibration.start_coefficients`, "null").
        torque_model, smoothness, folds, seed, max_iter: as :func:`grow`.
        thrust: where T_P is measured, the w_T knots the thrust identifies get its information as prior
            rows ("prior") or are held at its values ("hold").
    """

    def __init__(self, ship, campaign, sel, layout, *, torque_model, smoothness, folds, seed, max_iter, thrust="prior"):
        if thrust not in ("prior", "hold"):
            raise ValueError(f"thrust must be 'prior' or 'hold', not {thrust!r}")
        self.ship, self.max_iter, self.torque_model = ship, max_iter, torque_model
        sub = campaign.select(sel)
        self.sub, self.folds = sub, folds
        fold = fold_ids(sub, folds, seed)
        self.fold = fold
        scale = component_scales(sub)
        train_len = max(int((fold != k).sum()) for k in range(folds))
        test_len = max(int((fold == k).sum()) for k in range(folds))
        self.train = [_Data(sub, fold != k, train_len, scale) for k in range(folds)]
        self.test = [_Data(sub, fold == k, test_len, scale) for k in range(folds)]
        self.all = _Data(sub, np.ones(len(sub), bool), len(sub), scale)
        theta0, self.index, _ = parameters(layout)
        theta0 = np.array(theta0)
        self.w_T_free, prior = self._wake(theta0, layout, smoothness, thrust)
        self.problems = [
            Problem(ship, layout, torque_model=torque_model, smoothness=smoothness, prior=prior) for _ in range(folds + 1)
        ]
        self.z0 = self.problems[0].inverse(theta0)
        for p, d in zip(self.problems, [*self.train, self.all]):
            p.set_pattern(d.pts, np.ones(self.index.n, bool))
        self.test_index = np.unique(sub.test_id, return_inverse=True)[1]  # per sample, its test's index
        self._fits: dict = {}  # (frozenset of effects, smoothness multiplier) -> (z, loss) on all samples
        self._cv: dict = {}

    def _wake(self, theta0, layout, smoothness, thrust):
        """(the w_T knots fitted with the forces, the problems' prior rows or None). Where the campaign
        has T_P, with ``thrust="prior"`` every knot is fitted, those the thrust informs starting at its values
        (in ``theta0``, in place) with its information on them as prior rows (:func:`thrust_prior`); with
        ``"hold"`` the knots it identifies are held at its values and the others fitted.

        Where the samples' loading angles eps* span less than half a knot step, the forces cannot tell
        w_T from the wake ratio zeta (one operating point of the propeller): every knot is then held, at
        the thrust fit's table where T_P is measured (whatever ``thrust`` says), else at the ship's own
        set's w_T (its prior). ``self.wake_note`` says which, for the report."""
        index, sub = self.index, self.sub
        every, wi = np.arange(index("w_T").size), index("w_T")
        knots = np.asarray(layout.w_T.knots)
        turning = sub.n != 0
        eps = np.asarray(apparent_loading_angle(sub.u[turning], sub.n[turning], D_P=float(self.ship.propeller.D_P)))
        step = float(np.median(np.diff(np.r_[knots, knots[0] + 2 * np.pi]))) if knots.size > 1 else 2 * np.pi
        narrow = eps.size > 0 and float(np.ptp(eps)) < 0.5 * step
        span = f"the loading angles eps* span {np.rad2deg(np.ptp(eps)):.1f} deg, less than half a knot step" if narrow else ""
        self.wake_note = ""
        if sub.T_P is None or not np.isfinite(sub.T_P).any():
            if not narrow:
                return every, None
            ukc = float(sub.ukc[0])
            theta0[wi] = np.asarray(select_coefficients(self.ship.coefficients, ukc).w_T(jnp.asarray(knots)))
            self.wake_note = f"w_T held at the ship's own values ({span}: the forces cannot tell w_T from zeta)"
            return np.zeros(0, int), None
        table, info = wake_from_thrust(self.ship, sub, layout.w_T, smoothness=smoothness)
        ok = info["identified"]
        if narrow:  # every knot at the thrust fit's table: at one loading angle it identifies no single knot
            theta0[wi] = np.asarray(table.values)
            self.wake_note = f"w_T held at the thrust fit's values ({span}: the forces cannot tell w_T from zeta)"
            return np.zeros(0, int), None
        if thrust == "hold":
            theta0[wi[ok]] = np.asarray(table.values)[ok]
            return np.flatnonzero(~ok), None
        known = informed(info)  # every knot the thrust informs starts at its value, with its information
        theta0[wi[known]] = np.asarray(table.values)[known]
        return every, thrust_prior(table, info, wi)

    def directions(self, active) -> np.ndarray:
        """The directions matrix (parameters x directions) of the model with the ``active`` effects."""
        separate = "separate_xy" in active
        pairs = base_directions(self.index, separate=separate, w_T_knots=self.w_T_free)
        for name in active:
            pairs += effect_directions(name, self.index, separate=separate)
        return directions_matrix(pairs, self.index.n)

    def _project(self, z, P):
        """z moved onto the model's directions P through z0 (the least-squares projection)."""
        return self.z0 + P @ np.linalg.lstsq(P, np.asarray(z) - self.z0, rcond=None)[0]

    def _fit_all(self, z, P, steps):
        """A selection fit on all samples from z along P (:func:`graduated_fit` at the smoothness ``steps``)."""
        return graduated_fit(
            self.problems[-1],
            z,
            P,
            self.all.args,
            solve=levenberg_marquardt,
            max_iter=self.max_iter,
            steps=steps,
            tol=SELECTION_TOL,
        )

    def full(self, active, smooth=1.0):
        """(z, loss) of the model with the ``active`` effects on all samples (cached): from the plain
        model's null with graduated smoothing and from the nearest model fitted before, the lower kept
        (a warm start alone can stay at a kink of the model it came from: on the HMRI KVLCC2 runs the
        jet swirl does not move from the plain model's fit)."""
        key = (frozenset(active), smooth)
        if key in self._fits:
            return self._fits[key]
        P = self.directions(active)
        fits = [self._fit_all(self.z0, P, tuple(f * smooth for f in _STEPS))]
        if self._fits:  # the nearest: fewest effects apart, one inside this one first, then the smoothness
            parent = min(self._fits, key=lambda k: (len(k[0] ^ key[0]), not k[0] <= key[0], abs(np.log(k[1] / smooth))))
            fits.append(self._fit_all(self._project(self._fits[parent][0], P), P, (smooth,)))
        self._fits[key] = min(fits, key=lambda f: f[1])
        return self._fits[key]

    def refit(self, active, components):
        """The mean squared (normalised) residual of every component at the model's fit on all samples,
        and after refitting that model to ``components`` only (indices into the rows,
        :attr:`rudderjax.Campaign.row_names`: F_X or F_T, F_Y or F_N, F_Q; the others' weights 0),
        warm-started from the fit: two arrays of 3 (NaN where a component is not measured).
        :meth:`noise_level` gives the noise's share of the first."""
        P = self.directions(active)
        z_all, _ = self.full(active)
        d, problem = self.all, self.problems[-1]
        w = np.array(d.w, copy=True)
        w[~np.isin(np.arange(w.shape[0]), components)] = 0.0

        def args(f):
            return tuple(jnp.asarray(a) for a in (d.pts, d.meas, w, d.scale, f))

        z, _ = graduated_fit(
            problem, z_all, P, args, solve=levenberg_marquardt, max_iter=self.max_iter, steps=(1.0,), tol=SELECTION_TOL
        )
        n = d.w.sum(axis=1)

        def ms(x):
            ss = np.sum(d.w * (np.asarray(problem.model(x, d.pts)) - d.meas) ** 2, axis=1)
            return np.where(n > 0, ss / np.maximum(n, 1e-300), np.nan)

        return ms(z_all), ms(z)

    def noise_level(self, active):
        """Per component the median over tests of each test's mean squared (normalised) residual at the
        model's fit on all samples (:func:`rudderjax.discovery.unexplained`'s noise level; NaN where not
        measured): a misfit confined to some tests leaves it near the noise's."""
        z_all, _ = self.full(active)
        d, problem = self.all, self.problems[-1]
        r2 = np.asarray(d.w * (np.asarray(problem.model(z_all, d.pts)) - d.meas) ** 2)[:, : d.n]
        ok = np.asarray(d.w)[:, : d.n] > 0
        return np.array([median_over_tests(r2[i], ok[i], self.test_index) if ok[i].any() else np.nan for i in range(len(ok))])

    def cv(self, active, smooth=1.0) -> CVSummary:
        """Cross-validated error of the model with the ``active`` effects (:func:`cv_summary`, cached)."""
        key = (frozenset(active), smooth)
        if key in self._cv:
            return self._cv[key]
        P = self.directions(active)
        z_all, _ = self.full(active, smooth)
        sq = np.zeros((3, len(self.sub)))  # held-out squared residual of every sample, per component
        for k in range(self.folds):
            z, _ = graduated_fit(
                self.problems[k],
                z_all,
                P,
                self.train[k].args,
                solve=levenberg_marquardt,
                max_iter=self.max_iter,
                steps=(smooth,),
                tol=SELECTION_TOL,
            )
            te = self.test[k]
            pred = np.asarray(self.problems[k].model(z, te.pts))
            sq[:, self.fold == k] = (te.w * (pred - te.meas) ** 2)[:, : te.n]
        self._cv[key] = cv_summary(
            sq, self.all.meas, self.all.w > 0, self.test_index, self.sub.row_names, noise=self.noise_errors
        )
        return self._cv[key]

    @functools.cached_property
    def noise_errors(self) -> dict:
        """Per measured row name, the cross-validated error the campaign's own noise would leave: n sigma^2
        over the sum of squares about the mean, sigma from the neighbouring and repeated samples
        (:func:`rudderjax.calibration.statistics.noise_error`; rows of mixed frames and campaigns without such
        samples have none)."""
        errors = {name: noise_error(self.sub, name)[0] for name in self.sub.row_names if hasattr(self.sub, name)}
        return {name: e for name, e in errors.items() if np.isfinite(e)}

    @functools.cached_property
    def reached(self) -> np.ndarray:
        """Per parameter, whether any measured sample reaches it (a table knot whose neighbourhood holds
        data; :func:`rudderjax.calibration.probes.sparsity`): the others move with the smoothness alone."""
        d = self.all
        S = sparsity(self.index, d.pts, self.ship, self.problems[-1].smooth)[: 3 * d.pts.shape[1]]
        rows = (np.asarray(d.w) > 0).ravel()
        return S[rows].any(axis=0)

    def unphysical(self, active, smooth=1.0) -> dict:
        """The values no ship has in the fit of ``active`` on all samples, among those the model moves
        and the data reach (:func:`rudderjax.parameters.unphysical`: {name: why}; a knot beyond the data,
        set by the smoothness alone, is not judged)."""
        z, _ = self.full(active, smooth)
        moved = np.any(self.directions(active) != 0, axis=1) & self.reached
        return unphysical(self.index, self.problems[-1].forward(z), moved)

    def _scores(self, active, candidates):
        """Every candidate's score test at the fit of ``active`` on all samples (:func:`score_tests`)."""
        z, _ = self.full(active)
        args = self.all.args(1.0)
        return score_tests(
            self.problems[-1], z, self.directions(active), candidates, self.index, args, separate="separate_xy" in active
        )

    def ranked(self, active, candidates):
        """(candidates by their score test at the fit of ``active`` on all samples, best first, then the
        *locked out*: those the score test cannot test there (df = 0: the model's gradient along the effect
        vanishes at that fit, e.g. the jet swirl where the fit put the longitudinal eta at 0) but can at the
        plain model's fit; cross-validation still can, its fits start from the plain model's null too;
        every candidate's score test). A candidate the score test cannot test at either fit reaches no
        measured sample (a drift effect in a campaign without drift) and is left out."""
        scores = self._scores(active, candidates)
        tested = sorted((c for c in scores if scores[c]["df"] > 0), key=lambda c: -scores[c]["z"])
        untested = [c for c in scores if scores[c]["df"] == 0]
        if untested and active:
            plain = self._scores([], untested)
            locked = [c for c in untested if plain[c]["df"] > 0]
            for c in locked:
                scores[c] = {**scores[c], "locked_out": True}
        else:
            locked = []
        return tested + locked, scores


def graduated_fit(problem, z, P, args_at, *, solve, max_iter, steps=_STEPS, tol=1e-10):
    """Levenberg-Marquardt (``solve``) along P from z with graduated smoothing: the smoothness weight at
    each factor of ``steps`` in turn (default x100, x10, then x1; ``args_at(factor)``: the residual
    arguments at that factor), each run stopped at a relative improvement ``tol``. Returns (z, loss)."""
    loss = float("nan")
    for f in steps:  # every stage to ``tol``: warm-up stages stopped at 1e-3 cost the hidden wake_loading of
        # tests/test_discovery.py a fifth of its held-out gain (gap 0.0171 -> 0.0210, a worse minimum)
        z, loss, _, _ = solve(problem, z, P, args_at(f), max_iter=max_iter, tol=tol)
    return z, loss

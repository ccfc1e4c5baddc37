"""The calibration's sparse Jacobian from probes: derivatives with respect to the looked-up values.

A table enters the model through one lookup per sample, f(x) = sum_k v_k phi_k(x) with the hat
functions phi_k of its knots (sum_k phi_k = 1), so d r_i / d v_k = phi_k(x_i) g_i, where g_i is the
derivative of r_i with respect to the looked-up value: the forward-mode derivative along a shift of
the whole table by one, seeded as the table's ``shift`` (added after the interpolation, so that no
tangent goes through the lookups: 1.3-1.5x faster than seeding the table's values). A scalar (eta,
delta0) is its own probe. Probes that feed disjoint force components (a longitudinal table, which
reaches F_X only, with its lateral counterpart, which reaches F_Y and F_Q) share one forward pass,
among the probes before the model's cut at the inflow velocities and among those after it: 13
passes for the full model (11 with torque model 5.3), where a colouring of single knot values
needed 30.

The model is differentiated in two parts, cut at the inflow velocities (u_R, v_R of each set, and
the longitudinal set's jet pressure q_jet of the swirl term; :func:`rudderjax.model.model_inflow` and
:func:`rudderjax.model.model_forces`): the passes of the probes before the cut (w_T, K_m, zeta,
uplift, eta, k_Hv, k_Hr) give the velocities' tangents and go on through the rest of the model (flow
angles, open water, forces, torque) as three passes only, the rows' derivatives along u_R, v_R and
q_jet (chain rule, per sample); the probes after the cut (delta0, the torque tables, the jet swirl)
have passes of the second part alone.

The arguments (delta, eps*, beta, gamma) are data, so the hat weights and the matrix positions are
computed once per pattern; c_P(alpha) is looked up at the model's alpha, returned by each pass. The
smoothness rows are linear in the parameters and are written directly.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from scipy import sparse

from ..kinematics import apparent_loading_angle, drift_angle, yaw_angle
from ..model import model_forces, model_inflow
from ..parameters import BEYOND_PAPER, ParameterIndex, coefficient_of, constrain
from ..tables import Table
from .arrays import bucket
from .residuals import measured_frame, normalised_rows

__all__ = ["ProbePattern", "probe_pass", "hat_weights", "sparsity"]

# the argument each table is looked up at: delta (row 4 of the points), eps*, beta, gamma; None: the model's alpha
_TABLE_ARGUMENT = {"K_m": 4, "zeta": "eps", "uplift": "eps", "w_T": "eps", "c_P_eps": "eps", "F_Q_eps": "eps"}
_TABLE_ARGUMENT.update({"k_Hv": "beta", "F_Q_beta": "beta", "k_Hr": "gamma", "F_Q_gamma": "gamma", "c_P_alpha": None})
_COMPONENT_ROWS = {
    "w_T": (0, 1, 2),
    "longitudinal": (0,),
    "lateral": (1, 2),
    "torque": (2,),
    "swirl": (0,),
    "suction_loss": (0, 1, 2),
    "term": (0, 1, 2),  # a written term acts on one component; which one is its own, all three here
}


def _components(coefficient: str, written: bool = False) -> tuple:
    """The force components (0 F_X, 1 F_Y, 2 F_Q) a coefficient ("lateral.K_m", "w_T", ...) reaches; with
    ``written`` terms in the set, both inflow sets reach all three (a term's part reads the lateral set's
    inflow and the longitudinal set's q_jet, on any component)."""
    group = "w_T" if coefficient == "w_T" else coefficient.split(".")[0]
    if written and group in ("longitudinal", "lateral"):
        return (0, 1, 2)
    return _COMPONENT_ROWS[group]


def _written(names) -> bool:
    """Whether the coefficients ``names`` hold a written term's amplitude ("term.F_X += drag x sign delta", ...)."""
    return any(g.startswith("term.") for g in names)


def _source(comps) -> int:
    """Which of a pass's derivatives a probe of ship components ``comps`` reads, where samples are measured
    in rudder axes (a turned pair mixes F_X and F_Y): 0 the part from F_X (a longitudinal probe), 1 the part
    from F_Y and F_Q (a lateral or torque probe), 2 the whole (w_T, which reaches all three)."""
    if comps == (0,):
        return 0
    return 2 if 0 in comps else 1


def _reached(comps, row, turned):
    """Per sample, whether a probe of ship components ``comps`` reaches measured row ``row``: its own rows,
    and both in-plane rows of a sample measured in rudder axes (``turned``) where it reaches either."""
    if row in comps:
        return np.ones(turned.shape, bool)
    return turned & (row < 2) & any(c < 2 for c in comps)


def _turned(pts) -> np.ndarray:
    """Per sample, whether its in-plane pair is measured in a turned frame (row 5 of ``pts`` nonzero)."""
    pts = np.asarray(pts)
    return pts[5] != 0 if pts.shape[0] > 5 else np.zeros(pts.shape[1], bool)


def _before_inflow_cut(coefficient: str) -> bool:
    """Whether a coefficient enters the model before its inflow velocities (w_T and the inflow tables,
    eta) or after them (delta0, the torque tables, the jet swirl, the suction loss, the written terms)."""
    after = coefficient.startswith(("torque.", "term.")) or coefficient.endswith(".delta0")
    return not (after or coefficient in BEYOND_PAPER)


def _table_arguments(pts, ship):
    """The angles the tables are looked up at, per sample of ``pts`` (5 or 6 x N), keyed as in
    :data:`_TABLE_ARGUMENT`: delta (row 4 of pts), eps*, beta, gamma (the model's own kinematics)."""
    u, v, r, n, delta = (jnp.asarray(x) for x in np.asarray(pts)[:5])
    return {
        4: np.asarray(delta),
        "eps": np.asarray(apparent_loading_angle(u, n, D_P=ship.propeller.D_P)),
        "beta": np.asarray(drift_angle(u, v)),
        "gamma": np.asarray(yaw_angle(u, r, L_pp=ship.L_pp)),
    }


def hat_weights(knots, x):
    """Knot indices (2 x N) and weights (2 x N) of periodic linear interpolation at angles x [rad]:
    f(x) = w_0 v[j_0] + w_1 v[j_1] (one knot: j = 0, w = 1)."""
    x = np.asarray(x, float)
    m = knots.size
    if m == 1:
        return np.zeros((1, x.size), int), np.ones((1, x.size))
    closed = np.concatenate([knots, [knots[0] + 2 * np.pi]])
    xw = knots[0] + np.mod(x - knots[0], 2 * np.pi)
    j = np.clip(np.searchsorted(closed, xw, side="right") - 1, 0, m - 1)
    t = np.clip((xw - closed[j]) / (closed[j + 1] - closed[j]), 0.0, 1.0)
    return np.stack([j, (j + 1) % m]), np.stack([1.0 - t, t])


def sparsity(index: ParameterIndex, pts, ship, smooth, prior=()) -> np.ndarray:
    """Which residual rows each parameter can change: a table value only the samples whose argument
    (delta, eps*, beta or gamma: data, not parameters) lies between its neighbouring knots, in the
    components its set feeds (longitudinal: F_X; lateral: F_Y, F_Q; torque: F_Q; w_T: all; both
    in-plane rows of a sample measured in rudder axes for either set); c_P(alpha), whose argument moves
    with the parameters, and the scalars every sample of their components."""
    args = _table_arguments(pts, ship)
    N = np.shape(pts)[1]
    turned = _turned(pts)
    prior = np.asarray(prior, int)
    S = np.zeros((3 * N + len(smooth) + prior.size, index.n), bool)
    written = _written(index.groups)
    for coefficient, idx in index.groups.items():
        argument = _TABLE_ARGUMENT.get(coefficient.split(".")[-1])
        knots = index.knots(coefficient)
        m = knots.size
        for j, i in enumerate(idx):
            support = np.ones(N, bool)
            if index.is_table(coefficient) and argument is not None and m > 2:
                lo, hi = knots[(j - 1) % m], knots[(j + 1) % m]
                width = (hi - lo) % (2 * np.pi)
                # a tolerance above float32 rounding: a wider support only costs storage, never accuracy
                support = (args[argument] - lo + 1e-5) % (2 * np.pi) <= width + 2e-5
            for c in range(3):
                S[c * N : (c + 1) * N, i] = support & _reached(_components(coefficient, written), c, turned)
    for row, idx in enumerate(smooth):
        S[3 * N + row, idx] = True
    S[3 * N + len(smooth) :, prior] = True  # the prior rows: a dense block in the prior's columns
    return S


def _passes(probes):
    """Greedy: a probe joins the first pass whose components it does not share; the probes before the
    cut at the inflow velocities and those after it have passes apart, each set padded to a multiple of
    4 (one compilation for nearby pass counts). Returns ({coefficient: pass}, pass counts, widths)."""
    passes, counts, widths = {}, [], []
    written = _written(probes)
    for before in (True, False):
        offset = sum(widths)
        used = []
        for g in probes:
            if _before_inflow_cut(g) != before:
                continue
            comps = set(_components(g, written))
            for k, taken in enumerate(used):
                if not taken & comps:
                    taken |= comps
                    passes[g] = offset + k
                    break
            else:
                used.append(set(comps))
                passes[g] = offset + len(used) - 1
        counts.append(len(used))
        widths.append(max(4, -(-len(used) // 4) * 4))
    return passes, counts, widths


class ProbePattern:
    """The probes, the sparsity pattern and the CSC positions of the Jacobian at operating points ``pts``.

    Args:
        index: the parameters; layout: the coefficient set they belong to; pts: 5 x N operating points;
        ship: the ship; smooth: the smoothness rows (index triples); columns: per parameter, whether
        its column is computed (the others are zero).
    """

    def __init__(self, index: ParameterIndex, layout, pts, ship, smooth, columns, prior=()):
        S = sparsity(index, pts, ship, smooth, prior)
        S[:, ~np.asarray(columns, bool)] = False
        N = np.shape(pts)[1]
        self.N, self.shape = N, S.shape
        self.turned = _turned(pts)
        self.sources = 3 if np.shape(pts)[0] > 5 else 1  # the derivatives per pass (probe_pass)
        cols, rows = np.nonzero(S.T)  # column by column: the index arrays of a CSC matrix
        self.rows = rows
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=S.shape[1]))])
        self.keys = cols * S.shape[0] + rows  # sorted
        self.fitted = S.any(axis=0)
        self.groups = tuple(index.groups)
        probes = [g for g, idx in index.groups.items() if self.fitted[idx].any()]
        passes, counts, widths = _passes(probes)
        self.n_passes = sum(counts)
        seeds = np.zeros((len(self.groups), sum(widths)))  # probe (its shift) x pass
        fixed, self.moving = self._entries(index, layout, _table_arguments(pts, ship), probes, passes, seeds)
        k, src, c, i, col, wgt = (np.concatenate(a) for a in zip(*fixed)) if fixed else (np.zeros(0, int),) * 6
        pos, keep = self._positions(col, c * N + i, wgt)
        # per stored entry: its index into the probe derivatives (width x sources x 3 x N, then a zero), its
        # weight and its column; entries of the moving and smoothness probes point at the zero;
        # padded to a power of two: the compiled pass is shared by patterns of nearby sizes (the ukc
        # of a campaign, the held-out splits)
        size = bucket(self.keys.size)
        gi = np.full(size, len(seeds[0]) * self.sources * 3 * N)
        wf, cf = np.zeros(size), np.zeros(size, int)
        gi[pos], wf[pos], cf[pos] = (((k * self.sources + src) * 3 + c) * N + i)[keep], wgt[keep], col[keep]
        self.fixed = (jnp.asarray(gi), jnp.asarray(wf), jnp.asarray(cf))
        rr = 3 * N + np.repeat(np.arange(len(smooth)), 3)
        pos, keep = self._positions(smooth.ravel(), rr, np.ones(rr.size))
        self.smooth = (pos, np.tile([1.0, -2.0, 1.0], len(smooth))[keep], smooth.ravel()[keep])
        prior = np.asarray(prior, int)
        rp = 3 * N + len(smooth) + np.repeat(np.arange(prior.size), prior.size)
        pos, keep = self._positions(np.tile(prior, prior.size), rp, np.ones(rp.size))
        self.prior = (pos, keep, prior)
        self.seeds = (jnp.asarray(seeds[:, : widths[0]]), jnp.asarray(seeds[:, widths[0] :]))

    def _entries(self, index, layout, args, probes, passes, seeds):
        """The seeds of each probe's pass (written into ``seeds``), the fixed-weight entries (pass, source,
        measured row, sample, column, weight) and the probes looked up at the model's alpha."""
        N, row = self.N, {g: i for i, g in enumerate(self.groups)}
        fixed, moving = [], []
        written = _written(index.groups)
        for g in probes:
            k, comps, idx = passes[g], _components(g, written), index(g)
            seeds[row[g], k] = 1.0
            if not index.is_table(g):  # a scalar
                j, wgt = np.zeros((1, N), int), np.ones((1, N))
            elif (argument := _TABLE_ARGUMENT[g.split(".")[-1]]) is None:  # looked up at the model's alpha
                moving.append((k, comps, idx, np.asarray(coefficient_of(layout, g).knots)))
                continue
            else:
                j, wgt = hat_weights(np.asarray(coefficient_of(layout, g).knots), args[argument])
            src = _source(comps) if self.sources > 1 else 0
            for c in range(3):
                at = np.flatnonzero(_reached(comps, c, self.turned))
                for jj, ww in zip(j, wgt):
                    fixed.append((np.full(at.size, k), np.full(at.size, src), np.full(at.size, c), at, idx[jj][at], ww[at]))
        return fixed, moving

    def _positions(self, col, row, wgt):
        """Positions in the CSC data of entries (row, col); entries outside the pattern are dropped
        (columns not fitted), which is an error for a nonzero weight in a fitted column."""
        key = col * self.shape[0] + row
        pos = np.minimum(np.searchsorted(self.keys, key), max(self.keys.size - 1, 0))
        found = self.keys[pos] == key if self.keys.size else np.zeros(key.shape, bool)
        if np.any(~found & self.fitted[col] & (wgt != 0)):
            raise RuntimeError("Jacobian entry outside the sparsity pattern (a bug: the pattern is too narrow)")
        return pos[found], found

    def assemble(self, data, g, alpha, dtheta_dz, smooth_factor, smoothness, prior_U=None) -> sparse.csc_matrix:
        """The sparse Jacobian (in z): ``data`` (at least the stored entries long, writable) holds
        the entries of the data-argument probes (zero elsewhere); the c_P(alpha) entries come from
        the probe derivatives g (passes x sources x 3 x N) at alpha (N), the smoothness rows from the
        transform's derivative."""
        data = data[: self.keys.size]
        if self.moving:
            g, alpha = np.asarray(g), np.asarray(alpha)
        N = self.N
        for k, comps, idx, knots in self.moving:
            j, wgt = hat_weights(knots, alpha)
            src = _source(comps) if self.sources > 1 else 0
            for c in range(3):
                at = np.flatnonzero(_reached(comps, c, self.turned))
                for jj, ww in zip(j, wgt):
                    pos, keep = self._positions(idx[jj][at], c * N + at, ww[at])
                    data[pos] = (g[k, src, c, at] * ww[at] * dtheta_dz[idx[jj][at]])[keep]
        pos, coef, col = self.smooth
        data[pos] = smoothness * smooth_factor * coef * dtheta_dz[col]
        pos, keep, idx = self.prior
        if idx.size:  # the prior rows U (theta[idx] - mu): U times d theta / d z of its columns
            data[pos] = (np.asarray(prior_U) * dtheta_dz[idx][None, :]).ravel()[keep]
        # the index arrays are copied: the matrix is the caller's to change (the normal equations drop zeros in place)
        return sparse.csc_matrix((data, self.rows.copy(), self.indptr.copy()), shape=self.shape)


def _shifted(c, groups, s):
    """``c`` with probe k of ``groups`` moved by s[k]: a table shifted as a whole (its ``shift``),
    a scalar (eta, delta0) added to. At s = 0 the model is that of ``c``."""

    def nodes(x):
        return [coefficient_of(x, g).shift if isinstance(coefficient_of(x, g), Table) else coefficient_of(x, g) for g in groups]

    def moved(x, k):
        if not isinstance(x, Table):
            return x + s[k]
        return s[k] if x.shift is None else x.shift + s[k]

    new = [moved(coefficient_of(c, g), k) for k, g in enumerate(groups)]
    return eqx.tree_at(nodes, c, new, is_leaf=lambda x: x is None)


def _outward(rows, vel, s0, seeds_out, slots, k):
    """The forward derivatives of ``rows`` along ``k`` unit tangents of the inflow velocities (``slots``:
    the tangent index of ((u_R, v_R) longitudinal, (u_R, v_R) lateral, q_jet)), then along each column of
    ``seeds_out`` (velocities held): ((F, alpha), d) with d (k + columns) x 3 x N."""
    n = vel[2].size
    m = k + seeds_out.shape[1]
    unit = jnp.eye(m, k)

    def tangent(j):
        return jnp.broadcast_to(unit[:, j : j + 1], (m, n))

    (a, b), (e, f), q = slots
    t_vel = ((tangent(a), tangent(b)), (tangent(e), tangent(f)), tangent(q))
    t_s = jnp.concatenate([jnp.zeros((k, s0.size)), seeds_out.T])
    outward = jax.vmap(lambda tv, ts: jax.jvp(rows, (vel, s0), (tv, ts)), out_axes=((None, None), (0, 0)))
    (F, alpha), (d, _) = outward(t_vel, t_s)
    return (F, alpha), d


@functools.partial(jax.jit, static_argnames=("rebuild", "torque_model", "huber", "groups"))
def probe_pass(ship, z, kind, seeds, fixed, pts, meas, w, scale, *, rebuild, torque_model, huber, groups):
    """The probes' forward passes (module docstring) at z.

    Returns:
        (data, g, alpha, dtheta_dz): the CSC data of the fixed-weight entries, the probe derivatives
        (passes x sources x 3 x N: one source in ship axes; with a frame angle in ``pts``, the parts from
        F_X, from F_Y and F_Q, and the whole, :func:`_source`), the model's inflow angle alpha (N) and
        d theta / d z.
    """
    seeds_in, seeds_out = seeds
    c = rebuild(constrain(z, kind))
    s0 = jnp.zeros(len(groups))
    p, vel = model_inflow(ship, c, *pts[:5])

    def inflow(s):
        return model_inflow(ship, _shifted(c, groups, s), *pts[:5])[1]

    def rows(vel, s):
        out = model_forces(ship, _shifted(c, groups, s), p, vel, torque_model)
        return jnp.stack([out.F_X, out.F_Y, out.F_Q]), out.flow_y.alpha

    (ux, vx), (uy, vy), qx = jax.vmap(lambda t: jax.jvp(inflow, (s0,), (t,))[1])(seeds_in.T)
    if c.terms is None:
        # the passes of the second part: along u_R (both sets), along v_R (both sets), along the
        # longitudinal set's jet pressure q_jet (the swirl term), then one per column of seeds_out
        # (velocities held)
        (F, alpha), d = _outward(rows, vel, s0, seeds_out, ((0, 1), (0, 1), 2), 3)
        # rows 0 (F_X) come from the longitudinal set's velocities and q_jet, rows 1-2 (F_Y, F_Q) from the
        # lateral set's (d[2] is zero on rows 1-2)
        du, dv, dq = jnp.stack([ux, uy, uy], axis=1), jnp.stack([vx, vy, vy], axis=1), jnp.stack([qx, qx, qx], axis=1)
        dF = jnp.concatenate([d[0] * du + d[1] * dv + d[2] * dq, d[3:]])  # the forces' derivatives, ship axes
    else:  # written terms read both sets on any row: each set's velocities apart
        (F, alpha), d = _outward(rows, vel, s0, seeds_out, ((0, 1), (2, 3), 4), 5)
        inner = (ux, vx, uy, vy, qx)
        dF = jnp.concatenate([sum(d[j][None] * inner[j][:, None] for j in range(5)), d[5:]])
    Fm = measured_frame(F, pts)

    def normalised(t):  # the residual rows' derivative along the measured-frame tangent t (elementwise)
        return jax.jvp(lambda f: normalised_rows(f, meas, w, scale, huber), (Fm,), (measured_frame(t, pts),))[1]

    g_all = jax.vmap(normalised)(dF)
    if pts.shape[0] > 5:  # a turned pair mixes the rows of a pass's probes: their parts apart
        g_x = jax.vmap(normalised)(dF.at[:, 1:].set(0.0))
        g = jnp.stack([g_x, g_all - g_x, g_all], axis=1)
    else:
        g = g_all[:, None]
    dtheta_dz = jax.vmap(jax.grad(constrain))(z, kind)
    # the CSC data of the entries whose weights are fixed (data arguments), in one gather
    gi, wgt, col = fixed
    data = jnp.concatenate([g.ravel(), jnp.zeros(1, g.dtype)])[gi] * wgt * dtheta_dz[col]
    return data, g, alpha, dtheta_dz

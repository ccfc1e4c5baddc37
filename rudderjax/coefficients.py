"""The model's coefficient sets: named, tabulated pytrees that ``jax.grad`` reaches.

One :class:`InflowCoefficients` per force direction (the paper keeps K_m, eta and delta0 -- and in
its figures also zeta and k_H -- separately for the longitudinal and the lateral force), one
:class:`TorqueCoefficients`, the thrust wake w_T(eps*), grouped in :class:`Coefficients`, and one
such set per under-keel clearance in :class:`CoefficientsByUKC`.

Every tabulated function is a :class:`rudderjax.Table` (knots fixed, values differentiable) and
has a *null value* that reproduces the simpler model exactly:

=================  ============================  =====================================
coefficient        argument, equation            null value (effect switched off)
=================  ============================  =====================================
K_m                delta, (4.18), Fig. 5         constant
zeta               eps*, (4.19)                  constant
w_T                eps*, (4.2), (4.18)           constant
eta                scalar, (4.21)                D_P / b
delta0             scalar, (2.3)-(2.4)           0
k_Hv               beta, (4.22)                  constant
k_Hr               gamma, (4.22)                 constant (= k_Hv)
uplift             eps*, sec. 4.4.3, Q4 only     1
c_P_eps            eps*, (5.2)-(5.3)             0
c_P_alpha          alpha, (5.12)                 0
F_Q_beta           beta, (5.3)                   0
F_Q_gamma          gamma, (5.3)                  0
F_Q_eps            eps*, (5.12)                  0
=================  ============================  =====================================
"""

from __future__ import annotations

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .io import read_mmg_csv, resolve_path
from .tables import Table

__all__ = [
    "InflowCoefficients",
    "TorqueCoefficients",
    "Coefficients",
    "CoefficientsByUKC",
    "MMGParameters",
    "KCS_MMG_FILE",
    "kcs_mmg",
    "UKC_LEVELS",
    "plain_coefficients",
    "PLAIN_K_M",
    "PLAIN_ZETA",
    "PLAIN_K_H",
    "default_coefficients",
    "TORQUE_DEFAULTS",
    "mirror_coefficients",
]

UKC_LEVELS = (1.0, 0.5, 0.2, 0.1)


class InflowCoefficients(eqx.Module):
    """Coefficients of the rudder inflow for one force direction.

    Attributes:
        K_m: jet contraction K_m(delta) [-], table over the rudder angle.
        zeta: wake ratio zeta(eps*) = (1 - w_R)/(1 - w_T) [-], eq. (4.19).
        eta: share of the rudder in the propeller jet [-], eq. (4.21).
        delta0: neutral rudder angle [rad], eq. (2.4).
        k_Hv: flow straightening for drift k_Hv(beta) [-], eq. (4.22).
        k_Hr: flow straightening for yaw k_Hr(gamma) [-], eq. (4.22).
        uplift: vortex-ring multiplier on K_m over eps*, used in quadrant 4 only (sec. 4.4.3).
    """

    K_m: Table
    zeta: Table
    eta: jnp.ndarray
    delta0: jnp.ndarray
    k_Hv: Table
    k_Hr: Table
    uplift: Table


class TorqueCoefficients(eqx.Module):
    """Coefficients of the rudder torque models (5.3) and (5.12).

    Attributes:
        c_P_eps: shift of the centre of pressure with propeller loading c_P(eps*) [chords], (5.2).
        c_P_alpha: shift of the centre of pressure over the inflow angle c_P(alpha) [chords], (5.12).
        F_Q_beta: drift torque coefficient F_Q(beta) [-], (5.3).
        F_Q_gamma: yaw torque coefficient F_Q(gamma) [-], (5.3).
        F_Q_eps: propulsion torque coefficient F_Q(eps*) [-], (5.12).
    """

    c_P_eps: Table
    c_P_alpha: Table
    F_Q_beta: Table
    F_Q_gamma: Table
    F_Q_eps: Table


class Coefficients(eqx.Module):
    """A full coefficient set for one under-keel clearance.

    Attributes:
        w_T: wake factor for the thrust w_T(eps*) [-] (shared by both force directions).
        longitudinal: inflow coefficients used for F_X.
        lateral: inflow coefficients used for F_Y (and hence for the torque).
        torque: torque coefficients.
        swirl: the jet-swirl coefficient [-] of the forward force of the slipstream's swirl on the
            rudder, F_X,swirl = swirl 1/2 rho A_R q_jet (docs/model.md, "Jet swirl"); null 0 (the paper's
            model), physically >= 0.
        suction_loss: the share s of the open-water leading-edge suction that the rudder does not develop
            (docs/model.md, "Suction loss"): C_L -> C_L (1 - s sin^2 alpha), C_D -> C_D + s C_L sin alpha
            cos alpha, the normal force to the chord unchanged; null 0 (the open-water table as it is),
            physically in [0, 1] (1: the force acts normal to the chord, as on a flat plate).
        terms: the written terms (:class:`rudderjax.written_terms.WrittenTerms`), force terms beyond the
            effect library with fitted amplitudes; None (the default): none.
    """

    w_T: Table
    longitudinal: InflowCoefficients
    lateral: InflowCoefficients
    torque: TorqueCoefficients
    swirl: jnp.ndarray = 0.0
    suction_loss: jnp.ndarray = 0.0
    terms: object = None


class CoefficientsByUKC(eqx.Module):
    """One :class:`Coefficients` per under-keel clearance (fraction of draft: 1.0, 0.5, 0.2, 0.1)."""

    ukc: tuple = eqx.field(static=True)
    sets: tuple

    def __check_init__(self):
        if len(self.ukc) != len(self.sets) or len(self.ukc) == 0:
            raise ValueError("CoefficientsByUKC needs one coefficient set per ukc value")

    def __getitem__(self, ukc: float) -> Coefficients:
        for value, s in zip(self.ukc, self.sets):
            if np.isclose(value, float(ukc)):
                return s
        raise KeyError(f"no coefficient set for ukc = {ukc}; available: {list(self.ukc)}")

    def at(self, ukc: float) -> Coefficients:
        """The set at any under-keel clearance ukc > 0 (see :meth:`how`): a set of that ukc; between two
        sets of the same structure (knots), every value interpolated linearly in ukc; otherwise (outside
        the sets' range, e.g. deep water beyond the deepest set, or sets of other knots) the nearest set."""
        kind, a, b, w = self._bracket(ukc)
        if kind != "interpolated":
            return self.sets[a]
        return jax.tree_util.tree_map(lambda x, y: (1.0 - w) * x + w * y, self.sets[a], self.sets[b])

    def how(self, ukc: float) -> str:
        """How :meth:`at` makes the set of ``ukc``, in words (for reports and command-line notes)."""
        kind, a, b, w = self._bracket(ukc)
        if kind == "exact":
            return f"the set of ukc {self.ukc[a]:g}"
        if kind == "interpolated":
            return f"interpolated between the sets of ukc {self.ukc[a]:g} and {self.ukc[b]:g} (weight {w:.3g} on {self.ukc[b]:g})"
        return f"the set of the nearest ukc, {self.ukc[a]:g} (no set for ukc {float(ukc):g})"

    def _bracket(self, ukc: float):
        u = float(ukc)
        if not (np.isfinite(u) and u > 0):
            raise ValueError(f"ukc must be a finite number > 0, got {ukc!r}")
        levels = np.asarray(self.ukc, float)
        exact = np.flatnonzero(np.isclose(levels, u))
        if exact.size:
            return "exact", int(exact[0]), None, 0.0
        below, above = np.flatnonzero(levels < u), np.flatnonzero(levels > u)
        if below.size and above.size:
            a = int(below[np.argmax(levels[below])])
            b = int(above[np.argmin(levels[above])])
            same = jax.tree_util.tree_structure(self.sets[a]) == jax.tree_util.tree_structure(self.sets[b])
            if same:
                return "interpolated", a, b, float((u - levels[a]) / (levels[b] - levels[a]))
        return "nearest", int(np.argmin(np.abs(levels - u))), None, 0.0

    def replace(self, ukc: float, coefficients: Coefficients) -> CoefficientsByUKC:
        sets = tuple(coefficients if np.isclose(v, ukc) else s for v, s in zip(self.ukc, self.sets))
        return CoefficientsByUKC(ukc=self.ukc, sets=sets)


@dataclasses.dataclass(frozen=True)
class MMGParameters:
    """Published first-quadrant MMG rudder interaction values that seed the defaults.

    Attributes:
        epsilon: wake ratio at the rudder vs the propeller, (1 - w_R)/(1 - w_P).
        kappa: propeller slipstream factor in u_R.
        one_minus_wP: 1 - effective wake fraction at the propeller.
        gamma_R_pos: flow straightening for beta_R > 0.
        gamma_R_neg: flow straightening for beta_R <= 0.
        l_R_prime: effective lever of the flow straightening for yaw, / L_pp.
    """

    epsilon: float
    kappa: float
    one_minus_wP: float
    gamma_R_pos: float
    gamma_R_neg: float
    l_R_prime: float


KCS_MMG_FILE = "builtin:kcs-kp505-mmg/kcs_mmg_parameters_as_transcribed.csv"
"""The KCS MMG values (SIMMAN 2008, Yoshimura et al., as transcribed: its PROVENANCE.md), package data."""


@functools.cache
def kcs_mmg() -> MMGParameters:
    """The KCS values of :class:`MMGParameters`, read from :data:`KCS_MMG_FILE` (the one copy of them)."""
    rudder_symbols = ("epsilon", "kappa", "gamma_R_pos", "gamma_R_neg", "lR_prime")
    table = read_mmg_csv(resolve_path(KCS_MMG_FILE, None), {"rudder": rudder_symbols, "propeller": ("one_minus_wP",)})
    rudder = table["rudder"]
    return MMGParameters(
        epsilon=rudder["epsilon"],
        kappa=rudder["kappa"],
        one_minus_wP=table["propeller"]["one_minus_wP"],
        gamma_R_pos=rudder["gamma_R_pos"],
        gamma_R_neg=rudder["gamma_R_neg"],
        l_R_prime=rudder["lR_prime"],
    )


def _const(v):
    return Table.constant(v)


def _deg_table(pairs, name):
    k, v = zip(*pairs)
    return Table.from_degrees(k, v, name=name)


PLAIN_K_M = 0.605
"""K_m of the plain model by default: kappa epsilon of the KCS MMG values (:func:`kcs_mmg`), as :func:`default_coefficients`."""
PLAIN_ZETA = 0.956
"""zeta of the plain model by default: epsilon of the KCS MMG values."""
PLAIN_K_H = 0.5
"""The one k_H (k_Hv = k_Hr) of the plain model by default."""


def plain_coefficients(
    ship, ukc: float = 1.0, *, K_m: float = PLAIN_K_M, zeta: float = PLAIN_ZETA, k_H: float = PLAIN_K_H, w_T=None
) -> Coefficients:
    """The plain model of a ship: constant K_m and zeta, one constant k_H for k_Hv and k_Hr, eta = D_P/b,
    delta0 = 0, no uplift, no torque terms, no swirl, no suction loss, the longitudinal and lateral sets equal.

    The model every effect of :mod:`rudderjax.effects` adds to, the truth of the synthetic studies, and
    (with ``K_m=0.6, zeta=1.0, w_T=0.0``, :data:`rudderjax.calibration.fit.NULL_START`) the fit's null start.

    Args:
        ship: a :class:`rudderjax.Ship` (its D_P, rudder height b and, for ``w_T=None``, its coefficients).
        ukc: the ukc of the ship's w_T(eps*) table (``w_T=None``).
        K_m, zeta, k_H: the constants [-].
        w_T: None (the ship's w_T(eps*) at ``ukc``: the thrust measures it) or a constant [-].
    """
    inflow = InflowCoefficients(
        K_m=_const(K_m),
        zeta=_const(zeta),
        eta=np.asarray(float(ship.propeller.D_P / ship.rudder.height)),
        delta0=np.asarray(0.0),
        k_Hv=_const(k_H),
        k_Hr=_const(k_H),
        uplift=_const(1.0),
    )
    zero = _const(0.0)
    return Coefficients(
        w_T=ship.coefficients.at(ukc).w_T if w_T is None else _const(w_T),
        longitudinal=inflow,
        lateral=inflow,
        torque=TorqueCoefficients(c_P_eps=zero, c_P_alpha=zero, F_Q_beta=zero, F_Q_gamma=zero, F_Q_eps=zero),
        swirl=np.asarray(0.0),
        suction_loss=np.asarray(0.0),
    )


#: The named default torque sets of :func:`default_coefficients`: "fig19b" (the default, calibrated to the
#: paper's Fig. 19b) and "forward-shift" (the set of rudderjax 0.1.0: the forward shift alone, overbalanced).
TORQUE_DEFAULTS = ("fig19b", "forward-shift")

# The forward shift of the centre of pressure with propeller loading of 0.1.0 (sec. 5.1, Fig. 16), chords.
_FORWARD_SHIFT = [(-180, 0.0), (-90, 0.0), (-45, -0.08), (-15, -0.12), (0, -0.15), (20, -0.10), (45, -0.05), (90, 0.0)]
_FIG19B_STOCK = 0.14  # chords: the stock ahead of the open-water table's reference (quarter chord), calibrated
_FIG19B_OFFSET = -0.009  # F_Q(beta) for |beta| <= 60 deg: the propeller's asymmetry torque, calibrated


def _default_torque(name: str) -> TorqueCoefficients:
    """The named default torque tables (:data:`TORQUE_DEFAULTS`; docs/data.md, "Default torque coefficients")."""
    zero = _const(0.0)
    if name == "forward-shift":
        return TorqueCoefficients(
            c_P_eps=_deg_table(_FORWARD_SHIFT, "c_P_eps"), c_P_alpha=zero, F_Q_beta=zero, F_Q_gamma=zero, F_Q_eps=zero
        )
    if name != "fig19b":
        raise ValueError(f"torque defaults must be one of {TORQUE_DEFAULTS}, got {name!r}")
    c_P_eps = _deg_table([(e, _FIG19B_STOCK + v) for e, v in _FORWARD_SHIFT], "c_P_eps")
    q = _FIG19B_OFFSET
    F_Q_beta = _deg_table([(-180, 0.0), (-90, 0.0), (-60, q), (60, q), (90, 0.0)], "F_Q_beta")
    return TorqueCoefficients(c_P_eps=c_P_eps, c_P_alpha=zero, F_Q_beta=F_Q_beta, F_Q_gamma=zero, F_Q_eps=zero)


def default_coefficients(
    *, D_P: float, height: float, mmg: MMGParameters | None = None, torque: str = "fig19b"
) -> CoefficientsByUKC:
    """Illustrative four-quadrant defaults derived from first-quadrant MMG values (``mmg``; default the
    KCS values, :func:`kcs_mmg`).

    Derivation (docs/data.md, "Default coefficients and where they come from"):
      * w_T = 1 - (1 - w_P) ahead (eps* in [3, 177] deg), 0 astern (eps* in [-177, -3] deg; the
        paper: "the wake factor for the thrust in the fourth quadrant ... is mostly zero"), linear
        in between across the bollard-pull points where the wake has no effect on u_R.
      * zeta = epsilon_MMG ahead and 1 astern (no hull wake ahead of a rudder moving astern),
        with the same transitions: (4.19) and comparing (9.4) with the MMG u_R.
      * K_m = kappa epsilon_MMG, constant in delta: comparing (9.4) with the MMG u_R, the MMG kappa
        is K_m/zeta.
      * eta = D_P / b.
      * k_Hv(beta) = gamma_R+ (beta > 0) and gamma_R- (beta < 0) for |beta| <= 20 deg, rising
        linearly to 1 at |beta| = 120 deg and 1 astern (the paper: k_H -> 1 when sailing astern);
        the two signs joined linearly over -5..5 deg (v = 0 there, so v_R is continuous).
      * k_Hr(gamma) = -2 l_R' k_Hv(gamma): matching (4.22) with the MMG v_R = -gamma_R (v + l_R' L r).
      * uplift(eps*): 1 except for a bump over -25 deg < eps* < 0 (vortex-ring region, sec. 4.4.2)
        peaking at 1.5 at eps* = -12.5 deg. Illustrative: the paper's Fig. 13 values are not given.
      * torque (``torque``, :data:`TORQUE_DEFAULTS`), "fig19b" (default), calibrated to the paper's Fig. 19b
        (a stable rudder at small angles ahead, the oil-pressure loss at -10 deg at the approach condition
        ending at +7.5 deg): c_P(eps*) = 0.14 chord (the stock ahead of the open-water table's quarter
        chord) plus the forward shift with propeller loading (sec. 5.1, Fig. 16: 0 at eps* = +-90 deg,
        -0.15 chord at bollard pull, 0 in quadrants 2 and 3); F_Q(beta) = -0.009 for |beta| <= 60 deg
        (0 beyond 90 deg and astern): the torque at delta = 0 of the single-screw propeller's asymmetry.
        "forward-shift": the set of 0.1.0, the forward shift alone (overbalanced at small angles ahead).
      * F_Q(gamma), F_Q(eps*), c_P(alpha), delta0: null (0).
    The same set is used for every ukc (the MMG values are deep-water values).
    """
    mmg = kcs_mmg() if mmg is None else mmg
    ahead = 1.0 - mmg.one_minus_wP
    w_T = _deg_table([(-180, 0.0), (-177, 0.0), (-3, 0.0), (3, ahead), (177, ahead)], "w_T")
    zeta = _deg_table([(-180, 1.0), (-177, 1.0), (-3, 1.0), (3, mmg.epsilon), (177, mmg.epsilon)], "zeta")
    k_Hv = _deg_table(
        [
            (-180, 1.0),
            (-120, 1.0),
            (-20, mmg.gamma_R_neg),
            (-5, mmg.gamma_R_neg),
            (5, mmg.gamma_R_pos),
            (20, mmg.gamma_R_pos),
            (120, 1.0),
        ],
        "k_Hv",
    )
    lever = -2.0 * mmg.l_R_prime
    k_Hr = Table(
        knots=np.asarray(k_Hv.knots),
        values=np.asarray(k_Hv.values) * np.where(np.abs(np.asarray(k_Hv.knots)) < np.deg2rad(120), lever, 1.0),
    )
    uplift = _deg_table([(-180, 1.0), (-25, 1.0), (-20, 1.2), (-12.5, 1.5), (-5, 1.25), (0, 1.0)], "uplift")
    inflow = InflowCoefficients(
        K_m=_const(mmg.kappa * mmg.epsilon),
        zeta=zeta,
        eta=np.asarray(D_P / height),
        delta0=np.asarray(0.0),
        k_Hv=k_Hv,
        k_Hr=k_Hr,
        uplift=uplift,
    )
    torque = _default_torque(torque)
    one = Coefficients(
        w_T=w_T, longitudinal=inflow, lateral=inflow, torque=torque, swirl=np.asarray(0.0), suction_loss=np.asarray(0.0)
    )
    return CoefficientsByUKC(ukc=UKC_LEVELS, sets=tuple(one for _ in UKC_LEVELS))


def _mirror_inflow(c: InflowCoefficients) -> InflowCoefficients:
    return InflowCoefficients(
        K_m=c.K_m.mirrored(),
        zeta=c.zeta,
        eta=c.eta,
        delta0=-jnp.asarray(c.delta0),
        k_Hv=c.k_Hv.mirrored(),
        k_Hr=c.k_Hr.mirrored(),
        uplift=c.uplift,
    )


def mirror_coefficients(c):
    """The starboard-side set of a twin configuration from the portside one (Appendix 2).

    zeta_SS(eps*) = zeta_PS(eps*); K_m,SS(delta) = K_m,PS(-delta); k_Hv,SS(beta) = k_Hv,PS(-beta);
    k_Hr,SS(gamma) = k_Hr,PS(-gamma); delta0,SS = -delta0,PS. The torque tables follow from the
    mirror symmetry of the torque itself (F_Q -> -F_Q): F_Q,SS(beta) = -F_Q,PS(-beta),
    F_Q,SS(gamma) = -F_Q,PS(-gamma), F_Q,SS(eps*) = -F_Q,PS(eps*), c_P,SS(alpha) = c_P,PS(-alpha).
    """
    if isinstance(c, CoefficientsByUKC):
        return CoefficientsByUKC(ukc=c.ukc, sets=tuple(mirror_coefficients(s) for s in c.sets))
    if c.terms is not None:
        raise ValueError(
            "mirror_coefficients: a set with written terms cannot be mirrored yet (the terms' symmetry is not defined)"
        )
    t = c.torque
    torque = TorqueCoefficients(
        c_P_eps=t.c_P_eps,
        c_P_alpha=t.c_P_alpha.mirrored(),
        F_Q_beta=t.F_Q_beta.mirrored(odd=True),
        F_Q_gamma=t.F_Q_gamma.mirrored(odd=True),
        F_Q_eps=Table(
            knots=t.F_Q_eps.knots,
            values=-jnp.asarray(t.F_Q_eps.values),
            shift=None if t.F_Q_eps.shift is None else -t.F_Q_eps.shift,
        ),
    )
    return Coefficients(  # the swirl's forward force and the open-water suction loss are the same on the mirrored side
        w_T=c.w_T,
        longitudinal=_mirror_inflow(c.longitudinal),
        lateral=_mirror_inflow(c.lateral),
        torque=torque,
        swirl=c.swirl,
        suction_loss=c.suction_loss,
    )

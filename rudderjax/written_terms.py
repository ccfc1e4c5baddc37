"""Written terms: force terms beyond the effect library, each a part of the model times a multiplier in
one of its angles, added to one force component with a fitted amplitude.

The term search (:mod:`rudderjax.discovery.terms`) writes them from a fit's residuals; a user may write
one by hand. A :class:`Term` names

- the ``component`` it acts on, in the frame it names: ``F_X``, ``F_Y`` (ship axes), ``F_T``, ``F_N`` (the
  rudder's chord axes: tangential, positive towards the leading edge, and normal) or ``F_Q``;
- the ``part``, per sample a ship-axis vector (F_X, F_Y, F_Q) from the lateral set's inflow (the set F_Y and
  the torque are computed with), with q = 1/2 rho A_R V_R^2: the ``lift`` q C_L and the ``drag`` q C_D along
  their own directions (:mod:`rudderjax.forces`; the open-water values after the suction loss), the
  dynamic pressure along the chord (``q_chord``, (cos delta, sin delta)) and normal to it (``q_normal``,
  (-sin delta, cos delta)), the slipstream's pressure 1/2 rho A_R q_jet along the chord (``jet_chord``, the
  longitudinal set's q_jet, as in the jet swirl) and a moment q c on the stock (``q_torque``);
- the multiplier: 1, or sin(k theta), cos(k theta) (k = 1, 2) or sign(theta) of theta one of alpha (the
  lateral set's inflow angle), delta, eps*, beta, gamma.

The term's value is the part turned into the component's frame, that row, times the multiplier; it is
added to that component alone (a term on F_T moves F_X and F_Y by its value times (cos delta, sin delta)).
Every term is a force (a moment on F_Q) by construction, linear in its amplitude, and zero at amplitude 0:
the model without it, exactly.
"""

from __future__ import annotations

import dataclasses
import itertools
import re

import equinox as eqx
import jax.numpy as jnp

from .forces import rudder_force

__all__ = [
    "PARTS",
    "ANGLES",
    "MULTIPLIERS",
    "COMPONENTS",
    "Term",
    "WrittenTerms",
    "candidate_terms",
    "with_terms",
    "term_effect",
    "term_parts",
    "term_angles",
    "term_forces",
]

PARTS = ("lift", "drag", "q_chord", "q_normal", "jet_chord", "q_torque")
ANGLES = ("alpha", "delta", "eps_star", "beta", "gamma")
MULTIPLIERS = ("sin", "cos", "sin2", "cos2", "sign")
COMPONENTS = ("F_X", "F_Y", "F_T", "F_N", "F_Q")
_SYMBOL = {"alpha": "alpha", "delta": "delta", "eps_star": "eps*", "beta": "beta", "gamma": "gamma"}
_ROW = {"F_X": 0, "F_T": 0, "F_Y": 1, "F_N": 1, "F_Q": 2}


@dataclasses.dataclass(frozen=True)
class Term:
    """A written term: ``part`` times a multiplier (``kind`` of ``angle``; both None: the constant 1),
    added to ``component``."""

    part: str
    angle: str | None = None
    kind: str | None = None
    component: str = "F_X"

    def __post_init__(self):
        if self.part not in PARTS:
            raise ValueError(f"term part must be one of {list(PARTS)}, got {self.part!r}")
        if (self.angle is None) != (self.kind is None):
            raise ValueError("a term's angle and kind are given together (or neither: the constant 1)")
        if self.angle is not None and (self.angle not in ANGLES or self.kind not in MULTIPLIERS):
            raise ValueError(f"term angle must be one of {list(ANGLES)} and kind one of {list(MULTIPLIERS)}")
        if self.component not in COMPONENTS:
            raise ValueError(f"term component must be one of {list(COMPONENTS)}, got {self.component!r}")

    @property
    def formula(self) -> str:
        """``drag x sign delta`` (without the component)."""
        if self.angle is None:
            return self.part
        a = _SYMBOL[self.angle]
        f = {"sin": f"sin {a}", "cos": f"cos {a}", "sin2": f"sin 2{a}", "cos2": f"cos 2{a}", "sign": f"sign {a}"}
        return f"{self.part} x {f[self.kind]}"

    @property
    def name(self) -> str:
        """``F_X += drag x sign delta``."""
        return f"{self.component} += {self.formula}"

    @classmethod
    def parse(cls, text: str) -> Term:
        """The term written as ``"F_X += drag x sign delta"`` (:attr:`name`; ``x`` or ``*``; the multipliers
        ``sin``, ``cos``, ``sin 2``, ``cos 2``, ``sign`` of ``alpha``, ``delta``, ``eps*``, ``beta``, ``gamma``);
        ValueError naming what is wrong."""
        if "+=" not in text:
            raise ValueError(
                f"a term is written 'COMPONENT += PART [x MULTIPLIER ANGLE]', e.g. 'F_X += drag x sign delta'; got {text!r}"
            )
        component, rest = (s.strip() for s in text.split("+=", 1))
        pieces = [s.strip() for s in re.split(r"\s+[x*]\s+", rest)]
        if len(pieces) == 1:
            return cls(pieces[0], component=component)
        if len(pieces) != 2:
            raise ValueError(f"a term has one part and at most one multiplier; got {text!r}")
        words = pieces[1].replace("2", " 2 ").split()
        symbols = {v: k for k, v in _SYMBOL.items()}
        if len(words) not in (2, 3) or words[-1] not in symbols or (len(words) == 3 and words[1] != "2"):
            raise ValueError(f"multiplier {pieces[1]!r}: sin, cos, sin 2, cos 2 or sign of one of {list(symbols)}")
        kind = words[0] + ("2" if len(words) == 3 else "")
        return cls(pieces[0], symbols[words[-1]], kind, component)

    def on(self, component: str) -> Term:
        return dataclasses.replace(self, component=component)

    def multiplier(self, angles: dict):
        if self.angle is None:
            return 1.0
        x = angles[self.angle]
        return {
            "sin": jnp.sin,
            "cos": jnp.cos,
            "sin2": lambda y: jnp.sin(2 * y),
            "cos2": lambda y: jnp.cos(2 * y),
            "sign": jnp.sign,
        }[self.kind](x)

    def value(self, parts: dict, angles: dict):
        """The term at amplitude 1 in its own component [N or N m], per sample."""
        X, Y, Q = parts[self.part]
        d = angles["delta"]
        row = {
            "F_X": X,
            "F_Y": Y,
            "F_Q": Q,
            "F_T": X * jnp.cos(d) + Y * jnp.sin(d),
            "F_N": Y * jnp.cos(d) - X * jnp.sin(d),
        }[self.component]
        return row * self.multiplier(angles)


def candidate_terms(component: str = "F_X", parts=PARTS, angles=ANGLES, multipliers=MULTIPLIERS) -> list:
    """Every part alone and times every multiplier of every angle, on ``component`` (156 by default)."""
    out = [Term(p, component=component) for p in parts]
    out += [Term(p, a, k, component) for p, a, k in itertools.product(parts, angles, multipliers)]
    return out


class WrittenTerms(eqx.Module):
    """The written terms of a coefficient set: their specifications (static) and amplitudes [-] (one
    0-d array each, the values a fit moves)."""

    specs: tuple = eqx.field(static=True)
    amplitudes: tuple

    def __check_init__(self):
        if len(self.specs) != len(self.amplitudes):
            raise ValueError("one amplitude per written term")

    def amplitude(self, name: str):
        """The amplitude of the term named ``name`` (:attr:`Term.name`), or None."""
        for t, a in zip(self.specs, self.amplitudes):
            if t.name == name:
                return a
        return None


def with_terms(c, terms, amplitudes=None):
    """The coefficient set ``c`` with the written ``terms`` added after its own (amplitudes default 0: the
    same model); a term it already has is not added twice."""
    old = () if c.terms is None else c.terms.specs
    old_a = () if c.terms is None else c.terms.amplitudes
    amplitudes = [0.0] * len(terms) if amplitudes is None else list(amplitudes)
    new = [(t, a) for t, a in zip(terms, amplitudes) if t not in old]
    specs = (*old, *(t for t, _ in new))
    values = (*old_a, *(jnp.asarray(float(a)) for _, a in new))
    return dataclasses.replace(c, terms=WrittenTerms(specs=specs, amplitudes=values) if specs else None)


def term_effect(term: Term) -> str:
    """The name of ``term`` as a candidate of the growth and the discovery, ``"term.F_X += drag x sign
    delta"``: the name of its amplitude's coefficient (:func:`rudderjax.effects.effect_directions` knows it)."""
    return f"term.{term.name}"


def term_angles(alpha, point) -> dict:
    """The multipliers' angles [rad]: the lateral set's inflow angle ``alpha`` and the operating point's
    delta, eps*, beta, gamma (``point``: the model's kinematics)."""
    return {"alpha": alpha, "delta": point.delta, "eps_star": point.eps_star, "beta": point.beta, "gamma": point.gamma}


def term_parts(flow, C_L, C_D, q_jet, *, delta, rho, A_R, chord) -> dict:
    """The parts (name -> (F_X, F_Y, F_Q) ship-axis components) at the lateral set's ``flow`` with its
    open-water C_L, C_D, and the longitudinal set's jet pressure q_jet [m^2/s^2] (module docstring)."""
    lift = rudder_force(flow, C_L=C_L, C_D=0.0, rho=rho, A_R=A_R)
    drag = rudder_force(flow, C_L=0.0, C_D=C_D, rho=rho, A_R=A_R)
    q = 0.5 * rho * A_R * flow.V_R**2
    jet = 0.5 * rho * A_R * q_jet
    zero = jnp.zeros_like(q)
    cd, sd = jnp.cos(delta), jnp.sin(delta)
    return {
        "lift": (lift[0], lift[1], zero),
        "drag": (drag[0], drag[1], zero),
        "q_chord": (q * cd, q * sd, zero),
        "q_normal": (-q * sd, q * cd, zero),
        "jet_chord": (jet * cd, jet * sd, zero),
        "q_torque": (zero, zero, q * chord),
    }


def term_forces(terms: WrittenTerms | None, parts: dict, angles: dict):
    """The ship-axis (dF_X, dF_Y, dF_Q) of the written ``terms`` at their amplitudes (zeros for None)."""
    d = angles["delta"]
    zero = jnp.zeros_like(d)
    dX, dY, dQ = zero, zero, zero
    if terms is None:
        return dX, dY, dQ
    for t, a in zip(terms.specs, terms.amplitudes):
        v = a * t.value(parts, angles)
        if t.component == "F_X":
            dX = dX + v
        elif t.component == "F_Y":
            dY = dY + v
        elif t.component == "F_Q":
            dQ = dQ + v
        elif t.component == "F_T":
            dX, dY = dX + v * jnp.cos(d), dY + v * jnp.sin(d)
        else:  # F_N
            dX, dY = dX - v * jnp.sin(d), dY + v * jnp.cos(d)
    return dX, dY, dQ

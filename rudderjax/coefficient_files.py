"""Coefficient files: the JSON format the fit writes and the forcemap, sweep and ship files read.

``{"format": "rudderjax-coefficients", "version": 1, "ukc": {"1": SET, ...}}`` with every table as
``{"knots_deg", "values"}`` and delta0 in degrees, and optionally ``"torque_model"``, the torque model the
sets were fitted with (the forcemap and predict commands then use it) (docs/files.md, "Coefficient file"). Loading checks
the keys, the types and the range of every value and names the file and the key of a mistake.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import equinox as eqx
import jax
import numpy as np

from .coefficients import Coefficients, CoefficientsByUKC, InflowCoefficients, TorqueCoefficients
from .io import InputError, read_text
from .tables import Table
from .written_terms import Term, WrittenTerms

__all__ = ["save_coefficients", "load_coefficients", "file_torque_model", "to_json"]

_TORQUE_MODELS = ("2.9", "5.3", "5.12", "combined")

_FORMAT = "rudderjax-coefficients"
_SCALARS_DEG = {"delta0"}


def to_json(m) -> dict:
    """A coefficient set (or one of its parts, or a table) as the JSON-ready dict of a coefficient file:
    tables as ``{"knots_deg", "values"}`` (a table's shift folded into its values), delta0 in degrees."""
    return _host_module_to_json(jax.device_get(m))  # one transfer of every leaf, not one per value


def _host_module_to_json(m):
    if isinstance(m, Table):  # a shift (the probe Jacobian's) is folded into the values
        values = np.asarray(m.values, float).ravel() + (0.0 if m.shift is None else float(m.shift))
        return {"knots_deg": m.knots_deg().tolist(), "values": values.tolist()}
    out = {}
    for f in dataclasses.fields(m):
        v = getattr(m, f.name)
        if f.name == "terms":
            if v is not None:
                out["terms"] = [{**_term_json(t), "amplitude": float(np.asarray(a))} for t, a in zip(v.specs, v.amplitudes)]
            continue
        if isinstance(v, eqx.Module):
            out[f.name] = _host_module_to_json(v)
        elif f.name in _SCALARS_DEG:
            out[f.name + "_deg"] = float(np.rad2deg(np.asarray(v)))
        else:
            out[f.name] = float(np.asarray(v))
    return out


def _term_json(t: Term) -> dict:
    return {"component": t.component, "part": t.part, "angle": t.angle, "kind": t.kind}


def _json_to_terms(doc, path, where):
    """The written terms of a set: a list of {"component", "part", "angle", "kind", "amplitude"}."""
    if not isinstance(doc, list):
        raise InputError(f"{path}: key {where} must be a list of terms, got {type(doc).__name__}")
    specs, amplitudes = [], []
    for i, d in enumerate(doc):
        at = f"{where}[{i}]"
        if not isinstance(d, dict) or set(d) != {"component", "part", "angle", "kind", "amplitude"}:
            raise InputError(f"{path}: key {at} must have the keys component, part, angle, kind, amplitude")
        a = d["amplitude"]
        if isinstance(a, bool) or not isinstance(a, (int, float)) or not math.isfinite(a):
            raise InputError(f"{path}: key {at}.amplitude must be a finite number, got {a!r}")
        try:
            specs.append(Term(part=d["part"], angle=d["angle"], kind=d["kind"], component=d["component"]))
        except (TypeError, ValueError) as e:
            raise InputError(f"{path}: key {at}: {e}") from None
        amplitudes.append(np.asarray(float(a)))
    if len(set(specs)) < len(specs):
        raise InputError(f"{path}: key {where}: a term appears twice")
    return WrittenTerms(specs=tuple(specs), amplitudes=tuple(amplitudes)) if specs else None


def save_coefficients(path, coefficients: CoefficientsByUKC, *, torque_model: str | None = None) -> Path:
    """Write a coefficient file (JSON; tables as knots in degrees and values; with ``torque_model``, the
    torque model the sets are to be evaluated with)."""
    path = Path(path)
    doc = {
        "format": _FORMAT,
        "version": 1,
        **({"torque_model": str(torque_model)} if torque_model is not None else {}),
        "ukc": {f"{u:g}": to_json(s) for u, s in zip(coefficients.ukc, coefficients.sets)},
    }
    path.write_text(json.dumps(doc, indent=1))
    return path


def _json_to_module(cls, doc, path, where):
    if not isinstance(doc, dict):
        raise InputError(f"{path}: key {where!r} must be a table (object), got {type(doc).__name__}")
    if cls is Table:
        for key in ("knots_deg", "values"):
            if key not in doc:
                raise InputError(f"{path}: missing key {where}.{key}")
        try:
            return Table.from_degrees(doc["knots_deg"], doc["values"], name=f"{path}: {where}")
        except (TypeError, ValueError) as e:
            raise InputError(f"{path}: key {where}: {e}") from None
    kwargs = {}
    for f in dataclasses.fields(cls):
        if cls is Coefficients and f.name == "terms":  # optional: a set without written terms
            kwargs["terms"] = _json_to_terms(doc["terms"], path, f"{where}.terms") if "terms" in doc else None
            continue
        sub = _FIELD_TYPES.get((cls, f.name))
        key = f.name + "_deg" if f.name in _SCALARS_DEG else f.name
        if key not in doc and (cls, f.name) in _OPTIONAL_KEYS:
            kwargs[f.name] = np.asarray(_OPTIONAL_KEYS[(cls, f.name)])  # absent: its null (files written before it existed)
            continue
        if key not in doc:
            raise InputError(f"{path}: missing key {where}.{key}")
        if sub is not None:
            kwargs[f.name] = _json_to_module(sub, doc[key], path, f"{where}.{key}")
        else:
            v = doc[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
                raise InputError(f"{path}: key {where}.{key} must be a finite number, got {v!r}")
            kwargs[f.name] = np.asarray(np.deg2rad(v) if f.name in _SCALARS_DEG else float(v))
    unknown = set(doc) - {f.name + "_deg" if f.name in _SCALARS_DEG else f.name for f in dataclasses.fields(cls)}
    if unknown:
        raise InputError(f"{path}: unknown key(s) {sorted(unknown)} in {where}")
    return cls(**kwargs)


_OPTIONAL_KEYS = {(Coefficients, "swirl"): 0.0, (Coefficients, "suction_loss"): 0.0}

_FIELD_TYPES = {
    **{(InflowCoefficients, n): Table for n in ("K_m", "zeta", "k_Hv", "k_Hr", "uplift")},
    **{(TorqueCoefficients, n): Table for n in ("c_P_eps", "c_P_alpha", "F_Q_beta", "F_Q_gamma", "F_Q_eps")},
    (Coefficients, "w_T"): Table,
    (Coefficients, "longitudinal"): InflowCoefficients,
    (Coefficients, "lateral"): InflowCoefficients,
    (Coefficients, "torque"): TorqueCoefficients,
}


# Ranges of the coefficients a file may hold: (low, high, low included, high included, what it is). A value
# outside is an error naming the key (these are the constraints of rudderjax.parameters.constrain, closed).
_RANGES = {
    # w_T = 1 (no inflow to the propeller) is the limit of a fit's constraint w_T = 1 - softplus(z), reached in
    # floating point where no sample holds a knot back: legal, so that every fitted file loads
    "w_T": (-math.inf, 1.0, False, True, "the thrust wake fraction, eq. (4.2): w_T <= 1"),
    "K_m": (0.0, 1.0, True, True, "the jet contraction, eq. (4.18): 0 <= K_m <= 1"),
    "zeta": (0.0, math.inf, False, False, "the wake ratio, eq. (4.19): zeta > 0"),
    "eta": (0.0, 1.0, False, True, "the share of the rudder in the jet, eq. (4.21): 0 < eta <= 1"),
    "k_Hv": (0.0, math.inf, True, False, "the flow straightening for drift, eq. (4.22): k_Hv >= 0"),
    "k_Hr": (0.0, math.inf, True, False, "the flow straightening for yaw, eq. (4.22): k_Hr >= 0"),
    "uplift": (0.0, math.inf, True, False, "the vortex-ring multiplier on K_m, sec. 4.4.3: uplift >= 0"),
    "delta0": (-0.5 * math.pi, 0.5 * math.pi, True, True, "the neutral rudder angle, eq. (2.4): |delta0| <= 90 deg"),
}


def _check_ranges(c: Coefficients, path, where: str) -> None:
    parts = [("w_T", c.w_T)]
    for direction in ("longitudinal", "lateral"):
        inflow = getattr(c, direction)
        parts += [(f"{direction}.{f.name}", getattr(inflow, f.name)) for f in dataclasses.fields(inflow)]
    for name, value in parts:
        field = name.split(".")[-1]
        if field not in _RANGES:
            continue
        low, high, low_in, high_in, what = _RANGES[field]
        values = np.atleast_1d(np.asarray(value.values if isinstance(value, Table) else value, float))
        bad = ~((values >= low if low_in else values > low) & (values <= high if high_in else values < high))
        if np.any(bad):
            i = int(np.argmax(bad))
            at = f" at {value.knots_deg()[i]:g} deg" if isinstance(value, Table) and values.size > 1 else ""
            shown = f"{np.rad2deg(values[i]):g} deg" if field == "delta0" else f"{values[i]:g}"
            key = f"{where}.{name}" + ("_deg" if field == "delta0" else "")
            raise InputError(f"{path}: key {key}: {shown}{at} is out of range ({what})")


def _no_duplicate_keys(pairs):
    keys = [k for k, _ in pairs]
    repeated = sorted({k for k in keys if keys.count(k) > 1})
    if repeated:
        raise _DuplicateKey(repeated[0])
    return dict(pairs)


class _DuplicateKey(ValueError):
    pass


def file_torque_model(path) -> str | None:
    """The ``torque_model`` a coefficient file names (None where it names none; InputError for a name that
    is not a torque model)."""
    if path is None:
        return None
    try:
        doc = json.loads(read_text(Path(path)))
    except json.JSONDecodeError:
        return None  # load_coefficients names the mistake
    value = doc.get("torque_model") if isinstance(doc, dict) else None
    if value is not None and value not in _TORQUE_MODELS:
        raise InputError(f"{path}: key 'torque_model' is {value!r}; it must be one of {list(_TORQUE_MODELS)}")
    return value


def load_coefficients(path) -> CoefficientsByUKC:
    """Read a coefficient file written by :func:`save_coefficients` (or by hand).

    Raises:
        InputError: naming the file and the key, for: invalid JSON (with its line and column) or text that
            is not UTF-8, a repeated key, a ``version`` other than 1, a ukc that is not a number in (0, 10]
            or that repeats another (``"1"`` and ``"1.0"``), a missing, unknown or malformed key, and a
            value out of its range (w_T <= 1, 0 <= K_m <= 1, zeta > 0, 0 < eta <= 1, k_Hv, k_Hr, uplift >= 0,
            |delta0| <= 90 deg).
    """
    path = Path(path)
    try:
        doc = json.loads(read_text(path), object_pairs_hook=_no_duplicate_keys)
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: not valid JSON (line {e.lineno}, column {e.colno}): {e.msg}") from None
    except _DuplicateKey as e:
        raise InputError(f"{path}: key {str(e)!r} appears twice in one table") from None
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT:
        raise InputError(f"{path}: key 'format' must be {_FORMAT!r}")
    version = doc.get("version", 1)
    if isinstance(version, bool) or version != 1:
        raise InputError(f"{path}: key 'version' is {version!r}; this rudderjax reads version 1")
    if doc.get("torque_model", "5.3") not in _TORQUE_MODELS:
        raise InputError(f"{path}: key 'torque_model' is {doc['torque_model']!r}; it must be one of {list(_TORQUE_MODELS)}")
    if "ukc" not in doc or not isinstance(doc["ukc"], dict) or not doc["ukc"]:
        raise InputError(f"{path}: missing key 'ukc' (one coefficient set per under-keel clearance)")
    ukcs, sets = [], []
    for key, sub in doc["ukc"].items():
        try:
            u = float(key)
        except ValueError:
            raise InputError(f"{path}: key ukc.{key}: not a number") from None
        if not (math.isfinite(u) and 0 < u <= 10):
            raise InputError(f"{path}: key ukc.{key}: the under-keel clearance must be in (0, 10] (a fraction of the draft)")
        same = [k for k, v in zip(doc["ukc"], ukcs) if np.isclose(v, u)]
        if same:
            raise InputError(f"{path}: key ukc.{key} is the same ukc as ukc.{same[0]}; give each ukc once")
        ukcs.append(u)
        c = _json_to_module(Coefficients, sub, path, f"ukc.{key}")
        _check_ranges(c, path, f"ukc.{key}")
        sets.append(c)
    return CoefficientsByUKC(ukc=tuple(ukcs), sets=tuple(sets))

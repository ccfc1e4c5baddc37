"""Captive-test campaigns: the data format, a validating loader, and a synthetic campaign generator.

Campaign file (CSV; Parquet also accepted when pandas can read it), one row per measured sample, SI
units, axes and signs as in docs/model.md (x forward, y starboard, delta > 0 trailing edge to port,
F_Q > 0 acting to reduce delta):

=============  ======  ===========================================================================
column         unit    meaning
=============  ======  ===========================================================================
test_id        text    the captive test the sample belongs to (required)
ukc            1       under-keel clearance as a fraction of the draft, in (0, 10] (required)
u, v           m/s     surge and sway velocity (required)
r              rad/s   yaw rate (required)
n              1/s     propeller rate (required)
delta          deg     rudder angle (required)
F_X, F_Y       N       longitudinal and lateral rudder force in ship axes (a cell may be empty)
F_T, F_N       N       tangential and normal rudder force in rudder-fixed axes, as a stock gauge measures
                       them (a cell may be empty); a file has F_X, F_Y or F_T, F_N or all four
F_Q            N m     torque about the rudder stock (required column; a cell may be empty)
T_P            N       measured propeller thrust (optional)
test_type      text    e.g. "bollard", "straight", "drift", "yaw", "drift_yaw", "rudder_sweep" (optional)
sample         1       sample index within the test (optional; with it, (test_id, sample) must be unique)
=============  ======  ===========================================================================

The two frames (docs/files.md, with a figure): F_T along the chord, positive towards the leading edge,
F_N normal to it, positive to starboard at delta = 0; with delta > 0 trailing edge to port,

    F_X = F_T cos(delta) - F_N sin(delta),    F_Y = F_T sin(delta) + F_N cos(delta).

A test is measured in one frame: with all four columns each test fills one pair (its ``frame``,
"ship" or "rudder"), and the fit compares the model with each sample in the frame it was measured in
(so that its residuals carry the gauge's noise).

An empty force cell means "not measured" (real campaigns often lack the torque): the sample is left
out of that component's fit and the counts are reported. A literal ``nan`` or text in a numeric cell
is an error. Other columns are kept (``Campaign.extra``) and ignored. Nothing is dropped or altered:
every problem is an error naming the file, the row (1-based line number) and the column, or, where a
user could mean it, a warning that names them too.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np

from .io import InputError, finite_cell, read_csv_rows, resolve_path

__all__ = [
    "Campaign",
    "CampaignWarning",
    "load_campaign",
    "write_campaign",
    "concatenate",
    "reframed",
    "to_rudder_frame",
    "to_ship_frame",
    "REQUIRED",
    "FORCES",
    "FRAMES",
    "COMPONENTS",
]

REQUIRED = ("test_id", "ukc", "u", "v", "r", "n", "delta", "F_Q")  # and one frame's pair, FRAMES
FORCES = ("F_X", "F_Y", "F_Q")  # the model's components, ship axes: the rows of a fit in ship axes
FRAMES = {"ship": ("F_X", "F_Y"), "rudder": ("F_T", "F_N")}
COMPONENTS = ("F_X", "F_Y", "F_T", "F_N", "F_Q")  # every measured component a campaign can hold
_NUMERIC = ("ukc", "u", "v", "r", "n", "delta")
_OPTIONAL_NUMERIC = ("T_P", "sample")
_UNITS = {
    "ukc": "1",
    "u": "m/s",
    "v": "m/s",
    "r": "rad/s",
    "n": "1/s",
    "delta": "deg",
    "F_X": "N",
    "F_Y": "N",
    "F_T": "N",
    "F_N": "N",
    "F_Q": "N m",
    "T_P": "N",
}


class CampaignWarning(UserWarning):
    """Something a user could mean but probably does not (it names the file, row and column)."""


@dataclasses.dataclass(frozen=True)
class Campaign:
    """A captive-test campaign in memory (numpy arrays, one entry per sample).

    Attributes:
        test_id: test identifiers (str array); test_type: test types (str array, "" where not given).
        ukc, u, v, r, n, delta: the operating points (delta in degrees, as in the file).
        F_X, F_Y: measured forces in ship axes [N], NaN where not measured in them (an empty cell).
        F_Q: measured stock torque [N m], NaN where not measured.
        T_P: measured thrust [N] or None; sample: sample index or None.
        extra: other columns, as text, kept and ignored.
        source: the file it came from; lines: the file line of every sample (for messages).
        F_T, F_N: measured forces in rudder-fixed axes [N] (tangential, normal), NaN where not measured
            in them (None: all NaN).
        frame: per sample, the frame its forces were measured in, "ship" or "rudder" (None: "rudder"
            where F_T or F_N is measured, "ship" elsewhere).
    """

    test_id: np.ndarray
    test_type: np.ndarray
    ukc: np.ndarray
    u: np.ndarray
    v: np.ndarray
    r: np.ndarray
    n: np.ndarray
    delta: np.ndarray
    F_X: np.ndarray
    F_Y: np.ndarray
    F_Q: np.ndarray
    T_P: np.ndarray | None = None
    sample: np.ndarray | None = None
    extra: dict = dataclasses.field(default_factory=dict)
    source: str = ""
    lines: np.ndarray | None = None
    F_T: np.ndarray | None = None
    F_N: np.ndarray | None = None
    frame: np.ndarray | None = None

    def __post_init__(self):
        nan = np.full(np.shape(self.u), np.nan)
        for k in ("F_T", "F_N"):
            if getattr(self, k) is None:
                object.__setattr__(self, k, nan.copy())
        if self.frame is None:
            rudder = np.isfinite(self.F_T) | np.isfinite(self.F_N)
            object.__setattr__(self, "frame", np.where(rudder, "rudder", "ship").astype("<U6"))
        bad = ~np.isin(self.frame, list(FRAMES))
        if bad.any():
            raise ValueError(f"frame must be 'ship' or 'rudder', got {self.frame[bad][0]!r}")
        for frame, pair in FRAMES.items():
            other = np.zeros(self.frame.shape, bool)
            for k in pair:
                other |= np.isfinite(getattr(self, k)) & (self.frame != frame)
            if other.any():
                i = int(np.flatnonzero(other)[0])
                raise ValueError(f"sample {i}: {pair} measured but its frame is {self.frame[i]!r}")

    def __len__(self):
        return self.u.size

    def measured(self, component: str) -> np.ndarray:
        """Boolean mask of the samples where ``component`` (one of :data:`COMPONENTS`) was measured."""
        return np.isfinite(getattr(self, component))

    @property
    def components(self) -> tuple:
        """The components measured in at least one sample, in the order of :data:`COMPONENTS`."""
        return tuple(k for k in COMPONENTS if self.measured(k).any())

    @property
    def row_names(self) -> tuple:
        """The names of the three rows a fit compares (:meth:`rows`): ("F_X", "F_Y", "F_Q") in ship axes,
        ("F_T", "F_N", "F_Q") in rudder axes, ("F_X|F_T", "F_Y|F_N", "F_Q") for a campaign of both."""
        rudder = self.frame == "rudder"
        if not rudder.any():
            return FORCES
        if rudder.all():
            return (*FRAMES["rudder"], "F_Q")
        return tuple(f"{a}|{b}" for a, b in zip(*FRAMES.values())) + ("F_Q",)

    def rows(self) -> np.ndarray:
        """The measurements as the fit compares them (3 x samples): each sample's in-plane pair in its
        own frame (F_X, F_Y or F_T, F_N), then F_Q; NaN where not measured."""
        rudder = self.frame == "rudder"
        return np.stack([np.where(rudder, self.F_T, self.F_X), np.where(rudder, self.F_N, self.F_Y), self.F_Q])

    def frame_angle(self) -> np.ndarray:
        """Per sample, the angle [rad] that turns ship axes into its measured frame: delta where it was
        measured in rudder axes, 0 in ship axes."""
        return np.where(self.frame == "rudder", np.deg2rad(self.delta), 0.0)

    def counts(self) -> dict:
        """Samples per measured component that a fit can use, and how many were left out (not measured):
        the pair of each frame the campaign has, then F_Q."""
        pairs = [pair for f, pair in FRAMES.items() if (self.frame == f).any()] or [FRAMES["ship"]]
        names = [k for pair in pairs for k in pair] + ["F_Q"]
        return {k: {"used": int(self.measured(k).sum()), "not_measured": int((~self.measured(k)).sum())} for k in names}

    def select(self, mask) -> Campaign:
        """The samples where ``mask`` is true (a boolean array over samples)."""
        mask = np.asarray(mask, bool)
        pick = lambda a: None if a is None else a[mask]  # noqa: E731
        return dataclasses.replace(
            self,
            **{f.name: pick(getattr(self, f.name)) for f in dataclasses.fields(self) if f.name not in ("extra", "source")},
            extra={k: v[mask] for k, v in self.extra.items()},
        )


def reframed(campaign: Campaign, frame: str, mask=None) -> Campaign:
    """``campaign`` with the in-plane pair of the samples in ``mask`` (default all) turned into ``frame``
    ("ship" or "rudder"); a sample whose pair is half measured cannot be turned (ValueError)."""
    if frame not in FRAMES:
        raise ValueError(f"frame must be one of {list(FRAMES)}, got {frame!r}")
    mask = np.ones(len(campaign), bool) if mask is None else np.asarray(mask, bool)
    rows = campaign.rows()
    half = mask & (np.isfinite(rows[0]) != np.isfinite(rows[1]))
    if half.any():
        raise ValueError(f"sample {int(np.flatnonzero(half)[0])}: one force of the pair measured, the pair cannot be turned")
    rudder = campaign.frame == "rudder"
    X, Y = np.where(rudder, to_ship_frame(campaign.delta, rows[0], rows[1]), rows[:2])
    T, N = np.where(rudder, rows[:2], to_rudder_frame(campaign.delta, rows[0], rows[1]))
    new = np.where(mask, frame, campaign.frame)
    ship, turned = new == "ship", new == "rudder"
    nan = np.nan
    return dataclasses.replace(
        campaign,
        F_X=np.where(ship, X, nan),
        F_Y=np.where(ship, Y, nan),
        F_T=np.where(turned, T, nan),
        F_N=np.where(turned, N, nan),
        frame=new.astype("<U6"),
    )


def to_ship_frame(delta_deg, F_T, F_N):
    """(F_X, F_Y) [N] of the rudder-fixed tangential and normal forces at rudder angles ``delta_deg``."""
    d = np.deg2rad(np.asarray(delta_deg, float))
    return F_T * np.cos(d) - F_N * np.sin(d), F_T * np.sin(d) + F_N * np.cos(d)


def to_rudder_frame(delta_deg, F_X, F_Y):
    """(F_T, F_N) [N] of the ship-axis forces at rudder angles ``delta_deg`` (the inverse of :func:`to_ship_frame`)."""
    d = np.deg2rad(np.asarray(delta_deg, float))
    return F_X * np.cos(d) + F_Y * np.sin(d), -F_X * np.sin(d) + F_Y * np.cos(d)


def concatenate(parts) -> Campaign:
    """One campaign of the samples of ``parts`` in order (their test ids must differ; T_P kept where every
    part has it; the extra columns every part has)."""
    parts = list(parts)
    if not parts:
        raise ValueError("no campaigns to join")
    ids = [set(p.test_id.tolist()) for p in parts]
    if sum(len(i) for i in ids) != len(set().union(*ids)):
        raise ValueError("the campaigns share test ids")
    join = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
    optional = {k: join(k) if all(getattr(p, k) is not None for p in parts) else None for k in ("T_P", "sample")}
    keys = set.intersection(*(set(p.extra) for p in parts))
    return Campaign(
        **{k: join(k) for k in ("test_id", "test_type", "ukc", "u", "v", "r", "n", "delta", *COMPONENTS, "frame")},
        **optional,
        extra={k: np.concatenate([p.extra[k] for p in parts]) for k in sorted(keys)},
        source=parts[0].source,
    )


def _read_rows(path: Path):
    """(header, rows with their line numbers) from a CSV or Parquet file."""
    if path.suffix.lower() in (".parquet", ".pq"):
        try:
            import pandas as pd

            frame = pd.read_parquet(path)
        except ImportError as e:
            raise InputError(f"{path}: reading Parquet needs pandas with pyarrow or fastparquet ({e})") from None
        header = [str(c) for c in frame.columns]
        rows = []
        for i, rec in enumerate(frame.itertuples(index=False), start=2):
            cells = []
            for value in rec:
                if value is None or (isinstance(value, float) and math.isnan(value)):
                    cells.append("")  # Parquet nulls are empty cells
                else:
                    cells.append(str(value))
            rows.append((i, cells))
        return header, rows
    header, rows, _ = read_csv_rows(path)
    return header, rows


def load_campaign(path) -> Campaign:
    """Read and validate a campaign file; see the module docstring for the format.

    Raises:
        InputError: naming the file, the line and the column, for: a missing required column, a
            non-numeric or NaN value, an empty file, a duplicated (test_id, sample) row (or a row
            repeated exactly, without a ``sample`` column), an ``ukc`` outside (0, 10], a ``delta``
            outside [-180, 180] deg, a ``sample`` that is not a whole number >= 0, a test whose rows have
            different ``ukc`` values, a force or ``T_P`` column whose measured values are all zero. The
            text may be UTF-8 (with or without a byte-order mark) or UTF-16 with one; the delimiter a
            comma, a tab or a semicolon (read from the header).
    Warns:
        CampaignWarning: a ``delta`` column that looks like radians (every |delta| <= 0.62, i.e. 35 deg
            in radians, with non-integer values); an ``n`` column that looks like rpm (|n| > 60 1/s).
    """
    path = resolve_path(str(path), None)  # builtin:NAME is a file of the package data (e.g. builtin:examples/...)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    header, rows = _read_rows(path)
    _check_header(path, header, rows)
    col = {h: j for j, h in enumerate(header)}
    n_rows = len(rows)
    forces = tuple(k for k in COMPONENTS if k in col)
    numeric = {k: np.empty(n_rows) for k in _NUMERIC + forces}
    optional = {k: np.empty(n_rows) for k in _OPTIONAL_NUMERIC if k in col}
    text = {k: [] for k in ("test_id", "test_type") if k in col}
    extra_names = [h for h in header if h not in (*REQUIRED, *COMPONENTS, *_OPTIONAL_NUMERIC, "test_type")]
    extra = {h: [] for h in extra_names}
    lines = np.empty(n_rows, dtype=int)
    for i, (line, row) in enumerate(rows):
        lines[i] = line
        if len(row) != len(header):
            raise InputError(f"{path}, line {line}: {len(row)} cells but the header has {len(header)}")
        for k in text:
            value = row[col[k]].strip()
            if k == "test_id" and not value:
                raise InputError(f"{path}, line {line}, column 'test_id': empty test id")
            text[k].append(value)
        for k, arr in (*numeric.items(), *optional.items()):
            cell = row[col[k]].strip()
            if cell == "" and (k in COMPONENTS or k == "T_P"):
                arr[i] = np.nan  # not measured
                continue
            arr[i] = finite_cell(path, line, k, cell, hint=" (leave a force cell empty where it was not measured)")
        for k in extra_names:
            extra[k].append(row[col[k]])
    ukc = numeric["ukc"]
    bad = np.flatnonzero(~((ukc > 0) & (ukc <= 10)))
    if bad.size:
        i = bad[0]
        raise InputError(f"{path}, line {lines[i]}, column 'ukc': {ukc[i]:g} is outside (0, 10] (a fraction of the draft)")
    test_id = np.asarray(text["test_id"], dtype=str)
    _check_duplicates(path, header, rows, test_id, optional.get("sample"), lines)
    _check_ranges(path, numeric, optional, lines, test_id)
    _check_not_all_zero(path, numeric, optional, lines)
    frame = _frames(path, numeric, lines, test_id)
    delta = numeric["delta"]
    if np.all(np.abs(delta) <= 0.62) and np.any(np.abs(delta - np.round(delta)) > 1e-9):
        i = int(np.argmax(np.abs(delta)))
        warnings.warn(
            f"{path}, column 'delta': every |delta| <= 0.62 with non-integer values (largest at line {lines[i]}: "
            f"{delta[i]:g}); delta must be in degrees, this looks like radians",
            CampaignWarning,
            stacklevel=2,
        )
    return Campaign(
        test_id=test_id,
        test_type=np.asarray(text.get("test_type", [""] * n_rows), dtype=str),
        **{k: numeric[k] for k in _NUMERIC},
        **{k: numeric.get(k, np.full(n_rows, np.nan)) for k in COMPONENTS},
        T_P=optional.get("T_P"),
        sample=optional.get("sample"),
        extra={k: np.asarray(v, dtype=str) for k, v in extra.items()},
        source=str(path),
        lines=lines,
        frame=frame,
    )


def _frames(path, numeric, lines, test_id) -> np.ndarray:
    """Per sample its frame ("ship" or "rudder"): the pair of columns it fills; a row that fills both, or a
    test whose rows fill different pairs, is an error; a row that fills neither takes its test's frame
    (or the file's, where the file has one pair)."""
    has = {f: np.zeros(len(lines), bool) for f in FRAMES}
    for f, pair in FRAMES.items():
        for k in pair:
            if k in numeric:
                has[f] |= np.isfinite(numeric[k])
    both = np.flatnonzero(has["ship"] & has["rudder"])
    if both.size:
        i = both[0]
        raise InputError(
            f"{path}, line {lines[i]}, column 'F_T': the row has both F_X/F_Y and F_T/F_N values; a sample is "
            "measured in one frame (ship axes F_X, F_Y or the rudder's F_T, F_N)"
        )
    default = "rudder" if "F_X" not in numeric else "ship"
    frame = np.where(has["rudder"], "rudder", np.where(has["ship"], "ship", "")).astype("<U6")
    first: dict = {}
    for i, (t, f) in enumerate(zip(test_id.tolist(), frame.tolist())):
        if not f:
            continue
        j = first.setdefault(t, i)
        if frame[j] != f:
            raise InputError(
                f"{path}, line {lines[i]}, column {FRAMES[f][0]!r}: test {t!r} is measured in {f} axes here and in "
                f"{frame[j]} axes at line {lines[j]} (one test, one frame)"
            )
    for i in np.flatnonzero(frame == ""):
        j = first.get(test_id[i])
        frame[i] = frame[j] if j is not None else default
    return frame


def _check_header(path, header, rows):
    """One-line errors for duplicated or missing required columns and for a file without data rows."""
    if len(set(header)) != len(header):
        raise InputError(f"{path}: duplicated column names in header {header}")
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise InputError(f"{path}: missing required column(s) {missing}; header is {header}")
    pairs = [f for f, pair in FRAMES.items() if all(k in header for k in pair)]
    half = [k for pair in FRAMES.values() for k in pair if k in header and not all(c in header for c in pair)]
    if half or not pairs:
        raise InputError(
            f"{path}: the in-plane forces need the columns F_X, F_Y (ship axes) or F_T, F_N (rudder-fixed axes), "
            f"or all four{f' (only {half} found)' if half else ''}; header is {header}"
        )
    if not rows:
        raise InputError(f"{path}: no data rows")


def _check_not_all_zero(path, numeric, optional, lines):
    """A force or T_P column whose measured values are all exactly 0 is an error (it was not measured)."""
    for k in (*COMPONENTS, "T_P"):
        f = numeric[k] if k in numeric else optional.get(k)
        if f is None:
            continue
        measured = np.isfinite(f)
        if measured.any() and np.all(f[measured] == 0):
            raise InputError(
                f"{path}, column {k!r}: every measured value is exactly 0 (lines {lines[measured][0]}..{lines[measured][-1]}); "
                "leave the cells empty if the component was not measured"
            )


def _check_ranges(path, numeric, optional, lines, test_id):
    """Values that cannot be right: an error naming the line and the column (a warning where they could)."""
    delta = numeric["delta"]
    bad = np.flatnonzero(np.abs(delta) > 180.0)
    if bad.size:
        i = bad[0]
        raise InputError(f"{path}, line {lines[i]}, column 'delta': {delta[i]:g} is outside [-180, 180] deg")
    sample = optional.get("sample")
    if sample is not None:
        bad = np.flatnonzero((sample < 0) | (sample != np.round(sample)))
        if bad.size:
            i = bad[0]
            raise InputError(f"{path}, line {lines[i]}, column 'sample': {sample[i]:g} is not a whole number >= 0")
    ukc = numeric["ukc"]
    first = {}
    for i, (t, u) in enumerate(zip(test_id.tolist(), ukc.tolist())):
        j = first.setdefault(t, i)
        if ukc[j] != u:
            raise InputError(
                f"{path}, line {lines[i]}, column 'ukc': test {t!r} has ukc {u:g} here and {ukc[j]:g} at line {lines[j]} "
                "(one test runs at one under-keel clearance)"
            )
    n = numeric["n"]
    if np.any(np.abs(n) > 60.0):
        i = int(np.argmax(np.abs(n)))
        warnings.warn(
            f"{path}, column 'n': |n| up to {abs(n[i]):g} 1/s (line {lines[i]}); n is in revolutions per second, "
            "this looks like rpm",
            CampaignWarning,
            stacklevel=3,
        )


def _check_duplicates(path, header, rows, test_id, sample, lines):
    if sample is not None:
        keys = list(zip(test_id.tolist(), sample.tolist()))
        what = "(test_id, sample)"
    else:
        keys = [tuple(c.strip() for c in row) for _, row in rows]
        what = "row (every cell; add a 'sample' column to index samples within a test)"
    first = {}
    for i, key in enumerate(keys):
        if key in first:
            raise InputError(
                f"{path}, line {lines[i]}, column 'test_id': duplicated {what} {key[:2]!r}, first at line {first[key]}"
            )
        first[key] = lines[i]


def write_campaign(path, campaign: Campaign) -> Path:
    """Write a campaign as CSV (empty cells where a force was not measured): the F_X, F_Y columns, the
    F_T, F_N columns, or both pairs, as the campaign's frames need."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames = [f for f in FRAMES if (campaign.frame == f).any()] or ["ship"]
    forces = tuple(k for f in frames for k in FRAMES[f]) + ("F_Q",)
    numeric = _NUMERIC + forces + (("T_P",) if campaign.T_P is not None else ())
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["test_id", "test_type", "sample", *numeric, *campaign.extra])
        sample = campaign.sample if campaign.sample is not None else np.arange(len(campaign))
        for i in range(len(campaign)):
            row = [campaign.test_id[i], campaign.test_type[i], f"{int(sample[i])}"]
            for k in numeric:
                x = getattr(campaign, k)[i]
                row.append("" if not np.isfinite(x) else repr(float(x)))
            row.extend(campaign.extra[k][i] for k in campaign.extra)
            w.writerow(row)
    return path

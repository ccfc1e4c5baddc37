"""Convert HMRI's KVLCC2 rudder-angle runs (SIMMAN 2014) to a rudderjax campaign file.

Run from the repository root:  python scripts/convert_hmri.py
Reads  rudderjax/data/kvlcc2-hmri-rudder-angle/hmri_rudder_angle_runs.csv (the rows verbatim)
Writes rudderjax/data/examples/kvlcc2_hmri_rudder_angle.csv (the package example campaign)

The conversion, and what it infers (PROVENANCE.md beside the data says why):

- The primed forces are F' = F / (1/2 rho U^2 L_pp^2), with U the carriage speed ``Speed(m/s)``,
  L_pp = 6.8279 m and rho = 1000 kg/m^3 (fresh water). The file does not say so: inferred from the
  plausibility of the forces (a thrust of 39 N at self propulsion, a rudder normal-force coefficient
  of about 0.8 at 25 deg), against 2.3 N for the alternative 1/2 rho U^2 L_pp T.
- F_T = RX', F_N = RY': the movable rudder part's tangential and normal forces in rudder-fixed axes,
  as the three-component gauge on the rudder stock measures them (F_T along the chord, positive
  towards the leading edge; F_N positive to starboard at delta = 0; RY' > 0 for delta > 0, the
  package's rudder-angle sign). Not ship-axis F_X, F_Y: at delta = 25 deg the hull's X drops four
  times more than RX' does (PROVENANCE.md, "The gauge's axes"). T_P = TX' (the propeller thrust).
- u = U, v = 0, r = 0 (beta = 0 and r = 0 in every run), n = rps, delta in degrees.
- F_Q is not measured: left empty. ukc = 10: the tank is deep (many drafts); no coefficient set is
  needed at that depth (the fit starts from the nearest set of the ship).
- One sample per run (static runs, one averaged value), test type "rudder_sweep" (the runs of one
  speed sweep the rudder angle).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "rudderjax" / "data" / "kvlcc2-hmri-rudder-angle" / "hmri_rudder_angle_runs.csv"
OUT = ROOT / "rudderjax" / "data" / "examples" / "kvlcc2_hmri_rudder_angle.csv"

RHO, L_PP, UKC = 1000.0, 6.8279, 10.0
COLUMNS = ("test_id", "test_type", "sample", "ukc", "u", "v", "r", "n", "delta", "F_T", "F_N", "F_Q", "T_P")


def convert_rows(rows) -> list[dict]:
    """The campaign rows of the HMRI rows (dicts keyed by the HMRI header)."""
    out = []
    for row in rows:
        if row["test type"].strip() != "rudder angle":
            continue
        if float(row["beta(deg)"]) != 0.0 or float(row["r"]) != 0.0:
            raise ValueError(f"run {row['Run No.']}: beta and r must be 0 in the rudder-angle runs")
        U = float(row["Speed(m/s)"])
        q = 0.5 * RHO * U * U * L_PP * L_PP  # the force scale of the primes [N]
        out.append(
            {
                "test_id": f"hmri-{row['Run No.'].strip()}",
                "test_type": "rudder_sweep",
                "sample": 0,
                "ukc": UKC,
                "u": U,
                "v": 0.0,
                "r": 0.0,
                "n": float(row["rps"]),
                "delta": float(row["delta(deg)"]),
                "F_T": float(row["RX'"]) * q,
                "F_N": float(row["RY'"]) * q,
                "F_Q": "",
                "T_P": float(row["TX'"]) * q,
            }
        )
    return out


def write(rows, path: Path) -> Path:
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.10g}" if isinstance(v, float) else v) for k, v in r.items()})
    return path


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    src = Path(args[0]) if args else SRC
    out = Path(args[1]) if len(args) > 1 else OUT
    with src.open(newline="") as fh:
        rows = convert_rows(csv.DictReader(fh))
    print(f"wrote {write(rows, out)}: {len(rows)} runs")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Derive the built-in open-water tables from section data: the KCS rudder (NACA 0018, aspect ratio 1.8,
all-movable) and the KVLCC2 semi-balanced horn rudder (the same section and aspect ratio, with the
horn's flap effectiveness, step 6).

Run from the repository root:  python scripts/derive_open_water.py
Reads  rudderjax/data/sheldahl-klimas/{naca0018_sk_m180to180.csv, sandia_cm_naca0012_0015_via_shipsim.csv}
Writes rudderjax/data/kcs_rudder_naca0018_ar18.csv and rudderjax/data/kvlcc2_horn_rudder_naca0018_ar18.csv
(alpha_deg, C_L, C_D, c_P)

The method (documented in docs/data.md, section "Open-water characteristics"):

1. Section data: Sheldahl & Klimas (1981) NACA 0018 at Re = 3.6e5 (the Reynolds number of the
   1/52.667 model rudder, chord 0.104 m at 1-3 m/s), alpha = 0..180 deg.
2. Attached-flow lifting-line correction to aspect ratio AR (Prandtl; e.g. Anderson, Fundamentals
   of Aerodynamics, ch. 5): the section works at the effective angle alpha_2D, the wing at
   alpha = alpha_2D + C_L/(pi AR) and has the induced drag C_L^2/(pi AR). It is applied with weight
   w(phi), where phi = min(|alpha|, 180 - |alpha|) is the angle between flow and chord line:
   w = 1 for phi <= 15 deg, cos^2 fade to w = 0 at phi = 45 deg (it is a small-angle theory; the
   reversed-flow side near 180 deg is treated the same way).
3. Separated-flow finite-aspect-ratio correction: Viterna & Corrigan (1982) give the drag of a
   finite wing at 90 deg as C_D,max = 1.11 + 0.018 AR (1.142 at AR = 1.8) against 1.80 in the 2-D
   data. The separated-flow forces (mostly normal force) are scaled by
   s = 1 - (1 - C_D,max/C_D,2D(90))(1 - w).
4. Centre of pressure: NACA 0015 quarter-chord moment coefficients (Sandia data via ShipSIM, mean of
   Re = 3.6e5 and 6.8e5, 5-point running median against digitising scatter) -- a SUBSTITUTE: the
   source has no moment data for the 0018. With the rudder stock at 25 % of the chord from the
   leading edge (the KCS balance ratio A_B/A_R = 0.0049/0.0196 = 0.25), the centre of pressure aft
   of the stock, in chords, is c_P = -C_m,1/4 / C_N with the 2-D normal-force coefficient
   C_N = C_L cos a + C_D sin a. Where |C_N| < 0.3 (near 0 and 180 deg, where the ratio is 0/0) it
   is blended to the thin-aerofoil limits c_P = 0 at 0 deg (quarter chord) and 0.5 at 180 deg
   (three-quarter chord).
5. Symmetry: C_L odd, C_D and c_P even in alpha; resampled on a 1-deg grid -180..179 deg.
6. Horn rudder (KVLCC2 only): the horn, fixed at delta = 0, stands ahead of the movable blade over
   the upper part of the span, where the blade acts as a flap. Thin-aerofoil theory gives a flap of
   chord fraction E the lift effectiveness tau = 1 - (theta - sin theta)/pi, cos theta = 1 - 2E; over
   a span share h behind the horn the blade at angle alpha then works like an all-movable foil at
   tau alpha, elsewhere at alpha, so the whole blade at k alpha with k = 1 - h (1 - tau). Assumed
   from the SIMMAN 2014 KVLCC2 drawings' proportions (not given in the data file): h = 0.5, E = 0.7,
   tau = 0.66, k = 0.83. Applied in attached flow with the weight w of step 2 (effective angle
   alpha (1 - (1 - k) w)), not in separated flow (the blade's normal force at 90 deg is its own):
   a lower lift slope and a stall delayed to about 1/k of the all-movable stall angle, as horn
   rudders show in open-water tests (e.g. Molland & Turnock, Marine Rudders and Control Surfaces).
   The stock position of the horn rudder is not in the data; c_P keeps the 0.25-chord stock of step 4
   (the KVLCC2 campaign has no torque measured).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "rudderjax" / "data" / "sheldahl-klimas"
OUT = ROOT / "rudderjax" / "data" / "kcs_rudder_naca0018_ar18.csv"
OUT_HORN = ROOT / "rudderjax" / "data" / "kvlcc2_horn_rudder_naca0018_ar18.csv"

AR = 1.8
RE = 360000.0
STOCK_FROM_LE = 0.25
PHI_ATTACHED, PHI_SEPARATED = 15.0, 45.0


def load_section():
    rows = list(csv.DictReader((SRC / "naca0018_sk_m180to180.csv").open()))
    a = np.array([float(r["alpha_deg"]) for r in rows if float(r["Re"]) == RE])
    cl = np.array([float(r["CL"]) for r in rows if float(r["Re"]) == RE])
    cd = np.array([float(r["CD"]) for r in rows if float(r["Re"]) == RE])
    keep = a >= 0
    return a[keep], cl[keep], cd[keep]


def load_cm():
    rows = list(csv.DictReader((SRC / "sandia_cm_naca0012_0015_via_shipsim.csv").open()))
    rows = [r for r in rows if r["section"] == "NACA0015"]
    alphas = sorted({float(r["alpha_deg"]) for r in rows})
    cm = np.array([np.mean([float(r["Cm_quarter_chord"]) for r in rows if float(r["alpha_deg"]) == a]) for a in alphas])
    cm_med = cm.copy()
    for i in range(2, len(cm) - 2):
        cm_med[i] = np.median(cm[i - 2 : i + 3])
    return np.array(alphas), cm_med


def weight(alpha_deg):
    phi = np.minimum(np.abs(alpha_deg), 180.0 - np.abs(alpha_deg))
    t = np.clip((phi - PHI_ATTACHED) / (PHI_SEPARATED - PHI_ATTACHED), 0.0, 1.0)
    return np.cos(0.5 * np.pi * t) ** 2


def horn_effectiveness(h=0.5, E=0.7):
    """k = 1 - h (1 - tau(E)), tau the thin-aerofoil flap effectiveness (step 6)."""
    theta = np.arccos(1.0 - 2.0 * E)
    tau = 1.0 - (theta - np.sin(theta)) / np.pi
    return 1.0 - h * (1.0 - tau), tau


def horn_angle(alpha_deg, k):
    """The all-movable foil's angle at which the horn rudder's blade at alpha_deg (0..180) works (step 6)."""
    w = weight(alpha_deg)
    factor = 1.0 - (1.0 - k) * w
    return np.where(alpha_deg <= 90.0, alpha_deg * factor, 180.0 - (180.0 - alpha_deg) * factor)


def main():
    grid, CL, CD, CP = derive()
    write(OUT, grid, CL, CD, CP, "KCS rudder open-water characteristics, NACA 0018, aspect ratio 1.8 (illustrative, derived).")
    k, tau = horn_effectiveness()
    a_eff = horn_angle(grid, k)
    hCL, hCD, hCP = (np.interp(a_eff, grid, x) for x in (CL, CD, CP))
    write(
        OUT_HORN,
        grid,
        hCL,
        hCD,
        hCP,
        f"KVLCC2 semi-balanced horn rudder, NACA 0018, aspect ratio 1.8, horn effectiveness k = {k:.3f} (tau = {tau:.3f}) "
        "(illustrative, derived; step 6).",
    )


def derive():
    """The all-movable NACA 0018, AR 1.8 curves on a 1-deg grid 0..180 deg (steps 1-4)."""
    a2, cl2, cd2 = load_section()
    # refine the 2-D data to 0.25 deg so that the mapped curve is smooth after resampling
    fine = np.arange(0.0, 180.0 + 1e-9, 0.25)
    cl2f = np.interp(fine, a2, cl2)
    cd2f = np.interp(fine, a2, cd2)
    w = weight(fine)
    a_cm, cm = load_cm()
    cmf = np.interp(fine, a_cm, cm)

    alpha3 = fine + w * np.rad2deg(cl2f / (np.pi * AR))
    if not np.all(np.diff(alpha3) > 0):
        raise SystemExit("lifting-line mapping is not monotone; check the weights")
    cd_max_3d = 1.11 + 0.018 * AR
    s = 1.0 - (1.0 - cd_max_3d / np.interp(90.0, a2, cd2)) * (1.0 - w)
    cl3 = cl2f * s
    cd3 = (cd2f + w * cl2f**2 / (np.pi * AR)) * s

    rad = np.deg2rad(fine)
    cn = cl2f * np.cos(rad) + cd2f * np.sin(rad)
    cp_ratio = np.where(np.abs(cn) > 1e-9, -cmf / np.where(np.abs(cn) > 1e-9, cn, 1.0), 0.0)
    cp_limit = np.where(fine < 90.0, 0.0, 0.5)
    blend = np.clip((np.abs(cn) - 0.1) / 0.2, 0.0, 1.0)  # 0 below |C_N| = 0.1, 1 above 0.3
    cp = blend * cp_ratio + (1.0 - blend) * cp_limit

    grid = np.arange(0.0, 180.0 + 1e-9, 1.0)
    CL = np.interp(grid, alpha3, cl3)
    CD = np.interp(grid, alpha3, cd3)
    CP = np.interp(grid, alpha3, cp)
    CL[0] = CL[-1] = 0.0
    return grid, CL, CD, CP


def write(out, grid, CL, CD, CP, title):
    """Mirror (C_L odd, C_D and c_P even; -180..179 deg) and write the table."""
    full_a = np.concatenate([-grid[::-1], grid[1:-1]]) + 0.0
    full_cl = np.concatenate([-CL[::-1], CL[1:-1]])
    full_cd = np.concatenate([CD[::-1], CD[1:-1]])
    full_cp = np.concatenate([CP[::-1], CP[1:-1]])
    with out.open("w", newline="") as fh:
        fh.write(f"# {title}\n")
        fh.write("# Derived by scripts/derive_open_water.py from Sheldahl & Klimas (1981) NACA 0018, Re 3.6e5,\n")
        fh.write("# lifting-line (Prandtl) + Viterna-Corrigan (1982) aspect-ratio corrections; c_P from NACA 0015\n")
        fh.write("# moment data (substitute). c_P: centre of pressure aft of the rudder stock in chords; stock at\n")
        fh.write(f"# {STOCK_FROM_LE:.2f} chord from the leading edge. See docs/data.md, 'Open-water characteristics'.\n")
        fh.write("alpha_deg,C_L,C_D,c_P\n")
        for row in zip(full_a, full_cl, full_cd, full_cp):
            fh.write("{:.0f},{:.5f},{:.5f},{:.5f}\n".format(*row))
    i = np.argmax(CL[:90])
    print(
        f"wrote {out}: C_L,max = {CL[i]:.3f} at {grid[i]:.0f} deg; C_D(90) = {CD[90]:.3f}; "
        f"dC_L/dalpha(0) = {np.rad2deg(CL[2] - CL[0]) / 2:.2f} /rad; c_P(10,30,90,170) = "
        f"{CP[10]:.3f}, {CP[30]:.3f}, {CP[90]:.3f}, {CP[170]:.3f}"
    )


if __name__ == "__main__":
    main()

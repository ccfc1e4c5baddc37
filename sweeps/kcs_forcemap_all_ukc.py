"""Sweep: the full four-quadrant KCS force map (delta -35..35 deg x eps* -180..180 deg) at every ukc.

Copy and edit. Run:  python sweeps/kcs_forcemap_all_ukc.py --out DIR
Writes DIR/ukc_<pct>/forcemap.nc and forcemap.png per under-keel clearance.
"""

import argparse
from pathlib import Path

import numpy as np

import rudderjax as rj
from rudderjax.app.forcemap_job import force_map_2d, write_force_map

SHIP = "kcs"
DELTA_DEG = np.arange(-35.0, 35.0 + 1e-9, 1.0)
EPS_STAR_DEG = np.arange(-180.0, 180.0 + 1e-9, 1.0)
TORQUE_MODEL = "5.3"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    ship = rj.load_ship(SHIP)
    for ukc in ship.coefficients.ukc:
        ds = force_map_2d(ship, delta=DELTA_DEG, eps_star=EPS_STAR_DEG, ukc=ukc, torque_model=TORQUE_MODEL)
        nc, png = write_force_map(ds, Path(args.out) / f"ukc_{100 * ukc:.0f}")
        print(f"ukc {ukc:g}: {nc}, {png}")


if __name__ == "__main__":
    main()

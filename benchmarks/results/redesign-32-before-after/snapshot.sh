#!/usr/bin/env bash
# snapshot.sh SRC OUT: run the repository's examples with the package from SRC, outputs into OUT
set -u
HERE=$(cd "$(dirname "$0")" && pwd)
SRC=$1; OUT=$2; mkdir -p "$OUT"; cd "$OUT"
PY="env PYTHONPATH=$SRC RUDDERJAX_NO_CACHE=1 python $HERE/run_cli.py"
run(){ name=$1; shift; echo "== $name: $*" >> log.txt; /usr/bin/time -f "$name %e s" -a -o times.txt $PY "$@" >> log.txt 2>&1; echo "rc=$?" >> log.txt; }
run forcemap forcemap --ship kcs --out forcemap
run forcemap512 forcemap --ship kcs --ukc 0.5 --torque-model 5.12 --delta-step 5 --eps-step 10 --out forcemap512
run fig7 sweep $SRC/sweeps/kcs_fig7_zeta.toml --out fig7
run bollard sweep $SRC/sweeps/kcs_km_bollard.toml --out bollard
run jac sweep $SRC/sweeps/kcs_jacobian.toml --out jacobian
run steer_zz steer --case zigzag --out steer_zigzag
run steer_oil steer --case oil-loss --out steer_oil
run steer_imo steer --case imo --out steer_imo
run man_zz manoeuvre --case zigzag --rudder both --out man_zigzag
run man_turn manoeuvre --case turning --out man_turning
run man_turn_mmg manoeuvre --case turning --rudder mmg --out man_turning_mmg
run man_stop manoeuvre --case stop --out man_stop
run man_zz_model manoeuvre --case zigzag --ship kvlcc2-model --steering gear --out man_zz_model
run camp campaign --size small --seed 3 --ukc 1.0 --out camp.csv
run camp_eff campaign --size small --seed 4 --ukc 1.0 --effect vortex_ring_uplift=1.5 --out camp_eff.csv
run fit_growth fit camp.csv --out fit_growth
run fit_grad fit camp.csv --schedule graduated --out fit_grad
run predict predict camp.csv --coefficients fit_growth/coefficients.json --out predict
run fit_kvlcc2 fit builtin:examples/kvlcc2_hmri_rudder_angle.csv --ship kvlcc2-hmri --out fit_kvlcc2
run discover discover camp_eff.csv --out discover
run plan plan --budget 12 --pool small --out plan

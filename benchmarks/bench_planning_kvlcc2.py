"""The planner on real data: a third of the KVLCC2 rudder-angle runs chosen by the model, against random thirds.

The 29 HMRI rudder-angle runs (package example data; one sample each, F_T and F_N measured in the
gauge's rudder-fixed axes, ukc 10) are the candidates (:func:`rudderjax.planning.candidate_information` of the campaign, the
``kvlcc2-hmri`` ship's coefficients as the prior). The planner chooses ``--budget`` runs (default 10,
a third) by the V criterion (the mean predicted force variance over every run: a plan that must
predict the runs it leaves out) and by A-rel; ``--randoms`` random subsets of the same size are drawn.
Each subset is fitted with the calibration's default (growth) on its runs only, and predicts the
other runs: the rms of (predicted - measured) of F_T and F_N over them, in newtons, and the pooled
rms of the two normalised by each component's measured standard deviation over all runs. The
planner's choice is better when its pooled error is below the random subsets' median.

Run:  python benchmarks/bench_planning_kvlcc2.py [--budget 10] [--randoms 20] [--criteria V A-rel] [--json F]
"""

import argparse
import json
import time

import jax
import numpy as np


def _score(ship, campaign, chosen_ids):
    from rudderjax.calibration import fit_ukc

    held = ~np.isin(campaign.test_id, chosen_ids)
    res = fit_ukc(ship, campaign, ukc=10.0, heldout=held)
    pred = res.predicted[:, held[res.mask]]
    out, pooled = {}, []
    rows = campaign.rows()  # the measured frame's rows (F_T, F_N: the gauge's axes)
    for j, k in enumerate(campaign.row_names[:2]):
        meas = rows[j][held]
        err = pred[j] - meas
        out[k] = float(np.sqrt(np.mean(err**2)))
        pooled.append(err / np.std(rows[j]))
    out["pooled"] = float(np.sqrt(np.mean(np.concatenate(pooled) ** 2)))
    out["effects"] = res.model.effects if res.model else None
    out["seconds"] = float(res.seconds)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--budget", type=int, default=10)
    ap.add_argument("--randoms", type=int, default=20)
    ap.add_argument("--criteria", nargs="+", default=["V", "A-rel"])
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    import rudderjax as rj
    from rudderjax.planning import candidate_information, criterion_named, select_tests

    ship = rj.load_ship("kvlcc2-hmri")
    campaign = rj.load_campaign("builtin:examples/kvlcc2_hmri_rudder_angle.csv")
    t0 = time.perf_counter()
    info = candidate_information(ship, campaign, ukc=10.0)
    print(f"{len(info.tests)} runs, {info.p} values; information in {time.perf_counter() - t0:.1f} s", flush=True)
    rows = []
    for kind in args.criteria:
        d = select_tests(info, args.budget, criterion=criterion_named(kind), reference=info)
        ids = [info.tests[t].test_id for t in d.order]
        s = _score(ship, campaign, ids)
        rows.append({"subset": f"plan ({kind})", "runs": sorted(ids), **s})
        print(
            f"plan ({kind}): {sorted(ids)}\n  held-out F_T {s['F_T']:.4f} N, F_N {s['F_N']:.4f} N, pooled {s['pooled']:.4f}; "
            f"model plain + {s['effects']}; {s['seconds']:.0f} s",
            flush=True,
        )
    rng = np.random.default_rng(0)
    ids_all = [t.test_id for t in info.tests]
    for k in range(args.randoms):
        ids = list(rng.choice(ids_all, args.budget, replace=False))
        s = _score(ship, campaign, ids)
        rows.append({"subset": f"random {k}", "runs": sorted(map(str, ids)), **s})
        print(f"random {k}: pooled {s['pooled']:.4f} (F_T {s['F_T']:.4f}, F_N {s['F_N']:.4f}); {s['seconds']:.0f} s", flush=True)
    rand = [r["pooled"] for r in rows if r["subset"].startswith("random")]
    print(f"\nrandom subsets: pooled held-out rms median {np.median(rand):.4f} (min {np.min(rand):.4f}, max {np.max(rand):.4f})")
    for r in rows:
        if r["subset"].startswith("plan"):
            rank = int(np.sum(np.asarray(rand) < r["pooled"]))
            print(
                f"{r['subset']}: {r['pooled']:.4f}, better than the median: {r['pooled'] < np.median(rand)}; "
                f"{rank} of {len(rand)} random subsets do better"
            )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()

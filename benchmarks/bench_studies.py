"""Benchmark of the study runner (sweeps/runlog.py): one study run in this process, on 1 and on 2 Dask workers.

Runs ``sweeps/discovery_controls.py --out DIR --controls N`` (the first N effect-free controls; seeds
0-8 are small campaigns of about 30 tests) in a fresh process per mode, each into a fresh folder, so
that every mode pays its own start-up and compilation as a user meets them (an empty compilation
cache each: ``RUDDERJAX_CACHE_DIR`` in that folder). Prints the wall time of
each mode and the ratios, with the CPU time of the mode's processes (workers included) and the load
average at its end (on a shared machine the other jobs' load is what moves the ratio). ``--modes``
picks the modes: ``serial``, ``1``, ``2`` (workers), ``2-xla-threads`` (2 workers with XLA's own
thread pool, i.e. without the runner's ``--xla_cpu_multi_thread_eigen=false``).

Run:  python benchmarks/bench_studies.py [--controls 6] [--modes serial 1 2 2-xla-threads]
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODES = {
    "serial": (["--serial"], {}),
    "1": (["--workers", "1"], {}),
    "2": (["--workers", "2"], {}),
    "2-xla-threads": (["--workers", "2"], {"XLA_FLAGS": "--xla_cpu_multi_thread_eigen=true"}),
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controls", type=int, default=6)
    ap.add_argument("--modes", nargs="+", default=["serial", "1", "2"], choices=list(MODES))
    args = ap.parse_args(argv)
    path = os.pathsep.join(filter(None, (str(ROOT), str(ROOT / "sweeps"), os.environ.get("PYTHONPATH"))))
    wall, seconds, cpu, load = {}, {}, {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for mode in args.modes:
            flags, extra = MODES[mode]
            out = Path(tmp) / mode
            cmd = [sys.executable, str(ROOT / "sweeps" / "discovery_controls.py"), "--out", str(out)]
            cmd += ["--controls", str(args.controls), *flags]
            t, r = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
            env = {**os.environ, "PYTHONPATH": path, "RUDDERJAX_CACHE_DIR": str(out / "jax-cache"), **extra}  # cold
            subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL)
            wall[mode] = time.perf_counter() - t
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)  # the workers too: reaped by their parents
            cpu[mode] = r1.ru_utime - r.ru_utime + r1.ru_stime - r.ru_stime
            load[mode] = os.getloadavg()[0]
            runs = json.loads((out / "controls.json").read_text())["runs"]
            seconds[mode] = sorted(r["seconds"] for r in runs)
            each = ", ".join(f"{s:.0f}" for s in seconds[mode])
            print(f"{mode}: {wall[mode]:.1f} s wall, {cpu[mode]:.0f} s CPU; discover() per task {each} s", flush=True)
    print(f"\n| mode | wall time [s] | vs {args.modes[0]} | CPU time [s] | CPU / wall | load average (1 min) |")
    print("|---|---|---|---|---|---|")
    for m in args.modes:
        ratio = wall[args.modes[0]] / wall[m]
        print(f"| {m} | {wall[m]:.1f} | {ratio:.2f}x | {cpu[m]:.0f} | {cpu[m] / wall[m]:.2f} | {load[m]:.1f} |")
    if "1" in wall and "2" in wall:
        print(f"\nspeed-up, 2 workers against 1: {wall['1'] / wall['2']:.2f}x")


if __name__ == "__main__":
    main()

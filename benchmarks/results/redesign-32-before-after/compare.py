"""compare.py BEFORE AFTER: byte-compare the netCDF maps, numbers of JSON/CSV to 1e-12 (relative), text of MD."""

import csv
import filecmp
import json
import math
import pathlib
import re
import sys

A, B = map(pathlib.Path, sys.argv[1:3])
TOL = 1e-12
SKIP_KEYS = re.compile(r"^(seconds|elapsed_s|wall_s|history)$")  # wall-clock times and the time stamp only
worst = [0.0, ""]
bad = []


def num(a, b, where):
    if isinstance(a, bool) or isinstance(b, bool):
        if a != b:
            bad.append(f"{where}: {a!r} != {b!r}")
        return
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if math.isnan(a) and math.isnan(b):
            return
        if a == b:
            return
        d = abs(a - b) / max(abs(a), abs(b), 1e-300)
        if d > worst[0]:
            worst[:] = [d, where]
        if d > TOL and abs(a - b) > 1e-300:
            bad.append(f"{where}: {a!r} vs {b!r} (rel {d:.2e})")
        return
    if isinstance(a, dict) and isinstance(b, dict):
        ka, kb = set(a), set(b)
        if ka != kb:
            bad.append(f"{where}: keys differ: -{sorted(ka - kb)} +{sorted(kb - ka)}")
        for k in ka & kb:
            if SKIP_KEYS.search(str(k)):
                continue
            num(a[k], b[k], f"{where}.{k}")
        return
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            bad.append(f"{where}: lengths {len(a)} vs {len(b)}")
            return
        for i, (x, y) in enumerate(zip(a, b)):
            num(x, y, f"{where}[{i}]")
        return
    if isinstance(a, str) and isinstance(b, str):
        fa = [float(x) for x in re.findall(r"-?\d+\.\d+(?:e[-+]?\d+)?", a)]
        fb = [float(x) for x in re.findall(r"-?\d+\.\d+(?:e[-+]?\d+)?", b)]
        if re.sub(r"-?\d+\.\d+(?:e[-+]?\d+)?", "#", a) != re.sub(r"-?\d+\.\d+(?:e[-+]?\d+)?", "#", b):
            bad.append(f"{where}: text {a[:80]!r} vs {b[:80]!r}")
        elif len(fa) == len(fb):
            for i, (x, y) in enumerate(zip(fa, fb)):
                num(x, y, f"{where}#{i}")
        return
    if a != b:
        bad.append(f"{where}: {str(a)[:60]!r} vs {str(b)[:60]!r}")


def cell(x):
    try:
        return float(x)
    except ValueError:
        return x


n = 0
for fa in sorted(A.rglob("*")):
    if not fa.is_file() or fa.name in ("log.txt", "times.txt"):
        continue
    rel = fa.relative_to(A)
    fb = B / rel
    if not fb.exists():
        bad.append(f"{rel}: missing after")
        continue
    n += 1
    if fa.suffix == ".png":
        continue
    if fa.suffix == ".nc":
        if not filecmp.cmp(fa, fb, shallow=False):
            import xarray as xr

            da, db = xr.open_dataset(fa), xr.open_dataset(fb)
            bad.append(f"{rel}: not byte-identical")
            for v in da.variables:
                if (
                    not (da[v].values == db[v].values).all()
                    if da[v].dtype.kind != "f"
                    else not ((da[v].values == db[v].values) | (da[v].isnull().values & db[v].isnull().values)).all()
                ):
                    bad.append(f"{rel}: variable {v} differs")
            for k in set(da.attrs) | set(db.attrs):
                if da.attrs.get(k) != db.attrs.get(k):
                    bad.append(f"{rel}: attr {k} differs")
        continue
    if fa.suffix == ".json":
        num(json.loads(fa.read_text()), json.loads(fb.read_text()), str(rel))
        continue
    if fa.suffix == ".jsonl":
        la, lb = fa.read_text().splitlines(), fb.read_text().splitlines()
        num([json.loads(x) for x in la], [json.loads(x) for x in lb], str(rel))
        continue
    if fa.suffix == ".csv":
        ra = list(csv.reader(fa.open()))
        rb = list(csv.reader(fb.open()))
        num([[cell(x) for x in r] for r in ra], [[cell(x) for x in r] for r in rb], str(rel))
        continue
    ta, tb = fa.read_text(errors="replace"), fb.read_text(errors="replace")
    if ta != tb:
        num(ta, tb, str(rel))
print(f"{n} files compared; largest relative difference {worst[0]:.3g} at {worst[1]}")
print(f"{len(bad)} differences beyond {TOL:g}:")
for b in bad[:80]:
    print("  ", b)

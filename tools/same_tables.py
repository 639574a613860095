"""Say whether two deca table files hold the same tables: every dataset array-identical
(dtype, shape and values) and every attribute equal, except the ones that record when and
by what the file was written.

    python tools/same_tables.py A.h5 B.h5 [--json]

Used to check that a refactoring changed no compiled output: exit 0 when identical, 1
with the differing keys listed otherwise.
"""
from __future__ import annotations

import argparse
import json
import sys

import h5py
import numpy as np

# attributes that legitimately differ between two compiles of the same task
VOLATILE = {"created", "created_utc", "deca_version", "attrs_sha256", "seconds",
            "stage_seconds", "path", "task_path", "written"}


def _items(f):
    out = {}

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            out[name] = obj[()]
        for k, v in obj.attrs.items():
            if k in VOLATILE:
                continue
            if k == "stats":          # compile statistics: the timings inside differ
                v = json.dumps({a: b for a, b in json.loads(v).items() if a != "seconds"},
                               sort_keys=True)
            out[f"{name}@{k}"] = v
    visit("/", f)
    f.visititems(visit)
    return out


def differences(path_a, path_b) -> list:
    """Keys (dataset paths, or path@attribute) that differ between the two files."""
    with h5py.File(path_a, "r") as fa, h5py.File(path_b, "r") as fb:
        a, b = _items(fa), _items(fb)
    diff = sorted(set(a) ^ set(b))
    for k in sorted(set(a) & set(b)):
        x, y = np.asarray(a[k]), np.asarray(b[k])
        if x.dtype != y.dtype or x.shape != y.shape or not np.array_equal(x, y):
            diff.append(k)
    return diff


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    diff = differences(args.a, args.b)
    if args.json:
        print(json.dumps({"identical": not diff, "differences": diff}))
    else:
        print("identical" if not diff else "differ: " + ", ".join(diff))
    return 0 if not diff else 1


if __name__ == "__main__":
    sys.exit(main())

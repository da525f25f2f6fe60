"""Compare two final.h5 files bit for bit, dataset by dataset, and their attributes except
`config` (the effective scene text, which names every key of the config file and so
changes when the file gains keys). Exit 1 on the first difference, naming it."""
import sys

import h5py
import numpy as np


def datasets(f):
    out = {}
    f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
    return out


def main(a_path, b_path):
    with h5py.File(a_path, "r") as a, h5py.File(b_path, "r") as b:
        da, db = datasets(a), datasets(b)
        if sorted(da) != sorted(db):
            sys.exit(f"datasets differ: {sorted(da)} vs {sorted(db)}")
        for name in sorted(da):
            x, y = np.asarray(da[name]), np.asarray(db[name])
            if x.shape != y.shape or x.dtype != y.dtype or x.tobytes() != y.tobytes():
                sys.exit(f"{name}: differs ({x.shape} {x.dtype} vs {y.shape} {y.dtype})")
        skip = {"config", "granpack_version"}
        for k in sorted(set(a.attrs) | set(b.attrs)):
            if k in skip:
                continue
            if k not in a.attrs or k not in b.attrs or np.asarray(a.attrs[k]).tobytes() != np.asarray(b.attrs[k]).tobytes():
                sys.exit(f"attribute {k}: differs")
        print(f"same: {len(da)} datasets bit for bit ({a_path} = {b_path})")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])

"""Accuracy against the brute-force reference, per near_field (DESIGN.md's table).

    python benchmarks/accuracy.py [--window 300 700] [--directions 32]

Crops rows/cols [a, b) of the Slovenia 1 m LiDAR tile shipped with the package,
computes SVF, AO and openness with the float64 reference and with the CPU sweep at
several near_field settings, and prints mean, 99th percentile and max of
|cpu - reference| over all texels as a Markdown table.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import hfao
from hfao.io import load_demo


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--window", type=int, nargs=2, default=[300, 700])
    ap.add_argument("--directions", type=int, default=32)
    ap.add_argument("--near-fields", type=int, nargs="+", default=[0, 1, 2, 4, 8, 16])
    args = ap.parse_args()
    z, meta = load_demo()
    a, b = args.window
    crop = z[a:b, a:b]
    q = ("svf", "ao", "openness")
    kw = dict(cell_size=meta["cell_size"], directions=args.directions)
    t = time.perf_counter()
    ref = hfao.compute(crop, q, backend="reference", **kw)
    print(
        f"{crop.shape[0]}x{crop.shape[1]} crop, D={args.directions}, "
        f"reference {time.perf_counter() - t:.1f} s\n"
    )
    print(
        "| near_field | SVF mean | SVF p99 | SVF max | AO mean | AO p99 | openness mean "
        "| openness p99 |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for n in args.near_fields:
        out = hfao.compute(crop, q, backend="cpu", near_field=n, **kw)
        d = {k: np.abs(out[k] - ref[k]) for k in q}
        print(
            f"| {n} | {d['svf'].mean():.5f} | {np.percentile(d['svf'], 99):.4f} | "
            f"{d['svf'].max():.3f} | {d['ao'].mean():.5f} | {np.percentile(d['ao'], 99):.4f} | "
            f"{d['openness'].mean():.5f} | {np.percentile(d['openness'], 99):.4f} |"
        )


if __name__ == "__main__":
    main()

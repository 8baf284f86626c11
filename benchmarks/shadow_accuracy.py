"""Sun-shadow accuracy against the brute-force reference (DESIGN.md, sun visibility).

    python benchmarks/shadow_accuracy.py [--size 160] [--radii 0 0.27]

Three fields of `--size`² texels (at most 180): the tests' Slovenia 1 m LiDAR crop
(tests/data), 40 random flat-topped boxes (2-12 m on 1 m cells) and a steep fBm
(60 m of relief). For each sun azimuth, elevation and disk radius (degrees) it
prints mean and 99th percentile of |cpu - reference| over the interior (two
texels in from the edge), the count of texels off by more than 0.1 (a shadow's
edge on the wrong side) and the largest difference, as a Markdown table, then the
same over every case.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import hfao

DATA = Path(__file__).resolve().parents[1] / "tests" / "data"


def boxes(n: int, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    z = np.zeros((n, n), np.float32)
    for _ in range(40):
        r, c = rng.integers(0, n - 10, 2)
        h, w = rng.integers(3, 14, 2)
        z[r : r + h, c : c + w] = rng.uniform(2, 12)
    return z


def fbm(n: int, relief: float = 60.0, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    k = np.fft.fftfreq(n)[:, None] ** 2 + np.fft.fftfreq(n)[None, :] ** 2
    k[0, 0] = 1.0
    z = np.real(np.fft.ifft2(np.fft.fft2(rng.standard_normal((n, n))) * k**-1.2))
    return ((z - z.min()) / np.ptp(z) * relief).astype(np.float32)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=160)
    ap.add_argument("--azimuths", type=float, nargs="+", default=[135.0, 100.0])
    ap.add_argument("--elevations", type=float, nargs="+", default=[5.7, 15.0, 30.0])
    ap.add_argument("--radii", type=float, nargs="+", default=[0.0, 0.27])
    args = ap.parse_args()
    lidar = np.load(DATA / "slovenia_lidar.npz", allow_pickle=False)
    n = args.size
    fields = {
        "slovenia": (lidar["z"][:n, :n], (float(lidar["dx"]), float(lidar["dy"]))),
        "boxes": (boxes(n), 1.0),
        "fbm": (fbm(n), 1.0),
    }
    print("| field | azimuth | elevation | radius | mean | p99 | off > 0.1 | max |")
    print("|---|---|---|---|---|---|---|---|")
    every = []
    for name, (field, cell) in fields.items():
        for az in args.azimuths:
            for el in args.elevations:
                for radius in args.radii:
                    sun = np.radians([az, el, radius])
                    got, want = (
                        hfao.sun_shadow(field, *sun, cell_size=cell, backend=b)
                        for b in ("cpu", "reference")
                    )
                    d = np.abs(got.astype(np.float64) - want)[2:-2, 2:-2]
                    every.append(d.ravel())
                    print(
                        f"| {name} | {az:g} | {el:g} | {radius:g} | {d.mean():.5f} | "
                        f"{np.percentile(d, 99):.4f} | {int((d > 0.1).sum())} | {d.max():.3f} |"
                    )
    d = np.concatenate(every)
    print(
        f"\nall {len(every)} cases: mean {d.mean():.5f}, p99 {np.percentile(d, 99):.4f}, "
        f"off > 0.1 {int((d > 0.1).sum())} ({(d > 0.1).mean():.2%}), "
        f"off > 0.5 {int((d > 0.5).sum())}, max {d.max():.3f}"
    )


if __name__ == "__main__":
    main()

"""GPU side by side: hfao's CUDA sweep against xarray-spatial's sky_view_factor on
CuPy arrays, same DEM, directions and radius, in one run.

    python benchmarks/bench_gpu_peers.py [--sizes 1024 4096] [--directions 16]
                                         [--radii 10 100 1000]

xarray-spatial marches every ray cell by cell to max_radius (cost grows with it);
hfao sweeps with an exact windowed hull (it does not). Times: CUDA events around
each call after a warm-up (xarray-spatial's first call compiles its kernels),
median of several runs, device arrays in and out. Agreement: mean, 99th percentile
and max |SVF difference| between the two on interior cells (a border of the radius
excluded). Needs CuPy and xarray-spatial; prints a Markdown table.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

try:
    import cupy as cp
    import xarray as xr
    from xrspatial import sky_view_factor as xrs_svf
except ImportError as err:
    sys.exit(f"bench_gpu_peers.py needs CuPy and xarray-spatial ({err})")

import hfao

sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
from bench_cpu import lidar  # noqa: E402
from bench_gpu import time_ms  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1024, 4096])
    ap.add_argument("--directions", type=int, default=16)
    ap.add_argument("--radii", type=int, nargs="+", default=[10, 100, 1000])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    dev = cp.cuda.runtime.getDeviceProperties(cp.cuda.Device().id)
    name = dev["name"].decode() if isinstance(dev["name"], bytes) else dev["name"]
    import xrspatial

    print(
        f"GPU {name}, hfao {hfao.__version__}, xarray-spatial {xrspatial.__version__}, "
        f"D={args.directions}, SVF, 1 m LiDAR (Slovenia tile, mirrored to size)\n"
    )
    print("| size | radius (cells) | hfao ms | xarray-spatial ms | speed-up | mean |Δ| | p99 |Δ| |")
    print("|---|---|---|---|---|---|---|")
    for n in args.sizes:
        z = cp.asarray(lidar(n))
        da = xr.DataArray(z, dims=("y", "x"))
        for r in args.radii:
            ours = lambda: hfao.sky_view_factor(  # noqa: E731
                z, directions=args.directions, max_distance=float(r), backend="cuda"
            )
            theirs = lambda: xrs_svf(  # noqa: E731
                da, max_radius=r, n_directions=args.directions, cellsize_x=1.0, cellsize_y=1.0
            )
            t_ours = time_ms(ours, args.repeat)
            t_theirs = time_ms(theirs, max(2, args.repeat // 2))
            a, b = cp.asnumpy(ours()), cp.asnumpy(theirs().data)
            inner = (slice(r, n - r), slice(r, n - r)) if 2 * r < n else (slice(None),) * 2
            d = np.abs(a[inner] - b[inner])
            d = d[np.isfinite(d)]
            print(
                f"| {n}² | {r} | {t_ours:.2f} | {t_theirs:.1f} | {t_theirs / t_ours:.0f}x | "
                f"{d.mean():.4f} | {np.percentile(d, 99):.4f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()

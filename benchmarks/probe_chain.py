"""GPU probe: the time of one direction against 64, at several field sides (the
serial chain along a line, NOTES.md).

    python benchmarks/probe_chain.py [--sides 256 1024 4096]

`hfao.compute(z, ("svf",), directions=D, backend="cuda")` on a CuPy random-walk
field, and AO + the soft shadow of a 0.5 degree sun at D = 64; wall time with the
device synchronised, median of 15 after a warm-up. Prints one line per case.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

try:
    import cupy as cp
except ImportError:
    sys.exit("probe_chain.py needs CuPy and a CUDA GPU")

import hfao


def median_ms(fn, n: int = 15) -> float:
    fn()
    cp.cuda.Device().synchronize()
    times = []
    for _ in range(n):
        start = time.perf_counter()
        fn()
        cp.cuda.Device().synchronize()
        times.append(time.perf_counter() - start)
    return 1e3 * sorted(times)[n // 2]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sides", type=int, nargs="+", default=[256, 1024, 4096])
    args = p.parse_args(argv)
    rng = np.random.default_rng(0)
    sun = dict(sun_azimuth=5.5, sun_elevation=0.5, sun_radius=0.0087)
    for n in args.sides:
        z = cp.asarray(np.cumsum(np.cumsum(rng.standard_normal((n, n)), 0), 1).astype(np.float32))
        for d in (1, 64):
            ms = median_ms(lambda: hfao.compute(z, ("svf",), directions=d, backend="cuda"))
            print(f"{n}^2 D={d}: {ms:.2f} ms")
        ms = median_ms(
            lambda: hfao.compute(z, ("ao", "shadow"), directions=64, backend="cuda", **sun)
        )
        print(f"{n}^2 ao+shadow D=64: {ms:.2f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())

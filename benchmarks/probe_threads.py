"""CPU probe: one thread against two on small and mid-sized fields, optionally with
a busy process beside them (the waits between directions, NOTES.md "Waves").

    python benchmarks/probe_threads.py [--sides 256 1024] [--busy]
                                       [--threads T --calls N]
                                       [--field random|lidar] [--quantities ao ...]

`hfao.compute(z, ("ao",), directions=64, backend="cpu", threads=T)` on a uniform
random field (or the shipped LiDAR tile mirrored to the side, as bench_cpu.py does),
best and median of 5, for T = 1 and 2. --busy runs a pure-Python busy loop in
another process meanwhile (one core taken). Prints one line per side and thread
count. With --threads and --calls it only makes N calls at T threads, for timing the
whole process from outside (e.g. /usr/bin/time, two builds in turn). To time a build
in another directory where hfao is also installed editable (whose import hook wins
over PYTHONPATH): `PYTHONPATH=BUILD:SITE_PACKAGES python -S benchmarks/probe_threads.py`.
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import time

import numpy as np

import hfao


def spin() -> None:
    while True:
        pass


def field(kind: str, n: int) -> np.ndarray:
    if kind == "lidar":
        from bench_cpu import lidar

        return lidar(n)
    return np.random.default_rng(0).random((n, n)).astype(np.float32)


def sweep(z: np.ndarray, quantities, threads) -> None:
    hfao.compute(z, tuple(quantities), directions=64, backend="cpu", threads=threads)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sides", type=int, nargs="+", default=[256, 1024])
    p.add_argument("--busy", action="store_true")
    p.add_argument("--threads", type=int)
    p.add_argument("--calls", type=int)
    p.add_argument("--field", choices=("random", "lidar"), default="random")
    p.add_argument("--quantities", nargs="+", default=["ao"])
    args = p.parse_args(argv)
    if args.calls:
        z = field(args.field, args.sides[0])
        for _ in range(args.calls):
            sweep(z, args.quantities, args.threads)
        return 0
    busy = multiprocessing.Process(target=spin, daemon=True) if args.busy else None
    if busy:
        busy.start()
        time.sleep(1.0)
    try:
        for n in args.sides:
            z = field(args.field, n)
            for threads in (1, 2):
                times = []
                for _ in range(5):
                    start = time.perf_counter()
                    sweep(z, args.quantities, threads)
                    times.append(time.perf_counter() - start)
                times.sort()
                print(f"{n}^2 threads={threads}: best {times[0]:.4f} s, median {times[2]:.4f} s")
    finally:
        if busy:
            busy.terminate()
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""How many pieces to cut the CUDA sweep's lines into (`line_segments`), by field size.

    python benchmarks/probe_segments.py [--sizes 512 1024 2048 4096] [--segments 1 2 4 8]

Full-radius SVF + AO, 64 directions, float32 heights on the device (CuPy), timed with
CUDA events after a warm-up, median of --repeat runs; "auto" is the backend's own
choice. Checks on the way that every segment count gives the same horizons, bit for
bit. Prints a Markdown table of milliseconds.
"""

from __future__ import annotations

import argparse
import statistics
import sys

try:
    import cupy as cp
except ImportError:
    sys.exit("probe_segments.py needs CuPy and a CUDA GPU")

from bench_gpu import fbm

from hfao import _backends, _core


def sweep(z, sweep_args, segments, horizon=None):
    svf, ao = cp.empty_like(z), cp.empty_like(z)
    stream = cp.cuda.get_current_stream().ptr
    return _core.sweep_cuda(z, 1.0, 1.0, *sweep_args, horizon, svf, ao, None, None, None, 4,
                            stream=stream, line_segments=segments)  # fmt: skip


def timed(z, sweep_args, segments, repeat):
    sweep(z, sweep_args, segments)  # warm-up (and the workspace)
    times = []
    for _ in range(repeat):
        start, stop = cp.cuda.Event(), cp.cuda.Event()
        start.record()
        info = sweep(z, sweep_args, segments)
        stop.record()
        stop.synchronize()
        times.append(cp.cuda.get_elapsed_time(start, stop))
    return statistics.median(times), info["line_segments"]


def same_horizons(n, directions, counts):
    z = cp.asarray(fbm(n, seed=3))
    s = _backends.Sweep.uniform(directions)
    args = (s.azimuths, s.weights, s.sun_low, s.sun_high, s.sun_weight)
    planes = []
    for k in counts:
        h = cp.empty((directions, n, n), cp.float32)
        sweep(z, args, k, horizon=h)
        planes.append(h)
    return all(bool(cp.array_equal(p, planes[0], equal_nan=True)) for p in planes[1:])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[512, 1024, 2048, 4096])
    ap.add_argument("--segments", type=int, nargs="+", default=[1, 2, 4, 8])
    ap.add_argument("--directions", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    print("horizons equal for every segment count:",
          same_horizons(300, 16, [1, *args.segments, 0]))  # fmt: skip
    s = _backends.Sweep.uniform(args.directions)
    sweep_args = (s.azimuths, s.weights, s.sun_low, s.sun_high, s.sun_weight)
    print(f"\n{cp.cuda.runtime.getDeviceProperties(0)['name'].decode()}, D = {args.directions}, "
          f"SVF + AO, ms (median of {args.repeat})\n")  # fmt: skip
    head = " | ".join(f"{k} segments" for k in args.segments)
    print(f"| field | {head} | auto |")
    print("|---|" + "---|" * (len(args.segments) + 1))
    for n in args.sizes:
        z = cp.asarray(fbm(n))
        cells = [f"{timed(z, sweep_args, k, args.repeat)[0]:.3f}" for k in args.segments]
        ms, chosen = timed(z, sweep_args, 0, args.repeat)
        print(f"| {n}² | " + " | ".join(cells) + f" | {ms:.3f} ({chosen}) |")


if __name__ == "__main__":
    main()

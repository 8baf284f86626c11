"""CPU benchmark: seconds, Msteps/s and peak memory of hfao.compute on the CPU.

    python benchmarks/bench_cpu.py [--sizes 512 1024 2048] [--directions 16 64]
                                   [--quantities svf ao] [--repeat 3] [--threads N]
                                   [--radii inf 10 100 1000]

Fields: the Slovenia LiDAR tile shipped with the package (tiled to size) and fBm
noise. A step is one texel in one direction. Each case runs in a fresh process so
that its peak resident memory is its own; the time is the best of --repeat runs
after a warm-up. --radii (in cells; inf = unlimited) adds a max_distance column:
the time should not grow with it. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

import numpy as np


def fbm(n: int, seed: int = 0) -> np.ndarray:
    """Fractional Brownian motion surface (spectral synthesis, beta = 2.4), metres."""
    rng = np.random.default_rng(seed)
    k = np.fft.fftfreq(n)[:, None] ** 2 + np.fft.fftfreq(n)[None, :] ** 2
    k[0, 0] = 1.0
    spectrum = (rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))) * k ** (-2.4 / 2)
    spectrum[0, 0] = 0.0
    z = np.fft.ifft2(spectrum).real
    return (z / z.std() * 50.0).astype(np.float32)


def lidar(n: int) -> np.ndarray:
    from hfao.io import load_demo

    z, _ = load_demo()
    # Mirrored tiles: larger fields without cliffs at the seams.
    z = np.block([[z, z[:, ::-1]], [z[::-1], z[::-1, ::-1]]])
    reps = -(-n // z.shape[0])
    return np.ascontiguousarray(np.tile(z, (reps, reps))[:n, :n])


def run_case(
    field: str,
    n: int,
    directions: int,
    radius: float,
    quantities: list,
    repeat: int,
    threads,
    lanes,
):
    import hfao
    from hfao import _backends, _core

    z = lidar(n) if field == "lidar" else fbm(n)
    reach = None if np.isinf(radius) else radius  # cells of 1 m
    kwargs = dict(directions=directions, backend="cpu", threads=threads, max_distance=reach)

    def run():
        if lanes is None:
            return hfao.compute(z, quantities, **kwargs)
        # A chosen SIMD level (0 scalar, 1 AVX2, 2 AVX-512): the CPU backend's sweep itself.
        return _backends._sweep(
            _core.sweep_cpu,
            z,
            1.0,
            1.0,
            _backends.Sweep.uniform(directions),
            set(quantities),
            near_field=hfao.DEFAULT_NEAR_FIELD,
            threads=threads or 0,
            simd=lanes,
            max_distance=radius,
        )

    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    run()  # warm-up
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - t)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    inputs_outputs = z.nbytes * (1 + len(quantities))
    return {
        "field": field,
        "size": n,
        "directions": directions,
        "radius": radius,
        "seconds": best,
        "msteps": n * n * directions / best / 1e6,
        "peak_mib": peak / 1024,
        "extra_mib": (peak - base) / 1024 - inputs_outputs / 2**20,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[512, 1024, 2048])
    ap.add_argument("--directions", type=int, nargs="+", default=[16, 64])
    ap.add_argument("--fields", nargs="+", default=["lidar", "fbm"])
    ap.add_argument("--quantities", nargs="+", default=["svf", "ao"])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument(
        "--lanes",
        type=int,
        choices=(0, 1, 2),
        default=None,
        help="SIMD level: 0 scalar, 1 AVX2, 2 AVX-512 (default: the widest)",
    )
    ap.add_argument(
        "--radii",
        type=float,
        nargs="+",
        default=[float("inf")],
        help="max_distance in cells (inf: unlimited)",
    )
    ap.add_argument("--case", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.case:
        field, n, d, radius = args.case.split(":")
        result = run_case(
            field,
            int(n),
            int(d),
            float(radius),
            args.quantities,
            args.repeat,
            args.threads,
            args.lanes,
        )
        print(json.dumps(result))
        return
    import hfao

    print(
        f"hfao {hfao.__version__}, quantities {'+'.join(args.quantities)}, "
        f"threads {args.threads or 'default'}, "
        f"lanes {'widest' if args.lanes is None else args.lanes}, "
        f"best of {args.repeat}\n"
    )
    print("| field | size | D | radius | seconds | Msteps/s | peak RSS MiB | over in+out MiB |")
    print("|---|---|---|---|---|---|---|---|")
    cases = [
        (f, n, d, r)
        for f in args.fields
        for n in args.sizes
        for d in args.directions
        for r in args.radii
    ]
    for field, n, d, radius in cases:
        cmd = [
            sys.executable,
            __file__,
            "--case",
            f"{field}:{n}:{d}:{radius}",
            "--repeat",
            str(args.repeat),
            "--quantities",
            *args.quantities,
        ]
        if args.threads:
            cmd += ["--threads", str(args.threads)]
        if args.lanes is not None:
            cmd += ["--lanes", str(args.lanes)]
        r = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
        label = "unlimited" if np.isinf(radius) else f"{radius:g}"
        print(
            f"| {field} | {n}² | {d} | {label} | {r['seconds']:.3f} | {r['msteps']:.0f} | "
            f"{r['peak_mib']:.0f} | {r['extra_mib']:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()

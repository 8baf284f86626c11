"""Scale benchmark: streamed (Dask) runs of `hfao compute` on a DEM on disk.

    python benchmarks/bench_scale.py [--size 16384] [--directions 16] [--chunks 4096]
                                     [--workers 0 2] [--max-distance inf 100]
                                     [--in-memory] [--workdir DIR]
    python benchmarks/bench_scale.py --accuracy 4096 [--directions 32] [--chunks 1024]
                                     [--near-distance M] [--coarsening F]

The DEM is the Slovenia 1 m tile shipped with the package, mirror-tiled to --size
and written as a tiled float32 GeoTIFF. Each case is one `hfao compute ... --json`
in its own process, GeoTIFF in and out; seconds are the whole command's wall time
and peak RSS is its client process's plus each worker's (from the JSON summary).
--in-memory adds the same run without --chunks for comparison (needs about 14
bytes a cell per quantity sweep) and the error of each streamed result against
it. --accuracy N instead compares the unlimited near/far scheme with the
in-memory full-radius result on an N x N fBm field and the mirrored LiDAR, in
this process. Prints Markdown tables.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_cpu import fbm, lidar  # noqa: E402


def write_dem(path: Path, n: int) -> None:
    """The mirrored LiDAR tile as an n x n float32 GeoTIFF, written in strips."""
    import rasterio
    from rasterio.transform import from_origin
    from rasterio.windows import Window

    tile = lidar(2000)  # one period of the mirrored tiling
    profile = dict(driver="GTiff", width=n, height=n, count=1, dtype="float32", tiled=True,
                   blockxsize=512, blockysize=512, crs="EPSG:3794", BIGTIFF="IF_SAFER",
                   transform=from_origin(500000.0, 150000.0, 1.0, 1.0))  # fmt: skip
    with rasterio.open(path, "w", **profile) as ds:
        for r0 in range(0, n, 2000):
            rows = min(2000, n - r0)
            reps = -(-n // 2000)
            ds.write(np.tile(tile[:rows], (1, reps))[:, :n], 1, window=Window(0, r0, n, rows))


def run_case(dem: Path, out: Path, directions: int, chunks, workers: int, radius: float):
    command = ["hfao", "compute", str(dem), "-o", str(out), "--quantity", "svf,ao",
               "--directions", str(directions), "--json", "-q", "--overwrite"]  # fmt: skip
    command += ["--chunks", str(chunks)] if chunks else ["--in-memory"]
    if workers:
        command += ["--workers", str(workers)]
    if math.isfinite(radius):
        command += ["--max-distance", str(radius)]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr}")
    summary = json.loads(done.stdout)
    peaks = summary["peak_rss_bytes"]
    peak = peaks["client"] + sum(peaks.get("workers", []))
    return seconds, peak, summary, " ".join(command)


def difference(path_a: Path, path_b: Path, quantity: str) -> tuple:
    """(mean, p99, max) |a - b| of two single-band GeoTIFFs, read in strips."""
    import rasterio
    from rasterio.windows import Window

    a_path = path_a.with_name(f"{path_a.stem}_{quantity}{path_a.suffix}")
    b_path = path_b.with_name(f"{path_b.stem}_{quantity}{path_b.suffix}")
    total, count, worst, samples = 0.0, 0, 0.0, []
    rng = np.random.default_rng(0)
    with rasterio.open(a_path) as a, rasterio.open(b_path) as b:
        for r0 in range(0, a.height, 1024):
            window = Window(0, r0, a.width, min(1024, a.height - r0))
            d = np.abs(a.read(1, window=window) - b.read(1, window=window)).ravel()
            d = d[np.isfinite(d)]
            total, count, worst = (
                total + d.sum(dtype=np.float64),
                count + d.size,
                max(worst, d.max()),
            )
            samples.append(rng.choice(d, size=min(d.size, 20000), replace=False))
    return total / count, float(np.percentile(np.concatenate(samples), 99)), float(worst)


def scale(args) -> None:
    import hfao

    work = Path(args.workdir)
    work.mkdir(parents=True, exist_ok=True)
    dem = work / f"dem_{args.size}.tif"
    if not dem.exists():
        write_dem(dem, args.size)
    cells = args.size**2
    print(f"hfao {hfao.__version__}, {args.size}² cells ({cells * 4 / 2**30:.2f} GiB float32), "
          f"D = {args.directions}, svf + ao\n")  # fmt: skip
    header = ["radius", "chunks", "workers", "tiles", "seconds", "Mcells/s", "peak RSS GiB",
              "svf mean / p99 vs in-memory", "ao mean / p99"]  # fmt: skip
    print("| " + " | ".join(header) + " |\n" + "|---" * len(header) + "|")
    for radius in args.max_distance:
        reference = None
        if args.in_memory:
            reference = work / f"mem_{radius:g}.tif"
            seconds, peak, _, command = run_case(dem, reference, args.directions, None, 0, radius)
            print(f"| {radius:g} | in memory | - | 1 | {seconds:.1f} | {cells / seconds / 1e6:.2f} "
                  f"| {peak / 2**30:.2f} | - | - |", flush=True)  # fmt: skip
            print(f"<!-- {command} -->", flush=True)
        for workers in args.workers:
            out = work / f"st_{radius:g}_{workers}.tif"
            seconds, peak, summary, command = run_case(dem, out, args.directions, args.chunks,
                                                       workers, radius)  # fmt: skip
            errors = ["-", "-"]
            if reference is not None:
                errors = ["{:.5f} / {:.5f}".format(*difference(out, reference, q)[:2])
                          for q in ("svf", "ao")]  # fmt: skip
            print(f"| {radius:g} | {args.chunks} | {workers or 'threads'} | "
                  f"{summary['streamed']['tiles']} | {seconds:.1f} | {cells / seconds / 1e6:.2f} | "
                  f"{peak / 2**30:.2f} | {errors[0]} | {errors[1]} |", flush=True)  # fmt: skip
            print(f"<!-- {command} -->", flush=True)


def accuracy(args) -> None:
    import dask.array as da

    import hfao
    from hfao import _dask

    n = args.accuracy
    print(f"unlimited radius, {n}², D = {args.directions}, chunks {args.chunks}, threads\n")
    header = ["field", "near distance", "coarsening", "in-memory s", "dask s", "svf mean",
              "svf p99", "svf max", "ao mean", "ao p99", "ao max"]  # fmt: skip
    print("| " + " | ".join(header) + " |\n" + "|---" * len(header) + "|")
    for name, z in (("fbm", fbm(n)), ("lidar", lidar(n))):
        kw = dict(directions=args.directions, cell_size=1.0)
        start = time.perf_counter()
        want = hfao.compute(z, ("svf", "ao"), **kw)
        t_mem = time.perf_counter() - start
        lazy = da.from_array(z, chunks=args.chunks)
        start = time.perf_counter()
        tiling = {k: v for k, v in (("near_distance", args.near_distance),
                                    ("coarsening", args.coarsening)) if v is not None}  # fmt: skip
        got = hfao.compute(lazy, ("svf", "ao"), **kw, **tiling)
        got = dict(zip(got, da.compute(*got.values(), scheduler="threads")))
        t_dask = time.perf_counter() - start
        plan = hfao.api._plan(("svf", "ao"), 1.0, args.directions, 1.0, "auto", None, 4, None,
                              "open", None, None, 0.0)  # fmt: skip
        far = _dask.FarField.choose(plan, z.shape, lazy.chunks, **tiling)
        row = [name, f"{far.near_distance:g}", str(far.coarsening), f"{t_mem:.1f}", f"{t_dask:.1f}"]
        for q in ("svf", "ao"):
            d = np.abs(got[q] - want[q])
            row += [f"{d.mean():.5f}", f"{np.percentile(d, 99):.5f}", f"{d.max():.4f}"]
        print("| " + " | ".join(row) + " |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--size", type=int, default=16384)
    ap.add_argument("--directions", type=int, default=16)
    ap.add_argument("--chunks", type=int, default=2048)
    ap.add_argument("--workers", type=int, nargs="+", default=[0], help="0: threaded scheduler")
    ap.add_argument("--max-distance", type=float, nargs="+", default=[math.inf])
    ap.add_argument("--in-memory", action="store_true")
    ap.add_argument("--workdir", default="bench-scale")
    ap.add_argument("--accuracy", type=int, default=None, metavar="N")
    ap.add_argument("--near-distance", type=float, default=None, help="with --accuracy")
    ap.add_argument("--coarsening", type=int, default=None, help="with --accuracy")
    args = ap.parse_args()
    if args.accuracy:
        accuracy(args)
    else:
        scale(args)


if __name__ == "__main__":
    main()

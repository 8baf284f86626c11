"""Several GPUs (issue 9): one field, the directions shared over 1, 2, 4, 8 GPUs.

    python benchmarks/bench_multi_gpu.py [--sizes 8192 16384] [--directions 64]
                                         [--gpus 1 2 4 8] [--repeat 5]

Full-radius SVF + AO, float32 heights in a CuPy array on GPU 0, results back on
GPU 0; wall time of the whole call (shares, peer copies, combination), median of
--repeat after a warm-up. Counts above the GPUs present are skipped. Scaling
efficiency = t(1) / (n * t(n)). Prints Markdown.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

try:
    import cupy as cp
except ImportError:
    sys.exit("bench_multi_gpu.py needs CuPy and CUDA GPUs")

import hfao
from hfao import _core

sys.path.insert(0, str(Path(__file__).parent))
from bench_cpu import lidar  # noqa: E402  (the shipped tile, mirror-tiled)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[8192, 16384])
    p.add_argument("--directions", type=int, default=64)
    p.add_argument("--gpus", type=int, nargs="+", default=[1, 2, 4, 8])
    p.add_argument("--repeat", type=int, default=5)
    args = p.parse_args(argv)
    present = _core.cuda_device_count()
    print(f"{present} GPU(s): {cp.cuda.runtime.getDeviceProperties(0)['name'].decode()}\n")
    print("| field | GPUs | seconds | speed-up | efficiency |")
    print("|---|---|---|---|---|")
    for n in args.sizes:
        z = cp.asarray(lidar(n))
        base = None
        for gpus in args.gpus:
            if gpus > present:
                print(f"| {n}² | {gpus} | not run ({present} present) | | |")
                continue
            devices = list(range(gpus))
            run = lambda: hfao.compute(z, ("svf", "ao"), directions=args.directions,  # noqa: E731
                                       backend="cuda", devices=devices)  # fmt: skip
            run()
            times = []
            for _ in range(args.repeat):
                cp.cuda.Device(0).synchronize()
                t = time.perf_counter()
                run()
                cp.cuda.Device(0).synchronize()
                times.append(time.perf_counter() - t)
            t = statistics.median(times)
            base = base or t
            print(
                f"| {n}² | {gpus} | {t:.3f} | {base / t:.2f}× | {100 * base / (gpus * t):.0f} % |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())

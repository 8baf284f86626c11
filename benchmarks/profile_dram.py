"""One CUDA sweep for a profiler to measure: run it under Nsight Compute to read the
DRAM traffic and time of the sweep kernel, e.g.

    ncu --kernel-name regex:sweep_kernel -c 1 \\
        --metrics dram__bytes_read.sum,dram__bytes_write.sum,gpu__time_duration.sum \\
        python benchmarks/profile_dram.py --size 4096 --directions 64
"""

from __future__ import annotations

import argparse

import cupy as cp
from bench_gpu import fbm

import hfao

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--size", type=int, default=4096)
ap.add_argument("--directions", type=int, default=64)
ap.add_argument("--max-distance", type=float, default=None)
args = ap.parse_args()
z = cp.asarray(fbm(args.size))
hfao.compute(z, ("svf", "ao"), directions=args.directions, max_distance=args.max_distance)
cp.cuda.Device().synchronize()

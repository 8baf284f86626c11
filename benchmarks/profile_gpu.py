"""One small CUDA sweep to profile (e.g. under Nsight Compute):

    ncu --section SourceCounters --page source --print-source cuda --csv \
        -k regex:sweep_kernel -c 1 python benchmarks/profile_gpu.py
"""

import cupy as cp
import numpy as np

import hfao

rng = np.random.default_rng(0)
z = cp.asarray(np.cumsum(np.cumsum(rng.normal(size=(1024, 1024)), 0), 1).astype(np.float32))
for _ in range(2):
    hfao.compute(z, ("svf", "ao"), directions=64, backend="cuda")
cp.cuda.Device().synchronize()

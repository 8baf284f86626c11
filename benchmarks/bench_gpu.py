"""GPU benchmark: the CUDA sweep against a brute-force ray-marching kernel, same run.

    python benchmarks/bench_gpu.py [--sizes 1024 4096 8192] [--directions 64] [--out DIR]
                                   [--radii 10 100 1000]

Full-radius SVF + AO from one sweep, float32 heights on the device (CuPy), timed
with CUDA events after a warm-up, median of many runs; host transfers timed apart.
The brute-force kernel (one thread per texel, marching every direction one texel
per step over the same bilinear samples, SVF + AO) runs at radius 64 and at full
radius on the same data. --radii adds a table of radius-limited sweeps (max_distance
in cells) against the march at the same radius. Prints Markdown; --out also JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

import numpy as np

try:
    import cupy as cp
except ImportError:
    sys.exit("bench_gpu.py needs CuPy and a CUDA GPU")

import hfao

MARCH_SOURCE = r"""
extern "C" __global__ void march(const float* z, int rows, int cols, float dx, float dy,
                                 int directions, int radius, float* svf, float* ao) {
    const int t = blockIdx.x * blockDim.x + threadIdx.x;
    if (t >= rows * cols) return;
    const int r = t / cols, c = t % cols;
    const float z0 = z[t];
    const float ge = (z[r * cols + min(c + 1, cols - 1)] - z[r * cols + max(c - 1, 0)]) /
                     ((min(c + 1, cols - 1) - max(c - 1, 0)) * dx);
    const float gn = (z[max(r - 1, 0) * cols + c] - z[min(r + 1, rows - 1) * cols + c]) /
                     ((min(r + 1, rows - 1) - max(r - 1, 0)) * dy);
    const float nz = rsqrtf(1.f + ge * ge + gn * gn);
    float s_sum = 0.f, a_sum = 0.f;
    for (int d = 0; d < directions; ++d) {
        const float phi = 6.283185307f * d / directions;
        const float e = sinf(phi), n = cosf(phi);
        const float dc = e / dx, dr = -n / dy;
        const float step = 1.f / fmaxf(fabsf(dc), fabsf(dr));  // one texel along the major axis
        float best = -1e30f;
        for (int i = 1; i <= radius; ++i) {
            const float cc = c + dc * step * i, rr = r + dr * step * i;
            if (cc < 0.f || rr < 0.f || cc > cols - 1 || rr > rows - 1) break;
            const int c0 = min((int)cc, cols - 2), r0 = min((int)rr, rows - 2);
            const float wc = cc - c0, wr = rr - r0;
            const float* p = z + r0 * cols + c0;
            const float v = (1 - wr) * ((1 - wc) * p[0] + wc * p[1]) +
                            wr * ((1 - wc) * p[cols] + wc * p[cols + 1]);
            best = fmaxf(best, (v - z0) / (step * i));
        }
        const float m = best;
        s_sum += m > 0.f ? m * rsqrtf(1.f + m * m) : 0.f;
        const float tg = ge * e + gn * n, ma = fmaxf(m, tg), inv = 1.f / (1.f + ma * ma);
        a_sum += -tg * nz * (1.5707963f - atanf(ma) - ma * inv) + nz * inv;
    }
    svf[t] = 1.f - s_sum / directions;
    ao[t] = a_sum / directions;
}
"""


def fbm(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    k = np.fft.fftfreq(n)[:, None] ** 2 + np.fft.fftfreq(n)[None, :] ** 2
    k[0, 0] = 1.0
    spectrum = (rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))) * k ** (-1.2)
    spectrum[0, 0] = 0
    z = np.fft.ifft2(spectrum).real
    return (z / z.std() * 50.0).astype(np.float32)


def march_once(march, zd, directions: int, radius: int):
    """One launch of the brute-force kernel over the square field zd (1 m cells)."""
    n = zd.shape[0]
    out = cp.empty_like(zd), cp.empty_like(zd)
    args = (zd, np.int32(n), np.int32(n), np.float32(1), np.float32(1), np.int32(directions))
    march(((n * n + 255) // 256,), (256,), (*args, np.int32(radius), *out))


def time_ms(fn, repeat: int) -> float:
    fn()  # warm-up
    start, stop = cp.cuda.Event(), cp.cuda.Event()
    times = []
    for _ in range(repeat):
        start.record()
        fn()
        stop.record()
        stop.synchronize()
        times.append(cp.cuda.get_elapsed_time(start, stop))
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1024, 4096, 8192])
    ap.add_argument("--directions", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--march-max", type=int, default=4096, help="largest size for march R=64")
    ap.add_argument("--march-full-max", type=int, default=1024, help="largest for full radius")
    ap.add_argument("--near-field", type=int, default=hfao.DEFAULT_NEAR_FIELD)
    ap.add_argument("--svf-only", action="store_true", help="time the sweep for SVF alone")
    ap.add_argument("--radii", type=int, nargs="*", default=[], help="max_distance, cells")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    dev = cp.cuda.runtime.getDeviceProperties(cp.cuda.Device().id)
    name = dev["name"].decode() if isinstance(dev["name"], bytes) else dev["name"]
    print(
        f"GPU {name}, hfao {hfao.__version__}, D={args.directions}, SVF+AO, full radius, "
        f"near field {args.near_field}{', SVF only' if args.svf_only else ''}\n"
    )
    march = cp.RawKernel(MARCH_SOURCE, "march")
    rows = []
    D = args.directions
    for n in args.sizes:
        z = fbm(n)
        zd = cp.asarray(z)
        svf, ao = cp.empty_like(zd), cp.empty_like(zd)
        from hfao import _backends

        sweep = _backends.Sweep.uniform(D)
        field = hfao._validate.height_field(zd, 1.0)

        outputs = dict(sky_view_factor=svf, ambient_occlusion=None if args.svf_only else ao)

        def run_sweep(radius=float("inf")):
            return hfao._core.sweep_cuda(
                field,
                1.0,
                1.0,
                sweep.azimuths,
                sweep.weights,
                sweep.sun_low,
                sweep.sun_high,
                sweep.sun_weight,
                None,
                outputs["sky_view_factor"],
                outputs["ambient_occlusion"],
                None,
                None,
                None,
                near_field=args.near_field,
                stream=cp.cuda.get_current_stream().ptr,
                max_distance=radius,
            )

        reps = max(3, args.repeat * 1024 * 1024 // (n * n))
        t_sweep = time_ms(run_sweep, reps)
        info = run_sweep()
        # The same answer as the CPU backend (the radius runs below reuse the buffers).
        if n <= 1024:
            cpu = hfao.compute(z, ("svf",), directions=D, backend="cpu", near_field=args.near_field)
            row_check = float(np.abs(svf.get() - cpu["svf"]).max())
        t_api = time_ms(
            lambda: hfao.compute(
                zd,
                ("svf",) if args.svf_only else ("svf", "ao"),
                directions=D,
                backend="cuda",
                near_field=args.near_field,
            ),
            reps,
        )
        t_in = time_ms(lambda: cp.asarray(z), reps)
        t_out = time_ms(lambda: (svf.get(), ao.get()), reps)
        steps = n * n * D
        row = dict(
            size=n,
            sweep_ms=t_sweep,
            api_ms=t_api,
            h2d_ms=t_in,
            d2h_ms=t_out,
            gsteps=steps / t_sweep / 1e6,
            floor_gbs=n * n * 12 / t_sweep / 1e6,  # z in + two outputs, each once
            scratch_mib=info["scratch_bytes"] / 2**20,
        )
        if n <= 1024:
            row["max_abs_vs_cpu"] = row_check
        if n <= args.march_max:
            radii = [(64, "march64_ms")] + [(2 * n, "march_full_ms")] * (n <= args.march_full_max)
            for radius, key in radii:
                row[key] = time_ms(
                    lambda r=radius: march_once(march, zd, D, r),
                    max(3, reps // 4) if radius > 64 else reps,
                )
        for radius in args.radii:
            t_r = time_ms(lambda r=radius: run_sweep(float(r)), reps)
            affordable = n * n * radius <= 4096 * 4096 * 100
            t_m = time_ms(lambda r=radius: march_once(march, zd, D, r), 3) if affordable else None
            row.setdefault("radii", []).append(dict(radius=radius, sweep_ms=t_r, march_ms=t_m))
        rows.append(row)
    print(
        "| size | sweep ms | via compute() ms | Gsteps/s | floor GB/s | H2D ms | D2H ms "
        "| march R=64 ms | march full ms | ratio R=64 | ratio full | scratch MiB |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        m64, mf, t = r.get("march64_ms"), r.get("march_full_ms"), r["sweep_ms"]
        cells = [
            f"{r['size']}²",
            f"{t:.3f}",
            f"{r['api_ms']:.3f}",
            f"{r['gsteps']:.1f}",
            f"{r['floor_gbs']:.0f}",
            f"{r['h2d_ms']:.2f}",
            f"{r['d2h_ms']:.2f}",
            f"{m64:.2f}" if m64 else "-",
            f"{mf:.1f}" if mf else "-",
            f"{m64 / t:.1f}x" if m64 else "-",
            f"{mf / t:.0f}x" if mf else "-",
            f"{r['scratch_mib']:.0f}",
        ]
        print("| " + " | ".join(cells) + " |")
    if args.radii:
        print("\n| size | radius (cells) | sweep ms | march ms | march / sweep |")
        print("|---|---|---|---|---|")
        for r in rows:
            for q in r["radii"]:
                m, t = q["march_ms"], q["sweep_ms"]
                march_cell = f"{m:.2f}" if m else "-"
                ratio_cell = f"{m / t:.1f}x" if m else "-"
                print(f"| {r['size']}² | {q['radius']} | {t:.3f} | {march_cell} | {ratio_cell} |")
    for r in rows:
        if "max_abs_vs_cpu" in r:
            print(f"\n{r['size']}²: max |SVF(cuda) - SVF(cpu)| = {r['max_abs_vs_cpu']:.2e}")
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "bench_gpu.json").write_text(json.dumps(dict(gpu=name, rows=rows), indent=1))


if __name__ == "__main__":
    main()

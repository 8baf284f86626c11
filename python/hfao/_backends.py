"""The one dispatch table: every public function reaches a backend through `run`.

A backend takes a validated float32 height field (vertical scale applied), the cell
size, one sweep's directions and the set of outputs wanted, and returns float32
arrays. Each sweep is a `Sweep`: the azimuths and their per-direction terms.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from . import _core, _reference

#: Outputs one sweep can accumulate, by their names in the C++ core.
SWEEP_OUTPUTS = {
    "horizon": "horizon",
    "svf": "sky_view_factor",
    "ao": "ambient_occlusion",
    "openness": "openness",
    "bent_normals": "bent_normals",
    "sun": "sun_visibility",
}


#: Sun radii below this (rad) are a point: float32 angles would not tell the
#: disk's edges apart.
MIN_SUN_RADIUS = 1e-7


@dataclass(frozen=True)
class Sweep:
    """The directions of one sweep. Arrays of equal length D."""

    azimuths: np.ndarray  # float64, radians clockwise from north
    weights: np.ndarray  # float32, share of the azimuth integral
    sun_low: np.ndarray  # float32, sun-disk chord per azimuth (rad)
    sun_high: np.ndarray
    sun_weight: np.ndarray

    @staticmethod
    def uniform(count: int) -> Sweep:
        az = 2.0 * np.pi * np.arange(count) / count
        zeros = np.zeros(count, np.float32)
        return Sweep(az, np.full(count, 1.0 / count, np.float32), zeros, zeros, zeros)

    def take(self, index) -> Sweep:
        """The directions at `index` (a slice or an index array), as one sweep."""
        return Sweep(*(getattr(self, f)[index] for f in Sweep.__dataclass_fields__))

    def then(self, other: Sweep) -> Sweep:
        """This sweep's directions followed by `other`'s, as one sweep."""
        return Sweep(*(np.concatenate([getattr(self, f), getattr(other, f)])
                       for f in Sweep.__dataclass_fields__))  # fmt: skip

    @staticmethod
    def sun_disk(azimuth: float, elevation: float, radius: float, strips: int = 16) -> Sweep:
        """The sun disk (a spherical cap of angular `radius`) as `strips` azimuths of
        equal width across its azimuth span, each with the exact elevation chord the
        cap has there and its share of the cap's solid angle. A disk over the zenith
        spans every azimuth."""
        if radius < MIN_SUN_RADIUS:  # no wider than float32 angles can tell
            one = np.ones(1, np.float32)
            e = np.full(1, elevation, np.float32)
            return Sweep(np.array([azimuth]), np.zeros(1, np.float32), e, e, one)
        if elevation + radius >= np.pi / 2:
            span = np.pi
        else:  # the cap's widest azimuth offset
            span = np.arcsin(min(1.0, np.sin(radius) / np.cos(elevation)))
        offset = -span + (np.arange(strips) + 0.5) * (2.0 * span / strips)
        # In azimuth offset d, the cap is where sin e sin E + cos e cos E cos d >= cos r:
        # R cos(e - c) >= cos r with R, c the polar form of (cos E cos d, sin E), so
        # |e - c| <= h, cos h = cos r / R. Half-angle forms keep small disks' digits:
        # sin^2(h/2) = (R - cos r) / 2R, R - cos r = 2 sin^2(r/2) - (1 - R).
        a, b = np.sin(elevation), np.cos(elevation) * np.cos(offset)
        length, centre = np.hypot(a, b), np.arctan2(a, b)
        short = (np.cos(elevation) * np.sin(offset)) ** 2 / (1.0 + length)  # 1 - R
        excess = 2.0 * np.sin(radius / 2) ** 2 - short
        half = 2.0 * np.arcsin(np.sqrt(np.clip(excess / (2.0 * length), 0.0, 1.0)))
        low = np.clip(centre - half, -np.pi / 2, np.pi / 2)
        high = np.clip(centre + half, -np.pi / 2, np.pi / 2)
        area = np.sin(high) - np.sin(low)  # the strip's solid angle over its width
        # Shares in whole 2^-24ths that add up to 2^24: float32 sums of them are exact
        # in any order, so a fully visible disk gives 1, not an ulp under (as
        # area / area.sum() in float32 did, on open ground).
        share = np.rint(area / area.sum() * 2.0**24)
        share[np.argmax(share)] += 2.0**24 - share.sum()
        return Sweep(
            (azimuth + offset) % (2 * np.pi),
            np.zeros(strips, np.float32),
            low.astype(np.float32),
            high.astype(np.float32),
            (share / 2.0**24).astype(np.float32),
        )


def array_module(z):
    """numpy, or cupy for CuPy arrays (imported only then)."""
    if type(z).__module__.split(".")[0] == "cupy":
        import cupy

        return cupy
    return np


def output_shape(name: str, shape: tuple, n_dirs: int) -> tuple:
    """The array shape of output or quantity `name` of a (rows, cols) field."""
    if name == "horizon":
        return (n_dirs, *shape)
    if name == "bent_normals":
        return (*shape, 3)
    return tuple(shape)


def _allocate(shape: tuple, outputs: set, n_dirs: int, xp=np) -> dict:
    return {name: xp.empty(output_shape(name, shape, n_dirs), xp.float32) for name in outputs}


def _sweep(kernel, z, dx, dy, sweep: Sweep, outputs: set, xp=np, *, out=None, **options) -> dict:
    """Run one of the core's sweeps into the arrays of `out` (validated) and new
    ones for the other outputs."""
    buffers = _allocate(z.shape, outputs - set(out or ()), len(sweep.azimuths), xp)
    buffers.update(out or {})
    per_direction = (sweep.azimuths, sweep.weights, sweep.sun_low, sweep.sun_high, sweep.sun_weight)
    kernel(
        z,
        dx,
        dy,
        *per_direction,
        **{SWEEP_OUTPUTS[k]: buffers.get(k) for k in SWEEP_OUTPUTS},
        **options,
    )
    return buffers


def cpu(z, dx, dy, sweep: Sweep, outputs: set, **options) -> dict:
    """The OpenMP sweep. `options` are _core.sweep_cpu's keywords: threads,
    near_field, max_distance, min_distance, earth_radius, placement, outputs_within,
    progress."""
    return _sweep(_core.sweep_cpu, z, dx, dy, sweep, outputs, **options)


def reference(
    z,
    dx,
    dy,
    sweep: Sweep,
    outputs: set,
    *,
    threads: int,
    near_field: int,
    max_distance: float = np.inf,
    placement: tuple = (0, 0, 0, 0),
    outputs_within: tuple = (0, 0, 0, 0),
    min_distance: float = 0.0,
    earth_radius: float = np.inf,
    progress=None,
    substeps: int = 4,
    out=None,
) -> dict:
    # The oracle marches every ray of every texel in full; compute copies `out`.
    # One direction a call: progress as they finish, and Ctrl-C (raised when a
    # call returns to Python) within one direction's march.
    del near_field, placement, outputs_within, out
    count = len(sweep.azimuths)
    g = np.empty((count, *z.shape))
    for d in range(count):
        g[d] = _core.horizon_reference(
            z,
            dx,
            dy,
            sweep.azimuths[d : d + 1],
            substeps,
            threads,
            max_distance,
            min_distance,
            earth_radius,
        )[0]
        if progress is not None:
            progress(d + 1, count)
    result = _reference.quantities(z, g, sweep.azimuths, dx, dy, outputs - {"sun"}, sweep.weights)
    if "sun" in outputs:
        sun = _reference.sun_visibility(g, sweep.sun_low, sweep.sun_high, sweep.sun_weight)
        result["sun"] = np.where(np.isnan(z), np.nan, sun)
    # Fractions in [0, 1], as the core's assembly clamps them (the AO integral over
    # a one-sided normal beside a NaN cell can cross 1 by a little).
    for name in ("svf", "ao", "sun"):
        if name in result:
            result[name] = np.clip(result[name], 0.0, 1.0)
    return {k: np.asarray(v, np.float32) for k, v in result.items()}


def cuda(z, dx, dy, sweep: Sweep, outputs: set, *, threads=0, devices=None, **options) -> dict:
    """The CUDA sweep, with cpu's options (but threads). numpy in: copied to the GPU
    and back. CuPy in: stays on the device, on CuPy's current stream, and CuPy
    arrays come out. `devices` (a tuple of GPU indices, _multi_gpu.device_list)
    shares the directions out over those GPUs."""
    del threads
    xp = array_module(z)
    if isinstance(devices, tuple):
        return _on_devices(z, dx, dy, sweep, outputs, devices, xp, **options)
    if devices is not None:  # a _multi_gpu.DevicePool: this call on one free GPU
        with devices.lease() as device:
            return _sweep(_core.sweep_cuda, z, dx, dy, sweep, outputs, xp, device=device,
                          **options)  # fmt: skip
    stream = xp.cuda.get_current_stream().ptr if xp is not np else 0
    return _sweep(_core.sweep_cuda, z, dx, dy, sweep, outputs, xp, stream=stream, **options)


def _on_devices(z, dx, dy, sweep, outputs, devices, xp, *, progress=None, out=None, **options):
    """One call over several GPUs (_multi_gpu): shares on their own GPU and stream,
    combined where `z` lives (the host, or z's GPU). Results come in new arrays:
    compute copies them into its out= ones."""
    del out
    home = None if xp is np else z.device.id

    def share(device, sub):
        if xp is np:
            return _sweep(_core.sweep_cuda, z, dx, dy, sub, outputs, np, device=device,
                          bent_sums=True, **options)  # fmt: skip
        local = z if device == home else _to_device(z, device, xp)
        with xp.cuda.Device(device):
            stream = xp.cuda.Stream(non_blocking=True)
            with stream:
                part = _sweep(
                    _core.sweep_cuda,
                    local,
                    dx,
                    dy,
                    sub,
                    outputs,
                    xp,
                    stream=stream.ptr,
                    device=device,
                    bent_sums=True,
                    **options,
                )
            stream.synchronize()
        return part if device == home else {k: _to_device(v, home, xp) for k, v in part.items()}

    from . import _multi_gpu

    if xp is np:
        result = _multi_gpu.run(share, sweep, outputs, devices, np, progress)
    else:
        xp.cuda.get_current_stream().synchronize()  # z complete before other streams read it
        with xp.cuda.Device(home):
            result = _multi_gpu.run(share, sweep, outputs, devices, xp, progress)
    return result


def _to_device(a, device: int, xp):
    """A copy of CuPy array `a` (complete) on GPU `device`, peer to peer where the
    GPUs can; returns when done."""
    with xp.cuda.Device(device):
        copy = xp.empty(a.shape, a.dtype)
        copy.data.copy_from_device(a.data, a.nbytes)
    return copy


def cuda_available() -> bool:
    """True when this build has the CUDA backend and a GPU is usable."""
    return bool(_core.has_cuda) and bool(_core.cuda_device_available())


BACKENDS = {"cpu": cpu, "reference": reference, "cuda": cuda}

#: What each lanes code of _core.cpu_lanes() means.
CPU_LANES = {0: "scalar", 1: "AVX2 (8 lines a register)", 2: "AVX-512 (16 lines a register)"}


def describe() -> dict:
    """What this build and machine offer: the CPU's lanes and threads, whether the
    build has the CUDA backend, the usable GPUs' memory, what ``auto`` picks."""
    gpus = []
    if _core.has_cuda:
        for device in range(_core.cuda_device_count()):
            free, total = _core.cuda_memory(device)
            gpus.append({"device": device, "memory_bytes": int(total), "free_bytes": int(free)})
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        cores = os.cpu_count() or 1
    threads = os.environ.get("OMP_NUM_THREADS")
    return {
        "cpu_lanes": CPU_LANES[_core.cpu_lanes()],
        "cpu_threads": int(threads) if threads and threads.isdigit() else cores,
        "cuda_built": bool(_core.has_cuda),
        "gpus": gpus,
        "auto": auto_backend(),
    }


def auto_backend() -> str:
    """What ``backend="auto"`` runs: CUDA where a GPU is usable, else the CPU."""
    return "cuda" if cuda_available() else "cpu"


def known(name) -> str:
    """`name` if it names a backend (here or on a cluster's workers, so CUDA whether or
    not this machine has it), else a TypeError or a ValueError naming the choices."""
    if not isinstance(name, str):
        raise TypeError(f"backend must be a string, got {name!r}")
    if name != "auto" and name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}; choose from auto, {', '.join(BACKENDS)}")
    return name


def resolve(name: str) -> str:
    """The backend that `name` means here, or a ValueError naming the choices."""
    known(name)
    if name == "auto":
        return auto_backend()
    if name == "cuda" and not cuda_available():
        why = "no GPU is usable" if _core.has_cuda else "this build of hfao has no CUDA backend"
        raise ValueError(
            f"backend='cuda' is not available: {why} (hfao builds it when nvcc is found)"
        )
    return name


def run(backend: str, z, dx, dy, sweep: Sweep, outputs: set, devices=None, **options) -> dict:
    on_gpu = array_module(z) is not np
    name = resolve("cuda" if (on_gpu or devices is not None) and backend == "auto" else backend)
    if on_gpu and name != "cuda":
        raise TypeError(f"a CuPy array needs backend='cuda' (got {backend!r}); no silent copies")
    if devices is not None:
        if name != "cuda":
            raise ValueError(f"devices= needs backend='cuda' (got {backend!r})")
        options["devices"] = devices
    return BACKENDS[name](z, dx, dy, sweep, outputs, **options)

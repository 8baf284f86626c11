"""Several GPUs of one host for one call (``devices=``): each GPU sweeps a share of
the azimuths over the whole field, on its own stream, and the shares add up. A
field too large for each GPU goes in tiles instead (`by_tiles`): the Dask tiling
(exact halos with a radius, the far-field scheme without), each tile on whichever
GPU is free.

Every output is a sum over directions of per-direction terms (DESIGN.md,
"Quantities"), except the bent normal, which is the direction of such a sum: the
shares return it unnormalised (``bent_sums``) and it is normalised once at the end.
So the result equals one GPU's up to the order of float32 additions.
"""

from __future__ import annotations

import queue
import threading
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, replace

import numpy as np

from . import _core
from ._horizon_sums import FRACTIONS

#: Share of a GPU's free memory one in-memory call may plan to take.
MEMORY_SHARE = 0.8
#: float32 planes a call keeps on the GPU besides its outputs: the field and its
#: transpose, and up to seven sums in both layouts.
WORKING_PLANES = 16


def device_list(devices) -> tuple:
    """``"all"``, a device index or a sequence of them, as a tuple of indices of
    usable GPUs. An index may repeat: that GPU then runs two shares at once."""
    count = _core.cuda_device_count()
    if isinstance(devices, str):
        if devices != "all":
            raise ValueError(
                f"devices must be 'all', an index or a list of indices, got {devices!r}"
            )
        if count == 0:
            raise ValueError("devices='all': no usable CUDA GPU")
        return tuple(range(count))
    if isinstance(devices, (int, np.integer)):
        devices = (devices,)
    try:
        chosen = tuple(devices)
    except TypeError:
        raise TypeError(
            f"devices must be 'all', an index or a list of indices, got {devices!r}"
        ) from None
    if not chosen:
        raise ValueError("devices is empty")
    for d in chosen:
        if not isinstance(d, (int, np.integer)) or isinstance(d, bool):
            raise TypeError(f"devices: {d!r} is not a device index")
        if not 0 <= d < count:
            usable = f"usable: 0..{count - 1}" if count else "no usable CUDA GPU here"
            raise ValueError(f"devices: GPU {d} does not exist ({usable})")
    return tuple(int(d) for d in chosen)


def shares(n_directions: int, n_devices: int) -> list:
    """Direction indices per device, dealt round-robin (neighbouring azimuths cost
    alike, so every share gets a like mix); devices beyond D get none."""
    return [np.arange(i, n_directions, n_devices) for i in range(min(n_devices, n_directions))]


def combine(parts: list, indices: list, outputs: set, n_directions: int, xp=np) -> dict:
    """One result from the shares' (`parts`, swept with ``bent_sums``), all on one
    device; `indices` are each share's direction indices."""
    out = {}
    first = parts[0]
    for name in outputs:
        if name == "horizon":
            full = xp.empty((n_directions, *first["horizon"].shape[1:]), xp.float32)
            for idx, part in zip(indices, parts):
                full[xp.asarray(idx)] = part["horizon"]
            out[name] = full
            continue
        total = first[name].copy()
        for part in parts[1:]:
            total += part[name]
        if name == "svf":  # each share gives 1 - its sum
            total -= xp.float32(len(parts) - 1)
        if name in FRACTIONS:
            total = xp.clip(total, 0, 1)
        elif name == "bent_normals":
            length = xp.sqrt((total * total).sum(axis=-1, keepdims=True))
            total = xp.where(length > 0, total / xp.where(length > 0, length, 1), total)
        out[name] = total.astype(xp.float32, copy=False)
    return out


def run(sweep_share, sweep, outputs: set, devices: tuple, xp=np, progress=None) -> dict:
    """`sweep_share(device, sub_sweep)` on every device at once (one host thread
    each), combined. `progress(done, total)` is called here as shares finish."""
    indices = shares(len(sweep.azimuths), len(devices))
    subs = [sweep.take(idx) for idx in indices]
    total, done = len(sweep.azimuths), 0
    with ThreadPoolExecutor(len(subs)) as pool:
        futures = [pool.submit(sweep_share, d, s) for d, s in zip(devices, subs)]
        parts = []
        for future, idx in zip(futures, indices):
            parts.append(future.result())
            done += len(idx)
            if progress is not None:
                progress(done, total)
    return combine(parts, indices, outputs, total, xp)


def fits(shape: tuple, names: tuple, directions: int, devices: tuple) -> bool:
    """Whether a field of `shape` and the outputs `names` fit on every GPU of
    `devices` at once (then the directions are shared out; else tiles)."""
    planes = WORKING_PLANES + sum(directions if q == "horizon" else 3 if q == "bent_normals" else 1
                                  for q in names)  # fmt: skip
    need = planes * 4 * shape[0] * shape[1]
    return all(need <= MEMORY_SHARE * _core.cuda_memory(d)[0] for d in set(devices))


def tile_side(devices: tuple) -> int:
    """A tile side whose call fits the GPU with the least free memory."""
    free = min(_core.cuda_memory(d)[0] for d in set(devices))
    side = int((MEMORY_SHARE * free / (4 * (WORKING_PLANES + 8))) ** 0.5)
    return max(256, min(side, 16384) // 256 * 256)


@dataclass(frozen=True)
class DevicePool:
    """GPUs lent one call at a time (the tiles of `by_tiles`): a call takes a free
    one and gives it back. Pickles as its device list."""

    devices: tuple

    @contextmanager
    def lease(self):
        free = _free_devices(self.devices)
        device = free.get()
        try:
            yield device
        finally:
            free.put(device)


_POOLS: dict = {}
_POOLS_LOCK = threading.Lock()


def _free_devices(devices: tuple) -> queue.Queue:
    with _POOLS_LOCK:
        if devices not in _POOLS:
            _POOLS[devices] = queue.Queue()
            for d in devices:
                _POOLS[devices].put(d)
        return _POOLS[devices]


def by_tiles(z, plan, *, near_distance=None, coarsening=None, chunks=None) -> dict:
    """`api.compute` of an in-memory numpy field over `plan.devices` in tiles, one
    GPU per tile at a time: numpy results. `chunks` overrides the tile side."""
    from . import _stream

    da = _stream.require_dask("a field too large for each GPU (computed in tiles)")
    import dask

    from . import _dask

    devices = plan.devices
    side = chunks or tile_side(devices)
    tiles = replace(plan, devices=DevicePool(devices))
    lazy = _dask.compute(da.from_array(z, chunks=(side, side)), tiles, near_distance=near_distance,
                         coarsening=coarsening)  # fmt: skip
    names = list(lazy)
    values = dask.compute(*(lazy[n] for n in names), scheduler="threads", num_workers=len(devices))
    return dict(zip(names, values))

"""Several GPUs of one host for one call (``devices=``): each GPU sweeps a share of
the azimuths over the whole field, on its own stream, and the shares add up.

Every output is a sum over directions of per-direction terms (DESIGN.md,
"Quantities"), except the bent normal, which is the direction of such a sum: the
shares return it unnormalised (``bent_sums``) and it is normalised once at the end.
So the result equals one GPU's up to the order of float32 additions.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from . import _core


def device_list(devices) -> tuple:
    """``"all"``, a device index or a sequence of them, as a tuple of indices of
    usable GPUs. An index may repeat: that GPU then runs two shares at once."""
    count = _core.cuda_device_count()
    if isinstance(devices, str):
        if devices != "all":
            raise ValueError(f"devices must be 'all', an index or a list of indices, got {devices!r}")
        if count == 0:
            raise ValueError("devices='all': no usable CUDA GPU")
        return tuple(range(count))
    if isinstance(devices, (int, np.integer)):
        devices = (devices,)
    try:
        chosen = tuple(devices)
    except TypeError:
        raise TypeError(f"devices must be 'all', an index or a list of indices, got {devices!r}") from None
    if not chosen:
        raise ValueError("devices is empty")
    for d in chosen:
        if not isinstance(d, (int, np.integer)) or isinstance(d, bool):
            raise TypeError(f"devices: {d!r} is not a device index")
        if not 0 <= d < count:
            raise ValueError(f"devices: GPU {d} does not exist ({count} usable: 0..{count - 1})")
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
        elif name == "bent_normals":
            length = xp.sqrt((total * total).sum(axis=-1, keepdims=True))
            total = xp.where(length > 0, total / xp.where(length > 0, length, 1), total)
        out[name] = total.astype(xp.float32, copy=False)
    return out


def run(sweep_share, sweep, outputs: set, devices: tuple, xp=np, progress=None) -> dict:
    """`sweep_share(device, sub_sweep)` on every device at once (one host thread
    each), combined. `progress(done, total)` is called here as shares finish."""
    from ._backends import Sweep

    indices = shares(len(sweep.azimuths), len(devices))
    subs = [Sweep(*(getattr(sweep, f)[idx] for f in Sweep.__dataclass_fields__)) for idx in indices]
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

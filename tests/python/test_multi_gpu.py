"""Several GPUs for one call (issue 9): the split of the directions and the
combination of the shares, checked with CPU sweeps here (no GPU needed); the GPU
runs themselves are in test_cuda.py."""

from __future__ import annotations

import numpy as np
import pytest

import hfao
from hfao import _backends, _core, _multi_gpu

ALL = {"svf", "ao", "openness", "horizon", "bent_normals", "sun"}


def cpu_share(z, cell, **options):
    def share(_device, sub):
        return _backends.cpu(z, *cell, sub, ALL, threads=1, near_field=4, bent_sums=True, **options)

    return share


@pytest.mark.parametrize("n_shares", [1, 2, 3, 5])
@pytest.mark.parametrize("max_distance", [np.inf, 20.0])
def test_shares_add_up_to_the_whole_sweep(crop, n_shares, max_distance):
    z, cell = crop("slovenia_lidar")
    z = z[:90, :70].copy()
    sweep = _backends.Sweep.uniform(12)
    sun = _backends.Sweep.sun_disk(1.0, 0.3, 0.02)
    sweep = sweep.then(sun)
    whole = _backends.cpu(z, *cell, sweep, ALL, threads=1, near_field=4, max_distance=max_distance)
    calls = []
    combined = _multi_gpu.run(
        cpu_share(z, cell, max_distance=max_distance),
        sweep,
        ALL,
        tuple(range(n_shares)),
        progress=lambda d, t: calls.append((d, t)),
    )
    for q in ALL:
        np.testing.assert_array_equal(np.isnan(combined[q]), np.isnan(whole[q]), err_msg=q)
        np.testing.assert_allclose(np.nan_to_num(combined[q]), np.nan_to_num(whole[q]),
                                   atol=2e-6, rtol=0, err_msg=q)  # fmt: skip
    assert calls[-1] == (len(sweep.azimuths), len(sweep.azimuths)) and len(calls) == n_shares


def test_a_share_without_bent_sums_would_be_wrong(crop):
    # The combination needs unnormalised bent normals: normalised shares do not add up.
    z, cell = crop("minnesota_lidar")
    z = z[:60, :60].copy()
    sweep = _backends.Sweep.uniform(8)
    whole = _backends.cpu(z, *cell, sweep, {"bent_normals"}, threads=1, near_field=4)

    def normalised(_device, sub):
        return _backends.cpu(z, *cell, sub, {"bent_normals"}, threads=1, near_field=4)

    wrong = _multi_gpu.run(normalised, sweep, {"bent_normals"}, (0, 1, 2))  # 3, 3 and 2 directions
    assert np.nanmax(np.abs(wrong["bent_normals"] - whole["bent_normals"])) > 1e-3


def test_directions_are_dealt_round_robin():
    parts = _multi_gpu.shares(10, 3)
    assert [p.tolist() for p in parts] == [[0, 3, 6, 9], [1, 4, 7], [2, 5, 8]]
    assert len(_multi_gpu.shares(2, 4)) == 2  # more devices than directions
    assert sorted(np.concatenate(_multi_gpu.shares(64, 8)).tolist()) == list(range(64))


def test_device_lists_are_checked(monkeypatch):
    monkeypatch.setattr(_core, "cuda_device_count", lambda: 2)
    assert _multi_gpu.device_list("all") == (0, 1)
    assert _multi_gpu.device_list(1) == (1,)
    assert _multi_gpu.device_list([0, 0, 1]) == (0, 0, 1)
    for bad, error in [("some", ValueError), ([], ValueError), ([2], ValueError),
                       ([-1], ValueError), ([0.5], TypeError), ([True], TypeError),
                       (object(), TypeError)]:  # fmt: skip
        with pytest.raises(error):
            _multi_gpu.device_list(bad)
    monkeypatch.setattr(_core, "cuda_device_count", lambda: 0)
    with pytest.raises(ValueError, match="no usable CUDA GPU"):
        _multi_gpu.device_list("all")


def test_devices_need_the_cuda_backend():
    z = np.zeros((16, 16), np.float32)
    with pytest.raises(ValueError, match="backend='cuda'"):
        hfao.compute(z, ("svf",), backend="cpu", devices=[0])


def test_devices_are_refused_for_dask(monkeypatch):
    da = pytest.importorskip("dask.array")
    monkeypatch.setattr(_core, "cuda_device_count", lambda: 1)
    with pytest.raises(ValueError, match="one worker per GPU"):
        hfao.compute(da.zeros((32, 32), chunks=16), ("svf",), devices="all", backend="cuda")


# -- fields too large for each GPU: tiles, each on a free GPU ------------------------


def test_fits_compares_with_each_gpus_free_memory(monkeypatch):
    free = {0: 10 * 2**30, 1: 2 * 2**30}
    monkeypatch.setattr(_core, "cuda_memory", lambda d: (free[d], 80 * 2**30))
    # 4096^2 with svf + ao: 18 planes of 64 MiB = 1.1 GiB
    assert _multi_gpu.fits((4096, 4096), ("svf", "ao"), 64, (0, 1))
    assert not _multi_gpu.fits((8192, 8192), ("svf", "ao"), 64, (0, 1))  # 4.5 GiB > GPU 1
    assert _multi_gpu.fits((8192, 8192), ("svf", "ao"), 64, (0,))
    assert not _multi_gpu.fits((4096, 4096), ("horizon",), 64, (0, 1))  # 64 planes more
    side = _multi_gpu.tile_side((0, 1))
    assert side % 256 == 0 and _multi_gpu.fits((side, side), ("svf", "ao"), 64, (0, 1))


def test_a_device_pool_lends_each_gpu_to_one_call_at_a_time():
    import threading
    import time

    pool = _multi_gpu.DevicePool((0, 1))
    busy, seen, lock = set(), [], threading.Lock()

    def call():
        with pool.lease() as d:
            with lock:
                assert d not in busy
                busy.add(d)
                seen.append(d)
            time.sleep(0.01)
            with lock:
                busy.discard(d)

    threads = [threading.Thread(target=call) for _ in range(12)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(set(seen)) == [0, 1] and len(seen) == 12
    import pickle

    assert pickle.loads(pickle.dumps(pool)) == pool


def test_too_large_fields_go_in_tiles_over_the_pool(crop, monkeypatch):
    # The routing, with the CPU standing in for the GPUs: each tile leases a device.
    pytest.importorskip("dask")
    z, cell = crop("slovenia_lidar")
    leased = []

    def fake_cuda(z, dx, dy, sweep, outputs, *, devices=None, **options):
        assert isinstance(devices, _multi_gpu.DevicePool)
        with devices.lease() as d:
            leased.append(d)
            return _backends.cpu(z, dx, dy, sweep, outputs, **options)

    monkeypatch.setattr(_core, "cuda_device_count", lambda: 2)
    monkeypatch.setattr(_backends, "cuda_available", lambda: True)
    monkeypatch.setitem(_backends.BACKENDS, "cuda", fake_cuda)
    monkeypatch.setattr(_multi_gpu, "fits", lambda *a: False)
    monkeypatch.setattr(_multi_gpu, "tile_side", lambda devices: 96)
    kw = dict(cell_size=cell, directions=8, max_distance=25.0, sun_azimuth=1.0, sun_elevation=0.3)
    names = ("svf", "ao", "shadow")
    got = hfao.compute(z, names, backend="cuda", devices=[0, 1], **kw)
    want = hfao.compute(z, names, backend="cpu", **kw)
    for q in names:
        assert isinstance(got[q], np.ndarray)
        np.testing.assert_allclose(got[q], want[q], atol=1e-6, rtol=0, err_msg=q)
    # 200 x 200 in tiles of 96 (the last, narrower than the halo, merged): 2 x 2.
    assert len(leased) == 4 and set(leased) == {0, 1}

"""The CPU result does not depend on the number of threads or on the SIMD lane width."""

from __future__ import annotations

import numpy as np
import pytest

import hfao

QUANTITIES = ("svf", "ao", "openness", "negative_openness", "horizon", "bent_normals", "shadow")


@pytest.mark.parametrize("name", ["slovenia_lidar", "srtm_rainier_voids"])
def test_one_and_several_threads_give_the_same_result(name, crop):
    z, cell = crop(name)
    options = dict(
        cell_size=cell, directions=16, sun_azimuth=2.5, sun_elevation=0.15, sun_radius=0.01
    )
    one = hfao.compute(z, QUANTITIES, threads=1, **options)
    for threads in (2, 3):
        many = hfao.compute(z, QUANTITIES, threads=threads, **options)
        # Threads share out the bands of one direction (disjoint texels) and every texel
        # sums its directions in one fixed order: bit for bit.
        for q in QUANTITIES:
            np.testing.assert_array_equal(many[q], one[q], err_msg=f"{q}, threads={threads}")


def sweep(z, cell, directions, simd):
    """One CPU sweep of every accumulated output, with or without SIMD lanes."""
    from hfao import _backends, _core

    dx, dy = cell
    sweep = _backends.Sweep.uniform(directions)
    buffers = _backends._allocate(z.shape, set(_backends.SWEEP_OUTPUTS) - {"sun"}, directions)
    outputs = {name: buffers.get(key) for key, name in _backends.SWEEP_OUTPUTS.items()}
    _core.sweep_cpu(
        np.ascontiguousarray(z, np.float32),
        dx,
        dy,
        sweep.azimuths,
        sweep.weights,
        sweep.sun_low,
        sweep.sun_high,
        sweep.sun_weight,
        **outputs,
        near_field=hfao.DEFAULT_NEAR_FIELD,
        threads=0,
        simd=simd,
    )
    return buffers


@pytest.mark.parametrize("lanes", [1, 2])
@pytest.mark.parametrize("name", ["slovenia_lidar", "srtm_rainier_voids"])
def test_simd_lanes_give_the_scalar_result(name, lanes, crop):
    from hfao import _core

    if _core.cpu_lanes(lanes) != lanes:
        pytest.skip(f"this processor has no lanes of level {lanes}")
    z, cell = crop(name)
    scalar = sweep(z, cell, 16, simd=0)
    wide = sweep(z, cell, 16, simd=lanes)
    for q in scalar:
        np.testing.assert_array_equal(wide[q], scalar[q], err_msg=q)

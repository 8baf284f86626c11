"""Real SRTM voids (nodata -32768 read as NaN) change nothing beyond their own cells
but what removing that terrain must change."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rasterio")

from io_files import SRTM  # noqa: E402

import hfao  # noqa: E402
from hfao import _geo, io  # noqa: E402

QUANTITIES = ("svf", "ao", "openness")

#: (max, mean) of |voids - voids dug 1000 m below| away from the rims: about twice
#: what was measured (2026-12; in the comments). Filled above instead: max 0.69 svf,
#: 0.85 ao, 1.06 rad, means 0.17 to 0.23.
VOID_LIMITS = {
    "svf": (0.015, 1e-5),  # max 6.5e-3, mean 4.5e-6
    "ao": (0.015, 8e-6),  # max 7.2e-3, mean 3.5e-6
    "openness": (0.03, 1.5e-5),  # max 0.0127 rad, mean 7.3e-6
}


def _dilate(mask, steps):
    out = mask.copy()
    for _ in range(steps):
        grown = out.copy()
        grown[1:] |= out[:-1]
        grown[:-1] |= out[1:]
        grown[:, 1:] |= out[:, :-1]
        grown[:, :-1] |= out[:, 1:]
        out = grown
    return out


@pytest.fixture(scope="module")
def srtm():
    z, meta = io.read_height_field(SRTM)
    dx, dy = _geo.cell_sizes(meta["crs"], meta["transform"], z.shape[0])
    cell = (float(dx.mean()), float(dy.mean()))
    return z, cell, hfao.compute(z, QUANTITIES, cell_size=cell, directions=32)


def test_outputs_are_nan_exactly_on_the_voids(srtm):
    z, _, out = srtm
    void = np.isnan(z)
    assert void.sum() > 2000
    for q in QUANTITIES:
        np.testing.assert_array_equal(np.isnan(out[q]), void, err_msg=q)


@pytest.mark.parametrize("fill, blocks", [("below", False), ("above", True)])
def test_voids_act_like_terrain_that_blocks_nothing(srtm, fill, blocks):
    # NaN cells block nothing, so away from their rims (3 cells) the result must
    # equal that of the voids dug 1000 m below the lowest terrain; filled 1000 m
    # above the highest, the same comparison must fail (the test can tell).
    z, cell, out = srtm
    void = np.isnan(z)
    far = ~_dilate(void, 3)
    level = np.nanmin(z) - 1000 if fill == "below" else np.nanmax(z) + 1000
    filled = hfao.compute(np.where(void, level, z), QUANTITIES, cell_size=cell, directions=32)
    for q in QUANTITIES:
        diff = np.abs(out[q] - filled[q])[far]
        most, mean = VOID_LIMITS[q]
        ok = diff.max() < most and diff.mean() < mean
        assert ok != blocks, (q, float(diff.max()), float(diff.mean()))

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
        # Measured (below): max 0.0065 svf, 0.0072 ao, 0.0127 rad; mean under 1e-5.
        ok = diff.max() < 0.03 and diff.mean() < 1e-4
        assert ok != blocks, (q, float(diff.max()), float(diff.mean()))

"""Paths of the small georeferenced test files in tests/data (see its README.md)."""

from __future__ import annotations

from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / "data"
SHARED = Path("/work/shared/data")

#: SRTM 3" window in EPSG:4326, int16, nodata -32768 with real voids.
SRTM = DATA / "srtm_rainier_4326.tif"
#: Minnesota 1 m LiDAR window in EPSG:26915, float32, nodata -3.4028230607370965e+38.
MINNESOTA = DATA / "minnesota_lidar_26915.tif"
#: Slovenia 1 m LiDAR window in EPSG:3794, float32, nodata NaN with three NaN holes.
SLOVENIA = DATA / "slovenia_nanholes_3794.tif"
#: swisstopo 16-bit grayscale PNG heightmap window, 128 x 128.
HEIGHTMAP = DATA / "heightmap16_swisstopo.png"

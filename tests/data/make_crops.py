"""Cut the small real-DEM crops in this folder from the files in /work/shared/data.

Run once by hand (needs rasterio and pillow); the tests read only the .npz files.
Each crop is stored float32 as ``z`` with NaN for nodata, its cell size ``dx``,
``dy`` in metres and the window ``row0, col0`` it starts at in the source file.
See README.md here for sources and licences.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

SOURCE = Path(sys.argv[1] if len(sys.argv) > 1 else "/work/shared/data")
HERE = Path(__file__).resolve().parent

# name: (source file, first row, first column, rows, cols)
WINDOWS = {
    "slovenia_lidar": ("medium_lidar_slovenia_TM1_564_146.tif", 600, 600, 180, 180),
    "slovenia_lidar_nanholes": ("medium_lidar_slovenia_TM1_564_146_nanholes.tif", 200, 0, 160, 160),
    "minnesota_lidar": ("small_lidar_minnesota_1m_400px.tif", 100, 100, 160, 160),
    "swisstopo_heightmap": ("heightmap16_swisstopo_bevy_terrain_1024.png", 400, 400, 160, 160),
    "srtm_rainier_voids": ("srtm3_N46W122_mt_rainier_voids.tif", 120, 200, 160, 160),
}

SRTM_DEG = 0.000833333  # 3 arc-seconds
SRTM_LAT = 46.5  # degrees north: metres per degree of longitude taken here
SRTM_DY = 92.6  # metres per 3 arc-seconds of latitude near 46.5N


def read(name: str, row0: int, col0: int, rows: int, cols: int):
    path = SOURCE / name
    if path.suffix == ".png":
        from PIL import Image

        full = np.array(Image.open(path))
        assert full.dtype == np.uint16
        # No scale is documented; 1 px = 10 m and 65535 = 3000 m (see README.md).
        z = full[row0 : row0 + rows, col0 : col0 + cols].astype(np.float64) * (3000.0 / 65535.0)
        return z.astype(np.float32), 10.0, 10.0
    import rasterio
    from rasterio.windows import Window

    with rasterio.open(path) as ds:
        z = ds.read(1, window=Window(col0, row0, cols, rows)).astype(np.float32)
        dx, dy = ds.res
        nodata = ds.nodata
    if name.startswith("srtm3"):
        z[z == -32768] = np.nan
        dx = SRTM_DEG * 111320.0 * np.cos(np.radians(SRTM_LAT))
        dy = SRTM_DY
    elif nodata is not None and not np.isnan(nodata):
        assert not (z == np.float32(nodata)).any()
    return z, float(dx), float(dy)


def main() -> None:
    for out, (name, row0, col0, rows, cols) in WINDOWS.items():
        z, dx, dy = read(name, row0, col0, rows, cols)
        assert z.shape == (rows, cols)
        np.savez_compressed(HERE / f"{out}.npz", z=z, dx=dx, dy=dy, row0=row0, col0=col0)
        print(
            f"{out}: {name} rows {row0}:{row0 + rows} cols {col0}:{col0 + cols} "
            f"dx={dx:.4f} dy={dy:.4f} nan={int(np.isnan(z).sum())} "
            f"z {np.nanmin(z):.2f}..{np.nanmax(z):.2f}"
        )


if __name__ == "__main__":
    main()

"""Cut the small georeferenced files the I/O tests read from /work/shared/data.

Run once by hand (needs rasterio and Pillow). Unlike make_crops.py, these keep the
source's own format: GeoTIFF windows written with rasterio keep the CRS, the
window's transform, the dtype and the declared nodata value; the PNG window keeps
the 16-bit gray values. See README.md here for sources and licences.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

SOURCE = Path(sys.argv[1] if len(sys.argv) > 1 else "/work/shared/data")
HERE = Path(__file__).resolve().parent

# name: (source file, first row, first column, rows, cols)
TIFFS = {
    "srtm_rainier_4326.tif": ("srtm3_N46W122_mt_rainier_voids.tif", 60, 160, 340, 240),
    "minnesota_lidar_26915.tif": ("small_lidar_minnesota_1m_400px.tif", 100, 100, 64, 64),
    "slovenia_nanholes_3794.tif": (
        "medium_lidar_slovenia_TM1_564_146_nanholes.tif",
        200,
        0,
        96,
        96,
    ),
}
PNG = ("heightmap16_swisstopo.png", "heightmap16_swisstopo_bevy_terrain_1024.png", 400, 400, 128)


def cut_tiff(out: str, name: str, row0: int, col0: int, rows: int, cols: int) -> None:
    import rasterio
    from rasterio.windows import Window

    window = Window(col0, row0, cols, rows)
    with rasterio.open(SOURCE / name) as src:
        data = src.read(1, window=window)
        profile = dict(
            driver="GTiff",
            width=cols,
            height=rows,
            count=1,
            dtype=src.dtypes[0],
            crs=src.crs,
            transform=src.window_transform(window),
            nodata=src.nodata,
            compress="DEFLATE",
            predictor=2 if src.dtypes[0].startswith("int") else 3,
        )
    with rasterio.open(HERE / out, "w", **profile) as dst:
        dst.write(data, 1)
    print(f"{out}: {name} rows {row0}:{row0 + rows} cols {col0}:{col0 + cols}")


def cut_png(out: str, name: str, row0: int, col0: int, side: int) -> None:
    from PIL import Image

    full = np.array(Image.open(SOURCE / name))
    assert full.dtype == np.uint16
    Image.fromarray(full[row0 : row0 + side, col0 : col0 + side]).save(HERE / out)
    print(f"{out}: {name} rows {row0}:{row0 + side} cols {col0}:{col0 + side}")


def main() -> None:
    for out, args in TIFFS.items():
        cut_tiff(out, *args)
    cut_png(*PNG)


if __name__ == "__main__":
    main()

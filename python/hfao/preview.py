"""Quick-look images of height fields and results (numpy and Pillow only).

Quantity images use fixed value ranges (sky-view factor and ambient occlusion
0..1), never a per-image stretch, so images of different tiles compare directly.
"""

from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from . import _validate
from .io import atomic_write

#: Colour ramps as evenly spaced RGB control points, low to high.
RAMPS = {
    "gray": ((0, 0, 0), (255, 255, 255)),
    # black, red, yellow, white: for one-signed quantities where detail is dark.
    "heat": ((0, 0, 0), (150, 20, 20), (235, 130, 30), (250, 230, 120), (255, 255, 255)),
    # blue, white, red: for signed quantities centred on zero (horizon angles).
    "diverging": ((40, 70, 160), (150, 180, 220), (245, 245, 245), (225, 150, 130), (170, 40, 40)),
    # muted greens to ochre to pale stone: the hypsometric tint of `shaded_relief`.
    "terrain": ((92, 130, 84), (150, 170, 110), (205, 190, 140), (195, 160, 120), (235, 230, 225)),
}

#: Colour of NaN (nodata) cells: a muted magenta that no ramp produces.
NODATA_RGB = (190, 70, 160)


def _ramp(t: np.ndarray, cmap: str) -> np.ndarray:
    """uint8 RGB of `t` in [0, 1] (NaN allowed) along ramp `cmap`."""
    if cmap not in RAMPS:
        raise ValueError(f"unknown colour ramp {cmap!r}; choose from {', '.join(RAMPS)}")
    stops = np.asarray(RAMPS[cmap], np.float64)
    where = np.linspace(0.0, 1.0, len(stops))
    safe = np.nan_to_num(np.clip(t, 0.0, 1.0), nan=0.0)
    rgb = np.stack([np.interp(safe, where, stops[:, c]) for c in range(3)], axis=-1)
    rgb = np.rint(rgb).astype(np.uint8)
    rgb[np.isnan(t)] = NODATA_RGB
    return rgb


def quantity_image(arr, vmin: float = 0.0, vmax: float = 1.0, cmap: str = "gray") -> np.ndarray:
    """Map a 2-D quantity to uint8 RGB over the FIXED range [vmin, vmax].

    Parameters
    ----------
    arr : array_like, shape (rows, cols)
        Values; those outside [vmin, vmax] are clipped, NaN is drawn `NODATA_RGB`.
    vmin, vmax : float
        The values drawn as the ramp's ends (0 and 1 for svf, ao, shadow).
    cmap : str
        A name from `RAMPS`.

    Returns
    -------
    numpy.ndarray, uint8 (rows, cols, 3)

    Examples
    --------
    >>> import numpy as np
    >>> quantity_image(np.array([[0.0, 0.5], [1.0, 2.0]]))[..., 0].tolist()
    [[0, 128], [255, 255]]
    """
    a = np.asarray(arr, np.float64)
    if a.ndim != 2:
        raise ValueError(f"quantity_image needs a 2-D array, got shape {a.shape}")
    if not (np.isfinite(vmin) and np.isfinite(vmax) and vmax > vmin):
        raise ValueError(f"need finite vmin < vmax, got {vmin!r}, {vmax!r}")
    return _ramp((a - vmin) / (vmax - vmin), cmap)


def hillshade(
    z,
    *,
    cell_size=1.0,
    z_scale: float = 1.0,
    sun_azimuth_deg: float = 315.0,
    sun_elevation_deg: float = 45.0,
) -> np.ndarray:
    """Lambertian shading ``max(n . s, 0)`` of a height field, float64 in [0, 1].

    n is the normal from central differences, one-sided where a neighbour is missing
    (the edges, NaN cells) and flat where both are, as the core takes it; s the unit
    vector to a sun at `sun_azimuth_deg` (clockwise from north) and
    `sun_elevation_deg` above the horizon. Cast shadows are not traced (use
    ``hfao.sun_shadow`` for those). A NaN height gives NaN there alone.

    Examples
    --------
    >>> import numpy as np
    >>> round(float(hillshade(np.zeros((3, 3)), sun_elevation_deg=30)[1, 1]), 6)
    0.5
    """
    dx, dy = _validate.cell_size(cell_size)
    h = np.asarray(z, np.float64) * float(z_scale)
    if h.ndim != 2 or min(h.shape) < 2:
        raise ValueError(f"hillshade needs a 2-D array of at least 2x2, got shape {h.shape}")
    # Rows run north to south, so the northward slope is minus the row gradient.
    dz_drow, dz_east = _slope(h, 0, dy), _slope(h, 1, dx)
    dz_north = -dz_drow
    az = math.radians(sun_azimuth_deg)
    el = math.radians(sun_elevation_deg)
    sx, sy, sz = math.sin(az) * math.cos(el), math.cos(az) * math.cos(el), math.sin(el)
    shade = (-dz_east * sx - dz_north * sy + sz) / np.sqrt(1.0 + dz_east**2 + dz_north**2)
    shade[np.isnan(h)] = np.nan  # (both neighbours give it a slope)
    return np.clip(shade, 0.0, 1.0)


def _slope(h: np.ndarray, axis: int, step: float) -> np.ndarray:
    """dh/d(index) / step along `axis`: central where both neighbours are heights,
    one-sided where one is, 0 where neither (the core's height_difference), so a NaN
    cell does not make its neighbours NaN (np.gradient's central differences did,
    and the preview drew every hole a cell wider on each side)."""
    h = np.moveaxis(h, axis, 0)
    lo, hi = np.full_like(h, np.nan), np.full_like(h, np.nan)
    lo[1:], hi[:-1] = h[:-1], h[1:]
    has_lo, has_hi = ~np.isnan(lo), ~np.isnan(hi)
    one_sided = np.where(has_hi, hi - h, np.where(has_lo, h - lo, 0.0)) / step
    slope = np.where(has_lo & has_hi, (hi - lo) / (2.0 * step), one_sided)
    return np.moveaxis(slope, 0, axis)


def shaded_relief(
    z,
    *,
    cell_size=1.0,
    light=None,
    z_scale: float = 1.0,
    sun_azimuth_deg: float = 315.0,
    sun_elevation_deg: float = 45.0,
    ambient: float = 0.3,
) -> np.ndarray:
    """A gently coloured shaded-relief image: hillshade times an occlusion term.

    Brightness is ``light * (ambient + (1 - ambient) * hillshade)``; the colour is
    a muted hypsometric tint over this tile's own height range (2nd to 98th
    percentile), so the colours are for orientation only, not comparable between
    tiles.

    Parameters
    ----------
    z : array_like, shape (rows, cols)
        Heights, row 0 north.
    cell_size : float or (dx, dy)
        Texel size in the units of the heights after `z_scale`.
    light : array_like, shape (rows, cols), optional
        Precomputed ambient occlusion or sky-view factor (0..1) to darken
        occluded ground; None for plain hillshade.
    z_scale : float
        Multiplies heights into map units.
    sun_azimuth_deg, sun_elevation_deg : float
        Direction of the light, degrees clockwise from north and above the horizon.
    ambient : float
        Share of light that does not depend on the slope, so faces turned away
        from the sun stay readable.

    Returns
    -------
    numpy.ndarray, uint8 (rows, cols, 3)
    """
    shade = hillshade(
        z,
        cell_size=cell_size,
        z_scale=z_scale,
        sun_azimuth_deg=sun_azimuth_deg,
        sun_elevation_deg=sun_elevation_deg,
    )
    return _shade_and_tint(z, shade, light, sun_elevation_deg, ambient)


def _shade_and_tint(z, shade, light, sun_elevation_deg: float, ambient: float = 0.3):
    brightness = ambient + (1.0 - ambient) * shade
    if light is not None:
        occ = np.asarray(light, np.float64)
        if occ.shape != shade.shape:
            raise ValueError(f"light has shape {occ.shape}, the height field {shade.shape}")
        brightness = brightness * np.clip(occ, 0.0, 1.0)
    h = np.asarray(z, np.float64)
    finite = h[np.isfinite(h)]
    lo, hi = np.percentile(finite, [2, 98]) if finite.size else (0.0, 1.0)
    tint = _ramp((h - lo) / max(hi - lo, 1e-12), "terrain").astype(np.float64)
    # Normalise so a flat, unoccluded cell under the default sun is the tint itself.
    flat = ambient + (1.0 - ambient) * math.sin(math.radians(sun_elevation_deg))
    rgb = tint * (brightness / max(flat, 1e-6))[..., None]
    rgb = np.clip(np.rint(np.nan_to_num(rgb, nan=0.0)), 0, 255).astype(np.uint8)
    rgb[np.isnan(brightness) | np.isnan(h)] = NODATA_RGB
    return rgb


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError):  # Pillow < 10.1 or no FreeType: the fixed bitmap font
        return ImageFont.load_default()


def _text(draw, xy: tuple, text: str, font, anchor: str) -> None:
    """Draw `text` with its box anchored at `xy`: anchor is horizontal l/m/r, vertical t/b.

    Placed by its bounding box so the bitmap fallback font (no anchors) works too.
    """
    left, top, right, bottom = draw.textbbox((0, 0), text, font=font)
    x = xy[0] - {"l": left, "m": (left + right) / 2, "r": right}[anchor[0]]
    y = xy[1] - {"t": top, "b": bottom}[anchor[1]]
    draw.text((x, y), text, fill=(0, 0, 0), font=font)


def add_colorbar(rgb, vmin: float, vmax: float, cmap: str = "gray", label: str = "") -> np.ndarray:
    """Append a strip below `rgb` with the ramp from `vmin` to `vmax` and a label."""
    img = np.asarray(rgb, np.uint8)
    width = img.shape[1]
    size = max(10, width // 60)
    bar_h = 2 * size
    strip = Image.new("RGB", (width, 4 * size), (255, 255, 255))
    draw = ImageDraw.Draw(strip)
    margin = min(3 * size, max(1, width // 4))  # a narrow image keeps half its width for the ramp
    ramp = _ramp(np.linspace(0.0, 1.0, max(width - 2 * margin, 2)), cmap)
    bar = np.repeat(ramp[None], bar_h, axis=0)
    strip.paste(Image.fromarray(bar), (margin, size // 2))
    draw.rectangle([margin - 1, size // 2 - 1, width - margin, size // 2 + bar_h], outline=(0,) * 3)
    font = _font(size)
    y = size // 2 + bar_h + size // 4
    _text(draw, (margin, y), f"{vmin:g}", font, "lt")
    _text(draw, (width - margin, y), f"{vmax:g}", font, "rt")
    if label:
        _text(draw, (width // 2, y), label, font, "mt")
    return np.concatenate([img, np.asarray(strip)], axis=0)


def add_scale_bar(rgb, cell_size: float, units: str = "m") -> np.ndarray:
    """Draw a scale bar of a round length (about a fifth of the width) bottom left.

    `cell_size` is the east-west size of one pixel in `units`.
    """
    img = Image.fromarray(np.asarray(rgb, np.uint8))
    width, height = img.size
    target = width * float(cell_size) / 5.0
    step = 10.0 ** math.floor(math.log10(target))
    length = max(m * step for m in (1, 2, 5) if m * step <= target)
    pixels = round(length / cell_size)
    size = max(10, width // 60)
    x0, y0 = size, height - 2 * size
    draw = ImageDraw.Draw(img)
    draw.rectangle(
        [x0 - size // 3, y0 - 2 * size, x0 + pixels + size // 3, y0 + size // 2],
        fill=(255, 255, 255),
    )
    draw.rectangle([x0, y0 - size // 4, x0 + pixels, y0], fill=(0, 0, 0))
    _text(draw, (x0 + pixels // 2, y0 - size // 2), f"{length:g} {units}", _font(size), "mb")
    return np.asarray(img)


def save_png(path, rgb, *, overwrite: bool = False) -> None:
    """Write a uint8 (rows, cols, 3) or (rows, cols) array as a PNG, atomically.

    Raises FileExistsError if `path` exists and `overwrite` is false.
    """
    arr = np.asarray(rgb)
    if arr.dtype != np.uint8 or not (arr.ndim == 2 or (arr.ndim == 3 and arr.shape[2] == 3)):
        raise ValueError(f"save_png needs uint8 (rows, cols[, 3]), got {arr.dtype} {arr.shape}")
    image = Image.fromarray(arr)
    atomic_write(path, lambda file: image.save(file, format="PNG"), overwrite=overwrite)


_MIN_FIGURE_WIDTH = 320  # pixels: room for the colour bar's labels and the scale bar
_MAX_GROWN_SIDE = 4096  # pixels: a narrow strip is not grown past this along its length


def relief_figure(
    z,
    *,
    cell_size=1.0,
    light=None,
    shadow=None,
    z_scale: float = 1.0,
    sun_azimuth_deg: float = 315.0,
    sun_elevation_deg: float = 45.0,
    units: str = "m",
) -> np.ndarray:
    """`shaded_relief` with a colour bar of the height tint and a scale bar.

    `shadow` (0..1, e.g. ``hfao.sun_shadow`` for the same sun) darkens the sunlit
    term where the terrain casts shadows; `light` (ambient occlusion or sky-view
    factor) darkens occluded ground. `units` names the map units of the scale bar
    and the heights.
    """
    dx, dy = _validate.cell_size(cell_size)
    shade = hillshade(
        z,
        cell_size=(dx, dy),
        z_scale=z_scale,
        sun_azimuth_deg=sun_azimuth_deg,
        sun_elevation_deg=sun_elevation_deg,
    )
    if shadow is not None:
        shade = shade * np.clip(np.asarray(shadow, np.float64), 0.0, 1.0)
    rgb = _square_pixels(_shade_and_tint(z, shade, light, sun_elevation_deg), dx, dy)
    # A small field is drawn larger (whole pixels a cell), so that its labels fit.
    grow = -(-_MIN_FIGURE_WIDTH // rgb.shape[1])
    grow = min(grow, max(1, _MAX_GROWN_SIDE // max(rgb.shape[:2])))
    if grow > 1:
        rgb = np.repeat(np.repeat(rgb, grow, axis=0), grow, axis=1)
        dx /= grow
    h = np.asarray(z, np.float64) * float(z_scale)
    finite = h[np.isfinite(h)]
    lo, hi = np.percentile(finite, [2, 98]) if finite.size else (0.0, 1.0)
    rgb = add_scale_bar(rgb, dx, units)
    # The tint spans the 2nd to 98th percentile, so a few spikes do not wash it out.
    label = f"height ({units}), 2-98 %" if units else "height, 2-98 %"
    return add_colorbar(rgb, round(float(lo), 1), round(float(hi), 1), "terrain", label)


def _square_pixels(rgb: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """`rgb` resampled along its rows so that a pixel is dx wide and dx tall (cells of
    dx by dy, e.g. a geographic grid's, would otherwise draw the terrain stretched)."""
    if abs(dy / dx - 1.0) < 0.01:
        return rgb
    from PIL import Image

    rows = max(1, round(rgb.shape[0] * dy / dx))
    image = Image.fromarray(rgb).resize((rgb.shape[1], rows), Image.Resampling.BILINEAR)
    return np.asarray(image)

"""The oracle: quantities from the brute-force horizons, in float64 numpy.

Written independently of the C++ accumulation (same definitions, other code), so
the tests check the sweep, the formulas and the bookkeeping at once.
"""

from __future__ import annotations

import numpy as np


def gradient(z: np.ndarray, dx: float, dy: float) -> tuple[np.ndarray, np.ndarray]:
    """(dz/d east, dz/d north): central differences, one-sided at borders and beside NaN."""
    z = z.astype(np.float64)

    def along(axis_minus: np.ndarray, axis_plus: np.ndarray, mid: np.ndarray, h: float):
        lo_ok, hi_ok = np.isfinite(axis_minus), np.isfinite(axis_plus)
        out = np.zeros_like(mid)
        both = lo_ok & hi_ok
        out[both] = (axis_plus[both] - axis_minus[both]) / (2 * h)
        only_hi = hi_ok & ~lo_ok
        out[only_hi] = (axis_plus[only_hi] - mid[only_hi]) / h
        only_lo = lo_ok & ~hi_ok
        out[only_lo] = (mid[only_lo] - axis_minus[only_lo]) / h
        return out

    pad = np.pad(z, 1, constant_values=np.nan)
    west, east = pad[1:-1, :-2], pad[1:-1, 2:]
    north, south = pad[:-2, 1:-1], pad[2:, 1:-1]
    return along(west, east, z, dx), along(south, north, z, dy)


def quantities(
    z: np.ndarray,
    g: np.ndarray,
    azimuths: np.ndarray,
    dx: float,
    dy: float,
    wanted: set,
    weights: np.ndarray | None = None,
) -> dict:
    """Quantities from horizon angles g (D, H, W) at `azimuths` (rad), each direction
    weighted by its share of the azimuth integral (`weights`, default uniform; the
    sun's strips of a shadow sweep weigh 0 here)."""
    east = np.sin(azimuths)[:, None, None]
    north = np.cos(azimuths)[:, None, None]
    if weights is None:
        weights = np.full(len(azimuths), 1.0 / len(azimuths))
    w = np.asarray(weights, np.float64)[:, None, None]

    def mean(v):  # over the directions
        return np.sum(w * v, axis=0)

    out = {}
    if "horizon" in wanted:
        out["horizon"] = g
    if "svf" in wanted:
        out["svf"] = 1.0 - mean(np.sin(np.maximum(g, 0.0)))
    if "openness" in wanted:
        out["openness"] = mean(np.pi / 2 - g)
    if wanted & {"ao", "bent_normals"}:
        gx, gy = gradient(z, dx, dy)
        tangent = gx * east + gy * north
        a = np.maximum(g, np.arctan(tangent))
        nz = 1.0 / np.sqrt(1.0 + gx**2 + gy**2)
        nhu = -tangent * nz
        if "ao" in wanted:
            out["ao"] = mean(nhu * (np.pi / 2 - a - np.sin(2 * a) / 2) + nz * np.cos(a) ** 2)
        if "bent_normals" in wanted:
            sa, ca = np.sin(a), np.cos(a)
            drop = 2 * np.sin(np.pi / 4 - a / 2) ** 2  # 1 - sin a, exact near the zenith
            horiz = nhu * (drop**2 * (2 + sa) / 3) + nz * ca**3 / 3
            up = nhu * ca**3 / 3 + nz * drop * (1 + sa + sa**2) / 3
            v = np.stack([mean(east * horiz), mean(north * horiz), mean(up)], -1)
            out["bent_normals"] = v / np.linalg.norm(v, axis=-1, keepdims=True)
    return out


def sun_visibility(g: np.ndarray, low: np.ndarray, high: np.ndarray, weight: np.ndarray):
    """Visible sun-disk fraction from horizons g (K, H, W) of the disk's K strips: of
    each strip's chord, the solid angle above the horizon (cos e de, so sines)."""
    low, high, weight = (x[:, None, None].astype(np.float64) for x in (low, high, weight))
    span = np.sin(high) - np.sin(low)
    with np.errstate(invalid="ignore", divide="ignore"):
        above = np.sin(high) - np.sin(np.maximum(g, low))
        chord = np.clip(above / np.where(span > 0, span, 1.0), 0.0, 1.0)
    visible = np.where(high > low, chord, (low > g).astype(np.float64))
    return np.sum(weight * visible, axis=0)

"""What lies beyond the edges of a height field: nothing, or the field repeated.

The core sweeps an open field (outside the grid nothing blocks). The other
boundaries are made of that: the field is padded with its periodic or mirrored
continuation far enough for every ray, swept open, and the centre is cut out.
"""

from __future__ import annotations

import math

#: Boundary names and what lies beyond the edges.
BOUNDARIES = {
    "open": "nothing: rays leave the grid unobstructed",
    "wrap": "the field repeated periodically (seamless, tileable textures)",
    "reflect": "the field mirrored at its edges (edge texels not repeated, as numpy's 'reflect')",
}


def name(value) -> str:
    if not isinstance(value, str) or value not in BOUNDARIES:
        raise ValueError(f"unknown boundary {value!r}; choose from {', '.join(BOUNDARIES)}")
    return value


#: The most texels a padded field may hold, against a radius that asks for more.
MAX_PADDED_TEXELS = 2**32


def radius(shape: tuple, boundary: str, max_distance: float, dx: float, dy: float) -> float:
    """The radius a sweep uses. A periodic field's horizons reach one period, the
    longer side, when none is given: then every texel sees the same surroundings
    and the result is itself periodic (it tiles without a seam). Any occluder
    beyond is a copy of one nearer along that axis, and the nearer copy rises
    more steeply."""
    if boundary == "wrap" and math.isinf(max_distance):
        return max(shape[0] * dy, shape[1] * dx)
    return max_distance


def padding(shape: tuple, boundary: str, max_distance: float, dx: float, dy: float):
    """Texels to add on each side, (rows, cols): enough for a ray of `max_distance`
    (plus the texel its last sample interpolates from), or, without a radius, one
    copy of the field (reflect then equals the centre tile of a 3 x 3 tiling of
    the mirrored field)."""
    if boundary == "open":
        return 0, 0
    rows, cols = shape
    if math.isinf(max_distance):
        return rows, cols
    reach = max_distance / dy, max_distance / dx
    pad = tuple(math.ceil(r) + 1 if r < MAX_PADDED_TEXELS else MAX_PADDED_TEXELS for r in reach)
    if (rows + 2 * pad[0]) * (cols + 2 * pad[1]) > MAX_PADDED_TEXELS:
        raise ValueError(
            f"max_distance {max_distance:g} reaches {pad[0]} x {pad[1]} texels beyond the "
            f"edges of a {rows} x {cols} field: too many to pad for boundary={boundary!r} "
            f"(at most {MAX_PADDED_TEXELS} texels in all); a smaller radius, or none"
        )
    return pad


def extend(z, boundary: str, pad: tuple, xp):
    """`z` with its continuation beyond the edges; `pad` texels on each side."""
    if pad == (0, 0):
        return z
    mode = {"wrap": "wrap", "reflect": "reflect"}[boundary]
    # numpy's reflect needs n > 1 texels per repeat; every field is at least 2 x 2.
    return xp.ascontiguousarray(xp.pad(z, ((pad[0], pad[0]), (pad[1], pad[1])), mode=mode))


def placement(shape: tuple, pad: tuple) -> tuple:
    """(row, col, rows, cols): the padded field inside the 3 x 3 tiling of the field,
    whose sweep lines it takes (SweepOptions::placement). The answer then equals
    the centre tile of that tiling's, whatever the padding."""
    if pad == (0, 0):
        return (0, 0, 0, 0)
    rows, cols = shape
    return (rows - pad[0], cols - pad[1], 3 * rows, 3 * cols)


def centre(result: dict, pad: tuple, shape: tuple) -> dict:
    """Cut each output back to the field's own texels."""
    if pad == (0, 0):
        return result
    r, c = pad
    rows, cols = shape
    window = (slice(r, r + rows), slice(c, c + cols))
    out = {}
    for key, value in result.items():
        # Bent normals are (rows, cols, 3); the others (rows, cols) or (D, rows, cols).
        index = (*window, slice(None)) if key == "bent_normals" else (..., *window)
        out[key] = value[index].copy()
    return out

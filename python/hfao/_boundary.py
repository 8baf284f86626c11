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


#: A padded field may hold this many texels, or this many times the field's own,
#: whichever is more; a radius that asks for more is refused.
MAX_PADDED_TEXELS = 2**32
MAX_PADDED_RATIO = 16


def reach(shape: tuple, boundary: str, max_distance: float, dx: float, dy: float):
    """(the radius the sweep uses, texels to pad on each side (rows, cols)).

    A periodic field without a radius is given one: one period, the longer side.
    Then every texel sees the same surroundings and the result is itself periodic
    (it tiles without a seam); without one, the centre of a 3 x 3 tiling, texels
    near an edge would see less of the repeated field than those in the middle.
    Along the axes every occluder farther than a period is a copy of a nearer one,
    which rises more steeply; in other directions the copies beyond are left out
    (each rises at most relief / period).

    The padding is enough for a ray of the radius (plus the texel its last sample
    interpolates from), or, without one (reflect), one copy of the field: the
    centre tile of a 3 x 3 tiling of the mirrored field."""
    rows, cols = shape
    if boundary == "open":
        return max_distance, (0, 0)
    implied = boundary == "wrap" and math.isinf(max_distance)
    if implied:
        max_distance = max(rows * dy, cols * dx)
    if math.isinf(max_distance):
        return max_distance, (rows, cols)
    limit = max(MAX_PADDED_TEXELS, MAX_PADDED_RATIO * rows * cols)
    pad = tuple(min(math.ceil(max_distance / d) + 1, limit) for d in (dy, dx))
    if (rows + 2 * pad[0]) * (cols + 2 * pad[1]) > limit:
        what = (f"boundary='wrap' without max_distance reaches one period ({max_distance:g})"
                if implied else f"max_distance {max_distance:g} reaches")  # fmt: skip
        raise ValueError(
            f"{what}: {pad[0]} x {pad[1]} texels beyond the edges of a {rows} x {cols} "
            f"field, too many to pad for boundary={boundary!r} (at most {limit} texels in "
            "all); pass a smaller max_distance"
        )
    return max_distance, pad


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

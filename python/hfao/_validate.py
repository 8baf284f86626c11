"""Input checks shared by every public function: one place, one wording."""

from __future__ import annotations

import numbers

import numpy as np


def height_field(z, z_scale: float):
    """Return a new C-contiguous float32 copy of `z` times `z_scale`, or raise.

    numpy in, numpy out; a CuPy array is checked and copied on its device.
    """
    if type(z).__module__.split(".")[0] == "cupy":
        import cupy as xp
    else:
        xp = np
    arr = xp.asarray(z)
    if isinstance(z, np.ma.MaskedArray) and arr.dtype.kind in "iuf":
        # Masked cells are nodata (rasterio's read(masked=True) gives such arrays).
        arr = np.ma.masked_array(z, dtype=np.float32).filled(np.nan)
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"height field must be a real numeric array, got dtype {arr.dtype}")
    if arr.ndim != 2:
        raise ValueError(f"height field must be 2-D (rows, cols), got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"height field is empty (shape {arr.shape})")
    if arr.shape[0] < 2 or arr.shape[1] < 2:
        raise ValueError(f"height field must be at least 2x2 texels, got shape {arr.shape}")
    # One float32 copy, scaled in place: no float64 temporaries of a large field.
    with np.errstate(over="ignore", invalid="ignore"):
        out = xp.array(arr, dtype=xp.float32, order="C", copy=True)
        if z_scale != 1.0:
            out *= xp.float32(z_scale)
    if bool(xp.isinf(out).any()):
        if arr.dtype.kind == "f" and bool(xp.isinf(arr).any()):
            raise ValueError("height field contains infinite values (use NaN for nodata)")
        raise ValueError("height field values overflow float32 (undeclared nodata value?)")
    finite = xp.isfinite(out)
    if not bool(finite.any()):
        raise ValueError("height field has no valid cells (all NaN)")
    if float(xp.abs(out[finite]).max()) > 1e30:
        raise ValueError("height field values are implausibly large, > 1e30 (undeclared nodata?)")
    return out


def positive_number(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return value


def cell_size(value) -> tuple[float, float]:
    """(dx, dy) in map units from a number or a pair."""
    if isinstance(value, (tuple, list, np.ndarray)):
        if len(value) != 2:
            raise ValueError(f"cell_size must be a number or a pair (dx, dy), got {value!r}")
        return positive_number(value[0], "cell_size dx"), positive_number(value[1], "cell_size dy")
    size = positive_number(value, "cell_size")
    return size, size


def count(value, name: str, minimum: int = 1, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {value}")
    return int(value)


def angle(value, name: str, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number (radians), got {value!r}")
    value = float(value)
    if not (low <= value <= high):
        raise ValueError(f"{name} must lie in [{low:.6g}, {high:.6g}] radians, got {value!r}")
    return value


def outputs(out, names: tuple, shapes: dict, xp) -> dict:
    """`compute`'s ``out=``: a dict of some of `names` to float32 C-contiguous arrays
    of the shape `shapes` gives each, of module `xp`; {} for None."""
    if out is None:
        return {}
    if not isinstance(out, dict):
        raise TypeError(f"out must be a dict of quantity names to arrays, got {type(out).__name__}")
    checked = {}
    for name, array in out.items():
        if name not in names:
            raise ValueError(f"out[{name!r}]: not a quantity of this call ({', '.join(names)})")
        want = shapes[name]
        module = type(array).__module__.split(".")[0]
        if module != xp.__name__:
            raise TypeError(f"out[{name!r}]: a {module} array for a {xp.__name__} field; "
                            "no silent copies")  # fmt: skip
        if array.dtype != xp.float32 or tuple(array.shape) != want:
            raise ValueError(
                f"out[{name!r}]: needs float32 {want}, got {array.dtype} {tuple(array.shape)}"
            )
        if not array.flags.c_contiguous:
            raise ValueError(f"out[{name!r}]: must be C-contiguous")
        checked[name] = array
    return checked

"""hfao: exact, fast horizon-based lighting of height fields.

Sky-view factor, ambient occlusion, openness, bent normals, horizon angles and sun
shadows from one convex-hull line sweep per azimuth, on the CPU (OpenMP) and on
CUDA GPUs.
"""

from ._backends import cuda_available
from ._xarray import open_dataarray as open  # noqa: F401  (hfao.open; not in __all__: a builtin)
from ._xarray import save
from .api import (
    DEFAULT_NEAR_FIELD,
    EARTH_RADIUS,
    QUANTITIES,
    ambient_occlusion,
    bent_normals,
    compute,
    horizon_angles,
    openness,
    sky_view_factor,
    sun_shadow,
)

__version__ = "0.1.0"

#: Submodules imported on first use (``hfao.io``, ``hfao.preview``, ``hfao.viewer``),
#: so that ``import hfao`` stays light.
_SUBMODULES = ("io", "preview", "viewer")


def __getattr__(name: str):
    if name in _SUBMODULES:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'hfao' has no attribute {name!r}")


__all__ = [
    "DEFAULT_NEAR_FIELD",
    "EARTH_RADIUS",
    "QUANTITIES",
    "ambient_occlusion",
    "bent_normals",
    "compute",
    "cuda_available",
    "horizon_angles",
    "save",
    "openness",
    "sky_view_factor",
    "sun_shadow",
]

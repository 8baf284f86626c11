"""A frame's lighting from hfao: the sky term of the chosen quantity, the sun's
visible fraction and, for bent-normal shading, the bent normals; all from one
`hfao.compute` call on the viewer's backend."""

from __future__ import annotations

import math

from .. import api
from ._controls import ViewState

#: The sky term of each mode: the hfao quantity it shows (shadow: the sun alone).
SKY_QUANTITY = {
    "ao": "ao",
    "svf": "svf",
    "openness": "openness",
    "shadow": None,
    "bent_normals": "ao",
}


def quantities(mode: str) -> tuple:
    sky = SKY_QUANTITY[mode]
    return tuple(q for q in (sky, "shadow", "bent_normals" if mode == "bent_normals" else None) if q)


class Lighter:
    """Computes a frame's lighting for `Terrain.heights` with hfao."""

    def __init__(self, backend: str, cell_size: tuple, z_scale: float):
        self.backend, self.cell_size, self.z_scale = backend, cell_size, z_scale

    def __call__(self, heights, state: ViewState) -> dict:
        """{"sky", "sun"} planes in 0..1, and "bent" (rows, cols, 3) when shown."""
        out = api.compute(
            heights,
            quantities(state.quantity),
            cell_size=self.cell_size,
            z_scale=self.z_scale,
            directions=state.directions,
            backend=self.backend,
            sun_azimuth=math.radians(state.sun_azimuth),
            sun_elevation=math.radians(state.sun_elevation),
            sun_radius=math.radians(state.sun_radius),
        )
        sky = SKY_QUANTITY[state.quantity]
        if sky == "openness":  # pi/4..3pi/4 (a deep valley..a sharp peak) on 0..1
            value = ((out["openness"] - math.pi / 4) / (math.pi / 2)).clip(0.0, 1.0)
        elif sky is None:
            value = out["shadow"]
        else:
            value = out[sky]
        return {"sky": value, "sun": out["shadow"], "bent": out.get("bent_normals")}

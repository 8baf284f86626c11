"""What the viewer's keys and mouse change: pure state, testable without a window.

The world frame is x east, y up, z south (row 0 of the field, north, is at -z).
Angles in the state are degrees, as a user types them; the sun's azimuth is
clockwise from north like hfao's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .. import _validate

#: Shading modes, in the order the `q` key cycles them.
MODES = ("ao", "svf", "openness", "shadow", "bent_normals")
MIN_DIRECTIONS, MAX_DIRECTIONS = 4, 256


@dataclass(frozen=True)
class ViewState:
    """Everything a frame's lighting and drawing depend on besides the heights."""

    quantity: str = "ao"
    directions: int = 64
    sun_azimuth: float = 315.0  # degrees clockwise from north
    sun_elevation: float = 30.0  # degrees
    sun_radius: float = 0.5  # degrees; 0: a hard shadow
    wireframe: bool = False
    animate: bool = False
    paused: bool = False  # animation time stands still
    overlay: bool = True
    quit: bool = False

    def __post_init__(self):
        if self.quantity not in MODES:
            raise ValueError(f"unknown quantity {self.quantity!r}; choose from {', '.join(MODES)}")
        # An integer in range (16.5 got through to the lighting, which refused it there).
        directions = _validate.count(self.directions, "directions", MIN_DIRECTIONS, MAX_DIRECTIONS)
        object.__setattr__(self, "directions", directions)
        # One place for the sun's range: the CLI's and the keys' (the azimuth modulo 360,
        # the elevation 0..90; NaN or inf got through to the lighting).
        azimuth = _validate.finite_number(self.sun_azimuth, "sun azimuth") % 360.0
        object.__setattr__(self, "sun_azimuth", azimuth)
        if not 0.0 <= self.sun_elevation <= 90.0:
            raise ValueError(f"sun elevation must be 0..90 degrees, got {self.sun_elevation}")
        if not 0.0 <= self.sun_radius <= 10.0:
            raise ValueError(f"sun radius must be 0..10 degrees, got {self.sun_radius}")

    def sun_vector(self) -> np.ndarray:
        """Unit vector toward the sun in the world frame (east, up, south)."""
        az, el = math.radians(self.sun_azimuth), math.radians(self.sun_elevation)
        return np.array(
            [math.sin(az) * math.cos(el), math.sin(el), -math.cos(az) * math.cos(el)], np.float32
        )


def _cycle(state: ViewState, step: int) -> ViewState:
    i = (MODES.index(state.quantity) + step) % len(MODES)
    return replace(state, quantity=MODES[i])


def _directions(state: ViewState, factor: float) -> ViewState:
    d = int(round(state.directions * factor))
    return replace(state, directions=min(max(d, MIN_DIRECTIONS), MAX_DIRECTIONS))


def _sun(state: ViewState, d_azimuth: float = 0.0, d_elevation: float = 0.0) -> ViewState:
    el = min(max(state.sun_elevation + d_elevation, 0.0), 90.0)
    return replace(state, sun_azimuth=(state.sun_azimuth + d_azimuth) % 360.0, sun_elevation=el)


#: Key name -> (what it does, the change). Names are the lower-case key labels.
KEYS = {
    "left": ("sun azimuth -15 deg", lambda s: _sun(s, d_azimuth=-15.0)),
    "right": ("sun azimuth +15 deg", lambda s: _sun(s, d_azimuth=15.0)),
    "up": ("sun elevation +5 deg", lambda s: _sun(s, d_elevation=5.0)),
    "down": ("sun elevation -5 deg", lambda s: _sun(s, d_elevation=-5.0)),
    "q": ("next quantity (" + ", ".join(MODES) + ")", lambda s: _cycle(s, 1)),
    **{
        str(i + 1): (f"show {m}", lambda s, m=m: replace(s, quantity=m))
        for i, m in enumerate(MODES)
    },
    "]": ("double the directions", lambda s: _directions(s, 2.0)),
    "[": ("halve the directions", lambda s: _directions(s, 0.5)),
    "w": ("wireframe on/off", lambda s: replace(s, wireframe=not s.wireframe)),
    "a": ("animation on/off", lambda s: replace(s, animate=not s.animate)),
    "space": ("pause or resume the animation", lambda s: replace(s, paused=not s.paused)),
    "h": ("overlay on/off", lambda s: replace(s, overlay=not s.overlay)),
    "escape": ("quit", lambda s: replace(s, quit=True)),
}


def apply_key(state: ViewState, key: str) -> ViewState:
    """The state after pressing `key` (unknown keys change nothing)."""
    entry = KEYS.get(key.lower())
    return entry[1](state) if entry else state


def help_lines() -> list:
    mouse = [
        "left drag: orbit",
        "scroll: zoom",
        "right drag: raise terrain (shift: lower)",
        "r: reset the camera",
    ]
    keys = [f"{k}: {what}" for k, (what, _) in KEYS.items() if len(k) > 1 or not k.isdigit()]
    return [f"1-{len(MODES)}: " + ", ".join(MODES), *keys, *mouse]


@dataclass
class Camera:
    """An orbit camera around the field's centre."""

    yaw: float = 200.0  # degrees clockwise from north, of the eye as seen from the target
    pitch: float = 40.0  # degrees above the horizontal
    distance: float = 2.6  # world units; the field's longer side is 2
    fov: float = 40.0  # vertical, degrees

    MIN_PITCH, MAX_PITCH = 2.0, 89.9
    MIN_DISTANCE, MAX_DISTANCE = 0.2, 20.0

    def __post_init__(self):
        # Within the ranges orbit and zoom keep (distance 0 and fov 0 gave a
        # non-finite matrix or ZeroDivisionError; a pitch beyond 90 turned the view over).
        for name in ("yaw", "pitch", "distance", "fov"):
            setattr(self, name, _validate.finite_number(getattr(self, name), f"camera {name}"))
        if self.distance <= 0:
            raise ValueError(f"camera distance must be positive, got {self.distance!r}")
        if not 0.0 < self.fov < 180.0:
            raise ValueError(f"camera fov must be between 0 and 180 degrees, got {self.fov!r}")
        self.yaw %= 360.0
        self.pitch = min(max(self.pitch, self.MIN_PITCH), self.MAX_PITCH)
        self.distance = min(max(self.distance, self.MIN_DISTANCE), self.MAX_DISTANCE)

    def orbit(self, dx_pixels: float, dy_pixels: float, degrees_per_pixel: float = 0.3) -> None:
        """Non-finite moves are ignored: min(max(nan, ...)) kept NaN for good."""
        d_yaw, d_pitch = dx_pixels * degrees_per_pixel, dy_pixels * degrees_per_pixel
        if math.isfinite(d_yaw):
            self.yaw = (self.yaw + d_yaw) % 360.0
        if math.isfinite(d_pitch):
            self.pitch = min(max(self.pitch + d_pitch, self.MIN_PITCH), self.MAX_PITCH)

    def zoom(self, steps: float) -> None:
        """Closer for positive steps, by 10 % a step (non-finite steps are ignored)."""
        if not math.isfinite(steps):
            return
        d = self.distance * 0.9 ** min(max(steps, -1e3), 1e3)  # 0.9**-1e6 overflowed
        self.distance = min(max(d, self.MIN_DISTANCE), self.MAX_DISTANCE)

    def eye(self) -> np.ndarray:
        yaw, pitch = math.radians(self.yaw), math.radians(self.pitch)
        horizontal = self.distance * math.cos(pitch)
        return np.array(
            [
                horizontal * math.sin(yaw),
                self.distance * math.sin(pitch),
                -horizontal * math.cos(yaw),
            ]
        )

    def view(self) -> np.ndarray:
        """World -> camera (4x4, row-major), looking at the origin, y up."""
        eye = self.eye()
        forward = -eye / np.linalg.norm(eye)
        right = np.cross(forward, [0.0, 1.0, 0.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        m = np.identity(4)
        m[0, :3], m[1, :3], m[2, :3] = right, up, -forward
        m[:3, 3] = -m[:3, :3] @ eye
        return m

    def projection(self, aspect: float) -> np.ndarray:
        aspect = _validate.positive_number(aspect, "aspect")  # width / height
        near, far = 0.01 * self.distance, 10.0 * self.distance + 4.0
        f = 1.0 / math.tan(math.radians(self.fov) / 2.0)
        m = np.zeros((4, 4))
        m[0, 0], m[1, 1] = f / aspect, f
        m[2, 2], m[2, 3] = (far + near) / (near - far), 2.0 * far * near / (near - far)
        m[3, 2] = -1.0
        return m

    def matrix(self, aspect: float) -> np.ndarray:
        """World -> clip space (4x4, row-major)."""
        return self.projection(aspect) @ self.view()

"""Drawing with OpenGL (moderngl): the field as a grid mesh displaced in the vertex
shader from a height texture, shaded per fragment from a light texture (sky, sun,
bent normal) that hfao fills each frame, plus a text overlay.

Everything is drawn into an offscreen framebuffer, which a window then copies to
the screen: the window and headless modes draw the same pixels, and the depth the
brush picks from is always readable.
"""

from __future__ import annotations

import math

import numpy as np

from ._controls import MODES, Camera, ViewState

#: The ao, svf and openness modes' colour: albedo * (SKY_WEIGHT * the quantity +
#: SUN_WEIGHT * direct sun), direct = max(n . sun, 0) * the visible share of the disk.
SKY_WEIGHT = 0.62
SUN_WEIGHT = 0.5

VERTEX_SHADER = """
#version 330
uniform sampler2D heights;
uniform mat4 clip_from_world;
uniform vec2 extent;         // world size east, south
uniform float height_mid;    // height drawn at y = 0 (height units)
uniform float height_scale;  // world units per height unit (with the exaggeration)
in vec2 uv;
out vec2 v_uv;
out float v_valid;
void main() {
    float h = textureLod(heights, uv, 0.0).r;
    v_valid = isnan(h) ? 0.0 : 1.0;  // nodata: the fragment shader cuts a hole
    if (isnan(h)) h = height_mid;
    v_uv = uv;
    vec3 p = vec3((uv.x - 0.5) * extent.x, (h - height_mid) * height_scale,
                  (uv.y - 0.5) * extent.y);
    gl_Position = clip_from_world * vec4(p, 1.0);
}
"""

FRAGMENT_SHADER = """
#version 330
uniform sampler2D heights;
uniform sampler2D sky;       // the mode's hfao quantity
uniform sampler2D sun;       // visible fraction of the sun disk
uniform sampler2D bent;      // bent normal (east, north, up)
uniform vec2 texel;          // one texel in uv
uniform vec2 slope_scale;    // z_scale / (2 * cell size), east and south
uniform vec3 sun_dir;        // toward the sun (east, up, south)
uniform int mode;            // index in MODES
uniform bool wire;
in vec2 v_uv;
in float v_valid;
out vec4 colour;

float height(vec2 d) { return texture(heights, v_uv + d * texel).r; }

void main() {
    if (v_valid < 0.999) discard;
    // The physical normal (true vertical scale, as hfao lit it), from central differences.
    vec3 n = normalize(vec3(-(height(vec2(1, 0)) - height(vec2(-1, 0))) * slope_scale.x, 1.0,
                            -(height(vec2(0, 1)) - height(vec2(0, -1))) * slope_scale.y));
    if (any(isnan(n))) n = vec3(0.0, 1.0, 0.0);
    float sky_light = texture(sky, v_uv).r;
    if (mode == 2)  // openness pi/4..3pi/4 onto 0..1
        sky_light = clamp((sky_light - 0.785398) / 1.570796, 0.0, 1.0);
    sky_light = isnan(sky_light) ? 0.0 : sky_light;
    float sun_seen = texture(sun, v_uv).r;
    sun_seen = isnan(sun_seen) ? 0.0 : sun_seen;
    float direct = max(dot(n, sun_dir), 0.0) * sun_seen;
    vec3 albedo = vec3(0.80, 0.78, 0.72);
    vec3 c;
    if (mode == 3) {            // shadow: the sun alone
        c = albedo * (0.12 + 0.88 * direct);
    } else if (mode == 4) {     // bent normals: sky light from where the sky is seen
        vec3 e_n_u = texture(bent, v_uv).rgb;
        vec3 b = any(isnan(e_n_u)) ? vec3(0.0, 1.0, 0.0) : vec3(e_n_u.x, e_n_u.z, -e_n_u.y);
        vec3 sky_colour = mix(vec3(0.42, 0.36, 0.30), vec3(0.60, 0.72, 0.95), 0.5 + 0.5 * b.y);
        float bent_sun = max(dot(b, sun_dir), 0.0);
        c = albedo * (0.9 * sky_light * sky_colour + vec3(0.55, 0.50, 0.42) * direct
                      + 0.15 * sky_light * bent_sun);
    } else {                    // ao, svf, openness: sky light times the quantity
        c = albedo * (SKY_WEIGHT * sky_light + SUN_WEIGHT * direct);
    }
    if (wire) c = mix(c, vec3(0.1, 0.2, 0.4), 0.6);
    colour = vec4(clamp(c, 0.0, 1.0), 1.0);
}
""".replace("SKY_WEIGHT", repr(float(SKY_WEIGHT))).replace("SUN_WEIGHT", repr(float(SUN_WEIGHT)))

OVERLAY_VERTEX = """
#version 330
uniform vec4 rect;  // x0, y0, x1, y1 in clip space
in vec2 corner;
out vec2 v_uv;
void main() {
    v_uv = vec2(corner.x, 1.0 - corner.y);
    gl_Position = vec4(mix(rect.xy, rect.zw, corner), 0.0, 1.0);
}
"""

OVERLAY_FRAGMENT = """
#version 330
uniform sampler2D text;
in vec2 v_uv;
out vec4 colour;
void main() { colour = texture(text, v_uv); }
"""

BACKGROUND = (0.16, 0.18, 0.22)


def mesh_vertices(rows: int, cols: int, cells: int) -> tuple[int, int]:
    """Vertices down and across the grid mesh of at most `cells` quads a side."""
    step = max(1, -(-max(rows, cols) // cells))
    return max((rows - 1) // step + 1, 2), max((cols - 1) // step + 1, 2)


def grid_mesh(rows: int, cols: int, cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (uv at texel centres) and triangle indices of a grid with at most
    `cells` quads along its longer side."""
    nv, nu = mesh_vertices(rows, cols, cells)
    u = (np.linspace(0, cols - 1, nu) + 0.5) / cols
    v = (np.linspace(0, rows - 1, nv) + 0.5) / rows
    uu, vv = np.meshgrid(u, v)
    vertices = np.stack([uu.ravel(), vv.ravel()], axis=1).astype(np.float32)
    i = np.arange(nv * nu, dtype=np.uint32).reshape(nv, nu)
    a, b, c, d = i[:-1, :-1], i[:-1, 1:], i[1:, :-1], i[1:, 1:]
    triangles = np.stack([a, c, b, b, c, d], axis=-1).astype(np.uint32)
    return vertices, triangles.ravel()


#: Drawing sizes accepted, pixels a side.
SIZE_RANGE = (16, 16384)


def checked_size(size) -> tuple[int, int]:
    """(width, height) as ints, or a ValueError naming what is wrong."""
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError):
        raise ValueError(f"size must be (width, height) in pixels, got {size!r}") from None
    low, high = SIZE_RANGE
    if not (low <= w <= high and low <= h <= high):
        raise ValueError(f"size {w}x{h}: width and height must be {low}..{high} pixels")
    return w, h


#: The textures hfao fills each frame: name -> components (float32 each).
PLANES = {"heights": 1, "sky": 1, "sun": 1, "bent": 3}


class Renderer:
    """The GL objects of one field; `upload` (host arrays) or `upload_from_buffers`
    (pixel buffers filled on the GPU), then `draw`."""

    def __init__(self, ctx, shape: tuple, cell_size: tuple, z_scale: float, heights: tuple,
                 size: tuple, mesh_cells: int = 1024, exaggeration: float = 1.0):  # fmt: skip
        import moderngl

        self.ctx, self.shape, self.size = ctx, shape, size
        rows, cols = shape
        dx, dy = cell_size
        width, depth = cols * dx, rows * dy
        scale = 2.0 / max(width, depth)  # world units per map unit
        self.extent = (width * scale, depth * scale)
        low, high = heights
        self.height_mid = 0.5 * (low + high)
        self.height_scale = scale * z_scale * exaggeration

        self.textures = {}
        for unit, (name, components) in enumerate(PLANES.items()):
            tex = ctx.texture((cols, rows), components, dtype="f4")
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = False
            tex.write(np.zeros((rows, cols, components), np.float32))
            self.textures[name] = (tex, unit)
        self.program = ctx.program(vertex_shader=VERTEX_SHADER, fragment_shader=FRAGMENT_SHADER)
        for name, (_, unit) in self.textures.items():  # samplers are named as the planes
            self.program[name].value = unit
        self.program["extent"].value = self.extent
        self.program["height_mid"].value = self.height_mid
        self.program["height_scale"].value = self.height_scale
        self.program["texel"].value = (1.0 / cols, 1.0 / rows)
        self.program["slope_scale"].value = (z_scale / (2 * dx), z_scale / (2 * dy))
        vertices, triangles = grid_mesh(rows, cols, mesh_cells)
        self.triangles = len(triangles) // 3
        self.mesh_cells = max(mesh_vertices(rows, cols, mesh_cells)) - 1  # quads drawn
        self.mesh = ctx.vertex_array(
            self.program,
            [(ctx.buffer(vertices.tobytes()), "2f", "uv")],
            index_buffer=ctx.buffer(triangles.tobytes()),
            index_element_size=4,
        )
        self.framebuffer = None
        self.resize(size)
        self.overlay = Overlay(ctx)
        self._clip = np.identity(4)
        # Once, untimed: the first draw compiles the shaders for good (on Mesa's
        # llvmpipe the first frame's draw then read 2^32 - 1 ns from its timer query).
        self.draw(Camera(), ViewState(overlay=False))

    def resize(self, size: tuple) -> None:
        """Draw at `size` (width, height) pixels from now on."""
        if self.framebuffer is not None:
            for obj in (self.framebuffer, self.colour, self.depth):
                obj.release()
        self.size = tuple(int(v) for v in size)
        self.colour = self.ctx.texture(self.size, 4)
        self.depth = self.ctx.depth_texture(self.size)
        self.framebuffer = self.ctx.framebuffer(
            color_attachments=[self.colour], depth_attachment=self.depth
        )

    # -- data in --------------------------------------------------------------------

    def plane_shape(self, name: str) -> tuple:
        rows, cols = self.shape
        return (rows, cols) if PLANES[name] == 1 else (rows, cols, PLANES[name])

    def upload(self, planes: dict) -> None:
        """From host (numpy) float32 arrays, some or all of `PLANES`."""
        for name, array in planes.items():
            self.textures[name][0].write(np.ascontiguousarray(array, np.float32))

    def pixel_buffers(self) -> dict:
        """An OpenGL pixel buffer per plane, for CUDA to write into (interop)."""
        rows, cols = self.shape
        return {n: self.ctx.buffer(reserve=rows * cols * 4 * c) for n, c in PLANES.items()}

    def upload_from_buffers(self, buffers: dict) -> None:
        """From pixel buffers already filled on the GPU: no host memory involved."""
        for name, buffer in buffers.items():
            self.textures[name][0].write(buffer)

    # -- drawing --------------------------------------------------------------------

    def draw(self, camera: Camera, state: ViewState, text: str | None = None) -> None:
        import moderngl

        ctx = self.ctx
        self.framebuffer.use()
        ctx.viewport = (0, 0, *self.size)
        ctx.clear(*BACKGROUND, 1.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        self._clip = camera.matrix(self.size[0] / self.size[1])
        self.program["clip_from_world"].write(self._clip.T.astype("f4").tobytes())
        self.program["sun_dir"].value = tuple(state.sun_vector())
        self.program["mode"].value = MODES.index(state.quantity)
        self.program["wire"].value = state.wireframe
        for tex, unit in self.textures.values():
            tex.use(unit)
        ctx.wireframe = state.wireframe
        self.mesh.render(moderngl.TRIANGLES)
        ctx.wireframe = False
        ctx.disable(moderngl.DEPTH_TEST)
        if text:
            self.overlay.draw(text, self.size)

    def screenshot(self) -> np.ndarray:
        """The last frame as RGB, (height, width, 3) uint8, top row first."""
        with self.ctx:  # several viewers may be open: read from ours
            data = self.framebuffer.read(components=3, alignment=1)
        return np.frombuffer(data, np.uint8).reshape(self.size[1], self.size[0], 3)[::-1].copy()

    # -- screen <-> field -------------------------------------------------------------

    def world_point(self, row: float, col: float, height: float) -> np.ndarray:
        rows, cols = self.shape
        u, v = (col + 0.5) / cols, (row + 0.5) / rows
        return np.array([(u - 0.5) * self.extent[0], (height - self.height_mid) * self.height_scale,
                         (v - 0.5) * self.extent[1]])  # fmt: skip

    def project(self, point) -> tuple[float, float]:
        """Pixel (x, y from the top) of a world point in the last frame drawn."""
        clip = self._clip @ np.append(point, 1.0)
        ndc = clip[:3] / clip[3]
        return (ndc[0] + 1) * 0.5 * self.size[0], (1 - ndc[1]) * 0.5 * self.size[1]

    def pick(self, x: float, y: float) -> tuple[float, float] | None:
        """(row, col) of the field under pixel (x, y from the top), or None off it."""
        if not (math.isfinite(x) and math.isfinite(y)):  # int(nan) raised
            return None
        w, h = self.size
        px, py = int(x), h - 1 - int(y)
        if not (0 <= px < w and 0 <= py < h):
            return None
        with self.ctx:
            data = self.framebuffer.read(viewport=(px, py, 1, 1), attachment=-1, dtype="f4")
        depth = np.frombuffer(data, np.float32)[0]
        if depth >= 1.0:
            return None
        ndc = np.array([(px + 0.5) / w * 2 - 1, (py + 0.5) / h * 2 - 1, 2 * depth - 1, 1.0])
        world = np.linalg.inv(self._clip) @ ndc
        world = world[:3] / world[3]
        rows, cols = self.shape
        col = (world[0] / self.extent[0] + 0.5) * cols - 0.5
        row = (world[2] / self.extent[1] + 0.5) * rows - 0.5
        return float(row), float(col)


#: Overlay font sizes (pixels), largest first: the first whose text fits the frame.
OVERLAY_FONTS = (14, 12, 10, 8)
#: Pixels between the overlay and the frame's edges.
OVERLAY_MARGIN = 8


class Overlay:
    """Text in the top-left corner, rasterised by Pillow when it (or the frame size)
    changes; in a smaller font where it would not fit, left out where none fits."""

    def __init__(self, ctx):
        from .. import preview

        self.ctx = ctx
        self.fonts = [preview._font(size) for size in OVERLAY_FONTS]
        self.program = ctx.program(vertex_shader=OVERLAY_VERTEX, fragment_shader=OVERLAY_FRAGMENT)
        corners = np.array([0, 0, 1, 0, 0, 1, 1, 1], np.float32)
        self.quad = ctx.vertex_array(
            self.program, [(ctx.buffer(corners.tobytes()), "2f", "corner")]
        )
        self.texture, self.key = None, None

    def _rasterise(self, text: str, size: tuple) -> None:
        from PIL import Image, ImageDraw

        if self.texture is not None:
            self.texture.release()
        self.texture, self.key = None, (text, tuple(size))
        lines = text.split("\n")
        probe = ImageDraw.Draw(Image.new("RGBA", (1, 1)))
        for font in self.fonts:
            boxes = [probe.textbbox((0, 0), line or " ", font=font) for line in lines]
            line_h = max(b[3] for b in boxes) + 4
            width, height = max(b[2] for b in boxes) + 12, line_h * len(lines) + 8
            # Whole lines within the margins, over at most half the frame's height.
            if width + 2 * OVERLAY_MARGIN <= size[0] and 2 * height <= size[1]:
                break
        else:
            return  # the frame is too small for any: no overlay (lines cut off said nothing)
        image = Image.new("RGBA", (width, height), (0, 0, 0, 150))
        draw = ImageDraw.Draw(image)
        for i, line in enumerate(lines):
            draw.text((6, 4 + i * line_h), line, font=font, fill=(235, 235, 235, 255))
        self.texture = self.ctx.texture(image.size, 4, image.tobytes())

    def draw(self, text: str, size: tuple) -> None:
        import moderngl

        if (text, tuple(size)) != self.key:
            self._rasterise(text, size)
        if self.texture is None:
            return
        w, h = self.texture.size
        x1, y1 = -1 + 2 * (8 + w) / size[0], 1 - 2 * (8 + h) / size[1]
        self.program["rect"].value = (-1 + 16 / size[0], y1, x1, 1 - 16 / size[1])
        self.texture.use(0)
        self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        self.quad.render(moderngl.TRIANGLE_STRIP)
        self.ctx.disable(moderngl.BLEND)

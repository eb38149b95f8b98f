"""Pictures of a detection: the one-picture summary and the paper's stage figures (issue 3).

Everything is drawn headless in numpy: a z-buffered point splatter, discs, lines and a 5x7
bitmap font, written to PNG with ``zlib`` + ``struct`` so identical inputs give identical bytes.
No Open3D rendering is used (``draw_geometries`` hangs without a display, ``OffscreenRenderer``
aborts without Vulkan); only :func:`open_interactive` opens a window, and only on a display.

The picture is the scene seen from the camera: the RGB image when the scene has one, else the
cloud splatted (squares sized by the point spacing, nearest depth wins) and, without colours,
shaded by normals taken from its depth buffer. A cloud without intrinsics is
seen by a virtual 640x480 pinhole camera at the origin looking along +z that frames every
point (moved back along -z when points lie at z <= 0, e.g. an object-centred cloud).

Public functions::

    render_result(result, "summary.png")           # DetectResult -> one PNG
    render_stages(result, "stages/")               # the paper's figures, returns the paths
    render_saved(result.to_dict(), scene, "x.png") # the summary again, from saved JSON
    open_interactive(result.to_dict(), scene)      # an Open3D window, only with a display
"""

from __future__ import annotations

import logging
import os
import struct
import textwrap
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.ndimage import uniform_filter
from scipy.spatial import cKDTree

from .errors import GeoGraspError
from .io import Scene
from .plane import signed_distance
from .result import DetectResult

__all__ = ["render_result", "render_stages", "render_saved", "open_interactive"]

log = logging.getLogger(__name__)

# --------------------------------------------------------------------------- style constants

Color = tuple[int, int, int]
Box = tuple[int, int, int, int]  # x0, y0, x1, y1 (pixels, exclusive ends)

VIRTUAL_SIZE_PX = (640, 480)  # (width, height) of the virtual camera for clouds without intrinsics
FIGURE_SIZE_PX = (640, 480)  # per-object (zoomed) stage figures
ZOOM_MARGIN = 0.25  # fraction of the object's projected size added around it in zoomed figures
FRAME_MARGIN_PX = 16  # the virtual camera keeps every point this far from the border
SAVED_PLANE_BAND_M = 0.01  # render_saved: points this close to the JSON plane are the table

BACKGROUND: Color = (28, 28, 32)  # behind a splatted cloud
CLOUD_GREY: Color = (205, 205, 205)  # an uncoloured cloud, before shading
SHADE_AMBIENT = 0.3  # shading = ambient + (1 - ambient) * |cos(normal, line of sight)|
TABLE_GREEN: Color = (40, 200, 60)
TABLE_ALPHA = 0.45
OBJECT_ALPHA = 0.6
STAGE_ALPHA = 0.8  # figure (c): plane and clusters, nearly opaque
DIM_FACTOR = 0.3  # "not part of this stage": colours scaled by this
FADE_TO_WHITE = 0.55  # zoomed figures: the surroundings are faded by this much towards white
RING_INNER_FRACTION = 0.55  # a completed contact's ring: hollow inside this fraction of the disc radius
TINT_LIGHTEN = 0.35  # zoomed contacts figure: the object colour, lightened by this much towards white
NEUTRAL_FLOOR = 120.0  # zoomed figures: the object is drawn in greys from this level to white
OBJECT_COLORS: tuple[Color, ...] = (  # distinct from the table green and from the contact palette
    (31, 119, 180),
    (148, 103, 189),
    (140, 86, 75),
    (188, 189, 34),
    (174, 199, 232),
    (255, 187, 120),
    (127, 60, 141),
    (196, 156, 148),
    (57, 105, 172),
    (219, 219, 141),
)
THUMB_RED: Color = (235, 30, 30)
SIDE_B_BLUE: Color = (30, 80, 240)
CONTACT_COLORS: tuple[Color, ...] = (THUMB_RED, (255, 0, 255), (255, 230, 0), (0, 230, 230), (255, 140, 0))
CENTROID_YELLOW: Color = (255, 230, 0)
AXIS_MAGENTA: Color = (255, 0, 255)
SLICE_GREEN: Color = (0, 200, 70)
VOXEL_BLACK: Color = (15, 15, 15)
NO_TUPLE_FILL: Color = (255, 255, 255)  # ranking: a thumb candidate without a feasible tuple (outlined)
LINE_WHITE: Color = (255, 255, 255)
OUTLINE: Color = (0, 0, 0)
SILHOUETTE: Color = (70, 70, 70)  # zoomed figures: the object's outline
TEXT_WHITE: Color = (255, 255, 255)
TEXT_GREY: Color = (190, 190, 190)
TEXT_BOX: Color = (16, 16, 16)
TEXT_BOX_ALPHA = 0.82

CONTACT_RADIUS_FRACTION = 1.0 / 80.0  # summary: contact disc radius as a fraction of the picture height
OUTLINE_PX = 2
LINE_WIDTH_PX = 2
FONT_SCALE = 2
LEGEND_OBSTACLE_WEIGHT = 100  # the legend hides a contact or the title less willingly than object pixels
TEXT_PAD_PX = 3
MAX_POINT_PX = 24  # largest splat square
_FAR_PX = 1e6  # pixel coordinates are clipped to +-this before rounding (points near the camera plane)
_SPACING_SAMPLE = 20_000  # points used to estimate a cloud's spacing
SPLAT_PER_SPACING = 1.5  # splat square side / typical neighbour distance (overlap hides sampling gaps)

# --------------------------------------------------------------------------- font

_GLYPH_W, _GLYPH_H = 5, 7
_FONT_ROWS = {
    "0": "01110 10001 10011 10101 11001 10001 01110",
    "1": "00100 01100 00100 00100 00100 00100 01110",
    "2": "01110 10001 00001 00010 00100 01000 11111",
    "3": "11111 00010 00100 00010 00001 10001 01110",
    "4": "00010 00110 01010 10010 11111 00010 00010",
    "5": "11111 10000 11110 00001 00001 10001 01110",
    "6": "00110 01000 10000 11110 10001 10001 01110",
    "7": "11111 00001 00010 00100 01000 01000 01000",
    "8": "01110 10001 10001 01110 10001 10001 01110",
    "9": "01110 10001 10001 01111 00001 00010 01100",
    "A": "01110 10001 10001 11111 10001 10001 10001",
    "B": "11110 10001 10001 11110 10001 10001 11110",
    "C": "01110 10001 10000 10000 10000 10001 01110",
    "D": "11100 10010 10001 10001 10001 10010 11100",
    "E": "11111 10000 10000 11110 10000 10000 11111",
    "F": "11111 10000 10000 11110 10000 10000 10000",
    "G": "01110 10001 10000 10111 10001 10001 01111",
    "H": "10001 10001 10001 11111 10001 10001 10001",
    "I": "01110 00100 00100 00100 00100 00100 01110",
    "J": "00111 00010 00010 00010 00010 10010 01100",
    "K": "10001 10010 10100 11000 10100 10010 10001",
    "L": "10000 10000 10000 10000 10000 10000 11111",
    "M": "10001 11011 10101 10101 10001 10001 10001",
    "N": "10001 10001 11001 10101 10011 10001 10001",
    "O": "01110 10001 10001 10001 10001 10001 01110",
    "P": "11110 10001 10001 11110 10000 10000 10000",
    "Q": "01110 10001 10001 10001 10101 10010 01101",
    "R": "11110 10001 10001 11110 10100 10010 10001",
    "S": "01111 10000 10000 01110 00001 00001 11110",
    "T": "11111 00100 00100 00100 00100 00100 00100",
    "U": "10001 10001 10001 10001 10001 10001 01110",
    "V": "10001 10001 10001 10001 10001 01010 00100",
    "W": "10001 10001 10001 10101 10101 10101 01010",
    "X": "10001 10001 01010 00100 01010 10001 10001",
    "Y": "10001 10001 10001 01010 00100 00100 00100",
    "Z": "11111 00001 00010 00100 01000 10000 11111",
    " ": "00000 00000 00000 00000 00000 00000 00000",
    ".": "00000 00000 00000 00000 00000 01100 01100",
    ",": "00000 00000 00000 00000 01100 00100 01000",
    ":": "00000 01100 01100 00000 01100 01100 00000",
    ";": "00000 01100 01100 00000 01100 00100 01000",
    "-": "00000 00000 00000 11111 00000 00000 00000",
    "+": "00000 00100 00100 11111 00100 00100 00000",
    "=": "00000 00000 11111 00000 11111 00000 00000",
    "/": "00000 00001 00010 00100 01000 10000 00000",
    "(": "00010 00100 01000 01000 01000 00100 00010",
    ")": "01000 00100 00010 00010 00010 00100 01000",
    "[": "01110 01000 01000 01000 01000 01000 01110",
    "]": "01110 00010 00010 00010 00010 00010 01110",
    "#": "01010 01010 11111 01010 11111 01010 01010",
    "%": "11000 11001 00010 00100 01000 10011 00011",
    "_": "00000 00000 00000 00000 00000 00000 11111",
    "<": "00010 00100 01000 10000 01000 00100 00010",
    ">": "01000 00100 00010 00001 00010 00100 01000",
    "?": "01110 10001 00001 00010 00100 00000 00100",
    "!": "00100 00100 00100 00100 00100 00000 00100",
    "'": "01100 00100 01000 00000 00000 00000 00000",
    '"': "01010 01010 01010 00000 00000 00000 00000",
    "*": "00000 00100 10101 01110 10101 00100 00000",
}
_FONT = {
    ch: np.array([[c == "1" for c in row] for row in rows.split()], dtype=bool) for ch, rows in _FONT_ROWS.items()
}


def _text_mask(text: str, scale: int = FONT_SCALE) -> np.ndarray:
    """(7 s, 6 s len - s) bool bitmap of ``text`` (upper-cased; unknown characters become '?')."""
    gap = np.zeros((_GLYPH_H, 1), dtype=bool)
    glyphs = []
    for ch in text.upper():
        glyphs += [_FONT.get(ch, _FONT["?"]), gap]
    bitmap = np.concatenate(glyphs[:-1], axis=1) if glyphs else np.zeros((_GLYPH_H, 0), dtype=bool)
    return np.kron(bitmap, np.ones((scale, scale), dtype=bool))


_LEGEND_ROW_PX = _GLYPH_H * FONT_SCALE + 6
_LEGEND_SWATCH_PX = _GLYPH_H * FONT_SCALE + 4


def _text_size(text: str, scale: int = FONT_SCALE) -> tuple[int, int]:
    """(width, height) in pixels of ``text`` in its background box."""
    return (
        max(len(text) * (_GLYPH_W + 1) * scale - scale, 0) + 2 * TEXT_PAD_PX,
        _GLYPH_H * scale + 2 * TEXT_PAD_PX,
    )


# --------------------------------------------------------------------------- PNG


def _png_bytes(rgb: np.ndarray) -> bytes:
    """Encode an (H, W, 3) uint8 image as an 8-bit RGB PNG (filter 0, zlib level 6: deterministic)."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    height, width = rgb.shape[:2]
    rows = np.concatenate([np.zeros((height, 1), dtype=np.uint8), rgb.reshape(height, width * 3)], axis=1)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
        + chunk(b"IEND", b"")
    )


def _write_png(path: str | Path, rgb: np.ndarray) -> Path:
    from .output import write_atomic

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, _png_bytes(rgb))
    log.debug("wrote %s (%dx%d)", path, rgb.shape[1], rgb.shape[0])
    return path


# --------------------------------------------------------------------------- cameras


@dataclass(frozen=True)
class _View:
    """A pinhole camera: the scene point p is seen at ``p + (0, 0, z_offset)`` in its frame."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    z_offset: float = 0.0

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) scene points (m) to (N, 2) pixel coordinates (u, v) and (N,) depth; NaN behind."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        z = points[:, 2] + self.z_offset
        with np.errstate(divide="ignore", invalid="ignore"):
            ok = z > 1e-9
            u = np.where(ok, self.fx * points[:, 0] / z + self.cx, np.nan)
            v = np.where(ok, self.fy * points[:, 1] / z + self.cy, np.nan)
        return np.stack([u, v], axis=1), np.where(ok, z, np.nan)

    def zoomed(self, uv_min: np.ndarray, uv_max: np.ndarray, size: tuple[int, int]) -> "_View":
        """The same camera, scaled and shifted so that the pixel box ``uv_min..uv_max`` fills ``size``."""
        width, height = size
        span = np.maximum(np.asarray(uv_max, float) - np.asarray(uv_min, float), 1.0) * (1.0 + 2.0 * ZOOM_MARGIN)
        scale = float(min(width / span[0], height / span[1]))
        centre = (np.asarray(uv_min, float) + np.asarray(uv_max, float)) / 2.0
        return _View(
            width=width,
            height=height,
            fx=self.fx * scale,
            fy=self.fy * scale,
            cx=(self.cx - centre[0]) * scale + (width - 1) / 2.0,
            cy=(self.cy - centre[1]) * scale + (height - 1) / 2.0,
            z_offset=self.z_offset,
        )

    def pixel_in(self, parent: "_View") -> tuple[np.ndarray, np.ndarray]:
        """For each pixel of this (zoomed) view, the (H, W) column and row of ``parent`` it shows."""
        sx, sy = self.fx / parent.fx, self.fy / parent.fy
        u = (np.arange(self.width) - self.cx) / sx + parent.cx
        v = (np.arange(self.height) - self.cy) / sy + parent.cy
        return np.meshgrid(np.rint(u).astype(np.int64), np.rint(v).astype(np.int64))


def _virtual_view(points: np.ndarray) -> _View:
    """A 640x480 camera at the origin looking along +z that frames every (N, 3) point.

    When points lie at or near z <= 0 the camera is moved back along -z until the nearest point
    is one object extent (at least 0.1 m) in front of it.
    """
    width, height = VIRTUAL_SIZE_PX
    if points.shape[0] == 0:
        return _View(width, height, 500.0, 500.0, (width - 1) / 2.0, (height - 1) / 2.0)
    extent = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    z_min = float(points[:, 2].min())
    near = max(extent, 0.1)
    z_offset = 0.0 if z_min > 0.01 * near else near - z_min
    z = points[:, 2] + z_offset
    ratios = points[:, :2] / z[:, None]
    lo, hi = ratios.min(axis=0), ratios.max(axis=0)
    span = np.maximum(hi - lo, 1e-9)
    focal = float(min((width - 2 * FRAME_MARGIN_PX) / span[0], (height - 2 * FRAME_MARGIN_PX) / span[1]))
    mid = (lo + hi) / 2.0
    return _View(
        width=width,
        height=height,
        fx=focal,
        fy=focal,
        cx=(width - 1) / 2.0 - focal * mid[0],
        cy=(height - 1) / 2.0 - focal * mid[1],
        z_offset=z_offset,
    )


def _scene_view(scene: Scene) -> _View:
    intr = scene.intrinsics
    if intr is None:
        return _virtual_view(scene.points)
    return _View(intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy)


def _spacing_m(points: np.ndarray) -> float:
    """Typical distance (m) between neighbouring (N, 3) points: the median distance to the 4th
    nearest neighbour (the grid step of a scan; about the mean spacing of a randomly sampled
    surface, whose nearest neighbours are much closer). Estimated on a fixed-seed subsample."""
    n = points.shape[0]
    if n < 5:
        return 0.0
    rng = np.random.default_rng(0)
    sample = points if n <= _SPACING_SAMPLE else points[np.sort(rng.choice(n, _SPACING_SAMPLE, replace=False))]
    queries = sample[:: max(1, sample.shape[0] // 2_000)]
    dist, _ = cKDTree(sample).query(queries, k=5)
    return float(np.median(dist[:, -1])) * np.sqrt(sample.shape[0] / n)  # a surface: spacing ~ 1 / sqrt(density)


def _splat_sizes(points: np.ndarray, view: _View) -> np.ndarray:
    """(N,) splat square side (px) of each point: its neighbour spacing seen at its depth."""
    _, depth = view.project(points)
    spacing_px = _spacing_m(points) * view.fx / np.where(np.isfinite(depth), depth, np.inf)
    return np.clip(np.ceil(SPLAT_PER_SPACING * spacing_px), 1, MAX_POINT_PX).astype(np.int64)


# --------------------------------------------------------------------------- splatting


def _square(k: int) -> np.ndarray:
    """(k*k, 2) pixel offsets of a k x k square around its centre pixel."""
    r = np.arange(k) - k // 2
    du, dv = np.meshgrid(r, r)
    return np.stack([du.ravel(), dv.ravel()], axis=1)


def _disc(radius: float, inner: float = -1.0) -> np.ndarray:
    """(K, 2) pixel offsets with ``inner < distance <= radius`` (a disc, or a ring with ``inner``)."""
    r = int(np.ceil(radius))
    du, dv = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1))
    d = np.hypot(du, dv)
    keep = (d <= radius + 0.25) & (d > inner + 0.25)
    return np.stack([du[keep], dv[keep]], axis=1)


@dataclass(frozen=True)
class _Marks:
    """A batch of marks with one footprint: (N, 2) pixel centres, (N,) depths, (N, 3) colours."""

    uv: np.ndarray
    depth: np.ndarray
    colors: np.ndarray
    footprint: np.ndarray


def _marks(uv, depth, colors, footprint) -> _Marks:
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    depth = np.broadcast_to(np.asarray(depth, dtype=np.float64), (uv.shape[0],))
    colors = np.broadcast_to(np.asarray(colors, dtype=np.float64).reshape(-1, 3), (uv.shape[0], 3))
    ok = np.isfinite(uv).all(axis=1) & np.isfinite(depth)
    return _Marks(uv[ok], depth[ok], colors[ok], footprint)


def _resolve(batches: list[_Marks], width: int, height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Z-buffer the marks' footprints: per covered pixel, the nearest mark wins (ties: first given).

    Returns
    -------
    pixels : (P,) int64
        Flat pixel indices ``v * width + u``, each once.
    winner : (P,) int64
        Index of the winning mark, counted over the batches in order.
    depth : (P,) float64
    """
    flats, owners, depths = [], [], []
    start = 0
    for batch in batches:
        n = batch.uv.shape[0]
        centre = np.rint(np.clip(batch.uv, -_FAR_PX, _FAR_PX)).astype(np.int64)
        u = (centre[:, 0, None] + batch.footprint[None, :, 0]).ravel()
        v = (centre[:, 1, None] + batch.footprint[None, :, 1]).ravel()
        owner = np.repeat(np.arange(start, start + n), batch.footprint.shape[0])
        inside = (u >= 0) & (u < width) & (v >= 0) & (v < height)
        flats.append(v[inside] * width + u[inside])
        owners.append(owner[inside])
        depths.append(np.repeat(batch.depth, batch.footprint.shape[0])[inside])
        start += n
    if not flats:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, np.zeros(0)
    flat, owner, depth = np.concatenate(flats), np.concatenate(owners), np.concatenate(depths)
    zbuf = np.full(width * height, np.inf)
    np.minimum.at(zbuf, flat, depth)  # nearest depth per pixel (order-independent: deterministic)
    nearest = depth <= zbuf[flat]
    none = np.iinfo(np.int64).max
    first = np.full(width * height, none, dtype=np.int64)
    np.minimum.at(first, flat[nearest], owner[nearest])  # ties: the first mark given
    pixels = np.flatnonzero(first != none)
    return pixels, first[pixels], zbuf[pixels]


class _Canvas:
    """An (H, W, 3) float picture being drawn, with a depth buffer for the cloud layer."""

    def __init__(self, view: _View, background: Color | np.ndarray = BACKGROUND):
        self.view = view
        shape = (view.height, view.width, 3)
        bg = np.asarray(background, dtype=np.float64)
        self.rgb = np.broadcast_to(bg, shape).astype(np.float64) if bg.ndim <= 1 else bg.astype(np.float64).copy()
        self.zbuf = np.full(view.height * view.width, np.inf)

    @property
    def flat_rgb(self) -> np.ndarray:
        return self.rgb.reshape(-1, 3)

    def cloud(self, points: np.ndarray, colors, size_px: int | np.ndarray) -> np.ndarray:
        """Splat (N, 3) points as squares of ``size_px`` (one, or (N,) per point), depth-tested
        against earlier clouds; returns the (H*W,) owner map of this call (index of the point
        seen at each pixel, -1 for none)."""
        uv, depth = self.view.project(points)
        sizes = np.broadcast_to(np.asarray(size_px, dtype=np.int64), (points.shape[0],))
        finite = np.isfinite(uv).all(axis=1) & np.isfinite(depth)
        groups = [np.flatnonzero(finite & (sizes == k)) for k in np.unique(sizes[finite])]
        batches = [_marks(uv[g], depth[g], np.zeros(3), _square(int(sizes[g[0]]))) for g in groups]
        flat, winner, z = _resolve(batches, self.view.width, self.view.height)
        kept = np.concatenate(groups) if groups else np.zeros(0, dtype=np.int64)
        nearer = z < self.zbuf[flat]
        flat, winner, z = flat[nearer], winner[nearer], z[nearer]
        self.zbuf[flat] = z
        colors = np.broadcast_to(np.asarray(colors, dtype=np.float64).reshape(-1, 3), (points.shape[0], 3))
        self.flat_rgb[flat] = colors[kept[winner]]
        owner = np.full(self.view.width * self.view.height, -1, dtype=np.int64)
        owner[flat] = kept[winner]
        return owner

    def shade(self, points: np.ndarray, owner: np.ndarray, size_px: int) -> None:
        """Shade the pixels of ``owner`` (the splat of ``points``) by the points' normals."""
        factor = _depth_shading(points, self.view, size_px)
        seen = owner >= 0
        self.flat_rgb[seen] *= factor[seen, None]

    def outline(self, mask: np.ndarray, color: Color) -> None:
        """Darken the border pixels of the (H*W,) region ``mask`` (its silhouette)."""
        m = np.pad(mask.reshape(self.view.height, self.view.width), 1)
        inner = m[1:-1, 1:-1] & m[:-2, 1:-1] & m[2:, 1:-1] & m[1:-1, :-2] & m[1:-1, 2:]
        self.rgb[m[1:-1, 1:-1] & ~inner] = color

    def marks(self, batches: list[_Marks]) -> None:
        """Paint marks over everything drawn so far; among them the nearest wins."""
        flat, winner, _ = _resolve(batches, self.view.width, self.view.height)
        colors = np.concatenate([b.colors for b in batches]) if batches else np.zeros((0, 3))
        self.flat_rgb[flat] = colors[winner]

    def discs(self, uv, depth, colors, radius: float, outline: Color | None = OUTLINE) -> None:
        batches = [_marks(uv, depth, colors, _disc(radius))]
        if outline is not None:
            batches.append(_marks(uv, depth, outline, _disc(radius + OUTLINE_PX, inner=radius)))
        self.marks(batches)

    def rings(self, uv, depth, colors, radius: float, outline: Color | None = OUTLINE) -> None:
        """Hollow discs: a ring of ``colors`` with a dark edge inside and out."""
        inner = RING_INNER_FRACTION * radius
        batches = [_marks(uv, depth, colors, _disc(radius, inner=inner))]
        if outline is not None:
            batches.append(_marks(uv, depth, outline, _disc(radius + OUTLINE_PX, inner=radius)))
            batches.append(_marks(uv, depth, outline, _disc(inner, inner=inner - OUTLINE_PX)))
        self.marks(batches)

    def squares(self, uv, depth, colors, size_px: int) -> None:
        self.marks([_marks(uv, depth, colors, _square(size_px))])

    def segments(
        self, starts, ends, color: Color, width: float = LINE_WIDTH_PX, outline: Color | None = OUTLINE
    ) -> None:
        """Draw (M, 2) -> (M, 2) pixel segments as thick lines (with a dark outline)."""
        starts = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
        ends = np.asarray(ends, dtype=np.float64).reshape(-1, 2)
        ok = np.isfinite(starts).all(axis=1) & np.isfinite(ends).all(axis=1)
        starts, ends = starts[ok], ends[ok]
        if starts.shape[0] == 0:
            return
        length = np.linalg.norm(ends - starts, axis=1)
        n = np.maximum(np.ceil(2.0 * length), 1).astype(np.int64)
        seg = np.repeat(np.arange(starts.shape[0]), n + 1)
        t = np.concatenate([np.linspace(0.0, 1.0, k + 1) for k in n])
        samples = starts[seg] + (ends - starts)[seg] * t[:, None]
        batches = [_marks(samples, 0.0, color, _disc(width / 2.0))]
        if outline is not None:
            batches.append(_marks(samples, 0.0, outline, _disc(width / 2.0 + 1.0, inner=width / 2.0)))
        self.marks(batches)

    def arrow(self, start, end, color: Color, head_px: float = 9.0) -> None:
        start, end = np.asarray(start, float), np.asarray(end, float)
        d = end - start
        n = np.linalg.norm(d)
        if not np.isfinite(n) or n < 1e-6:
            return
        d /= n
        side = np.array([-d[1], d[0]])
        head = min(head_px, 0.4 * n)
        tips = [end - head * d + 0.6 * head * side, end - head * d - 0.6 * head * side]
        self.segments([start, end, end], [end, tips[0], tips[1]], color)

    def text(self, x: float, y: float, text: str, color: Color = TEXT_WHITE, border: Color | None = None) -> Box:
        """Write ``text`` in a dark box whose top-left is (x, y), kept inside the picture, with a
        one-pixel ``border`` if given. Returns the box."""
        w, h = _text_size(text)
        x0 = int(np.clip(round(x), 0, max(self.view.width - w, 0)))
        y0 = int(np.clip(round(y), 0, max(self.view.height - h, 0)))
        x1, y1 = min(x0 + w, self.view.width), min(y0 + h, self.view.height)
        region = self.rgb[y0:y1, x0:x1]
        region[:] = region * (1.0 - TEXT_BOX_ALPHA) + np.asarray(TEXT_BOX, float) * TEXT_BOX_ALPHA
        if border is not None:
            region[0, :] = region[-1, :] = region[:, 0] = region[:, -1] = border
        mask = _text_mask(text)
        mh = min(mask.shape[0], y1 - y0 - TEXT_PAD_PX)
        mw = min(mask.shape[1], x1 - x0 - TEXT_PAD_PX)
        if mh > 0 and mw > 0:
            self.rgb[y0 + TEXT_PAD_PX : y0 + TEXT_PAD_PX + mh, x0 + TEXT_PAD_PX : x0 + TEXT_PAD_PX + mw][
                mask[:mh, :mw]
            ] = color
        return x0, y0, x1, y1

    def lines_of_text(self, x: float, y: float, lines: list[str], color: Color = TEXT_WHITE, max_lines: int = 3) -> int:
        """Write lines top-down from (x, y), each wrapped to the picture's width (at most
        ``max_lines`` rows each); returns the y below the last."""
        for line in lines:
            for row in _wrap(line, self.view.width - int(x) - 4, max_lines):
                y = self.text(x, y, row, color)[3]
        return y

    def legend_box(self, entries: list[tuple[str, Color, str]], corner: str = "bl") -> Box:
        """Where :meth:`legend` draws these entries."""
        width = max(_text_size(label)[0] for label, _, _ in entries) + _LEGEND_SWATCH_PX + 2 * TEXT_PAD_PX
        height = _LEGEND_ROW_PX * len(entries) + 2 * TEXT_PAD_PX
        x0 = 4 if corner in ("bl", "tl") else self.view.width - width - 4
        y0 = self.view.height - height - 4 if corner in ("bl", "br") else 4
        x0, y0 = max(x0, 0), max(y0, 0)
        return x0, y0, x0 + width, y0 + height

    def legend(self, entries: list[tuple[str, Color, str]], corner: str = "bl") -> None:
        """A box of (label, colour, kind) rows, kind "disc", "ring", "square", "line" or "none", in a corner."""
        if not entries:
            return
        x0, y0, x1, y1 = self.legend_box(entries, corner)
        width, height = x1 - x0, y1 - y0
        row_h, swatch = _LEGEND_ROW_PX, _LEGEND_SWATCH_PX
        region = self.rgb[y0 : y0 + height, x0 : x0 + width]
        region[:] = region * (1.0 - TEXT_BOX_ALPHA) + np.asarray(TEXT_BOX, float) * TEXT_BOX_ALPHA
        for row, (label, color, kind) in enumerate(entries):
            cy = y0 + TEXT_PAD_PX + row * row_h + row_h / 2.0
            cx = x0 + TEXT_PAD_PX + swatch / 2.0
            if kind == "none":
                pass
            elif kind == "line":
                self.segments([[cx - swatch / 2 + 2, cy]], [[cx + swatch / 2 - 2, cy]], color)
            elif kind == "square":
                self.squares([[cx, cy]], 0.0, color, int(swatch * 0.6))
            elif kind == "ring":
                self.rings([[cx, cy]], 0.0, color, swatch * 0.3)
            else:
                self.discs([[cx, cy]], 0.0, color, swatch * 0.3)
            mask = _text_mask(label)
            ty, tx = int(cy - mask.shape[0] / 2), int(x0 + TEXT_PAD_PX + swatch + 2)
            target = self.rgb[ty : ty + mask.shape[0], tx : tx + mask.shape[1]]
            target[mask[: target.shape[0], : target.shape[1]]] = TEXT_WHITE

    def colorbar(
        self, x0: int, y0: int, width: int, height: int, dark: Color, light: Color, labels: tuple[str, str]
    ) -> None:
        """A horizontal ramp from ``light`` (left, labels[0]) to ``dark`` (right, labels[1])."""
        t = np.linspace(0.0, 1.0, width)[None, :, None]
        ramp = np.asarray(light, float) * (1 - t) + np.asarray(dark, float) * t
        box_w = width + 2 * TEXT_PAD_PX
        y_text = y0 + height + 2
        self.rgb[y0 - 1 : y0 + height + 1, x0 - 1 : x0 + width + 1] = OUTLINE
        self.rgb[y0 : y0 + height, x0 : x0 + width] = ramp
        self.text(x0 - TEXT_PAD_PX, y_text, labels[0])
        tw = _text_size(labels[1])[0]
        self.text(x0 + box_w - tw - TEXT_PAD_PX, y_text, labels[1])

    def to_uint8(self) -> np.ndarray:
        return np.clip(np.rint(self.rgb), 0, 255).astype(np.uint8)


def _depth_shading(points: np.ndarray, view: _View, size_px: int) -> np.ndarray:
    """(H*W,) shading factor of the (N, 3) points splatted with ``size_px`` squares in ``view``.

    Normals come from a depth buffer at 1 / ``size_px`` of the resolution, where the points are
    about one per pixel (so the flat splat squares do not show), smoothed over 3 x 3 pixels and
    differentiated over neighbouring pixels; Lambert shading with the light at the camera,
    upsampled back to the view. 1.0 where no normal can be estimated.
    """
    k = max(1, int(size_px))
    low = _View(
        width=-(-view.width // k),
        height=-(-view.height // k),
        fx=view.fx / k,
        fy=view.fy / k,
        cx=(view.cx + 0.5) / k - 0.5,
        cy=(view.cy + 0.5) / k - 0.5,
        z_offset=view.z_offset,
    )
    uv, depth = low.project(points)
    flat, _, z = _resolve([_marks(uv, depth, np.zeros(3), _square(1))], low.width, low.height)
    zbuf = np.full(low.width * low.height, np.nan)
    zbuf[flat] = z
    zbuf = zbuf.reshape(low.height, low.width)
    valid = np.isfinite(zbuf)
    den = uniform_filter(valid.astype(np.float64), 3, mode="constant")
    with np.errstate(invalid="ignore", divide="ignore"):
        smooth = uniform_filter(np.where(valid, zbuf, 0.0), 3, mode="constant") / den
    z = np.where(den > 0, smooth, np.nan)  # also fills one-pixel holes
    u, v = np.meshgrid(np.arange(low.width, dtype=np.float64), np.arange(low.height, dtype=np.float64))
    xyz = np.stack([(u - low.cx) * z / low.fx, (v - low.cy) * z / low.fy, z], axis=2)
    du = _difference(xyz, axis=1)
    dv = _difference(xyz, axis=0)
    normal = np.cross(du, dv)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.abs((normal * xyz).sum(axis=2)) / (np.linalg.norm(normal, axis=2) * np.linalg.norm(xyz, axis=2))
    factor = SHADE_AMBIENT + (1.0 - SHADE_AMBIENT) * cos
    factor = np.where(np.isfinite(factor), factor, 1.0)
    rows = np.minimum(np.arange(view.height) // k, low.height - 1)
    cols = np.minimum(np.arange(view.width) // k, low.width - 1)
    return factor[np.ix_(rows, cols)].reshape(-1)


def _difference(xyz: np.ndarray, axis: int) -> np.ndarray:
    """Central difference of an (H, W, 3) grid along ``axis``; one-sided where a neighbour is NaN."""
    nan = np.full_like(np.take(xyz, [0], axis=axis), np.nan)
    ahead = np.concatenate([np.take(xyz, np.arange(1, xyz.shape[axis]), axis=axis), nan], axis=axis)
    behind = np.concatenate([nan, np.take(xyz, np.arange(xyz.shape[axis] - 1), axis=axis)], axis=axis)
    central = (ahead - behind) / 2.0
    forward, backward = ahead - xyz, xyz - behind
    out = np.where(np.isfinite(central), central, forward)
    return np.where(np.isfinite(out), out, backward)


# --------------------------------------------------------------------------- the scene layer


@dataclass(frozen=True, eq=False)
class _ScenePicture:
    """The scene as the camera sees it, before any overlay.

    ``rgb`` (H, W, 3) float is the base picture (the RGB image when ``from_image``); ``owner``
    (H*W,) the scene point seen at each pixel (-1 for none); ``shading`` (H*W,) the shading
    factor of an uncoloured cloud (1 elsewhere), so that tints are shaded alike; ``size_px`` the
    splat size of the points.
    """

    view: _View
    rgb: np.ndarray
    owner: np.ndarray
    shading: np.ndarray
    size_px: int
    from_image: bool = False


def _scene_picture(scene: Scene) -> _ScenePicture:
    view = _scene_view(scene)
    n_pix = view.width * view.height
    points = scene.points
    organised = (
        scene.intrinsics is not None
        and scene.pixels is not None
        and scene.pixels.shape[0] == points.shape[0]
        and (scene.pixels.size == 0 or int(scene.pixels.max()) < n_pix)
    )
    has_image = organised and scene.image is not None and scene.image.shape[:2] == (view.height, view.width)
    if has_image:
        owner = np.full(n_pix, -1, dtype=np.int64)
        owner[scene.pixels] = np.arange(points.shape[0])
        return _ScenePicture(view, scene.image[:, :, :3].astype(np.float64), owner, np.ones(n_pix), 1, from_image=True)
    colors = _point_colors(scene)
    canvas = _Canvas(view)
    if organised:
        size_px = 1
        owner = np.full(n_pix, -1, dtype=np.int64)
        _, depth = view.project(points)
        owner[scene.pixels] = np.arange(points.shape[0])
        canvas.zbuf[scene.pixels] = np.where(np.isfinite(depth), depth, np.inf)
        seen = owner >= 0
        canvas.flat_rgb[seen] = colors[owner[seen]] if colors is not None else CLOUD_GREY
    else:
        sizes = _splat_sizes(points, view)
        owner = canvas.cloud(points, colors if colors is not None else CLOUD_GREY, sizes)
        size_px = int(np.median(sizes)) if sizes.size else 1
    shading = np.ones(n_pix)
    if colors is None:
        factor = _depth_shading(points, view, size_px)
        shading = np.where(owner >= 0, factor, 1.0)
        canvas.flat_rgb[:] *= shading[:, None]
    return _ScenePicture(view, canvas.rgb, owner, shading, size_px)


def _point_colors(scene: Scene) -> np.ndarray | None:
    """The scene's (N, 3) point colours, or None when it has none or all are one colour (e.g. the
    zeros of a PCD whose rgb field is unset): such a cloud is shaded instead."""
    colors = scene.colors
    if colors is None or colors.shape[0] != scene.points.shape[0] or colors.size == 0:
        return None
    return None if np.all(colors == colors[0]) else colors


def _tinted(
    picture: _ScenePicture, point_colors: np.ndarray, alpha: np.ndarray, dim: np.ndarray | None = None
) -> np.ndarray:
    """The base picture with each pixel's point tinted: ``point_colors`` (N, 3) and ``alpha`` (N,) in
    [0, 1] per scene point, then scaled by ``dim`` (N,) when given. Pixels showing no point are kept."""
    rgb = picture.rgb.reshape(-1, 3).copy()
    seen = np.flatnonzero(picture.owner >= 0)
    idx = picture.owner[seen]
    a = alpha[idx][:, None]
    tint = point_colors[idx] * picture.shading[seen, None]
    rgb[seen] = rgb[seen] * (1.0 - a) + tint * a
    if dim is not None:
        rgb[seen] *= dim[idx][:, None]
    return rgb.reshape(picture.rgb.shape)


# --------------------------------------------------------------------------- the summary


@dataclass(frozen=True, eq=False)
class _ObjectMarks:
    """What the summary shows of one object: scene point indices, the best grasp's contacts (K, 3)
    (thumb first) and normalised score (None without a grasp)."""

    id: int
    indices: np.ndarray
    centroid: np.ndarray
    status: str
    score: float | None
    contacts: np.ndarray
    collides: bool = False  # the best grasp was kept although marked collision_free: false
    observed: np.ndarray | None = None  # (K,) bool per contact; False: completed on the unseen side (a ring)


@dataclass(frozen=True, eq=False)
class _Summary:
    plane_indices: np.ndarray
    objects: tuple[_ObjectMarks, ...]
    finger_names: tuple[str, ...]
    gripper_name: str


def _object_color(object_id: int) -> np.ndarray:
    return np.asarray(OBJECT_COLORS[object_id % len(OBJECT_COLORS)], dtype=np.float64)


def _contact_color(k: int) -> Color:
    return CONTACT_COLORS[k % len(CONTACT_COLORS)]


def _summary_from_result(result: DetectResult) -> _Summary:
    objects = []
    for o in result.objects:
        best = o.grasps[0] if o.grasps else None
        contacts = np.array([c.position for c in best.contacts], dtype=np.float64) if best else np.zeros((0, 3))
        observed = np.array([c.observed for c in best.contacts], dtype=bool) if best else None
        indices = o.indices if o.indices is not None else np.zeros(0, dtype=np.int64)
        objects.append(
            _ObjectMarks(o.id, np.asarray(indices, dtype=np.int64), np.asarray(o.centroid, float), o.status,
                         best.score_normalized if best else None, contacts,
                         collides=best is not None and getattr(best, "collision_free", True) is False,
                         observed=observed)
        )
    plane = result.plane_inliers if result.plane_inliers is not None else np.zeros(0, dtype=np.int64)
    return _Summary(np.asarray(plane, dtype=np.int64), tuple(objects), _finger_names(result.gripper),
                    str((result.gripper or {}).get("name", "")))


def _finger_names(gripper: dict | None) -> tuple[str, ...]:
    names = (gripper or {}).get("fingers") or []
    return tuple(str(n) for n in names)


def _box_mask(points: np.ndarray, box: dict | None) -> np.ndarray:
    """The band-pass box of saved params (all points when absent or when the cloud is not camera-frame)."""
    keys = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")
    if not box or not all(k in box for k in keys) or np.mean(points[:, 2] <= 0) > 0.05:
        return np.ones(points.shape[0], dtype=bool)
    p = points
    return (
        (p[:, 0] >= box["x_min"]) & (p[:, 0] <= box["x_max"])
        & (p[:, 1] >= box["y_min"]) & (p[:, 1] <= box["y_max"])
        & (p[:, 2] >= box["z_min"]) & (p[:, 2] <= box["z_max"])
    )


def _summary_from_dict(result_dict: dict[str, Any], scene: Scene) -> _Summary:
    """Rebuild the summary's labels from saved JSON: table = within 1 cm of the plane; each point
    above it goes to the nearest object centroid whose ``extent_m / 2`` reaches it."""
    points = scene.points
    in_box = _box_mask(points, (result_dict.get("params") or {}).get("filter"))
    plane = result_dict.get("plane")
    if plane and plane.get("coefficients") is not None:
        height = signed_distance(points, np.asarray(plane["coefficients"], dtype=np.float64))
        on_plane = in_box & (np.abs(height) <= SAVED_PLANE_BAND_M)
        above = in_box & (height > SAVED_PLANE_BAND_M)
    else:
        on_plane = np.zeros(points.shape[0], dtype=bool)
        above = in_box
    objs = list(result_dict.get("objects") or [])
    label = np.full(points.shape[0], -1, dtype=np.int64)
    if objs:
        centroids = np.array([o["centroid"] for o in objs], dtype=np.float64).reshape(-1, 3)
        half = np.array([o.get("extent_m", 0.0) for o in objs], dtype=np.float64) / 2.0
        cand = np.flatnonzero(above)
        k = min(len(objs), 4)
        dist, near = cKDTree(centroids).query(points[cand], k=k)
        dist, near = dist.reshape(cand.size, k), near.reshape(cand.size, k)
        ok = dist <= half[near]
        first = np.argmax(ok, axis=1)
        hit = ok[np.arange(cand.size), first]
        label[cand[hit]] = near[np.arange(cand.size), first][hit]
    objects = []
    for j, o in enumerate(objs):
        grasps = o.get("grasps") or []
        best = grasps[0] if grasps else None
        contacts, observed = np.zeros((0, 3)), None
        if best:
            contacts = np.array([c["position"] for c in best["contacts"]], dtype=np.float64).reshape(-1, 3)
            observed = np.array([bool(c.get("observed", True)) for c in best["contacts"]], dtype=bool)
        objects.append(
            _ObjectMarks(int(o.get("id", j)), np.flatnonzero(label == j), np.asarray(o["centroid"], float),
                         str(o.get("status", "")), float(best["score_normalized"]) if best else None, contacts,
                         collides=best is not None and best.get("collision_free", True) is False,
                         observed=observed)
        )
    gripper = result_dict.get("gripper") or {}
    return _Summary(np.flatnonzero(on_plane), tuple(objects), _finger_names(gripper), str(gripper.get("name", "")))


def _label_text(obj: _ObjectMarks) -> str:
    if obj.score is not None:
        return f"{obj.id}: {obj.score:.2f}" + (" COLLIDES" if obj.collides else "")
    return f"{obj.id}: NO GRASP"


def _draw_grasp(canvas: _Canvas, contacts: np.ndarray, radius: float, observed: np.ndarray | None = None) -> None:
    """Contacts as discs (thumb first, fixed palette), a contact completed on the unseen side as a
    ring of its colour, and the closing direction thumb -> fingers' centroid."""
    if contacts.shape[0] == 0:
        return
    uv, depth = canvas.view.project(contacts)
    if contacts.shape[0] > 1:
        c_uv, _ = canvas.view.project(contacts[1:].mean(axis=0))
        canvas.arrow(uv[0], c_uv[0], LINE_WHITE)
    colors = np.array([_contact_color(k) for k in range(contacts.shape[0])], dtype=np.float64)
    seen = np.ones(contacts.shape[0], dtype=bool) if observed is None else np.asarray(observed, dtype=bool)
    canvas.discs(uv[seen], depth[seen], colors[seen], radius)
    if (~seen).any():
        canvas.rings(uv[~seen], depth[~seen], colors[~seen], radius)


def _overlap(box: Box, boxes: list[Box]) -> int:
    """Total area (px) that ``box`` shares with ``boxes``."""
    if not boxes:
        return 0
    b = np.asarray(boxes, dtype=np.int64)
    w = np.clip(np.minimum(box[2], b[:, 2]) - np.maximum(box[0], b[:, 0]), 0, None)
    h = np.clip(np.minimum(box[3], b[:, 3]) - np.maximum(box[1], b[:, 1]), 0, None)
    return int((w * h).sum())


def _place_labels(canvas: _Canvas, labels: list[tuple[str, np.ndarray, Color]], obstacles: list[Box]) -> None:
    """Write each (text, (M, 2) pixels of its object, border colour) label next to its object:
    above, on, below, right or left of it, whichever overlaps least the labels already placed and
    the ``obstacles`` (contact discs, title, legend)."""
    taken = list(obstacles)
    placed: list[Box] = []
    for text, uv, color in labels:
        w, h = _text_size(text)
        (u0, v0), (u1, v1) = uv.min(axis=0), uv.max(axis=0)
        um, vm = np.median(uv, axis=0)
        corners = [
            (um - w / 2, v0 - h - 4),  # above
            (um - w / 2, vm - h / 2),  # on it
            (um - w / 2, v1 + 4),  # below
            (u1 + 4, vm - h / 2),  # right
            (u0 - w - 4, vm - h / 2),  # left
        ]
        best, best_cost = None, None
        for x, y in corners:
            x0 = int(np.clip(round(x), 0, max(canvas.view.width - w, 0)))
            y0 = int(np.clip(round(y), 0, max(canvas.view.height - h, 0)))
            box = (x0, y0, x0 + w, y0 + h)
            cost = _overlap(box, taken) + 4 * _overlap(box, placed)
            if best_cost is None or cost < best_cost:
                best, best_cost = box, cost
            if cost == 0:
                break
        placed.append(best)
        canvas.text(best[0], best[1], text, TEXT_WHITE, border=color)


def _summary_picture(scene: Scene, summary: _Summary) -> np.ndarray:
    """The one-picture summary as an (H, W, 3) uint8 array.

    Drawn bottom-up: the tinted scene, the object labels (placed away from the contacts), the
    grasps (always visible), then the title and the legend (in the corner hiding the least).
    """
    picture = _scene_picture(scene)
    n = scene.points.shape[0]
    colors = np.zeros((n, 3))
    alpha = np.zeros(n)
    is_object = np.zeros(n, dtype=bool)
    colors[summary.plane_indices] = TABLE_GREEN
    alpha[summary.plane_indices] = TABLE_ALPHA
    for obj in summary.objects:
        colors[obj.indices] = _object_color(obj.id)
        alpha[obj.indices] = OBJECT_ALPHA
        is_object[obj.indices] = True
    canvas = _Canvas(picture.view, _tinted(picture, colors, alpha))
    radius = max(3.0, round(picture.view.height * CONTACT_RADIUS_FRACTION))
    contact_boxes: list[Box] = []
    for obj in summary.objects:
        uv, _ = picture.view.project(obj.contacts)
        r = radius + OUTLINE_PX
        contact_boxes += [(int(u - r), int(v - r), int(u + r) + 1, int(v + r) + 1) for u, v in uv if np.isfinite(u + v)]
    n_grasped = sum(1 for o in summary.objects if o.score is not None)
    n_objects = len(summary.objects)
    title = f"{n_objects} OBJECT{'' if n_objects == 1 else 'S'}, {n_grasped} GRASPED"
    if summary.gripper_name:
        title += f"  GRIPPER {summary.gripper_name}"
    title = _fit(title, canvas.view.width - 8)
    tw, th = _text_size(title)
    n_contacts = max([o.contacts.shape[0] for o in summary.objects] + [len(summary.finger_names)])
    names = list(summary.finger_names) + [f"finger{k}" for k in range(len(summary.finger_names), n_contacts)]
    entries = [(name, _contact_color(k), "disc") for k, name in enumerate(names[:n_contacts])]
    if any(o.observed is not None and not o.observed.all() for o in summary.objects):
        entries.append(("unseen side", TEXT_WHITE, "ring"))
    entries.append(("closing", LINE_WHITE, "line"))
    if summary.plane_indices.size:
        entries.append(("table", TABLE_GREEN, "square"))
    entries.append(("id: score 0-1", TEXT_BOX, "none"))
    corner = _free_corner(canvas, entries, picture.owner, is_object, contact_boxes + [(4, 4, 4 + tw, 4 + th)])
    labels = []
    for obj in summary.objects:
        pts = scene.points[obj.indices] if obj.indices.size else obj.centroid[None, :]
        uv, _ = picture.view.project(pts)
        uv = uv[np.isfinite(uv).all(axis=1)]
        if uv.size:
            labels.append((_label_text(obj), uv, tuple(int(c) for c in _object_color(obj.id))))
    _place_labels(canvas, labels, contact_boxes + [(4, 4, 4 + tw, 4 + th), canvas.legend_box(entries, corner)])
    for obj in summary.objects:
        _draw_grasp(canvas, obj.contacts, radius, obj.observed)
    canvas.text(4, 4, title)
    canvas.legend(entries, corner)
    return canvas.to_uint8()


def _free_corner(canvas: _Canvas, entries: list, owner: np.ndarray, is_object: np.ndarray, obstacles: list[Box]) -> str:
    """The corner ("bl", "br" or "tr") where the legend hides the fewest pixels of objects
    (``is_object`` (N,) per scene point, ``owner`` (H*W,) the point at each pixel) and of ``obstacles``."""
    seen = owner >= 0
    covered = np.zeros(owner.size, dtype=bool)
    covered[seen] = is_object[owner[seen]]
    covered = covered.reshape(canvas.view.height, canvas.view.width)
    best, best_cost = "bl", None
    for corner in ("bl", "br", "tr"):
        x0, y0, x1, y1 = canvas.legend_box(entries, corner)
        cost = int(covered[y0:y1, x0:x1].sum()) + LEGEND_OBSTACLE_WEIGHT * _overlap((x0, y0, x1, y1), obstacles)
        if best_cost is None or cost < best_cost:
            best, best_cost = corner, cost
    return best


def _fit(text: str, width_px: int) -> str:
    """``text`` cut (with '...') to fit ``width_px`` at the font size."""
    max_chars = max(1, (width_px - 2 * TEXT_PAD_PX + FONT_SCALE) // ((_GLYPH_W + 1) * FONT_SCALE))
    return text if len(text) <= max_chars else text[: max(max_chars - 3, 0)] + "..."


def _wrap(text: str, width_px: int, max_lines: int) -> list[str]:
    """``text`` wrapped to ``width_px`` at the font size, in at most ``max_lines`` rows (the last
    ending in '...' when some was cut)."""
    max_chars = max(4, (width_px - 2 * TEXT_PAD_PX + FONT_SCALE) // ((_GLYPH_W + 1) * FONT_SCALE))
    lines = textwrap.wrap(text, max_chars) or [""]
    if len(lines) > max_lines:
        last = lines[max_lines - 1]
        last = last + " ..." if len(last) + 4 <= max_chars else last[: max_chars - 3] + "..."
        lines = lines[: max_lines - 1] + [last]
    return lines


def render_result(result: DetectResult, path: str | Path) -> None:
    """Write the one-picture summary of a detection as a PNG.

    The scene from the camera's viewpoint (its RGB image, or the cloud splatted and shaded), the
    table tinted green, each object in its own colour with ``id: score`` (the best grasp's
    normalised score in [0, 1], or ``NO GRASP``), and the best grasp of each object: contacts as
    discs (thumb red, then magenta, yellow, cyan, orange), an arrow from the thumb to the fingers'
    centroid (the closing direction), and a legend. The picture has the input image's size
    (640x480 for clouds without intrinsics).

    Parameters
    ----------
    result : DetectResult
        From :func:`geograspevo.detect` (needs ``result.scene``).
    path : str or Path
        The PNG to write; parent folders are created.

    Raises
    ------
    GeoGraspError
        The result carries no scene (use :func:`render_saved` with the scene).
    """
    _check_result(result)
    _write_png(path, _summary_picture(result.scene, _summary_from_result(result)))


def render_saved(result_dict: dict, scene: Scene, path: str | Path) -> None:
    """Write the summary picture of a saved result (``DetectResult.to_dict()``, e.g. the CLI's JSON).

    Without the pipeline's per-point labels, the table is the points within 1 cm of the saved
    plane (inside the saved band-pass box), and each point above it belongs to the nearest object
    centroid whose ``extent_m / 2`` reaches it. Otherwise the picture is drawn as by
    :func:`render_result`.

    Parameters
    ----------
    result_dict : dict
        The saved result.
    scene : Scene
        The scene the result was computed from (:func:`geograspevo.load_scene`).
    path : str or Path

    Raises
    ------
    GeoGraspError
        ``result_dict`` is not a saved result.
    """
    if not isinstance(result_dict, dict) or "objects" not in result_dict:
        raise GeoGraspError("expected a saved result (a mapping with 'objects'), got " + type(result_dict).__name__)
    _write_png(path, _summary_picture(scene, _summary_from_dict(result_dict, scene)))


def _check_result(result: DetectResult) -> None:
    if getattr(result, "scene", None) is None:
        raise GeoGraspError("the result carries no scene to draw", hint="use render_saved(result_dict, scene, path)")


# --------------------------------------------------------------------------- stage figures


def _dimmed_picture(picture: _ScenePicture, keep: np.ndarray, n_points: int) -> np.ndarray:
    """The base picture with every pixel not showing a ``keep`` point dimmed."""
    factor = np.full(picture.owner.size, DIM_FACTOR)
    seen = picture.owner >= 0
    kept = np.zeros(n_points, dtype=bool)
    kept[keep] = True
    factor[seen] = np.where(kept[picture.owner[seen]], 1.0, DIM_FACTOR)
    return picture.rgb * factor.reshape(picture.view.height, picture.view.width, 1)


def _stage_input(picture: _ScenePicture, scene: Scene) -> np.ndarray:
    canvas = _Canvas(picture.view, picture.rgb)
    what = "RGB IMAGE" if picture.from_image else "CLOUD"
    canvas.text(4, 4, _fit(f"(A) INPUT {what}: {scene.n_points} POINTS", canvas.view.width - 8))
    return canvas.to_uint8()


def _stage_bandpass(picture: _ScenePicture, result: DetectResult) -> np.ndarray:
    n = result.scene.n_points
    filtered = result.filtered if result.filtered is not None else np.arange(n)
    canvas = _Canvas(picture.view, _dimmed_picture(picture, filtered, n))
    box = (result.params or {}).get("filter") or {}
    canvas.text(4, 4, _fit(f"(B) BAND-PASS: {filtered.size} OF {n} POINTS KEPT", canvas.view.width - 8))
    if box:
        canvas.text(4, 4 + _text_size("X")[1] + 2, _fit(
            f"X {box['x_min']:g}..{box['x_max']:g} Y {box['y_min']:g}..{box['y_max']:g} "
            f"Z {box['z_min']:g}..{box['z_max']:g} M", canvas.view.width - 8), TEXT_GREY)
    return canvas.to_uint8()


def _stage_plane_clusters(picture: _ScenePicture, result: DetectResult, summary: _Summary) -> np.ndarray:
    n = result.scene.n_points
    colors = np.zeros((n, 3))
    alpha = np.zeros(n)
    colors[summary.plane_indices] = TABLE_GREEN
    alpha[summary.plane_indices] = STAGE_ALPHA
    keep = [summary.plane_indices]
    for obj in summary.objects:
        colors[obj.indices] = _object_color(obj.id)
        alpha[obj.indices] = STAGE_ALPHA
        keep.append(obj.indices)
    dim = np.full(n, DIM_FACTOR)
    dim[np.concatenate(keep)] = 1.0
    canvas = _Canvas(picture.view, _tinted(picture, colors, alpha, dim))
    labels = []
    for obj in summary.objects:
        uv, _ = picture.view.project(result.scene.points[obj.indices])
        uv = uv[np.isfinite(uv).all(axis=1)]
        if uv.size:
            labels.append((str(obj.id), uv, tuple(int(c) for c in _object_color(obj.id))))
    plane = "PLANE" if result.plane_model is not None else "NO PLANE"
    n_clusters = len(summary.objects)
    title = f"(C) {plane} (GREEN), {n_clusters} CLUSTER{'' if n_clusters == 1 else 'S'}"
    title = _fit(title, canvas.view.width - 8)
    tw, th = _text_size(title)
    _place_labels(canvas, labels, [(4, 4, 4 + tw, 4 + th)])
    canvas.text(4, 4, title)
    return canvas.to_uint8()


@dataclass(frozen=True, eq=False)
class _ObjectFigure:
    """Drawing context of one zoomed object figure: the view, the faded (H, W, 3) surroundings, the
    object's (K, 3) points with neutral (K, 3) colours, their (K,) splat sizes, one voxel leaf in pixels,
    and whether the points are shaded (uncoloured clouds)."""

    view: _View
    background: np.ndarray
    cloud: np.ndarray
    cloud_colors: np.ndarray
    cloud_px: np.ndarray
    leaf_px: float
    shaded: bool

    @property
    def typical_px(self) -> int:
        return int(np.median(self.cloud_px)) if self.cloud_px.size else 1

    def canvas(self, tint: np.ndarray | None = None) -> _Canvas:
        """A canvas with the object drawn (shaded by its normals if uncoloured), optionally tinted
        (its greys multiplied by the colour ``tint``)."""
        canvas = _Canvas(self.view, self.background)
        if tint is None:
            colors = self.cloud_colors
        else:  # the greys times a lightened tint: keeps the texture, shows the object's colour
            colors = self.cloud_colors / 255.0 * (np.asarray(tint, float) * (1 - TINT_LIGHTEN) + 255.0 * TINT_LIGHTEN)
        owner = canvas.cloud(self.cloud, colors, self.cloud_px)
        if self.shaded:
            canvas.shade(self.cloud, owner, self.typical_px)
        canvas.outline(owner >= 0, SILHOUETTE)
        return canvas

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.view.project(points)


def _neutral(colors: np.ndarray | None, n: int) -> np.ndarray:
    """(n, 3) light greys keeping the luminance texture of (n, 3) colours, so markers stand out."""
    if colors is None:
        return np.broadcast_to(np.asarray(CLOUD_GREY, float), (n, 3)).copy()
    lum = np.asarray(colors, dtype=np.float64) @ np.array([0.299, 0.587, 0.114])
    grey = NEUTRAL_FLOOR + (255.0 - NEUTRAL_FLOOR) * lum / 255.0
    return np.repeat(grey[:, None], 3, axis=1)


def _object_figure(
    picture: _ScenePicture, cloud: np.ndarray, colors: np.ndarray | None, leaf: float
) -> _ObjectFigure | None:
    """Zoom on the (K, 3) object points as seen in the scene picture; None if none is in view."""
    uv, depth = picture.view.project(cloud)
    ok = np.isfinite(uv).all(axis=1)
    if not ok.any():
        return None
    view = picture.view.zoomed(uv[ok].min(axis=0), uv[ok].max(axis=0), FIGURE_SIZE_PX)
    cols, rows = view.pixel_in(picture.view)
    inside = (cols >= 0) & (cols < picture.view.width) & (rows >= 0) & (rows < picture.view.height)
    src = picture.rgb[np.clip(rows, 0, picture.view.height - 1), np.clip(cols, 0, picture.view.width - 1)]
    background = np.where(inside[:, :, None], src, np.asarray(BACKGROUND, float))
    background = background * (1.0 - FADE_TO_WHITE) + 255.0 * FADE_TO_WHITE
    return _ObjectFigure(
        view=view,
        background=background,
        cloud=cloud,
        cloud_colors=_neutral(colors, cloud.shape[0]),
        cloud_px=_splat_sizes(cloud, view),
        leaf_px=leaf * view.fx / float(np.median(depth[ok])),
        shaded=colors is None,
    )


def _marker_sizes(fig: _ObjectFigure) -> dict[str, float]:
    leaf = fig.leaf_px
    return {
        "voxel": int(np.clip(round(0.25 * leaf), 3, 10)),
        "candidate": int(np.clip(round(0.6 * leaf), 4, 18)),
        "initial": float(np.clip(0.55 * leaf, 6, 18)),
        "centroid": float(np.clip(0.45 * leaf, 5, 14)),
        "contact": float(np.clip(0.55 * leaf, 6, 18)),
    }


def _finger_labels(result: DetectResult, n_fingers: int) -> list[str]:
    """Names of the ``n_fingers`` opposing fingers (the gripper's, else finger1, finger2...)."""
    names = list(_finger_names(result.gripper))[1:]
    return names[:n_fingers] + _default_names(n_fingers)[len(names):]


def _default_names(n_fingers: int) -> list[str]:
    return [f"finger{k + 1}" for k in range(n_fingers)]


def _figure_features(fig: _ObjectFigure, obj, title: str) -> np.ndarray:
    feats, frame = obj.debug.features, obj.debug.frame
    size = _marker_sizes(fig)
    canvas = fig.canvas()
    uv, depth = fig.project(feats.points)
    canvas.squares(uv, depth, VOXEL_BLACK, size["voxel"])
    if frame is not None:
        uv, depth = fig.project(feats.cloud[frame.slice_mask])
        canvas.squares(uv, depth, SLICE_GREEN, max(fig.typical_px, 2))
    along = (feats.cloud - feats.centroid) @ feats.major_axis
    ends = feats.centroid + np.outer([along.min() * 1.15, along.max() * 1.15], feats.major_axis)
    e_uv, _ = fig.project(ends)
    canvas.segments(e_uv[:1], e_uv[1:], AXIS_MAGENTA, width=3)
    c_uv, c_depth = fig.project(feats.centroid)
    canvas.discs(c_uv, c_depth, CENTROID_YELLOW, size["centroid"])
    if frame is not None:
        i_uv, i_depth = fig.project(frame.initial)
        canvas.discs(i_uv, i_depth, np.array([THUMB_RED, SIDE_B_BLUE], float), size["initial"])
    lines = [title, f"{feats.n_voxels} VOXELS ({feats.leaf * 1000:.1f} MM), {feats.view.upper()} VIEW"]
    if frame is None:
        lines.append("NO GRASP FRAME FITS THE GRIPPER")
    else:
        lines.append(f"{frame.name.upper()} FRAME, WIDTH {frame.width * 1000:.0f} MM")
    canvas.lines_of_text(4, 4, lines)
    entries = [
        ("voxels", VOXEL_BLACK, "square"),
        ("centroid", CENTROID_YELLOW, "disc"),
        ("major axis", AXIS_MAGENTA, "line"),
    ]
    if frame is not None:
        entries += [
            ("grasping plane", SLICE_GREEN, "square"),
            ("initial A", THUMB_RED, "disc"),
            ("initial B", SIDE_B_BLUE, "disc"),
        ]
    canvas.legend(entries)
    return canvas.to_uint8()


def _figure_candidates(fig: _ObjectFigure, obj, side, finger_names: list[str], title: str) -> np.ndarray:
    feats, frame = obj.debug.features, obj.debug.frame
    size = _marker_sizes(fig)
    canvas = fig.canvas()
    uv, depth = fig.project(feats.points)
    canvas.squares(uv, depth, VOXEL_BLACK, max(2, size["voxel"] - 2))
    thumb_color = THUMB_RED if side.thumb_side == 0 else SIDE_B_BLUE
    n = max(len(side.fingers), 1)
    for k, idx in enumerate(side.fingers):  # later fingers smaller and on top: shared voxels show nested squares
        f_uv, f_depth = fig.project(feats.points[idx])
        px = max(3, int(round(size["candidate"] * (1.0 - 0.5 * k / n))))
        canvas.squares(f_uv, f_depth, _contact_color(k + 1), px)
    t_uv, t_depth = fig.project(feats.points[side.thumb])
    canvas.squares(t_uv, t_depth, thumb_color, size["candidate"])
    i_uv, i_depth = fig.project(frame.initial[side.thumb_side])
    canvas.discs(i_uv, i_depth, thumb_color, size["initial"] * 0.6)
    name = "AB"[side.thumb_side]
    counts = ", ".join(f"{n} {idx.size}" for n, idx in zip(finger_names, side.fingers))
    lines = [title, f"THUMB ON SIDE {name}: {side.thumb.size} THUMB, {counts}"]
    if side.reason:
        lines.append(side.reason)
    canvas.lines_of_text(4, 4, lines)
    entries = [(f"thumb ({name})", thumb_color, "square")]
    entries += [(n, _contact_color(k + 1), "square") for k, n in enumerate(finger_names)]
    entries.append(("voxels", VOXEL_BLACK, "square"))
    canvas.legend(entries)
    return canvas.to_uint8()


def _figure_ranking(fig: _ObjectFigure, obj, title: str) -> np.ndarray:
    """Thumb candidates of both sides shaded by their best tuple's score R (darker = better);
    candidates with no feasible tuple hollow."""
    feats, sides, scores = obj.debug.features, obj.debug.sides, obj.debug.scores
    size = _marker_sizes(fig)
    canvas = fig.canvas()
    uv, depth = fig.project(feats.points)
    canvas.squares(uv, depth, VOXEL_BLACK, max(2, size["voxel"] - 2))
    thumbs = np.concatenate([side.thumb for side in sides]) if sides else np.zeros(0, dtype=np.int64)
    t_uv, t_depth = fig.project(feats.points[thumbs])
    canvas.marks([
        _marks(t_uv, t_depth, NO_TUPLE_FILL, _square(size["candidate"] - 2)),
        _marks(t_uv, t_depth + 1e-6, OUTLINE, _square(size["candidate"])),
    ])
    ranked = [(side, ts) for side, ts in zip(sides, scores) if ts is not None and ts.score.size]
    lines = [title, f"{thumbs.size} THUMB CANDIDATES ON {len(sides)} SIDES"]
    if ranked:
        lo = min(float(ts.score.min()) for _, ts in ranked)
        hi = max(float(ts.score.max()) for _, ts in ranked)
        batches = []
        for side, ts in ranked:
            t = (ts.score - lo) / max(hi - lo, 1e-12)  # 0 = worst, 1 = best
            light, dark = _side_ramp(side.thumb_side)
            s_uv, s_depth = fig.project(feats.points[ts.thumb])
            colors = light * (1.0 - t[:, None]) + dark * t[:, None]
            batches.append(_marks(s_uv, s_depth, colors, _square(size["candidate"])))
        canvas.marks(batches)
        lines += [f"SHADED BY THEIR BEST TUPLE SCORE R {lo:.2f} .. {hi:.2f}, DARKER = BETTER"]
        bar_w, bar_h = 160, 12
        x0 = canvas.view.width - bar_w - 12
        for row, side_index in enumerate(sorted({side.thumb_side for side, _ in ranked})):
            light, dark = _side_ramp(side_index)
            y0 = canvas.view.height - (row + 1) * (bar_h + _text_size("X")[1] + 10) - 4
            labels = (f"{'AB'[side_index]} {lo:.2f}", f"{hi:.2f}")
            canvas.colorbar(x0, y0, bar_w, bar_h, tuple(dark), tuple(light), labels)
    else:
        lines.append("NO FEASIBLE FINGER TUPLE ON EITHER SIDE")
    canvas.lines_of_text(4, 4, lines)
    canvas.legend([("no feasible tuple", NO_TUPLE_FILL, "square"), ("voxels", VOXEL_BLACK, "square")])
    return canvas.to_uint8()


def _side_ramp(side_index: int) -> tuple[np.ndarray, np.ndarray]:
    """(light, dark) colours of the ranking ramp of thumb side A (reds) or B (blues)."""
    if side_index == 0:
        return np.array([255.0, 200.0, 200.0]), np.array([110.0, 0.0, 0.0])
    return np.array([200.0, 215.0, 255.0]), np.array([0.0, 10.0, 110.0])


def _figure_contacts(fig: _ObjectFigure, obj, finger_names: list[str], title: str) -> np.ndarray:
    size = _marker_sizes(fig)
    canvas = fig.canvas(tint=_object_color(obj.id))
    lines = [title]
    contacts = np.zeros((0, 3))
    if obj.grasps:
        best = obj.grasps[0]
        contacts = np.array([c.position for c in best.contacts], dtype=np.float64)
        _draw_grasp(canvas, contacts, size["contact"])
        score = f"SCORE {best.score:.2f} ({best.score_normalized:.2f})"
        lines.append(f"BEST GRASP: {score}, WIDTH {best.width_m * 1000:.0f} MM")
        lines.append(f"THUMB ON SIDE {best.thumb_side}, {best.hypothesis.upper()} FRAME, {len(obj.grasps)} GRASPS KEPT")
    else:
        lines.append("NO GRASP")
        lines += list(dict.fromkeys(r.strip() for r in (obj.reason or "").split(";") if r.strip()))[:2]
    canvas.lines_of_text(4, 4, lines)
    if contacts.shape[0]:
        names = [c.finger for c in obj.grasps[0].contacts]
        entries = [(n, _contact_color(k), "disc") for k, n in enumerate(names)] + [("closing", LINE_WHITE, "line")]
        canvas.legend(entries)
    return canvas.to_uint8()


def render_stages(result: DetectResult, out_dir: str | Path) -> list[Path]:
    """Write the paper's stage figures of a detection into ``out_dir`` and return their paths.

    Scene figures (the camera's view): ``01_input.png`` (a), ``02_bandpass.png`` (b: the points
    the band-pass keeps, the rest dimmed), ``03_plane_clusters.png`` (c: plane green, clusters
    coloured). Per object, zoomed on it, ``objNN_``:

    - ``1_features.png``: voxels (black), centroid (yellow), major axis (magenta), grasping plane
      slice (green) and the two initial points (A red, B blue);
    - ``2_candidates_thumbA.png`` / ``..._thumbB.png``: thumb candidates (red for A, blue for B)
      and each finger's candidates (magenta, yellow, cyan, orange);
    - ``3_ranking.png``: thumb candidates shaded by their best tuple's score R, darker = better;
    - ``4_contacts.png``: the best grasp, or "NO GRASP" and the reason.

    Figures whose data an object lacks (e.g. a cluster too large to be an object has no
    features) are not written.

    Raises
    ------
    GeoGraspError
        The result carries no scene.
    """
    _check_result(result)
    out_dir = Path(out_dir)
    scene = result.scene
    picture = _scene_picture(scene)
    summary = _summary_from_result(result)
    paths = [
        _write_png(out_dir / "01_input.png", _stage_input(picture, scene)),
        _write_png(out_dir / "02_bandpass.png", _stage_bandpass(picture, result)),
        _write_png(out_dir / "03_plane_clusters.png", _stage_plane_clusters(picture, result, summary)),
    ]
    for obj in result.objects:
        paths += _object_stages(picture, result, obj, out_dir)
    return paths


def _object_stages(picture: _ScenePicture, result: DetectResult, obj, out_dir: Path) -> list[Path]:
    scene = result.scene
    feats = obj.debug.features if obj.debug is not None else None
    indices = obj.cluster_indices if obj.indices is not None else np.zeros(0, dtype=np.int64)  # the searched points
    all_colors = _point_colors(scene)
    colors = all_colors[indices] if all_colors is not None and indices.size else None
    cloud = feats.cloud if feats is not None else scene.points[indices]
    if cloud.shape[0] == 0:
        return []
    if colors is not None and colors.shape[0] != cloud.shape[0]:
        colors = None
    leaf = feats.leaf if feats is not None else float(result.gripper.get("tip_size_mm", 25.0)) / 2000.0
    fig = _object_figure(picture, cloud, colors, leaf)
    if fig is None:
        return []
    stem = f"obj{obj.id:02d}"
    title = f"OBJECT {obj.id}: {obj.n_points} POINTS, {obj.status.upper()}"
    n_fingers = max(int((result.gripper or {}).get("n_fingers", 1)) - 1, 0)
    names = _finger_labels(result, n_fingers)
    paths = []
    if feats is not None:
        paths.append(_write_png(out_dir / f"{stem}_1_features.png", _figure_features(fig, obj, title)))
        if obj.debug.frame is not None:
            for side in obj.debug.sides:
                side_names = names if len(names) == len(side.fingers) else _default_names(len(side.fingers))
                name = f"{stem}_2_candidates_thumb{'AB'[side.thumb_side]}.png"
                paths.append(_write_png(out_dir / name, _figure_candidates(fig, obj, side, side_names, title)))
        if obj.debug.sides:
            paths.append(_write_png(out_dir / f"{stem}_3_ranking.png", _figure_ranking(fig, obj, title)))
    paths.append(_write_png(out_dir / f"{stem}_4_contacts.png", _figure_contacts(fig, obj, names, title)))
    return paths


# --------------------------------------------------------------------------- interactive


def open_interactive(result_dict: dict, scene: Scene) -> None:
    """Show the scene, table, objects and best grasps in an Open3D window (blocks until closed).

    Drawn as :func:`render_saved` labels them: table green, objects in their colours, contacts as
    spheres of the tip's size in the contact palette, a line from the thumb to the fingers' centroid.

    Raises
    ------
    GeoGraspError
        No display (neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` is set), or the window cannot be
        opened.
    """
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise GeoGraspError("no display available for an interactive window", hint="use --output picture.png instead")
    from ._o3d import o3d

    geometries = _interactive_geometries(result_dict, scene)
    vis = o3d().visualization.Visualizer()
    if not vis.create_window(window_name="GeoGraspEvo", width=960, height=720):
        raise GeoGraspError("cannot open a window on this display", hint="use --output picture.png instead")
    try:
        for geometry in geometries:
            vis.add_geometry(geometry)
        control = vis.get_view_control()
        control.set_front([0.0, 0.0, -1.0])  # look along +z with y down: the camera's own view
        control.set_up([0.0, -1.0, 0.0])
        control.set_lookat(np.median(scene.points, axis=0))
        vis.run()
    finally:
        vis.destroy_window()


def _interactive_geometries(result_dict: dict, scene: Scene) -> list:
    """The Open3D geometries of :func:`open_interactive` (building them needs no display)."""
    from ._o3d import o3d

    open3d = o3d()
    summary = _summary_from_dict(result_dict, scene)
    colors = _point_colors(scene)
    colors = np.full((scene.n_points, 3), float(CLOUD_GREY[0])) if colors is None else colors.astype(np.float64)
    table = summary.plane_indices
    colors[table] = colors[table] * (1 - TABLE_ALPHA) + np.asarray(TABLE_GREEN) * TABLE_ALPHA
    for obj in summary.objects:
        colors[obj.indices] = colors[obj.indices] * (1 - OBJECT_ALPHA) + _object_color(obj.id) * OBJECT_ALPHA
    cloud = open3d.geometry.PointCloud(open3d.utility.Vector3dVector(scene.points))
    cloud.colors = open3d.utility.Vector3dVector(colors / 255.0)
    geometries = [cloud]
    tip_m = float((result_dict.get("gripper") or {}).get("tip_size_mm", 20.0)) / 1000.0
    for obj in summary.objects:
        for k, position in enumerate(obj.contacts):
            sphere = open3d.geometry.TriangleMesh.create_sphere(radius=tip_m / 2.0)
            sphere.translate(position)
            sphere.paint_uniform_color(np.asarray(_contact_color(k)) / 255.0)
            sphere.compute_vertex_normals()
            geometries.append(sphere)
        if obj.contacts.shape[0] > 1:
            line = open3d.geometry.LineSet(
                open3d.utility.Vector3dVector(np.stack([obj.contacts[0], obj.contacts[1:].mean(axis=0)])),
                open3d.utility.Vector2iVector(np.array([[0, 1]])),
            )
            line.paint_uniform_color([0.1, 0.1, 0.1])  # Open3D's background is white
            geometries.append(line)
    return geometries

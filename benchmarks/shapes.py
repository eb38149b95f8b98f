"""Ten procedural object meshes for the harness, shaped like YCB objects that ``../shared`` lacks.

``python -m benchmarks.shapes OUT_DIR`` writes them as PLY (metres, z up, outward triangles):
boxes like YCB's sugar box (004), pudding box (008) and a 72 mm cube, cylinders like the tuna
can (007), a slim chips can and a 18 mm marker (040), a 64 mm ball, and three solids of
revolution: a bottle with a neck, an open cup with 4 mm walls and a flared bowl. None of
the defaults was tuned on them, so ``geograspevo evaluate --meshes OUT_DIR`` on them is a check
on shapes the seven shared meshes do not cover (docs/evaluation.md, "Shapes not tuned on").
``python -m benchmarks.shapes OUT_DIR round_bowl mug`` writes extra ones by name: a YCB-like
round bowl (024) and a mug with a handle (025), outside the default ten so that their figures
stay comparable.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

# (r, z) profiles from the bottom centre round to the top centre, metres
_BOTTLE = [(0.0, 0.0), (0.035, 0.0), (0.035, 0.14), (0.015, 0.17), (0.015, 0.2), (0.0, 0.2)]
_CUP = [(0.0, 0.0), (0.04, 0.0), (0.042, 0.095), (0.038, 0.095), (0.036, 0.006), (0.0, 0.006)]
_BOWL = [(0.0, 0.0), (0.035, 0.0), (0.075, 0.055), (0.071, 0.055), (0.032, 0.005), (0.0, 0.005)]


def revolve(profile: list[tuple[float, float]], segments: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and outward triangles (T, 3) of the solid swept by an ``(r, z)`` profile
    about the z axis; profile points with ``r = 0`` become single pole vertices.

    The profile must start and end on the axis (a closed solid), with no point repeated and no
    two consecutive points on the axis; anything else raises ValueError.
    """
    radii = [r for r, _ in profile]
    if len(profile) < 3 or radii[0] != 0.0 or radii[-1] != 0.0 or min(radii) < 0.0:
        raise ValueError("a profile runs from the axis (r = 0) round to the axis, r >= 0")
    if any(a == b or (a[0] == 0.0 and b[0] == 0.0) for a, b in zip(profile[:-1], profile[1:])):
        raise ValueError("a profile repeats a point or runs along the axis")
    theta = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    vertices, rows = [], []
    for r, z in profile:
        start = sum(len(row) for row in rows)
        if r == 0.0:
            vertices.append(np.array([[0.0, 0.0, z]]))
            rows.append([start])
        else:
            vertices.append(np.c_[r * ring, np.full(segments, z)])
            rows.append(list(range(start, start + segments)))
    triangles = []
    for a, b in zip(rows[:-1], rows[1:]):
        for j in range(segments):
            a0, a1 = a[j % len(a)], a[(j + 1) % len(a)]
            b0, b1 = b[j % len(b)], b[(j + 1) % len(b)]
            if a0 != a1:
                triangles.append([a0, a1, b1 if b0 == b1 else b0])
            if b0 != b1:
                triangles.append([a1, b1, b0])
    v = np.vstack(vertices)
    t = np.asarray(triangles, dtype=np.int64)
    return v, _outward(v, t)


def box(x: float, y: float, z: float) -> tuple[np.ndarray, np.ndarray]:
    """A box of sides ``x, y, z`` (m) standing on z = 0."""
    v = np.array([[i * x - x / 2, j * y - y / 2, k * z] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=np.float64)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    t = np.array([tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))], dtype=np.int64)
    return v, _outward(v, t)


def cylinder(radius: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed cylinder of ``radius`` standing on z = 0, ``height`` tall (a 64-gon)."""
    return revolve([(0.0, 0.0), (radius, 0.0), (radius, height), (0.0, height)])


def sphere(radius: float, rings: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """A ball of ``radius`` resting on z = 0, ``rings`` bands from pole to pole."""
    phi = np.linspace(0.0, np.pi, rings + 1)
    return revolve([(float(radius * np.sin(p)) if 0 < i < rings else 0.0, float(radius * (1 - np.cos(p)))) for i, p in enumerate(phi)])


def round_bowl(rim_radius: float = 0.08, height: float = 0.055, wall: float = 0.004, foot_radius: float = 0.03) -> tuple[np.ndarray, np.ndarray]:
    """A YCB-like bowl: a spherical cap ``2 rim_radius`` across and ``height`` high (its outer
    sphere through the rim and the bottom centre), walls ``wall`` thick, standing on a flat foot
    of ``foot_radius``. At the 160 mm default its outer wall faces down by 21 degrees at the rim
    and more further down."""
    rs = (rim_radius**2 + height**2) / (2.0 * height)
    outer = [(rs * np.sin(a), rs - rs * np.cos(a)) for a in np.linspace(np.arcsin(foot_radius / rs), np.arcsin(rim_radius / rs), 14)]
    ri = rs - wall
    rim_in = float(np.sqrt(ri**2 - (rs - height) ** 2))
    inner = [(ri * np.sin(a), rs - ri * np.cos(a)) for a in np.linspace(np.arcsin(rim_in / ri), 0.05, 12)]
    return revolve([(0.0, 0.0), (foot_radius, 0.0), *[(float(r), float(z)) for r, z in outer + inner], (0.0, rs - ri)])


def mug(handle_radius: float = 0.028, handle_tube: float = 0.006, segments: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """The cup (``_CUP``: 84 mm across, 95 mm high, 4 mm walls) with a D-shaped handle: half a
    torus of ``handle_radius`` about a point 50 mm up the wall, its tube ``handle_tube`` thick,
    reaching 28 mm out from the wall (like YCB's mug, 025). Two closed meshes in one: the
    handle's capped ends pass through the 4 mm wall and stand up to 1.75 mm into the cup, stubs
    a view from above may show; rendering and ray casting need no union."""
    cv, ct = revolve(_CUP)
    u = np.linspace(-np.pi / 2, np.pi / 2, segments)  # from the lower attachment round to the upper one
    w = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False)
    uu, ww = np.meshgrid(u, w, indexing="ij")
    reach = handle_radius + handle_tube * np.cos(ww)
    hv = np.c_[(0.036 + reach * np.cos(uu)).ravel(), (handle_tube * np.sin(ww)).ravel(), (0.05 + reach * np.sin(uu)).ravel()]
    nw = w.size
    tris = []
    for i in range(segments - 1):
        for j in range(nw):
            a, b, c, d = i * nw + j, i * nw + (j + 1) % nw, (i + 1) * nw + j, (i + 1) * nw + (j + 1) % nw
            tris += [[a, b, d], [a, d, c]]
    caps = []
    for end in (0, segments - 1):
        centre = len(hv) + len(caps)
        caps.append(hv[end * nw:(end + 1) * nw].mean(axis=0))
        tris += [[centre, end * nw + (j + 1) % nw, end * nw + j] if end == 0 else [centre, end * nw + j, end * nw + (j + 1) % nw] for j in range(nw)]
    hv = np.vstack([hv, caps])
    return np.vstack([cv, hv]), np.vstack([ct, _outward(hv, np.asarray(tris, dtype=np.int64)) + len(cv)])


def _ellipsoid(rx: float, rz: float, n: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """A solid of revolution with an elliptic profile, ``2 rx`` across and ``2 rz`` high (a lemon, an apple)."""
    a = np.linspace(-np.pi / 2, np.pi / 2, n)
    return revolve([(0.0, 0.0)] + [(float(rx * np.cos(x)), float(rz + rz * np.sin(x))) for x in a[1:-1]] + [(0.0, 2 * rz)])


def _merged(*parts: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """One mesh of several closed parts (they may overlap: rendering and ray casting need no union)."""
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    return np.vstack([v for v, _ in parts]), np.vstack([t + o for (_, t), o in zip(parts, offsets)])


def _moved(part: tuple[np.ndarray, np.ndarray], shift=(0.0, 0.0, 0.0), lay: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """A part shifted by ``shift`` (m), first laid down (turned 90 degrees about y: z becomes x) with ``lay``."""
    v, t = part
    if lay:
        v = np.c_[v[:, 2], v[:, 1], -v[:, 0]]
    return v + np.asarray(shift, dtype=np.float64), _outward(v, t)


def drill() -> tuple[np.ndarray, np.ndarray]:
    """An L-shaped power drill (like YCB's 035): a 180 x 50 x 60 mm barrel on top of a 50 x 45 x
    130 mm handle set towards one end, two closed boxes."""
    return _merged(_moved(box(0.18, 0.05, 0.06), (0.0, 0.0, 0.12)), _moved(box(0.05, 0.045, 0.13), (0.045, 0.0025, 0.0)))


def hammer() -> tuple[np.ndarray, np.ndarray]:
    """A 280 mm handle, 28 mm across, with a 110 x 30 x 30 mm head across one end."""
    return _merged(_moved(cylinder(0.014, 0.28), (-0.14, 0.0, 0.015), lay=True), _moved(box(0.03, 0.11, 0.03), (0.135, 0.0, 0.0)))


def spray_bottle() -> tuple[np.ndarray, np.ndarray]:
    """A 100 x 60 x 170 mm body with a trigger head and a nozzle on top, off centre."""
    return _merged(box(0.1, 0.06, 0.17), _moved(box(0.035, 0.05, 0.06), (0.02, 0.0, 0.165)), _moved(box(0.07, 0.025, 0.02), (-0.01, 0.0, 0.2)))


def c_clamp() -> tuple[np.ndarray, np.ndarray]:
    """A C of 20 mm bars (like YCB's clamps, 050 to 052): a 130 mm spine and two 85 mm jaws."""
    return _merged(box(0.025, 0.02, 0.13), _moved(box(0.085, 0.02, 0.025), (0.03, 0.0, 0.0)), _moved(box(0.085, 0.02, 0.025), (0.03, 0.0, 0.105)))


def _turned(part: tuple[np.ndarray, np.ndarray], degrees: float) -> tuple[np.ndarray, np.ndarray]:
    """A part turned by ``degrees`` about the z axis."""
    v, t = part
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    return v @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]), t


def _loft(sections: list[tuple[float, float, float]], exponent: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """A closed solid of superellipse sections ``|x/a|^p + |y/b|^p = 1`` (p = ``exponent``: 2 an
    ellipse, 4 a rounded rectangle), given bottom to top as ``(a, b, z)``; the first and last
    are ``(0, 0, z)``, the poles (a bottle with rounded-rectangle shoulders)."""
    v, t = revolve([(a, z) for a, _, z in sections])
    ratio = np.concatenate([[b / a] * 64 if a > 0 else [1.0] for a, b, _ in sections])
    theta = np.arctan2(v[:, 1], v[:, 0])
    r = np.hypot(v[:, 0], v[:, 1])
    c, s = np.cos(theta), np.sin(theta)
    shape = np.c_[np.sign(c) * np.abs(c) ** (2.0 / exponent), np.sign(s) * np.abs(s) ** (2.0 / exponent)]
    return np.c_[r[:, None] * shape * np.c_[np.ones_like(ratio), ratio], v[:, 2]], t


def pitcher_base() -> tuple[np.ndarray, np.ndarray]:
    """A YCB-like pitcher base (019): an open jug 120 mm across and 240 mm high, 4 mm walls, with
    a 150 mm handle bar 30 mm out from its wall on two arms."""
    body = revolve(_PITCHER)
    grip = _moved(box(0.016, 0.024, 0.15), (0.098, 0.0, 0.055))
    arms = [_moved(box(0.045, 0.024, 0.016), (0.075, 0.0, z)) for z in (0.055, 0.189)]
    return _merged(body, grip, *arms)


def bleach_cleanser() -> tuple[np.ndarray, np.ndarray]:
    """A YCB-like bleach cleanser bottle (021): a rounded-rectangle body 100 x 65 mm and 180 mm
    high, shoulders narrowing to a 30 mm neck, and a cap, 250 mm in all."""
    return _loft([(0.0, 0.0, 0.0), (0.05, 0.0325, 0.0), (0.05, 0.0325, 0.18), (0.035, 0.025, 0.21), (0.016, 0.016, 0.225), (0.016, 0.016, 0.25), (0.0, 0.0, 0.25)])


def spring_clamp() -> tuple[np.ndarray, np.ndarray]:
    """A YCB-like spring clamp (051): two 160 x 16 x 30 mm arms crossing at 20 degrees on a
    24 mm pivot, 60 mm from the jaws."""
    arms = [_moved(_turned(_moved(box(0.16, 0.016, 0.03), (0.02, 0.0, 0.0)), a), (0.0, 0.0, 0.0005 * i)) for i, a in enumerate((-10.0, 10.0))]
    return _moved(_merged(*arms, _moved(cylinder(0.012, 0.036), (0.0, 0.0, -0.003))), (0.0, 0.0, 0.003))


def screwdriver() -> tuple[np.ndarray, np.ndarray]:
    """A 110 mm handle 30 mm across on a 100 mm shaft 7 mm across (lying, the handle holds it up)."""
    return _merged(_moved(cylinder(0.015, 0.11), (-0.11, 0.0, 0.015), lay=True), _moved(cylinder(0.0035, 0.1), (0.0, 0.0, 0.015), lay=True))


def dumbbell() -> tuple[np.ndarray, np.ndarray]:
    """A 160 mm bar 28 mm across between two discs 70 mm across and 30 mm thick (lying, the discs hold the bar up)."""
    bar = _moved(cylinder(0.014, 0.16), (-0.08, 0.0, 0.035), lay=True)
    return _merged(bar, *[_moved(cylinder(0.035, 0.03), (x, 0.0, 0.035), lay=True) for x in (-0.095, 0.065)])


def padlock() -> tuple[np.ndarray, np.ndarray]:
    """A 50 x 25 x 40 mm body with a U shackle of 7 mm bars 32 mm above it."""
    return _merged(box(0.05, 0.025, 0.04), *[_moved(box(0.007, 0.007, 0.034), (x, 0.0, 0.038)) for x in (-0.016, 0.016)], _moved(box(0.039, 0.007, 0.007), (0.0, 0.0, 0.072)))


_PEAR = [(0.0, 0.0), (0.02, 0.002), (0.033, 0.02), (0.034, 0.035), (0.028, 0.055), (0.02, 0.075), (0.017, 0.09), (0.01, 0.1), (0.0, 0.102)]
_PITCHER = [(0.0, 0.0), (0.055, 0.0), (0.06, 0.06), (0.058, 0.19), (0.05, 0.235), (0.052, 0.24), (0.048, 0.24), (0.046, 0.235), (0.054, 0.19), (0.056, 0.06), (0.051, 0.004), (0.0, 0.004)]
_STACKING_CUP = [(0.0, 0.0), (0.03, 0.0), (0.045, 0.06), (0.042, 0.06), (0.027, 0.003), (0.0, 0.003)]
_JAR = [(0.0, 0.0), (0.034, 0.0), (0.04, 0.008), (0.04, 0.075), (0.03, 0.085), (0.03, 0.095), (0.0, 0.095)]


def tube(inner: float, outer: float, height: float, segments: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """A hollow cylinder (a roll of tape) standing on z = 0: radii ``inner`` < ``outer``, ``height`` tall."""
    theta = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    rings = [(outer, 0.0), (outer, height), (inner, height), (inner, 0.0)]  # the section, round once
    vertices = np.concatenate([np.c_[r * ring, np.full(segments, z)] for r, z in rings])
    triangles = []
    for k in range(4):
        a, b = k * segments, ((k + 1) % 4) * segments
        for j in range(segments):
            j1 = (j + 1) % segments
            triangles += [[a + j, a + j1, b + j1], [a + j, b + j1, b + j]]
    return vertices, _outward(vertices, np.asarray(triangles))


_WINE_GLASS = [(0.0, 0.0), (0.035, 0.0), (0.035, 0.004), (0.005, 0.01), (0.004, 0.08), (0.028, 0.095), (0.04, 0.13), (0.039, 0.175), (0.036, 0.175), (0.037, 0.13), (0.026, 0.1), (0.0, 0.09)]


def _outward(v: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Triangles flipped, if need be, so that the enclosed volume is positive (normals outward)."""
    volume = np.einsum("ij,ij->i", v[t[:, 0]], np.cross(v[t[:, 1]], v[t[:, 2]])).sum() / 6.0
    return t if volume > 0 else t[:, ::-1].copy()


SHAPES = {
    "sugar_box": lambda: box(0.09, 0.038, 0.175),
    "pudding_box": lambda: box(0.11, 0.089, 0.035),
    "cube_72mm": lambda: box(0.072, 0.072, 0.072),
    "tuna_can": lambda: cylinder(0.0425, 0.033),
    "chips_can_slim": lambda: cylinder(0.033, 0.2),
    "marker": lambda: cylinder(0.009, 0.12),
    "ball_64mm": lambda: sphere(0.032),
    "bottle": lambda: revolve(_BOTTLE),
    "cup": lambda: revolve(_CUP),
    "bowl": lambda: revolve(_BOWL),
}
# Written only when asked for by name (the default set, and every figure measured on it, stays the ten above).
EXTRA_SHAPES = {
    "round_bowl": round_bowl,
    "mug": mug,
    # two sets of shapes measured after the fact (docs/evaluation.md, "Shapes not tuned on")
    "lemon": lambda: _ellipsoid(0.027, 0.035),
    "apple": lambda: _ellipsoid(0.038, 0.036),
    "pear": lambda: revolve(_PEAR),
    "wood_block": lambda: box(0.085, 0.085, 0.2),
    "foam_brick": lambda: box(0.05, 0.075, 0.05),
    "drill": drill,
    "hammer": hammer,
    "spray_bottle": spray_bottle,
    "c_clamp": c_clamp,
    "cross": lambda: _merged(box(0.16, 0.035, 0.035), _moved(box(0.035, 0.16, 0.035), (0.0, 0.0, 0.0005))),
    "t_bar": lambda: _merged(box(0.2, 0.03, 0.03), _moved(box(0.03, 0.12, 0.03), (0.085, 0.0, 0.0005))),
    "jar": lambda: revolve(_JAR),
    # a third set (seed 9), written after session 14: YCB-Video objects the others lack, and more
    "pitcher_base": pitcher_base,
    "bleach_cleanser": bleach_cleanser,
    "spring_clamp": spring_clamp,
    "screwdriver": screwdriver,
    "stacking_cup": lambda: revolve(_STACKING_CUP),
    "padlock": padlock,
    # a fourth set (seed 10), written in session 19 after its two changes, never tuned on
    "star3": lambda: _merged(*[_moved(_turned(_moved(box(0.09, 0.032, 0.03), (0.045, 0.0, 0.0)), a), (0.0, 0.0, 0.0005 * i)) for i, a in enumerate((0.0, 120.0, 240.0))]),
    "l_bracket": lambda: _merged(_moved(box(0.14, 0.03, 0.035), (0.055, 0.0, 0.0)), _moved(box(0.03, 0.11, 0.035), (0.0, 0.04, 0.0005))),
    "u_shape": lambda: _merged(box(0.12, 0.028, 0.032), *[_moved(box(0.028, 0.09, 0.032), (x, 0.045, 0.0005)) for x in (-0.046, 0.046)]),
    "dumbbell": dumbbell,
    "wrench": lambda: _merged(box(0.18, 0.024, 0.022), _moved(box(0.045, 0.05, 0.022), (0.09, 0.0, 0.0005)), _moved(box(0.04, 0.045, 0.022), (-0.09, 0.0, 0.0005))),
    "vase": lambda: revolve([(0.0, 0.0), (0.035, 0.0), (0.045, 0.05), (0.03, 0.14), (0.022, 0.18), (0.026, 0.2), (0.0, 0.2)]),
    # a fifth set (seed 11), written at the start of session 20, before any change of that session
    "wine_glass": lambda: revolve(_WINE_GLASS),
    "tape_roll": lambda: tube(0.038, 0.05, 0.048),
    "tri_prism": lambda: revolve([(0.0, 0.0), (0.022, 0.0), (0.022, 0.2), (0.0, 0.2)], segments=3),
    "hex_tin": lambda: revolve([(0.0, 0.0), (0.035, 0.0), (0.035, 0.12), (0.0, 0.12)], segments=6),
    "cone": lambda: revolve([(0.0, 0.0), (0.045, 0.0), (0.008, 0.13), (0.0, 0.13)]),
    "flashlight": lambda: revolve([(0.0, 0.0), (0.016, 0.0), (0.016, 0.15), (0.024, 0.16), (0.024, 0.2), (0.0, 0.2)]),
    # a sixth set (seed 12), written in session 22: everyday objects of a kitchen and a bathroom,
    # chosen to be ordinary rather than hard, measured once before any change was made on it
    "soda_can": lambda: revolve([(0.0, 0.0), (0.026, 0.0), (0.033, 0.012), (0.033, 0.11), (0.027, 0.122), (0.0, 0.122)]),
    "egg": lambda: _ellipsoid(0.022, 0.029),
    "soap_bar": lambda: _loft([(0.0, 0.0, 0.0), (0.045, 0.03, 0.0), (0.045, 0.03, 0.03), (0.0, 0.0, 0.03)]),
    "cereal_box": lambda: box(0.16, 0.06, 0.23),
    "pill_bottle": lambda: revolve([(0.0, 0.0), (0.02, 0.0), (0.02, 0.06), (0.021, 0.062), (0.021, 0.075), (0.0, 0.075)]),
    "squeeze_bottle": lambda: _loft(
        [(0.0, 0.0, 0.0), (0.035, 0.022, 0.0), (0.035, 0.022, 0.15), (0.02, 0.015, 0.175), (0.012, 0.012, 0.19), (0.0, 0.0, 0.19)], exponent=2.0
    ),
}


def write_ply(path: Path, vertices: np.ndarray, triangles: np.ndarray) -> None:
    """Write an ASCII PLY of the vertices (m) and triangles."""
    header = (
        f"ply\nformat ascii 1.0\nelement vertex {len(vertices)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(triangles)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    body = "\n".join(f"{x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices)
    faces = "\n".join(f"3 {a} {b} {c}" for a, b, c in triangles)
    path.write_text(header + body + "\n" + faces + "\n")


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    known = {**SHAPES, **EXTRA_SHAPES}
    if not args or any(name not in known for name in args[1:]):
        print(f"usage: python -m benchmarks.shapes OUT_DIR [NAME ...]  (names: {', '.join(known)}; default: the first {len(SHAPES)})", file=sys.stderr)
        return 2
    out = Path(args[0])
    out.mkdir(parents=True, exist_ok=True)
    chosen = {name: known[name] for name in args[1:]} if len(args) > 1 else SHAPES
    for name, make in chosen.items():
        write_ply(out / f"{name}.ply", *make())
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    log.info("wrote %d meshes to %s", len(chosen), out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

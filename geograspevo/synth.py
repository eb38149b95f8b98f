"""Synthetic tabletop scenes with ground truth, for evaluating grasp detection.

Given a folder of object meshes (OBJ, PLY or STL, metres), :func:`make_scenes` builds a
reproducible series of scenes: one to several meshes resting stably and apart on a table,
seen by a pinhole camera from a random viewpoint above it, rendered to a depth image with
Open3D's ``RaycastingScene`` (CPU, no window), with a documented depth-noise model
(:class:`NoiseParams`).

Frames
------
object frame
    The mesh file's axes, with the origin moved to the centre of mass (the volume centroid
    of the mesh's convex hull, see :func:`stable_poses`). ``MeshObject.vertices`` are in it.
table frame
    z up, origin at the centre of the table top (also the centre of the placement disc);
    the table top is the plane z = 0.
camera optical frame
    x right, y down, z forward, as everywhere in :mod:`geograspevo.io`. Depth is the z
    coordinate (not the ray length), so :func:`geograspevo.io.depth_to_points` inverts it.

Everything random is drawn from one ``numpy.random.Generator``: a scene is a pure function
of the meshes, the parameters and the seed.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ._o3d import o3d
from .errors import ConfigError, GeometryError, InputError
from .io import Intrinsics

__all__ = [
    "NoiseParams",
    "SceneParams",
    "MeshObject",
    "PlacedObject",
    "SyntheticScene",
    "MESH_SUFFIXES",
    "load_meshes",
    "load_mesh",
    "mesh_object",
    "stable_poses",
    "render_depth",
    "apply_depth_noise",
    "depth_edges",
    "make_scene",
    "make_scenes",
]

log = logging.getLogger(__name__)

MESH_SUFFIXES = (".obj", ".ply", ".stl")
MAX_EXTENT_M = 2.0  # a mesh larger than this is probably in millimetres
TABLE_ID = 0  # label of table pixels; object k (1-based) has label k, no hit is -1
NO_HIT = -1


# --------------------------------------------------------------------------- parameters


@dataclass(frozen=True)
class NoiseParams:
    """Depth noise of a structured-light (Kinect-type) sensor, applied to the clean depth.

    The model, per pixel with clean z-depth ``z`` (metres) and incidence angle ``theta``
    (between the viewing ray and the surface normal; 0 = head-on), in this order:

    1. **Axial Gaussian noise**: ``z' = z + N(0, sigma(z)^2)`` with
       ``sigma(z) = sigma_base_m + sigma_quad * (z - 0.4)^2``, the empirical axial-noise
       model of a Kinect v1 for incidence angles of 10 to 60 degrees in

           C. V. Nguyen, S. Izadi, D. Lovell, "Modeling Kinect Sensor Noise for Improved 3D
           Reconstruction and Tracking", Proc. 3DIMPVT 2012, pp. 524-530,
           doi:10.1109/3DIMPVT.2012.84 (their fit: 0.0012 + 0.0019 (z - 0.4)^2 m).

       That paper's extra axial term for grazing angles (above 60 degrees) and its lateral
       noise are not modelled: grazing pixels are dropped instead (step 3), and depth
       images are not resampled laterally.
    2. **Quantisation**: ``z'`` is rounded to a multiple of ``quantisation_m`` (1 mm: the
       resolution of a uint16 millimetre depth PNG; 0 disables). Applied after the noise, as
       a sensor would.
    3. **Grazing dropout**: the pixel is invalid (0) with probability
       ``clip((theta - grazing_start_deg) / (grazing_end_deg - grazing_start_deg), 0, 1)``:
       never below ``grazing_start_deg``, always above ``grazing_end_deg``. (Kinect-type
       sensors lose the projected pattern on surfaces seen nearly edge-on.)
    4. **Edge dropout**: a valid pixel whose clean depth differs from one of its 4-neighbours
       by more than ``edge_jump_m``, or whose 4-neighbour has no surface, is invalid with
       probability ``edge_dropout`` (pixels on both sides of a depth discontinuity, like the
       holes along silhouettes of real depth images).

    Pixels that see no surface stay 0. The noise values and the two dropout draws are three
    (H, W) arrays from the scene's generator, in that order, so the result is reproducible.

    Attributes
    ----------
    sigma_base_m : float
        Axial standard deviation at 0.4 m (metres).
    sigma_quad : float
        Growth of the standard deviation, metres per metre squared of ``(z - 0.4)``.
    quantisation_m : float
        Depth step in metres; 0 disables quantisation.
    grazing_start_deg, grazing_end_deg : float
        Incidence angles (degrees) between which the dropout probability ramps from 0 to 1.
    edge_jump_m : float
        Depth difference to a 4-neighbour that makes a pixel an edge pixel (metres).
    edge_dropout : float
        Probability that an edge pixel is dropped, in [0, 1].
    enabled : bool
        False: the noisy depth is a copy of the clean depth.
    """

    sigma_base_m: float = 0.0012
    sigma_quad: float = 0.0019
    quantisation_m: float = 0.001
    grazing_start_deg: float = 70.0
    grazing_end_deg: float = 85.0
    edge_jump_m: float = 0.02
    edge_dropout: float = 0.5
    enabled: bool = True

    def __post_init__(self) -> None:
        for key in ("sigma_base_m", "sigma_quad", "quantisation_m"):
            _check_number(f"noise.{key}", getattr(self, key), low=0.0)
        _check_number("noise.edge_jump_m", self.edge_jump_m, low=0.0, open_low=True)
        _check_number("noise.edge_dropout", self.edge_dropout, low=0.0, high=1.0)
        _check_number("noise.grazing_start_deg", self.grazing_start_deg, low=0.0, high=90.0)
        _check_number("noise.grazing_end_deg", self.grazing_end_deg, low=0.0, high=90.0)
        if self.grazing_end_deg < self.grazing_start_deg:
            raise ConfigError(
                f"noise: grazing_end_deg {self.grazing_end_deg} must be >= grazing_start_deg {self.grazing_start_deg}"
            )

    def sigma_m(self, depth_m: np.ndarray | float) -> np.ndarray:
        """Axial noise standard deviation (metres) at z-depth ``depth_m`` (metres), any shape."""
        z = np.asarray(depth_m, dtype=np.float64)
        return self.sigma_base_m + self.sigma_quad * (z - 0.4) ** 2


@dataclass(frozen=True)
class SceneParams:
    """How :func:`make_scene` lays out objects, places the camera and renders.

    Attributes
    ----------
    n_objects : (int, int)
        Inclusive range of the number of objects; fewer are placed when they do not fit.
    distance_m : (float, float)
        Range of the distance from the camera centre to the point it looks at (metres).
    elevation_deg : (float, float)
        Range of the angle between the optical axis and the table plane (degrees).
    width, height : int
        Image size in pixels.
    fx, fy : float
        Focal lengths in pixels; the principal point is the image centre
        ``((width - 1) / 2, (height - 1) / 2)``.
    table_size_m : (float, float)
        Table top size along the table x and y axes (metres). The table is rendered as its
        top face only, the rectangle z = 0: the sides of a box would be seen past the table
        edge as pixels labelled "table" that are not on its plane.
    placement_radius_m : float
        Object positions (centres of their footprint circles) are uniform in a disc of this
        radius around the table centre.
    min_gap_m : float
        Minimum horizontal gap between the footprint circles of two objects (metres).
    noise : NoiseParams
        Depth noise model.
    look_at_jitter_m : float
        Standard deviation (metres, per table axis x and y) of the point the camera looks at,
        around the table centre.
    max_roll_deg : float
        The camera rolls about its optical axis by a uniform angle in
        [-max_roll_deg, max_roll_deg], so that its x axis is not parallel to the table.
    max_placement_tries : int
        Random positions tried per object before it is left out.
    """

    n_objects: tuple[int, int] = (1, 3)
    distance_m: tuple[float, float] = (0.4, 1.2)
    elevation_deg: tuple[float, float] = (20.0, 80.0)
    width: int = 640
    height: int = 480
    fx: float = 600.0
    fy: float = 600.0
    table_size_m: tuple[float, float] = (1.2, 1.0)
    placement_radius_m: float = 0.25
    min_gap_m: float = 0.03
    noise: NoiseParams = field(default_factory=NoiseParams)
    look_at_jitter_m: float = 0.02
    max_roll_deg: float = 10.0
    max_placement_tries: int = 100

    def __post_init__(self) -> None:
        lo, hi = _check_range("n_objects", self.n_objects, low=1)
        if int(lo) != lo or int(hi) != hi:
            raise ConfigError(f"n_objects: expected integers, got {self.n_objects!r}")
        _check_range("distance_m", self.distance_m, low=0.0, open_low=True)
        _check_range("elevation_deg", self.elevation_deg, low=0.0, high=90.0, open_low=True)
        if not isinstance(self.table_size_m, (tuple, list)) or len(self.table_size_m) != 2:
            raise ConfigError(f"table_size_m: expected (x, y) sizes, got {self.table_size_m!r}")
        for i, size in enumerate(self.table_size_m):
            _check_number(f"table_size_m[{i}]", size, low=0.0, open_low=True)
        for key in ("width", "height", "max_placement_tries"):
            value = getattr(self, key)
            if not isinstance(value, (int, np.integer)) or value <= 0:
                raise ConfigError(f"{key}: expected a positive integer, got {value!r}")
        for key in ("fx", "fy"):
            _check_number(key, getattr(self, key), low=0.0, open_low=True)
        for key in ("placement_radius_m", "min_gap_m", "look_at_jitter_m"):
            _check_number(key, getattr(self, key), low=0.0)
        _check_number("max_roll_deg", self.max_roll_deg, low=0.0, high=180.0)
        if not isinstance(self.noise, NoiseParams):
            raise ConfigError(f"noise: expected NoiseParams, got {type(self.noise).__name__}")

    def intrinsics(self) -> Intrinsics:
        """The pinhole camera, principal point at the image centre."""
        return Intrinsics(
            self.width, self.height, float(self.fx), float(self.fy), (self.width - 1) / 2.0, (self.height - 1) / 2.0
        )


def _check_number(key: str, value: Any, low: float | None = None, high: float | None = None, open_low: bool = False):
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{key}: expected a number, got {value!r}") from None
    bad_low = low is not None and (number <= low if open_low else number < low)
    if not math.isfinite(number) or bad_low or (high is not None and number > high):
        lower = f"{'(' if open_low else '['}{low if low is not None else '-inf'}"
        bounds = f"{lower}, {high if high is not None else 'inf'}]"
        raise ConfigError(f"{key}: expected a number in {bounds}, got {value!r}")
    return number


def _check_range(key: str, pair: Any, **bounds: Any) -> tuple[float, float]:
    try:
        lo, hi = pair
    except (TypeError, ValueError):
        raise ConfigError(f"{key}: expected a (min, max) pair, got {pair!r}") from None
    lo, hi = _check_number(f"{key}[0]", lo, **bounds), _check_number(f"{key}[1]", hi, **bounds)
    if lo > hi:
        raise ConfigError(f"{key}: min {lo} must not exceed max {hi}")
    return lo, hi


# --------------------------------------------------------------------------- meshes


@dataclass(frozen=True, eq=False)
class MeshObject:
    """One object mesh, ready to be placed.

    Attributes
    ----------
    name : str
        The file stem (e.g. ``"ycb_003_cracker_box"``), or the file name when two files of the
        folder share a stem.
    vertices : (V, 3) float64
        Object frame, metres: the file's axes, origin at the centre of mass (the convex
        hull's volume centroid). Read-only.
    triangles : (T, 3) int64
        Vertex indices. Read-only.
    stable_poses : tuple of ((3, 3) float64, float)
        Resting poses from :func:`stable_poses`, most probable first: a rotation that puts
        the mesh on a resting face with +z up (translate by ``-min z`` of the rotated
        vertices to put its lowest point on z = 0), and the probability of landing in it.
    source : str
        The file it was loaded from, or ``"<array>"``.
    """

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    stable_poses: tuple[tuple[np.ndarray, float], ...]
    source: str = "<array>"

    @property
    def extent_m(self) -> np.ndarray:
        """(3,) size of the axis-aligned bounding box in the object frame (metres)."""
        return np.ptp(self.vertices, axis=0)


def load_meshes(folder: str | Path) -> list[MeshObject]:
    """Load every ``.obj``, ``.ply`` and ``.stl`` mesh of a folder, sorted by file name.

    A folder with no mesh file of its own is taken as one subfolder per object, as YCB is
    distributed (``002_master_chef_can/google_16k/...``): each subfolder holding a mesh file at
    any depth is one object, named after the subfolder. Of its mesh files (YCB ships one shape
    in several formats and resolutions, and point clouds) the first that holds triangles is
    loaded, in this order: YCB's ``google_16k``, ``google_64k``, ``google_512k``, ``poisson``,
    ``tsdf``, then any other, the shallowest first, then by path. Hidden files and folders and
    ``__MACOSX`` are left out. Stable poses are computed here, once per mesh.

    Parameters
    ----------
    folder : str or Path
        Any folder of triangle meshes in metres, or of one subfolder per object.

    Returns
    -------
    list of MeshObject

    Raises
    ------
    InputError
        The folder is missing or holds no mesh, or a mesh is unreadable, empty, degenerate
        or implausibly large (extent > 2 m: probably millimetres).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError("not a folder", source=str(folder))
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MESH_SUFFIXES)
    if files:
        meshes = [load_mesh(path) for path in files]
        stems = [m.name for m in meshes]
        # Two files of one name (cup.obj and cup.ply) would merge in every per-object table.
        return [replace(m, name=path.name) if stems.count(m.name) > 1 else m for m, path in zip(meshes, files)]
    subfolders = sorted(p for p in folder.iterdir() if p.is_dir() and not _skipped(p.name))
    objects = [(sub.name, _object_meshes(sub)) for sub in subfolders]
    objects = [(name, found) for name, found in objects if found]
    if not objects:
        raise InputError(f"no mesh files ({', '.join(MESH_SUFFIXES)}) in the folder or in its subfolders", source=str(folder))
    return [_first_mesh(name, found) for name, found in objects]


# A YCB object folder's versions of its shape, best first; any other folder comes after them.
_MESH_FOLDERS = ("google_16k", "google_64k", "google_512k", "poisson", "tsdf")


def _skipped(name: str) -> bool:
    """A hidden file or folder, or what unzipping on a Mac leaves: no object's mesh."""
    return name.startswith(".") or name == "__MACOSX"


def _object_meshes(folder: Path) -> list[Path]:
    """The mesh files of a one-object subfolder, at any depth (hidden ones left out), best first:
    YCB's versions in :data:`_MESH_FOLDERS` order, then the shallowest, then by path."""
    def rank(path: Path) -> tuple:
        parts = path.relative_to(folder).parts
        known = [_MESH_FOLDERS.index(part) for part in parts[:-1] if part in _MESH_FOLDERS]
        return (min(known) if known else len(_MESH_FOLDERS), len(parts), path.relative_to(folder).as_posix())

    found = [
        p for p in folder.rglob("*")
        if p.is_file() and p.suffix.lower() in MESH_SUFFIXES and not any(_skipped(part) for part in p.relative_to(folder).parts)
    ]
    return sorted(found, key=rank)


def _first_mesh(name: str, paths: list[Path]) -> MeshObject:
    """The first of an object's mesh files (best first) that holds triangles, named ``name``: a
    YCB object folder also holds point clouds (``clouds/merged_cloud.ply``). Raises the first
    file's error when none does."""
    first_error = None
    for path in paths:
        try:
            mesh = load_mesh(path)
        except InputError as error:
            first_error = first_error or error
            log.debug("object %s: %s skipped (%s)", name, path, error)
            continue
        log.debug("object %s: mesh %s", name, path)
        return replace(mesh, name=name)
    raise first_error


def load_mesh(path: str | Path) -> MeshObject:
    """Load one OBJ, PLY or STL triangle mesh (metres); see :func:`load_meshes`.

    Raises
    ------
    InputError
        Missing, unreadable, without triangles, degenerate or implausibly scaled.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("mesh file not found", source=str(path))
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise InputError(f"unsupported mesh type {path.suffix!r}", source=str(path), hint="use OBJ, PLY or STL")
    lib = o3d()
    # OBJ files without their .mtl make the loader warn; the geometry is all we need.
    with lib.utility.VerbosityContextManager(lib.utility.VerbosityLevel.Error):
        mesh = lib.io.read_triangle_mesh(str(path), enable_post_processing=False)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    triangles = np.asarray(mesh.triangles, dtype=np.int64)
    if path.suffix.lower() == ".obj" and triangles.shape[0] == 0:  # Open3D skips polygons: fan them
        vertices, triangles = _obj_polygons(path)
    if vertices.shape[0] == 0 or triangles.shape[0] == 0:
        raise InputError("unreadable mesh or no triangles in it", source=str(path))
    return mesh_object(vertices, triangles, name=path.stem, source=str(path))


def _obj_polygons(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The vertices and faces of an OBJ file whose faces are polygons (quads, ...), each face
    split into a fan of triangles; ``(0, 3)`` arrays when it has none or is malformed."""
    vertices, triangles = [], []
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            for line in fh:
                words = line.split()
                if not words:
                    continue
                if words[0] == "v" and len(words) >= 4:
                    vertices.append([float(w) for w in words[1:4]])
                elif words[0] == "f" and len(words) >= 4:
                    ids = [int(w.split("/")[0]) for w in words[1:]]
                    ids = [i - 1 if i > 0 else len(vertices) + i for i in ids]  # 1-based, or relative
                    triangles.extend([ids[0], ids[j], ids[j + 1]] for j in range(1, len(ids) - 1))
    except ValueError:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if t.size and (t.min() < 0 or t.max() >= v.shape[0]):
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return v, t


def mesh_object(vertices: np.ndarray, triangles: np.ndarray, name: str = "mesh", source: str = "<array>") -> MeshObject:
    """Validate a triangle mesh, centre it on its centre of mass and compute its stable poses.

    Parameters
    ----------
    vertices : (V, 3) float
        Metres, any frame.
    triangles : (T, 3) int
        Indices into ``vertices``. Unreferenced vertices are dropped.
    name, source : str
        Stored in the result; ``source`` prefixes error messages.

    Raises
    ------
    InputError
        Wrong shapes, non-finite vertices, bad indices, a flat or implausibly large mesh.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    triangles = np.asarray(triangles)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or vertices.shape[0] < 4:
        raise InputError(f"expected at least 4 vertices with shape (V, 3), got {vertices.shape}", source=source)
    if triangles.ndim != 2 or triangles.shape[1] != 3 or triangles.shape[0] == 0:
        raise InputError(f"expected triangles with shape (T, 3), got {triangles.shape}", source=source)
    if not np.issubdtype(triangles.dtype, np.integer):
        raise InputError(f"expected integer triangle indices, got {triangles.dtype}", source=source)
    if triangles.min() < 0 or triangles.max() >= vertices.shape[0]:
        raise InputError(f"triangle indices must be in [0, {vertices.shape[0] - 1}]", source=source)
    used, triangles = np.unique(triangles.astype(np.int64), return_inverse=True)
    vertices = vertices[used]
    triangles = triangles.reshape(-1, 3)
    if not np.isfinite(vertices).all():
        raise InputError("mesh has non-finite vertex coordinates", source=source)
    extent = float(np.ptp(vertices, axis=0).max())
    if extent > MAX_EXTENT_M:
        raise InputError(
            f"mesh extent {extent:.3g} is implausible for a graspable object in metres (max {MAX_EXTENT_M} m)",
            source=source,
            hint="the mesh is probably in millimetres: scale it by 0.001",
        )
    try:
        hull = _hull(vertices)
    except GeometryError as err:
        raise InputError(err.message, source=source) from None
    vertices = vertices - _hull_centroid(vertices, hull)
    poses = tuple((_readonly(rotation), float(p)) for rotation, p in stable_poses(vertices, triangles))
    return MeshObject(name, _readonly(vertices), _readonly(triangles), poses, source)


def _readonly(array: np.ndarray) -> np.ndarray:
    array = np.ascontiguousarray(array)
    array.setflags(write=False)
    return array


# --------------------------------------------------------------------------- stable poses


def _hull(points: np.ndarray) -> ConvexHull:
    try:
        return ConvexHull(points)
    except (QhullError, ValueError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else "qhull failed"
        raise GeometryError(f"mesh is flat or degenerate, no 3-D convex hull ({first})") from None


def _hull_centroid(points: np.ndarray, hull: ConvexHull) -> np.ndarray:
    """Volume centroid of the convex hull: tetrahedra from an interior point to each facet."""
    ref = points[hull.vertices].mean(axis=0)
    tri = points[hull.simplices]  # (F, 3, 3)
    volume = np.abs(np.einsum("ij,ij->i", tri[:, 0] - ref, np.cross(tri[:, 1] - ref, tri[:, 2] - ref))) / 6.0
    centroids = (tri.sum(axis=1) + ref) / 4.0
    return (volume[:, None] * centroids).sum(axis=0) / volume.sum()


def _solid_angles(tri: np.ndarray, apex: np.ndarray) -> np.ndarray:
    """(F,) solid angles of (F, 3, 3) triangles seen from ``apex`` (Van Oosterom & Strackee 1983)."""
    r = tri - apex
    n = np.linalg.norm(r, axis=2)
    triple = np.abs(np.einsum("ij,ij->i", r[:, 0], np.cross(r[:, 1], r[:, 2])))
    dot = lambda i, j: np.einsum("ij,ij->i", r[:, i], r[:, j])  # noqa: E731
    denom = n[:, 0] * n[:, 1] * n[:, 2] + dot(0, 1) * n[:, 2] + dot(0, 2) * n[:, 1] + dot(1, 2) * n[:, 0]
    return 2.0 * np.arctan2(triple, denom)


def _merge_coplanar(
    normals: np.ndarray, areas: np.ndarray, neighbors: np.ndarray, tol_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """Group index (F,) per hull facet and seed facet (G,) per group, by region growing.

    Groups grow over adjacent facets, seeded from the largest facet not yet grouped.

    A facet joins a group when its normal is within ``tol_deg`` of the group's seed normal
    (the seed, not the neighbour, so that a finely tessellated curved surface does not merge
    into one face).
    """
    cos_tol = math.cos(math.radians(tol_deg))
    group = np.full(normals.shape[0], -1, dtype=np.int64)
    seeds = []
    adjacency = neighbors.tolist()
    for seed in np.argsort(-areas, kind="stable").tolist():
        if group[seed] >= 0:
            continue
        g = len(seeds)
        seeds.append(seed)
        close = (normals @ normals[seed]) >= cos_tol  # (F,) candidates for this group
        group[seed] = g
        stack = [seed]
        while stack:
            for j in adjacency[stack.pop()]:
                if group[j] < 0 and close[j]:
                    group[j] = g
                    stack.append(j)
    return group, np.asarray(seeds, dtype=np.int64)


def _plane_basis(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two (G, 3) unit vectors spanning the planes orthogonal to (G, 3) unit normals."""
    helper = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(normals, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(normals, e1)


def _rotation_normal_to_down(normal: np.ndarray) -> np.ndarray:
    """(3, 3) rotation taking the unit vector ``normal`` to -z (Rodrigues).

    For a normal in the upper half, a half turn about x first brings it to the lower half,
    where the formula is well conditioned (``1 + cos`` is not small).
    """
    a = np.asarray(normal, dtype=np.float64)
    a = a / np.linalg.norm(a)
    flip = np.diag([1.0, -1.0, -1.0]) if a[2] > 0 else np.eye(3)
    a = flip @ a
    v = np.array([-a[1], a[0], 0.0])  # a x (-z)
    c = -a[2]  # a . (-z) >= 0
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return (np.eye(3) + vx + vx @ vx / (1.0 + c)) @ flip


def stable_poses(
    vertices: np.ndarray, triangles: np.ndarray | None = None, coplanar_tol_deg: float = 2.0
) -> list[tuple[np.ndarray, float]]:
    """Quasi-static resting poses of a rigid mesh dropped on a plane, with their probabilities.

    The model (Goldberg et al., "Part pose statistics: estimators and experiments", IEEE
    Trans. Robotics and Automation 15(5), 1999):

    - The object rests on a face of its convex hull. Hull facets are merged into faces by
      normal (region growing, within ``coplanar_tol_deg`` of the face's largest facet).
    - The centre of mass is the hull's volume centroid: well defined for the open,
      non-watertight meshes of scanned objects, and exact for convex solids.
    - A face is **stable** when the centre of mass projects (along the face normal) strictly
      inside the convex polygon of the face's vertices.
    - Each face is reached with a probability equal to the **solid angle** it subtends at the
      centre of mass over 4 pi (a uniformly random drop direction). An unstable face topples
      over its boundary edge closest to the projected centre of mass onto the adjacent face,
      which is lower (strictly, or the move is not taken), until a stable face is reached;
      its probability is added there. The probabilities of the stable faces sum to 1.
    - The rotation of a stable face puts it down: its outward normal maps to -z (the yaw
      about z is arbitrary; :func:`make_scene` draws a random one). When one hull facet of the face contains
      the projected centre of mass, its own normal is used, so that the object lies exactly
      on three hull vertices rather than tilted by up to ``coplanar_tol_deg``.

    There is always at least one pose (the lowest face, should rounding leave none stable).

    Parameters
    ----------
    vertices : (V, 3) float
        Metres, any frame.
    triangles : (T, 3) int, optional
        Only vertices they reference are used.
    coplanar_tol_deg : float
        Angle within which hull facets are merged into one face.

    Returns
    -------
    list of ((3, 3) float64, float)
        Rotation (object frame to a frame with +z up) and probability, most probable first.
        Translate the rotated vertices by ``-min z`` to put the lowest point at z = 0.

    Raises
    ------
    GeometryError
        The points are flat or degenerate (no 3-D hull).
    """
    points = np.asarray(vertices, dtype=np.float64)
    if triangles is not None:
        points = points[np.unique(np.asarray(triangles, dtype=np.int64))]
    hull = _hull(points)
    com = _hull_centroid(points, hull)
    simplices, neighbors = hull.simplices, hull.neighbors
    normals = hull.equations[:, :3]  # outward, unit
    tri = points[simplices]
    areas = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    omega = _solid_angles(tri, com)
    group, seeds = _merge_coplanar(normals, areas, neighbors, coplanar_tol_deg)
    n_groups = len(seeds)

    # Face normals (area-weighted) and the height of the centre of mass when resting on them.
    gnormal = np.zeros((n_groups, 3))
    np.add.at(gnormal, group, areas[:, None] * normals)
    weak = np.linalg.norm(gnormal, axis=1) < 1e-300  # only zero-area facets
    gnormal[weak] = normals[seeds[weak]]
    gnormal /= np.linalg.norm(gnormal, axis=1, keepdims=True)
    hull_pts = points[hull.vertices] - com
    height = (hull_pts @ gnormal.T).max(axis=0)  # (G,) support function
    gomega = np.bincount(group, weights=omega, minlength=n_groups)
    e1, e2 = _plane_basis(gnormal)

    # Stable faces: the centre of mass, projected, is inside the convex polygon of the face's
    # vertices iff every angular gap between the vertices seen from it is below pi (a vertex
    # right under it does not count: alone it would be a boundary contact).
    key = np.unique(group[:, None] * points.shape[0] + simplices)  # unique (group, vertex)
    g_of, v_of = key // points.shape[0], key % points.shape[0]
    rel = points[v_of] - com
    x2, y2 = np.einsum("ij,ij->i", rel, e1[g_of]), np.einsum("ij,ij->i", rel, e2[g_of])
    off_com = np.hypot(x2, y2) > 1e-12 * max(1.0, float(np.abs(hull_pts).max()))
    g_of, x2, y2 = g_of[off_com], x2[off_com], y2[off_com]
    angle = np.arctan2(y2, x2)
    order = np.lexsort((angle, g_of))
    g_sorted, a_sorted = g_of[order], angle[order]
    starts = np.flatnonzero(np.r_[True, g_sorted[1:] != g_sorted[:-1]])
    ends = np.r_[starts[1:], len(g_sorted)] - 1
    gaps = np.diff(a_sorted)
    gaps[g_sorted[1:] != g_sorted[:-1]] = 0.0
    max_gap = np.zeros(n_groups)
    np.maximum.at(max_gap, g_sorted[1:], gaps)
    wrap = a_sorted[starts] + 2.0 * np.pi - a_sorted[ends]
    np.maximum.at(max_gap, g_sorted[starts], wrap)
    stable = (max_gap < np.pi - 1e-9) & (np.bincount(g_of, minlength=n_groups) >= 3)

    # Toppling: an unstable face rolls over its boundary edge closest to the projected centre
    # of mass, onto the neighbouring face across it, if that one is lower.
    successor = np.arange(n_groups)
    rows = np.repeat(np.arange(len(simplices)), 3)
    opposite = np.tile(np.arange(3), len(simplices))
    across = neighbors[rows, opposite]
    boundary = (group[rows] != group[across]) & ~stable[group[rows]]
    boundary &= height[group[across]] < height[group[rows]] - 1e-12
    rows, opposite, across = rows[boundary], opposite[boundary], across[boundary]
    if rows.size:
        g = group[rows]
        a = points[simplices[rows, (opposite + 1) % 3]] - com
        b = points[simplices[rows, (opposite + 2) % 3]] - com
        a2 = np.stack([np.einsum("ij,ij->i", a, e1[g]), np.einsum("ij,ij->i", a, e2[g])], axis=1)
        b2 = np.stack([np.einsum("ij,ij->i", b, e1[g]), np.einsum("ij,ij->i", b, e2[g])], axis=1)
        ab = b2 - a2
        t = np.clip(-np.einsum("ij,ij->i", a2, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
        dist = np.linalg.norm(a2 + t[:, None] * ab, axis=1)
        pick = np.lexsort((dist, g))
        first = pick[np.r_[True, g[pick][1:] != g[pick][:-1]]]
        successor[g[first]] = group[across[first]]
    stuck = ~stable & (successor == np.arange(n_groups))
    if stuck.any():  # unstable with no lower neighbour: only by rounding; keep them as poses
        log.debug("%d unstable hull faces have no lower neighbour: kept as poses", int(stuck.sum()))
        stable |= stuck
    root = successor
    while True:  # pointer jumping; terminates because heights strictly decrease
        nxt = root[root]
        if np.array_equal(nxt, root):
            break
        root = nxt
    probability = np.bincount(root, weights=gomega, minlength=n_groups) / gomega.sum()

    # Resting normal: the hull facet of the face that contains the projected centre of mass.
    sink = _contains_projection(tri, normals, com)
    rest_normal = gnormal.copy()
    for g in np.flatnonzero(stable):
        members = np.flatnonzero((group == g) & sink)
        if members.size:
            rest_normal[g] = normals[members[np.argmax(areas[members])]]

    faces = np.flatnonzero(stable & (probability > 0))
    if faces.size == 0:
        faces = np.array([int(np.argmin(height))])
        probability[faces] = 1.0
    faces = faces[np.argsort(-probability[faces], kind="stable")]
    total = probability[faces].sum()
    return [(_rotation_normal_to_down(rest_normal[g]), float(probability[g] / total)) for g in faces]


def _contains_projection(tri: np.ndarray, normals: np.ndarray, point: np.ndarray) -> np.ndarray:
    """(F,) bool: ``point`` projected on each triangle's plane falls inside the triangle."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    signs = [np.einsum("ij,ij->i", np.cross(q - p, point - p), normals) for p, q in ((a, b), (b, c), (c, a))]
    scale = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    tol = -1e-12 * np.maximum(scale, 1e-300)
    return (signs[0] >= tol) & (signs[1] >= tol) & (signs[2] >= tol) & (scale > 0)


# --------------------------------------------------------------------------- scenes


@dataclass(frozen=True, eq=False)
class PlacedObject:
    """One mesh placed in a scene.

    Attributes
    ----------
    name : str
        The mesh name (``"table"`` for the table).
    mesh_index : int
        Index into the mesh list given to :func:`make_scene` (-1 for the table).
    vertices_cam : (V, 3) float64
        Vertices in the camera frame, metres.
    triangles : (T, 3) int64
    obj2cam : (4, 4) float64
        Object frame (centre of mass origin, see :class:`MeshObject`) to camera frame.
    pose_index : int
        Which of the mesh's ``stable_poses`` it rests in (-1 for the table).
    """

    name: str
    mesh_index: int
    vertices_cam: np.ndarray
    triangles: np.ndarray
    obj2cam: np.ndarray
    pose_index: int = -1


@dataclass(frozen=True, eq=False)
class SyntheticScene:
    """A rendered synthetic tabletop scene and its ground truth (camera frame, metres).

    Attributes
    ----------
    depth_m : (H, W) float64
        Noisy z-depth (see :class:`NoiseParams`), metres; 0 = invalid.
    depth_clean_m : (H, W) float64
        Exact z-depth of the first surface hit, metres; 0 = no surface.
    labels : (H, W) int64
        -1 no surface, 0 table, k = 1..K object ``objects[k - 1]`` (from the clean render).
    intrinsics : Intrinsics
    plane : (4,) float64
        Table top ``a x + b y + c z + d = 0`` in the camera frame, unit normal towards the
        camera (``d > 0`` is the camera's height above the table).
    objects : tuple of PlacedObject
        The placed objects, in label order.
    cam2table : (4, 4) float64
        Camera frame to table frame.
    seed : int or None
        The seed of the generator that made the scene (None when a Generator was passed).
    index : int or None
        Scene index in :func:`make_scenes`; the generator was then
        ``np.random.default_rng([seed, index])``, else ``np.random.default_rng(seed)``.
    table : PlacedObject
        The table top (the rectangle z = 0 of the table frame), in the camera frame.
    """

    depth_m: np.ndarray
    depth_clean_m: np.ndarray
    labels: np.ndarray
    intrinsics: Intrinsics
    plane: np.ndarray
    objects: tuple[PlacedObject, ...]
    cam2table: np.ndarray
    seed: int | None
    index: int | None = None
    table: PlacedObject | None = None

    def raycasting_scene(self):
        """A new ``open3d.t.geometry.RaycastingScene`` of the scene, in the camera frame.

        Geometry ids: ``k - 1`` is object k (``objects[k - 1]``, label k), and ``K`` (the
        number of objects) is the table. Built on each call (a few milliseconds), so that the
        scene stays an immutable value.
        """
        return _raycasting_scene(_geometries(self.objects, self.table))

    def to_dict(self) -> dict[str, Any]:
        """Ground truth as JSON-ready values (no images)."""
        visible = np.bincount(self.labels.reshape(-1) + 1, minlength=len(self.objects) + 2)
        return {
            "seed": self.seed,
            "index": self.index,
            "intrinsics": self.intrinsics.to_dict(),
            "plane": self.plane.tolist(),
            "cam2table": self.cam2table.tolist(),
            "table_visible_pixels": int(visible[1]),
            "objects": [
                {
                    "label": k + 1,
                    "name": obj.name,
                    "mesh_index": obj.mesh_index,
                    "pose_index": obj.pose_index,
                    "obj2cam": obj.obj2cam.tolist(),
                    "visible_pixels": int(visible[k + 2]),
                }
                for k, obj in enumerate(self.objects)
            ],
        }


def _geometries(objects: Sequence[PlacedObject], table: PlacedObject | None) -> list[tuple[np.ndarray, np.ndarray]]:
    geoms = [(obj.vertices_cam, obj.triangles) for obj in objects]
    if table is not None:
        geoms.append((table.vertices_cam, table.triangles))
    return geoms


def _raycasting_scene(geometries: Sequence[tuple[np.ndarray, np.ndarray]]):
    """A RaycastingScene of the meshes, in order: geometry id i is ``geometries[i]``."""
    lib = o3d()
    scene = lib.t.geometry.RaycastingScene()
    for i, (vertices, triangles) in enumerate(geometries):
        gid = scene.add_triangles(
            lib.core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32)),
            lib.core.Tensor(np.ascontiguousarray(triangles, dtype=np.uint32)),
        )
        if gid != i:  # Open3D numbers geometries 0, 1, ... in the order they are added
            raise RuntimeError(f"RaycastingScene gave geometry id {gid} to mesh {i}")
    return scene


@functools.lru_cache(maxsize=4)
def _camera_rays(intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-pixel ray directions ``(x, y, 1)`` of a camera (cached; read-only).

    Returns the (W,) x slopes ``(u - cx) / fx``, the (H,) y slopes ``(v - cy) / fy``, and the
    (H * W, 6) float32 rays (origin 0, direction) for ``RaycastingScene.cast_rays``.
    """
    xs = (np.arange(intrinsics.width, dtype=np.float64) - intrinsics.cx) / intrinsics.fx
    ys = (np.arange(intrinsics.height, dtype=np.float64) - intrinsics.cy) / intrinsics.fy
    rays = np.zeros((intrinsics.height, intrinsics.width, 6), dtype=np.float32)
    rays[:, :, 3] = xs[None, :]
    rays[:, :, 4] = ys[:, None]
    rays[:, :, 5] = 1.0
    rays = rays.reshape(-1, 6)
    for array in (xs, ys, rays):
        array.setflags(write=False)
    return xs, ys, rays


def render_depth(
    geometries: Sequence[tuple[np.ndarray, np.ndarray]], intrinsics: Intrinsics
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Render the z-depth of triangle meshes given in the camera frame.

    Open3D's ``RaycastingScene`` finds the first triangle hit per pixel (single precision);
    the depth is then recomputed in double precision as the intersection of the pixel ray
    with that triangle's plane, so depths are exact to ~1e-12 m for the float64 geometry.

    Parameters
    ----------
    geometries : sequence of ((V, 3) float, (T, 3) int)
        Vertices (camera frame, metres) and triangles of each mesh.
    intrinsics : Intrinsics
        The pinhole camera; pixel (u, v) looks along ``((u - cx) / fx, (v - cy) / fy, 1)``.

    Returns
    -------
    depth_m : (H, W) float64
        z-depth in metres, 0 where no surface is hit.
    geometry : (H, W) int64
        Index into ``geometries`` of the surface hit, -1 for none.
    incidence_rad : (H, W) float64
        Angle between the ray and the hit triangle's normal (either side), radians; pi/2
        where nothing is hit.
    """
    h, w = intrinsics.height, intrinsics.width
    xs, ys, rays = _camera_rays(intrinsics)
    scene = _raycasting_scene(geometries)
    hits = scene.cast_rays(o3d().core.Tensor(rays))
    geometry = hits["geometry_ids"].numpy().reshape(h, w).astype(np.int64)
    hit = geometry < len(geometries)  # misses are RaycastingScene.INVALID_ID = 2**32 - 1
    geometry[~hit] = NO_HIT
    # Per-triangle unit normals and plane offsets in double precision, once per triangle;
    # entry 0 is a dummy for the pixels without a hit.
    planes = [_triangle_planes(v, t) for v, t in geometries]
    normals = np.concatenate([np.zeros((1, 3))] + [n for n, _ in planes])
    offsets = np.concatenate([np.zeros(1)] + [o for _, o in planes])
    first_triangle = 1 + np.cumsum([0] + [len(t) for _, t in geometries])
    primitive = hits["primitive_ids"].numpy().reshape(h, w).astype(np.int64)
    tri = np.where(hit, first_triangle[np.maximum(geometry, 0)] + primitive, 0)
    normal = normals[tri]  # (H, W, 3)
    n_dot_d = normal[:, :, 0] * xs[None, :] + normal[:, :, 1] * ys[:, None] + normal[:, :, 2]  # d_z = 1
    t_hit = hits["t_hit"].numpy().reshape(h, w).astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = offsets[tri] / n_dot_d
        cos_inc = np.abs(n_dot_d) / np.sqrt(xs[None, :] ** 2 + ys[:, None] ** 2 + 1.0)
        # Degenerate triangles, or disagreement beyond single-precision rounding: keep Open3D's.
        exact = np.isfinite(z) & (np.abs(z - t_hit) <= 1e-5 * np.maximum(1.0, t_hit))
    depth = np.where(hit, np.where(exact, z, t_hit), 0.0)
    incidence = np.where(hit & (np.abs(normal).sum(axis=2) > 0), np.arccos(np.clip(cos_inc, 0.0, 1.0)), np.pi / 2)
    return depth, geometry, incidence


def _triangle_planes(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (T, 3) and offsets (T,) with ``normal . x = offset`` on each triangle.

    Zero-area triangles get a zero normal (and so a non-finite depth, i.e. the fallback).
    """
    corners = np.asarray(vertices, dtype=np.float64)[np.asarray(triangles, dtype=np.int64)]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
    return normal, np.einsum("ij,ij->i", normal, corners[:, 0])


def apply_depth_noise(
    depth_m: np.ndarray, incidence_rad: np.ndarray, noise: NoiseParams, rng: np.random.Generator
) -> np.ndarray:
    """Apply the depth noise model of :class:`NoiseParams` to a clean depth image.

    Parameters
    ----------
    depth_m : (H, W) float
        Clean z-depth in metres; 0 (or non-finite) = no surface.
    incidence_rad : (H, W) float
        Angle between the viewing ray and the surface normal, radians.
    noise : NoiseParams
    rng : numpy.random.Generator
        Draws three (H, W) arrays: the Gaussian noise, the grazing and the edge dropout.

    Returns
    -------
    (H, W) float64
        Noisy depth in metres, 0 = invalid.
    """
    depth = np.asarray(depth_m, dtype=np.float64)
    incidence = np.asarray(incidence_rad, dtype=np.float64)
    if incidence.shape != depth.shape or depth.ndim != 2:
        raise ValueError(f"expected two (H, W) images of one shape, got {depth.shape} and {incidence.shape}")
    valid = np.isfinite(depth) & (depth > 0)
    clean = np.where(valid, depth, 0.0)
    if not noise.enabled:
        return clean
    noisy = clean + noise.sigma_m(clean) * rng.standard_normal(depth.shape)
    if noise.quantisation_m > 0:
        noisy = np.round(noisy / noise.quantisation_m) * noise.quantisation_m
    start, end = np.radians(noise.grazing_start_deg), np.radians(noise.grazing_end_deg)
    if end > start:
        p_grazing = np.clip((incidence - start) / (end - start), 0.0, 1.0)
    else:
        p_grazing = (incidence >= start).astype(np.float64)
    drop = rng.random(depth.shape) < p_grazing
    drop |= depth_edges(clean, noise.edge_jump_m) & (rng.random(depth.shape) < noise.edge_dropout)
    return np.where(valid & ~drop & (noisy > 0), noisy, 0.0)


def depth_edges(depth_m: np.ndarray, jump_m: float) -> np.ndarray:
    """(H, W) bool: valid pixels whose depth differs from a 4-neighbour by more than ``jump_m``.

    A neighbour without a surface (depth 0) counts as a jump; the image border does not.
    """
    depth = np.asarray(depth_m, dtype=np.float64)
    valid = np.isfinite(depth) & (depth > 0)
    z = np.where(valid, depth, np.inf)
    edge = np.zeros(depth.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        dv = np.abs(z[1:] - z[:-1]) > jump_m  # inf - inf is nan: two empty pixels are no edge
        dh = np.abs(z[:, 1:] - z[:, :-1]) > jump_m
    edge[1:] |= dv
    edge[:-1] |= dv
    edge[:, 1:] |= dh
    edge[:, :-1] |= dh
    return edge & valid


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _transform(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def _inverse(matrix: np.ndarray) -> np.ndarray:
    inv = np.eye(4)
    inv[:3, :3] = matrix[:3, :3].T
    inv[:3, 3] = -matrix[:3, :3].T @ matrix[:3, 3]
    return inv


def _place_objects(
    meshes: Sequence[MeshObject], rng: np.random.Generator, params: SceneParams
) -> list[tuple[int, int, np.ndarray]]:
    """Random non-overlapping resting placements: (mesh index, pose index, obj2table 4x4).

    Each object rests on a random stable pose (drawn by probability) with a random yaw; its
    footprint is the circle around the centre of its rotated horizontal bounding box that
    holds all its vertices. Footprint centres are uniform in the placement disc; two
    footprints keep ``min_gap_m`` apart. An object that does not fit after
    ``max_placement_tries`` positions is left out.
    """
    lo, hi = params.n_objects
    count = int(rng.integers(int(lo), int(hi) + 1))
    chosen = rng.choice(len(meshes), size=count, replace=count > len(meshes))
    centres: list[np.ndarray] = []
    radii: list[float] = []
    placements = []
    for mesh_index in chosen:
        mesh = meshes[int(mesh_index)]
        probs = np.array([p for _, p in mesh.stable_poses])
        pose_index = int(rng.choice(len(probs), p=probs / probs.sum()))
        rotation = mesh.stable_poses[pose_index][0]
        rotated = mesh.vertices @ rotation.T
        foot_centre = 0.5 * (rotated[:, :2].min(axis=0) + rotated[:, :2].max(axis=0))
        radius = float(np.linalg.norm(rotated[:, :2] - foot_centre, axis=1).max())
        yaw = rng.uniform(0.0, 2.0 * np.pi)
        for _ in range(params.max_placement_tries):
            r = params.placement_radius_m * math.sqrt(rng.random())
            phi = rng.uniform(0.0, 2.0 * np.pi)
            xy = np.array([r * math.cos(phi), r * math.sin(phi)])
            if all(np.linalg.norm(xy - c) >= radius + rc + params.min_gap_m for c, rc in zip(centres, radii)):
                break
        else:
            log.debug("%s does not fit after %d tries: left out", mesh.name, params.max_placement_tries)
            continue
        rz = _rot_z(yaw)
        obj2table = np.eye(4)
        obj2table[:3, :3] = rz @ rotation
        obj2table[:3, 3] = np.r_[xy, 0.0] - rz @ np.r_[foot_centre, rotated[:, 2].min()]
        centres.append(xy)
        radii.append(radius)
        placements.append((int(mesh_index), pose_index, obj2table))
    return placements


def _sample_camera(rng: np.random.Generator, params: SceneParams) -> np.ndarray:
    """cam2table (4, 4) of a camera looking at a jittered table centre from above."""
    distance = rng.uniform(*params.distance_m)
    elevation = math.radians(rng.uniform(*params.elevation_deg))
    azimuth = rng.uniform(0.0, 2.0 * np.pi)
    roll = math.radians(rng.uniform(-params.max_roll_deg, params.max_roll_deg))
    target = np.r_[rng.normal(0.0, params.look_at_jitter_m, size=2), 0.0]
    ce = math.cos(elevation)
    offset = np.array([ce * math.cos(azimuth), ce * math.sin(azimuth), math.sin(elevation)])  # target to camera
    position = target + distance * offset
    forward = -offset
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:  # looking straight down
        right = np.array([math.cos(azimuth + np.pi / 2), math.sin(azimuth + np.pi / 2), 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    x_axis = math.cos(roll) * right + math.sin(roll) * down
    y_axis = -math.sin(roll) * right + math.cos(roll) * down
    cam2table = np.eye(4)
    cam2table[:3, :3] = np.stack([x_axis, y_axis, forward], axis=1)
    cam2table[:3, 3] = position
    return cam2table


def _table_mesh(size_m: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """The table top in the table frame: a rectangle at z = 0 centred on the origin (2 triangles)."""
    sx, sy = size_m[0] / 2.0, size_m[1] / 2.0
    vertices = np.array([[-sx, -sy, 0.0], [sx, -sy, 0.0], [sx, sy, 0.0], [-sx, sy, 0.0]])
    return vertices, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)


def make_scene(
    meshes: Sequence[MeshObject], rng: np.random.Generator | int, params: SceneParams = SceneParams()
) -> SyntheticScene:
    """Build and render one random tabletop scene.

    Draws, in order: the number of objects and which meshes (without replacement when there
    are enough), for each object its stable pose, yaw and position (see ``_place_objects``),
    then the camera (distance, elevation, azimuth, roll, look-at jitter), then the depth
    noise (:func:`apply_depth_noise`).

    Parameters
    ----------
    meshes : sequence of MeshObject
        From :func:`load_meshes` or :func:`mesh_object`.
    rng : numpy.random.Generator or int
        The generator, or a seed for ``np.random.default_rng``.
    params : SceneParams

    Returns
    -------
    SyntheticScene

    Raises
    ------
    InputError
        No meshes.
    """
    meshes = list(meshes)
    if not meshes:
        raise InputError("no meshes to place")
    seed = int(rng) if isinstance(rng, (int, np.integer)) else None
    rng = np.random.default_rng(rng)
    placements = _place_objects(meshes, rng, params)
    cam2table = _sample_camera(rng, params)
    table2cam = _inverse(cam2table)

    objects = []
    for mesh_index, pose_index, obj2table in placements:
        mesh = meshes[mesh_index]
        obj2cam = table2cam @ obj2table
        objects.append(
            PlacedObject(mesh.name, mesh_index, _transform(obj2cam, mesh.vertices), mesh.triangles, obj2cam, pose_index)
        )
    table_vertices, table_triangles = _table_mesh(params.table_size_m)
    table = PlacedObject("table", -1, _transform(table2cam, table_vertices), table_triangles, table2cam)

    intrinsics = params.intrinsics()
    depth_clean, geometry, incidence = render_depth(_geometries(objects, table), intrinsics)
    labels = np.where(geometry == len(objects), TABLE_ID, np.where(geometry >= 0, geometry + 1, NO_HIT))
    depth = apply_depth_noise(depth_clean, incidence, params.noise, rng)

    normal = table2cam[:3, 2]
    plane = np.r_[normal, -normal @ table2cam[:3, 3]]
    return SyntheticScene(
        depth_m=depth,
        depth_clean_m=depth_clean,
        labels=labels.astype(np.int64),
        intrinsics=intrinsics,
        plane=plane,
        objects=tuple(objects),
        cam2table=cam2table,
        seed=seed,
        table=table,
    )


def make_scenes(
    meshes: Sequence[MeshObject], n: int, seed: int, params: SceneParams = SceneParams()
) -> Iterator[SyntheticScene]:
    """Yield ``n`` scenes; scene ``i`` uses ``np.random.default_rng([seed, i])``.

    Each scene is reproducible on its own, whatever ``n`` and whichever scenes were made
    before it.
    """
    if int(n) != n or n < 0:
        raise ConfigError(f"n: expected a non-negative integer, got {n!r}")
    for i in range(int(n)):
        scene = make_scene(meshes, np.random.default_rng([int(seed), i]), params)
        yield replace(scene, seed=int(seed), index=i)



"""The dominant plane (table or floor): seeded RANSAC, least-squares refinement, and the
region above it where objects can be."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .geometry import take_rows, voxel_groups, voxel_means
from .params import PlaneParams

__all__ = ["Plane", "fit_plane", "signed_distance", "plane_basis"]

log = logging.getLogger(__name__)

_CHUNK = 16  # RANSAC hypotheses scored at once (16 x 20,000 distances stay in the cache)
_MAX_SCORED = 20_000  # points used to score hypotheses
_FOOTPRINT_TOL = 1e-12  # m: a point this close outside the grown footprint still counts as on it


@dataclass(frozen=True, eq=False)
class Plane:
    """Plane ``a x + b y + c z + d = 0`` with unit normal (a, b, c) towards the camera (d >= 0).

    Attributes
    ----------
    coefficients : (4,) float64
    inliers : (N,) bool
        Inlier mask over the points the plane was fitted to.
    hull_2d : (H, 2) float64 or None
        The inliers' convex hull in the plane's 2-D basis (see :func:`plane_basis`).
    """

    coefficients: np.ndarray
    inliers: np.ndarray
    hull_2d: np.ndarray | None = None

    @property
    def normal(self) -> np.ndarray:
        return self.coefficients[:3]

    @property
    def n_inliers(self) -> int:
        return int(self.inliers.sum())

    @property
    def area(self) -> float:
        """Area of the inliers' convex hull (m^2; 0 without one): the shoelace formula over
        ``hull_2d``, whose vertices Qhull lists in order round the hull."""
        if self.hull_2d is None or self.hull_2d.shape[0] < 3:
            return 0.0
        x, y = self.hull_2d[:, 0], self.hull_2d[:, 1]
        return float(0.5 * abs(x @ np.roll(y, -1) - y @ np.roll(x, -1)))

    def to_dict(self) -> dict:
        return {"coefficients": [round(float(c), 9) for c in self.coefficients], "n_inliers": self.n_inliers}

    def flipped(self) -> "Plane":
        """The same plane with its normal reversed (``-coefficients``). :func:`plane_basis` of
        ``-n`` is ``(-e1, e2)``, so the hull's first coordinate changes sign."""
        hull = None if self.hull_2d is None else self.hull_2d * np.array([-1.0, 1.0])
        return Plane(coefficients=-self.coefficients, inliers=self.inliers, hull_2d=hull)

    def footprint_inside(self, points: np.ndarray, margin: float) -> np.ndarray:
        """Whether each (M, 3) point projects onto the table (its hull grown by ``margin`` m)."""
        points = np.atleast_2d(points)
        if self.hull_2d is None or self.hull_2d.shape[0] < 3:
            return np.ones(points.shape[0], dtype=bool)
        centre = self.hull_2d.mean(axis=0)
        d = self.hull_2d - centre
        r = np.linalg.norm(d, axis=1, keepdims=True)
        grown = centre + d * (1.0 + margin / np.maximum(r, 1e-9))
        try:  # inside the grown vertices' convex hull (what a Delaunay triangulation of them covers)
            edges = ConvexHull(grown).equations  # (E, 3): inside where n . x + offset <= 0
        except QhullError:
            return np.ones(points.shape[0], dtype=bool)
        flat = project_2d(points, self.coefficients)
        return (flat @ edges[:, :2].T + edges[:, 2] <= _FOOTPRINT_TOL).all(axis=1)


def signed_distance(points: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """(N,) signed distance (m) of (N, 3) points from the plane; positive on the camera side."""
    return np.asarray(points, dtype=np.float64) @ coefficients[:3] + coefficients[3]


def plane_basis(normal: np.ndarray) -> np.ndarray:
    """(2, 3) orthonormal basis of the plane with the given unit normal (deterministic)."""
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(normal, e1)])


def project_2d(points: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """(N, 2) coordinates of (N, 3) points projected onto the plane, in :func:`plane_basis`."""
    points = np.asarray(points, dtype=np.float64)
    basis = plane_basis(coefficients[:3])
    # Two matrix-vector products: an (N, 3) @ (3, 2) product takes a multithreaded BLAS path
    # that is up to 50 times slower on a busy 2-core machine.
    return np.stack([points @ basis[0], points @ basis[1]], axis=1)


def _orient(coefficients: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(coefficients[:3])
    c = coefficients / n
    return -c if c[3] < 0 else c


def _lstsq_plane(points: np.ndarray) -> np.ndarray:
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    normal = vt[2]
    return _orient(np.r_[normal, -normal @ centre])


def _hull_candidates(flat: np.ndarray) -> np.ndarray:
    """Indices of the (N, 2) points that can be convex-hull vertices (Akl-Toussaint).

    The extreme points in 8 directions span a polygon inside the hull; a point strictly inside
    it is no hull vertex, so Qhull gets only the few points outside (the same hull). Written
    with 1-D arrays: numpy's (N, 2) @ (2, k) products go through a multithreaded BLAS kernel
    that is 10 to 100 times slower on a busy 2-core machine.
    """
    x, y = np.ascontiguousarray(flat[:, 0]), np.ascontiguousarray(flat[:, 1])
    dirs = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))
    ext = flat[np.unique([int(np.argmax(dx * x + dy * y)) for dx, dy in dirs])]
    if ext.shape[0] < 3:
        return np.arange(flat.shape[0])
    centre = ext.mean(axis=0)
    ext = ext[np.argsort(np.arctan2(ext[:, 1] - centre[1], ext[:, 0] - centre[0]))]  # counter-clockwise
    inside = np.ones(flat.shape[0], dtype=bool)
    for a, b in zip(ext, np.roll(ext, -1, axis=0)):
        edge = b - a
        # strictly left of every counter-clockwise edge, with a margin for rounding
        inside &= edge[0] * (y - a[1]) - edge[1] * (x - a[0]) > 1e-12 * max(float(np.abs(edge).max()), 1e-12)
    return np.flatnonzero(~inside)


def _hypotheses_needed(inlier_fraction: float, confidence: float) -> int:
    """RANSAC's standard bound: hypotheses after which an all-inlier triplet has been drawn with
    probability ``confidence`` when ``inlier_fraction`` of the points lie on the plane."""
    w3 = min(max(inlier_fraction, 1e-9), 1.0) ** 3
    if w3 >= 1.0:
        return 1
    if confidence >= 1.0:  # certainty is never reached: every hypothesis
        return np.iinfo(np.int64).max
    return int(np.ceil(np.log(1.0 - confidence) / np.log1p(-w3)))


def fit_plane(points: np.ndarray, params: PlaneParams = PlaneParams(), seed: int = 0) -> Plane | None:
    """Fit the dominant plane of (N, 3) points (m) by RANSAC, then refine it by least squares.

    RANSAC scores hypotheses (triplets drawn with ``numpy`` seeded by ``seed``, so the result
    does not depend on thread counts) on a voxel-downsampled copy: at most ``params.iterations``,
    and it stops once the best plane's inlier fraction ``w`` makes an all-inlier triplet certain
    to ``params.confidence`` (``log(1 - confidence) / log(1 - w^3)`` hypotheses, at least
    ``params.min_iterations``).

    Returns
    -------
    Plane or None
        None when fewer than ``params.min_inliers`` points lie on the best plane.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.shape[0] < max(params.min_inliers, 3):
        return None
    rng = np.random.default_rng(seed)
    inverse, counts = voxel_groups(points, params.fit_voxel)
    sample = voxel_means(points, inverse, counts)
    scored = sample if sample.shape[0] <= _MAX_SCORED else sample[rng.choice(sample.shape[0], _MAX_SCORED, replace=False)]
    triplets = rng.integers(0, sample.shape[0], size=(params.iterations, 3))
    a, b, c = sample[triplets[:, 0]], sample[triplets[:, 1]], sample[triplets[:, 2]]
    normals = np.cross(b - a, c - a)
    norm = np.linalg.norm(normals, axis=1)
    good = norm > 1e-12
    normals = normals[good] / norm[good, None]
    offsets = -(normals * a[good]).sum(axis=1)
    if normals.shape[0] == 0:
        return None
    best_score, best = -1.0, 0
    scored_t = np.ascontiguousarray(scored.T)
    needed = normals.shape[0]
    for start in range(0, normals.shape[0], _CHUNK):
        if start >= needed:
            break
        dist = normals[start : start + _CHUNK] @ scored_t  # (chunk, S), in place from here on
        dist += offsets[start : start + _CHUNK, None]
        np.abs(dist, out=dist)
        score = np.count_nonzero(dist <= params.distance_threshold, axis=1)
        k = int(np.argmax(score))
        if score[k] > best_score:
            best_score, best = float(score[k]), start + k
            needed = max(params.min_iterations, _hypotheses_needed(best_score / scored.shape[0], params.confidence))
    coeffs = _orient(np.r_[normals[best], offsets[best]])
    for _ in range(2):  # refine on the full cloud
        inliers = np.abs(signed_distance(points, coeffs)) <= params.distance_threshold
        if inliers.sum() < max(params.min_inliers, 3):
            return None
        coeffs = _lstsq_plane(take_rows(points, inliers))
    inliers = np.abs(signed_distance(points, coeffs)) <= params.distance_threshold
    if inliers.sum() < params.min_inliers:
        return None
    flat = project_2d(take_rows(points, inliers), coeffs)
    try:
        flat = flat[_hull_candidates(flat)]
        hull = ConvexHull(flat)
    except (QhullError, ValueError):
        log.debug("plane inliers are degenerate in 2-D: not a support plane")
        return None
    if hull.volume < params.min_area:  # in 2-D, ConvexHull.volume is the area
        log.info("best plane covers %.4f m^2 < %.4f m^2: not a support plane", hull.volume, params.min_area)
        return None
    return Plane(coefficients=coeffs, inliers=inliers, hull_2d=flat[hull.vertices])

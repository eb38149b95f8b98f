"""Small vectorised geometry helpers shared by the stages (no Open3D)."""

from __future__ import annotations

import itertools

import numpy as np
from scipy.sparse import csr_matrix
from scipy.spatial import cKDTree

__all__ = ["voxel_groups", "voxel_representatives", "local_covariances", "ball_covariances", "member_covariances", "smallest_eigenvectors", "fit_circle", "unit", "orthonormal_axes", "SightLines"]


_UPPER = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))  # the six entries of a symmetric 3x3


def unit(v: np.ndarray) -> np.ndarray:
    """Normalise vectors along the last axis; zero vectors stay zero."""
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def _voxel_keys(points: np.ndarray, leaf: float) -> np.ndarray:
    """(N,) int64 key of each point's voxel; keys increase in lexicographic order of the cells."""
    cells = np.floor(points / leaf).astype(np.int64)
    cells -= cells.min(axis=0)
    dims = cells.max(axis=0) + 1
    return (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]


def _stable_argsort(keys: np.ndarray) -> np.ndarray:
    """Stable argsort of non-negative int64 keys by 16-bit radix passes.

    Same permutation as ``np.argsort(keys, kind="stable")``, in O(N) per pass: numpy sorts
    16-bit integers by radix, so each pass is linear instead of a comparison sort.
    """
    order = np.argsort((keys & 0xFFFF).astype(np.uint16), kind="stable")
    top = int(keys.max()) if keys.size else 0
    shift = 16
    while top >> shift:
        digit = ((keys[order] >> shift) & 0xFFFF).astype(np.uint16)
        order = order[np.argsort(digit, kind="stable")]
        shift += 16
    return order


def _voxel_sort(points: np.ndarray, leaf: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Points ordered by voxel (then by index): ``order`` (N,), ``starts`` (V,), ``inverse`` (N,), ``counts`` (V,)."""
    n = points.shape[0]
    if n == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty, empty
    keys = _voxel_keys(points, leaf)
    order = _stable_argsort(keys)
    sorted_keys = keys[order]
    new = np.empty(n, dtype=bool)
    new[0] = True
    np.not_equal(sorted_keys[1:], sorted_keys[:-1], out=new[1:])
    starts = np.flatnonzero(new)
    inverse = np.empty(n, dtype=np.int64)
    inverse[order] = np.cumsum(new) - 1
    counts = np.diff(np.append(starts, n))
    return order, starts, inverse, counts


def voxel_groups(points: np.ndarray, leaf: float) -> tuple[np.ndarray, np.ndarray]:
    """Group (N, 3) points by voxel of edge ``leaf`` (m).

    Returns
    -------
    inverse : (N,) int64
        Voxel index of each point; voxels are numbered in lexicographic order of their grid cell.
    counts : (V,) int64
        Points per voxel.
    """
    _, _, inverse, counts = _voxel_sort(points, leaf)
    return inverse, counts


def voxel_means(points: np.ndarray, inverse: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """(V, 3) mean of the points of each voxel."""
    sums = np.stack([np.bincount(inverse, weights=points[:, k], minlength=counts.size) for k in range(3)], 1)
    return sums / counts[:, None]


def voxel_representatives(points: np.ndarray, leaf: float) -> tuple[np.ndarray, np.ndarray]:
    """Voxelise, keeping for each voxel the observed point nearest to the voxel's mean.

    Unlike a voxel-mean filter, every output point is an input point (so contacts lie on the
    observed surface).

    Returns
    -------
    index : (V,) int64
        Index into ``points`` of each voxel's representative, sorted by voxel.
    inverse : (N,) int64
        Voxel of each input point.
    """
    order, starts, inverse, counts = _voxel_sort(points, leaf)
    means = voxel_means(points, inverse, counts)
    d2 = ((points - means[inverse]) ** 2).sum(axis=1)
    # Within a voxel ``order`` is by index: the first point at the voxel's smallest distance wins.
    d2_sorted = d2[order]
    nearest = d2_sorted == np.minimum.reduceat(d2_sorted, starts)[inverse[order]]
    hits = np.flatnonzero(nearest)
    first = hits[np.r_[True, inverse[order[hits[1:]]] != inverse[order[hits[:-1]]]]]
    return order[first], inverse


def local_covariances(
    centres: np.ndarray, points: np.ndarray, radius: float, tree: cKDTree | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Covariance of the ``points`` within ``radius`` of each of the (M, 3) ``centres``.

    Returns
    -------
    cov : (M, 3, 3) float64
    count : (M,) int64
        Neighbours found (a centre with fewer than 3 has an all-zero covariance).
    """
    tree = tree if tree is not None else cKDTree(points)
    neighbours = tree.query_ball_point(centres, radius, return_sorted=False)
    count = np.fromiter(map(len, neighbours), dtype=np.int64, count=len(neighbours))
    m = centres.shape[0]
    if count.sum() == 0:
        return np.zeros((m, 3, 3)), count
    flat = np.fromiter(itertools.chain.from_iterable(neighbours), dtype=np.int64, count=int(count.sum()))
    owner = np.repeat(np.arange(m), count)
    p = points[flat]
    safe = np.maximum(count, 1).astype(np.float64)
    mean = np.stack([np.bincount(owner, weights=p[:, k], minlength=m) for k in range(3)], 1) / safe[:, None]
    d = p - mean[owner]
    cov = np.empty((m, 3, 3))
    for i, j in _UPPER:  # d_i d_j == d_j d_i exactly: six sums fill the symmetric matrix
        cov[:, i, j] = cov[:, j, i] = np.bincount(owner, weights=d[:, i] * d[:, j], minlength=m)
    cov /= safe[:, None, None]
    cov[count < 3] = 0.0
    return cov, count


def ball_covariances(centres: np.ndarray, points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Same as :func:`local_covariances` (the ``points`` within ``radius`` of each centre), faster.

    The (centre, point) pairs come from one KD-tree-against-KD-tree search in C
    (``sparse_distance_matrix``), and the sums from one sparse product with the points' moments
    ``(1, q, q q^T)``, ``q`` taken about the centres' mean so that ``E[q q^T] - E[q] E[q]^T``
    loses nothing to cancellation. The neighbour sets are identical; the sums are added in
    another order, so the covariances agree with :func:`local_covariances` to about 1e-12
    relative (tests/test_performance_equivalence.py).

    Returns
    -------
    cov : (M, 3, 3) float64
    count : (M,) int64
        Neighbours found (a centre with fewer than 3 has an all-zero covariance).
    """
    centres = np.asarray(centres, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    m = centres.shape[0]
    if m == 0 or points.shape[0] == 0:
        return np.zeros((m, 3, 3)), np.zeros(m, dtype=np.int64)
    # The search runs on the given coordinates (shifted ones would round differently at the rim).
    near = cKDTree(centres).sparse_distance_matrix(cKDTree(points), radius, output_type="ndarray")
    q = points - centres.mean(axis=0)
    rows = near["i"]
    # Group the pairs by centre (a linear radix pass for up to 65,536 centres) and build the
    # 0/1 membership matrix directly: scipy's own conversion would sort every row's columns.
    order = np.argsort(rows.astype(np.uint16) if m <= 65_536 else rows, kind="stable")
    indptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=m), out=indptr[1:])
    member = csr_matrix((np.ones(rows.size), near["j"][order], indptr), shape=(m, points.shape[0]))
    cov, count = member_covariances(member, q)
    cov[count < 3] = 0.0
    return cov, count


def member_covariances(member, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Covariances of neighbourhoods given as a sparse 0/1 (M, P) membership matrix over (P, 3)
    points ``q`` (taken about a nearby origin, so that ``E[q q^T] - E[q] E[q]^T`` loses nothing
    to cancellation): one sparse product with the moments ``(1, q, q q^T)``.

    Returns
    -------
    cov : (M, 3, 3) float64
    count : (M,) int64
        Members of each neighbourhood (an empty one has an all-zero covariance).
    """
    moments = np.empty((q.shape[0], 10))
    moments[:, 0] = 1.0
    moments[:, 1:4] = q
    for col, (i, j) in enumerate(_UPPER):
        moments[:, 4 + col] = q[:, i] * q[:, j]
    total = member @ moments  # (M, 10): count, sum of q, sums of q_i q_j
    count = np.rint(total[:, 0]).astype(np.int64)
    safe = np.maximum(count, 1).astype(np.float64)
    mean = total[:, 1:4] / safe[:, None]
    cov = np.empty((total.shape[0], 3, 3))
    for col, (i, j) in enumerate(_UPPER):
        cov[:, i, j] = cov[:, j, i] = total[:, 4 + col] / safe - mean[:, i] * mean[:, j]
    return cov, count


def smallest_eigenvectors(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and the unit eigenvector of the smallest one, of (M, 3, 3) symmetric matrices.

    Closed form, several times faster than ``numpy.linalg.eigh`` on many small matrices: the
    eigenvalues by the trigonometric solution of the characteristic cubic, the vector as the
    largest cross product of two rows of ``cov - w0 I`` (they span the plane orthogonal to it).
    The eigenvalues carry an absolute error of about 1e-15 of the largest one where they are
    distinct, and up to about 1e-8 of it near a repeated root (the cubic's double root is
    ill-conditioned); the vector's error is that divided by the gap between the two smallest.
    Where that gap vanishes (a line, a point, an all-zero matrix) the vector is some unit vector
    of the smallest eigenspace, as with ``eigh``. tests/test_geometry.py compares both.

    Returns
    -------
    w : (M, 3) float64
    v : (M, 3) float64
    """
    a = np.asarray(cov, dtype=np.float64)
    m = a.shape[0]
    off = a[:, 0, 1] ** 2 + a[:, 0, 2] ** 2 + a[:, 1, 2] ** 2
    mean = np.trace(a, axis1=1, axis2=2) / 3.0
    diag = a[:, [0, 1, 2], [0, 1, 2]] - mean[:, None]
    spread = np.sqrt(((diag**2).sum(axis=1) + 2.0 * off) / 6.0)
    scale = np.where(spread > 0, spread, 1.0)
    b = (a - mean[:, None, None] * np.eye(3)) / scale[:, None, None]
    half_det = np.clip(np.linalg.det(b) / 2.0, -1.0, 1.0)
    phi = np.arccos(half_det) / 3.0
    top = mean + 2.0 * spread * np.cos(phi)
    low = mean + 2.0 * spread * np.cos(phi + 2.0 * np.pi / 3.0)
    w = np.sort(np.stack([low, 3.0 * mean - top - low, top], axis=1), axis=1)
    shifted = a - w[:, 0, None, None] * np.eye(3)
    r0, r1, r2 = shifted[:, 0], shifted[:, 1], shifted[:, 2]
    crosses = np.stack([np.cross(r0, r1), np.cross(r0, r2), np.cross(r1, r2)], axis=1)
    norms = np.einsum("mkj,mkj->mk", crosses, crosses)
    best = np.argmax(norms, axis=1)
    rows = np.arange(m)
    length = np.sqrt(norms[rows, best])
    v = crosses[rows, best] / np.where(length > 0, length, 1.0)[:, None]
    weak = length <= 1e-12 * np.maximum(w[:, 2], 1e-300) ** 2
    if weak.any():  # repeated smallest eigenvalue: eigh picks a vector of that eigenspace
        v[weak] = np.linalg.eigh(a[weak])[1][:, :, 0]
    return w, v


def fit_circle(xy: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Least-squares (algebraic) circle through (K, 2) points: centre, radius, RMS radial residual.

    The points are taken about their mean, so the fit is as well conditioned far from the
    origin as near it. A radius of 0 means no circle fits (the algebraic solution is imaginary).
    """
    shift = xy.mean(axis=0)
    q = xy - shift
    a = np.c_[q, np.ones(len(q))]
    sol, *_ = np.linalg.lstsq(a, (q**2).sum(axis=1), rcond=None)
    centre = sol[:2] / 2.0
    radius = float(np.sqrt(max(sol[2] + centre @ centre, 0.0)))
    rms = float(np.sqrt(np.mean((np.linalg.norm(q - centre, axis=1) - radius) ** 2)))
    return centre + shift, radius, rms


def orthonormal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """PCA of (N, 3) points: mean, eigenvalues descending (3,), axes as rows (3, 3)."""
    mean = points.mean(axis=0)
    d = points - mean
    w, v = np.linalg.eigh(d.T @ d / max(points.shape[0], 1))
    order = np.argsort(w)[::-1]
    return mean, w[order], v[:, order].T


class SightLines:
    """Lines of sight from a camera at the origin: a KD-tree of the unit directions of (N, 3)
    points and their ranges. Points at the origin are left out; ``kept`` indexes the others."""

    def __init__(self, points: np.ndarray):
        points = np.asarray(points, dtype=np.float64)
        ranges = np.linalg.norm(points, axis=1)
        self.kept = np.flatnonzero(ranges > 0)
        self.ranges = ranges[self.kept]
        self.tree = cKDTree(points[self.kept] / self.ranges[:, None]) if self.kept.size else None

    def near(self, points: np.ndarray, angle: float, neighbours: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For (Q, 3) points: ``hit`` (Q, k) whether each of the ``neighbours`` nearest lines of
        sight lies within ``angle`` (rad, chord of unit directions), their indices (Q, k) into the
        kept points (valid where ``hit``) and the points' own ranges (Q,)."""
        points = np.asarray(points, dtype=np.float64)
        q_rng = np.linalg.norm(points, axis=1)
        if self.tree is None or points.shape[0] == 0:
            empty = np.zeros((points.shape[0], 0))
            return empty.astype(bool), empty.astype(np.int64), q_rng
        k = min(neighbours, self.ranges.size)
        dist, idx = self.tree.query(points / np.maximum(q_rng, 1e-12)[:, None], k=k, distance_upper_bound=angle)
        dist, idx = dist.reshape(points.shape[0], k), idx.reshape(points.shape[0], k)
        return np.isfinite(dist), np.minimum(idx, self.ranges.size - 1), q_rng

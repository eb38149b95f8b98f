"""Small vectorised geometry helpers shared by the stages (no Open3D)."""

from __future__ import annotations

import itertools
import threading

import numpy as np
from scipy.sparse import coo_matrix
from scipy.spatial import cKDTree

__all__ = ["voxel_groups", "voxel_representatives", "local_covariances", "ball_covariances", "member_covariances", "smallest_eigenvectors", "fit_circle", "unit", "orthonormal_axes", "SightLines"]


_UPPER = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))  # the six entries of a symmetric 3x3


def take_rows(a: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``a[index]`` for an (N, ...) array and a 1-D integer or boolean ``index``: the same copy.

    ``np.take`` / ``np.compress`` along axis 0, which numpy 2 runs 3 to 4 times faster than
    fancy or boolean indexing of the rows of a 2-D array (1.4 against 4.4 ms for 226,635 rows of
    3 floats); the values are only copied, so the result is bitwise the same.
    """
    index = np.asarray(index)
    if index.dtype == bool:
        if index.shape != a.shape[:1]:  # np.compress would silently truncate a short mask
            raise IndexError(f"boolean index of shape {index.shape} for {a.shape[0]} rows")
        return np.compress(index, a, axis=0)
    return np.take(a, index, axis=0)


def unit(v: np.ndarray) -> np.ndarray:
    """Normalise vectors along the last axis; zero vectors stay zero."""
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def _voxel_keys(points: np.ndarray, leaf: float) -> np.ndarray:
    """(N,) int64 key of each point's voxel; keys increase in lexicographic order of the cells.

    Written column by column, in place: numpy reduces the strided columns of an (N, 3) integer
    array (``cells.min(axis=0)``) several times slower than contiguous 1-D ones. The same integer
    keys (6 against 19 ms for 226,635 points).
    """
    cells = points / leaf
    np.floor(cells, out=cells)
    cells = cells.astype(np.int64)
    c0, c1, c2 = (np.ascontiguousarray(cells[:, k]) for k in range(3))
    low0, low1, low2 = c0.min(), c1.min(), c2.min()
    dim1, dim2 = int(c1.max()) - int(low1) + 1, int(c2.max()) - int(low2) + 1
    c0 -= low0
    c0 *= dim1
    c1 -= low1
    c0 += c1
    c0 *= dim2
    c2 -= low2
    c0 += c2
    return c0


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
    d2 = ((points - take_rows(means, inverse)) ** 2).sum(axis=1)
    # Within a voxel ``order`` is by index: the first point at the voxel's smallest distance wins.
    d2_sorted = d2[order]
    nearest = d2_sorted == np.minimum.reduceat(d2_sorted, starts)[inverse[order]]
    hits = np.flatnonzero(nearest)
    first = hits[np.concatenate(([True], inverse[order[hits[1:]]] != inverse[order[hits[:-1]]]))]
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


_TREES: list = []  # (private copy of the points, its cKDTree), the most recently used last
_TREES_KEPT = 4
_TREES_LOCK = threading.Lock()


def _points_tree(points: np.ndarray) -> cKDTree:
    """The default ``cKDTree`` of (P, 3) float64 ``points``, reused while the same points come again.

    The features estimate normals over one support cloud for several sets of centres (33 calls
    on 12 clouds in UOC frame 000000), and building the tree is a sixth of the search. A tree is
    reused only for points bitwise equal to those it was built on (a private copy, so a caller
    changing its array later cannot corrupt it): the same tree, the same pairs in the same order.
    """
    bits = points.view(np.int64)
    with _TREES_LOCK:
        for k, (kept, tree) in enumerate(_TREES):
            if kept.shape == points.shape and np.array_equal(kept.view(np.int64), bits):
                _TREES.append(_TREES.pop(k))
                return tree
    kept = points.copy()
    tree = cKDTree(kept)
    with _TREES_LOCK:
        _TREES.append((kept, tree))
        del _TREES[:-_TREES_KEPT]
    return tree


def ball_covariances(centres: np.ndarray, points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Same as :func:`local_covariances` (the ``points`` within ``radius`` of each centre), faster.

    The (centre, point) pairs come from one KD-tree-against-KD-tree search in C
    (``sparse_distance_matrix``), and the sums from one sparse product with the points' moments
    ``(q, q q^T)``, ``q`` taken about the centres' mean so that ``E[q q^T] - E[q] E[q]^T``
    loses nothing to cancellation. The neighbour sets are identical; the sums are added in
    another order, so the covariances agree with :func:`local_covariances` to about 1e-12
    relative (tests/test_performance_equivalence.py).

    For one centre the search gives its points in the order of the points' tree (whatever the
    centres' tree: the dual traversal always visits a node's lower child before its upper one),
    so the sums depend on that tree only: it is reused for the same points (:func:`_points_tree`).
    The counts are the row lengths of the membership matrix (what a column of ones would sum
    to, exactly).

    Returns
    -------
    cov : (M, 3, 3) float64
    count : (M,) int64
        Neighbours found (a centre with fewer than 3 has an all-zero covariance).
    """
    centres = np.asarray(centres, dtype=np.float64)
    points = np.ascontiguousarray(points, dtype=np.float64)
    m = centres.shape[0]
    if m == 0 or points.shape[0] == 0:
        return np.zeros((m, 3, 3)), np.zeros(m, dtype=np.int64)
    # The search runs on the given coordinates (shifted ones would round differently at the rim).
    # It tests every candidate pair, so the centres' tree may be any: an unbalanced one builds
    # faster and is searched about 7 % faster here.
    centre_tree = cKDTree(centres, balanced_tree=False, compact_nodes=False)
    near = centre_tree.sparse_distance_matrix(_points_tree(points), radius, output_type="ndarray")
    q = points - centres.mean(axis=0)
    # The pairs as they come, as a 0/1 COO matrix: a COO product adds each centre's entries in
    # their order in the list, which is the order a CSR matrix of the pairs grouped by centre
    # (stably) would add them in, so no grouping is needed. 32-bit indices where they fit
    # (what scipy would convert them to).
    index = np.int32 if max(m, points.shape[0], near.size) < 2**31 else np.int64
    rows, cols = near["i"].astype(index), near["j"].astype(index)
    count = np.bincount(rows, minlength=m)
    member = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(m, points.shape[0]))
    cov = _moment_covariances(member @ _moments(q), count)
    cov[count < 3] = 0.0
    return cov, count


def _moments(q: np.ndarray) -> np.ndarray:
    """(P, 9) moments ``(q, q q^T)`` of (P, 3) points: the three coordinates, then the six
    products of :data:`_UPPER`."""
    moments = np.empty((q.shape[0], 9))
    moments[:, 0:3] = q
    for col, (i, j) in enumerate(_UPPER):
        moments[:, 3 + col] = q[:, i] * q[:, j]
    return moments


def _moment_covariances(total: np.ndarray, count: np.ndarray) -> np.ndarray:
    """(M, 3, 3) covariances from (M, 9) sums of :func:`_moments` over neighbourhoods of
    ``count`` members (an empty one has an all-zero covariance)."""
    safe = np.maximum(count, 1).astype(np.float64)
    mean = total[:, 0:3] / safe[:, None]
    cov = np.empty((total.shape[0], 3, 3))
    for col, (i, j) in enumerate(_UPPER):
        cov[:, i, j] = cov[:, j, i] = total[:, 3 + col] / safe - mean[:, i] * mean[:, j]
    return cov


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
    moments[:, 1:] = _moments(q)
    total = member @ moments  # (M, 10): count, sum of q, sums of q_i q_j
    count = np.rint(total[:, 0]).astype(np.int64)
    return _moment_covariances(total[:, 1:], count), count


def _cross_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """``out[:] = np.cross(a, b)`` for (M, 3) rows, with numpy's own formula (``a1 b2 - a2 b1``
    and so on, each product rounded, then the difference), hence bitwise the same, without
    ``np.cross``'s axis handling and temporaries (3.7 against 1 ms for 33,000 rows)."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    out[:, 0] = a1 * b2 - a2 * b1
    out[:, 1] = a2 * b0 - a0 * b2
    out[:, 2] = a0 * b1 - a1 * b0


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
    crosses = np.empty((m, 3, 3))
    for k, (p, q) in enumerate(((r0, r1), (r0, r2), (r1, r2))):
        _cross_into(p, q, crosses[:, k])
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
    a = np.empty((q.shape[0], 3))  # [q, 1], built without np.c_ (its parsing costs more than the copy)
    a[:, :2] = q
    a[:, 2] = 1.0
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
        self.tree = cKDTree(take_rows(points, self.kept) / self.ranges[:, None]) if self.kept.size else None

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

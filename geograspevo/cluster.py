"""Euclidean clustering of the points above the plane, refined where touching objects meet: one
cluster per object."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import ConvexHull, QhullError, cKDTree

from .geometry import (
    _moment_covariances,
    _moments,
    _stable_argsort,
    fit_circle,
    smallest_eigenvectors,
    take_rows,
    voxel_groups,
    voxel_means,
)
from .params import ClusterParams
from .plane import project_2d, signed_distance

__all__ = ["Cluster", "euclidean_clusters", "convex_segments", "foot_owners"]

_LINE_RATIO = 0.1  # a neighbourhood whose middle eigenvalue is below this share of the largest is a line


@dataclass(frozen=True, eq=False)
class Cluster:
    """Indices (into the clustered points) of one connected component, and why it was kept."""

    indices: np.ndarray
    status: str = "ok"  # "ok", or "too_large" when it exceeds max_points / max_extent
    reason: str = ""

    @property
    def n_points(self) -> int:
        return int(self.indices.size)


def euclidean_clusters(
    points: np.ndarray, params: ClusterParams = ClusterParams(), plane: np.ndarray | None = None, veils: np.ndarray | None = None
) -> tuple[list[Cluster], int]:
    """Split (N, 3) points (m, camera frame) into objects.

    First the Euclidean components: groups whose members are within ``params.tolerance`` of each
    other. The KD-tree search runs on a voxel grid of ``params.voxel`` (connectivity between voxel
    means), and labels go back to the points. With ``params.split`` each component is then cut
    where two smooth regions meet at a concave crease or a step (:func:`convex_segments`), and
    pieces under ``min_points`` rejoin a neighbour. Given ``plane`` (the table's ``[a, b, c, d]``,
    normal towards the camera), two more steps follow: the inside of a cup or bowl, seen over a
    rim the sensor missed, joins its wall even across a gap (``_join_insides``), and a low sliver
    at an object's foot joins the object (``_absorb_slivers``). Apart from the first of these, a
    cluster never spans two Euclidean components. Given ``veils`` too, (V, 2) indices into
    ``points`` of the near and far ends of the mixed-pixel veils the filter dropped
    (``filtering.veil_points``), two pieces that at least ``VEIL_MIN_LINKS`` veils ran between
    join when the far one does not rise above the near one's top by more than
    ``container_margin`` but reaches its upper half (what it stands on does not), and
    ``container_overlap`` of its footprint lies within ``tolerance`` of the near one's
    footprint hull: an object's own inside seen past its rim (a dish, a box).
    Clusters are ordered by size, largest first, ties by their smallest point index.

    Returns
    -------
    clusters : list of Cluster
        Components with at least ``params.min_points`` points; those above ``max_points`` or
        ``max_extent`` are kept with status ``"too_large"`` and a reason.
    n_small : int
        How many components were dropped as too small (noise).
    """
    points = np.asarray(points, dtype=np.float64)
    if points.shape[0] == 0:
        return [], 0
    inverse, counts = voxel_groups(points, params.voxel)
    centres = voxel_means(points, inverse, counts)
    # An unbalanced tree builds faster and finds the same pairs; components need no edge order.
    tree = cKDTree(centres, balanced_tree=False, compact_nodes=False)
    pairs = tree.query_pairs(params.tolerance, output_type="ndarray")
    if params.split and len(pairs):
        voxel_label = convex_segments(centres, pairs, params, tree)
        # Small pieces only merge with their neighbours: the pairs between pieces are all they need.
        between = take_rows(pairs, voxel_label[pairs[:, 0]] != voxel_label[pairs[:, 1]])
        voxel_label = _absorb_small(voxel_label, counts, between, params.min_points)
    else:
        voxel_label = _components(centres.shape[0], pairs)
        between = pairs[:0]
    if params.split and plane is not None:
        plane = np.asarray(plane, dtype=np.float64)
        plane = plane / np.linalg.norm(plane[:3])  # any scale in, heights in metres out
        voxel_label = _join_insides(centres, counts, between, voxel_label, plane, params)
        voxel_label = _absorb_slivers(centres, counts, between, voxel_label, plane, params)
        if veils is not None and len(veils):
            voxel_label = _join_veiled(centres, counts, inverse[np.asarray(veils, dtype=np.int64)], voxel_label, plane, params)
    return _clusters(points, voxel_label[inverse], params)


VEIL_MIN_LINKS = 3  # mixed-pixel veils that must run between two pieces for them to join


def _join_veiled(
    centres: np.ndarray, counts: np.ndarray, ends: np.ndarray, label: np.ndarray, plane: np.ndarray, params: ClusterParams
) -> np.ndarray:
    """Join two pieces that at least ``VEIL_MIN_LINKS`` veils ran between (``ends``: (V, 2)
    voxels of each veil's near and far end) when the far piece does not rise above the near
    one's top by more than ``container_margin`` but reaches its upper half, and
    ``container_overlap`` of its footprint lies within ``tolerance`` of the near one's
    footprint hull: see :func:`euclidean_clusters`."""
    near, far = label[ends[:, 0]], label[ends[:, 1]]
    x = near != far
    if not x.any():
        return label
    n_labels = int(label.max()) + 1
    pair, n_links = np.unique(near[x] * n_labels + far[x], return_counts=True)
    near, far = np.divmod(pair[n_links >= VEIL_MIN_LINKS], n_labels)
    if not near.size:
        return label
    order, starts = _groups(label, n_labels)
    height = signed_distance(centres, plane)
    top = _tops(height, order, starts, np.unique(np.r_[near, far]))
    flat = project_2d(centres, plane)
    join = [
        (a, b)
        for a, b in zip(near.tolist(), far.tolist())
        if top[b] <= top[a] + params.container_margin
        and top[b] > 0.5 * (np.percentile(height[order[starts[a] : starts[a + 1]]], 2) + top[a])
        and _inside_footprint(flat[order[starts[b] : starts[b + 1]]], flat[order[starts[a] : starts[a + 1]]], params)
    ]
    if not join:
        return label
    return _components(n_labels, np.array(join))[label]


def _inside_footprint(inner: np.ndarray, outer: np.ndarray, params: ClusterParams) -> bool:
    """Whether ``container_overlap`` of the (K, 2) points ``inner`` lie within ``tolerance`` of
    the convex hull of the (M, 2) points ``outer`` (in the table's plane)."""
    inside = _in_hull(inner, outer, params.tolerance)
    return inside is not None and bool(inside.mean() >= params.container_overlap)


def _in_hull(inner: np.ndarray, outer: np.ndarray, margin: float) -> np.ndarray | None:
    """(K,) whether each of the (K, 2) points ``inner`` lies within ``margin`` of the convex hull
    of the (M, 2) points ``outer``; None when they enclose nothing (fewer than 3, or collinear)."""
    if len(outer) < 3:
        return None
    try:
        facets = ConvexHull(outer).equations  # (F, 3): inside where a x + b y + c <= 0 for all
    except QhullError:
        return None
    return np.all(inner @ facets[:, :2].T + facets[:, 2] <= margin, axis=1)


def convex_segments(
    centres: np.ndarray, pairs: np.ndarray, params: ClusterParams = ClusterParams(), tree: cKDTree | None = None
) -> np.ndarray:
    """Cut Euclidean components of voxel centres where smooth regions meet concavely.

    1. Normals and surface variation of each centre from the centres within
       ``params.normal_radius``, oriented towards the camera (the origin).
    2. Regions: connected sets of low-variation centres whose neighbours (within
       ``adjacency_voxels`` voxel edges) have normals within ``region_angle_deg`` and lie along
       both surfaces (the pair's direction within ``tangent_angle_deg`` of each tangent plane).
       Creases and steps have high variation or fail one of the tests, so they bound regions.
       Every other centre joins the region nearest to it along the surface (shortest path over
       the pairs within the region-neighbour distance, then over all pairs).
    3. Two regions join when at least ``boundary_vote`` of the centre pairs between them (within
       the tolerance) are smooth (normals within ``boundary_angle_deg``, the pair along both
       surfaces) or convex, ``(n_i - n_j) . (x_i - x_j) > 0`` with normals further apart than
       that. Parallel normals across a step are neither: there the sign of the convexity test
       is noise. A vote, not a single pair, decides, so sensor noise along a crease does not weld two objects together.

    Parameters
    ----------
    centres : (V, 3) float64
        Voxel centres, m, camera frame.
    pairs : (P, 2) int
        All centre pairs within ``params.tolerance``.
    tree : cKDTree of ``centres``, optional
        Reused for the short-range pairs.

    Returns
    -------
    (V,) int64
        Segment of each centre, numbered from 0. Segments refine the Euclidean components of
        ``pairs``: every join below runs along one of them.
    """
    adjacency = params.adjacency_voxels * params.voxel
    tree = tree if tree is not None else cKDTree(centres, balanced_tree=False, compact_nodes=False)
    near = tree.query_pairs(min(max(params.normal_radius, adjacency), params.tolerance), output_type="ndarray")
    offset = take_rows(centres, near[:, 0]) - take_rows(centres, near[:, 1])
    dist = np.sqrt(np.einsum("ij,ij->i", offset, offset))
    in_radius = dist <= params.normal_radius
    if in_radius.all():  # the usual case (normal_radius is the search radius): no copies
        normals, variation = _pair_normals(centres, near[:, 0], near[:, 1])
    else:
        normals, variation = _pair_normals(centres, near[in_radius, 0], near[in_radius, 1])
    label = _regions(centres, pairs, near, offset, dist, normals, variation, params)
    return _join_convex(centres, pairs, label, normals, params)


def _agree(na: np.ndarray, nb: np.ndarray, d: np.ndarray, length: np.ndarray, angle_deg: float, tangent_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """For pairs with normals (na, nb) and d = x_a - x_b of the given length: whether the normals
    agree within angle_deg, and whether the pair runs along both surfaces (within tangent_deg of
    both tangent planes), not across a step."""
    along = np.maximum(np.abs(np.einsum("ij,ij->i", na, d)), np.abs(np.einsum("ij,ij->i", nb, d)))
    return np.einsum("ij,ij->i", na, nb) >= np.cos(np.radians(angle_deg)), along < np.sin(np.radians(tangent_deg)) * length


def _regions(
    centres: np.ndarray, pairs: np.ndarray, near: np.ndarray, offset: np.ndarray, dist: np.ndarray,
    normals: np.ndarray, variation: np.ndarray, params: ClusterParams,
) -> np.ndarray:
    """Smooth regions of the centres (step 2 of :func:`convex_segments`): the label of every
    centre, numbered from 0."""
    n = centres.shape[0]
    adjacency = params.adjacency_voxels * params.voxel
    ni, nj = near[:, 0], near[:, 1]
    flat = variation < params.region_curvature_max
    short = np.flatnonzero((dist <= adjacency) & flat[ni] & flat[nj])
    parallel, tangent = _agree(
        take_rows(normals, ni[short]), take_rows(normals, nj[short]), take_rows(offset, short), dist[short],
        params.region_angle_deg, params.tangent_angle_deg,
    )
    region = _components(n, take_rows(near, short[parallel & tangent]))
    label = np.where(flat & (np.bincount(region, minlength=n)[region] >= params.region_min_voxels), region, -1)
    if (label >= 0).any():
        # Every other centre joins the region nearest along the surface; only pairs with an
        # unlabelled end can lie on such a path.
        short_pairs = dist <= adjacency
        for edges, length in ((take_rows(near, short_pairs), dist[short_pairs]), (pairs, None)):
            open_ = (label[edges[:, 0]] < 0) | (label[edges[:, 1]] < 0)
            if not open_.any():
                break
            edges = take_rows(edges, open_)
            length = length[open_] if length is not None else _lengths(centres, edges)
            graph = csr_matrix((length, (edges[:, 0], edges[:, 1])), shape=(n, n))
            _, _, source = dijkstra(graph, directed=False, indices=np.flatnonzero(label >= 0), min_only=True, return_predecessors=True)
            reached = (label < 0) & (source >= 0)
            label[reached] = label[source[reached]]
    lone = label < 0
    if lone.any():  # no region in reach: the Euclidean components of what is left
        both = lone[pairs[:, 0]] & lone[pairs[:, 1]]
        label[lone] = n + _components(n, take_rows(pairs, both))[lone]
    return _dense_ranks(label)


def _dense_ranks(values: np.ndarray) -> np.ndarray:
    """``np.unique(values, return_inverse=True)[1]`` for (N,) integers spanning a range of
    order N (labels): each value's rank among the distinct values, by a presence table and a
    cumulative sum instead of a sort."""
    if values.size == 0:
        return np.zeros(0, dtype=np.intp)
    shifted = values - values.min()
    present = np.zeros(int(shifted.max()) + 1, dtype=bool)
    present[shifted] = True
    return (np.cumsum(present, dtype=np.intp) - 1)[shifted]


def _boundary_votes(centres: np.ndarray, pairs: np.ndarray, label: np.ndarray, normals: np.ndarray, params: ClusterParams):
    """Per pair of touching labels (step 3 of :func:`convex_segments`): the labels (B, 2), the
    number of centre pairs between them and the share of those that are smooth or convex."""
    i, j = pairs[:, 0], pairs[:, 1]
    cross = np.flatnonzero(label[i] != label[j])
    a, b = i[cross], j[cross]
    d = take_rows(centres, a) - take_rows(centres, b)
    na, nb = take_rows(normals, a), take_rows(normals, b)
    length = np.linalg.norm(d, axis=1)
    parallel, tangent = _agree(na, nb, d, length, params.boundary_angle_deg, params.tangent_angle_deg)
    convex = np.einsum("ij,ij->i", na - nb, d) > 0
    ok = (parallel & tangent) | (convex & ~parallel)  # parallel but not tangent: a step
    la, lb = label[a], label[b]
    n_labels = int(label.max()) + 1 if label.size else 0
    key = np.minimum(la, lb).astype(np.int64) * n_labels + np.maximum(la, lb)
    boundary, which, total = np.unique(key, return_inverse=True, return_counts=True)
    share = np.bincount(which, weights=ok, minlength=boundary.size) / np.maximum(total, 1)
    return np.c_[boundary // max(n_labels, 1), boundary % max(n_labels, 1)], total, share


def _join_convex(centres: np.ndarray, pairs: np.ndarray, label: np.ndarray, normals: np.ndarray, params: ClusterParams) -> np.ndarray:
    touching, _, share = _boundary_votes(centres, pairs, label, normals, params)
    return _components(int(label.max()) + 1, touching[share >= params.boundary_vote])[label]


def _lengths(centres: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    return np.linalg.norm(take_rows(centres, pairs[:, 0]) - take_rows(centres, pairs[:, 1]), axis=1)


def _pair_normals(centres: np.ndarray, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normals (towards the origin) and surface variation of (V, 3) centres from neighbour pairs.

    Each centre's neighbourhood is itself and its partners in the pairs ``(i, j)``. The sums of
    the moments ``(1, q, q q^T)``, ``q`` taken about the centres' mean, come from one sparse
    product, so no second KD-tree search is needed. A neighbourhood of fewer than 4 members
    (the centre included) or a line-like one (middle eigenvalue under ``_LINE_RATIO`` of the
    largest) gets variation 1: no surface.
    """
    n = centres.shape[0]
    # 32-bit indices, which scipy would convert them to anyway (half the time of np.r_ and that
    # conversion); the entries and their order, hence the sums, are the same.
    index = np.int32 if 2 * len(i) + n < 2**31 else np.int64  # the indices are below n <= that
    diag = np.arange(n, dtype=index)
    rows = np.concatenate([i, j, diag], dtype=index, casting="unsafe")
    cols = np.concatenate([j, i, diag], dtype=index, casting="unsafe")
    member = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n))  # a COO product needs no sort
    # member_covariances without its column of ones: the counts are the entries per row, exactly.
    count = np.bincount(rows, minlength=n)
    cov = _moment_covariances(member @ _moments(centres - centres.mean(axis=0)), count)
    w, normals = smallest_eigenvectors(cov)
    normals[np.einsum("ij,ij->i", normals, centres) > 0] *= -1.0
    total = w.sum(axis=1)
    # A neighbourhood of fewer than 4 members is always coplanar, and a line's smallest
    # eigenvalue is as small as a plane's: neither is a surface (variation 1).
    surface = (count >= 4) & (total > 0) & (w[:, 1] > _LINE_RATIO * w[:, 2])
    variation = np.where(surface, w[:, 0] / np.where(total > 0, total, 1.0), 1.0)
    return normals, variation


def _components(n: int, pairs: np.ndarray) -> np.ndarray:
    """Connected components of n nodes joined by (P, 2) pairs, numbered from 0."""
    edges = (np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])) if len(pairs) else (n, n)
    return connected_components(csr_matrix(edges, shape=(n, n), dtype=np.int8), directed=False)[1]


def _absorb_small(label: np.ndarray, counts: np.ndarray, pairs: np.ndarray, min_points: int, rounds: int = 5) -> np.ndarray:
    """Pieces below ``min_points`` points join the neighbour they share the most pairs with.

    Only pieces cut out of a larger component have such neighbours; noise stays noise.
    """
    i, j = pairs[:, 0], pairs[:, 1]
    for _ in range(rounds):
        size = np.bincount(label, weights=counts)
        a, b = label[i], label[j]
        x = (a != b) & ((size[a] < min_points) | (size[b] < min_points))
        if not x.any():
            break
        src, dst = np.r_[a[x], b[x]], np.r_[b[x], a[x]]
        keep = size[src] < min_points
        src, dst = src[keep], dst[keep]
        label = _join_best(label, src, dst, size.size, size)
    return label


def _join_best(label: np.ndarray, src: np.ndarray, dst: np.ndarray, n_labels: int, size: np.ndarray | None = None) -> np.ndarray:
    """Each label in ``src`` joins the ``dst`` label it is paired with most often (one entry per
    centre pair between them); ties go to the larger by ``size`` when given, then the lower id."""
    link, shared = np.unique(src.astype(np.int64) * n_labels + dst, return_counts=True)
    s, d = link // n_labels, link % n_labels
    best = np.lexsort((d, -shared, s) if size is None else (d, -size[d], -shared, s))
    s, d = s[best], d[best]
    first = np.r_[True, s[1:] != s[:-1]]
    return _components(n_labels, np.c_[s[first], d[first]])[label]


def _object_sized(
    centres: np.ndarray, counts: np.ndarray, label: np.ndarray, params: ClusterParams, order: np.ndarray, starts: np.ndarray
) -> np.ndarray:
    """Per label (grouped by :func:`_groups`): whether its piece could be an object (at most
    ``max_points`` points and ``max_extent`` across its centres' bounding box), not a shelf or a
    whole table."""
    n_labels = starts.size - 1
    present = np.diff(starts) > 0
    sorted_centres = take_rows(centres, order)
    low = np.full((n_labels, 3), np.inf)
    high = np.full((n_labels, 3), -np.inf)
    low[present] = np.minimum.reduceat(sorted_centres, starts[:-1][present], axis=0)
    high[present] = np.maximum.reduceat(sorted_centres, starts[:-1][present], axis=0)
    extent = np.where(present, np.linalg.norm(high - low, axis=1), np.inf)
    return present & (np.bincount(label, weights=counts, minlength=n_labels) <= params.max_points) & (extent <= params.max_extent)


def _join_insides(
    centres: np.ndarray, counts: np.ndarray, pairs: np.ndarray, label: np.ndarray, plane: np.ndarray, params: ClusterParams
) -> np.ndarray:
    """Join the inside of a cup or bowl to its wall.

    A piece (of at least ``min_points`` points) is a round wall if its footprint, its centres
    projected on the table, fits a circle of radius at most ``container_radius_max`` with an RMS
    residual of at most ``container_roundness`` times the radius. Another piece with at least
    ``container_overlap`` of its footprint inside that circle, whose top (98th height
    percentile) does not rise above the wall's by more than ``container_margin``, is what the
    camera sees over the rim, which depth sensors often miss: the two become one. Pieces need
    not touch: a bowl's inside and outside are often centimetres apart in the cloud. An object
    standing in or on another rises above it and stays apart; one beside a can lies outside its
    circle. A wall seen from the side shows a crescent whose footprint a circle fits badly,
    but its rim (the centres within ``container_rim_band`` of its top) is a circle's arc: a
    piece with ``container_overlap`` of its footprint inside that circle joins too if it also
    reaches the wall's upper half (its top above the midpoint of the wall's 2nd and 98th height
    percentiles; what the wall stands on does not). The same holds for a piece of less than ``container_small_share`` of another's
    points that touches it (shares a pair) and lies inside the convex hull of its footprint,
    whatever its shape: a sliver of a bowl's bottom cut off at the concave crease where it meets
    the wall. A wall must be object-sized (:func:`_object_sized`) and hold at least
    ``region_min_voxels`` centres: a crate or a shelf keeps what stands inside it apart.
    """
    flat = project_2d(centres, plane)
    n_labels = int(label.max()) + 1
    size = np.bincount(label, weights=counts, minlength=n_labels)
    order, starts = _groups(label, n_labels)
    voxels = np.diff(starts)
    pieces = [k for k in range(n_labels) if size[k] >= params.min_points]
    height = signed_distance(centres, plane)
    top = _tops(height, order, starts, pieces)
    sized = _object_sized(centres, counts, label, params, order, starts)
    a, b = label[pairs[:, 0]], label[pairs[:, 1]]
    touching = set(zip(a[a != b].tolist(), b[a != b].tolist()))
    join = []
    for wall in pieces:
        if not sized[wall] or voxels[wall] < params.region_min_voxels:
            continue
        foot = flat[order[starts[wall] : starts[wall + 1]]]
        lower = [k for k in pieces if k != wall and top[k] <= top[wall] + params.container_margin]
        small = [k for k in lower if size[k] < params.container_small_share * size[wall] and ((k, wall) in touching or (wall, k) in touching)]
        centre, radius, rms = fit_circle(foot)
        wall_height = height[order[starts[wall] : starts[wall + 1]]]
        rim = foot[wall_height >= top[wall] - params.container_rim_band]
        if len(rim) >= params.region_min_voxels:
            rim_centre, rim_radius, rim_rms = fit_circle(rim)
            if 0 < rim_radius <= params.container_radius_max and rim_rms <= params.container_roundness * rim_radius:
                middle = 0.5 * (np.percentile(wall_height, 2) + top[wall])
                inside = np.sum((flat - rim_centre) ** 2, axis=1) <= (rim_radius + params.voxel) ** 2
                share = np.bincount(label, weights=inside, minlength=n_labels) / np.maximum(voxels, 1)
                join += [(wall, k) for k in lower if share[k] >= params.container_overlap and top[k] > middle]
        if radius <= params.container_radius_max and rms <= params.container_roundness * radius:
            inside = np.sum((flat - centre) ** 2, axis=1) <= (radius + params.voxel) ** 2
        elif small and len(foot) >= 3:
            members = np.concatenate([order[starts[k] : starts[k + 1]] for k in small])
            in_hull = _in_hull(flat[members], foot, params.voxel)
            if in_hull is None:  # a collinear footprint encloses nothing
                continue
            lower = small
            inside = np.zeros(len(flat), dtype=bool)
            inside[members] = in_hull
        else:
            continue
        share = np.bincount(label, weights=inside, minlength=n_labels) / np.maximum(voxels, 1)
        join += [(wall, k) for k in lower if share[k] >= params.container_overlap]
    if not join:
        return label
    return _components(n_labels, np.array(join))[label]


def _absorb_slivers(
    centres: np.ndarray, counts: np.ndarray, pairs: np.ndarray, label: np.ndarray, plane: np.ndarray, params: ClusterParams
) -> np.ndarray:
    """A piece whose top (98th height percentile) is within ``sliver_height`` of the table and
    which holds fewer than ``container_small_share`` of the points of a piece it touches joins
    the touching piece it shares the most pairs with, if that one is object-sized: mixed pixels
    and table bumps at an object's foot, cut off at the concave crease where they meet it, are
    not objects."""
    n_labels = int(label.max()) + 1
    size = np.bincount(label, weights=counts, minlength=n_labels)
    order, starts = _groups(label, n_labels)
    top = _tops(signed_distance(centres, plane), order, starts, np.flatnonzero(size > 0))
    a, b = label[pairs[:, 0]], label[pairs[:, 1]]
    x = a != b
    src, dst = np.r_[a[x], b[x]], np.r_[b[x], a[x]]
    sized = _object_sized(centres, counts, label, params, order, starts)
    keep = (top[src] <= params.sliver_height) & (size[src] < params.container_small_share * size[dst]) & sized[dst]
    if not keep.any():
        return label
    return _join_best(label, src[keep], dst[keep], n_labels)


def _groups(label: np.ndarray, n_labels: int) -> tuple[np.ndarray, np.ndarray]:
    """The centres grouped by label: ``order`` (V,) sorts them by label, and the members of
    label ``k`` are ``order[starts[k] : starts[k + 1]]`` (``starts`` has ``n_labels + 1`` entries)."""
    order = _stable_argsort(label)  # np.argsort(label, kind="stable") by radix passes: the same order
    return order, np.r_[0, np.cumsum(np.bincount(label, minlength=n_labels))]


def _tops(height: np.ndarray, order: np.ndarray, starts: np.ndarray, pieces) -> np.ndarray:
    """Per label (grouped by :func:`_groups`), the 98th percentile of its centres' heights (the
    piece's top, robust to a few stray centres); ``inf`` for labels not in ``pieces``."""
    top = np.full(starts.size - 1, np.inf)
    for k in pieces:
        top[k] = np.percentile(height[order[starts[k] : starts[k + 1]]], 98)
    return top


def _clusters(points: np.ndarray, label: np.ndarray, params: ClusterParams) -> tuple[list[Cluster], int]:
    """Clusters from per-point labels, largest first, ties by their smallest point index."""
    sizes = np.bincount(label)
    first = np.full(sizes.size, points.shape[0], dtype=np.int64)
    np.minimum.at(first, label, np.arange(points.shape[0]))
    order = np.lexsort((first, -sizes))
    members = _stable_argsort(label)  # np.argsort(label, kind="stable") by radix passes: the same order
    starts = np.r_[0, np.cumsum(sizes)]
    clusters, n_small = [], 0
    for lab in order:
        if sizes[lab] == 0:
            continue
        if sizes[lab] < params.min_points:
            n_small += 1
            continue
        idx = members[starts[lab] : starts[lab + 1]]
        extent = float(np.linalg.norm(points[idx].max(axis=0) - points[idx].min(axis=0)))
        if sizes[lab] > params.max_points:
            clusters.append(Cluster(idx, "too_large", f"{sizes[lab]} points exceed max_points {params.max_points}"))
        elif extent > params.max_extent:
            clusters.append(Cluster(idx, "too_large", f"extent {extent:.3f} m exceeds max_extent {params.max_extent} m"))
        else:
            clusters.append(Cluster(idx))
    return clusters, n_small


def foot_owners(
    flat: np.ndarray, height: np.ndarray, owner: np.ndarray,
    floor: float, min_height: float, tolerance: float, reach: float,
) -> np.ndarray:
    """Each object's foot: the points too near the table to be clustered that are its own.

    ``flat`` (N, 2) are the points' coordinates on the table (:func:`plane.project_2d`) and
    ``height`` (N,) their heights above it; ``owner`` (N,) the object each point belongs to (-1
    for none). A point of no object whose height lies in ``(floor, min_height]`` (above the
    table's noise, ``floor``, and below the clustering's lower limit) goes to the object of the
    nearest, along the table, of the object points lower than ``min_height + tolerance``, if that
    one lies within ``reach`` of it along the table: the bottom centimetre of an object's
    sides, which the plane's band removes, lies under its lowest clustered points. A flat thing
    beside it (a plate it stands on, a coaster) lies beside them, farther out than ``reach``
    but for a ring that wide.
    Returns the (N,) owners with the feet added (the table, and points under no object, -1).
    """
    owner = np.asarray(owner)
    out = owner.copy()
    free = np.flatnonzero((owner < 0) & (height > floor) & (height <= min_height))
    low = np.flatnonzero((owner >= 0) & (height < min_height + tolerance))
    if free.size == 0 or low.size == 0:
        return out
    tree = cKDTree(take_rows(flat, low), balanced_tree=False, compact_nodes=False)
    distance, nearest = tree.query(take_rows(flat, free), distance_upper_bound=reach)
    near = np.isfinite(distance)
    out[free[near]] = owner[low[nearest[near]]]
    return out

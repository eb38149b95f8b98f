"""The speed-ups of docs/performance.md give the results of the slow implementations they replaced.

Each test keeps the slow reference implementation (the code before the optimisation) and
checks the optimised function against it: bitwise where only the work changed, within a
stated tolerance where the floating-point summation order changed.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SAMPLES, random_rotation
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, Delaunay, cKDTree

from geograspevo import detect, load_scene
from geograspevo import cluster as cluster_module
from geograspevo import features as features_module
from geograspevo import plane as plane_module
from geograspevo.cluster import euclidean_clusters
from geograspevo.collision import Obstacles, objects_clear
from geograspevo.geometry import (
    ball_covariances,
    fit_circle,
    local_covariances,
    member_covariances,
    smallest_eigenvectors,
    take_rows,
    voxel_groups,
    voxel_means,
    voxel_representatives,
)
from geograspevo.params import ClusterParams, PlaneParams
from geograspevo.plane import _hull_candidates, fit_plane, signed_distance

# Covariances whose sums are added in another order agree to this, relative to the largest
# entry of the centre's covariance (measured: about 1e-12 on the UOC and OSD scenes).
COV_RTOL = 1e-9


# --------------------------------------------------------------------------- references


def reference_voxel_groups(points, leaf):
    cells = np.floor(points / leaf).astype(np.int64)
    cells -= cells.min(axis=0)
    dims = cells.max(axis=0) + 1
    keys = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    return inverse.reshape(-1).astype(np.int64), counts.astype(np.int64)


def reference_voxel_representatives(points, leaf):
    inverse, counts = reference_voxel_groups(points, leaf)
    sums = np.stack([np.bincount(inverse, weights=points[:, k], minlength=counts.size) for k in range(3)], 1)
    means = sums / counts[:, None]
    d2 = ((points - means[inverse]) ** 2).sum(axis=1)
    order = np.lexsort((np.arange(points.shape[0]), d2, inverse))
    first = np.r_[0, np.cumsum(counts)[:-1]]
    return order[first], inverse


def reference_local_covariances(centres, points, radius):
    tree = cKDTree(points)
    neighbours = tree.query_ball_point(centres, radius, return_sorted=False)
    count = np.fromiter((len(n) for n in neighbours), dtype=np.int64, count=len(neighbours))
    m = centres.shape[0]
    if count.sum() == 0:
        return np.zeros((m, 3, 3)), count
    flat = np.fromiter((i for n in neighbours for i in n), dtype=np.int64, count=int(count.sum()))
    owner = np.repeat(np.arange(m), count)
    p = points[flat]
    safe = np.maximum(count, 1).astype(np.float64)
    mean = np.stack([np.bincount(owner, weights=p[:, k], minlength=m) for k in range(3)], 1) / safe[:, None]
    d = p - mean[owner]
    outer = (d[:, :, None] * d[:, None, :]).reshape(-1, 9)
    cov = np.stack([np.bincount(owner, weights=outer[:, k], minlength=m) for k in range(9)], 1)
    cov = cov.reshape(m, 3, 3) / safe[:, None, None]
    cov[count < 3] = 0.0
    return cov, count


def reference_ransac_best(points, params, seed):
    """The RANSAC hypothesis of fit_plane before the speed-up (64 hypotheses a chunk, (S, H) layout)."""
    rng = np.random.default_rng(seed)
    inverse, counts = reference_voxel_groups(points, params.fit_voxel)
    sample = (
        np.stack([np.bincount(inverse, weights=points[:, k], minlength=counts.size) for k in range(3)], 1)
        / counts[:, None]
    )
    scored = sample if sample.shape[0] <= 20_000 else sample[rng.choice(sample.shape[0], 20_000, replace=False)]
    triplets = rng.integers(0, sample.shape[0], size=(params.iterations, 3))
    a, b, c = sample[triplets[:, 0]], sample[triplets[:, 1]], sample[triplets[:, 2]]
    normals = np.cross(b - a, c - a)
    norm = np.linalg.norm(normals, axis=1)
    good = norm > 1e-12
    normals = normals[good] / norm[good, None]
    offsets = -(normals * a[good]).sum(axis=1)
    best_score, best = -1.0, 0
    for start in range(0, normals.shape[0], 64):
        dist = np.abs(scored @ normals[start : start + 64].T + offsets[start : start + 64])
        score = (dist <= params.distance_threshold).sum(axis=0)
        k = int(np.argmax(score))
        if score[k] > best_score:
            best_score, best = float(score[k]), start + k
    return plane_module._orient(np.r_[normals[best], offsets[best]])


def reference_lstsq_plane(points):
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    return plane_module._orient(np.r_[vt[2], -vt[2] @ centre])


def reference_clusters(points, params):
    inverse, counts = reference_voxel_groups(points, params.voxel)
    centres = (
        np.stack([np.bincount(inverse, weights=points[:, k], minlength=counts.size) for k in range(3)], 1)
        / counts[:, None]
    )
    pairs = cKDTree(centres).query_pairs(params.tolerance, output_type="ndarray")
    n = centres.shape[0]
    graph = (
        coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        if len(pairs)
        else coo_matrix((n, n))
    )
    _, label = connected_components(graph, directed=False)
    return label[inverse]


# --------------------------------------------------------------------------- scenes


def _scene(rng, n_plane=30_000, n_objects=4):
    """A tilted table with blobs on it, in front of a camera at the origin."""
    rot = random_rotation(rng)
    if (rot @ [0, 0, 1])[2] > 0:
        rot = rot @ np.diag([1, -1, -1])
    xy = rng.uniform(-0.4, 0.4, size=(n_plane, 2))
    parts = [np.c_[xy, rng.normal(scale=0.002, size=n_plane)]]
    for _ in range(n_objects):
        centre = np.r_[rng.uniform(-0.3, 0.3, 2), 0.05]
        parts.append(centre + rng.normal(scale=[0.02, 0.02, 0.03], size=(3000, 3)))
    return np.concatenate(parts) @ rot.T + [0, 0, 1.0]


def _clouds(rng):
    yield rng.uniform(-1, 1, size=(20_000, 3))
    yield _scene(rng)
    yield np.repeat(rng.uniform(0, 0.05, size=(300, 3)), 3, axis=0)  # duplicated points: ties
    yield rng.uniform(0, 0.01, size=(200, 3)) * [1, 1, 0]  # flat
    yield np.zeros((1, 3))


# --------------------------------------------------------------------------- geometry


@pytest.mark.parametrize("leaf", [0.001, 0.004, 0.005, 0.0125, 0.1])
def test_voxel_groups_and_representatives_are_bitwise_the_reference(rng, leaf):
    for pts in _clouds(rng):
        for got, want in zip(voxel_groups(pts, leaf), reference_voxel_groups(pts, leaf)):
            np.testing.assert_array_equal(got, want)
        for got, want in zip(voxel_representatives(pts, leaf), reference_voxel_representatives(pts, leaf)):
            np.testing.assert_array_equal(got, want)


def test_voxel_groups_many_radix_passes(rng):
    pts = rng.uniform(-50, 50, size=(5000, 3))  # 1e5 cells a side: keys need 50 bits
    for got, want in zip(voxel_groups(pts, 0.001), reference_voxel_groups(pts, 0.001)):
        np.testing.assert_array_equal(got, want)


def test_local_covariances_is_bitwise_the_reference(rng):
    pts = _scene(rng, n_plane=8000, n_objects=2)
    centres = pts[rng.choice(pts.shape[0], 300, replace=False)]
    for radius in (0.01, 0.03):
        for got, want in zip(
            local_covariances(centres, pts, radius), reference_local_covariances(centres, pts, radius)
        ):
            np.testing.assert_array_equal(got, want)


def _assert_covariances_close(got, want):
    (cov, count), (ref_cov, ref_count) = got, want
    np.testing.assert_array_equal(count, ref_count)
    scale = np.abs(ref_cov).max(axis=(1, 2)) + 1e-300
    assert (np.abs(cov - ref_cov).max(axis=(1, 2)) <= COV_RTOL * scale).all()


def test_ball_covariances_match_the_reference(rng):
    pts = _scene(rng, n_plane=8000, n_objects=2)
    centres = np.concatenate([pts[rng.choice(pts.shape[0], 300, replace=False)], [[5.0, 5.0, 5.0]]])  # one isolated
    for radius in (0.005, 0.01, 0.03):
        _assert_covariances_close(
            ball_covariances(centres, pts, radius), reference_local_covariances(centres, pts, radius)
        )
    cov, count = ball_covariances(centres, pts[:2], 0.01)  # fewer than 3 neighbours everywhere
    assert (cov == 0).all() and count.max() <= 2
    assert ball_covariances(np.zeros((0, 3)), pts, 0.01)[0].shape == (0, 3, 3)


def test_ball_covariances_same_neighbours_at_the_rim():
    """On a millimetre grid many points lie exactly at the radius: the neighbour sets still agree."""
    g = np.arange(-10, 11) * 0.001
    x, y, z = np.meshgrid(g, g, g[:3])
    pts = np.c_[x.ravel(), y.ravel(), z.ravel()] + [0.3, -0.2, 0.8]
    for radius in (0.003, 0.005, 0.01):
        _assert_covariances_close(
            ball_covariances(pts[::37], pts, radius), reference_local_covariances(pts[::37], pts, radius)
        )


def test_ball_covariances_on_real_objects(shared_data):
    scene = load_scene(shared_data / "clouds" / "osd_learn0.pcd")
    result = detect(scene, "paper-3f", seed=0)
    for obj in result.objects[:4]:
        cloud = scene.points[obj.cluster_indices]
        centres = cloud[voxel_representatives(cloud, 0.0125)[0]]
        _assert_covariances_close(
            ball_covariances(centres, cloud, 0.025), reference_local_covariances(centres, cloud, 0.025)
        )


def reference_ball_covariances(centres, points, radius):
    """ball_covariances before the tree reuse and the 32-bit gather: a fresh tree, a column of
    ones for the counts."""
    m = centres.shape[0]
    if m == 0 or points.shape[0] == 0:
        return np.zeros((m, 3, 3)), np.zeros(m, dtype=np.int64)
    near = cKDTree(centres).sparse_distance_matrix(cKDTree(points), radius, output_type="ndarray")
    q = points - centres.mean(axis=0)
    rows = near["i"]
    order = np.argsort(rows.astype(np.uint16) if m <= 65_536 else rows, kind="stable")
    indptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=m), out=indptr[1:])
    member = csr_matrix((np.ones(rows.size), near["j"][order], indptr), shape=(m, points.shape[0]))
    moments = np.empty((q.shape[0], 10))
    moments[:, 0] = 1.0
    moments[:, 1:4] = q
    upper = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
    for col, (i, j) in enumerate(upper):
        moments[:, 4 + col] = q[:, i] * q[:, j]
    total = member @ moments
    count = np.rint(total[:, 0]).astype(np.int64)
    safe = np.maximum(count, 1).astype(np.float64)
    mean = total[:, 1:4] / safe[:, None]
    cov = np.empty((m, 3, 3))
    for col, (i, j) in enumerate(upper):
        cov[:, i, j] = cov[:, j, i] = total[:, 4 + col] / safe - mean[:, i] * mean[:, j]
    cov[count < 3] = 0.0
    return cov, count


def _assert_bitwise(got, want):
    for g, w in zip(got, want):
        assert g.dtype == w.dtype and g.shape == w.shape
        assert g.tobytes() == w.tobytes()


def test_ball_covariances_are_bitwise_the_previous_version(rng):
    pts = _scene(rng, n_plane=8000, n_objects=2)
    support = pts[::3].copy()
    for radius in (0.005, 0.01, 0.025):
        for k in range(3):  # the first call builds the support's tree, the others reuse it
            centres = pts[rng.choice(pts.shape[0], 200 + 50 * k, replace=False)]
            got = ball_covariances(centres, support, radius)
            _assert_bitwise(got, reference_ball_covariances(centres, support, radius))


def test_ball_covariances_tree_is_not_reused_for_changed_points(rng):
    pts = _scene(rng, n_plane=4000, n_objects=2)
    centres = pts[::50]
    ball_covariances(centres, pts, 0.02)
    pts[::2] += 0.003  # the same array, changed in place after its tree was built
    _assert_bitwise(ball_covariances(centres, pts, 0.02), reference_ball_covariances(centres, pts, 0.02))
    other = pts.copy()
    other[0, 0] = np.nextafter(other[0, 0], np.inf)  # one bit apart
    _assert_bitwise(ball_covariances(centres, other, 0.02), reference_ball_covariances(centres, other, 0.02))
    for cloud in _clouds(rng):  # many clouds: old trees leave the cache
        _assert_bitwise(ball_covariances(cloud[::7], cloud, 0.01), reference_ball_covariances(cloud[::7], cloud, 0.01))


def test_take_rows_is_indexing(rng):
    a = rng.normal(size=(500, 3))
    indices = (rng.integers(0, 500, 1000), rng.random(500) < 0.3, np.zeros(0, np.int64), np.zeros(500, bool))
    for index in indices:
        for arr in (a, a[:, 0], rng.integers(0, 9, size=(500, 2))):
            got, want = take_rows(arr, index), arr[index]
            assert got.dtype == want.dtype and got.shape == want.shape and got.tobytes() == want.tobytes()
    with pytest.raises(IndexError):
        take_rows(a, np.ones(499, dtype=bool))
    with pytest.raises(IndexError):
        take_rows(a, [500])


def reference_fit_circle(xy):
    shift = xy.mean(axis=0)
    q = xy - shift
    a = np.c_[q, np.ones(len(q))]
    sol, *_ = np.linalg.lstsq(a, (q**2).sum(axis=1), rcond=None)
    centre = sol[:2] / 2.0
    radius = float(np.sqrt(max(sol[2] + centre @ centre, 0.0)))
    rms = float(np.sqrt(np.mean((np.linalg.norm(q - centre, axis=1) - radius) ** 2)))
    return centre + shift, radius, rms


def test_fit_circle_is_bitwise_the_reference(rng):
    for k in (3, 10, 200, 5000):
        angle = rng.uniform(0, 2 * np.pi, k)
        xy = np.c_[np.cos(angle), np.sin(angle)] * 0.03 + rng.normal(scale=1e-3, size=(k, 2)) + [0.4, -0.2]
        got, want = fit_circle(xy), reference_fit_circle(xy)
        assert got[0].tobytes() == want[0].tobytes() and got[1:] == want[1:]


def reference_pair_normals(centres, i, j):
    n = centres.shape[0]
    rows, cols = np.r_[i, j, np.arange(n)], np.r_[j, i, np.arange(n)]
    member = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n))
    cov, count = member_covariances(member, centres - centres.mean(axis=0))
    w, normals = smallest_eigenvectors(cov)
    normals[np.einsum("ij,ij->i", normals, centres) > 0] *= -1.0
    total = w.sum(axis=1)
    surface = (count >= 4) & (total > 0) & (w[:, 1] > cluster_module._LINE_RATIO * w[:, 2])
    variation = np.where(surface, w[:, 0] / np.where(total > 0, total, 1.0), 1.0)
    return normals, variation


def test_pair_normals_are_bitwise_the_reference(rng):
    pts = _scene(rng, n_plane=20_000)
    centres = voxel_means(pts, *voxel_groups(pts, 0.004))
    near = cKDTree(centres).query_pairs(0.01, output_type="ndarray")
    i, j = near[:, 0], near[:, 1]
    _assert_bitwise(cluster_module._pair_normals(centres, i, j), reference_pair_normals(centres, i, j))


def test_convex_segments_skip_the_radius_filter_only_when_it_keeps_every_pair(rng):
    pts = _scene(rng, n_plane=20_000)
    inverse, counts = voxel_groups(pts, 0.004)
    centres = voxel_means(pts, inverse, counts)
    pairs = cKDTree(centres).query_pairs(0.015, output_type="ndarray")
    for params in (ClusterParams(), ClusterParams(normal_radius=0.008), ClusterParams(adjacency_voxels=3.0)):
        want = reference_convex_segments(centres, pairs, params)
        np.testing.assert_array_equal(cluster_module.convex_segments(centres, pairs, params), want)


def test_dense_ranks_are_unique_inverse(rng):
    cases = (rng.integers(-1, 50, 1000), rng.integers(0, 3, 7), np.array([5]), np.arange(10)[::-1] * 3)
    for values in (*cases, np.zeros(0, np.int64)):
        got = cluster_module._dense_ranks(values)
        want = np.unique(values, return_inverse=True)[1]
        assert got.dtype == want.dtype and np.array_equal(got, want)


def reference_convex_segments(centres, pairs, params):
    """convex_segments before this session: the radius filter always applied."""
    adjacency = params.adjacency_voxels * params.voxel
    tree = cKDTree(centres, balanced_tree=False, compact_nodes=False)
    near = tree.query_pairs(min(max(params.normal_radius, adjacency), params.tolerance), output_type="ndarray")
    offset = centres[near[:, 0]] - centres[near[:, 1]]
    dist = np.sqrt(np.einsum("ij,ij->i", offset, offset))
    in_radius = dist <= params.normal_radius
    normals, variation = reference_pair_normals(centres, near[in_radius, 0], near[in_radius, 1])
    label = cluster_module._regions(centres, pairs, near, offset, dist, normals, variation, params)
    return cluster_module._join_convex(centres, pairs, label, normals, params)


# --------------------------------------------------------------------------- plane


def test_ransac_picks_the_reference_hypothesis(rng, monkeypatch):
    """With one refinement step undone (refine = identity), fit_plane returns the RANSAC winner
    of all ``iterations`` hypotheses (the stopping rule off: at least as many as at most)."""
    params = PlaneParams(min_iterations=PlaneParams().iterations)
    for _ in range(4):
        pts = _scene(rng, n_plane=int(rng.integers(20_000, 60_000)))
        want = reference_ransac_best(pts, params, seed=7)
        captured = []

        def first_refinement(points, captured=captured):
            captured.append(points.shape[0])
            return reference_lstsq_plane(points)

        monkeypatch.setattr(plane_module, "_lstsq_plane", first_refinement)
        fit_plane(pts, params, seed=7)
        monkeypatch.undo()
        inliers = np.abs(signed_distance(pts, want)) <= params.distance_threshold
        assert captured[0] == int(inliers.sum())  # the first refinement saw the reference winner's inliers


def test_project_2d_matches_the_matrix_product(rng):
    pts = _scene(rng)
    coeffs = fit_plane(pts).coefficients
    want = pts @ plane_module.plane_basis(coeffs[:3]).T
    np.testing.assert_allclose(plane_module.project_2d(pts, coeffs), want, rtol=0, atol=1e-15)


def test_hull_candidates_keep_the_hull(rng):
    clouds = [
        rng.uniform(-1, 1, size=(50_000, 2)),
        rng.normal(size=(20_000, 2)) * [0.3, 0.01],
        np.c_[np.linspace(0, 1, 100), np.zeros(100)] + rng.normal(scale=1e-9, size=(100, 2)),  # nearly a segment
        rng.uniform(-1, 1, size=(5, 2)),
    ]
    for flat in clouds:
        want = ConvexHull(flat)
        keep = _hull_candidates(flat)
        got = ConvexHull(flat[keep])
        assert set(keep[got.vertices].tolist()) == set(want.vertices.tolist())
        assert got.volume == pytest.approx(want.volume, rel=1e-12)


def reference_footprint_inside(plane, points, margin):
    centre = plane.hull_2d.mean(axis=0)
    d = plane.hull_2d - centre
    r = np.linalg.norm(d, axis=1, keepdims=True)
    grown = centre + d * (1.0 + margin / np.maximum(r, 1e-9))
    return Delaunay(grown).find_simplex(plane_module.project_2d(points, plane.coefficients)) >= 0


def test_footprint_inside_is_the_delaunay_test(rng):
    for _ in range(3):
        pts = _scene(rng)
        plane = fit_plane(pts, PlaneParams(), seed=0)
        probe = pts[rng.choice(pts.shape[0], 5000, replace=False)] + rng.normal(scale=0.05, size=(5000, 3))
        for margin in (0.0, 0.02):
            np.testing.assert_array_equal(
                plane.footprint_inside(probe, margin), reference_footprint_inside(plane, probe, margin)
            )


def test_fit_plane_matches_the_reference_pipeline(rng):
    params = PlaneParams()
    for _ in range(3):
        pts = _scene(rng)
        plane = fit_plane(pts, params, seed=0)
        coeffs = reference_ransac_best(pts, params, seed=0)
        for _ in range(2):
            coeffs = reference_lstsq_plane(pts[np.abs(signed_distance(pts, coeffs)) <= params.distance_threshold])
        inliers = np.abs(signed_distance(pts, coeffs)) <= params.distance_threshold
        np.testing.assert_array_equal(plane.coefficients, coeffs)
        np.testing.assert_array_equal(plane.inliers, inliers)
        flat = plane_module.project_2d(pts[inliers], coeffs)
        assert abs(ConvexHull(plane.hull_2d).volume - ConvexHull(flat).volume) < 1e-12


# --------------------------------------------------------------------------- clusters and collisions


def test_clusters_are_the_reference_components(rng):
    pts = _scene(rng, n_plane=0, n_objects=8)
    params = ClusterParams(min_points=10)
    label = reference_clusters(pts, params)
    clusters, _ = euclidean_clusters(pts, params)
    for c in clusters:
        assert np.unique(label[c.indices]).size == 1
        assert (label == label[c.indices[0]]).sum() == c.n_points


def test_unbalanced_obstacle_tree_gives_the_same_answers(rng):
    pts = rng.uniform(-0.2, 0.2, size=(20_000, 3))
    owner = rng.integers(-1, 4, size=pts.shape[0])
    obstacles = Obstacles.build(None, pts, owner)
    balanced = Obstacles(plane=None, points=pts, owner=owner, tree=cKDTree(pts))
    centres = rng.uniform(-0.25, 0.25, size=(500, 3))
    for object_id in (0, 3):
        np.testing.assert_array_equal(
            objects_clear(centres, 0.01, obstacles, object_id), objects_clear(centres, 0.01, balanced, object_id)
        )


# --------------------------------------------------------------------------- end to end


@pytest.mark.parametrize("sample", ["synthetic_tabletop", "table_mug"])
@pytest.mark.parametrize("gripper", ["paper-3f", "robotiq-2f-85", "qb-softhand"])
def test_detect_with_the_reference_normals_gives_the_same_json(monkeypatch, sample, gripper):
    scene = load_scene(SAMPLES / sample)
    fast = detect(scene, gripper, seed=0).to_dict()
    monkeypatch.setattr(features_module, "ball_covariances", reference_local_covariances)
    monkeypatch.setattr(plane_module, "_hull_candidates", lambda flat: np.arange(flat.shape[0]))
    slow = detect(scene, gripper, seed=0).to_dict()
    fast["timing_ms"] = slow["timing_ms"] = None
    assert fast == slow

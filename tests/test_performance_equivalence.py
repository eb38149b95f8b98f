"""The speed-ups of docs/performance.md give the results of the slow implementations they replaced.

Each test keeps the slow reference implementation (the code before the optimisation) and
checks the optimised function against it: bitwise where only the work changed, within a
stated tolerance where the floating-point summation order changed.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SAMPLES, random_rotation
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, Delaunay, cKDTree

from geograspevo import detect, load_scene
from geograspevo import features as features_module
from geograspevo import plane as plane_module
from geograspevo.cluster import euclidean_clusters
from geograspevo.collision import Obstacles, objects_clear
from geograspevo.geometry import ball_covariances, local_covariances, voxel_groups, voxel_representatives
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
        cloud = scene.points[obj.indices]
        centres = cloud[voxel_representatives(cloud, 0.0125)[0]]
        _assert_covariances_close(
            ball_covariances(centres, cloud, 0.025), reference_local_covariances(centres, cloud, 0.025)
        )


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

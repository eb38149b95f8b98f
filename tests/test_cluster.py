import numpy as np

from geograspevo.cluster import euclidean_clusters
from geograspevo.params import ClusterParams


def test_separated_blobs_become_clusters(rng):
    a = rng.normal(scale=0.01, size=(3000, 3))
    b = rng.normal(scale=0.01, size=(1000, 3)) + [0.2, 0, 0]
    noise = np.array([[1.0, 1.0, 1.0]])
    pts = np.concatenate([b, a, noise])
    clusters, n_small = euclidean_clusters(pts, ClusterParams(min_points=50))
    assert [c.n_points for c in clusters] == [3000, 1000]  # largest first
    assert set(clusters[0].indices.tolist()) == set(range(1000, 4000))
    assert n_small == 1


def test_gap_below_tolerance_joins(rng):
    line = np.c_[np.arange(0, 0.3, 0.005), np.zeros(60), np.zeros(60)]
    clusters, _ = euclidean_clusters(line, ClusterParams(min_points=10, tolerance=0.012))
    assert len(clusters) == 1
    gap = np.concatenate([line, line + [0.35, 0, 0]])
    clusters, _ = euclidean_clusters(gap, ClusterParams(min_points=10, tolerance=0.012))
    assert len(clusters) == 2


def test_too_large_cluster_is_reported(rng):
    wall = rng.uniform(0, 1.0, size=(40000, 3)) * [1, 1, 0]
    clusters, _ = euclidean_clusters(wall, ClusterParams(min_points=10))
    assert clusters[0].status == "too_large" and "max_extent" in clusters[0].reason


def test_empty():
    assert euclidean_clusters(np.zeros((0, 3))) == ([], 0)


# --------------------------------------------------------------------------- touching objects
# Views rendered from meshes with Open3D's RaycastingScene (geograspevo.synth.render_depth), with
# depth noise of 0.5 mm at 1 m growing with the square of the depth: the answer (which mesh
# each point came from) is known by construction.

from geograspevo.cluster import convex_segments  # noqa: E402
from geograspevo.errors import ConfigError  # noqa: E402
from geograspevo.geometry import voxel_groups, voxel_means  # noqa: E402
from geograspevo.io import Intrinsics, depth_to_points  # noqa: E402

import pytest  # noqa: E402

INTR = Intrinsics(width=640, height=480, fx=570.0, fy=570.0, cx=319.5, cy=239.5)


def _box(x0, x1, y0, y1, z0, z1):
    v = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], dtype=float)
    t = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, t


def _rings(radii_heights, n=64):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return [np.c_[r * np.cos(a), r * np.sin(a), np.full(n, z)] for r, z in radii_heights]


def _bands(first_ring, n_bands, n=64):
    t = []
    for s in range(first_ring, first_ring + n_bands):
        for k in range(n):
            p, q = s * n + k, s * n + (k + 1) % n
            t += [[p, q, p + n], [q, q + n, p + n]]
    return t


def _can(cx, cy, r, z0, z1, n=64):
    v = np.concatenate(_rings([(r, z0), (r, z1)], n) + [np.array([[0.0, 0, z0], [0.0, 0, z1]])])
    t = _bands(0, 1, n) + [[2 * n, (k + 1) % n, k] for k in range(n)] + [[2 * n + 1, n + k, n + (k + 1) % n] for k in range(n)]
    return v + [cx, cy, 0], np.array(t)


def _lying_can(r, length, n=64):
    v, t = _can(0, 0, r, -length / 2, length / 2, n)
    return np.c_[v[:, 2], v[:, 0], v[:, 1] + r], t  # axis along x, resting on z = 0


def _cup(r, wall, height, bottom, rim=True, n=64):
    """An open cup: outer wall, rim ring (optional: sensors often miss it), inner wall, bottom."""
    v = np.concatenate(_rings([(r, 0), (r, height), (r - wall, height), (r - wall, bottom)], n) + [np.array([[0.0, 0, 0], [0.0, 0, bottom]])])
    t = _bands(0, 1, n) + (_bands(1, 1, n) if rim else []) + _bands(2, 1, n)
    t += [[4 * n, (k + 1) % n, k] for k in range(n)] + [[4 * n + 1, 3 * n + k, 3 * n + (k + 1) % n] for k in range(n)]
    return v, np.array(t)


def _view(meshes, rng, azimuth_deg, elevation_deg=50.0, distance=0.75):
    """Points (camera frame), the mesh index of each, and the table plane [a, b, c, d] towards the camera."""
    from geograspevo.synth import render_depth

    from conftest import table_camera

    eye, table2cam = table_camera(elevation_deg, azimuth_deg, distance)
    depth, mesh, _ = render_depth([((v - eye) @ table2cam.T, t) for v, t in meshes], INTR)
    depth = np.where(depth > 0, depth + rng.normal(scale=0.0005, size=depth.shape) * depth**2, 0.0)
    points, pixels = depth_to_points(depth, INTR)
    normal = table2cam @ [0, 0, 1.0]
    return points, mesh.reshape(-1)[pixels], np.r_[normal, normal @ (table2cam @ eye)]


def _objects(clusters, truth):
    """Per cluster, the share of its points from its main mesh."""
    return [np.bincount(truth[c.indices]).max() / c.n_points for c in clusters]


TOUCHING = {
    "can on a box": [_box(-0.1, 0.1, -0.075, 0.075, 0, 0.05), _can(0, 0, 0.035, 0.05, 0.15)],
    "can beside a box": [_box(-0.1, 0.0, -0.05, 0.05, 0, 0.08), _can(0.035, 0.0, 0.035, 0, 0.12)],
    "short box in front of a tall one": [_box(-0.06, 0.06, -0.03, 0.03, 0, 0.05), _box(-0.05, 0.05, 0.03, 0.09, 0, 0.12)],
}


@pytest.mark.parametrize("name", sorted(TOUCHING))
def test_touching_objects_are_split(rng, name):
    points, truth, plane = _view(TOUCHING[name], rng, azimuth_deg=-60)
    whole, _ = euclidean_clusters(points, ClusterParams(split=False), plane)
    assert len(whole) == 1  # one Euclidean component: the plain clustering merges them
    clusters, _ = euclidean_clusters(points, ClusterParams(), plane)
    assert len(clusters) == 2
    assert min(_objects(clusters, truth)) > 0.95
    assert sum(c.n_points for c in clusters) > 0.97 * points.shape[0]


SINGLE = {
    "box": _box(-0.05, 0.05, -0.04, 0.04, 0, 0.15),
    "standing can": _can(0, 0, 0.035, 0, 0.12),
    "lying can": _lying_can(0.035, 0.12),
    "cup": _cup(0.04, 0.003, 0.09, 0.006),
    "cup without its rim": _cup(0.04, 0.004, 0.09, 0.006, rim=False),
}


@pytest.mark.parametrize("name", sorted(SINGLE))
@pytest.mark.parametrize("azimuth", [-90, 0, 45])
def test_single_objects_stay_whole(rng, name, azimuth):
    points, _, plane = _view([SINGLE[name]], rng, azimuth_deg=azimuth)
    clusters, _ = euclidean_clusters(points, ClusterParams(), plane)
    assert [c.n_points for c in clusters] == [points.shape[0]]


def test_the_inside_of_a_rimless_cup_needs_the_plane(rng):
    """Without its rim the cup's inside is cut from its wall; the round-wall test rejoins them."""
    points, _, plane = _view([_cup(0.04, 0.004, 0.09, 0.006, rim=False)], rng, azimuth_deg=0, elevation_deg=40)
    assert len(euclidean_clusters(points, ClusterParams(), None)[0]) == 2
    assert len(euclidean_clusters(points, ClusterParams(), plane)[0]) == 1


def test_a_can_inside_a_round_wall_but_above_it_stays_apart(rng):
    """A tall can standing in a rimless cup rises above the wall: two objects."""
    cup = _cup(0.06, 0.004, 0.05, 0.006, rim=False)
    points, truth, plane = _view([cup, _can(0, 0, 0.02, 0.006, 0.15)], rng, azimuth_deg=0, elevation_deg=60)
    clusters, _ = euclidean_clusters(points, ClusterParams(), plane)
    owners = {int(np.bincount(truth[c.indices]).argmax()) for c in clusters if c.n_points > 300}
    assert owners == {0, 1}


def test_segments_refine_the_euclidean_components(rng):
    pts = np.concatenate([rng.normal(scale=0.02, size=(4000, 3)) + [x, 0, 0.8] for x in (-0.2, 0.0, 0.2)])
    params = ClusterParams()
    inverse, counts = voxel_groups(pts, params.voxel)
    centres = voxel_means(pts, inverse, counts)
    from scipy.spatial import cKDTree

    pairs = cKDTree(centres).query_pairs(params.tolerance, output_type="ndarray")
    plain = euclidean_clusters(pts, ClusterParams(split=False, min_points=1))[0]
    component = np.empty(pts.shape[0], dtype=int)
    for k, c in enumerate(plain):
        component[c.indices] = k
    segment = convex_segments(centres, pairs, params)[inverse]
    for s in np.unique(segment):
        assert np.unique(component[segment == s]).size == 1
    np.testing.assert_array_equal(segment, convex_segments(centres, pairs, params)[inverse])  # deterministic


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"tolerance": 0.0}, "cluster.tolerance"),
        ({"normal_radius": -0.01}, "cluster.normal_radius"),
        ({"boundary_vote": 1.5}, r"cluster.boundary_vote: expected a number in \[0, 1\]"),
        ({"tangent_angle_deg": 120.0}, "cluster.tangent_angle_deg"),
        ({"container_radius_max": 0.0}, "cluster.container_radius_max"),
        ({"min_points": 0}, "cluster.min_points: expected a whole number"),
        ({"region_min_voxels": 2.5}, "cluster.region_min_voxels"),
    ],
)
def test_cluster_params_are_checked(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        ClusterParams(**kwargs)


def test_a_low_sliver_at_an_objects_foot_joins_it_but_a_flat_object_does_not():
    """Pieces as the split leaves them (labels given): a box's wall, and beside its foot a low
    piece touching it. Table: z = 0, normal +z towards a camera above."""
    from scipy.spatial import cKDTree

    from geograspevo.cluster import _absorb_slivers

    grid = np.arange(0.0, 0.1, 0.004)
    wall = np.array([[x, 0.0, z] for x in grid for z in np.arange(0.0, 0.15, 0.004)])  # 975 centres
    plane = np.array([0.0, 0.0, 1.0, 0.0])
    params = ClusterParams()

    def joined(low: np.ndarray) -> bool:
        centres = np.vstack([wall, low])
        counts = np.ones(len(centres))
        label = np.r_[np.zeros(len(wall), dtype=int), np.ones(len(low), dtype=int)]
        pairs = cKDTree(centres).query_pairs(params.tolerance, output_type="ndarray")
        return np.unique(_absorb_slivers(centres, counts, pairs, label, plane, params)).size == 1

    sliver = np.array([[x, -0.004, z] for x in grid for z in (0.004, 0.012)])  # 50 centres, 5 % of the wall, 1.2 cm high
    assert joined(sliver)
    assert not joined(sliver + [0.0, 0.0, 0.03])  # as small, but 4.2 cm high: an object on its own
    book = np.array([[x, -y, z] for x in grid for y in np.arange(0.004, 0.044, 0.004) for z in (0.004, 0.012)])
    assert not joined(book)  # as low, but half the wall's size


def test_a_crate_keeps_what_stands_inside_it_apart(rng):
    """Three walls of a 50 cm crate (too large to be an object) round a can: the can is not
    the crate's inside, though it stands in its footprint below its top."""
    walls = [_box(-0.25, 0.25, 0.23, 0.25, 0, 0.3), _box(-0.25, -0.23, -0.25, 0.25, 0, 0.3), _box(0.23, 0.25, -0.25, 0.25, 0, 0.3)]
    points, truth, plane = _view(walls + [_can(0, 0.05, 0.035, 0, 0.1)], rng, azimuth_deg=-90, elevation_deg=60, distance=1.0)
    clusters, _ = euclidean_clusters(points, ClusterParams(), plane)
    cans = [c for c in clusters if np.mean(truth[c.indices] == 3) > 0.95]
    assert len(cans) == 1 and cans[0].n_points >= 0.95 * np.sum(truth == 3)


@pytest.mark.parametrize("azimuth", [-90, -30, 20])
def test_a_pen_is_one_cluster(rng, azimuth):
    """A lying pen (6 mm radius, 14 cm): a thin curved strip in view, one object."""
    points, _, plane = _view([_lying_can(0.006, 0.14)], rng, azimuth_deg=azimuth, elevation_deg=55, distance=0.6)
    assert [c.n_points for c in euclidean_clusters(points, ClusterParams(), plane)[0]] == [points.shape[0]]


def _walled_tray(floor_height=0.03, floor_shift=(0.0, 0.0), spacing=0.003):
    """Table-frame points (z up) of a corner of a large tray: its front wall (y = -0.04, x from
    -0.2 to 0.2) and right wall (x = 0.2, y up to 0.2), outer faces, 5 cm high (too large for a
    round wall), and a floor patch inside the corner, 2 cm from both walls: two Euclidean
    components. Returns (wall, floor)."""
    s = np.arange(-0.2, 0.2 + 1e-9, spacing)
    t = np.arange(-0.04, 0.2 + 1e-9, spacing)
    z = np.arange(0.0, 0.05 + 1e-9, spacing)
    front = np.array([[x, -0.04, h] for x in s for h in z])
    side = np.array([[0.2, y, h] for y in t for h in z])
    fx = np.arange(0.08, 0.18 + 1e-9, spacing) + floor_shift[0]
    fy = np.arange(-0.02, 0.06 + 1e-9, spacing) + floor_shift[1]
    floor = np.array([[x, y, floor_height] for x in fx for y in fy])
    return np.vstack([front, side]), floor


def _tray_clusters(floor_height=0.03, floor_shift=(0.0, 0.0), veiled=True):
    """Clusters of the tray seen from the front and above, with five veils from the front wall's
    top edge to the floor's front edge when ``veiled``; the number of wall points."""
    from conftest import table_camera

    wall, floor = _walled_tray(floor_height, floor_shift)
    eye, table2cam = table_camera(45.0, -90.0, 0.7)
    points = (np.vstack([wall, floor]) - eye) @ table2cam.T
    normal = table2cam @ [0, 0, 1.0]
    plane = np.r_[normal, normal @ (table2cam @ eye)]
    top_edge = np.flatnonzero((np.abs(wall[:, 1] + 0.04) < 1e-9) & (wall[:, 2] > wall[:, 2].max() - 1e-9) & (np.abs(wall[:, 0] - 0.13) < 0.02))[:5]
    floor_edge = wall.shape[0] + np.flatnonzero(np.abs(floor[:, 1] - floor[:, 1].min()) < 1e-9)[: len(top_edge)]
    veils = np.stack([top_edge, floor_edge], axis=1) if veiled else None
    clusters, _ = euclidean_clusters(points, ClusterParams(), plane, veils)
    return clusters, wall.shape[0]


def test_veils_rejoin_an_inside_that_only_they_joined_to_its_wall():
    """What the mixed-pixel filter dropped still says which pieces were one surface seen past its
    edge: the floor inside the tray joins the walls (below their top, above their middle, in
    their footprint); without the veils it stays apart."""
    clusters, n_wall = _tray_clusters(veiled=False)
    owners = [set(np.unique(c.indices >= n_wall).tolist()) for c in clusters]
    assert {True} in owners  # the floor on its own
    clusters, n_wall = _tray_clusters()
    floor_cluster = [c for c in clusters if (c.indices >= n_wall).any()]
    assert len(floor_cluster) == 1 and (floor_cluster[0].indices < n_wall).any()


@pytest.mark.parametrize(
    "floor_height, floor_shift",
    [(0.08, (0.0, 0.0)), (0.01, (0.0, 0.0)), (0.03, (-0.3, 0.1))],
    ids=["rises above the walls", "below their middle", "outside their footprint"],
)
def test_veils_do_not_join_what_is_no_inside(floor_height, floor_shift):
    clusters, n_wall = _tray_clusters(floor_height, floor_shift)
    assert all(not ((c.indices >= n_wall).any() and (c.indices < n_wall).any()) for c in clusters)


# --------------------------------------------------------------------------- an object's foot


def test_foot_owners_takes_an_object_s_low_sides_and_leaves_the_table(rng):
    from geograspevo.cluster import foot_owners

    # A table at z = 0 with 2 mm of noise, and a 6 cm cube's two seen sides down to the table.
    table = np.c_[rng.uniform(-0.2, 0.2, size=(20000, 2)), rng.normal(scale=0.002, size=20000)]
    side_z = np.arange(0.0, 0.06, 0.002)
    side_s = np.arange(-0.03, 0.03, 0.002)
    s, z = np.meshgrid(side_s, side_z)
    front = np.c_[s.ravel(), np.full(s.size, -0.03), z.ravel()]
    left = np.c_[np.full(s.size, -0.03), s.ravel(), z.ravel()]
    cube = np.r_[front, left]
    stray = np.array([[0.15, 0.15, 0.008]])  # a point above the noise far from any object
    points = np.r_[table, cube, stray]
    height = points[:, 2]
    min_height = 0.01
    owner = np.full(points.shape[0], -1)
    cube_at = np.arange(table.shape[0], table.shape[0] + cube.shape[0])
    owner[cube_at[cube[:, 2] > min_height]] = 0  # what the clustering got
    floor = float(np.quantile(np.abs(table[:, 2]), 0.99))
    out = foot_owners(points[:, :2], height, owner, floor, min_height, 0.015, 0.005)
    foot = cube_at[(cube[:, 2] > floor) & (cube[:, 2] <= min_height)]
    assert foot.size > 0 and np.all(out[foot] == 0)  # the cube's sides from the noise up are its own
    assert np.all(out[cube_at[cube[:, 2] <= floor]] == -1)  # below the table's noise: not told from it
    table_taken = np.count_nonzero(out[: table.shape[0]] >= 0)
    assert table_taken <= 0.01 * table.shape[0] and table_taken < foot.size
    assert out[-1] == -1  # under no object
    assert np.array_equal(out[owner >= 0], owner[owner >= 0])  # the clusters keep their points
    coaster = np.array([[0.0, -0.045, 0.006], [-0.045, 0.0, 0.006]])  # 6 mm high, 1.5 cm out from the sides
    with_coaster = np.r_[points, coaster]
    out = foot_owners(with_coaster[:, :2], with_coaster[:, 2], np.r_[owner, -1, -1], floor, min_height, 0.015, 0.005)
    assert np.all(out[-2:] == -1)  # beside the cube, not under it


def test_foot_parameters_are_checked():
    import pytest

    from geograspevo.errors import ConfigError

    for bad in (dict(foot_reach=0.0), dict(foot_reach=-0.005), dict(foot_quantile=1.5), dict(foot_quantile="high")):
        with pytest.raises(ConfigError, match="cluster.foot_"):
            ClusterParams(**bad)
    assert ClusterParams(foot_quantile=None).foot_quantile is None  # no feet

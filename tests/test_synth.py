import json
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from geograspevo.errors import ConfigError, GeometryError, InputError
from geograspevo.io import Intrinsics, depth_to_points
from geograspevo.synth import (
    MeshObject,
    NoiseParams,
    SceneParams,
    apply_depth_noise,
    depth_edges,
    load_meshes,
    make_scene,
    make_scenes,
    mesh_object,
    render_depth,
    stable_poses,
)

from conftest import random_rotation

SMALL = SceneParams(width=320, height=240, fx=300.0, fy=300.0)  # same field of view, 4x fewer rays


def _o3d():
    import open3d

    return open3d


def box_arrays(size) -> tuple[np.ndarray, np.ndarray]:
    """A closed box mesh centred on the origin, (8, 3) vertices and (12, 3) triangles."""
    box = _o3d().geometry.TriangleMesh.create_box(*size)
    return np.asarray(box.vertices) - np.asarray(size) / 2.0, np.asarray(box.triangles)


def box_mesh(size, name="box") -> MeshObject:
    return mesh_object(*box_arrays(size), name=name)


def slab_depth(half: np.ndarray, obj2cam: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Analytic z-depth of rays (N, 3) with z = 1 from the camera origin into a box (inf: miss)."""
    rot, t = obj2cam[:3, :3], obj2cam[:3, 3]
    origin = rot.T @ -t
    d = dirs @ rot
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half - origin) / d
        t2 = (half - origin) / d
    near = np.nanmax(np.minimum(t1, t2), axis=1)
    far = np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((near <= far) & (near > 0), near, np.inf)


def pixel_dirs(intr: Intrinsics, pixels: np.ndarray) -> np.ndarray:
    u, v = pixels % intr.width, pixels // intr.width
    return np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones(len(pixels))], axis=1)


@pytest.fixture(scope="module")
def boxes() -> list[MeshObject]:
    sizes = {"a_box": (0.06, 0.09, 0.15), "b_cube": (0.05, 0.05, 0.05), "c_bar": (0.2, 0.04, 0.03)}
    return [box_mesh(size, name) for name, size in sizes.items()]


@pytest.fixture(scope="module")
def ycb(shared_data) -> list[MeshObject]:
    return load_meshes(shared_data / "meshes")


# --------------------------------------------------------------------------- stable poses


def test_cube_has_six_equally_likely_poses():
    poses = stable_poses(*box_arrays((1.0, 1.0, 1.0)))
    assert len(poses) == 6
    np.testing.assert_allclose([p for _, p in poses], 1 / 6, atol=1e-12)
    down = np.array([rot.T @ [0.0, 0.0, -1.0] for rot, _ in poses])  # the face normal put down
    np.testing.assert_allclose(np.abs(down).sum(axis=1), 1.0, atol=1e-12)  # each an axis
    assert len({tuple(np.round(n).astype(int)) for n in down}) == 6


def test_box_pose_probabilities_are_solid_angles():
    a, b, c = 0.1, 0.2, 0.3
    poses = stable_poses(*box_arrays((a, b, c)))
    assert len(poses) == 6

    def fraction(x, y, dist):  # solid angle of an x-by-y rectangle seen from dist above its centre, / 4 pi
        return 4.0 * math.asin(x * y / math.sqrt((x * x + 4 * dist * dist) * (y * y + 4 * dist * dist))) / (4 * math.pi)

    expected = {0: fraction(b, c, a / 2), 1: fraction(a, c, b / 2), 2: fraction(a, b, c / 2)}
    for rot, p in poses:
        axis = int(np.argmax(np.abs(rot.T @ [0.0, 0.0, 1.0])))  # object axis that points up
        assert p == pytest.approx(expected[axis], abs=1e-9)
    probs = [p for _, p in poses]
    assert sum(probs) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(probs[0::2], probs[1::2], atol=1e-12)  # opposite faces alike
    assert probs[0] > probs[2] > probs[4]  # the largest faces most likely


def test_poses_lie_flat_on_a_face_with_the_com_above_it(rng):
    vertices, triangles = box_arrays((0.1, 0.2, 0.3))
    vertices = vertices @ random_rotation(rng).T + [0.3, -0.2, 0.1]  # any frame
    com = vertices.mean(axis=0)
    for rot, _ in stable_poses(vertices, triangles):
        up = (vertices - com) @ rot.T
        bottom = up[np.abs(up[:, 2] - up[:, 2].min()) < 1e-12]
        assert len(bottom) == 4  # a whole face on the table
        assert bottom[:, 0].min() < 0 < bottom[:, 0].max() and bottom[:, 1].min() < 0 < bottom[:, 1].max()


def _prism(section: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.concatenate([np.c_[section, np.zeros(3)], np.c_[section, np.full(3, length)]])
    triangles = np.array([[0, 2, 1], [3, 4, 5], [0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4], [2, 0, 3], [2, 3, 5]])
    return vertices, triangles


def test_unstable_face_topples_onto_its_neighbour():
    # Obtuse triangular prism: the centre of mass (4/3, 1/3) is not above the side y = 0
    # (x in [0, 1]), which topples over the edge at x = 1 onto the side from (1, 0) to (3, 1).
    section = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 1.0]])
    vertices, triangles = _prism(section, 0.5)
    poses = stable_poses(vertices, triangles)
    down = [rot.T @ [0.0, 0.0, -1.0] for rot, _ in poses]
    assert len(poses) == 4
    assert not any(np.allclose(n, [0, -1, 0], atol=1e-9) for n in down)

    # Solid angle of each face from the centre of mass, estimated independently by Monte Carlo.
    com = np.r_[section.mean(axis=0), 0.25]
    normals = np.array([[0, -1, 0], [1, -2, 0] / np.sqrt(5), [-1, 3, 0] / np.sqrt(10), [0, 0, -1], [0, 0, 1]])
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0.5]])
    height = np.einsum("ij,ij->i", points - com, normals)
    dirs = np.random.default_rng(0).normal(size=(200_000, 3))
    with np.errstate(divide="ignore"):
        t = np.where(dirs @ normals.T > 0, height / (dirs @ normals.T), np.inf)
    share = np.bincount(np.argmin(t, axis=1), minlength=5) / len(dirs)
    slope = [p for rot, p in poses if np.allclose(rot.T @ [0, 0, -1], normals[1], atol=1e-9)]
    assert slope == [pytest.approx(share[0] + share[1], abs=0.005)]
    assert sum(p for _, p in poses) == pytest.approx(1.0, abs=1e-12)


def test_flat_mesh_is_rejected():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float) * 0.1
    triangles = np.array([[0, 1, 2], [1, 3, 2]])
    with pytest.raises(GeometryError, match="flat"):
        stable_poses(vertices, triangles)
    with pytest.raises(InputError, match="flat"):
        mesh_object(vertices, triangles)


def test_mesh_object_is_centred_and_read_only():
    vertices, triangles = box_arrays((0.1, 0.2, 0.3))
    mesh = mesh_object(vertices + [1.0, 0.5, -0.25], triangles, name="box")
    np.testing.assert_allclose(mesh.vertices.mean(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(mesh.extent_m, [0.1, 0.2, 0.3], atol=1e-12)
    assert not mesh.vertices.flags.writeable and not mesh.stable_poses[0][0].flags.writeable


# --------------------------------------------------------------------------- loading


def test_load_meshes_reads_obj_ply_stl_sorted(tmp_path):
    o3d = _o3d()
    for name in ("c.stl", "a.obj", "b.PLY"):
        box = o3d.geometry.TriangleMesh.create_box(0.1, 0.05, 0.02)
        box.compute_triangle_normals()  # STL needs them
        assert o3d.io.write_triangle_mesh(str(tmp_path / name), box)
    (tmp_path / "notes.txt").write_text("not a mesh")
    meshes = load_meshes(tmp_path)
    assert [m.name for m in meshes] == ["a", "b", "c"]
    for mesh in meshes:
        np.testing.assert_allclose(mesh.extent_m, [0.1, 0.05, 0.02], atol=1e-6)
        assert len(mesh.stable_poses) == 6


def test_load_meshes_reads_a_folder_of_object_folders_as_ycb_ships_them(tmp_path):
    """A folder without mesh files of its own: one object per subfolder, named after it. Of its
    files the first holding triangles, YCB's google_16k first (before poisson, and before the
    point cloud in clouds/ that sorts ahead of it), else the shallowest; hidden files and
    __MACOSX left out."""
    o3d = _o3d()

    def write(path, x):
        path.parent.mkdir(parents=True, exist_ok=True)
        box = o3d.geometry.TriangleMesh.create_box(x, 0.05, 0.02)
        box.compute_triangle_normals()
        assert o3d.io.write_triangle_mesh(str(path), box)

    write(tmp_path / "002_can" / "google_16k" / "textured.obj", 0.1)
    write(tmp_path / "002_can" / "poisson" / "textured.obj", 0.3)  # after google_16k
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.random.default_rng(0).random((50, 3))))
    (tmp_path / "002_can" / "clouds").mkdir()
    assert o3d.io.write_point_cloud(str(tmp_path / "002_can" / "clouds" / "merged_cloud.ply"), cloud)  # no triangles
    (tmp_path / "002_can" / "google_16k" / "._textured.obj").write_bytes(b"\x00\x05\x16\x07")  # a Mac's AppleDouble file
    write(tmp_path / "011_banana" / "tsdf" / "deep" / "textured.ply", 0.4)  # deeper than the next
    write(tmp_path / "011_banana" / "tsdf" / "nontextured.stl", 0.12)
    write(tmp_path / "011_banana" / ".cache" / "a.ply", 0.5)  # hidden
    write(tmp_path / "__MACOSX" / "002_can" / "x.ply", 0.6)
    (tmp_path / "empty_object").mkdir()
    (tmp_path / "notes.txt").write_text("not a mesh")
    meshes = load_meshes(tmp_path)
    assert [m.name for m in meshes] == ["002_can", "011_banana"]
    np.testing.assert_allclose([m.extent_m[0] for m in meshes], [0.1, 0.12], atol=1e-6)
    assert meshes[0].source.endswith("google_16k/textured.obj")
    (tmp_path / "002_can" / "google_16k" / "textured.obj").unlink()
    assert load_meshes(tmp_path)[0].source.endswith("poisson/textured.obj")  # the next that holds triangles
    (tmp_path / "a.ply").write_bytes((tmp_path / "011_banana" / "tsdf" / "deep" / "textured.ply").read_bytes())
    assert [m.name for m in load_meshes(tmp_path)] == ["a"]  # mesh files of its own: the subfolders are not searched


def test_load_meshes_errors(tmp_path):
    with pytest.raises(InputError, match="not a folder"):
        load_meshes(tmp_path / "missing")
    with pytest.raises(InputError, match="no mesh files"):
        load_meshes(tmp_path)
    (tmp_path / "sub" / "deeper").mkdir(parents=True)
    with pytest.raises(InputError, match="in the folder or in its subfolders"):
        load_meshes(tmp_path)
    o3d = _o3d()
    box = o3d.geometry.TriangleMesh.create_box(100.0, 50.0, 20.0)  # millimetres
    o3d.io.write_triangle_mesh(str(tmp_path / "mm.ply"), box)
    with pytest.raises(InputError, match="millimetres"):
        load_meshes(tmp_path)
    (tmp_path / "mm.ply").unlink()
    (tmp_path / "junk.obj").write_text("this is not an obj file\n")
    with pytest.raises(InputError, match="junk.obj: unreadable mesh"):
        load_meshes(tmp_path)


def test_mesh_object_validates_arrays():
    vertices, triangles = box_arrays((0.1, 0.1, 0.1))
    with pytest.raises(InputError, match=r"shape \(V, 3\)"):
        mesh_object(vertices[:, :2], triangles)
    with pytest.raises(InputError, match="indices"):
        mesh_object(vertices, triangles + 8)
    bad = vertices.copy()
    bad[0, 0] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        mesh_object(bad, triangles)


def test_ycb_meshes(ycb):
    assert [m.name for m in ycb] == sorted(m.name for m in ycb) and len(ycb) == 7
    for mesh in ycb:
        assert mesh.extent_m.max() < 0.3
        assert sum(p for _, p in mesh.stable_poses) == pytest.approx(1.0, abs=1e-9)
        for rot, _ in mesh.stable_poses:
            np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    box = next(m for m in ycb if m.name.endswith("cracker_box"))
    probs = [p for _, p in box.stable_poses]
    assert probs[0] + probs[1] > 0.6  # lying on one of its two large faces


# --------------------------------------------------------------------------- rendering


def test_render_depth_matches_analytic_box(rng):
    intr = Intrinsics(160, 120, 150.0, 150.0, 79.5, 59.5)
    half = np.array([0.04, 0.06, 0.1])
    vertices, triangles = box_arrays(2 * half)
    obj2cam = np.eye(4)
    obj2cam[:3, :3] = random_rotation(rng)
    obj2cam[:3, 3] = [0.01, -0.02, 0.6]
    depth, geometry, incidence = render_depth([(vertices @ obj2cam[:3, :3].T + obj2cam[:3, 3], triangles)], intr)
    pixels = np.arange(intr.width * intr.height)
    expected = slab_depth(half, obj2cam, pixel_dirs(intr, pixels)).reshape(depth.shape)
    hit = np.isfinite(expected)
    assert hit.sum() > 500
    # Silhouette pixels may fall either way in single precision; everywhere else it is exact.
    interior = hit & ~depth_edges(np.where(hit, expected, 0.0), 1e9)
    np.testing.assert_array_equal(geometry[interior], 0)
    np.testing.assert_allclose(depth[interior], expected[interior], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(depth[~hit & (geometry < 0)], 0.0)
    centre = (60, 80)
    assert depth[centre] == pytest.approx(expected[centre], abs=1e-12)
    # incidence at a face hit head-on
    front = np.eye(4)
    front[:3, 3] = [0.0, 0.0, 0.5]
    depth, _, incidence = render_depth([(vertices + front[:3, 3], triangles)], intr)
    assert depth[centre] == pytest.approx(0.5 - half[2], abs=1e-12)
    d = pixel_dirs(intr, np.array([centre[0] * intr.width + centre[1]]))[0]
    assert incidence[centre] == pytest.approx(math.acos(d[2] / np.linalg.norm(d)), abs=1e-9)


def test_scene_depth_matches_analytic_box():
    half = np.array([0.03, 0.045, 0.075])
    mesh = box_mesh(2 * half)
    for seed in range(3):
        scene = make_scene([mesh], seed, SceneParams(n_objects=(1, 1)))
        (obj,) = scene.objects
        u, v = np.round(scene.intrinsics.project(obj.obj2cam[:3, 3][None])[0]).astype(int)  # centre of mass
        assert scene.labels[v, u] == 1
        dirs = pixel_dirs(scene.intrinsics, np.array([v * scene.intrinsics.width + u]))
        assert scene.depth_clean_m[v, u] == pytest.approx(slab_depth(half, obj.obj2cam, dirs)[0], abs=1e-9)
        pixels = np.flatnonzero(scene.labels == 1)
        expected = slab_depth(half, obj.obj2cam, pixel_dirs(scene.intrinsics, pixels))
        np.testing.assert_allclose(scene.depth_clean_m.reshape(-1)[pixels], expected, atol=1e-9)


def test_raycasting_scene_ids_follow_labels(boxes):
    scene = make_scene(boxes, 4, SMALL)
    rc = scene.raycasting_scene()
    k = len(scene.objects)
    assert k >= 1
    for label in range(0, k + 1):
        v, u = np.argwhere(scene.labels == label)[0]
        d = [(u - scene.intrinsics.cx) / scene.intrinsics.fx, (v - scene.intrinsics.cy) / scene.intrinsics.fy, 1.0]
        hit = rc.cast_rays(_o3d().core.Tensor(np.array([[0, 0, 0, *d]], dtype=np.float32)))
        assert int(hit["geometry_ids"].numpy()[0]) == (k if label == 0 else label - 1)


# --------------------------------------------------------------------------- scenes


def _check_scene(scene, params: SceneParams) -> None:
    intr = scene.intrinsics
    assert scene.depth_m.shape == scene.depth_clean_m.shape == scene.labels.shape == (intr.height, intr.width)
    assert scene.depth_m.dtype == scene.depth_clean_m.dtype == np.float64 and scene.labels.dtype == np.int64
    # labels and depth agree
    np.testing.assert_array_equal(scene.labels >= 0, scene.depth_clean_m > 0)
    assert set(np.unique(scene.labels)) <= set(range(-1, len(scene.objects) + 1))
    assert np.all(scene.depth_clean_m[scene.depth_m > 0] > 0)
    # table pixels lie on the plane
    points, pixels = depth_to_points(scene.depth_clean_m, intr)
    table = scene.labels.reshape(-1)[pixels] == 0
    assert table.sum() > 1000
    np.testing.assert_allclose(points[table] @ scene.plane[:3] + scene.plane[3], 0.0, atol=1e-6)
    assert np.linalg.norm(scene.plane[:3]) == pytest.approx(1.0) and scene.plane[3] > 0
    # camera: looks at a point near the table centre, from the distance and elevation ranges
    cam2table = scene.cam2table
    np.testing.assert_allclose(cam2table[:3, :3] @ cam2table[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(cam2table[:3, :3]) == pytest.approx(1.0)
    position, axis = cam2table[:3, 3], cam2table[:3, 2]
    distance = -position[2] / axis[2]  # along the optical axis down to z = 0
    target = position + distance * axis
    assert np.linalg.norm(target[:2]) < 5 * params.look_at_jitter_m + 1e-9
    assert params.distance_m[0] - 1e-9 <= distance <= params.distance_m[1] + 1e-9
    assert params.elevation_deg[0] - 1e-9 <= math.degrees(math.asin(-axis[2])) <= params.elevation_deg[1] + 1e-9
    assert scene.plane[3] == pytest.approx(position[2])
    # objects rest on the table, apart: every vertex of one at least min_gap from every vertex
    # of another, horizontally (so their footprints do not overlap)
    feet = []
    for obj in scene.objects:
        in_table = obj.vertices_cam @ cam2table[:3, :3].T + cam2table[:3, 3]
        assert in_table[:, 2].min() == pytest.approx(0.0, abs=1e-6)
        feet.append(cKDTree(in_table[:, :2]))
    for i in range(len(feet)):
        for j in range(i):
            gap, _ = feet[i].query(feet[j].data, k=1)
            assert gap.min() >= params.min_gap_m - 1e-9
    assert params.n_objects[0] <= len(scene.objects) <= params.n_objects[1]


def test_box_scenes_are_consistent(boxes):
    params = SceneParams(n_objects=(2, 3), width=320, height=240, fx=300.0, fy=300.0)
    for scene in make_scenes(boxes, 6, seed=11, params=params):
        _check_scene(scene, params)


def test_ycb_scenes_are_consistent(ycb):
    params = SceneParams(n_objects=(3, 3))
    for scene in make_scenes(ycb, 4, seed=3, params=params):
        _check_scene(scene, params)
        for obj in scene.objects:
            mesh = ycb[obj.mesh_index]
            assert obj.name == mesh.name
            np.testing.assert_allclose(obj.vertices_cam, mesh.vertices @ obj.obj2cam[:3, :3].T + obj.obj2cam[:3, 3])


def test_crowded_table_places_fewer_objects(boxes):
    params = SceneParams(
        n_objects=(5, 5), placement_radius_m=0.05, max_placement_tries=20, width=160, height=120, fx=150.0, fy=150.0
    )
    scene = make_scene(boxes, 0, params)
    assert 1 <= len(scene.objects) < 5


def test_same_seed_same_scene(boxes):
    a, b = make_scene(boxes, 5, SMALL), make_scene(boxes, np.random.default_rng(5), SMALL)
    for name in ("depth_m", "depth_clean_m", "labels", "plane", "cam2table"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    for oa, ob in zip(a.objects, b.objects, strict=True):
        np.testing.assert_array_equal(oa.obj2cam, ob.obj2cam)
    assert a.seed == 5 and b.seed is None
    c = make_scene(boxes, 6, SMALL)
    assert not np.array_equal(a.depth_m, c.depth_m)


def test_make_scenes_each_scene_reproducible_alone(boxes):
    scenes = list(make_scenes(boxes, 3, seed=8, params=SMALL))
    assert [(s.seed, s.index) for s in scenes] == [(8, 0), (8, 1), (8, 2)]
    again = make_scene(boxes, np.random.default_rng([8, 2]), SMALL)
    np.testing.assert_array_equal(scenes[2].depth_m, again.depth_m)
    np.testing.assert_array_equal(scenes[2].labels, again.labels)
    json.dumps(scenes[0].to_dict())
    assert scenes[0].to_dict()["objects"][0]["label"] == 1


# --------------------------------------------------------------------------- noise


def test_noise_std_follows_sigma_of_depth(boxes):
    noise = NoiseParams()
    ratios = []
    for scene in make_scenes(boxes, 4, seed=21, params=SMALL):
        ok = (scene.labels == 0) & (scene.depth_m > 0)
        clean = scene.depth_clean_m[ok]
        ratios.append((scene.depth_m[ok] - clean) / noise.sigma_m(clean))
        assert np.mean(ok) > 0.1
    ratios = np.concatenate(ratios)
    # quantisation to 1 mm adds at most sqrt(1 + (1 / 12) / 1.2^2) - 1 = 3 %
    assert 0.7 < np.std(ratios) < 1.3
    assert abs(np.mean(ratios)) < 0.05


def test_noise_off_gives_clean_depth(boxes):
    params = SceneParams(width=160, height=120, fx=150.0, fy=150.0, noise=NoiseParams(enabled=False))
    scene = make_scene(boxes, 2, params)
    np.testing.assert_array_equal(scene.depth_m, scene.depth_clean_m)


def test_quantisation_steps():
    depth = np.full((50, 50), 0.8)
    noisy = apply_depth_noise(depth, np.zeros_like(depth), NoiseParams(quantisation_m=0.002), np.random.default_rng(0))
    valid = noisy > 0
    np.testing.assert_allclose(noisy[valid] / 0.002, np.round(noisy[valid] / 0.002), atol=1e-9)


def test_grazing_dropout_ramps_between_the_angles():
    noise = NoiseParams()
    angles = np.radians(np.linspace(0.0, 89.9, 400))
    incidence = np.broadcast_to(angles, (500, 400))
    noisy = apply_depth_noise(np.full((500, 400), 0.7), incidence, noise, np.random.default_rng(1))
    dropped = (noisy == 0)[1:-1].mean(axis=0)  # rows away from the border edges
    deg = np.degrees(angles)
    assert dropped[deg < noise.grazing_start_deg].max() == 0.0
    assert dropped[deg > noise.grazing_end_deg].min() == 1.0
    mid = np.abs(deg - 0.5 * (noise.grazing_start_deg + noise.grazing_end_deg)) < 1.0
    assert dropped[mid].mean() == pytest.approx(0.5, abs=0.08)


def test_edge_pixels_dropped_with_their_probability():
    depth = np.full((400, 100), 0.6)
    depth[:, 50:] = 0.9  # a 0.3 m step between columns 49 and 50
    depth[:, 90:] = 0.0  # no surface from column 90: columns 89 is an edge too
    edges = depth_edges(depth, 0.02)
    assert set(np.flatnonzero(edges.any(axis=0))) == {49, 50, 89}
    noisy = apply_depth_noise(depth, np.zeros_like(depth), NoiseParams(edge_dropout=0.5), np.random.default_rng(2))
    assert (noisy[edges] == 0).mean() == pytest.approx(0.5, abs=0.06)
    assert (noisy[~edges & (depth > 0)] == 0).mean() == 0.0
    assert np.all(noisy[depth == 0] == 0)


def test_parameters_are_validated():
    with pytest.raises(ConfigError, match="n_objects"):
        SceneParams(n_objects=(3, 1))
    with pytest.raises(ConfigError, match="elevation_deg"):
        SceneParams(elevation_deg=(20.0, 95.0))
    with pytest.raises(ConfigError, match="distance_m"):
        SceneParams(distance_m=(0.0, 1.0))
    with pytest.raises(ConfigError, match="width"):
        SceneParams(width=0)
    with pytest.raises(ConfigError, match="grazing_end_deg"):
        NoiseParams(grazing_start_deg=80.0, grazing_end_deg=70.0)
    with pytest.raises(ConfigError, match="edge_dropout"):
        NoiseParams(edge_dropout=1.5)
    with pytest.raises(InputError, match="no meshes"):
        make_scene([], 0)

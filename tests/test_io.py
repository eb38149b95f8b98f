import json

import numpy as np
import pytest

from geograspevo.errors import ConfigError, GeometryError, InputError
from geograspevo.io import Intrinsics, depth_to_points, load_intrinsics, load_scene, read_image

INTR = {"width": 64, "height": 48, "fx": 60.0, "fy": 61.0, "cx": 31.5, "cy": 23.5}


def _o3d():
    import open3d

    return open3d


def test_depth_to_points_inverts_projection(rng):
    intr = Intrinsics(**INTR)
    depth = rng.uniform(0.5, 1.5, size=(48, 64))
    depth[3, 5] = 0
    depth[10, 10] = np.nan
    pts, pixels = depth_to_points(depth, intr)
    assert pts.shape[0] == 48 * 64 - 2
    uv = intr.project(pts)
    np.testing.assert_allclose(uv[:, 0], pixels % 64, atol=1e-9)
    np.testing.assert_allclose(uv[:, 1], pixels // 64, atol=1e-9)


def test_golden_pcl_grabber_depth_reproduces_pcd(shared_data):
    folder = shared_data / "rgbd" / "pcl_grabber"
    for pcd in sorted(folder.glob("*.pcd")):
        stem = pcd.stem
        depth_scene = load_scene(folder / f"{stem}_depth.tiff", color=folder / f"{stem}_rgb.tiff", intrinsics=folder / "intrinsics.json")
        cloud = load_scene(pcd)
        np.testing.assert_array_equal(depth_scene.pixels, cloud.pixels)  # same invalid pixels
        np.testing.assert_allclose(depth_scene.points, cloud.points, atol=1e-6)  # float32 in the PCD
        np.testing.assert_array_equal(depth_scene.colors, cloud.colors)


def test_organised_pcd_gets_estimated_intrinsics(shared_data):
    scene = load_scene(shared_data / "rgbd" / "pcl_grabber" / "frame_20121214T142255.814212.pcd")
    assert scene.intrinsics is not None
    assert scene.intrinsics.fx == pytest.approx(525, rel=1e-3)
    assert scene.intrinsics.cx == pytest.approx(320, abs=0.5)
    assert scene.image.shape == (480, 640, 3)


def test_osd_labels_are_read(shared_data):
    scene = load_scene(shared_data / "clouds" / "osd_learn0.pcd")
    assert scene.labels is not None and scene.labels.shape[0] == scene.n_points
    assert scene.n_raw == 640 * 480 and scene.n_points == 182292


@pytest.mark.parametrize("fmt", ["ascii", "binary", "binary_compressed"])
def test_pcd_encodings_round_trip(tmp_path, rng, fmt):
    o3d = _o3d()
    pts = rng.uniform(-0.2, 0.2, size=(500, 3)) + [0, 0, 1]
    pc = o3d.t.geometry.PointCloud(o3d.core.Tensor(pts.astype(np.float32)))
    path = tmp_path / f"c_{fmt}.pcd"
    o3d.t.io.write_point_cloud(str(path), pc, write_ascii=fmt == "ascii", compressed=fmt == "binary_compressed")
    scene = load_scene(path)
    np.testing.assert_allclose(scene.points, pts, atol=1e-6)
    assert scene.kind == "pcd"


def test_ply_xyz_npy_and_array(tmp_path, rng):
    o3d = _o3d()
    pts = rng.uniform(-0.2, 0.2, size=(300, 3)) + [0, 0, 1]
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    o3d.io.write_point_cloud(str(tmp_path / "c.ply"), pc)
    np.savetxt(tmp_path / "c.xyz", pts)
    np.save(tmp_path / "c.npy", pts)
    for name in ("c.ply", "c.xyz", "c.npy"):
        np.testing.assert_allclose(load_scene(tmp_path / name).points, pts, atol=1e-6)
    arr = pts.copy()
    arr[0] = np.nan
    assert load_scene(arr).n_points == 299


def test_intrinsics_formats(tmp_path):
    plain = tmp_path / "plain.json"
    plain.write_text(json.dumps(INTR | {"depth_unit_m": 0.0001}))
    k = tmp_path / "k.json"
    k.write_text(json.dumps({"width": 64, "height": 48, "K": [[60, 0, 31.5], [0, 61, 23.5], [0, 0, 1]]}))
    o3d_json = tmp_path / "o3d.json"
    o3d_json.write_text(json.dumps({"width": 64, "height": 48, "intrinsic_matrix": [60, 0, 0, 0, 61, 0, 31.5, 23.5, 1]}))
    ros = tmp_path / "camera_info.yaml"
    ros.write_text(
        "image_width: 64\nimage_height: 48\ncamera_name: cam\n"
        "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [60, 0, 31.5, 0, 61, 23.5, 0, 0, 1]\n"
    )
    for path in (plain, k, o3d_json, ros):
        intr = load_intrinsics(path)
        assert (intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy) == (64, 48, 60, 61, 31.5, 23.5)
    assert load_intrinsics(plain).depth_unit_m == 0.0001


@pytest.mark.parametrize(
    "data, match",
    [
        ({"width": 64, "height": 48, "fx": 0, "fy": 61, "cx": 1, "cy": 1}, "fx: focal length must be positive"),
        ({"width": 64, "height": 48, "fx": 60, "fy": -1, "cx": 1, "cy": 1}, "fy: focal length must be positive"),
        ({"width": 64, "height": 48}, "no intrinsics found"),
        ({"width": 64, "height": 48, "K": [1, 2, 3]}, "malformed intrinsics"),
    ],
)
def test_bad_intrinsics(tmp_path, data, match):
    path = tmp_path / "i.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match=match):
        load_intrinsics(path)


def _write_png(path, array):
    o3d = _o3d()
    o3d.io.write_image(str(path), o3d.geometry.Image(np.ascontiguousarray(array)))


def test_depth_png_with_colour_and_units(tmp_path):
    depth = np.full((48, 64), 800, dtype=np.uint16)
    depth[0, 0] = 0
    _write_png(tmp_path / "d.png", depth)
    _write_png(tmp_path / "c.png", np.zeros((48, 64, 3), dtype=np.uint8))
    (tmp_path / "i.json").write_text(json.dumps(INTR))
    scene = load_scene(tmp_path / "d.png", color=tmp_path / "c.png", intrinsics=tmp_path / "i.json")
    assert scene.n_points == 48 * 64 - 1
    np.testing.assert_allclose(scene.points[:, 2], 0.8)
    scene = load_scene(tmp_path / "d.png", intrinsics=tmp_path / "i.json", depth_unit_m=0.0001)
    np.testing.assert_allclose(scene.points[:, 2], 0.08)
    # a folder with depth.png + intrinsics.json works too
    (tmp_path / "f").mkdir()
    for name in ("d.png", "i.json"):
        (tmp_path / "f" / name.replace("d.png", "depth.png").replace("i.json", "intrinsics.json")).write_bytes((tmp_path / name).read_bytes())
    assert load_scene(tmp_path / "f").n_points == 48 * 64 - 1


def test_intrinsics_without_a_size_take_the_depth_images(tmp_path):
    """fx, fy, cx, cy alone (a RealSense's principal point is not the exact centre): the image
    size is the depth image's, not the 2 cx + 1 guess; a stated size that differs stays an error."""
    _write_png(tmp_path / "d.png", np.full((48, 64), 800, dtype=np.uint16))
    (tmp_path / "i.json").write_text(json.dumps({"fx": 60.0, "fy": 61.0, "cx": 33.7, "cy": 22.1}))
    assert load_intrinsics(tmp_path / "i.json").size_assumed
    scene = load_scene(tmp_path / "d.png", intrinsics=tmp_path / "i.json")
    assert scene.n_points == 48 * 64 and (scene.intrinsics.width, scene.intrinsics.height) == (64, 48)
    u = 60.0 * scene.points[:, 0] / scene.points[:, 2] + 33.7  # deprojected with the given cx
    np.testing.assert_allclose(u, (scene.pixels % 64).astype(float), atol=1e-9)
    (tmp_path / "far.json").write_text(json.dumps({"fx": 60.0, "fy": 61.0, "cx": 319.5, "cy": 239.5}))
    with pytest.raises(ConfigError, match="principal point .* far from the centre of the 64x48 depth image"):
        load_scene(tmp_path / "d.png", intrinsics=tmp_path / "far.json")
    # intrinsics for twice the resolution: the principal point lies inside the image, but far off its centre
    (tmp_path / "double.json").write_text(json.dumps({"fx": 120.0, "fy": 122.0, "cx": 63.5, "cy": 47.5}))
    with pytest.raises(ConfigError, match="another resolution"):
        load_scene(tmp_path / "d.png", intrinsics=tmp_path / "double.json")
    # a width stated without a height: the stated width must match
    (tmp_path / "width.json").write_text(json.dumps({"fx": 60.0, "fy": 61.0, "cx": 33.7, "cy": 23.5, "width": 68}))
    assert not load_intrinsics(tmp_path / "width.json").size_assumed
    with pytest.raises(ConfigError, match="intrinsics are for 68x48 but the depth image is 64x48"):
        load_scene(tmp_path / "d.png", intrinsics=tmp_path / "width.json")
    (tmp_path / "sized.json").write_text(json.dumps({"fx": 60.0, "fy": 61.0, "cx": 33.7, "cy": 22.1, "width": 68, "height": 45}))
    with pytest.raises(ConfigError, match="intrinsics are for 68x45 but the depth image is 64x48"):
        load_scene(tmp_path / "d.png", intrinsics=tmp_path / "sized.json")


def test_depth_errors(tmp_path):
    (tmp_path / "i.json").write_text(json.dumps(INTR))
    _write_png(tmp_path / "small.png", np.full((10, 10), 800, dtype=np.uint16))
    with pytest.raises(ConfigError, match="intrinsics are for 64x48 but the depth image is 10x10"):
        load_scene(tmp_path / "small.png", intrinsics=tmp_path / "i.json")
    _write_png(tmp_path / "d.png", np.full((48, 64), 800, dtype=np.uint16))
    _write_png(tmp_path / "c.png", np.zeros((10, 10, 3), dtype=np.uint8))
    with pytest.raises(InputError, match="colour image is 10x10 but depth is 64x48"):
        load_scene(tmp_path / "d.png", color=tmp_path / "c.png", intrinsics=tmp_path / "i.json")
    with pytest.raises(ConfigError, match="needs camera intrinsics"):
        load_scene(tmp_path / "d.png")
    _write_png(tmp_path / "rgb.png", np.zeros((48, 64, 3), dtype=np.uint8))
    with pytest.raises(InputError, match="depth image must have one channel"):
        load_scene(tmp_path / "rgb.png", intrinsics=tmp_path / "i.json")
    np.save(tmp_path / "mm.npy", np.full((48, 64), 800.0))
    with pytest.raises(GeometryError, match="implausible in metres"):
        load_scene(tmp_path / "mm.npy", intrinsics=tmp_path / "i.json")


def test_file_errors(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_scene(tmp_path / "missing.ply")
    (tmp_path / "empty.ply").write_bytes(b"")
    with pytest.raises(InputError, match="empty file"):
        load_scene(tmp_path / "empty.ply")
    (tmp_path / "x.docx").write_text("hello")
    with pytest.raises(InputError, match="unsupported file type"):
        load_scene(tmp_path / "x.docx")
    (tmp_path / "fake.png").write_text("not a png")
    with pytest.raises(InputError, match="not a PNG"):
        read_image(tmp_path / "fake.png")
    (tmp_path / "bad.pcd").write_text("hello world\n")
    with pytest.raises(InputError, match="not a PCD"):
        load_scene(tmp_path / "bad.pcd")
    np.savetxt(tmp_path / "mm.xyz", np.array([[100.0, 200.0, 900.0], [110.0, 200.0, 900.0]]))
    with pytest.raises(GeometryError, match="millimetres"):
        load_scene(tmp_path / "mm.xyz")
    np.save(tmp_path / "flat.npy", np.zeros((10, 2)))
    with pytest.raises(InputError, match=r"shape \(N, 3\)"):
        load_scene(tmp_path / "flat.npy")


def test_truncated_pcd(tmp_path, rng):
    o3d = _o3d()
    pts = rng.uniform(-0.2, 0.2, size=(2000, 3)) + [0, 0, 1]
    pc = o3d.t.geometry.PointCloud(o3d.core.Tensor(pts.astype(np.float32)))
    full = tmp_path / "full.pcd"
    o3d.t.io.write_point_cloud(str(full), pc, write_ascii=False)
    raw = full.read_bytes()
    (tmp_path / "cut.pcd").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(InputError, match="truncated|unreadable"):
        load_scene(tmp_path / "cut.pcd")

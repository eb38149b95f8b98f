"""Bad and hostile input through the CLI: one-line errors, documented exit codes, no partial
output; and property-based fuzzing of the library (hypothesis)."""

import json
import os
import stat

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import SAMPLES, assert_contacts_supported, tabletop_scene
from geograspevo import detect
from geograspevo.cli import main
from geograspevo.errors import GeoGraspError
from geograspevo.gripper import gripper_from_dict
from geograspevo.output import dumps, validate

FUZZ_EXAMPLES = int(os.environ.get("GEOGRASPEVO_FUZZ_EXAMPLES", "60"))


def run(args):
    result = CliRunner().invoke(main, [str(a) for a in args])
    assert "Traceback" not in result.output
    return result


def assert_one_line_error(result, text, code=2):
    assert result.exit_code == code, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), result.stderr
    assert text in lines[0], lines[0]


@pytest.fixture
def cloud_file(tmp_path):
    pts, _ = tabletop_scene(np.random.default_rng(0), objects=("box",))
    path = tmp_path / "scene.npy"
    np.save(path, pts)
    return path


def test_missing_directory_unreadable_empty(tmp_path):
    assert_one_line_error(run(["detect", tmp_path / "none.ply"]), "no such file")
    (tmp_path / "d.ply").mkdir()
    assert_one_line_error(run(["detect", tmp_path / "d.ply"]), "holds no depth image")
    (tmp_path / "empty.pcd").write_bytes(b"")
    assert_one_line_error(run(["detect", tmp_path / "empty.pcd"]), "empty file")
    secret = tmp_path / "secret.xyz"
    secret.write_text("0 0 1\n")
    secret.chmod(0)
    if os.geteuid() != 0:  # root reads anything
        assert_one_line_error(run(["detect", secret]), "cannot read")
    secret.chmod(stat.S_IRUSR | stat.S_IWUSR)


def test_wrong_extension_and_garbage(tmp_path):
    ply = tmp_path / "fake.ply"
    ply.write_text("this is not a ply file\n" * 10)
    assert_one_line_error(run(["detect", ply]), "fake.ply")
    png_as_pcd = tmp_path / "img.pcd"
    png_as_pcd.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(100))
    assert_one_line_error(run(["detect", png_as_pcd]), "img.pcd")


@pytest.mark.parametrize("n", [0, 1, 2, 3])
def test_tiny_clouds_give_a_valid_empty_result_or_a_clear_error(tmp_path, n):
    path = tmp_path / f"c{n}.xyz"
    np.savetxt(path, np.tile([[0.0, 0.0, 0.8]], (n, 1)) + np.arange(n)[:, None] * 0.001)
    result = run(["detect", path, "--no-timing"])
    if result.exit_code == 0:
        data = json.loads(result.stdout)
        validate(data)
        assert data["objects"] == []
    else:
        assert_one_line_error(result, str(path))


def test_nan_inf_and_millimetres(tmp_path):
    pts, _ = tabletop_scene(np.random.default_rng(1), objects=("box",))
    mixed = pts.copy()
    mixed[::7] = np.nan
    mixed[::11, 0] = np.inf
    np.save(tmp_path / "mixed.npy", mixed)
    ok = run(["detect", tmp_path / "mixed.npy", "--no-timing"])
    assert ok.exit_code == 0 and json.loads(ok.stdout)["objects"]
    np.save(tmp_path / "mm.npy", pts * 1000.0)
    assert_one_line_error(run(["detect", tmp_path / "mm.npy"]), "millimetres")


def test_depth_dtype_sizes_and_bad_intrinsics(tmp_path):
    intr = json.loads((SAMPLES / "synthetic_tabletop" / "intrinsics.json").read_text())
    np.save(tmp_path / "depth8.npy", np.zeros((480, 640), dtype=np.int8))
    (tmp_path / "i.json").write_text(json.dumps(intr))
    assert_one_line_error(run(["detect", tmp_path / "depth8.npy", "--intrinsics", tmp_path / "i.json"]), "unexpected depth dtype")
    bad = dict(intr, fx=0)
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    assert_one_line_error(run(["detect", SAMPLES / "synthetic_tabletop" / "depth.png", "--intrinsics", tmp_path / "bad.json"]), "focal length")
    neg = dict(intr, fy=-600)
    (tmp_path / "neg.json").write_text(json.dumps(neg))
    assert_one_line_error(run(["detect", SAMPLES / "synthetic_tabletop" / "depth.png", "--intrinsics", tmp_path / "neg.json"]), "focal length")


def test_scenes_without_plane_or_objects(tmp_path, rng):
    g = np.arange(-0.3, 0.3, 0.004)
    x, y = np.meshgrid(g, g)
    plane_only = np.stack([x.ravel(), y.ravel(), np.full(x.size, 0.8)], 1)
    np.save(tmp_path / "plane.npy", plane_only)
    result = run(["detect", tmp_path / "plane.npy", "--no-timing"])
    assert result.exit_code == 0
    data = json.loads(result.stdout)
    assert data["plane"] is not None and data["objects"] == [] and data["warnings"]
    line = np.c_[np.linspace(-0.1, 0.1, 500), np.zeros(500), np.full(500, 0.8)]
    np.save(tmp_path / "line.npy", line)
    result = run(["detect", tmp_path / "line.npy", "--no-timing"])
    assert result.exit_code == 0
    validate(json.loads(result.stdout))


def test_gripper_yaml_problems(tmp_path, cloud_file):
    cases = {
        "notyaml.yaml": ("name: [oops\n", "not valid YAML"),
        "unknown.yaml": (None, "colour: unknown key"),
        "missing.yaml": (None, "max_opening_m: missing required key"),
        "negative.yaml": (None, "tip_size_mm: expected a positive number"),
        "seven.yaml": (None, "7 fingers"),
        "crowded.yaml": (None, "cannot all fit"),
    }
    base = yaml.safe_load(open(SAMPLES.parent / "grippers" / "paper-3f.yaml"))
    variants = {
        "unknown.yaml": dict(base, colour="red"),
        "missing.yaml": {k: v for k, v in base.items() if k != "max_opening_m"},
        "negative.yaml": dict(base, tip_size_mm=-1),
        "seven.yaml": dict(base, fingers=[{"name": f"f{i}", "aperture_m": [0.03 * i - 0.09, 0.03 * i - 0.08]} for i in range(6)]),
        "crowded.yaml": dict(base, fingers=[{"name": "a", "aperture_m": [0.0, 0.005]}, {"name": "b", "aperture_m": [0.005, 0.01]}]),
    }
    for name, (text, message) in cases.items():
        path = tmp_path / name
        path.write_text(text if text is not None else yaml.safe_dump(variants[name]))
        out = tmp_path / "out.json"
        assert_one_line_error(run(["detect", cloud_file, "-g", path, "-o", out]), message)
        assert not out.exists()


def test_unwritable_output(tmp_path, cloud_file):
    assert_one_line_error(run(["detect", cloud_file, "-o", tmp_path / "no" / "dir" / "out.json"]), "output folder does not exist")
    assert_one_line_error(run(["detect", cloud_file, "-o", tmp_path]), "directory")


def test_byte_identical_repeated_runs(cloud_file):
    a = run(["detect", cloud_file, "--no-timing", "-g", "allegro"])
    b = run(["detect", cloud_file, "--no-timing", "-g", "allegro"])
    assert a.exit_code == 0 and a.stdout == b.stdout


# --------------------------------------------------------------------------- fuzzing


def _finite_json(data) -> None:
    text = dumps(data)  # raises on NaN / inf
    validate(json.loads(text))


clouds = st.builds(
    lambda seed, n, scale, kind: _random_cloud(seed, n, scale, kind),
    st.integers(0, 2**31 - 1),
    st.integers(0, 3000),
    st.floats(0.001, 0.5),
    st.sampled_from(["blob", "plane", "line", "tabletop", "duplicate"]),
)


def _random_cloud(seed, n, scale, kind):
    rng = np.random.default_rng(seed)
    if kind == "tabletop":
        pts, _ = tabletop_scene(rng, objects=("box", "cylinder")[: 1 + seed % 2])
        return pts[rng.permutation(pts.shape[0])[: max(n, 1) * 20]]
    centre = np.array([0.0, 0.0, 0.8])
    if kind == "blob":
        return centre + rng.normal(scale=scale, size=(n, 3))
    if kind == "plane":
        return centre + np.c_[rng.uniform(-scale, scale, (n, 2)), np.zeros(n)]
    if kind == "line":
        return centre + np.outer(rng.uniform(-scale, scale, n), [1.0, 0.2, 0.1])
    return np.tile(centre, (n, 1))


@settings(max_examples=FUZZ_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(points=clouds, gripper=st.sampled_from(["paper-3f", "robotiq-2f-85", "shadow", "barrett-bh8"]), seed=st.integers(0, 10))
def test_fuzz_detect_gives_valid_results_or_our_errors(points, gripper, seed):
    try:
        result = detect(points, gripper, seed=seed)
    except GeoGraspError:
        return
    data = result.to_dict()
    _finite_json(data)
    n = result.gripper["n_fingers"]
    for obj in result.objects:
        for g in obj.grasps:
            assert len(g.contacts) == n
            up = np.array(result.plane["coefficients"][:3]) if result.plane is not None else None
            assert_contacts_supported(g, points, up=up)  # input points (off a rim: within 5 mm), or completed behind or under them
            assert all(abs(np.linalg.norm(c.normal) - 1) < 1e-9 for c in g.contacts)


finger = st.fixed_dictionaries({"name": st.text("abcdefgh", min_size=1, max_size=5), "aperture_m": st.lists(st.one_of(st.floats(-0.2, 0.2), st.just(float("nan"))), min_size=0, max_size=3)})
gripper_dicts = st.fixed_dictionaries(
    {
        "name": st.text(min_size=0, max_size=5),
        "tip_size_mm": st.one_of(st.floats(-10, 300), st.just(float("nan")), st.text(max_size=3), st.none()),
        "max_opening_m": st.one_of(st.floats(-1, 3), st.just(float("inf")), st.booleans()),
        "thumb": st.one_of(st.fixed_dictionaries({"name": st.just("thumb")}), st.text(max_size=3)),
        "fingers": st.one_of(st.lists(finger, min_size=0, max_size=7), st.none()),
    }
)


@settings(max_examples=FUZZ_EXAMPLES * 3, deadline=None)
@given(data=gripper_dicts)
def test_fuzz_gripper_configs_are_valid_or_rejected(data):
    try:
        spec = gripper_from_dict(data)
    except GeoGraspError as err:
        assert "\n" not in str(err)
        return
    assert 2 <= spec.n_fingers <= 5 and spec.tip_size_mm > 0 and spec.max_opening_m > 0


def test_byte_identical_across_processes_and_thread_counts(tmp_path):
    """Same input and seed: identical JSON bytes from separate processes with 1 and 2 threads,
    on real data (GPD's table_mug scan) and on the synthetic RGB-D sample."""
    import subprocess
    import sys

    for sample in ("table_mug", "synthetic_tabletop"):
        outputs = []
        for threads in ("1", "2"):
            env = dict(os.environ, OMP_NUM_THREADS=threads, OPENBLAS_NUM_THREADS=threads, MKL_NUM_THREADS=threads)
            out = tmp_path / f"{sample}_t{threads}.json"
            subprocess.run(
                [sys.executable, "-m", "geograspevo.cli", "-q", "detect", str(SAMPLES / sample), "-g", "robotiq-3f", "--no-timing", "-o", str(out)],
                check=True, env=env, cwd=str(SAMPLES.parent),
            )
            outputs.append(out.read_bytes())
        assert outputs[0] == outputs[1]
        assert json.loads(outputs[0])["objects"]


def test_truncated_ply_is_refused(tmp_path, rng):
    import open3d as o3d

    pts = rng.uniform(-0.1, 0.1, size=(1000, 3)) + [0, 0, 0.8]
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    for ascii_ in (True, False):
        full = tmp_path / f"full_{ascii_}.ply"
        o3d.io.write_point_cloud(str(full), pc, write_ascii=ascii_)
        raw = full.read_bytes()
        cut = tmp_path / f"cut_{ascii_}.ply"
        cut.write_bytes(raw[: len(raw) // 3])
        assert_one_line_error(run(["detect", cut]), "truncated PLY")


def test_five_million_points_bounded_memory(tmp_path):
    """5 million points (a dense tabletop) finish, with a peak resident size measured in a subprocess."""
    import subprocess
    import sys

    script = """
import resource, sys, numpy as np
sys.path.insert(0, 'tests')
from conftest import tabletop_scene
import geograspevo as gge
pts, _ = tabletop_scene(np.random.default_rng(0), objects=('box', 'cylinder'), spacing=0.002)
rng = np.random.default_rng(1)
reps = int(np.ceil(5_000_000 / len(pts)))
big = np.concatenate([pts + rng.normal(scale=0.0005, size=pts.shape) for _ in range(reps)])[:5_000_000]
result = gge.detect(big, 'paper-3f')
assert result.plane is not None and len(result.objects) == 2
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""
    out = subprocess.run([sys.executable, "-c", script], cwd=str(SAMPLES.parent), capture_output=True, text=True, check=True)
    peak_mb = int(out.stdout.strip().splitlines()[-1]) / 1024
    assert peak_mb < 2500, f"peak {peak_mb:.0f} MB for 5 M points (120 MB of input)"


def test_flat_sheet_and_object_cut_by_the_box(tmp_path):
    g = np.arange(-0.3, 0.3, 0.003)
    x, y = np.meshgrid(g, g)
    table = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], 1)
    sheet = table[(np.abs(table[:, 0]) < 0.05) & (np.abs(table[:, 1]) < 0.07)] + [0.0, 0.0, 0.002]  # a 2 mm card
    cam = np.concatenate([table, sheet]) * [1, -1, -1] + [0, 0, 0.7]
    result = detect(cam, "paper-3f")
    assert result.plane is not None and result.objects == ()  # nothing sticks out of the table band
    # a box whose half lies outside the band-pass box (x > 0.5 m) is still an object, grasped or reasoned
    pts, _ = tabletop_scene(np.random.default_rng(3), objects=("box",))
    shifted = pts + [0.5 - (-0.1), 0.0, 0.0]  # the box (at x = -0.1 in the table frame) now straddles x = 0.5
    result = detect(shifted, "robotiq-2f-85")
    for obj in result.objects:
        assert obj.grasps or obj.reason
    _finite_json(result.to_dict())


def test_object_cut_by_the_image_border(tmp_path):
    """Crop the synthetic RGB-D sample so that objects are cut by the left image border."""
    from geograspevo.io import Intrinsics, read_image, scene_from_depth

    folder = SAMPLES / "synthetic_tabletop"
    intr = json.loads((folder / "intrinsics.json").read_text())
    depth = read_image(folder / "depth.png").astype(np.float64) * 0.001
    for cut in (150, 250, 330):  # columns removed on the left
        cropped = np.ascontiguousarray(depth[:, cut:])
        k = Intrinsics(width=cropped.shape[1], height=cropped.shape[0], fx=intr["fx"], fy=intr["fy"], cx=intr["cx"] - cut, cy=intr["cy"])
        result = detect(scene_from_depth(cropped, k), "robotiq-3f")
        _finite_json(result.to_dict())
        for obj in result.objects:
            assert obj.grasps or obj.reason


# ---------------------------------------------------------------- found by fuzzing (session 7)


def _ascii_pcd(path, rows, fields="x y z", types="F F F", count=None, points=None, data="ascii"):
    n = len(rows) if points is None else points
    header = (
        f"VERSION 0.7\nFIELDS {fields}\nSIZE {' '.join(['4'] * len(fields.split()))}\nTYPE {types}\n"
        f"COUNT {' '.join(['1'] * len(fields.split()))}\nWIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA {data}\n"
    )
    path.write_text(header + "".join(" ".join(str(v) for v in r) + "\n" for r in rows))
    return path


@pytest.mark.parametrize(
    "kind, message",
    [
        ("fewer_rows", "the data has 50 rows"),
        ("header_only", "the data has 0 rows"),
        ("not_numeric", "malformed PCD data"),
        ("integer_xyz", "expected one float"),
        ("lzma", "unsupported PCD DATA"),
    ],
)
def test_ascii_pcd_that_lies_about_its_data_is_refused(tmp_path, kind, message):
    # Open3D fills missing rows with whatever memory holds (a different result on each run) and
    # reads a non-numeric row or integer x y z as zeros: the reader must not trust it.
    rows = np.random.default_rng(0).uniform(-0.2, 0.2, size=(100, 3)) + [0, 0, 0.8]
    path = tmp_path / f"{kind}.pcd"
    if kind == "fewer_rows":
        _ascii_pcd(path, rows[:50], points=100)
    elif kind == "header_only":
        _ascii_pcd(path, [], points=1000)
    elif kind == "not_numeric":
        _ascii_pcd(path, [list(r) for r in rows[:10]] + [["abc", "def", "ghi"]] + [list(r) for r in rows[11:]])
    elif kind == "integer_xyz":
        _ascii_pcd(path, rows, types="U U U")
    else:
        _ascii_pcd(path, rows, data="binary_lzma")
    assert_one_line_error(run(["detect", path]), message)


def test_ascii_pcd_and_ply_are_read_like_open3d(tmp_path, rng):
    import open3d as o3d

    from geograspevo.io import load_scene

    pts = rng.uniform(-0.2, 0.2, size=(500, 3)) + [0, 0, 0.8]
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    pc.colors = o3d.utility.Vector3dVector(rng.uniform(size=(500, 3)))
    for suffix in ("pcd", "ply"):
        path = tmp_path / f"c.{suffix}"
        o3d.io.write_point_cloud(str(path), pc, write_ascii=True)
        ref = o3d.t.io.read_point_cloud(str(path))
        scene = load_scene(path)
        assert np.array_equal(scene.points, ref.point["positions"].numpy().astype(np.float64))
        colours = ref.point["colors"].numpy()
        if colours.dtype != np.uint8:
            colours = np.clip(colours.astype(np.float64) * 255.0, 0, 255).astype(np.uint8)
        assert np.array_equal(scene.colors, colours)


def test_ascii_ply_with_inf_and_malformed_headers(tmp_path):
    head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    (tmp_path / "inf.ply").write_text(head + "0 0 0.8\ninf 0 0.8\n0.01 0 0.8\n")
    from geograspevo.io import load_scene

    scene = load_scene(tmp_path / "inf.ply")  # the inf row is an invalid point, dropped; not zeros
    assert scene.points.shape == (2, 3) and np.all(scene.points[:, 2] > 0.7)
    cases = {
        "bare_property.ply": (head.replace("property float z\n", "property\n"), "bad PLY property line"),
        "negative.ply": (head.replace("vertex 3", "vertex -5"), "negative count"),
        "no_xyz.ply": (head.replace("float x", "float a").replace("float y", "float b"), "no vertex element with x y z"),
    }
    for name, (text, message) in cases.items():
        (tmp_path / name).write_text(text + "0 0 0.8\n" * 3)
        assert_one_line_error(run(["detect", tmp_path / name]), message)


def test_fifo_truncated_png_and_depth_units(tmp_path):
    fifo = tmp_path / "stream.pcd"
    os.mkfifo(fifo)
    assert_one_line_error(run(["detect", fifo]), "not a regular file")  # not a hang
    assert_one_line_error(run(["detect", SAMPLES / "table_mug", "-g", fifo]), "not a regular file")
    sample = SAMPLES / "synthetic_tabletop"
    raw = (sample / "color.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(raw[: len(raw) // 2])
    args = ["detect", sample / "depth.png", "--intrinsics", sample / "intrinsics.json"]
    assert_one_line_error(run(args + ["--color", tmp_path / "cut.png"]), "truncated PNG")
    assert_one_line_error(run(args + ["--depth-unit", "1e-6"]), "implausibly close")
    assert_one_line_error(run(args + ["--depth-unit", "0"]), "--depth-unit")
    intr = json.loads((sample / "intrinsics.json").read_text())
    (tmp_path / "inf.json").write_text(json.dumps(intr).replace(f'"width": {intr["width"]}', '"width": 1e400'))
    assert_one_line_error(run(["detect", sample / "depth.png", "--intrinsics", tmp_path / "inf.json"]), "whole number of pixels")


def test_option_and_usage_errors_are_one_line(tmp_path, cloud_file):
    for args, message in [
        (["--box", "-inf,inf,-1,1,0,1"], "finite"),
        (["--weights", "antipodality=inf"], "finite"),
        (["--seed", "-1"], "--seed"),
        (["--no-such-option"], "No such option"),
        (["-g", ""], "empty gripper name"),
    ]:
        out = tmp_path / "out.json"
        assert_one_line_error(run(["detect", cloud_file, "-o", out, *args]), message)
        assert not out.exists()
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert_one_line_error(run(["detect", cloud_file, "--viz-stages", afile]), "not a folder")
    big = dict(yaml.safe_load((SAMPLES.parent / "grippers" / "paper-3f.yaml").read_text()), tip_size_mm=10**400)
    (tmp_path / "big.yaml").write_text(yaml.safe_dump(big))
    assert_one_line_error(run(["grippers", "validate", tmp_path / "big.yaml"]), "tip_size_mm")
    for broken in ({"objects": 5, "input": {"path": str(cloud_file)}}, {"objects": [{"id": 0}], "input": {"path": str(cloud_file)}}, {"objects": [], "input": {}}):
        (tmp_path / "r.json").write_text(json.dumps(broken))
        result = run(["show", tmp_path / "r.json", "-o", tmp_path / "r.png"])
        assert result.exit_code == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr


def test_api_arguments_raise_our_errors(cloud_file):
    import geograspevo as gge

    pts = np.load(cloud_file)
    for call in (
        lambda: gge.detect(pts, "paper-3f", seed=-1),
        lambda: gge.detect(pts, "paper-3f", seed=1.5),
        lambda: gge.detect(pts, "paper-3f", params={"top_k": 1}),
        lambda: gge.FilterParams(x_min="a"),
        lambda: gge.RankingWeights(antipodality=float("inf")),
        lambda: gge.ObjectParams(slice_width=-1.0),
        lambda: gge.load_intrinsics({"K": [1, 2]}),
        lambda: gge.load_intrinsics(None),
        lambda: gge.load_scene(SAMPLES / "synthetic_tabletop" / "depth.png", intrinsics=5),
    ):
        with pytest.raises(GeoGraspError):
            call()


@pytest.mark.parametrize("table_z", [0.0, 0.3, 0.75])
def test_world_frame_cloud_with_z_up_keeps_its_objects(table_z):
    # The same tabletop in a z-up world frame whose origin lies on or below the table: the
    # normal "towards the origin" points down, and nothing stands on that side. The plane is
    # turned towards the objects, with a warning, and they get their grasps.
    cam, labels = tabletop_scene(np.random.default_rng(3), objects=("box", "cylinder"))
    elev = np.radians(50.0)
    cam_pos = np.array([0.0, -0.8 * np.cos(elev), 0.8 * np.sin(elev)])
    forward = -cam_pos / np.linalg.norm(cam_pos)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    world2cam = np.stack([right, np.cross(forward, right), forward])
    world = cam @ world2cam + cam_pos + [0.0, 0.0, table_z]
    result = detect(world, "robotiq-2f-85", seed=0)
    assert result.plane is not None and result.plane["coefficients"][2] > 0.99  # up
    assert any("origin is not the camera" in w for w in result.warnings)
    assert len(result.objects) == 2 and all(o.status == "ok" for o in result.objects)


def test_a_camera_frame_table_with_a_leg_below_is_not_flipped():
    # An empty table seen from above with one leg under its front edge: the leg stands on the
    # far side of the plane, but the camera sees it past the edge, not through the table, so
    # the origin is the camera and nothing is an object.
    rng = np.random.default_rng(0)

    def grid(a0, a1, b0, b1, step=0.003):
        a, b = np.meshgrid(np.arange(a0, a1, step), np.arange(b0, b1, step))
        return a.ravel(), b.ravel()

    x, z = grid(-0.4, 0.4, 0.5, 1.2)
    top = np.c_[x, np.full_like(x, 0.3), z]
    x, y = grid(0.30, 0.34, 0.30, 0.70, 0.002)
    front = np.c_[x, y, np.full_like(x, 0.52)]
    z, y = grid(0.52, 0.56, 0.30, 0.70, 0.002)
    side = np.c_[np.full_like(z, 0.30), y, z]
    pts = np.vstack([top, front, side]) + rng.normal(0, 0.0005, (top.shape[0] + front.shape[0] + side.shape[0], 3))
    result = detect(pts, "paper-3f", seed=0)
    assert result.plane["coefficients"][3] > 0  # still towards the camera
    assert result.objects == () or all(o.status != "ok" for o in result.objects)
    assert not any("origin is not the camera" in w for w in result.warnings)


def test_lenient_where_pcl_and_open3d_are(tmp_path):
    import open3d as o3d

    from geograspevo.io import load_scene

    pts = np.random.default_rng(1).uniform(-0.1, 0.1, size=(50, 3)) + [0, 0, 0.8]
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    binary = tmp_path / "b.pcd"
    o3d.io.write_point_cloud(str(binary), pc, write_ascii=False, compressed=False)
    trailing = tmp_path / "trail.pcd"
    trailing.write_bytes(binary.read_bytes() + b"\n")  # a trailing newline: PCL and Open3D read it
    assert load_scene(trailing).points.shape == (50, 3)
    rows = "".join(f"{a} {b} {c}\n" for a, b, c in pts[:2])
    (tmp_path / "nowidth.pcd").write_text(f"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 2\nDATA ascii\n{rows}")
    assert load_scene(tmp_path / "nowidth.pcd").points.shape == (2, 3)
    more = _ascii_pcd(tmp_path / "more.pcd", pts, points=30)  # PCL and Open3D stop at POINTS
    assert np.array_equal(load_scene(more).points, pts[:30].astype(np.float32).astype(np.float64))
    ply = (
        "ply\nformat ascii 1.0\nelement camera 1\nproperty float a\nproperty float b\nproperty float c\n"
        "element vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n\n9 9 9\n"
        "0.1 0.2 0.5\n0.2 0.3 0.6\n"
    )
    (tmp_path / "before.ply").write_text(ply)  # a blank line and another element before the vertices
    ref = o3d.t.io.read_point_cloud(str(tmp_path / "before.ply")).point["positions"].numpy()
    assert np.array_equal(load_scene(tmp_path / "before.ply").points, ref.astype(np.float64))


def test_huge_yaml_integer_and_parameter_kinds(tmp_path):
    from geograspevo.params import ClusterParams, DetectParams, PlaneParams

    data = yaml.safe_load((SAMPLES.parent / "grippers" / "paper-3f.yaml").read_text())
    text = yaml.safe_dump(dict(data, tip_size_mm=7)).replace("tip_size_mm: 7", "tip_size_mm: " + "9" * 5000)
    (tmp_path / "g.yaml").write_text(text)
    assert_one_line_error(run(["grippers", "validate", tmp_path / "g.yaml"]), "g.yaml")
    for call in (lambda: PlaneParams(min_height="x"), lambda: ClusterParams(tolerance="x"), lambda: DetectParams(friction="x"), lambda: DetectParams(top_k=True)):
        with pytest.raises(GeoGraspError):
            call()
    assert DetectParams(top_k=np.int64(3)).top_k == 3


def test_pcl_ascii_rgb_long_headers_and_rounded_ply_colours(tmp_path):
    from geograspevo.io import load_scene

    rows = "0.1 0.2 0.8 6765816\n0.2 0.3 0.8 16711680\n"  # PCL writes an F rgb field as its uint32 in text
    text = "FIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n"
    (tmp_path / "pcl.pcd").write_text("# written by PCL\n" * 70 + text + rows)  # and a 70-line comment
    scene = load_scene(tmp_path / "pcl.pcd")
    assert scene.colors.tolist() == [[103, 60, 248], [255, 0, 0]]
    ply = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n" \
          "property float red\nproperty float green\nproperty float blue\nend_header\n0 0 0.8 0.403922 0 1\n"
    (tmp_path / "f.ply").write_text(ply)
    assert load_scene(tmp_path / "f.ply").colors.tolist() == [[103, 0, 255]]


def _quad_box(path, size=0.06):
    corners = [(x, y, z) for x in (0, size) for y in (0, size) for z in (0, size)]
    faces = ["1 2 4 3", "5 7 8 6", "1 5 6 2", "3 4 8 7", "1 3 7 5", "2 6 8 4"]
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in corners) + "".join(f"f {f}\n" for f in faces))


def test_evaluate_folders_quads_names_and_stale_files(tmp_path):
    from geograspevo.synth import load_meshes

    meshes = tmp_path / "meshes"
    meshes.mkdir()
    _quad_box(meshes / "box.obj")  # quads: Open3D skips them, the loader fans them
    (meshes / "box.stl").write_bytes(b"")  # same stem, unreadable: the one-line error names it
    assert_one_line_error(run(["evaluate", "--meshes", meshes, "-n", "1", "-o", tmp_path / "o"]), "box.stl")
    (meshes / "box.stl").unlink()
    _quad_box(meshes / "box.ply.obj", size=0.05)
    loaded = load_meshes(meshes)
    assert [m.triangles.shape[0] for m in loaded] == [12, 12]
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert_one_line_error(run(["evaluate", "--meshes", meshes, "-n", "1", "-o", afile]), "not a folder")
    out = tmp_path / "out"
    out.mkdir()
    (out / "segmentation.csv").write_text("stale")
    result = run(["-q", "evaluate", "--meshes", meshes, "-g", "robotiq-2f-85", "-n", "2", "--no-baselines", "-o", out])
    assert result.exit_code == 0, result.output
    assert not (out / "segmentation.csv").exists()  # an earlier run's table does not survive
    assert "instance" in (out / "grasps.csv").read_text().splitlines()[0]


def test_duplicate_mesh_stems_stay_apart(tmp_path):
    from geograspevo.synth import load_meshes

    _quad_box(tmp_path / "cup.obj")
    import open3d as o3d

    o3d.io.write_triangle_mesh(str(tmp_path / "cup.ply"), o3d.geometry.TriangleMesh.create_cylinder(0.03, 0.08))
    assert sorted(m.name for m in load_meshes(tmp_path)) == ["cup.obj", "cup.ply"]


def test_grasps_have_distinct_thumbs_and_epsilon_order_ignores_round_off(shared_data):
    # UOC frame 000004, allegro: the wider thumb pass repeated a band thumb with another finger
    # tuple, so two of an object's grasps shared their thumb (docs/output.md: distinct thumbs).
    folder = shared_data / "rgbd" / "uoc_demo"
    from geograspevo import load_scene

    scene = load_scene(folder / "000004-depth.png", color=folder / "000004-color.png", intrinsics=folder / "intrinsics.json")
    for sort_by in ("score", "epsilon"):
        result = detect(scene, "allegro", seed=0, params=__import__("geograspevo").DetectParams(top_k=20, sort_by=sort_by))
        for obj in result.objects:
            thumbs = [tuple(np.round(g.contacts[0].position, 9)) for g in obj.grasps]
            assert len(thumbs) == len(set(thumbs)), obj.id
            if sort_by == "epsilon":
                keys = [(-round(g.quality.epsilon, 6), -g.score) for g in obj.grasps]
                assert keys == sorted(keys)


def test_show_finds_a_relative_input_its_intrinsics_and_colour(tmp_path, monkeypatch):
    import shutil

    for name in ("depth.png", "color.png", "intrinsics.json"):
        shutil.copy(SAMPLES / "synthetic_tabletop" / name, tmp_path / name)
    monkeypatch.chdir(tmp_path)
    assert run(["-q", "detect", "depth.png", "--intrinsics", "intrinsics.json", "--color", "color.png", "-o", "r.json"]).exit_code == 0
    monkeypatch.chdir(tmp_path.parent)  # elsewhere: the input path is relative to the JSON's folder
    result = run(["show", tmp_path / "r.json", "-o", tmp_path / "again.png"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "again.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_an_npy_cloud_with_intrinsics_is_a_cloud_and_boolean_intrinsics_are_refused(tmp_path, cloud_file):
    from geograspevo.io import load_scene

    intr = json.loads((SAMPLES / "synthetic_tabletop" / "intrinsics.json").read_text())
    (tmp_path / "i.json").write_text(json.dumps(intr))
    scene = load_scene(cloud_file, intrinsics=tmp_path / "i.json")  # (N, 3): not a 3-pixel-wide depth image
    assert scene.kind == "npy" and scene.intrinsics is not None
    (tmp_path / "b.json").write_text(json.dumps(dict(intr, fx=True)))
    assert_one_line_error(run(["detect", SAMPLES / "synthetic_tabletop" / "depth.png", "--intrinsics", tmp_path / "b.json"]), "fx: expected a number")


def test_float_depth_is_metres_whatever_the_intrinsics_integer_unit(tmp_path):
    # A camera's intrinsics file carries its 16-bit depth unit (depth_unit_m: 0.001); the same
    # file with a float depth image in metres must not scale it to a scene 1 mm across.
    from geograspevo.io import load_scene, read_image

    sample = SAMPLES / "synthetic_tabletop"
    intr = json.loads((sample / "intrinsics.json").read_text())
    (tmp_path / "i.json").write_text(json.dumps(dict(intr, depth_unit_m=0.001)))
    raw = read_image(sample / "depth.png")
    reference = load_scene(sample / "depth.png", intrinsics=tmp_path / "i.json")
    np.save(tmp_path / "depth.npy", (raw.astype(np.float64) * 0.001).astype(np.float32))
    scene = load_scene(tmp_path / "depth.npy", intrinsics=tmp_path / "i.json")
    assert np.allclose(np.median(scene.points[:, 2]), np.median(reference.points[:, 2]), atol=1e-6)
    long_name = tmp_path / ("y" * 300 + ".npy")
    assert_one_line_error(run(["detect", long_name]), "too long")


def test_a_truncated_jpeg_colour_image_is_one_line(tmp_path):
    import open3d as o3d

    sample = SAMPLES / "synthetic_tabletop"
    colour = o3d.io.read_image(str(sample / "color.png"))
    o3d.io.write_image(str(tmp_path / "c.jpg"), colour)
    args = ["detect", sample / "depth.png", "--intrinsics", sample / "intrinsics.json", "-o", tmp_path / "o.json"]
    assert run(args + ["--color", tmp_path / "c.jpg"]).exit_code == 0
    raw = (tmp_path / "c.jpg").read_bytes()
    (tmp_path / "cut.jpg").write_bytes(raw[: len(raw) // 2])
    assert_one_line_error(run(args + ["--color", tmp_path / "cut.jpg"]), "truncated JPEG")


def test_complex_points_are_refused(tmp_path):
    np.save(tmp_path / "c.npy", np.ones((10, 3)) * (0.5 + 1j))
    assert_one_line_error(run(["detect", tmp_path / "c.npy"]), "complex")


def test_inputs_found_by_the_second_audit(tmp_path, cloud_file):
    """Each case once slipped through (garbage accepted, an internal error, a blow-up, a misleading message)."""
    sample = SAMPLES / "synthetic_tabletop"
    intr = json.loads((sample / "intrinsics.json").read_text())
    depth = ["detect", sample / "depth.png", "--intrinsics"]
    # focal lengths no camera has; a number written as a string
    (tmp_path / "huge.json").write_text(json.dumps({**intr, "fx": 1e308, "fy": 1e308}))
    assert_one_line_error(run([*depth, tmp_path / "huge.json"]), "implausible for a")
    (tmp_path / "str.json").write_text(json.dumps({**intr, "fx": str(intr["fx"])}))
    assert_one_line_error(run([*depth, tmp_path / "str.json"]), "fx: expected a number")
    # nesting deep enough to exhaust the parser's recursion
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    assert_one_line_error(run([*depth, tmp_path / "deep.json"]), "nested too deeply")
    (tmp_path / "deep.yaml").write_text("[" * 100_000 + "]" * 100_000)
    assert_one_line_error(run(["grippers", "validate", tmp_path / "deep.yaml"]), "nested too deeply")
    # a key given twice
    spec = yaml.safe_load((SAMPLES.parent / "grippers" / "paper-3f.yaml").read_text())
    text = yaml.safe_dump(spec) + f"tip_size_mm: {spec['tip_size_mm'] + 5}\n"
    (tmp_path / "dup.yaml").write_text(text)
    assert_one_line_error(run(["grippers", "validate", tmp_path / "dup.yaml"]), "duplicate key 'tip_size_mm'")
    # a binary PLY with faces before its vertices, cut short: its data shorter than its counts' least size
    header = b"ply\nformat binary_little_endian 1.0\nelement face 1000\nproperty list uchar int vertex_indices\nelement vertex 1000\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    (tmp_path / "cut.ply").write_bytes(header + b"\x03" + b"\x00" * 12)
    assert_one_line_error(run(["detect", tmp_path / "cut.ply"]), "truncated PLY")
    # a TIFF tag claiming 2^31 values: refused at once, not built
    tif = bytearray(b"II*\x00" + (8).to_bytes(4, "little") + (1).to_bytes(2, "little"))
    tif += (273).to_bytes(2, "little") + (4).to_bytes(2, "little") + (2**31 - 1).to_bytes(4, "little") + (0).to_bytes(4, "little")
    (tmp_path / "tags.tif").write_bytes(bytes(tif) + b"\x00" * 64)
    assert_one_line_error(run(["detect", tmp_path / "tags.tif", "--intrinsics", sample / "intrinsics.json"]), "claims 2147483647 values")
    # a text file named .npy; the output onto the input
    (tmp_path / "text.npy").write_text("0 0 1\n")
    assert_one_line_error(run(["detect", tmp_path / "text.npy"]), "no NUMPY magic")
    before = cloud_file.read_bytes()
    assert_one_line_error(run(["detect", cloud_file, "-o", cloud_file]), "would overwrite an input")
    assert cloud_file.read_bytes() == before
    # a metre cloud with one stray point 60 m away is a metre cloud
    pts = np.load(cloud_file)
    np.save(tmp_path / "stray.npy", np.vstack([pts, [[0.0, 0.0, 60.0]]]))
    assert run(["-q", "detect", tmp_path / "stray.npy", "-o", tmp_path / "stray.json"]).exit_code == 0


def test_no_picture_is_left_by_a_run_whose_result_cannot_be_written(tmp_path, cloud_file):
    (tmp_path / "adir").mkdir()
    result = run(["detect", cloud_file, "-o", tmp_path / "adir", "--viz", tmp_path / "p.png", "--viz-stages", tmp_path / "stages"])
    assert_one_line_error(result, "output path is a directory")
    assert not (tmp_path / "p.png").exists() and not (tmp_path / "stages").exists()


def test_writing_onto_a_device_or_a_link_keeps_it(tmp_path, cloud_file):
    """``-o /dev/null`` writes into the device (as root a rename would replace it with a file);
    ``-o link`` replaces the link's target and keeps the link."""
    from geograspevo.output import write_atomic

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    import threading

    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    write_atomic(fifo, "{}\n")
    reader.join(timeout=10)
    assert got == [b"{}\n"] and stat.S_ISFIFO(os.lstat(fifo).st_mode)
    target = tmp_path / "target.json"
    target.write_text("old")
    (tmp_path / "link.json").symlink_to(target)
    assert run(["-q", "detect", cloud_file, "-o", tmp_path / "link.json"]).exit_code == 0
    assert (tmp_path / "link.json").is_symlink() and json.loads(target.read_text())["schema_version"]


def test_valid_input_the_second_audit_must_not_refuse(tmp_path, cloud_file):
    """YAML merge keys and YAML 1.2 floats (1e-3), numpy numbers in an intrinsics dict, a
    millimetre cloud centred on the origin still refused, a redirected -o /dev/stdout."""
    import subprocess
    import sys

    from geograspevo.gripper import strict_yaml
    from geograspevo.io import load_intrinsics

    assert strict_yaml("a: &a {x: 1}\nb:\n  <<: *a\n  y: 6e2\n") == {"a": {"x": 1}, "b": {"x": 1, "y": 600.0}}
    sample = SAMPLES / "synthetic_tabletop"
    intr = json.loads((sample / "intrinsics.json").read_text())
    assert load_intrinsics({**intr, "fx": np.float32(intr["fx"]), "width": np.int64(intr["width"])}).fx == pytest.approx(intr["fx"])
    (tmp_path / "cam.yaml").write_text(yaml.safe_dump({**intr, "depth_unit_m": None}).replace("null", "1e-3"))
    assert load_intrinsics(tmp_path / "cam.yaml").depth_unit_m == 0.001
    # an object-centred cloud in millimetres (a 70 x 140 mm cylinder): refused
    a = np.random.default_rng(0).uniform(0, 2 * np.pi, 4000)
    z = np.random.default_rng(1).uniform(-70, 70, 4000)
    np.save(tmp_path / "mm.npy", np.c_[35 * np.cos(a), 35 * np.sin(a), z])
    assert_one_line_error(run(["detect", tmp_path / "mm.npy"]), "implausible in metres")
    # -o /dev/stdout with stdout redirected to a file: the file gets the JSON, and stays a file
    log = tmp_path / "log.txt"
    log.write_text("before\n")
    with open(log, "a") as fh:
        done = subprocess.run([sys.executable, "-m", "geograspevo.cli", "-q", "detect", str(cloud_file), "-o", "/dev/stdout"], stdout=fh, timeout=600)
    assert done.returncode == 0
    text = log.read_text()
    assert text.startswith("before\n") and json.loads(text[len("before\n"):])["schema_version"]

"""Pictures (geograspevo/viz.py): size, where the contacts are drawn, reproducible bytes, headless."""

from __future__ import annotations

import dataclasses
import json
import os
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

import geograspevo as gge
from geograspevo import viz
from geograspevo.errors import GeoGraspError
from geograspevo.result import ObjectDebug

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "samples" / "synthetic_tabletop"
DATA = Path(os.environ.get("GEOGRASPEVO_DATA", REPO.parent / "shared" / "data"))

THUMB = np.array(viz.CONTACT_COLORS[0], dtype=np.int64)
COLOR_TOL = 8  # the disc's fill is drawn opaque: its pixels are the palette colour exactly (tolerance for safety)


def read_png(path: Path) -> np.ndarray:
    """A tiny reader for the 8-bit RGB, filter-0 PNGs that viz writes: (H, W, 3) uint8."""
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG signature"
    pos, chunks, idat = 8, {}, b""
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length : pos + 12 + length])
        assert crc == zlib.crc32(kind + body) & 0xFFFFFFFF, f"bad CRC in {kind!r}"
        if kind == b"IDAT":
            idat += body
        chunks[kind] = body
        pos += 12 + length
    width, height, depth, color_type, _, _, interlace = struct.unpack(">IIBBBBB", chunks[b"IHDR"])
    assert (depth, color_type, interlace) == (8, 2, 0)
    rows = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(height, 1 + 3 * width)
    assert np.all(rows[:, 0] == 0), "expected filter type 0 on every row"
    return rows[:, 1:].reshape(height, width, 3)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(scope="module")
def tabletop():
    """The synthetic sample and its detection (seed 0): 640x480, four objects, one too small."""
    scene = gge.load_scene(SAMPLE)
    return scene, gge.detect(scene, seed=0)


@pytest.fixture
def headless(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)


def _grasped(result):
    objects = [o for o in result.objects if o.grasps]
    assert objects, "the sample should have at least one grasped object"
    return objects


def _assert_contact_drawn(image: np.ndarray, u: int, v: int, color, observed: bool = True) -> None:
    """An observed contact is a disc of its colour at its pixel; a completed one a ring around it."""
    color = np.asarray(color, dtype=np.int64)
    if observed:
        assert np.abs(image[v, u] - color).max() <= COLOR_TOL, f"{image[v, u]} at ({u}, {v})"
        return
    radius = max(3.0, round(image.shape[0] * viz.CONTACT_RADIUS_FRACTION))
    du, dv = np.meshgrid(np.arange(-8, 9), np.arange(-8, 9))
    d = np.hypot(du, dv)
    ring = (d > viz.RING_INNER_FRACTION * radius + 0.5) & (d < radius - 0.5)
    vv, uu = np.clip(v + dv[ring], 0, image.shape[0] - 1), np.clip(u + du[ring], 0, image.shape[1] - 1)
    assert (np.abs(image[vv, uu] - color).max(axis=1) <= COLOR_TOL).mean() > 0.5, f"no ring at ({u}, {v})"


def _pixel(points: np.ndarray, intrinsics) -> np.ndarray:
    return np.rint(intrinsics.project(np.atleast_2d(points))).astype(np.int64)


# --------------------------------------------------------------------------- PNG and font


def test_png_round_trip_is_exact(rng, tmp_path):
    image = rng.integers(0, 256, size=(37, 53, 3), dtype=np.uint8)
    path = viz._write_png(tmp_path / "random.png", image)
    np.testing.assert_array_equal(read_png(path), image)
    o3d = pytest.importorskip("open3d")
    np.testing.assert_array_equal(np.asarray(o3d.io.read_image(str(path))), image)


def test_font_has_5x7_glyphs_and_unknown_characters_become_question_marks():
    assert all(g.shape == (7, 5) for g in viz._FONT.values())
    for ch in "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ.:-/()#%":
        assert ch in viz._FONT
    np.testing.assert_array_equal(viz._text_mask("\u00b0", scale=1), viz._FONT["?"])
    np.testing.assert_array_equal(viz._text_mask("a", scale=1), viz._FONT["A"])
    assert viz._text_mask("AB", scale=2).shape == (14, 22)


# --------------------------------------------------------------------------- the summary picture


def test_picture_has_the_input_size(tabletop, tmp_path):
    scene, result = tabletop
    path = tmp_path / "result.png"
    viz.render_result(result, path)
    image = read_png(path)
    assert image.shape == (scene.intrinsics.height, scene.intrinsics.width, 3) == (480, 640, 3)


def test_thumb_disc_is_drawn_where_the_thumb_projects(tabletop, tmp_path):
    scene, result = tabletop
    viz.render_result(result, tmp_path / "result.png")
    image = read_png(tmp_path / "result.png").astype(np.int64)
    for obj in _grasped(result):
        thumb = obj.grasps[0].contacts[0]
        assert thumb.finger == result.gripper["fingers"][0]
        u, v = _pixel(thumb.position, scene.intrinsics)[0]
        _assert_contact_drawn(image, u, v, THUMB, thumb.observed)
        for k, contact in enumerate(obj.grasps[0].contacts[1:], start=1):
            fu, fv = _pixel(contact.position, scene.intrinsics)[0]
            _assert_contact_drawn(image, fu, fv, viz.CONTACT_COLORS[k], contact.observed)


def test_identical_inputs_give_identical_png_bytes(tabletop, tmp_path):
    scene, result = tabletop
    viz.render_result(result, tmp_path / "a.png")
    viz.render_result(result, tmp_path / "b.png")
    again = gge.detect(gge.load_scene(SAMPLE), seed=0)
    viz.render_result(again, tmp_path / "c.png")
    a = (tmp_path / "a.png").read_bytes()
    assert a == (tmp_path / "b.png").read_bytes() == (tmp_path / "c.png").read_bytes()


def test_render_works_without_a_display(tabletop, tmp_path, headless):
    assert "DISPLAY" not in os.environ
    _, result = tabletop
    viz.render_result(result, tmp_path / "sub" / "dir" / "result.png")
    assert read_png(tmp_path / "sub" / "dir" / "result.png").shape == (480, 640, 3)


def test_table_is_tinted_green(tabletop, tmp_path):
    scene, result = tabletop
    viz.render_result(result, tmp_path / "result.png")
    image = read_png(tmp_path / "result.png").astype(np.int64)
    plane = np.zeros(scene.n_points, dtype=bool)
    plane[result.plane_inliers] = True
    for obj in result.objects:
        plane[obj.indices] = False
    pix = scene.pixels[plane]
    rgb = image.reshape(-1, 3)[pix]
    original = scene.image.reshape(-1, 3)[pix].astype(np.int64)
    tinted = np.rint(original * (1 - viz.TABLE_ALPHA) + np.array(viz.TABLE_GREEN) * viz.TABLE_ALPHA)
    exact = np.all(np.abs(rgb - tinted) <= 1, axis=1)
    assert exact.mean() > 0.8  # the rest is under the legend, the title, labels and contacts


def test_no_grasp_objects_and_no_plane_are_drawn(tabletop, tmp_path):
    scene, result = tabletop
    assert any(o.status == "no_grasp" for o in result.objects), "the sample's ball is too small for paper-3f"
    no_plane = dataclasses.replace(
        result, plane=None, plane_model=None, plane_inliers=np.zeros(0, dtype=np.int64)
    )
    viz.render_result(no_plane, tmp_path / "no_plane.png")
    viz.render_result(result, tmp_path / "with_plane.png")
    a, b = read_png(tmp_path / "no_plane.png"), read_png(tmp_path / "with_plane.png")
    assert a.shape == b.shape and not np.array_equal(a, b)


def test_render_result_without_a_scene_says_what_to_use(tabletop, tmp_path):
    _, result = tabletop
    with pytest.raises(GeoGraspError, match="no scene"):
        viz.render_result(dataclasses.replace(result, scene=None), tmp_path / "x.png")


# --------------------------------------------------------------------------- saved results


def test_render_saved_matches_the_json(tabletop, tmp_path):
    scene, result = tabletop
    saved = json.loads(json.dumps(result.to_dict()))
    viz.render_saved(saved, scene, tmp_path / "saved.png")
    image = read_png(tmp_path / "saved.png").astype(np.int64)
    assert image.shape == (480, 640, 3)
    for obj in saved["objects"]:
        if obj["grasps"]:
            thumb = obj["grasps"][0]["contacts"][0]
            u, v = _pixel(thumb["position"], scene.intrinsics)[0]
            _assert_contact_drawn(image, u, v, THUMB, thumb["observed"])
    viz.render_saved(saved, scene, tmp_path / "again.png")
    assert (tmp_path / "saved.png").read_bytes() == (tmp_path / "again.png").read_bytes()


def test_render_saved_labels_points_like_the_pipeline(tabletop):
    scene, result = tabletop
    summary = viz._summary_from_dict(result.to_dict(), scene)
    for saved, obj in zip(summary.objects, result.objects):
        truth = np.zeros(scene.n_points, dtype=bool)
        truth[obj.indices] = True
        found = np.zeros(scene.n_points, dtype=bool)
        found[saved.indices] = True
        assert (truth & found).sum() / truth.sum() > 0.9, f"object {obj.id}"
        assert (found & ~truth).sum() / found.sum() < 0.1, f"object {obj.id}"


def test_render_saved_rejects_what_is_not_a_result(tabletop, tmp_path):
    scene, _ = tabletop
    with pytest.raises(GeoGraspError, match="saved result"):
        viz.render_saved({"foo": 1}, scene, tmp_path / "x.png")


# --------------------------------------------------------------------------- clouds without intrinsics


def _box_on_table(rng, centre) -> np.ndarray:
    """(N, 3) points: a 0.6 x 0.6 m table seen from 40 degrees above with a 6 x 6 x 10 cm box on it,
    the table's centre at ``centre`` (3,) m."""
    n = 20_000
    table = np.c_[rng.uniform(-0.3, 0.3, n), np.zeros(n), rng.uniform(-0.3, 0.3, n)]
    faces = []
    for axis, sign in ((0, -1), (0, 1), (2, -1), (2, 1)):
        m = 2_000
        f = np.c_[rng.uniform(-0.03, 0.03, m), rng.uniform(-0.10, 0.0, m), rng.uniform(-0.03, 0.03, m)]
        f[:, axis] = 0.03 * sign
        faces.append(f)
    top = np.c_[rng.uniform(-0.03, 0.03, 2_000), np.full(2_000, -0.10), rng.uniform(-0.03, 0.03, 2_000)]
    points = np.vstack([table, *faces, top])
    tilt = np.radians(40.0)  # the camera looks down at the table
    rot = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    return points @ rot.T + np.asarray(centre, dtype=np.float64)


def test_virtual_camera_frames_every_point(rng):
    points = _box_on_table(rng, (0.0, 0.0, 0.8))
    view = viz._virtual_view(points)
    assert (view.width, view.height) == (640, 480) and view.z_offset == 0.0
    uv, depth = view.project(points)
    assert np.all(depth > 0)
    assert np.all((uv >= 0) & (uv <= [639, 479]))


def test_virtual_camera_moves_back_for_points_behind_it(rng):
    points = _box_on_table(rng, (0.0, 0.0, 0.0))  # centred on the origin: half the points at z < 0
    assert (points[:, 2] <= 0).mean() > 0.3
    view = viz._virtual_view(points)
    assert view.z_offset > -points[:, 2].min()
    uv, depth = view.project(points)
    assert np.all(depth > 0) and np.all((uv >= 0) & (uv <= [639, 479]))


# Camera-frame, and object-centred (z <= 0 for many points; the origin stays above the table so that
# the pipeline's "up" is right).
@pytest.mark.parametrize("centre", [(0.0, 0.0, 0.8), (0.0, 0.15, 0.0)])
def test_cloud_without_intrinsics_gives_a_640x480_picture(rng, tmp_path, centre, headless):
    scene = gge.load_scene(_box_on_table(rng, centre))
    assert scene.intrinsics is None
    result = gge.detect(scene, seed=0)
    assert _grasped(result)
    viz.render_result(result, tmp_path / "cloud.png")
    image = read_png(tmp_path / "cloud.png").astype(np.int64)
    assert image.shape == (480, 640, 3)
    view = viz._virtual_view(scene.points)
    for obj in result.objects:
        if obj.grasps:
            uv, _ = view.project(np.array(obj.grasps[0].contacts[0].position))
            u, v = np.rint(uv[0]).astype(np.int64)
            _assert_contact_drawn(image, u, v, THUMB, obj.grasps[0].contacts[0].observed)
    paths = viz.render_stages(result, tmp_path / "stages")
    assert all(p.exists() for p in paths)


# --------------------------------------------------------------------------- stage figures


def test_render_stages_writes_the_expected_files(tabletop, tmp_path, headless):
    _, result = tabletop
    paths = viz.render_stages(result, tmp_path / "stages")
    names = {p.name for p in paths}
    assert len(names) == len(paths)
    assert {"01_input.png", "02_bandpass.png", "03_plane_clusters.png"} <= names
    for obj in result.objects:
        stem = f"obj{obj.id:02d}"
        expected = {f"{stem}_1_features.png", f"{stem}_3_ranking.png", f"{stem}_4_contacts.png"}
        expected |= {f"{stem}_2_candidates_thumb{'AB'[s.thumb_side]}.png" for s in obj.debug.sides}
        assert expected <= names, f"object {obj.id}: missing {expected - names}"
    assert "obj00_2_candidates_thumbA.png" in names and "obj00_2_candidates_thumbB.png" in names
    assert sorted(p.name for p in (tmp_path / "stages").iterdir()) == sorted(names)
    scene_size, figure_size = (480, 640, 3), (viz.FIGURE_SIZE_PX[1], viz.FIGURE_SIZE_PX[0], 3)
    for p in paths:
        assert read_png(p).shape == (scene_size if p.name[:2].isdigit() else figure_size)


def test_render_stages_is_reproducible(tabletop, tmp_path):
    _, result = tabletop
    a = viz.render_stages(result, tmp_path / "a")
    b = viz.render_stages(result, tmp_path / "b")
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]


def test_render_stages_skips_what_an_object_lacks(tabletop, tmp_path):
    """A cluster too large to be an object has no features: only its contacts figure is written."""
    _, result = tabletop
    bare = dataclasses.replace(result.objects[0], debug=ObjectDebug(), status="no_grasp", grasps=(), reason="too large")
    names = {p.name for p in viz.render_stages(dataclasses.replace(result, objects=(bare,)), tmp_path)}
    assert {n for n in names if n.startswith("obj")} == {"obj00_4_contacts.png"}


def test_bandpass_figure_dims_what_the_filter_drops(tabletop, tmp_path):
    scene, result = tabletop
    keep = result.filtered[result.filtered % 2 == 0]  # pretend the band-pass kept every other point
    viz.render_stages(dataclasses.replace(result, filtered=keep), tmp_path)
    image = read_png(tmp_path / "02_bandpass.png").astype(np.int64)
    dropped = np.setdiff1d(np.arange(scene.n_points), keep)
    rows = scene.pixels[dropped] // scene.intrinsics.width
    ok = rows > 60  # below the caption
    pix = scene.pixels[dropped][ok]
    original = scene.image.reshape(-1, 3)[pix].astype(np.int64)
    assert np.all(image.reshape(-1, 3)[pix] <= original * viz.DIM_FACTOR + 1)


# --------------------------------------------------------------------------- interactive


def test_open_interactive_needs_a_display(tabletop, headless):
    scene, result = tabletop
    with pytest.raises(GeoGraspError, match="no display") as err:
        viz.open_interactive(result.to_dict(), scene)
    assert "--out" in str(err.value)


def test_interactive_geometries_are_built_without_a_window(tabletop, headless):
    scene, result = tabletop
    geometries = viz._interactive_geometries(result.to_dict(), scene)
    n_contacts = sum(len(o.grasps[0].contacts) for o in result.objects if o.grasps)
    n_lines = sum(1 for o in result.objects if o.grasps)
    assert len(geometries) == 1 + n_contacts + n_lines
    cloud = geometries[0]
    assert len(cloud.points) == scene.n_points and len(cloud.colors) == scene.n_points


# --------------------------------------------------------------------------- real data


def _shared(path: str) -> Path:
    full = DATA / path
    if not full.exists():
        pytest.skip(f"shared test data not found: {full} (set GEOGRASPEVO_DATA)")
    return full


def test_real_rgbd_picture(tmp_path, headless):
    folder = _shared("rgbd/uoc_demo")
    scene = gge.load_scene(folder / "000000-depth.png", color=folder / "000000-color.png",
                           intrinsics=folder / "intrinsics.json")
    result = gge.detect(scene, seed=0)
    viz.render_result(result, tmp_path / "uoc.png")
    image = read_png(tmp_path / "uoc.png").astype(np.int64)
    assert image.shape == (scene.intrinsics.height, scene.intrinsics.width, 3)
    for obj in _grasped(result):
        u, v = _pixel(obj.grasps[0].contacts[0].position, scene.intrinsics)[0]
        _assert_contact_drawn(image, u, v, THUMB, obj.grasps[0].contacts[0].observed)


def test_real_organised_cloud_picture(tmp_path, headless):
    scene = gge.load_scene(_shared("clouds/osd_learn33.pcd"))
    result = gge.detect(scene, seed=0)
    viz.render_result(result, tmp_path / "osd.png")
    assert read_png(tmp_path / "osd.png").shape == (480, 640, 3)


def test_completed_contacts_are_drawn_as_rings(tmp_path, headless):
    scene = gge.load_scene(SAMPLE)
    result = gge.detect(scene, "robotiq-2f-85", seed=0)
    completed = [(obj, c) for obj in _grasped(result) for c in obj.grasps[0].contacts if not c.observed]
    assert completed, "the sample has a grasp with a contact on an unseen side"
    viz.render_result(result, tmp_path / "result.png")
    image = read_png(tmp_path / "result.png").astype(np.int64)
    names = list(result.gripper["fingers"])
    for obj, contact in completed:
        u, v = _pixel(contact.position, scene.intrinsics)[0]
        color = viz.CONTACT_COLORS[names.index(contact.finger)]
        _assert_contact_drawn(image, u, v, color, observed=False)
        assert np.abs(image[v, u] - np.asarray(color)).max() > COLOR_TOL  # hollow: not a disc

"""The evaluation harness: metrics with answers known by construction, and a small end-to-end run."""

import numpy as np
import pytest

from geograspevo import load_gripper
from geograspevo.evaluate import EvalParams, evaluate_scenes, execute_grasp, geograsp_variant, in_view, object_fits, squeeze_lines, summarise, write_report
from geograspevo.synth import _raycasting_scene


def _box(size, centre):
    import open3d as o3d

    mesh = o3d.geometry.TriangleMesh.create_box(*size)
    v = np.asarray(mesh.vertices) - np.asarray(size) / 2 + centre
    return v, np.asarray(mesh.triangles)


@pytest.fixture(scope="module")
def box_scene():
    """A 6 x 9 x 12 cm box 0.6 m in front of the camera, and a big flat 'table' slab behind it."""
    box = _box((0.06, 0.09, 0.12), np.array([0.0, 0.0, 0.6]))
    table = _box((1.0, 1.0, 0.01), np.array([0.0, 0.2, 0.9]))
    return _raycasting_scene([box, table])


def test_fingers_closing_on_opposite_faces_touch_them_with_their_normals(box_scene):
    contacts = np.array([[-0.03, 0.0, 0.6], [0.03, 0.01, 0.6], [0.03, -0.01, 0.6]])  # thumb on -x face, two fingers on +x
    touches, outcome = execute_grasp(contacts, box_scene, 0, 1, radius=0.01, start_m=0.04, travel_m=0.1)
    assert outcome == ["object", "object", "object"]
    pts = np.array([t[0] for t in touches])
    normals = np.array([t[1] for t in touches])
    np.testing.assert_allclose(pts[:, 0], [-0.03, 0.03, 0.03], atol=1e-5)
    np.testing.assert_allclose(normals, [[-1, 0, 0], [1, 0, 0], [1, 0, 0]], atol=1e-6)


def test_finger_that_misses_touches_nothing(box_scene):
    contacts = np.array([[-0.03, 0.0, 0.6], [0.03, 0.2, 0.6]])  # the finger's line passes 15 cm beside the box
    touches, outcome = execute_grasp(contacts, box_scene, 0, 1, radius=0.01, start_m=0.04, travel_m=0.1)
    assert outcome[1] in ("none", "table") and len(touches) <= 1


def test_sphere_touches_an_edge_before_its_centre_line_would(box_scene):
    # the fingertip's centre line runs 5 mm above the top face (y is down: -0.05 is above -0.045);
    # a 1 cm sphere still catches the edge of the -x face
    contacts = np.array([[-0.03, -0.05, 0.6], [0.03, -0.05, 0.6]])
    touches, outcome = execute_grasp(contacts, box_scene, 0, 1, radius=0.01, start_m=0.04, travel_m=0.1)
    assert outcome[0] == "object"


def test_object_fits():
    g = load_gripper("robotiq-2f-85")
    x, y, z = np.meshgrid([0, 0.06], [0, 0.09], [0, 0.12])
    box = np.stack([x.ravel(), y.ravel(), z.ravel()], 1)
    assert object_fits(box, g)
    assert not object_fits(box * 2.0, g)  # 12 cm wide: over the 85 mm opening
    assert not object_fits(box * [1, 1, 0.1] * 0.2, load_gripper("paper-3f"))  # shorter than the finger spread
    pen = np.array([[x, y, z] for x in (-0.06, 0.06) for y in (-0.009, 0.009) for z in (0.0, 0.018)])
    assert not object_fits(pen, g)  # 18 mm high: a 22 mm tip's centre would sit above its middle
    assert object_fits(pen * [1, 1, 1.5], g)  # 27 mm: at least a tip diameter and two clearances


def _frustum(r_bottom, r_top, height, segments=64):
    """A closed truncated cone standing on z = 0: vertices (2S + 2, 3) and outward triangles."""
    a = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = lambda r, z: np.c_[r * np.cos(a), r * np.sin(a), np.full(segments, z)]
    v = np.vstack([ring(r_bottom, 0.0), ring(r_top, height), [[0, 0, 0], [0, 0, height]]])
    i, j = np.arange(segments), (np.arange(segments) + 1) % segments
    b, t = 2 * segments, 2 * segments + 1
    tri = np.vstack([np.c_[i, j, j + segments], np.c_[i, j + segments, i + segments], np.c_[np.full(segments, b), j, i], np.c_[np.full(segments, t), i + segments, j + segments]])
    return v, tri


def test_squeeze_lines_hold_where_the_wall_is_within_the_friction_cone():
    g = load_gripper("barrett-bh8")
    # upright cylinder, 7 cm across: every height holds, across its diameter
    v, tri = _frustum(0.035, 0.035, 0.16)
    heights, widths = squeeze_lines(v, tri, 0.5)
    assert heights.size > 0 and heights.max() > 0.15 and heights.min() < 0.005
    assert abs(widths.max() - 0.07) < 0.002 and object_fits(v, g, (heights, widths))
    # walls 20 degrees off vertical: inside the 26.6 degree cone at friction 0.5, not at 0.3
    v, tri = _frustum(0.035, 0.035 + 0.06 * np.tan(np.radians(20)), 0.06)
    assert squeeze_lines(v, tri, 0.5)[0].size > 0
    assert squeeze_lines(v, tri, 0.3)[0].size == 0
    # an upside-down flared bowl's outer wall: 36 degrees off vertical (54 from the table), no line holds
    v, tri = _frustum(0.075, 0.035, 0.055)
    heights, widths = squeeze_lines(v, tri, 0.5)
    assert heights.size == 0
    assert object_fits(v, g) and not object_fits(v, g, (heights, widths))  # fits by size, not by squeeze
    # the same walls facing down (a flared bowl's outside, upright) hold no squeeze either
    assert squeeze_lines(*_frustum(0.035, 0.075, 0.055), 0.5)[0].size == 0


def test_squeeze_lines_close_fingertip_spheres():
    """A 36 degree dome with a 5 mm vertical ring on top: a ray holds on the ring, a 25 mm
    fingertip closing at the ring's height touches the dome's slope first and does not."""
    from benchmarks.shapes import revolve

    v, tri = revolve([(0.0, 0.0), (0.075, 0.0), (0.035, 0.055), (0.035, 0.06), (0.0, 0.06)])
    heights, _ = squeeze_lines(v, tri, 0.5)
    assert heights.size and heights.min() > 0.054  # only on the ring
    assert squeeze_lines(v, tri, 0.5, radius=0.0125)[0].size == 0
    # on an upright cylinder the spheres hold from a tip's reach above the table to the top
    v, tri = _frustum(0.035, 0.035, 0.16)
    heights, widths = squeeze_lines(v, tri, 0.5, radius=0.0125)
    assert np.isclose(heights.min(), 0.0125 + 0.002) and heights.max() > 0.15
    assert abs(widths.max() - 0.07) < 0.002


def test_squeeze_lines_at_low_friction_try_directions_within_the_friction_angle():
    """A box turned 5 degrees off the 10-degree grid of directions: at friction 0.05 (a 2.9
    degree cone) only directions that close finer than the friction angle find its faces."""
    from scipy.spatial import ConvexHull

    x, y, z = np.meshgrid([-0.03, 0.03], [-0.045, 0.045], [0.0, 0.12])
    box = np.stack([x.ravel(), y.ravel(), z.ravel()], 1)
    a = np.radians(5.0)
    box = box @ np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]]).T
    heights, widths = squeeze_lines(box, ConvexHull(box).simplices, 0.05, radius=0.0125)
    assert heights.size > 0 and np.isclose(widths.min(), 0.06, atol=2e-3)


def test_squeeze_lines_reach_and_opening_decide_the_fit():
    g = load_gripper("robotiq-2f-85")
    x, y, z = np.meshgrid([0, 0.06], [0, 0.09], [0, 0.12])
    box = np.stack([x.ravel(), y.ravel(), z.ravel()], 1)
    from scipy.spatial import ConvexHull

    tri = ConvexHull(box).simplices
    heights, widths = squeeze_lines(box, tri, 0.5)
    assert np.isclose(widths.min(), 0.06, atol=1e-4) and object_fits(box, g, (heights, widths))
    # only lines wider than the opening, or too low for a tip's centre, leave no fit
    assert not object_fits(box, g, (heights, widths + 0.1))
    assert not object_fits(box, g, (np.minimum(heights, 0.005), widths))


def test_in_view_is_the_whole_object_inside_the_image():
    from geograspevo.io import Intrinsics

    k = Intrinsics(width=640, height=480, fx=600.0, fy=600.0, cx=319.5, cy=239.5)
    cube = np.array([[x, y, z] for x in (-0.03, 0.03) for y in (-0.03, 0.03) for z in (0.57, 0.63)])
    assert in_view(cube, k)
    assert in_view(cube + [0.2, 0.0, 0.0], k)  # columns 481 to 561
    assert not in_view(cube + [0.3, 0.0, 0.0], k)  # columns 576 to 667: cut by the right edge (639)
    assert not in_view(cube - [0.0, 0.0, 0.6], k)  # partly behind the camera


def test_grasp_found_counts_only_fitting_objects_in_view():
    base = {"method": "geograspevo", "found": True, "fits": True, "in_view": True, "grasp_found": False, "ms_per_object": 1.0}
    rows = [dict(base), dict(base, in_view=False), dict(base, fits=False)]
    (s,) = summarise(rows, ["method"])
    assert s["grasp_found_fitting"] == 0.0 and s["n"] == 3
    rows[0]["grasp_found"] = False
    rows.append(dict(base, grasp_found=True))
    rows = [{**r, **({"planned_force_closure": True, "executed_force_closure": True, "executed_epsilon": 0.1,
                      "executed_min_friction": 0.2, "planned_max_dist_m": 0.001, "tip_in_table": False,
                      "tip_in_other_object": False, "tip_overlaps_object": False} if r["grasp_found"] else {})} for r in rows]
    (s,) = summarise(rows, ["method"])
    assert s["grasp_found_fitting"] == 0.5  # the cut and the unfitting objects are not in the denominator


def test_geograsp_variant_is_two_fingers():
    v = geograsp_variant(load_gripper("allegro"))
    assert v.n_fingers == 2 and v.tip_size_mm == load_gripper("allegro").tip_size_mm


def test_small_run_end_to_end_is_deterministic(tmp_path, shared_data):
    meshes = shared_data / "meshes"
    params = EvalParams(n_scenes=2, seed=3)
    rows_a = evaluate_scenes(meshes, ["robotiq-2f-85"], params)
    rows_b = evaluate_scenes(meshes, ["robotiq-2f-85"], params)
    strip = lambda rows: [{k: v for k, v in r.items() if k != "ms_per_object"} for r in rows]  # noqa: E731
    assert strip(rows_a) == strip(rows_b)
    assert {r["method"] for r in rows_a} == {"geograspevo", "geograsp-2f", "random-antipodal"}
    assert all(0 <= r["iou"] <= 1 for r in rows_a)
    summary = summarise(rows_a, ["method"])
    assert all(s["object_found"] >= 0.5 for s in summary)
    write_report(rows_a, tmp_path / "a")
    write_report(rows_b, tmp_path / "b")
    assert (tmp_path / "a" / "report.md").read_bytes() == (tmp_path / "b" / "report.md").read_bytes()
    for name in ("grasps.csv", "epsilon_histogram.png", "success_per_object.png", "runtime_per_object.png"):
        assert (tmp_path / "a" / name).stat().st_size > 0


def test_a_flared_bowl_resting_on_an_end_fits_no_hand_and_the_report_says_so(tmp_path):
    """Scenes of one closed flared frustum (15 cm across, 36 degree walls): resting on either
    end it fits barrett-bh8 by size but offers no squeeze, so it is not counted as fitting; the
    report counts such views."""
    from benchmarks.shapes import write_ply

    v, tri = _frustum(0.035, 0.075, 0.055)
    (tmp_path / "m").mkdir()
    write_ply(tmp_path / "m" / "bowl.ply", v, tri)
    rows = evaluate_scenes(tmp_path / "m", ["barrett-bh8"], EvalParams(n_scenes=3, seed=0, baselines=False))
    assert rows and all(r["fits_by_size"] for r in rows)
    assert not any(r["fits"] for r in rows)
    write_report(rows, tmp_path / "out")
    text = (tmp_path / "out" / "report.md").read_text()
    in_view = sum(1 for r in rows if r["in_view"])
    assert f"{in_view} object-gripper pairs in view fit by size but offer no level squeeze" in text


def test_lift_rate_is_over_objects_at_rest():
    base = {"method": "geograspevo", "found": True, "fits": True, "grasp_found": True, "planned_force_closure": True,
            "executed_force_closure": True, "executed_epsilon": 0.1, "executed_min_friction": 0.2, "planned_max_dist_m": 0.001,
            "tip_in_table": False, "tip_in_other_object": False, "tip_overlaps_object": False, "ms_per_object": 1.0}
    reasons = ["lifted", "lifted", "slipped_at_lift", "not_at_rest", "unstable"]
    rows = [dict(base, lifted=r == "lifted", lift_reason=r) for r in reasons] + [dict(base)]  # the last: no lift test
    (s,) = summarise(rows, ["method"])
    assert s["lifted"] == 2 / 4  # the rolling object counts neither way; a diverged simulation is a failure
    assert s["not_at_rest"] == 1 / 5
    assert s["fc_executed"] == 1.0

import dataclasses
import json

import numpy as np
import pytest

from conftest import SAMPLES, assert_contacts_supported, assert_opposite_sides, cross_view, rendered_view, table_camera, tabletop_scene
from geograspevo import detect, load_gripper, load_scene
from geograspevo.errors import GeometryError
from geograspevo.output import dumps, validate
from geograspevo.collision import TABLE_CLEARANCE_M
from geograspevo.params import DetectParams, ObjectParams, PlaneParams
from geograspevo.pipeline import RIM_FLOOR_MARGIN_M, _off_the_rim


@pytest.fixture(scope="module")
def scene_and_labels():
    return tabletop_scene(np.random.default_rng(7), objects=("box", "cylinder"))


def _check_grasp_geometry(result, points, gripper):
    for obj in result.objects:
        for g in obj.grasps:
            assert len(g.contacts) == gripper.n_fingers
            assert g.contacts[0].finger == gripper.thumb_name
            pos = np.array([c.position for c in g.contacts])
            # an observed point of its object (off a rim: within 5 mm of one), or one completed
            # on its unseen side
            member = points[obj.cluster_indices]
            assert_contacts_supported(g, member, up=np.array(result.plane["coefficients"][:3]))
            normals = np.array([c.normal for c in g.contacts])
            np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-9)
            # thumb and fingers on opposite sides of the object's centroid
            completed = np.array([not c.observed for c in g.contacts])
            assert_opposite_sides(pos, np.vstack([member, pos[completed]]))  # a completed contact stands for the unseen side


@pytest.mark.parametrize("gripper_name", ["paper-3f", "robotiq-2f-85", "barrett-bh8"])
def test_tabletop_objects_found_and_grasped(scene_and_labels, gripper_name):
    points, labels = scene_and_labels
    gripper = load_gripper(gripper_name)
    result = detect(points, gripper, seed=0)
    assert result.plane is not None
    assert len(result.objects) == 2
    for obj in result.objects:
        truth = np.bincount(labels[obj.indices]).argmax()
        assert truth >= 1 and np.mean(labels[obj.indices] == truth) > 0.95
        assert obj.status == "ok", obj.reason
        assert 1 <= len(obj.grasps) <= 5
        scores = [g.score for g in obj.grasps]
        assert scores == sorted(scores, reverse=True)
    _check_grasp_geometry(result, points, gripper)
    validate(json.loads(dumps(result.to_dict())))


def test_same_seed_same_json(scene_and_labels):
    points, _ = scene_and_labels
    a = detect(points, "paper-3f", seed=4).to_dict(timing=False)
    b = detect(points, "paper-3f", seed=4).to_dict(timing=False)
    assert dumps(a) == dumps(b)


def test_small_object_reported_too_small(rng):
    # a 4 cm ball on a table: the paper-3f fingers (+-4 cm apart along the axis) cannot all touch it
    g = np.arange(-0.25, 0.25, 0.004)
    x, y = np.meshgrid(g, g)
    table = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], 1)
    d = rng.normal(size=(4000, 3))
    ball = 0.02 * d / np.linalg.norm(d, axis=1, keepdims=True) + [0, 0, 0.02]
    ball = ball[ball[:, 2] > 0.012]
    pts = np.concatenate([table, ball[ball[:, 2] > 0.0]])
    cam = pts * [1, -1, -1] + [0, 0, 0.7]  # camera 0.7 m above, looking down
    result = detect(cam, "paper-3f")
    assert len(result.objects) == 1
    obj = result.objects[0]
    assert obj.status == "no_grasp" and "too small" in obj.reason


def test_no_points_in_box_is_an_error():
    with pytest.raises(GeometryError, match="band-pass"):
        detect(np.array([[5.0, 5.0, 5.0]] * 10), "paper-3f")


def test_synthetic_sample_every_object_grasped_by_a_parallel_gripper():
    scene = load_scene(SAMPLES / "synthetic_tabletop")
    truth = json.loads((SAMPLES / "synthetic_tabletop" / "truth.json").read_text())
    result = detect(scene, "robotiq-2f-85")
    assert len(result.objects) == len(truth["objects"])
    for obj in result.objects:  # each object is grasped or does not fit the 85 mm opening
        assert obj.grasps or "exceeds the gripper's max opening" in obj.reason
    normal = np.array(result.plane["coefficients"][:3])
    assert abs(normal @ np.array(truth["table"]["plane"][:3])) > 0.999


def test_an_object_lower_than_the_fingertips_need_is_reported_too_low(rng):
    points, labels = tabletop_scene(rng, objects=("tile", "box"))
    result = detect(points, load_gripper("paper-3f"), seed=0)  # 25 mm tips: centres 14.5 mm up, 4.5 mm below the rim
    by_truth = {int(np.bincount(labels[o.indices]).argmax()): o for o in result.objects}
    tile = by_truth[1]
    assert tile.status == "no_grasp" and "too low for the fingertips" in tile.reason, tile.reason
    assert by_truth[2].status == "ok"


@pytest.mark.parametrize("gripper_name", ["robotiq-2f-85", "paper-3f"])
def test_fingertip_strokes_start_above_the_table(scene_and_labels, gripper_name):
    from geograspevo.collision import CLOSING_STROKE_M, TABLE_CLEARANCE_M
    from geograspevo.plane import signed_distance

    points, _ = scene_and_labels
    gripper = load_gripper(gripper_name)
    result = detect(points, gripper, seed=0)
    r = 0.5 * gripper.tip_size_m
    n_checked = 0
    for obj in result.objects:
        for g in obj.grasps:
            pos = np.array([c.position for c in g.contacts])
            line = pos[1:].mean(axis=0) - pos[0]  # the hand closes along this line (as the lift test does)
            line /= np.linalg.norm(line)
            starts = np.vstack([pos[:1] - (CLOSING_STROKE_M + r) * line, pos[1:] + (CLOSING_STROKE_M + r) * line])
            heights = signed_distance(starts, result.plane_model.coefficients)
            assert heights.min() >= r + TABLE_CLEARANCE_M - 1e-9
            n_checked += 1
    assert n_checked > 0


def test_object_cut_by_the_image_border_gets_no_fingertip_outside_the_image():
    """A frame cropped so that an object runs out of the image: none of its strokes may start outside it."""
    from geograspevo.collision import outside_view
    from geograspevo.io import scene_from_depth
    from geograspevo.pipeline import _stroke_starts

    folder = SAMPLES / "synthetic_tabletop"
    full = load_scene(folder / "depth.png", intrinsics=folder / "intrinsics.json")
    k = full.intrinsics
    depth = np.zeros((k.height, k.width))
    depth.reshape(-1)[full.pixels] = full.points[:, 2]
    gripper = load_gripper("paper-3f")
    checked = 0
    for cut in (150, 300, 330):  # columns removed on the left
        cropped = np.ascontiguousarray(depth[:, cut:])
        intr = dataclasses.replace(k, width=cropped.shape[1], cx=k.cx - cut)
        scene = scene_from_depth(cropped, intr)
        result = detect(scene, gripper, seed=0)
        for obj in result.objects:
            if not outside_view(scene.points[obj.cluster_indices], intr).any():
                continue  # wholly in view: its strokes may start outside the image
            for g in obj.grasps:
                pos = np.array([[c.position for c in g.contacts]])
                assert not outside_view(_stroke_starts(pos, 0.5 * gripper.tip_size_m)[0], intr).any()
                checked += 1
    assert checked > 0


@pytest.mark.parametrize("gripper_name, cut", [("paper-3f", 115), ("paper-3f", 118), ("allegro", 120)])
def test_object_wholly_in_view_near_the_image_border_keeps_its_grasps(gripper_name, cut):
    """The image cropped 5 to 10 pixels from an object (it stays wholly in view): the object keeps
    the best grasp it has in the full frame, although that grasp's fingertip strokes start
    outside the cropped image. Space outside the image is refused only to an object cut by the
    border, which may go on there; before, these crops lost that grasp (94 to 99 mm away)."""
    from geograspevo.collision import outside_view
    from geograspevo.io import scene_from_depth
    from geograspevo.pipeline import _stroke_starts

    folder = SAMPLES / "synthetic_tabletop"
    full = load_scene(folder / "depth.png", intrinsics=folder / "intrinsics.json")
    k = full.intrinsics
    gripper = load_gripper(gripper_name)
    reference = min(detect(full, gripper, seed=0).objects, key=lambda o: o.centroid[0])  # the leftmost object
    depth = np.zeros((k.height, k.width))
    depth.reshape(-1)[full.pixels] = full.points[:, 2]
    intr = dataclasses.replace(k, width=k.width - cut, cx=k.cx - cut)
    scene = scene_from_depth(np.ascontiguousarray(depth[:, cut:]), intr)
    obj = min(detect(scene, gripper, seed=0).objects, key=lambda o: o.centroid[0])
    np.testing.assert_allclose(obj.centroid, reference.centroid, atol=1e-4)
    assert not outside_view(scene.points[obj.cluster_indices], intr).any()  # wholly in view
    best = np.array([c.position for c in obj.grasps[0].contacts])
    np.testing.assert_allclose(best, [c.position for c in reference.grasps[0].contacts], atol=1e-4)
    starts = _stroke_starts(best[None], 0.5 * gripper.tip_size_m)[0]
    assert outside_view(starts, intr).any()  # the case the rule no longer refuses


@pytest.mark.parametrize("gripper_name, side, cut", [("paper-3f", "left", 150), ("robotiq-2f-85", "top", 150), ("allegro", "left", 150)])
def test_object_cut_by_the_image_border_is_grasped_across_its_primary_frame_or_a_round_section(gripper_name, side, cut):
    """An object cut by the image border is closed only across its primary frame, across a
    round section, or across a face of a standing box the border clips (``cut_box_faces``): its
    other frames close along it, towards the cut, where its extent is unknown. Without the rule
    each of these crops gives a cut object a grasp across a section that is not round."""
    from geograspevo.collision import outside_view
    from geograspevo.features import cut_box_faces, section_diameter
    from geograspevo.io import scene_from_depth

    folder = SAMPLES / "synthetic_tabletop"
    full = load_scene(folder / "depth.png", intrinsics=folder / "intrinsics.json")
    k = full.intrinsics
    depth = np.zeros((k.height, k.width))
    depth.reshape(-1)[full.pixels] = full.points[:, 2]
    if side == "left":
        cropped, intr = depth[:, cut:], dataclasses.replace(k, width=k.width - cut, cx=k.cx - cut)
    else:
        cropped, intr = depth[cut:, :], dataclasses.replace(k, height=k.height - cut, cy=k.cy - cut)
    scene = scene_from_depth(np.ascontiguousarray(cropped), intr)
    result = detect(scene, load_gripper(gripper_name), seed=0)
    n_cut = 0
    for obj in result.objects:
        if not outside_view(scene.points[obj.cluster_indices], intr).any():
            continue
        n_cut += 1
        if any(g.hypothesis != "primary" for g in obj.grasps):  # the grasps come from one frame
            feats, frame = obj.debug.features, obj.debug.frame
            across_box = any(abs(float(frame.closing @ f)) > 0.9998 for f in cut_box_faces(feats)) and feats.upright
            assert across_box or section_diameter(feats, frame) is not None, (obj.id, [g.hypothesis for g in obj.grasps])
        if not obj.grasps and "exceeds" not in obj.reason and "too " not in obj.reason:
            assert "cut by the image border" in obj.reason, obj.reason
    assert n_cut > 0


def _top_view_lying_cylinder(rng, radius=0.035, length=0.16, table_z=0.7):
    """Camera-frame points of a table 0.7 m below a camera looking straight down (up = -z) and
    a cylinder lying on it along x: its upper half, as the camera sees it."""
    g = np.arange(-0.25, 0.25, 0.004)
    tx, ty = np.meshgrid(g, g)
    table = np.c_[tx.ravel(), ty.ravel(), np.full(tx.size, table_z)]
    table = table[~((np.abs(table[:, 0]) <= length / 2) & (np.abs(table[:, 1]) <= radius))]  # under the can: hidden
    t, x = np.meshgrid(np.linspace(0.0, np.pi, 60), np.arange(-length / 2, length / 2, 0.002))
    can = np.c_[x.ravel(), radius * np.cos(t.ravel()), table_z - radius - radius * np.sin(t.ravel())]
    pts = np.vstack([table, can])
    return pts + rng.normal(scale=0.0003, size=pts.shape), can.shape[0]


def test_thumb_leaves_the_grasping_plane_only_when_no_tuple_is_feasible_there(tmp_path, rng):
    # One finger 9.7 to 10 cm along the axis from the thumb: on the 16 cm lying cylinder (7 cm
    # wide, so Gr = 0.7 w / 2 = 2.45 cm) no thumb within 1 cm of the middle has a finger on the
    # object, but one 1.7 to 2.45 cm off it has.
    yaml_text = (
        "name: offset-2f\ndescription: test\nsource: test\ntip_size_mm: 20\nmax_opening_m: 0.15\n"
        "thumb:\n  name: thumb\nfingers:\n  - name: far\n    aperture_m: [0.097, 0.10]\n"
    )
    (tmp_path / "offset.yaml").write_text(yaml_text)
    gripper = load_gripper(tmp_path / "offset.yaml")
    pts, _ = _top_view_lying_cylinder(rng)
    result = detect(pts, gripper, seed=0)
    (obj,) = result.objects
    assert obj.status == "ok", obj.reason
    thumb, finger = (np.array(c.position) for c in obj.grasps[0].contacts)
    assert abs(thumb[0]) > 0.01  # outside the band around the middle (x = 0): the fallback found it
    assert 0.097 - 0.006 <= abs(finger[0] - thumb[0]) <= 0.10 + 0.006
    assert ObjectParams().thumb_band_m == 0.01  # the default searches the band first


def test_curved_object_whose_centroid_lies_outside_its_middle_section_is_grasped(rng):
    # A half-ring tube (a banana-like arc: tube radius 1.8 cm, arc radius 10 cm) lying on the
    # table, seen from above. Its centroid lies 6.4 cm from the arc's centre, inside the bend,
    # beyond both extremes of the middle section (8.2 to 11.8 cm): sides split at the centroid
    # would put both initial points on one side.
    table_z, r_tube, r_arc = 0.7, 0.018, 0.10
    g = np.arange(-0.25, 0.25, 0.004)
    tx, ty = np.meshgrid(g, g)
    table = np.c_[tx.ravel(), ty.ravel(), np.full(tx.size, table_z)]
    rad = np.hypot(table[:, 0], table[:, 1] + 0.05)
    table = table[~((np.abs(rad - r_arc) <= r_tube) & (table[:, 1] + 0.05 >= 0))]  # under the tube: hidden
    phi, t = np.meshgrid(np.linspace(0.0, np.pi, 240), np.linspace(0.0, np.pi, 40))
    ring = r_arc + r_tube * np.cos(t.ravel())
    tube = np.c_[ring * np.cos(phi.ravel()), ring * np.sin(phi.ravel()) - 0.05, table_z - r_tube - r_tube * np.sin(t.ravel())]
    pts = np.vstack([table, tube]) + rng.normal(scale=0.0003, size=(table.shape[0] + tube.shape[0], 3))
    result = detect(pts, "robotiq-2f-85", seed=0)
    (obj,) = result.objects
    assert obj.status == "ok", obj.reason
    thumb, finger = (np.array(c.position) for c in obj.grasps[0].contacts)
    assert np.linalg.norm(thumb - finger) <= 2 * r_tube + 0.01  # across the tube, not across the bend


def test_best_thumb_stays_within_the_band_when_a_tuple_is_feasible_there(rng):
    # On the 16 cm lying cylinder the paper's Gr ball (2.45 cm here) reaches well along the axis;
    # with a tuple feasible near the middle, the best grasp's thumb is within 1 cm of it, and the
    # grasps stay ordered by score.
    pts, _ = _top_view_lying_cylinder(rng)
    for name in ("paper-3f", "robotiq-2f-85", "allegro"):
        result = detect(pts, name, seed=0)
        (obj,) = result.objects
        assert obj.status == "ok", obj.reason
        thumb = np.array(obj.grasps[0].contacts[0].position)
        assert abs(thumb[0]) <= ObjectParams().thumb_band_m + 0.002, name  # the middle is x = 0
        scores = [g.score for g in obj.grasps]
        assert scores == sorted(scores, reverse=True)
    wide = detect(pts, "paper-3f", seed=0, params=DetectParams(object=ObjectParams(thumb_band_m=np.inf)))
    assert max(abs(g.contacts[0].position[0]) for g in wide.objects[0].grasps) > 0.01  # without the band it strays


def test_a_table_on_a_visible_floor_is_the_support(rng):
    """Rendered: a 60 x 40 cm table, its top 40 cm above a floor that fills most of the view, a
    can and a box on it. The floor is the dominant plane; the table top must be the support."""
    from test_cluster import _box, _can, _view

    table = [_box(-0.3, 0.3, -0.2, 0.2, 0.36, 0.40)] + [
        _box(x - 0.02, x + 0.02, y - 0.02, y + 0.02, 0.0, 0.36) for x in (-0.27, 0.27) for y in (-0.17, 0.17)
    ]
    objects = [_can(-0.1, 0.0, 0.035, 0.40, 0.52), _box(0.05, 0.12, -0.05, 0.05, 0.40, 0.55)]
    points, _, floor = _view([_box(-1.5, 1.5, -1.5, 1.5, -0.02, 0.0)] + table + objects, rng, azimuth_deg=-90, elevation_deg=55, distance=1.4)
    result = detect(points, "paper-3f", seed=0)
    a, b, c, d = result.plane["coefficients"]
    assert np.dot([a, b, c], floor[:3]) > np.cos(np.radians(2))
    assert abs((floor[3] - d) - 0.40) < 0.01  # the table top, 40 cm above the floor
    assert any("table on a visible floor" in w for w in result.warnings)
    assert len(result.objects) == 2 and all(o.grasps for o in result.objects)
    # without the raised support the floor is the plane and the table an object, too large
    plain = detect(points, "paper-3f", seed=0, params=DetectParams(plane=PlaneParams(support_area=1e9)))
    assert abs(plain.plane["coefficients"][3] - floor[3]) < 0.01
    assert "too large" in plain.objects[0].reason and plain.objects[0].n_points > 5 * result.objects[0].n_points


def test_a_small_object_on_the_floor_beside_the_table_does_not_veto_its_support(rng):
    """The table of the test above, and a 4 cm cube on the floor outside its footprint (on UOC
    000005, a 179-point sliver at the floor's far edge): the table's legs, under its top, hold
    more points than the cube, so the table top is still the support and the can and the box on
    it are the objects; the cube, below the support, is ignored. A floor object larger than the
    legs keeps the floor the support."""
    from test_cluster import _box, _can, _view

    table = [_box(-0.3, 0.3, -0.2, 0.2, 0.36, 0.40)] + [
        _box(x - 0.02, x + 0.02, y - 0.02, y + 0.02, 0.0, 0.36) for x in (-0.27, 0.27) for y in (-0.17, 0.17)
    ]
    objects = [_can(-0.1, 0.0, 0.035, 0.40, 0.52), _box(0.05, 0.12, -0.05, 0.05, 0.40, 0.55)]
    floor = [_box(-1.5, 1.5, -1.5, 1.5, -0.02, 0.0)]
    cube, crate = _box(0.40, 0.44, -0.30, -0.26, 0.0, 0.04), _box(0.40, 0.70, -0.45, -0.15, 0.0, 0.30)
    for beside, support in ((cube, True), (crate, False)):
        points, _, _ = _view(floor + table + objects + [beside], rng, azimuth_deg=-90, elevation_deg=55, distance=1.4)
        result = detect(points, "paper-3f", seed=0)
        assert any("table on a visible floor" in w for w in result.warnings) == support
        if support:
            assert len(result.objects) == 2 and all(o.grasps for o in result.objects)


def test_a_large_raised_surface_beside_objects_is_not_the_support(rng):
    """The table is dominant and holds a can; behind it stands a wide low crate (too large to
    be an object, its top 0.4 m^2): the table stays the support."""
    from test_cluster import _box, _can, _view

    table = _box(-0.7, 0.7, -0.4, 0.8, -0.02, 0.0)
    cabinet = _box(-0.4, 0.4, 0.1, 0.6, 0.0, 0.12)
    can = _can(0.0, -0.15, 0.035, 0.0, 0.12)
    points, truth, top = _view([table, cabinet, can], rng, azimuth_deg=-90, elevation_deg=55, distance=0.9)
    result = detect(points, "paper-3f", seed=0)
    assert abs(result.plane["coefficients"][3] - top[3]) < 0.01
    assert not any("visible floor" in w for w in result.warnings)
    assert any(o.grasps and np.mean(truth[o.indices] == 2) > 0.9 for o in result.objects)


def test_a_round_object_wider_than_the_opening_gets_no_chord_grasp(rng):
    """A 9 cm can lying on the table and a parallel gripper opening 85 mm. The completed width
    exceeds the opening; the observed part alone (a chord) would fit, but the section is round
    and 9 cm across, so no grasp (features.section_diameter). A 7 cm can is grasped."""
    from test_cluster import _box, _lying_can, _view

    for radius, grasped in ((0.045, False), (0.035, True)):
        v, t = _lying_can(radius, 0.14)
        points, truth, _ = _view([_box(-0.5, 0.5, -0.5, 0.5, -0.02, 0.0), (v, t)], np.random.default_rng(0), azimuth_deg=-120, elevation_deg=60, distance=0.7)
        result = detect(points, "robotiq-2f-85", seed=0)
        (can,) = [o for o in result.objects if np.mean(truth[o.indices] == 1) > 0.9]
        assert bool(can.grasps) == grasped, (radius, can.reason)
        if not grasped:
            assert "exceeds the gripper's max opening" in can.reason


def test_a_lying_pen_is_too_low_but_a_box_as_low_is_grasped():
    """Both are about 2 cm high; robotiq-2f-85's 22 mm tips close with their centres 13 mm up.
    On the pen's round section that is above its widest line (the squeeze presses it into the
    table, docs/evaluation.md "fits"); on the box's vertical face any height below its top is."""
    from test_cluster import _box, _lying_can, _view

    # At 1.1 m the sensor's noise is larger than 5 % of the pen's radius: only the noise floor
    # of features.section_diameter (ROUND_RMS_FLOOR_M) sees its section as round.
    for mesh, grasped in ((_lying_can(0.009, 0.13), False), (_box(-0.06, 0.06, -0.03, 0.03, 0.0, 0.022), True)):
        points, truth, _ = _view([_box(-0.5, 0.5, -0.5, 0.5, -0.02, 0.0), mesh], np.random.default_rng(0), azimuth_deg=-90, elevation_deg=45, distance=1.1)
        result = detect(points, "robotiq-2f-85", seed=0)
        (obj,) = [o for o in result.objects if np.mean(truth[o.indices] == 1) > 0.9]
        assert bool(obj.grasps) == grasped, obj.reason
        if not grasped:
            assert "too low" in obj.reason and "round" in obj.reason


def _rim_case(heights, rim):
    """One grasp of contacts at ``heights`` above the table z = 0; ``rim`` ones face up."""
    pos = np.array([[0.01 * k, 0.0, h] for k, h in enumerate(heights)])
    nrm = np.where(np.asarray(rim)[:, None], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    return pos[None], nrm[None]


PLANE_Z0 = np.array([0.0, 0.0, 1.0, 0.0])
UP = np.array([0.0, 0.0, 1.0])


def test_a_rim_contact_moves_level_with_the_grasps_other_contacts():
    pos, nrm = _rim_case([0.05, 0.03, 0.032], [True, False, False])
    moved, drop = _off_the_rim(pos, nrm, UP, 0.0045, PLANE_Z0, 0.025)
    np.testing.assert_allclose(moved[0, :, 2], [0.031, 0.03, 0.032])
    np.testing.assert_allclose(drop[0], [0.019, 0.0, 0.0])
    np.testing.assert_allclose(moved[0, :, :2], pos[0, :, :2])  # straight down
    # a rim contact already lower than the others still leaves the rim by the minimum drop
    pos, nrm = _rim_case([0.03, 0.05], [True, False])
    np.testing.assert_allclose(_off_the_rim(pos, nrm, UP, 0.0045, PLANE_Z0, 0.025)[1][0], [0.0045, 0.0])


def test_rim_contacts_alone_move_a_tip_down_at_most_half_way_and_never_into_the_table():
    tip = 0.025
    floor = 0.5 * tip + TABLE_CLEARANCE_M + RIM_FLOOR_MARGIN_M
    for h, expected in ((0.20, 0.175), (0.04, 0.02), (0.025, floor), (0.018, 0.018 - 0.0045)):
        pos, nrm = _rim_case([h, h], [True, True])
        moved, _ = _off_the_rim(pos, nrm, UP, 0.0045, PLANE_Z0, tip)
        np.testing.assert_allclose(moved[0, :, 2], expected)
    # without a table plane: the fixed drop
    pos, nrm = _rim_case([0.05, 0.03], [True, False])
    np.testing.assert_allclose(_off_the_rim(pos, nrm, UP, 0.0045)[0][0, :, 2], [0.0455, 0.03])


@pytest.mark.parametrize("gripper_name", ["paper-3f", "robotiq-2f-85", "shadow"])
def test_contacts_moved_off_a_rim_are_reported_as_unseen(gripper_name):
    # The synthetic sample's box is seen from above: its grasps' contacts start on the top
    # face's rim and move down its unseen sides, further than the 5 mm an observed contact may be
    # from an observed point, so they must say observed: false.
    scene = load_scene(SAMPLES / "synthetic_tabletop")
    gripper = load_gripper(gripper_name)
    result = detect(scene, gripper, seed=0)
    _check_grasp_geometry(result, scene.points, gripper)
    moved = [c for o in result.objects for g in o.grasps for c in g.contacts if not c.observed]
    assert moved, "the sample has rim contacts moved down its unseen sides"


def test_a_contact_tilted_up_above_the_side_contacts_moves_level_with_them():
    # the thumb's normal faces 20 degrees up and it sits 15 mm above the two side contacts:
    # it is on an upper edge, and moves down to their mean height, without the rim's minimum
    pos = np.array([[0.0, 0.0, 0.045], [0.08, -0.02, 0.03], [0.08, 0.02, 0.03]])[None]
    tilt = np.radians(20.0)
    nrm = np.array([[-np.cos(tilt), 0.0, np.sin(tilt)], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])[None]
    moved, drop = _off_the_rim(pos, nrm, UP, 0.0045, PLANE_Z0, 0.025)
    np.testing.assert_allclose(moved[0, :, 2], [0.03, 0.03, 0.03])
    # 2 mm above them it stays; so does a contact tilted only 10 degrees up
    pos2 = pos.copy()
    pos2[0, 0, 2] = 0.032
    np.testing.assert_allclose(_off_the_rim(pos2, nrm, UP, 0.0045, PLANE_Z0, 0.025)[1], 0.0)
    shallow = nrm.copy()
    shallow[0, 0] = [-np.cos(np.radians(10.0)), 0.0, np.sin(np.radians(10.0))]
    np.testing.assert_allclose(_off_the_rim(pos, shallow, UP, 0.0045, PLANE_Z0, 0.025)[1], 0.0)


def test_fingers_spread_one_above_the_other_keep_their_heights():
    # a standing object: the spread axis is vertical, the top finger's rim contact is high by
    # design, so it only leaves the rim by the fixed drop
    pos, nrm = _rim_case([0.086, 0.047, 0.018], [True, False, False])
    moved, drop = _off_the_rim(pos, nrm, UP, 0.0045, PLANE_Z0, 0.025, level=False)
    np.testing.assert_allclose(drop[0], [0.0045, 0.0, 0.0])
    np.testing.assert_allclose(_off_the_rim(pos, nrm, UP, 0.0045, PLANE_Z0, 0.025)[0][0, 0, 2], 0.0325)


def test_a_rim_and_an_upper_edge_without_side_contacts_both_move_a_tip_down():
    # a box seen from above: the jaw on the top face's rim, the thumb on the far edge's seam
    # (normal 20 degrees up); neither side is seen, so both go a tip down, level
    tilt = np.radians(20.0)
    pos = np.array([[0.0, 0.0, 0.05], [0.08, 0.0, 0.049]])[None]
    nrm = np.array([[-np.cos(tilt), 0.0, np.sin(tilt)], [0.0, 0.0, 1.0]])[None]
    moved, _ = _off_the_rim(pos, nrm, UP, 0.0045, PLANE_Z0, 0.022)
    np.testing.assert_allclose(moved[0, :, 2], [0.028, 0.027])
    # two upper-edge contacts and no rim (the top of a low round section) stay where they are
    both = nrm.copy()
    both[0, 1] = [np.cos(tilt), 0.0, np.sin(tilt)]
    np.testing.assert_allclose(_off_the_rim(pos, both, UP, 0.0045, PLANE_Z0, 0.022)[1], 0.0)


def _solid_of_revolution(profile, n=64):
    """Closed triangle mesh swept about the z axis by ``(r, z)`` profile points, bottom to top."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rings = [np.c_[r * np.cos(a), r * np.sin(a), np.full(n, z)] for r, z in profile]
    v = np.concatenate(rings + [np.array([[0.0, 0.0, profile[0][1]], [0.0, 0.0, profile[-1][1]]])])
    t = []
    for s in range(len(profile) - 1):
        for k in range(n):
            p, q = s * n + k, s * n + (k + 1) % n
            t += [[p, q, p + n], [q, q + n, p + n]]
    bottom, top, last = len(profile) * n, len(profile) * n + 1, (len(profile) - 1) * n
    t += [[bottom, (k + 1) % n, k] for k in range(n)] + [[top, last + k, last + (k + 1) % n] for k in range(n)]
    return v, np.array(t)


@pytest.mark.parametrize("gripper_name, elevation", [("allegro", 75), ("shadow", 35)])
def test_a_dome_whose_sides_face_up_too_steeply_gets_no_grasp(gripper_name, elevation):
    """An upside-down bowl (a frustum 150 mm wide at the table, 70 mm at its top, 55 mm high: its
    sides face up by 36 degrees, more than the 26.6-degree friction angle at mu = 0.5) cannot be
    lifted by a level squeeze. Before the slope check these views gave it a grasp. A can of the
    same height in the same views keeps its grasps, none dropped by the check."""
    dome = rendered_view(_solid_of_revolution([(0.075, 0.0), (0.035, 0.055)]), elevation)
    gripper = load_gripper(gripper_name)
    (obj,) = detect(dome, gripper, seed=0).objects
    assert obj.status == "no_grasp" and obj.rejected["slope"] > 0, (obj.status, obj.reason, obj.rejected)
    assert "face up or down by more than 32 degrees" in obj.reason, obj.reason
    can = rendered_view(_solid_of_revolution([(0.05, 0.0), (0.05, 0.055)]), elevation)
    (obj,) = detect(can, gripper, seed=0).objects
    assert obj.status == "ok" and obj.rejected["slope"] == 0


def test_squeeze_holds_when_one_side_contact_is_not_too_steep():
    """A level squeeze can lift when one side contact faces up by at most the friction angle plus
    5 degrees (31.6 degrees at mu = 0.5); rim contacts (up by more than 60 degrees) and contacts
    moved down the side are left out of the test, and a grasp with no other contact is kept."""
    from geograspevo.pipeline import _squeeze_holds

    up = np.array([0.0, 0.0, 1.0])

    def normal(tilt_deg, azimuth_deg=0.0):
        t, a = np.radians(tilt_deg), np.radians(azimuth_deg)
        return [np.cos(t) * np.cos(a), np.cos(t) * np.sin(a), np.sin(t)]

    normals = np.array([
        [normal(40, 180), normal(40, 0), normal(40, 10)],  # every side contact too steep (limit 31.6 at mu 0.5)
        [normal(40, 180), normal(20, 0), normal(40, 10)],  # one contact can push up
        [normal(80, 180), normal(85, 0), normal(70, 10)],  # rim contacts only: their side is unknown
        [normal(40, 180), normal(40, 0), normal(40, 10)],  # as the first, but one contact was moved down
        [normal(40, 180), normal(20, 0), normal(40, 10)],  # as the second, but its shallow contact was moved down
        [normal(40, 180), normal(40, 0), normal(40, 10)],  # every contact moved down: nothing to judge
    ])
    moved = np.zeros((6, 3), dtype=bool)
    moved[3, 1] = moved[4, 1] = True
    moved[5] = True
    np.testing.assert_array_equal(_squeeze_holds(normals, moved, up, 0.5), [False, True, True, False, False, True])
    np.testing.assert_array_equal(_squeeze_holds(normals, moved, up, 1.0), [True] * 6)  # 50 degrees allowed
    # facing down as steeply (a flared bowl's outside, upright) holds no more: the squeeze lifts it out
    down = normals.copy()
    down[:, :, 2] *= -1.0
    side_only = np.zeros((6, 3), dtype=bool)
    np.testing.assert_array_equal(_squeeze_holds(down[:2], side_only[:2], up, 0.5), [False, True])
    np.testing.assert_array_equal(_squeeze_holds(down[:2], side_only[:2], up, 1.0), [True, True])


def test_lying_potted_meat_can_fits_a_parallel_gripper_across_its_narrowest_width(shared_data):
    """A synthetic view (seed 4, scene 7) of the YCB potted meat can lying on a broad face, 84 mm
    across its narrowest: its rounded footprint fits no rectangle, the PCA axis lies 30 degrees
    off, and both frames across and along it measure 88 to 94 mm, over robotiq-2f-85's 85 mm
    opening. The footprint's narrowest width, tried last, fits; before it the can had no grasp."""
    from geograspevo import evaluate as ev, synth

    meshes = synth.load_meshes(shared_data / "meshes")
    scene_index = 7
    for i, syn in enumerate(synth.make_scenes(meshes, scene_index + 1, 4, synth.SceneParams())):
        if i == scene_index:
            break
    scene = ev._scene_from_depth(syn, scene_index)
    labels = syn.labels.reshape(-1)[scene.pixels]
    gripper = load_gripper("robotiq-2f-85")
    result = detect(scene, gripper, seed=4)
    k = next(k for k, placed in enumerate(syn.objects, 1) if placed.name == "ycb_010_potted_meat_can")
    j, iou = ev._match(labels, result, len(syn.objects))[k]
    obj = result.objects[j]
    assert iou > 0.9 and obj.status == "ok", obj.reason
    assert obj.grasps[0].width_m <= gripper.max_opening_m


def _round_bowl():
    from benchmarks.shapes import round_bowl

    return round_bowl()


@pytest.mark.parametrize("gripper_name, elevation", [("barrett-bh8", 75), ("barrett-bh8", 55), ("onrobot-rg6", 75)])
def test_an_upright_bowl_seen_from_above_is_squeezed_across_its_rim(gripper_name, elevation):
    """From above, an upright bowl shows its inside: the extremes of its outline lie on the rim,
    and their normals, estimated over the inner wall, face inwards, towards the other side. Its
    outer wall, unseen, is parallel to the inner one just below the rim, so those normals are
    turned outwards (docs/algorithm.md section 4a, item 9); before that the
    fingers had no candidate ("object too small for this gripper") in these views."""
    bowl = rendered_view(_round_bowl(), elevation)
    gripper = load_gripper(gripper_name)
    (obj,) = detect(bowl, gripper, seed=0).objects
    assert obj.status == "ok", obj.reason
    c = np.array([x.position for x in obj.grasps[0].contacts])
    n = np.array([x.normal for x in obj.grasps[0].contacts])
    closing = c[1:].mean(axis=0) - c[0]
    assert 0.14 <= np.linalg.norm(closing) <= 0.17  # across the 160 mm rim
    closing /= np.linalg.norm(closing)
    assert n[0] @ closing < -0.5 and all(v @ closing > 0.5 for v in n[1:])  # every normal faces out, away from the others


def test_a_completed_frame_without_a_grasp_is_tried_on_its_observed_points(monkeypatch):
    """A frame whose completion misplaced the unseen side (here: its far initial point 6 cm beyond
    the far face and no outline point on that side, so that no tip has a candidate there) has no
    grasp; its observed version (no completion) is searched next, before any other frame, and
    gives the grasp."""
    from test_cluster import _box, _view

    import geograspevo.pipeline as pipeline_module
    from geograspevo.features import iter_grasp_frames

    points, truth, _ = _view([_box(-0.5, 0.5, -0.5, 0.5, -0.02, 0.0), _box(-0.03, 0.03, -0.08, 0.08, 0.0, 0.07)], np.random.default_rng(0), azimuth_deg=30, elevation_deg=60, distance=0.7)

    def misplaced(features, params, cut=False):
        frame = next(iter(iter_grasp_frames(features, params, cut)))
        initial = frame.initial.copy()
        initial[1] = initial[1] + 0.06 * frame.closing  # the "completed" far point, beyond the far face
        sides = np.zeros_like(frame.outline_side)  # every outline point on side A
        yield dataclasses.replace(frame, initial=initial, outline_side=sides, initial_predicted=(False, True))

    monkeypatch.setattr(pipeline_module, "iter_grasp_frames", misplaced)
    (box,) = [o for o in detect(points, "robotiq-2f-85", seed=0).objects if np.mean(truth[o.indices] == 1) > 0.9]
    assert box.status == "ok" and box.grasps[0].hypothesis == "primary", box.reason
    monkeypatch.setattr(pipeline_module, "observed_frame", lambda *a, **k: None)
    (box,) = [o for o in detect(points, "robotiq-2f-85", seed=0).objects if np.mean(truth[o.indices] == 1) > 0.9]
    assert box.status == "no_grasp"


def test_a_frame_whose_plane_falls_where_the_object_narrows_is_tried_with_the_plane_moved(monkeypatch):
    """A lying screwdriver's grasping plane, at the middle of its extent, lies where its 30 mm
    handle meets its 7 mm shaft: a finger spread 35 to 45 mm towards the shaft finds nothing.
    With the plane moved onto the handle every contact is on it; without, no grasp."""
    from test_features import _screwdriver_view

    import geograspevo.pipeline as pipeline_module

    points, truth, (eye, table2cam) = _screwdriver_view()

    def tool():
        return [o for o in detect(points, "paper-3f", seed=0).objects if np.isin(truth[o.indices], [1, 2]).mean() > 0.9 and o.n_points > 1000]

    (obj,) = tool()
    assert obj.status == "ok", obj.reason
    xs = [float((np.asarray(c.position) @ table2cam + eye)[0]) for c in obj.grasps[0].contacts]
    assert all(-0.11 < x < 0.0 for x in xs), xs  # every contact on the handle
    monkeypatch.setattr(pipeline_module, "hand_position", lambda *a, **k: None)
    (obj,) = tool()
    assert obj.status == "no_grasp" and "no candidate for finger" in obj.reason


@pytest.mark.parametrize("gripper_name", ["robotiq-2f-85", "paper-4f"])
def test_a_frame_wider_than_the_opening_at_its_plane_is_tried_on_the_part_that_fits(gripper_name, monkeypatch):
    """A lying cross (two 160 x 35 x 35 mm arms) has its axis along one arm; its grasping plane,
    through the middle, runs along the other arm, 160 mm across: wider than either hand opens.
    Moved along the axis onto the arm's outer half, the whole hand holds the arm across its
    35 mm: every contact on an arm's side face, beyond the other arm. Without the move, the
    hand closes diagonally over the inside corner between two arms."""
    import geograspevo.pipeline as pipeline_module

    scene, (eye, table2cam) = cross_view(60.0, 30.0, 0.6)
    c, s = np.cos(np.radians(30.0)), np.sin(np.radians(30.0))
    arms = np.array([[c, s], [-s, c]])  # table frame -> the arms' frame

    def grasp():
        (cross,) = detect(scene, gripper_name, seed=0).objects
        assert cross.status == "ok", cross.reason
        contacts = np.array([x.position for x in cross.grasps[0].contacts]) @ table2cam + eye
        return cross.grasps[0].hypothesis, np.abs(contacts[:, :2] @ arms.T)

    def one_arm(where):  # every contact on a side face of the same arm, 30 mm or more out along it
        on_face = (np.abs(where - 0.0175) < 0.004) & (where[:, ::-1] > 0.03)
        return bool(on_face.any(axis=1).all()) and len({int(np.argmax(row)) for row in on_face}) == 1

    hypothesis, where = grasp()
    assert hypothesis == "primary" and one_arm(where), where
    monkeypatch.setattr(pipeline_module, "hand_position", lambda *a, **k: None)  # no plane moved (nor any other)
    hypothesis, where = grasp()
    assert hypothesis != "primary" and not one_arm(where), where  # the faces of two arms, over their inside corner


@pytest.mark.parametrize("elevation,azimuth", [(60.0, 30.0), (45.0, 200.0), (70.0, 120.0)])
def test_fingers_spread_wider_than_an_arm_straddle_the_crossing_arm(elevation, azimuth, monkeypatch):
    """paper-3f spreads its fingers 35 to 45 mm either side of the thumb: along a cross's arm,
    62 mm of which stand free of the crossing arm, no plane holds the whole hand, and across or
    along the middle the cross is 160 mm, over the 150 mm opening. The fingers can straddle an
    arm, though: the thumb on its end, the fingers on the crossing arm's far face, either side
    of it, 98 mm across (features.straddle_frame). Without that, the hand closed diagonally
    over the inside corner between two arms, a tip on two faces at 45 degrees to its line."""
    import geograspevo.pipeline as pipeline_module

    scene, (eye, table2cam) = cross_view(elevation, azimuth, 0.6)
    c, s = np.cos(np.radians(30.0)), np.sin(np.radians(30.0))
    arms = np.array([[c, s], [-s, c]])  # table frame -> the arms' frame

    def straddles():
        (cross,) = detect(scene, "paper-3f", seed=0).objects
        assert cross.status == "ok", cross.reason
        where = np.array([x.position for x in cross.grasps[0].contacts]) @ table2cam + eye
        where = where[:, :2] @ arms.T
        k = int(np.argmax(np.abs(where[0])))  # the arm whose end the thumb is on
        thumb_on_end = abs(abs(where[0, k]) - 0.08) < 0.004 and abs(where[0, 1 - k]) < 0.0175
        across = where[1:, k] * np.sign(where[0, k])  # the fingers on the crossing arm's far face...
        beside = where[1:, 1 - k]  # ...clear of the thumb's arm, one either side of it
        fingers_on_face = bool(np.all(np.abs(across + 0.0175) < 0.004)) and bool(np.all(np.abs(beside) > 0.03)) and beside.min() < 0 < beside.max()
        return thumb_on_end and fingers_on_face, where

    ok, where = straddles()
    assert ok, where
    monkeypatch.setattr(pipeline_module, "straddle_frame", lambda *a, **k: None)
    ok, where = straddles()
    assert not ok, where


def test_a_ranked_grasps_whole_stroke_must_clear_the_object_itself():
    """Two contacts 6 cm apart on a slab's faces x = 0 and x = 0.06 (the hand closes along +x
    from the thumb). A plate of the same object 5.5 cm behind the thumb's contact stands in its
    stroke (40 mm plus a radius), beyond the candidates' two radii: the grasp is refused;
    without it, kept."""
    from types import SimpleNamespace

    from scipy.spatial import cKDTree

    from geograspevo.collision import own_clear
    from geograspevo.pipeline import _strokes_own_clear

    s = np.arange(-0.03, 0.03 + 1e-9, 0.001)
    a, b = np.meshgrid(s, s, indexing="ij")
    face = lambda x: np.c_[np.full(a.size, x), a.ravel(), b.ravel()]  # noqa: E731 (a plane x = const)
    positions = np.array([[[0.0, 0.0, 0.0], [0.06, 0.0, 0.0]]])
    r = 0.0125
    slab = SimpleNamespace(cloud=np.vstack([face(0.0), face(0.06)]), cache={})
    assert _strokes_own_clear(positions, slab, r).tolist() == [True]
    walled = SimpleNamespace(cloud=np.vstack([face(0.0), face(0.06), face(-0.055)]), cache={})
    assert _strokes_own_clear(positions, walled, r).tolist() == [False]
    thumb_centre = np.array([[-r, 0.0, 0.0]])
    assert own_clear(thumb_centre, np.array([-1.0, 0.0, 0.0]), r, walled.cloud, cKDTree(walled.cloud)).all()  # the candidates' check passes it
    # The stroke starts CLOSING_STROKE_M + r behind the contact (_stroke_starts), so its sphere reaches
    # 40 + 2 x 12.5 = 65 mm back: a wall 60 mm back is in its way, one 70 mm back is not.
    near = SimpleNamespace(cloud=np.vstack([face(0.0), face(0.06), face(-0.06)]), cache={})
    far = SimpleNamespace(cloud=np.vstack([face(0.0), face(0.06), face(-0.07)]), cache={})
    assert _strokes_own_clear(positions, near, r).tolist() == [False]
    assert _strokes_own_clear(positions, far, r).tolist() == [True]
    behind_finger = SimpleNamespace(cloud=np.vstack([face(0.0), face(0.06), face(0.115)]), cache={})  # 55 mm beyond the finger's face
    assert _strokes_own_clear(positions, behind_finger, r).tolist() == [False]
    # A wall seen only by its top edge (20 mm above the stroke, 9 mm beside it, x in [-0.06, -0.015]):
    # the thumb's stroke passes the edge; with the table (z = -0.03), the wall below the edge stops it.
    x = np.arange(-0.06, -0.015 + 1e-9, 0.001)
    edge = np.c_[x, np.full(x.size, 0.009), np.full(x.size, 0.02)]
    beside = SimpleNamespace(cloud=np.vstack([face(0.0), face(0.06), edge]), cache={})
    assert _strokes_own_clear(positions, beside, r).tolist() == [True]
    assert _strokes_own_clear(positions, beside, r, np.array([0.0, 0.0, 1.0, 0.03])).tolist() == [False]


def test_the_stroke_filter_drops_a_grasp_whose_stroke_meets_the_object_with_or_without_a_table():
    """_stroke_filter applies the whole-stroke check (and counts it as ``self``) whether or not
    a table plane is known."""
    from types import SimpleNamespace

    from geograspevo.params import DetectParams
    from geograspevo.pipeline import _stroke_filter
    from geograspevo.ranking import TupleScores

    s = np.arange(-0.03, 0.03 + 1e-9, 0.001)
    a, b = np.meshgrid(s, s, indexing="ij")
    face = lambda x: np.c_[np.full(a.size, x), a.ravel(), b.ravel()] + [0.0, 0.0, 0.5]  # noqa: E731 (x = const, 0.5 m above a table z = 0)
    points = np.array([[0.0, 0.0, 0.5], [0.06, 0.0, 0.5]])
    normals = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    ts = TupleScores(thumb=np.array([0]), fingers=np.array([[1]]), score=np.array([1.0]), terms=np.ones((1, 5)))
    gripper = load_gripper("robotiq-2f-85")
    up = np.array([0.0, 0.0, 1.0])
    for plane in (np.array([0.0, 0.0, 1.0, 0.0]), None):
        walled = SimpleNamespace(points=points, normals=normals, up=up, cloud=np.vstack([face(0.0), face(0.06), face(-0.05)]), cache={})
        rejected = {"table": 0, "self": 0, "occluded": 0, "slope": 0}
        kept, reason = _stroke_filter(ts, walled, gripper, DetectParams(), plane, None, rejected)
        assert kept is None and "pass through the object itself" in reason and rejected["self"] == 1, plane
        open_ = SimpleNamespace(points=points, normals=normals, up=up, cloud=np.vstack([face(0.0), face(0.06)]), cache={})
        kept, reason = _stroke_filter(ts, open_, gripper, DetectParams(), plane, None, dict.fromkeys(rejected, 0))
        assert kept is ts and reason == "", plane


@pytest.mark.parametrize("gripper_name", ["robotiq-2f-85", "barrett-bh8"])
def test_a_grasp_whose_strokes_sweep_a_neighbour_gives_way_to_one_that_does_not(monkeypatch, gripper_name):
    """A 60 x 75 mm box, 70 mm tall, is squeezed across its 60 mm (x) alone on the table. With a
    wall 25 mm beyond each of its x faces (inside a 40 mm stroke) the hand closes across its
    75 mm (y) instead; with walls on all four sides every stroke sweeps one, and the grasp is
    the one found without the sweep check (rather than none), the tuples passed over counted
    as ``others``."""
    from test_cluster import _box, _view

    import geograspevo.pipeline as pipeline_module

    eye, table2cam = table_camera(60, 30, 0.7)
    table, box = _box(-0.5, 0.5, -0.5, 0.5, -0.02, 0.0), _box(-0.03, 0.03, -0.0375, 0.0375, 0.0, 0.07)
    walls_x = [_box(0.055, 0.065, -0.05, 0.05, 0, 0.06), _box(-0.065, -0.055, -0.05, 0.05, 0, 0.06)]
    walls_y = [_box(-0.05, 0.05, 0.0625, 0.0725, 0, 0.06), _box(-0.05, 0.05, -0.0725, -0.0625, 0, 0.06)]

    def best(meshes):
        points, truth, _ = _view(meshes, np.random.default_rng(0), azimuth_deg=30, elevation_deg=60, distance=0.7)
        (obj,) = [o for o in detect(points, gripper_name, seed=0).objects if np.mean(truth[o.indices] == 1) > 0.9]
        assert obj.status == "ok", obj.reason
        c = np.array([g.position for g in obj.grasps[0].contacts]) @ table2cam + eye
        line = c[1:].mean(axis=0) - c[0]
        return obj, abs(line[0]) > abs(line[1])  # closing along x

    alone, along_x = best([table, box])
    assert along_x and alone.rejected["others"] == 0
    walled, along_x = best([table, box, *walls_x])
    assert not along_x and walled.rejected["others"] > 0
    assert all(g.collision_free for g in walled.grasps)
    boxed_in, _ = best([table, box, *walls_x, *walls_y])
    assert boxed_in.rejected["others"] > 0
    assert not any(g.collision_free for g in boxed_in.grasps)  # kept, but marked
    monkeypatch.setattr(pipeline_module, "_strokes_clear_of_others", lambda ts, *a, **k: np.ones(ts.thumb.size, dtype=bool))
    monkeypatch.setattr(pipeline_module, "_contacts_clear_of_others", lambda positions, *a, **k: np.ones(positions.shape[0], dtype=bool))
    unchecked, along_x = best([table, box, *walls_x])
    assert along_x  # without the check the walled grasp across x wins
    unchecked, _ = best([table, box, *walls_x, *walls_y])
    # the fallback is the search without the sweep: every grasp, in order, and every count
    assert [[c.position for c in g.contacts] for g in unchecked.grasps] == [[c.position for c in g.contacts] for g in boxed_in.grasps]
    assert {**boxed_in.rejected, "others": 0} == unchecked.rejected


def test_an_object_without_a_grasp_reports_why_its_fitting_frame_failed():
    """A frame too wide for the opening does not hide why the frame that fits failed; it is the
    reason only when every frame is too wide or too thin. A finger beyond the object comes first."""
    from geograspevo.pipeline import _no_grasp_reason

    wide = "secondary width 0.195 m exceeds the gripper's max opening 0.085 m"
    thin = "primary width 4.5 mm: the object is too thin to grasp"
    hit = "primary: every candidate's fingertip would hit the table"
    small = "no candidate for finger 'f1': its aperture [0.03, 0.04] m along the object's axis falls outside the object (extent 0.020 m on the fingers' side): object too small for this gripper"
    assert _no_grasp_reason([wide, hit]) == hit
    assert _no_grasp_reason([hit, wide]) == hit
    assert _no_grasp_reason([thin, wide]) == thin and _no_grasp_reason([wide, thin]) == wide
    assert _no_grasp_reason([wide, hit, small]) == small
    assert _no_grasp_reason([]) == "no grasp hypothesis"


def test_a_gap_on_the_far_side_is_not_reported_as_an_object_too_small():
    """A finger's aperture range holds no far-side point although the far side reaches beyond the
    range on both sides: a gap in the view, not an object too small; without the far side's
    points beyond the range, too small."""
    from types import SimpleNamespace

    from scipy.spatial import cKDTree

    from geograspevo.candidates import side_candidates
    from geograspevo.gripper import gripper_from_dict

    y = np.arange(-0.1, 0.1 + 1e-9, 0.002)
    z = np.arange(-0.004, 0.004 + 1e-9, 0.002)
    yy, zz = [a.ravel() for a in np.meshgrid(y, z)]
    near = np.c_[np.zeros(yy.size), yy, zz]  # the thumb's face x = 0
    spec = gripper_from_dict({
        "name": "gap-test", "description": "one finger 45 to 55 mm along the axis from the thumb", "tip_size_mm": 10,
        "max_opening_m": 0.1, "thumb": {"name": "thumb"}, "fingers": [{"name": "f", "aperture_m": [0.045, 0.055]}],
    })

    def reason(far_keep):
        far = np.c_[np.full(yy.size, 0.06), yy, zz][far_keep]
        pts = np.vstack([near, far])
        nrm = np.vstack([np.tile([-1.0, 0, 0], (near.shape[0], 1)), np.tile([1.0, 0, 0], (far.shape[0], 1))])
        feats = SimpleNamespace(points=pts, normals=nrm, centroid=np.array([0.03, 0.0, 0.0]), tree=cKDTree(pts), leaf=0.002)
        i0 = int(np.argmin(np.linalg.norm(pts - [0.0, 0, 0], axis=1)))
        i1 = int(np.argmin(np.linalg.norm(pts - [0.06, 0, 0], axis=1)))
        frame = SimpleNamespace(closing=np.array([1.0, 0, 0]), approach=np.array([0.0, 0, -1.0]), width=0.06,
                                initial=pts[[i0, i1]], initial_voxel=(i0, i1))
        return side_candidates(feats, frame, spec, 0).reason  # axis = approach x closing = -y: the finger at y = -0.05

    assert reason(np.ones(yy.size, bool)) == ""
    gap = reason(np.abs(yy + 0.05) > 0.025)
    assert "no observed point" in gap and "too small" not in gap, gap
    short = reason(yy > -0.02)
    assert "too small for this gripper" in short, short


def _with_mixed_pixels(depth: np.ndarray, min_jump: float = 0.03) -> np.ndarray:
    """Where a row or column of a depth image jumps by more than ``min_jump`` between two valid
    neighbours, the two pixels beyond the edge return depths at a third and two thirds of the
    jump, as a depth sensor's pixels that see both the edge and the background do."""
    out = depth.copy()
    for axis in (0, 1):
        d = np.moveaxis(depth, axis, 1)
        o = np.moveaxis(out, axis, 1)
        near, far = d[:, :-3], d[:, 3:]
        jump = (near > 0) & (far > 0) & (far - near > min_jump) & (d[:, 1:-2] > near + min_jump)
        rows, cols = np.nonzero(jump)
        o[rows, cols + 1] = near[rows, cols] + (far[rows, cols] - near[rows, cols]) / 3
        o[rows, cols + 2] = near[rows, cols] + 2 * (far[rows, cols] - near[rows, cols]) / 3
    return out


def _veiled_view(meshes, azimuth_deg=-90.0, elevation_deg=45.0, distance=0.7):
    """A rendered depth frame of meshes on a table, with mixed pixels at its depth edges; the
    scene and the mesh (0 the table, k the k-th mesh) of each of its points."""
    from geograspevo.io import Intrinsics, scene_from_depth
    from geograspevo.synth import render_depth

    intr = Intrinsics(width=640, height=480, fx=570.0, fy=570.0, cx=319.5, cy=239.5)
    eye, table2cam = table_camera(elevation_deg, azimuth_deg, distance)
    table = (np.array([[tx, ty, 0.0] for tx in (-0.4, 0.4) for ty in (-0.4, 0.4)]), np.array([[0, 1, 3], [0, 3, 2]]))
    depth, mesh, _ = render_depth([((v - eye) @ table2cam.T, t) for v, t in [table, *meshes]], intr)
    mixed = _with_mixed_pixels(depth)
    scene = scene_from_depth(mixed, intr)
    owner = mesh.reshape(-1)[scene.pixels].astype(np.int64)  # 0 the table, k the k-th mesh
    owner[(mixed != depth).reshape(-1)[scene.pixels]] = -1  # a mixed pixel is no mesh's
    return scene, owner


def _box_mesh(x0, x1, y0, y1, z0, z1):
    v = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], dtype=float)
    t = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, t


def _open_box_mesh(x0, x1, y0, y1, height, wall):
    """A rectangular dish without a rim face: four walls of thickness ``wall`` (inner and outer
    faces only, as a sensor misses a thin rim) and a bottom."""
    v, t = [], []
    for xa, xb, ya, yb in ((x0, x1, y0, y1), (x0 + wall, x1 - wall, y0 + wall, y1 - wall)):
        corners = [(xa, ya), (xb, ya), (xb, yb), (xa, yb)]
        base = len(v)
        v += [(x, y, z) for x, y in corners for z in (0.0 if base == 0 else wall, height)]
        for k in range(4):
            a, b = base + 2 * k, base + 2 * ((k + 1) % 4)
            t += [(a, b, b + 1), (a, b + 1, a + 1)]
    base = len(v)
    v += [(x0, y0, 0.0), (x1, y0, 0.0), (x1, y1, 0.0), (x0, y1, 0.0)]
    t += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    base = len(v)
    v += [(x0 + wall, y0 + wall, wall), (x1 - wall, y0 + wall, wall), (x1 - wall, y1 - wall, wall), (x0 + wall, y1 - wall, wall)]
    t += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return np.array(v, dtype=float), np.array(t)


def _mesh_shares(result, owner):
    """Per object, {mesh: share of its points} over its points that belong to a mesh."""
    shares = []
    for obj in result.objects:
        m = owner[obj.indices]
        m = m[m > 0]
        values, counts = np.unique(m, return_counts=True)
        shares.append(dict(zip(values.tolist(), (counts / counts.sum()).round(3).tolist())))
    return shares


def test_mixed_pixels_no_longer_join_an_object_to_a_taller_one_behind_it():
    """A small box 4 cm in front of a tall one: the veil of mixed pixels along the small box's
    outline bridges the gap, and without the filter the two are one cluster, too wide for a
    parallel gripper. The cluster without a grasp is clustered again without its mixed pixels:
    two objects, and the small box gets a grasp."""
    from geograspevo.params import VeilParams

    scene, owner = _veiled_view([_box_mesh(-0.04, 0.04, -0.03, 0.03, 0, 0.06), _box_mesh(-0.06, 0.06, 0.07, 0.13, 0, 0.16)])
    plain = detect(scene, "robotiq-2f-85", seed=0, params=DetectParams(veil=VeilParams(enabled=False)))
    assert [sorted(s) for s in _mesh_shares(plain, owner)] == [[1, 2]]  # one cluster of both...
    assert plain.objects[0].status == "no_grasp"  # ...wider than the opening
    result = detect(scene, "robotiq-2f-85", seed=0)
    shares = _mesh_shares(result, owner)
    assert len(shares) == 2 and all(max(s.values()) == 1.0 for s in shares)
    small = next(o for o, s in zip(result.objects, shares) if 1 in s)
    assert small.status == "ok"
    # Every point of the boxes is kept; of the mixed pixels, those near an edge go with it.
    own = [np.count_nonzero(owner[o.indices] > 0) for o in (*plain.objects, *result.objects)]
    assert sum(own[1:]) == own[0]
    assert 0 < sum(np.count_nonzero(owner[o.indices] < 0) for o in result.objects) < np.count_nonzero(owner[plain.objects[0].indices] < 0)
    # An object with a grasp is left as it is: the same boxes for paper-3f, whose hand spans both.
    spans = detect(scene, "paper-3f", seed=0)
    assert len(spans.objects) == 1 and spans.objects[0].status == "ok"


def test_pixels_off_the_grid_make_a_scene_unorganised():
    """A Scene built by hand whose pixel indices leave the image (negative, or past its last
    pixel) is treated as an unorganised cloud: no mixed-pixel test (which would wrap a negative
    index round the image), the same objects as without pixels."""
    import dataclasses

    scene, _ = _veiled_view([_box_mesh(-0.04, 0.04, -0.03, 0.03, 0, 0.06)])
    plain = detect(dataclasses.replace(scene, pixels=None), "paper-3f", seed=0)
    for bad in (-1, 640 * 480):
        pixels = scene.pixels.copy()
        pixels[0] = bad
        result = detect(dataclasses.replace(scene, pixels=pixels), "paper-3f", seed=0)
        assert "mixed_pixels" not in result.input
        assert [o.n_points for o in result.objects] == [o.n_points for o in plain.objects]
    assert "mixed_pixels" in detect(scene, "paper-3f", seed=0).input


def test_a_frame_whose_sensor_makes_mixed_pixels_is_clustered_without_them():
    """The two boxes of the test above, and two more boxes apart: with the mixed pixels along
    every depth edge, 760 of the frame's steps are bridged (at least 500, and 10 %: a sensor
    that makes them), and the frame is clustered without its mixed pixels. paper-3f, whose hand
    spans both boxes, got one object with a grasp of the welded pair; now each box is an object
    of its own with a grasp, the same pieces as the retry finds for robotiq-2f-85 above. The
    rendered frame without mixed pixels bridges almost none of its steps."""
    from geograspevo.filtering import mixed_pixel_steps
    from geograspevo.params import VeilParams

    boxes = [_box_mesh(-0.04, 0.04, -0.03, 0.03, 0, 0.06), _box_mesh(-0.06, 0.06, 0.07, 0.13, 0, 0.16)]
    apart = [_box_mesh(-0.25, -0.19, -0.03, 0.03, 0, 0.12), _box_mesh(0.19, 0.25, -0.03, 0.03, 0, 0.12)]
    scene, owner = _veiled_view(boxes + apart)
    bridged, steps = mixed_pixel_steps(scene.points, scene.pixels, 640, 480)
    assert bridged >= 500 and bridged >= 0.1 * (bridged + steps), (bridged, steps)
    welded = detect(scene, "paper-3f", seed=0, params=DetectParams(veil=VeilParams(sensor_min_bridged=bridged + 1)))
    assert sorted(map(sorted, _mesh_shares(welded, owner))) == [[1, 2], [3], [4]]
    pair = next(o for o, s in zip(welded.objects, _mesh_shares(welded, owner)) if len(s) == 2)
    assert pair.status == "ok"  # a grasp: the retry of clusters without one leaves it welded
    result = detect(scene, "paper-3f", seed=0)
    shares = _mesh_shares(result, owner)
    assert len(shares) == 4 and all(max(s.values()) == 1.0 for s in shares)
    assert all(o.status == "ok" for o, s in zip(result.objects, shares) if set(s) <= {1, 2})
    sizes = {next(iter(s)): o.n_points for o, s in zip(result.objects, shares)}
    single, _ = _veiled_view(boxes)
    few, _ = mixed_pixel_steps(single.points, single.pixels, 640, 480)
    assert few < 500  # the two boxes alone take the retry's path
    retried = detect(single, "robotiq-2f-85", seed=0)
    assert sorted(o.n_points for o in retried.objects) == sorted([sizes[1], sizes[2]])
    # Every point of the boxes is in one object, as on the old path; the objects share no point.
    def on_boxes(r):
        return sum(np.count_nonzero(owner[o.indices] > 0) for o in r.objects)

    assert on_boxes(result) == on_boxes(welded)
    together = np.concatenate([o.indices for o in result.objects])
    assert np.unique(together).size == together.size
    from geograspevo.io import Intrinsics, scene_from_depth
    from geograspevo.synth import render_depth

    intr = Intrinsics(width=640, height=480, fx=570.0, fy=570.0, cx=319.5, cy=239.5)
    eye, table2cam = table_camera(45.0, -90.0, 0.7)
    table = (np.array([[tx, ty, 0.0] for tx in (-0.4, 0.4) for ty in (-0.4, 0.4)]), np.array([[0, 1, 3], [0, 3, 2]]))
    depth, _, _ = render_depth([((v - eye) @ table2cam.T, t) for v, t in [table, *boxes, *apart]], intr)
    clean = scene_from_depth(depth, intr)
    bridged, steps = mixed_pixel_steps(clean.points, clean.pixels, 640, 480)
    assert bridged < 0.05 * steps, (bridged, steps)


def test_sort_by_closure_puts_grasps_in_planned_force_closure_first_from_a_wider_pool():
    """``sort_by="closure"`` orders an object's grasps by planned force closure, then score, over
    a pool four times ``top_k`` wide: on the mug sample robotiq-2f-85's fifth grasp by score is not
    in force closure, and the closure order replaces it by one of the wider pool that is."""
    scene = load_scene(SAMPLES / "table_mug")
    by_score = detect(scene, "robotiq-2f-85", seed=0, params=DetectParams(top_k=5))
    by_closure = detect(scene, "robotiq-2f-85", seed=0, params=DetectParams(top_k=5, sort_by="closure"))
    closed = [[g.quality.force_closure for g in o.grasps] for o in by_score.objects]
    assert any(False in c for c in closed), closed  # the case this test needs
    for o_score, o_closure in zip(by_score.objects, by_closure.objects):
        fc = [g.quality.force_closure for g in o_closure.grasps]
        assert fc == sorted(fc, reverse=True)  # every grasp in force closure before any other
        for group in (True, False):
            scores = [g.score for g in o_closure.grasps if g.quality.force_closure == group]
            assert scores == sorted(scores, reverse=True)
        assert sum(fc) > sum(g.quality.force_closure for g in o_score.grasps)
    assert by_closure.to_dict()["params"]["sort_by"] == "closure"


def test_a_standing_box_cut_by_the_image_border_is_grasped_across_its_faces():
    """A standing 40 x 70 x 100 mm box turned 30 degrees, rendered from 60 degrees up, and its
    depth image cropped through it (the border cuts a corner off): the detect pipeline finds it
    cut; every stroke across the line of sight starts outside the image, and without the face
    closings (``features.cut_box_faces``) the box got no grasp. It is closed across a face."""
    from conftest import table_camera
    from benchmarks.shapes import box
    from geograspevo.collision import outside_view
    from geograspevo.io import Intrinsics, scene_from_depth
    from geograspevo.synth import render_depth

    v, t = box(0.04, 0.07, 0.1)
    c, s = np.cos(np.radians(30.0)), np.sin(np.radians(30.0))
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    intr = Intrinsics(width=640, height=480, fx=570.0, fy=570.0, cx=319.5, cy=239.5)
    eye, table2cam = table_camera(60.0, 10.0, 0.6)
    table = (np.array([[tx, ty, 0.0] for tx in (-0.4, 0.4) for ty in (-0.4, 0.4)]), np.array([[0, 1, 3], [0, 3, 2]]))
    depth, _, _ = render_depth([((m - eye) @ table2cam.T, tri) for m, tri in ((v @ turn.T, t), table)], intr)
    depth = np.where(depth > 0, depth + np.random.default_rng(0).normal(scale=0.0005, size=depth.shape) * depth**2, 0.0)
    cut = 295  # the box spans columns 278 to 362: the border cuts its left corner off
    scene = scene_from_depth(np.ascontiguousarray(depth[:, cut:]), dataclasses.replace(intr, width=intr.width - cut, cx=intr.cx - cut))
    result = detect(scene, "paper-3f", seed=0)
    obj = max(result.objects, key=lambda o: o.n_points)
    assert outside_view(scene.points[obj.cluster_indices], scene.intrinsics).any()  # the case: cut by the border
    assert obj.grasps, obj.reason
    contacts = np.array([x.position for x in obj.grasps[0].contacts])
    up = table2cam @ np.array([0.0, 0.0, 1.0])
    line = contacts[1:].mean(axis=0) - contacts[0]
    line = (line - (line @ up) * up) / np.linalg.norm(line - (line @ up) * up)
    faces = [table2cam @ (turn @ e) for e in np.eye(3)[:2]]
    assert max(abs(float(line @ f)) for f in faces) > np.cos(np.radians(8.0)), [float(line @ f) for f in faces]


def test_an_object_s_foot_is_under_its_sides_not_the_plate_it_stands_on():
    """A rendered can (3.5 cm radius) standing on a 4 mm plate of 7 cm radius: the plate is below
    the plane's 1 cm band, like the can's own bottom centimetre. The can's foot (docs/algorithm.md
    section 1 item 7) takes what lies under its lowest clustered points, within ``foot_reach``
    (5 mm) of them along the table, and leaves the plate's top beyond that ring. Before the
    reach was measured along the table, a 1.5 cm reach in 3-D took 455 plate points."""
    from benchmarks.shapes import cylinder
    from conftest import rendered_view, table_camera

    can = cylinder(0.035, 0.11)
    plate = cylinder(0.07, 0.004)
    both = (np.concatenate([plate[0], can[0] + [0.0, 0.0, 0.004]]),
            np.concatenate([plate[1], can[1] + plate[0].shape[0]]))
    eye, table2cam = table_camera(45.0, 30.0, 0.7)
    for mesh in (can, both):
        scene = rendered_view(mesh, 45.0)
        (obj,) = detect(scene, "paper-3f", seed=0).objects
        assert obj.n_foot > 150
        radius = np.linalg.norm((scene.points[obj.foot] @ table2cam + eye)[:, :2], axis=1)
        assert radius.max() <= 0.035 + 0.005 + 0.002, radius.max()  # under the wall, not out on the plate
        assert np.array_equal(obj.cluster_indices, np.setdiff1d(obj.indices, obj.foot))
        assert obj.to_dict()["n_foot"] == obj.foot.size

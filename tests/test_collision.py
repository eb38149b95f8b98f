"""Fingertip checks: the table, other objects, and space the camera did not see."""

import numpy as np

from geograspevo.collision import (
    OCCLUSION_TOLERANCE_M,
    TABLE_CLEARANCE_M,
    Obstacles,
    hidden_by_others,
    objects_clear,
    outside_view,
    strokes_clear_of_others,
    table_clear,
    tip_centres,
)
from geograspevo.io import Intrinsics

PLANE = np.array([0.0, 0.0, 1.0, 0.0])  # z = 0, normal up


def test_tip_centres_sit_behind_their_contacts():
    p = np.array([[0.0, 0.0, 0.05]])
    closing = np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(tip_centres(p, closing, 0.01, is_thumb=True), [[-0.01, 0, 0.05]])
    np.testing.assert_allclose(tip_centres(p, closing, 0.01, is_thumb=False), [[0.01, 0, 0.05]])


def test_table_clearance():
    r = 0.01
    centres = np.array([[0, 0, r + TABLE_CLEARANCE_M + 1e-6], [0, 0, r + TABLE_CLEARANCE_M - 1e-4], [0, 0, r]])
    np.testing.assert_array_equal(table_clear(centres, PLANE, r), [True, False, False])
    assert table_clear(centres, None, r).all()  # no table, nothing to hit


def test_objects_clear_ignores_the_object_itself():
    pts = np.array([[0.0, 0.0, 0.5], [0.1, 0.0, 0.5]])
    obstacles = Obstacles.build(None, pts, np.array([0, 1]))
    centres = np.array([[0.0, 0.0, 0.505], [0.1, 0.0, 0.505]])
    np.testing.assert_array_equal(objects_clear(centres, 0.01, obstacles, object_id=0), [True, False])


def _wall(owner: int, z: float, half: float = 0.05, step: float = 0.002):
    g = np.arange(-half, half + 1e-9, step)
    xx, yy = np.meshgrid(g, g)
    pts = np.c_[xx.ravel(), yy.ravel(), np.full(xx.size, z)]
    return pts, np.full(pts.shape[0], owner)


def test_points_behind_another_object_are_hidden_not_behind_the_object_itself():
    own, own_id = _wall(0, 0.6)  # the object: a patch 0.6 m in front of the camera
    other, other_id = _wall(1, 0.5)
    other[:, 0] += 0.2  # another object, to the side and nearer
    obstacles = Obstacles.build(None, np.vstack([own, other]), np.r_[own_id, other_id])
    q = np.array([
        [0.0, 0.0, 0.65],  # behind the object itself: its own shadow, not hidden by others
        [0.24, 0.0, 0.65],  # behind the other object (its line of sight crosses it at z = 0.5)
        [0.24 * 0.5 / 0.65 * 1.0, 0.0, 0.5 + OCCLUSION_TOLERANCE_M / 2],  # just behind it: within the tolerance
        [0.5, 0.0, 0.65],  # seen free: nothing on its line of sight
    ])
    np.testing.assert_array_equal(hidden_by_others(q, obstacles, object_id=0), [False, True, False, False])


def test_points_outside_the_image_were_not_seen():
    k = Intrinsics(width=640, height=480, fx=500.0, fy=500.0, cx=319.5, cy=239.5)
    q = np.array([
        [0.0, 0.0, 0.8],  # the image centre
        [0.8 * 330 / 500, 0.0, 0.8],  # u = 649.5: beyond the right border
        [0.8 * 318.5 / 500, 0.0, 0.8],  # u = 638: within the 2-pixel margin
        [0.0, 0.0, -0.2],  # behind the camera
    ])
    np.testing.assert_array_equal(outside_view(q, k), [False, True, True, True])


def _grid(u: np.ndarray, v: np.ndarray, origin, step=0.001, half=0.05):
    """Points of a square patch through ``origin`` spanned by unit vectors u and v."""
    s = np.arange(-half, half + 1e-12, step)
    a, b = np.meshgrid(s, s, indexing="ij")
    return np.asarray(origin, dtype=np.float64) + a.reshape(-1, 1) * u + b.reshape(-1, 1) * v


def test_own_clear_passes_a_tip_onto_a_face_and_stops_one_beside_a_wall():
    from scipy.spatial import cKDTree

    from geograspevo.collision import own_clear

    r = 0.0125
    x, y, z = np.eye(3)
    face = _grid(y, z, [0.0, 0.0, 0.0])  # the contact's face, x = 0, the tip coming from +x
    centre = np.array([[r, 0.0, 0.0]])
    assert own_clear(centre, x, r, face, cKDTree(face)).all()
    wall = _grid(x, y, [0.05, 0.0, 0.7 * r])  # a jaw beside the contact, parallel to the stroke, x in [0, 0.1]
    both = np.vstack([face, wall])
    assert not own_clear(centre, x, r, both, cKDTree(both)).any()
    far = np.vstack([face, wall + [0.0, 0.0, 0.5 * r]])  # the jaw 1.2 radii from the stroke: the tip passes it
    assert own_clear(centre, x, r, far, cKDTree(far)).all()
    for gap in (1.5, 2.5, 2.9):  # a plate across the stroke this many radii beyond the end: the tip passes through it
        plate = np.vstack([face, _grid(y, z, [r * (1.0 + gap), 0.0, 0.0])])
        assert not own_clear(centre, x, r, plate, cKDTree(plate)).any(), gap
    plate = np.vstack([face, _grid(y, z, [r * (1.0 + 3.2), 0.0, 0.0])])  # beyond the checked stroke and a radius
    assert own_clear(centre, x, r, plate, cKDTree(plate)).all()


def test_columns_clear_stops_a_tip_beside_a_wall_seen_only_by_its_top_edge():
    """A wall 35 mm high and wide (x in [0.0175, 0.0515], y from -0.05 to 0.05) of which one view shows
    only its top edge (x = 0.0175) and top face. A tip (r = 12.5 mm) closing along +y 16.5 mm up,
    its centre 8 mm beside the wall's face, passes the seen edge (more than a radius away in 3-D)
    but not the wall below it; 13 mm beside it, it passes both. A tip
    touching a box's side face just below its seen top edge is clear (the edge is above it), and
    so is one whose end lies under the seen top; one that meets it only past free space is not."""
    from scipy.spatial import cKDTree

    from geograspevo.collision import columns_clear, own_clear, own_columns

    r = 0.0125
    x, y, z = np.eye(3)
    plane = np.array([0.0, 0.0, 1.0, 0.0])  # the table z = 0
    s = np.arange(-0.05, 0.05 + 1e-9, 0.002)
    edge = np.c_[np.full(s.size, 0.0175), s, np.full(s.size, 0.035)]  # the wall's seen top edge, along y
    top = np.vstack([edge + [k * 0.002, 0.0, 0.0] for k in range(18)])  # and its top face, 35 mm wide
    columns = own_columns(top, r, plane, {})
    stroke = -y  # outward: the tip came from -y, closing along +y
    for gap, clear in ((0.008, False), (0.013, True)):
        centre = np.array([[0.0175 - gap, 0.0, 0.0165]])
        assert own_clear(centre, stroke, r, top, cKDTree(top), reach_radii=3.2).all()  # the edge alone lets it by
        assert columns_clear(centre, stroke, r, plane, columns, reach_radii=3.2).tolist() == [clear], gap
    box = np.vstack([top, np.c_[np.full(s.size * 17, 0.0175), np.repeat(s, 17), np.tile(np.arange(17) * 0.002, s.size)]])  # a seen side face
    side = np.array([[0.0175 - r, 0.0, 0.03]])  # touching the face at x = 0.0175, 5 mm below its top edge, closing along +x
    assert columns_clear(side, -x, r, plane, own_columns(box, r, plane, {}), reach_radii=3.2).all()
    # A contact planned 20 mm inside the box's far face (its unseen side completed too narrow):
    # the seen top goes on over the tip's end, and the tip meets that face early, head on: clear.
    # The same top 20 mm further out, past free space, stands in the stroke's way.
    inside = np.array([[0.0175 + 0.02 - r, 0.0, 0.02]])
    assert columns_clear(inside, -x, r, plane, columns, reach_radii=3.2).all()
    past_gap = own_columns(top - [0.0475, 0.0, 0.0], r, plane, {})  # x in [-0.030, 0.004]
    end = np.array([[0.04, 0.0, 0.02]])  # the stroke from x = 0 to 0.04: the top's edge 36 mm back from its end, nothing near the end
    assert not columns_clear(end, -x, r, plane, past_gap, reach_radii=3.2).any()
    # The seen top over the end excuses only itself: a second wall across the stroke past a gap
    # still stands in the way (the tip closing along -x onto x = 0.03, the box's top over
    # x in [0.02, 0.04], a wall's in [0.065, 0.069], 25 mm further out, the stroke's start 0.07).
    box = top[top[:, 0] <= 0.0375] + [0.0025, 0.0, 0.0]
    wall = top[top[:, 0] <= 0.0215] + [0.0475, 0.0, 0.0]
    end = np.array([[0.03, 0.0, 0.02]])
    assert columns_clear(end, x, r, plane, own_columns(box, r, plane, {}), reach_radii=3.2).all()
    assert not columns_clear(end, x, r, plane, own_columns(np.vstack([box, wall]), r, plane, {}), reach_radii=3.2).any()
    # A stroke steeper than 60 degrees is left to own_clear: a vertical one onto a top face beside the wall passes.
    assert columns_clear(np.array([[0.0175 - 0.008, 0.0, 0.05]]), z, r, plane, columns, reach_radii=3.2).all()


def test_own_clear_allows_a_tip_onto_a_curved_surface_up_to_the_stated_tilt():
    """On a ball (radius R) a tip closing along a line tilted t from its contact's normal meets
    the ball before reaching the contact: first when its centre, at the contact plus u along
    the stroke, is R + r from the ball's centre, u = -R cos t + sqrt(R^2 cos^2 t + 2 R r + r^2),
    u - r before the end. Clear when that is at most OWN_EARLY_MAX radii."""
    from scipy.spatial import cKDTree

    from geograspevo.collision import OWN_EARLY_MAX, own_clear

    r, big = 0.0125, 0.04
    k = np.arange(20000) + 0.5  # a Fibonacci sphere: points about 1 mm apart
    phi, theta = np.arccos(1 - 2 * k / k.size), np.pi * (1 + 5**0.5) * k
    ball = big * np.c_[np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)]
    tree = cKDTree(ball)
    stroke = np.array([1.0, 0.0, 0.0])  # every tip closes along -x, from +x
    seen = set()
    for tilt in (0.0, 30.0, 55.0, 65.0, 80.0, 85.0):
        t = np.radians(tilt)
        contact = big * np.array([np.cos(t), 0.0, np.sin(t)])  # its normal lies t off the stroke
        u = -big * np.cos(t) + np.sqrt(big**2 * np.cos(t) ** 2 + 2 * big * r + r**2)
        early = (u - r) / r
        assert abs(early - OWN_EARLY_MAX) > 0.1  # well away from the limit: the sampling does not decide
        ok = bool(own_clear((contact + r * stroke)[None], stroke, r, ball, tree)[0])
        assert ok == (early <= OWN_EARLY_MAX), (tilt, early)
        seen.add(ok)
    assert seen == {True, False}


def test_own_clear_checks_as_long_a_stroke_as_asked():
    from scipy.spatial import cKDTree

    from geograspevo.collision import own_clear

    r = 0.0125
    x, y, z = np.eye(3)
    face = _grid(y, z, [0.0, 0.0, 0.0])
    centre = np.array([[r, 0.0, 0.0]])
    plate = np.vstack([face, _grid(y, z, [r * (1.0 + 4.0), 0.0, 0.0])])  # across the stroke 4 radii beyond the tip
    assert own_clear(centre, x, r, plate, cKDTree(plate)).all()  # the default two radii stop short of it
    assert not own_clear(centre, x, r, plate, cKDTree(plate), reach_radii=4.5).any()
    two = np.array([[r, 0.0, 0.0], [-r, 0.0, 0.0]])  # the same contact, tips closing from either side
    directions = np.array([x, -x])  # one direction per tip: the plate lies behind the first only
    np.testing.assert_array_equal(own_clear(two, directions, r, plate, cKDTree(plate), reach_radii=4.5), [False, True])


def test_a_stroke_sweeping_another_objects_point_is_not_clear():
    """A tip of radius 10 mm moving 40 mm along +x onto a contact at the origin (its centre from
    (0.04, 0, 0) to the origin): a point of another object within the capsule blocks it, one
    beyond either end or more than a radius off the line does not, nor a point of the object
    itself."""
    r, length = 0.01, 0.04
    end, outward = np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0]])

    def clear(point, owner=1):
        obstacles = Obstacles.build(None, np.array([point], dtype=float), np.array([owner]))
        return bool(strokes_clear_of_others(end, outward, r, length, obstacles, object_id=0)[0])

    assert not clear([0.02, 0.009, 0.0])  # mid-stroke, 9 mm off the line
    assert not clear([0.048, 0.0, 0.0])  # in the sphere at the stroke's start
    assert not clear([-0.009, 0.0, 0.0])  # in the sphere at its end
    assert not clear([0.02, 0.0, 0.0], owner=-1)  # a point of no object is in the way too
    assert clear([0.02, 0.011, 0.0])  # 11 mm off the line
    assert clear([0.052, 0.0, 0.0]) and clear([-0.011, 0.0, 0.0])  # beyond either end
    assert clear([0.02, 0.0, 0.0], owner=0)  # the object itself: own_clear's business
    ends = np.array([[0.0, 0.0, 0.0], [0.0, 0.1, 0.0]])
    obstacles = Obstacles.build(None, np.array([[0.02, 0.1, 0.0]]), np.array([1]))
    assert strokes_clear_of_others(ends, np.repeat(outward, 2, axis=0), r, length, obstacles, 0).tolist() == [True, False]

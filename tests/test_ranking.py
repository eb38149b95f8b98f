import itertools

import numpy as np
import pytest

from conftest import tabletop_scene
from geograspevo.candidates import side_candidates
from geograspevo.features import grasp_frames, object_features
from geograspevo.gripper import load_gripper
from geograspevo.params import ObjectParams, RankingWeights
from geograspevo.collision import CLOSING_STROKE_M, TABLE_CLEARANCE_M
from geograspevo.candidates import SideCandidates
from geograspevo.ranking import _rank_side, JAW_SKEW_MAX_DEG, JAW_SKEW_SLACK_M, MIN_CONTACT_GAP_M, rank_side, tuple_terms


def _object(rng, kind="box"):
    pts, labels = tabletop_scene(rng, objects=(kind,))
    return pts[labels == 1]


def _table(rng):
    """The table's unit normal (towards the camera) and offset: height = p @ n + d."""
    pts, labels = tabletop_scene(rng, objects=())
    table = pts[labels == 0]
    c = table.mean(0)
    n = np.linalg.svd(table - c, full_matrices=False)[2][2]
    n = n if n @ -c > 0 else -n
    return n, float(-n @ c)


def _up(rng):
    return _table(rng)[0]


def _brute_force(features, side, gripper, weights, tol, heights=None):
    """Best tuple per thumb by enumerating every tuple (the definition the DP must match).
    Parallel jaws take the pairs square across the object, and any pair only when none is."""
    if len(gripper.fingers) == 1:
        return _enumerated(features, side, gripper, weights, tol, heights, square=True) or _enumerated(features, side, gripper, weights, tol, heights)
    return _enumerated(features, side, gripper, weights, tol, heights)


def _enumerated(features, side, gripper, weights, tol, heights=None, square=False):
    w = np.array(weights.as_tuple())
    best = {}
    pts = features.points
    order = sorted(range(len(gripper.fingers)), key=lambda k: (gripper.fingers[k].aperture_mid, k))
    for t in side.thumb:
        for combo in itertools.product(*side.fingers):
            ok = True
            for k, f in enumerate(combo):
                spec = gripper.fingers[k]
                d = pts[f] - pts[t]
                off = d @ side.axis
                dist = np.linalg.norm(d)
                perp = d - off * side.axis
                line = d if len(gripper.fingers) == 1 else perp  # one opposing finger: the hand closes along d itself
                if abs(line @ features.up) > np.sin(np.radians(10.0)) * np.linalg.norm(line):
                    ok = False
                if heights is not None:  # each tip's stroke starts clear of the table along that line
                    radius = 0.5 * gripper.tip_size_m
                    rise = (CLOSING_STROKE_M + radius) * (line @ features.up) / np.linalg.norm(line)
                    floor = radius + TABLE_CLEARANCE_M
                    if heights[t] - rise < floor or heights[f] + rise < floor:
                        ok = False
                if not (spec.aperture_lo - tol <= off <= spec.aperture_hi + tol and MIN_CONTACT_GAP_M <= dist <= gripper.max_opening_m and d @ side.closing > 0):
                    ok = False
                if square and abs(off) > np.tan(np.radians(JAW_SKEW_MAX_DEG)) * np.linalg.norm(perp) + JAW_SKEW_SLACK_M:
                    ok = False
            for a, b in zip(order, order[1:]):
                if (pts[combo[b]] - pts[combo[a]]) @ side.axis < gripper.tip_size_m - tol:
                    ok = False
            if not ok:
                continue
            terms = tuple_terms(features, side, gripper, np.array([t]), np.array([combo]))
            score = float(terms[0] @ w)
            if t not in best or score > best[t][0] + 1e-12:
                best[t] = (score, combo)
    return best


@pytest.mark.parametrize("with_heights", [False, True])
@pytest.mark.parametrize("gripper_name", ["paper-3f", "robotiq-2f-85", "paper-4f"])
def test_dynamic_programme_equals_brute_force(rng, gripper_name, with_heights):
    gripper = load_gripper(gripper_name)
    params = ObjectParams(max_candidates=7 if gripper_name == "paper-4f" else 10)
    cloud = _object(rng, "box")
    up, offset = _table(rng)
    feats = object_features(cloud, up, gripper.tip_size_mm, params)
    frame = grasp_frames(feats, params)[0]
    weights = RankingWeights()
    tol = params.aperture_tolerance_factor * feats.leaf
    heights = feats.points @ up + offset if with_heights else None
    checked = 0
    for side_index in (0, 1):
        side = side_candidates(feats, frame, gripper, side_index, params)
        result = rank_side(feats, side, gripper, weights, tol, heights=heights)
        brute = _brute_force(feats, side, gripper, weights, tol, heights)
        got = {} if result is None else {int(t): (float(s), tuple(f)) for t, s, f in zip(result.thumb, result.score, result.fingers)}
        assert set(got) == set(brute)
        for t in got:
            assert got[t][0] == pytest.approx(brute[t][0], abs=1e-9)
            checked += 1
    assert checked > 0


def test_terms_in_unit_interval_and_score_is_weighted_sum(rng):
    gripper = load_gripper("paper-3f")
    cloud = _object(rng, "cylinder")
    feats = object_features(cloud, _up(rng), gripper.tip_size_mm)
    frame = grasp_frames(feats)[0]
    weights = RankingWeights(antipodality=2.0, curvature=0.5, perpendicularity=1.0, distance=0.3, linearity=0.7)
    side = side_candidates(feats, frame, gripper, 0, ObjectParams())
    res = rank_side(feats, side, gripper, weights, 0.003)
    assert res is not None
    assert np.all((res.terms >= 0) & (res.terms <= 1))
    np.testing.assert_allclose(res.score, res.terms @ np.array(weights.as_tuple()))


def test_two_fingers_every_term_defined(rng):
    gripper = load_gripper("robotiq-2f-85")
    cloud = _object(rng, "cylinder")
    feats = object_features(cloud, _up(rng), gripper.tip_size_mm)
    frame = grasp_frames(feats)[0]
    side = side_candidates(feats, frame, gripper, 1, ObjectParams())
    res = rank_side(feats, side, gripper, RankingWeights(), 0.003)
    assert res is not None and res.fingers.shape[1] == 1
    assert np.all(np.isfinite(res.terms))
    assert res.terms[:, 0].max() > 0.8  # a cylinder has antipodal pairs


def test_thumb_candidates_stay_near_the_grasping_plane(rng):
    gripper = load_gripper("paper-3f")  # Gr = 5 cm: the ball reaches far along a lying object
    cloud = _object(rng, "cylinder")
    wide = ObjectParams(thumb_band_m=np.inf)
    feats = object_features(cloud, _up(rng), gripper.tip_size_mm, wide)
    frame = grasp_frames(feats, wide)[0]
    for side_index in (0, 1):
        ball = side_candidates(feats, frame, gripper, side_index, wide)
        band = side_candidates(feats, frame, gripper, side_index, ObjectParams(thumb_band_m=0.01))
        plane = float(np.mean(frame.initial @ band.axis))
        along = feats.points[band.thumb] @ band.axis - plane
        assert band.thumb.size > 0 and np.all(np.abs(along) <= 0.01 + 1e-12)
        assert set(band.thumb.tolist()) <= set(ball.thumb.tolist())
        assert np.ptp(feats.points[ball.thumb] @ ball.axis) > 0.03  # the paper's ball strays further


def _line_case(gripper, finger_points):
    """A thumb at the origin facing -x, fingers at ``finger_points`` facing +x; spread axis y."""
    from types import SimpleNamespace

    pts = np.vstack([[0.0, 0.0, 0.0], finger_points])
    normals = np.tile([1.0, 0.0, 0.0], (len(pts), 1))
    normals[0] = [-1.0, 0.0, 0.0]
    features = SimpleNamespace(points=pts, normals=normals, curvature=np.zeros(len(pts)))
    n = len(gripper.fingers)
    side = SimpleNamespace(
        axis=np.array([0.0, 1.0, 0.0]), closing=np.array([1.0, 0.0, 0.0]), radius=0.05,
        thumb=np.array([0]), fingers=[np.arange(1, len(pts))] * n,
        thumb_line=np.zeros(3), finger_line=np.array([0.05, 0.0, 0.0]),
    )
    return features, side


def test_two_finger_antipodality_is_judged_on_the_whole_line():
    # One opposing finger: the hand closes along the thumb-finger line itself, so a finger
    # displaced along the spread axis tilts that line off both normals (a parallel gripper's
    # oblique squeeze across a banana).
    gripper = load_gripper("robotiq-2f-85")
    features, side = _line_case(gripper, [[0.05, 0.0, 0.0], [0.05, 0.01, 0.0]])
    r1 = tuple_terms(features, side, gripper, np.array([0, 0]), np.array([[1], [2]]))[:, 0]
    np.testing.assert_allclose(r1, [1.0, 0.05 / np.hypot(0.05, 0.01)])


def test_spread_fingers_antipodality_is_judged_across_the_object():
    # Several fingers are spread along the axis on purpose: each pair is judged in the
    # cross-section, so the spread itself costs nothing.
    gripper = load_gripper("paper-3f")
    features, side = _line_case(gripper, [[0.05, -0.042, 0.0], [0.05, 0.037, 0.0]])
    r1 = tuple_terms(features, side, gripper, np.array([0]), np.array([[1, 2]]))[:, 0]
    np.testing.assert_allclose(r1, [1.0])


def test_one_opposing_finger_has_no_spread_to_reward():
    # r4 measures how far the fingers are spread along the axis; a single jaw whose range
    # straddles 0 would otherwise be rewarded for leaving the thumb's line.
    gripper = load_gripper("robotiq-2f-85")
    features, side = _line_case(gripper, [[0.05, 0.0, 0.0], [0.05, 0.005, 0.0]])
    r4 = tuple_terms(features, side, gripper, np.array([0, 0]), np.array([[1], [2]]))[:, 3]
    np.testing.assert_allclose(r4, [1.0, 1.0])


def _jaw_case(finger_points, finger_normals):
    """Parallel jaws: a thumb at the origin facing -x; candidate fingers 50 mm across along x
    at ``finger_points`` with ``finger_normals``; spread axis y, the table's normal z."""
    from types import SimpleNamespace

    pts = np.vstack([[0.0, 0.0, 0.03], finger_points])
    normals = np.vstack([[-1.0, 0.0, 0.0], finger_normals])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    features = SimpleNamespace(points=pts, normals=normals, curvature=np.zeros(len(pts)), up=np.array([0.0, 0.0, 1.0]))
    side = SideCandidates(
        thumb_side=0, closing=np.array([1.0, 0.0, 0.0]), axis=np.array([0.0, 1.0, 0.0]), thumb=np.array([0]),
        fingers=(np.arange(1, len(pts)),), radius=0.05, thumb_line=pts[0], finger_line=np.array([0.05, 0.0, 0.03]),
    )
    return features, side


def test_parallel_jaws_close_square_across_the_object():
    # Over a section narrower than the normals' ball (a 28 mm hammer handle under a 30 mm tip's
    # 60 mm ball) the normals are smoothed over its top, and a pair 12 mm apart along the
    # handle can score best: closed, the jaws' line crosses the handle 13 degrees off square
    # and the tips meet its round side off their line. A square pair is taken when one exists.
    gripper = load_gripper("robotiq-2f-85")
    skew = 0.0102  # within the range's [-5, 5] mm widened by half a leaf: feasible without the rule
    assert np.degrees(np.arctan2(skew - JAW_SKEW_SLACK_M, 0.05)) > JAW_SKEW_MAX_DEG
    features, side = _jaw_case([[0.05, 0.0, 0.03], [0.05, skew, 0.03]], [[0.3, 0.0, 1.0], [0.5, 0.1, 0.0]])
    unruled = _rank_side(features, side, gripper, RankingWeights(), 0.0055, 10.0, None)
    assert unruled is not None and unruled.fingers.tolist() == [[2]]  # the smoothed normals prefer the skewed pair
    result = rank_side(features, side, gripper, RankingWeights(), tol=0.0055)
    assert result is not None and result.fingers.tolist() == [[1]]
    # the skewed pair alone: still a grasp, the best there is
    features, side = _jaw_case([[0.05, skew, 0.03]], [[0.5, 0.1, 0.0]])
    result = rank_side(features, side, gripper, RankingWeights(), tol=0.0055)
    assert result is not None and result.fingers.tolist() == [[1]]


def test_square_rule_leaves_spread_fingers_alone(monkeypatch):
    # Several fingers are spread along the axis on purpose: they are ranked once, without the
    # rule, and the spread tuple is taken.
    import geograspevo.ranking as ranking_module

    calls = []
    real = ranking_module._rank_side
    monkeypatch.setattr(ranking_module, "_rank_side", lambda *a, **k: calls.append(k.get("square", False)) or real(*a, **k))
    gripper = load_gripper("paper-3f")
    features, side = _jaw_case([[0.05, -0.04, 0.03], [0.05, 0.04, 0.03]], [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    side = SideCandidates(**{**side.__dict__, "fingers": (np.array([1]), np.array([2]))})
    result = rank_side(features, side, gripper, RankingWeights(), tol=0.00625)
    assert result is not None and result.fingers.tolist() == [[1, 2]]
    assert calls == [False]
    calls.clear()  # parallel jaws: the square pairs first
    features, side = _jaw_case([[0.05, 0.0, 0.03]], [[1.0, 0.0, 0.0]])
    assert rank_side(features, side, load_gripper("robotiq-2f-85"), RankingWeights(), tol=0.0055) is not None
    assert calls == [True]

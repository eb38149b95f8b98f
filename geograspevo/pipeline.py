"""The whole pipeline: scene stage (band-pass, plane, clusters), then per object features,
candidates and ranking. :func:`detect` is what the CLI calls."""

from __future__ import annotations

import dataclasses
import logging
import numbers
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from .candidates import side_candidates
from .cluster import Cluster, euclidean_clusters, foot_owners
from .collision import (
    CLOSING_STROKE_M, TABLE_CLEARANCE_M, Obstacles, columns_clear, hidden_by_others, objects_clear, outside_view, own_clear, own_columns, own_points,
    strokes_clear_of_others, table_clear, tip_centres,
)
from .errors import ConfigError, GeometryError
from .features import SAME_CLOSING_COS, camera_outside, cut_box_faces, hand_position, iter_grasp_frames, normal_radius, object_features, observed_frame, section_diameter, shifted_frame, straddle_frame, with_outline
from .filtering import band_pass, mixed_pixel_steps, veil_points
from .geometry import take_rows
from .gripper import GripperSpec, load_gripper
from .io import Scene, load_scene
from .params import TERM_NAMES, DetectParams, RankingWeights
from .plane import Plane, fit_plane, project_2d, signed_distance
from .pose import hand_pose
from .ranking import rank_side
from .result import Contact, DetectResult, Grasp, ObjectDebug, ObjectResult

__all__ = ["detect", "grasp_object"]

log = logging.getLogger(__name__)

DEFAULT_GRIPPER = "paper-3f"
_BEHIND_CAMERA_FRACTION = 0.05
_MAX_OBSTACLE_POINTS = 60_000  # fingertip collision checks use at most this many scene points
_SIDE_NAMES = ("A", "B")
PATCH_RADIUS_FRACTION = 0.25  # soft-finger contact patch radius = this * tip size
RIM_NORMAL_UP_COS = 0.87  # cos(30 deg): a normal this close to the table normal faces up
RIM_FLOOR_MARGIN_M = 0.002  # a contact moved off a rim keeps its tip this much above the lowest it may go
SPREAD_VERTICAL_COS = 0.5  # a finger-spread axis within 60 degrees of the table normal is vertical
TILTED_UP_SIN = 0.26  # sin(15 deg): a normal facing up more than this (but not a rim's) is on an upper edge
TILTED_ABOVE_M = 0.003  # such a contact this much above the grasp's side contacts moves level with them
OBSERVED_GAP_M = 0.005  # the output contract: an "observed" contact is within this of an observed point
MIN_WIDTH_M = 0.01  # thinner than this across the closing axis: within a few sensor-noise sigmas, not graspable from one view
SLOPE_WIDTH_RADII = 4.0  # the slope check runs on frames at least this many normal radii wide (docs/algorithm.md, "Slopes")
SLOPE_REASON = "every grasp's side contacts face up or down by more than"
QUALITY_POOL = 4  # with --sort-by closure or epsilon, this many times top_k distinct grasps are evaluated and ordered
SLOPE_MARGIN_DEG = 5.0  # side contacts facing up by more than the friction angle plus this cannot hold an object against lifting


class _Timer:
    def __init__(self) -> None:
        self.ms: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.ms[stage] = self.ms.get(stage, 0.0) + (time.perf_counter() - start) * 1000.0


def _nms(positions: list[np.ndarray], radius: float, k: int) -> list[int]:
    """Greedy non-maximum suppression over grasps best first: drop a grasp whose every contact is
    within ``radius`` of a kept one's; return the indices of at most ``k`` kept grasps."""
    kept: list[int] = []
    for i in range(len(positions)):
        if any(np.all(np.linalg.norm(positions[i] - positions[j], axis=1) < radius) for j in kept):
            continue
        kept.append(i)
        if len(kept) == k:
            break
    return kept


def _enough(items: list[tuple], features, gripper: GripperSpec, pool: int) -> bool:
    """Whether the found tuples give ``pool`` distinct grasps (non-maximum suppressed)."""
    return len(_nms(_positions(features, sorted(items, key=_order)), gripper.tip_size_m, pool)) >= pool


def _order(item: tuple) -> tuple:
    """Sort key of a found tuple ``(tier, -score, side, thumb, g, scores, side, frame)``: the
    thumb band's tuples first, then by score; ties by side, thumb and index (deterministic)."""
    return item[:5]


def _positions(features, found: list[tuple]) -> list[np.ndarray]:
    """The contact positions of each found tuple, in order."""
    return [features.points[np.r_[item[3], item[5].fingers[item[4]]]] for item in found]


def _tip_checks(features, side, gripper: GripperSpec, plane, obstacles, object_id: int):
    """Per-contact fingertip checks of one side's candidate sets.

    The tip sphere at its contact keeps ``TABLE_CLEARANCE_M`` above the table and contains no
    point of another object, and closing onto its contact along the frame's closing line it
    meets no point of the object itself much earlier (:func:`collision.own_clear`). (The start
    of each tip's stroke, which depends on the tuple's line, is checked by the ranking.)

    Returns the masks ``(thumb_ok, [finger_ok, ...])`` and the number of candidate tuples each
    check removes: ``{"table": n, "objects": n, "self": n}`` (counted in that order).
    """
    radius = 0.5 * gripper.tip_size_m
    pts = features.points
    sets = [side.thumb, *side.fingers]
    own, own_tree = own_points(features.cloud, radius, features.cache)
    table_ok, objects_ok, self_ok = [], [], []
    for j, idx in enumerate(sets):
        centres = tip_centres(pts[idx], side.closing, radius, is_thumb=j == 0)
        table_ok.append(table_clear(centres, plane, radius))
        objects_ok.append(objects_clear(centres, radius, obstacles, object_id) if obstacles is not None else np.ones(idx.size, bool))
        self_ok.append(own_clear(centres, -side.closing if j == 0 else side.closing, radius, own, own_tree))
    total = int(np.prod([idx.size for idx in sets], dtype=object))
    after_table = int(np.prod([int(m.sum()) for m in table_ok], dtype=object))
    after_both = int(np.prod([int((a & b).sum()) for a, b in zip(table_ok, objects_ok)], dtype=object))
    masks = [a & b & c for a, b, c in zip(table_ok, objects_ok, self_ok)]
    after_all = int(np.prod([int(m.sum()) for m in masks], dtype=object))
    return masks, {"table": total - after_table, "objects": after_table - after_both, "self": after_both - after_all}


def _opening_rejections(features, side, gripper: GripperSpec) -> int:
    """Candidate tuples with some thumb-finger distance above the maximum opening."""
    if not side.complete:
        return 0
    pts = features.points
    ok = np.ones(side.thumb.size, dtype=object)
    total = side.thumb.size
    for idx in side.fingers:
        d = np.linalg.norm(pts[idx][None, :, :] - pts[side.thumb][:, None, :], axis=2)
        ok = ok * (d <= gripper.max_opening_m).sum(axis=1).astype(object)
        total *= idx.size
    return int(total - ok.sum())


def _off_the_rim(
    positions: np.ndarray, normals: np.ndarray, up: np.ndarray, drop_m: float, plane: np.ndarray | None = None, tip_size_m: float = 0.0,
    level: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Move contacts that sit on an upward-facing rim, or on an upper edge, down the side below it.

    A contact whose estimated normal faces up (more than 60 degrees from the table plane) is on
    the rim of a top face: the fingertip closing there catches the edge, or a lip under it, and
    slips. The side below the rim is usually unseen from one view. Without a table ``plane``, or
    with ``level`` False (fingers spread along a vertical axis, one above the other, on a
    standing object: their heights differ by design), such a contact moves ``drop_m`` down along
    the table normal. Otherwise it moves to the mean height of the grasp's side contacts (those
    whose normals face up by at most 15 degrees), so that the hand closes level, but at least
    ``drop_m``; when the grasp has no side contact, a tip's diameter down (``tip_size_m``), at
    most half-way to the table. A contact on an upper edge (its normal up by more than 15
    degrees, not a rim's) moves level with the side contacts when it lies more than
    ``TILTED_ABOVE_M`` above them, or with the rim contacts' rule when there is no side contact
    but a rim contact; without the minimum. No contact stops lower than a tip radius plus
    ``TABLE_CLEARANCE_M`` plus ``RIM_FLOOR_MARGIN_M`` above the table, except that a rim contact
    always moves at least ``drop_m`` (the too-low check of :func:`grasp_object` keeps a tip
    centred that low above the table). Normals are kept. ``positions`` and ``normals`` are
    ``(..., K, 3)``: any leading shape, e.g. (G, K, 3) grasps. Returns the moved positions and
    how far each contact moved, ``(..., K)``.
    """
    facing_up = normals @ up  # (..., K)
    on_rim = facing_up > RIM_NORMAL_UP_COS
    if drop_m <= 0 or not (facing_up > TILTED_UP_SIN).any():  # nothing on a rim or an upper edge
        return positions, np.zeros(on_rim.shape)
    if plane is not None and level:
        height = signed_distance(positions, plane)
        floor = 0.5 * tip_size_m + TABLE_CLEARANCE_M + RIM_FLOOR_MARGIN_M
        tilted = (facing_up > TILTED_UP_SIN) & ~on_rim  # on an upper edge
        side = ~on_rim & ~tilted  # on the object's sides: the heights to level with
        sides = side.sum(axis=-1, keepdims=True)
        rims = on_rim.sum(axis=-1, keepdims=True)
        side_level = (height * side).sum(axis=-1, keepdims=True) / np.maximum(sides, 1)
        alone = np.maximum(height - tip_size_m, 0.5 * height)  # no side contact: a tip down, at most half-way
        rim_target = np.maximum(np.where(sides > 0, np.minimum(side_level, height - drop_m), alone), floor)
        rim_drop = np.maximum(drop_m, height - rim_target)
        tilt_target = np.maximum(np.where(sides > 0, side_level, alone), floor)
        tilt_moves = ((sides > 0) & (height - side_level > TILTED_ABOVE_M)) | ((sides == 0) & (rims > 0))
        tilt_drop = np.where(tilt_moves, np.maximum(height - tilt_target, 0.0), 0.0)
        drop = np.where(on_rim, rim_drop, np.where(tilted, tilt_drop, 0.0))
    else:
        drop = np.where(on_rim, drop_m, 0.0)
    return positions - drop[..., None] * up, drop


def _closing_lines(positions: np.ndarray) -> np.ndarray:
    """(G, 3) unit line each of G grasps ((G, K, 3) contacts, thumb first) closes along: from
    the thumb towards the fingers' mean."""
    c = positions[:, 1:].mean(axis=1) - positions[:, 0]
    return c / np.maximum(np.linalg.norm(c, axis=1), 1e-12)[:, None]


def _stroke_starts(positions: np.ndarray, radius: float) -> np.ndarray:
    """(G, K, 3) fingertip centres at the start of each closing stroke of G grasps (G, K, 3).

    The hand closes along ``c = unit(mean(fingers) - thumb)``: the thumb from
    ``CLOSING_STROKE_M`` plus a tip radius behind its contact along ``+c``, the fingers along
    ``-c`` (the harness's ``execute_grasp`` and the lift test close the same way).
    """
    c = _closing_lines(positions)
    back = CLOSING_STROKE_M + radius
    return np.concatenate([positions[:, :1] - back * c[:, None], positions[:, 1:] + back * c[:, None]], axis=1)


def _strokes_clear(positions: np.ndarray, plane: np.ndarray, radius: float) -> np.ndarray:
    """(G,) whether every fingertip's closing stroke of each of G grasps, (G, K, 3) contacts
    thumb first, starts clear of the table (:func:`_stroke_starts`). The ranking checks each
    thumb-finger line; the mean line of an uneven finger spread tilts a little more."""
    starts = _stroke_starts(positions, radius)
    g, k, _ = starts.shape
    return table_clear(starts.reshape(-1, 3), plane, radius).reshape(g, k).all(axis=1)


def _strokes_own_clear(positions: np.ndarray, features, radius: float, plane: np.ndarray | None = None) -> np.ndarray:
    """(G,) whether no fingertip of G grasps ((G, K, 3) contacts, thumb first) meets the object's
    own observed points more than a radius before its contact anywhere on its closing stroke
    along the grasp's mean line (:func:`_stroke_starts`; :func:`collision.own_clear` over the
    whole stroke), nor, with the table ``plane``, the solid below them
    (:func:`collision.columns_clear`: the unseen side of a cross's other arm). The candidates'
    check covers the last two radii along the frame's closing line; a stroke starts
    ``CLOSING_STROKE_M`` out, and on a concave object (a C-clamp, a T-bar, a cross) another part
    of it may stand in the tip's way further out."""
    g, k, _ = positions.shape
    if g == 0:
        return np.ones(0, dtype=bool)
    centres, outward = _stroke_ends(positions, radius)
    own, own_tree = own_points(features.cloud, radius, features.cache)
    reach = CLOSING_STROKE_M / radius  # from the tip touching its contact back to where _stroke_starts starts it
    clear = own_clear(centres, outward, radius, own, own_tree, reach)
    if plane is not None and clear.any():
        columns = own_columns(features.cloud, radius, plane, features.cache)
        clear[clear] = columns_clear(centres[clear], outward[clear], radius, plane, columns, reach)
    return clear.reshape(g, k).all(axis=1)


def _stroke_ends(positions: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The (G K, 3) tip centres touching the contacts of G grasps ((G, K, 3), thumb first) at the
    end of their closing strokes along each grasp's mean line, and the (G K, 3) unit directions
    back along the strokes (:func:`_stroke_starts`)."""
    k = positions.shape[1]
    c = _closing_lines(positions)
    outward = np.concatenate([-c[:, None, :], np.repeat(c[:, None, :], k - 1, axis=1)], axis=1).reshape(-1, 3)
    return positions.reshape(-1, 3) + radius * outward, outward


def _strokes_clear_of_others(ts, features, gripper: GripperSpec, params: DetectParams, plane, obstacles: Obstacles, object_id: int, level: bool) -> np.ndarray:
    """(G,) whether every fingertip of each ranked tuple sweeps no point of another object over
    its whole closing stroke (``CLOSING_STROKE_M``, :func:`collision.strokes_clear_of_others`),
    rim contacts moved as :func:`_off_the_rim` moves them. The tip at its contact is already
    clear (:func:`_tip_checks`); further out a neighbour touching the object, or a part of it
    the view split off (a padlock's shackle behind its body), may stand in the tip's way."""
    idx = np.c_[ts.thumb, ts.fingers]
    positions, _ = _off_the_rim(features.points[idx], features.normals[idx], features.up, params.object.rim_drop_m, plane, gripper.tip_size_m, level)
    return _contacts_clear_of_others(positions, 0.5 * gripper.tip_size_m, obstacles, object_id)


def _contacts_clear_of_others(positions: np.ndarray, radius: float, obstacles: Obstacles, object_id: int) -> np.ndarray:
    """(G,) whether the strokes onto the (G, K, 3) contacts of G grasps (thumb first) sweep no
    point of another object (:func:`_strokes_clear_of_others`)."""
    ends, outward = _stroke_ends(positions, radius)
    clear = strokes_clear_of_others(ends, outward, radius, CLOSING_STROKE_M, obstacles, object_id)
    return clear.reshape(positions.shape[:2]).all(axis=1)


def _levelled(gripper: GripperSpec, side, up: np.ndarray) -> bool:
    """Whether rim contacts are moved level with the others (:func:`_off_the_rim`): not when
    several fingers are spread along a vertical axis (a standing object), one above the other."""
    return len(gripper.fingers) == 1 or abs(float(side.axis @ up)) < SPREAD_VERTICAL_COS


def _stroke_filter(ts, features, gripper: GripperSpec, params: DetectParams, plane, intrinsics, rejected: dict, obstacles=None, object_id: int = 0, level: bool = True, slopes: bool = False):
    """Drop the ranked tuples whose fingertip strokes would start in the table, or meet the
    object itself well before their contacts (:func:`_strokes_own_clear`), or, with
    ``intrinsics`` (given for an object cut by the image border), start outside the image (and,
    with ``check_occluders``, behind another object); and, with ``slopes`` (the frame is wide
    against the normals' neighbourhood) and a table, those whose every side contact faces up,
    or every one down, too steeply for the squeeze to hold (:func:`_squeeze_holds`).

    The hand closes along its mean line (:func:`_stroke_starts`), with rim contacts moved down as
    :func:`_off_the_rim` will move them. Returns the surviving :class:`TupleScores` (None if none)
    and, when none survives, why.
    """
    occluders = obstacles is not None and params.object.check_occluders
    idx = np.c_[ts.thumb, ts.fingers]
    positions, moved = _off_the_rim(features.points[idx], features.normals[idx], features.up, params.object.rim_drop_m, plane, gripper.tip_size_m, level)
    radius = 0.5 * gripper.tip_size_m
    keep = np.ones(idx.shape[0], dtype=bool)
    reason = ""
    if plane is not None:
        keep = _strokes_clear(positions, plane, radius)
        rejected["table"] += int((~keep).sum())
        if not keep.any():
            reason = "every grasp's fingertip stroke would start in the table"
    if keep.any():
        clear = _strokes_own_clear(positions[keep], features, radius, plane)
        rejected["self"] += int((~clear).sum())
        keep[np.flatnonzero(keep)[~clear]] = False
        if not keep.any() and not reason:
            reason = "every grasp's fingertip stroke would pass through the object itself before its contact"
    if (intrinsics is not None or occluders) and keep.any() and camera_outside(features):
        starts = _stroke_starts(positions[keep], radius).reshape(-1, 3)
        unseen = np.zeros(starts.shape[0], dtype=bool)
        if intrinsics is not None:
            unseen |= outside_view(starts, intrinsics)
        if occluders:
            unseen |= hidden_by_others(starts, obstacles, object_id)
        seen = ~unseen.reshape(-1, idx.shape[1]).any(axis=1)
        rejected["occluded"] += int((~seen).sum())
        keep[np.flatnonzero(keep)[~seen]] = False
        if not keep.any():
            reason = "every grasp's fingertip stroke would start in space the camera did not see (outside the image), where the object may go on"
    if keep.any() and plane is not None and slopes:
        friction = _friction(params, gripper)
        holds = _squeeze_holds(features.normals[idx[keep]], moved[keep] > 0, features.up, friction)
        rejected["slope"] += int((~holds).sum())
        keep[np.flatnonzero(keep)[~holds]] = False
        if not keep.any():
            limit = np.degrees(np.arctan(friction)) + SLOPE_MARGIN_DEG
            reason = (
                f"{SLOPE_REASON} {limit:.0f} degrees (the friction angle at friction {friction:g}, plus "
                f"{SLOPE_MARGIN_DEG:g}): a level squeeze would press the object into the table, or lift it out of the hand, and it would slip"
            )
    if not keep.any():
        return None, reason
    if keep.all():
        return ts, ""
    return dataclasses.replace(ts, thumb=ts.thumb[keep], fingers=ts.fingers[keep], score=ts.score[keep], terms=ts.terms[keep]), ""


def _friction(params: DetectParams, gripper: GripperSpec) -> float:
    """The friction coefficient of the run: ``params.friction`` (``--friction``), else the gripper's."""
    return params.friction if params.friction is not None else gripper.friction


def _squeeze_holds(normals: np.ndarray, moved: np.ndarray, up: np.ndarray, friction: float) -> np.ndarray:
    """(G,) whether the (G, K, 3) contact normals of G grasps let a level squeeze lift the object.

    A fingertip pressing on a surface that faces up by more than the friction angle can only
    push the object down (its force lies in its friction cone about the inward normal), and on
    one that faces down that steeply only up. When every side contact faces up that much (an
    upside-down bowl, a dome), nothing holds the object against lifting: the squeeze presses it
    into the table and it slips out upwards; when every one faces down that much (a flared
    bowl's outside, upright), the squeeze pushes it up out of the hand.
    Rim contacts (normals facing up by more than 60 degrees) and contacts ``moved`` (G, K) down
    the side by :func:`_off_the_rim` touch a surface their normal may not describe: they are
    left out, and a grasp without other contacts is kept. (On a uniform slope a moved upper-edge
    contact still faces up as steeply: a frustum with a rim contact on its flat top keeps its
    grasps: a known gap, docs/algorithm.md "Slopes".)"""
    rise = normals @ up  # sine of each normal's tilt above the table plane
    limit = np.sin(np.arctan(friction) + np.radians(SLOPE_MARGIN_DEG))
    side = (rise <= RIM_NORMAL_UP_COS) & ~moved
    return ~side.any(axis=1) | (side & (np.abs(rise) <= limit)).any(axis=1)


def _side_reason(frame, side, side_index: int, stroke_reason: str, counts: dict[str, int]) -> str:
    """Why one side of one frame has no tuple."""
    if stroke_reason:
        return f"{frame.name}: {stroke_reason}"
    if side.reason:
        return side.reason
    if not side.complete:
        hit = [what for key, what in (("table", "the table"), ("objects", "another object"), ("self", "the object beside its contact")) if counts.get(key)]
        what = " or ".join(hit) if hit else "the table or another object"
        return f"{frame.name}: every candidate's fingertip would hit {what}"
    return f"{frame.name}: no feasible finger tuple with the thumb on side {_SIDE_NAMES[side_index]}"


def _search_side(feats, frame, gripper, side_index, object_params, outline_side, params, plane, obstacles, object_id,
                 intrinsics, weights, tol, heights, rejected, side_masks, timer):
    """Candidates, fingertip checks and ranking with the thumb on one side of one frame:
    ``(side, scores or None, stroke filter reason, tip-check counts, clear)``, where ``clear``
    (or None: no other object, or ``keep_colliding``) says which of the scores' tuples sweep
    no other object (:func:`_strokes_clear_of_others`); the counters of
    ``rejected`` (the pass's own dict) are incremented."""
    with timer("candidates"):
        side = side_candidates(feats, frame, gripper, side_index, object_params, outline_side)
        masks, counts = _tip_checks(feats, side, gripper, plane, obstacles, object_id)
        side_masks[id(side)] = masks  # --keep-colliding marks grasps with these later
        if not params.keep_colliding:
            side = dataclasses.replace(
                side, thumb=side.thumb[masks[0]], fingers=tuple(f[m] for f, m in zip(side.fingers, masks[1:]))
            )
            for key in counts:
                rejected[key] += counts[key]
        rejected["opening"] += _opening_rejections(feats, side, gripper)
    with timer("ranking"):
        ts = rank_side(feats, side, gripper, weights, tol, params.object.closing_tilt_max_deg, heights)
        stroke_reason, clear = "", None
        if ts is not None and not params.keep_colliding:
            # Normals estimated over a ball small against the object tell its sides' slope; over
            # one as wide as a banana's section they are smoothed over its top and do not.
            slopes = frame.width >= SLOPE_WIDTH_RADII * normal_radius(feats.leaf, params.object)
            level = _levelled(gripper, side, feats.up)
            ts, stroke_reason = _stroke_filter(ts, feats, gripper, params, plane, intrinsics, rejected, obstacles, object_id, level, slopes)
            if ts is not None and obstacles is not None:
                clear = _strokes_clear_of_others(ts, feats, gripper, params, plane, obstacles, object_id, level)
                rejected["others"] += int((~clear).sum())
    return side, ts, stroke_reason, counts, clear


def grasp_object(
    cloud: np.ndarray,
    up: np.ndarray | None,
    gripper: GripperSpec,
    weights: RankingWeights,
    params: DetectParams,
    object_id: int = 0,
    timer: _Timer | None = None,
    plane: np.ndarray | None = None,
    obstacles: Obstacles | None = None,
    intrinsics=None,
) -> ObjectResult:
    """Features, candidates, checks, ranking, pose and quality of one object cluster of (K, 3) points (m).

    ``plane`` (4,) and ``obstacles`` enable the fingertip checks against the table and the other
    objects; ``obstacles`` the check that fingertips start in front of other objects (with
    ``check_occluders``). With the camera's ``intrinsics`` (an :class:`io.Intrinsics`), an object
    cut by the image border is closed across its primary frame or a round section only, and its
    fingertip strokes must start inside the image. Returns an :class:`ObjectResult` with up to ``params.top_k`` grasps (distinct
    thumbs, non-maximum suppressed), or status ``"no_grasp"`` and the reason.
    """
    from .quality import QualityParams, grasp_quality, torque_scale

    timer = timer or _Timer()
    with timer("features"):
        features = object_features(cloud, up, gripper.tip_size_mm, params.object)
    # An object cut by the image border has an unknown extent: its secondary frames close along
    # it, towards where the image cuts it, so only the primary frame is tried, any frame across
    # a round section (a can's: its width is the fitted circle's, wherever it is cut), and, for
    # a standing one, any frame across the faces its side normals vote for (cut_box_faces: a
    # box's sides are its faces whatever the border hides).
    # Only its fingertip strokes must start inside the image: one wholly in view does not go on
    # outside it, and keeps the grasps it would have in a wider image.
    cut = intrinsics is not None and camera_outside(features) and bool(outside_view(cloud, intrinsics).any())
    view = intrinsics if cut else None
    with timer("features"):
        frames = iter_grasp_frames(features, params.object, cut)  # built as the search asks for them
        box_faces = cut_box_faces(features, params.object) if cut and features.upright else []

    def across_cut_box(frame) -> bool:
        """A frame across a face of a standing box the border cuts (``features._closings`` lists
        both after the line of sight: the border may shorten either side as seen)."""
        return any(abs(float(frame.closing @ f)) > SAME_CLOSING_COS for f in box_faces)

    extent = float(np.linalg.norm(cloud.max(axis=0) - cloud.min(axis=0)))
    tol = params.object.aperture_tolerance_factor * features.leaf
    up_vec = features.up
    reasons: list[str] = []
    rejected = {"table": 0, "objects": 0, "self": 0, "opening": 0, "approach": 0, "occluded": 0, "slope": 0, "others": 0}
    side_masks: dict[int, list[np.ndarray]] = {}
    found, used_frame, sides, scores, used_feats = [], None, [], [], features
    fallback = None  # (tuples, frame, sides, scores, features, rejected) of the first frame whose every tuple sweeps another object
    swept = not params.keep_colliding  # the tuples in ``found`` are known to sweep no other object
    # Quality decides the order with --sort-by closure or epsilon: evaluate a wider pool then.
    pool = params.top_k * (QUALITY_POOL if params.sort_by != "score" else 1)
    # The thumb near the grasping plane first (both sides); then the paper's whole neighbourhood
    # of radius Gr, when the band has no tuple, or fewer distinct grasps than asked for
    # (alternatives ranked after the band's). ``rejected`` counts the last pass.
    low_round = None  # the reason when the object is too low for a tip to reach a round section's widest line
    bands = (params.object.thumb_band_m, np.inf) if np.isfinite(params.object.thumb_band_m) else (np.inf,)
    if plane is not None and not params.keep_colliding:
        top = float(np.percentile(signed_distance(cloud, plane), 99))
        need = 0.5 * gripper.tip_size_m + TABLE_CLEARANCE_M
        if top < need + params.object.rim_drop_m:  # every tip touching its side, below the rim, would sink into the table
            reasons.append(
                f"object too low for the fingertips: its top is {top * 1000:.1f} mm above the table, "
                f"a {gripper.tip_size_mm:g} mm tip's centre must be {need * 1000:.1f} mm up and "
                f"{params.object.rim_drop_m * 1000:.1f} mm below the rim"
            )
            frames = iter(())
        elif top < 2.0 * need:
            low_round = (
                f"object too low for the fingertips: its {{name}} section is round and its top is {top * 1000:.1f} mm above "
                f"the table; a {gripper.tip_size_mm:g} mm tip's centre must be {need * 1000:.1f} mm up, above the widest "
                f"line of a round section lower than {2 * need * 1000:.1f} mm, where the squeeze presses it into the table"
            )
    skipped_cut = False
    # A frame without a grasp is tried again: on its observed points alone (``bare``: without
    # the completion), then with its grasping plane where the whole hand finds the object
    # (``moved``). Neither is tried again in turn.
    retry: list = []
    wide = False  # the frame is a too-wide one's, moved
    windows = [(-0.25 * gripper.tip_size_m, 0.25 * gripper.tip_size_m)] + [(f.aperture_lo - tol, f.aperture_hi + tol) for f in gripper.fingers]

    def queue_moved(frame, why: str, wide: bool) -> None:
        """Retry ``frame`` with its plane where the whole hand finds the object, if that is
        elsewhere (not for an object cut by the image border, whose extent is unknown)."""
        if cut:
            return
        with timer("features"):
            position = hand_position(features, frame, windows, gripper.max_opening_m)
        if position is not None:
            log.debug("object %d: %s frame %s, its plane to move %+.1f mm along the axis", object_id, frame.name, why, 1000.0 * (position - frame.middle))
            retry.append((lambda f=frame, x=position: shifted_frame(features, f, x, params.object), False, True, wide))

    def queue_straddles(frame) -> None:
        """Retry ``frame``, after its moved plane, with the fingers' side where they meet the
        object, side A first (:func:`features.straddle_frame`, built when its turn comes; not for
        an object cut by the image border)."""
        if cut:
            return
        for side in (1, 0):  # the retry list is a stack: side A is tried first
            retry.append((lambda f=frame, s=side: straddle_frame(features, f, windows, gripper.max_opening_m, gripper.tip_size_m, s), False, True, True))

    while True:
        with timer("features"):
            if retry:  # built only when its turn comes: the one before may find the grasp
                build, bare, moved, wide = retry.pop()
                frame = build()
                if frame is None:  # nothing to retry after all
                    continue
            else:
                frame, bare, moved, wide = next(frames, None), False, False, False
        if frame is None:
            break
        if cut and frame.name != "primary" and not across_cut_box(frame):
            with timer("features"):
                round_section = section_diameter(features, frame) is not None
            if not round_section:
                skipped_cut = True
                continue
        if frame.width > gripper.max_opening_m:
            with timer("features"):  # completed wider than the opening: the observed part may still fit...
                seen = observed_frame(features, frame, params.object)
                if seen is not None and MIN_WIDTH_M <= seen.width <= gripper.max_opening_m:
                    # ...unless the section is round and wider than the opening: its observed part is a chord
                    round_width = section_diameter(features, frame)
                    if round_width is None or round_width <= gripper.max_opening_m:
                        frame, bare = seen, True
        # A too-wide frame's moved plane (``wide``) says nothing of the object: its first plane's "exceeds" does.
        note = _unrecorded if wide else reasons.append
        if frame.width > gripper.max_opening_m:
            note(f"{frame.name} width {frame.width:.3f} m exceeds the gripper's max opening {gripper.max_opening_m} m")
            if not bare and not moved:  # it may fit elsewhere along its axis (a cross's arm), or the fingers straddle a part of it
                queue_straddles(frame)
                queue_moved(frame, "wider than the opening", wide=True)
            continue
        if frame.width < MIN_WIDTH_M:
            note(f"{frame.name} width {frame.width * 1000:.1f} mm: the object is too thin to grasp")
            continue
        if low_round is not None:  # set only with a plane and without keep_colliding
            with timer("features"):
                round_section = section_diameter(features, frame) is not None
            if round_section:  # a tip closing along the table would touch it above its widest line
                note(low_round.format(name=frame.name))
                continue
        frame_sides, frame_scores, frame_reasons = [], [], []  # the debug view's: the first pass that has tuples
        tried = dict.fromkeys(rejected, 0)
        # The frame's tuples as the search keeps them without the sweep past other objects
        # (``found`` holds those that clear them): the grasps of the object when no frame has a clear one.
        legacy, legacy_open = [], True
        with timer("candidates"):
            feats, outline_side = with_outline(features, frame, params.object)
            heights = signed_distance(feats.points, plane) if plane is not None else None
        for tier, band in enumerate(bands):
            if found and _enough(found, feats, gripper, pool):
                break
            legacy_open = legacy_open and not (legacy and _enough(legacy, feats, gripper, pool))
            object_params = dataclasses.replace(params.object, thumb_band_m=band)
            tried = dict.fromkeys(rejected, 0)
            pass_sides, pass_scores, pass_reasons = [], [], []
            # The wider pass only adds alternatives that score no higher than the band's, so
            # that the grasps stay ordered by score and the best keeps its thumb in the band.
            ceiling = -max(item[1] for item in found) if found else np.inf
            legacy_ceiling = -max(item[1] for item in legacy) if legacy else np.inf
            for side_index in (0, 1):
                side, ts, stroke_reason, counts, clear = _search_side(
                    feats, frame, gripper, side_index, object_params, outline_side,
                    params, plane, obstacles, object_id, view, weights, tol, heights, tried, side_masks, timer,
                )
                pass_sides.append(side)
                pass_scores.append(ts)
                if ts is None:
                    pass_reasons.append(_side_reason(frame, side, side_index, stroke_reason, counts))
                    continue
                known_thumbs = {(item[2], item[3]) for item in found}  # a wider pass repeats the band's thumbs
                legacy_thumbs = {(item[2], item[3]) for item in legacy}
                for g in range(ts.thumb.size):
                    key, score = (side_index, int(ts.thumb[g])), float(ts.score[g])
                    item = (tier, -score, side_index, key[1], g, ts, side, frame)
                    if legacy_open and score <= legacy_ceiling and key not in legacy_thumbs:
                        legacy.append(item)
                    if (clear is None or clear[g]) and score <= ceiling and key not in known_thumbs:
                        found.append(item)
            if not any(t is not None for t in frame_scores):  # the debug view shows the first pass with tuples
                frame_sides, frame_scores, frame_reasons = pass_sides, pass_scores, pass_reasons
        for key in rejected:
            rejected[key] += tried[key]
        for reason in frame_reasons:
            note(reason)
        if used_frame is None or found:
            used_frame, sides, scores, used_feats = frame, frame_sides, frame_scores, feats
        if found:
            break
        if legacy and fallback is None:
            fallback = (legacy, frame, frame_sides, frame_scores, feats, dict(rejected))
        if not bare and not moved:
            # The plane may lie where the object narrows (a screwdriver's, between handle and shaft).
            queue_moved(frame, "without a grasp", wide=False)

            def observed(f=frame):
                """The completion may have misplaced the unseen side (a mirror plane off the true
                one); not for a round section, whose observed part is a chord."""
                seen = observed_frame(features, f, params.object)
                return seen if seen is None or section_diameter(features, f) is None else None

            retry.append((observed, True, False, False))
    if not found and fallback is not None:
        # Every grasp's stroke sweeps another object (or a part of this one the view split
        # off): the first frame's, as the search keeps them without the sweep, rather than none.
        found, used_frame, sides, scores, used_feats, rejected = fallback
        fallback, swept = None, False
        log.debug("object %d: every grasp's fingertip stroke sweeps another object; kept the first frame's", object_id)
    debug = ObjectDebug(features=used_feats if used_frame is not None else features, frame=used_frame, sides=tuple(sides), scores=tuple(scores))
    features_object = features
    features = used_feats if used_frame is not None else features
    common = dict(
        id=object_id,
        n_points=int(cloud.shape[0]),
        centroid=features_object.centroid,
        major_axis=features_object.major_axis,
        extent_m=extent,
        debug=debug,
    )
    if not found:
        log.debug("object %d: no grasp; every frame's reason: %s", object_id, "; ".join(reasons))
        reason = _no_grasp_reason(reasons)
        if skipped_cut:
            reason += "; the object is cut by the image border, so its other frames that are not round (closing along it, where its extent is unknown) were not tried"
        return ObjectResult(status="no_grasp", reason=reason, grasps=(), rejected=rejected, **common)
    names = [gripper.thumb_name] + [f.name for f in gripper.fingers]
    quality_params = QualityParams(
        friction=_friction(params, gripper),
        contact_model=params.contact_model,
        patch_radius_m=PATCH_RADIUS_FRACTION * gripper.tip_size_m,
    )
    lam = torque_scale(cloud, features.centroid)
    total_weight = sum(weights.as_tuple())
    while True:  # the clear tuples; if none survives the approach check, the fallback's
        # the sweep is measured for the flag only where the search did not already
        candidates = _candidates(found, features, gripper, params, plane, None if swept else obstacles, object_id, side_masks, rejected, up_vec, lam, quality_params, pool, timer)
        if candidates or fallback is None:
            break
        found, used_frame, sides, scores, used_feats, rejected = fallback
        fallback, features, swept = None, used_feats, False
        debug = ObjectDebug(features=used_feats, frame=used_frame, sides=tuple(sides), scores=tuple(scores))
        common["debug"] = debug
    if params.sort_by == "closure":  # planned force closure first, each group by score
        candidates.sort(key=lambda c: not c[10].force_closure)  # stable: each group stays in score order
    if params.sort_by == "epsilon":  # epsilon as written (6 decimals): its last bits are Qhull's round-off
        candidates.sort(key=lambda c: (-round(float(c[10].epsilon), 6), c[0], c[1], c[2]))
    grasps = []
    for rank, (neg_score, side_index, thumb, g, ts, frame, pos, nrm, pose, free, quality, observed) in enumerate(candidates[: params.top_k]):
        fingers_mean = pos[1:].mean(axis=0)
        grasps.append(
            Grasp(
                rank=rank,
                score=-neg_score,
                score_normalized=-neg_score / total_weight,
                terms=dict(zip(TERM_NAMES, ts.terms[g])),
                contacts=tuple(Contact(names[j], tuple(pos[j]), tuple(nrm[j]), bool(observed[j])) for j in range(len(names))),
                width_m=float(np.linalg.norm(fingers_mean - pos[0])),
                hypothesis=frame.name,
                thumb_side=_SIDE_NAMES[side_index],
                pose=pose,
                collision_free=free,
                quality=quality,
            )
        )
    if not grasps:
        return ObjectResult(status="no_grasp", reason="every grasp would approach from under the table", grasps=(), rejected=rejected, **common)
    return ObjectResult(status="ok", reason="", grasps=tuple(grasps), rejected=rejected, **common)


def _unrecorded(reason: str) -> None:
    """A reason left out of an object's (a moved too-wide frame's)."""


def _no_grasp_reason(reasons: list[str]) -> str:
    """The reason an object without a grasp reports, of every frame's: what rules the object out
    for this hand first (a finger's aperture beyond it, too low, sides too steep); then why a frame
    that fits the opening failed (the fingertips' checks, no feasible tuple); a frame too wide or
    too thin only when every frame is."""
    decisive = [r for r in reasons if "too small" in r or "too low" in r or SLOPE_REASON in r]
    fitting = [r for r in reasons if "exceeds" not in r and "too thin" not in r]
    return (decisive or fitting or reasons or ["no grasp hypothesis"])[0]


def _candidates(found, features, gripper: GripperSpec, params: DetectParams, plane, obstacles, object_id: int, side_masks: dict,
                rejected: dict, up_vec: np.ndarray, lam: float, quality_params, pool: int, timer) -> list[tuple]:
    """The grasps of the found tuples, best first and non-maximum suppressed to ``pool``:
    contacts moved off rims, pose, the ``collision_free`` flag and quality. A tuple whose hand
    would approach from under the table is dropped (``rejected["approach"]``). ``collision_free``
    is false for a grasp whose fingertips fail a check that ``--keep-colliding`` let through, or,
    with ``obstacles``, whose strokes sweep another object's points (the fallback's grasps, kept
    only when no grasp of the object clears them, or any with ``--keep-colliding``)."""
    from .quality import grasp_quality

    found = sorted(found, key=_order)
    kept = _nms(_positions(features, found), gripper.tip_size_m, pool)
    radius = 0.5 * gripper.tip_size_m
    candidates = []
    with timer("quality"):
        for i in kept:
            _, neg_score, side_index, thumb, g, ts, side, frame = found[i]
            idx = np.r_[thumb, ts.fingers[g]]
            nrm = features.normals[idx]
            pos, moved = _off_the_rim(features.points[idx], nrm, up_vec, params.object.rim_drop_m, plane, gripper.tip_size_m, _levelled(gripper, side, up_vec))
            pose = hand_pose(pos, frame.approach, up_vec, params.pose_convention)
            if pose.approach @ up_vec > 1e-6:
                rejected["approach"] += 1
                continue
            collision_free = True
            if params.keep_colliding:
                masks = side_masks[id(side)]
                sets = [side.thumb, *side.fingers]
                collision_free = all(bool(m[np.searchsorted(s_, v)]) for m, s_, v in zip(masks, sets, idx))
                if plane is not None:
                    collision_free = collision_free and bool(_strokes_clear(pos[None], plane, radius)[0])
            quality = grasp_quality(pos, nrm, features.centroid, lam, quality_params)
            observed = ~features.predicted[idx] if features.predicted is not None else np.ones(idx.size, dtype=bool)
            observed &= moved <= OBSERVED_GAP_M  # moved further down an unseen side: not an observed point
            if obstacles is not None:  # a stroke past a neighbour
                collision_free = collision_free and bool(_contacts_clear_of_others(pos[None], radius, obstacles, object_id)[0])
            candidates.append((neg_score, side_index, thumb, g, ts, frame, pos, nrm, pose, collision_free, quality, observed))
    return candidates


_SEEN_THROUGH_INSET_M = 0.02  # a line of sight must cross the table this far inside its outline


def _seen_through(plane: Plane, points: np.ndarray) -> np.ndarray:
    """(M,) whether the line of sight from the origin to each (M, 3) point on the plane's far
    side crosses the plane inside the table (its inliers' hull shrunk by 2 cm): a camera at the
    origin could not have seen the point through the table."""
    n, d = plane.normal, float(plane.coefficients[3])
    denom = points @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -d / denom  # the crossing is t * point, between the origin and the point for t in (0, 1)
    crossing = points * t[:, None]
    between = np.isfinite(t) & (t > 0) & (t < 1)
    return between & plane.footprint_inside(np.where(between[:, None], crossing, 0.0), -_SEEN_THROUGH_INSET_M)


def _organised(scene: Scene) -> bool:
    """Whether the points know their pixels on a grid of known size (a depth image, an organised
    cloud): one pixel per point, each on the grid (a negative index would wrap round the image)."""
    pixels, intrinsics = scene.pixels, scene.intrinsics
    return (
        pixels is not None
        and intrinsics is not None
        and pixels.shape[0] == scene.points.shape[0]
        and (pixels.size == 0 or 0 <= int(pixels.min()) <= int(pixels.max()) < intrinsics.width * intrinsics.height)
    )


def _veil_finder(points: np.ndarray, scene: Scene, params: DetectParams):
    """A function of (M,) indices into ``points`` (the candidates above the table) giving the
    mixed pixels among them, (M,) bool, and their veils' near and far ends as (V, 2) positions
    in the same indices (-1 for an end not among them): ``filtering.veil_points``."""
    n = points.shape[0]

    def find(idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        where = np.zeros(n, dtype=bool)
        where[idx] = True
        veil, ends = veil_points(points, scene.pixels, scene.intrinsics.width, scene.intrinsics.height, params.veil, where)
        position = np.full(n + 1, -1, dtype=np.int64)  # the last entry maps -1 to -1
        position[idx] = np.arange(idx.size)
        return veil[idx], position[ends]  # veil's points are all among idx, in index order like ends

    return find


def _above(
    kept: np.ndarray, plane: Plane | None, params: DetectParams, cluster_params, timer, veils=None
) -> tuple[np.ndarray, list, int, np.ndarray]:
    """The points standing on the plane (indices into ``kept``), their clusters, how many were
    dropped as noise, and the mixed pixels that went to no cluster (positions in the first).

    ``veils``, for a frame whose sensor makes mixed pixels, is a function of the indices into
    ``kept`` giving their mixed pixels and veils' ends (:func:`_veil_finder`): the points are then
    clustered without them, and each goes to the cluster of its nearest point afterwards."""
    with timer("plane"):
        if plane is not None:
            height = signed_distance(kept, plane.coefficients)
            cand_idx = np.flatnonzero((height > params.plane.min_height) & (height < params.plane.max_height))
        else:
            cand_idx = np.arange(kept.shape[0])
    with timer("cluster"):
        if veils is None:
            table = plane.coefficients if plane is not None else None
            clusters, n_small = euclidean_clusters(kept[cand_idx], cluster_params, table)
            return cand_idx, clusters, n_small, np.zeros(0, dtype=np.int64)
        mask, ends = veils(cand_idx)
        cloud = kept[cand_idx]
        clusters, n_small = _solid_clusters(cloud, mask, ends, cluster_params, plane)
        clusters, strays = _with_mixed(cloud, mask, clusters, cluster_params.tolerance)
        clusters.sort(key=lambda c: (-c.n_points, int(c.indices[0])))  # largest first, ties by their smallest index
    return cand_idx, clusters, n_small, strays


_FOOT_NOISE_SAMPLE = 20_000  # the table's noise is measured on at most this many inliers


def _with_feet(
    objects: list, kept: np.ndarray, filtered: np.ndarray, n_scene: int, plane: Plane, params: DetectParams
) -> list:
    """The objects with their feet in their ``indices`` (:func:`cluster.foot_owners`): the
    points of the band-pass box (``kept``, scene indices ``filtered`` of a scene of ``n_scene``
    points) within ``plane.min_height`` of the table, above the table's noise (the
    ``cluster.foot_quantile`` of its inliers' distances), and under an object's lowest
    clustered points (within ``cluster.foot_reach`` of one along the table). The plane's band
    takes the bottom centimetre of every object's sides; an object's segmentation holds them,
    its grasp search (done) does not."""
    inliers = np.flatnonzero(plane.inliers)
    if inliers.size == 0:
        return objects
    height = signed_distance(kept, plane.coefficients)
    # the noise on at most _FOOT_NOISE_SAMPLE inliers, evenly spaced (their quantile to 0.1 mm)
    sample = inliers[:: -(-inliers.size // _FOOT_NOISE_SAMPLE)]
    floor = float(np.quantile(np.abs(height[sample]), params.cluster.foot_quantile))
    min_height, tolerance = params.plane.min_height, params.cluster.tolerance
    # the feet and the objects' points above them
    band = np.flatnonzero((height > floor) & (height <= min_height + tolerance))
    owner_of = np.full(n_scene, -1, dtype=np.int64)
    for k, obj in enumerate(objects):
        owner_of[obj.indices] = k
    at = filtered[band]
    owner = owner_of[at]
    flat = project_2d(take_rows(kept, band), plane.coefficients)
    feet = foot_owners(flat, height[band], owner, floor, min_height, tolerance, params.cluster.foot_reach)
    added = np.flatnonzero((feet >= 0) & (owner < 0))
    if added.size == 0:
        return objects
    log.debug("%d foot points below %.1f mm joined their objects (the table's noise: %.1f mm)",
              added.size, 1000.0 * min_height, 1000.0 * floor)
    order = np.argsort(feet[added], kind="stable")
    starts = np.searchsorted(feet[added][order], np.arange(len(objects) + 1))
    by_object = [at[added[order[starts[k]:starts[k + 1]]]] for k in range(len(objects))]
    return [
        dataclasses.replace(obj, indices=np.sort(np.concatenate([obj.indices, foot])), foot=np.sort(foot))
        if foot.size else obj
        for obj, foot in zip(objects, by_object)
    ]


def _table_points(filtered: np.ndarray, plane: Plane | None, objects) -> np.ndarray:
    """The scene indices of the table: the plane's inliers but the objects' feet, which lie in
    its band too (``plane.n_inliers`` in the output counts the fit's inliers, feet included)."""
    if plane is None:
        return np.zeros(0, dtype=np.int64)
    inliers = filtered[plane.inliers]
    feet = [o.foot for o in objects if o.foot is not None and o.foot.size]
    return np.setdiff1d(inliers, np.concatenate(feet), assume_unique=True) if feet else inliers


def _maybe_welded(result: ObjectResult, cluster: Cluster, cluster_params, gripper: GripperSpec) -> bool:
    """Whether an object without a grasp may be two welded together: it is larger than the
    hand opens (whatever stopped its grasp search), or a cluster too large to be an object but
    not more than twice as large (a table top stays one)."""
    if result.status == "ok":
        return False
    if cluster.status != "ok":
        return result.extent_m <= 2.0 * cluster_params.max_extent and cluster.n_points <= cluster_params.max_points
    return "exceeds the gripper's max opening" in result.reason or result.extent_m > gripper.max_opening_m


VEIL_SPLIT_SHARE = 0.15  # the second piece of a cluster split without its mixed pixels holds at least this share of it


def _solid_clusters(
    points: np.ndarray, mask: np.ndarray, ends: np.ndarray, cluster_params, plane: Plane | None
) -> tuple[list[Cluster], int]:
    """(M, 3) points clustered without their mixed pixels ``mask`` (M,), whose veils' near and
    far ends ``ends`` (V, 2) are positions in ``points`` (-1 elsewhere). Returns the clusters
    (``indices`` positions among the points not in ``mask``) and how many were dropped as noise."""
    solid = np.flatnonzero(~mask)
    position = np.full(mask.size + 1, -1, dtype=np.int64)  # the last entry maps -1 to -1
    position[solid] = np.arange(solid.size)
    links = position[ends]
    links = links[(links >= 0).all(axis=1)]
    return euclidean_clusters(points[solid], cluster_params, plane.coefficients if plane is not None else None, links)


def _with_mixed(
    points: np.ndarray, mask: np.ndarray, clusters: list[Cluster], tolerance: float
) -> tuple[list[Cluster], np.ndarray]:
    """The clusters of :func:`_solid_clusters` with each mixed pixel given to the cluster of its
    nearest other point within ``tolerance`` (the edge it blurs). Returns them (``indices``
    sorted positions in ``points``, in the same order) and the mixed pixels that went to none
    (the middle of a long veil, or beside noise only: no object's surface, and no obstacle either)."""
    solid, mixed = np.flatnonzero(~mask), np.flatnonzero(mask)
    owner = np.full(solid.size + 1, -1, dtype=np.int64)  # the last entry: no neighbour found
    for k, c in enumerate(clusters):
        owner[c.indices] = k
    if mixed.size and solid.size:
        tree = cKDTree(points[solid], balanced_tree=False, compact_nodes=False)
        _, nearest = tree.query(points[mixed], distance_upper_bound=tolerance)
        mixed_owner = owner[nearest]
    else:
        mixed_owner = np.full(mixed.size, -1, dtype=np.int64)
    clusters = [
        dataclasses.replace(c, indices=np.sort(np.concatenate([solid[c.indices], mixed[mixed_owner == k]])))
        for k, c in enumerate(clusters)
    ]
    return clusters, mixed[mixed_owner < 0]


def _veil_free_pieces(
    members: np.ndarray, mask: np.ndarray, ends: np.ndarray, points: np.ndarray, cluster_params, plane: Plane | None
) -> tuple[list[Cluster], np.ndarray] | None:
    """A cluster without a grasp clustered again without its mixed pixels.

    ``members`` (M,) are its points (indices into ``points``), ``mask`` (M,) its mixed pixels,
    ``ends`` (V, 2) their veils' near and far ends as positions in ``members`` (-1 elsewhere).
    Returns, when there are at least two pieces and the second largest holds at least
    ``VEIL_SPLIT_SHARE`` of the cluster's points, the pieces (their ``indices`` sorted subsets of
    ``members``, their status that of the new clustering; the mixed pixels as
    :func:`_with_mixed` gives them) and the mixed pixels that went to none; else None.
    """
    if not mask.any():
        return None
    cloud = points[members]
    clusters, _ = _solid_clusters(cloud, mask, ends, cluster_params, plane)
    if len(clusters) < 2 or clusters[1].n_points < VEIL_SPLIT_SHARE * members.size:  # largest first
        return None  # one object and a part of it (an inside, a handle, a rim) more often than two
    pieces, strays = _with_mixed(cloud, mask, clusters, cluster_params.tolerance)
    return [dataclasses.replace(c, indices=members[c.indices]) for c in pieces], members[strays]


def _split_by_veils(members: list, retry: list, veils, points: np.ndarray, cluster_params, plane: Plane | None):
    """:func:`_veil_free_pieces` for each cluster ``retry`` lists (positions in ``members``, each
    a sorted index array into ``points``), from one search for mixed pixels over all of them.
    Returns ``{position: pieces}`` and the mixed pixels that went to no piece."""
    union = np.sort(np.concatenate([members[k] for k in retry]))
    mask, ends = veils(union)
    row = np.cumsum(mask) - 1  # the row of ``ends`` of each mixed pixel
    local = np.full(union.size + 1, -1, dtype=np.int64)  # union positions to a cluster's positions; -1 stays -1
    pieces, strays = {}, []
    for k in retry:
        at = np.searchsorted(union, members[k])
        here = mask[at]
        if not here.any():
            continue
        local[at] = np.arange(at.size)
        split = _veil_free_pieces(members[k], here, local[ends[row[at[here]]]], points, cluster_params, plane)
        local[at] = -1
        if split is not None:
            pieces[k] = split[0]
            strays.append(split[1])
    return pieces, np.concatenate(strays) if strays else np.zeros(0, dtype=np.int64)


def _raised_support(kept: np.ndarray, cand_idx: np.ndarray, clusters: list, plane: Plane, params: DetectParams, seed: int) -> Plane | None:
    """A table seen with the floor around it: the floor is the dominant plane and the table one
    cluster too large to be an object. A plane fitted to such a cluster that is parallel to the
    dominant one (within ``support_angle_deg``), at least ``support_min_height`` above it, and
    covers at least ``support_area`` m^2 (more than any face a gripper could span) is the
    support instead, unless the clusters standing on the dominant plane outside its footprint
    hold more points than those under it (inside the footprint and below it: a table's legs);
    of several, the one with the most inliers. Returns it (inliers over ``kept``), or None. A table top more than
    ``max_height`` above the floor is never a cluster, so it is not found here."""
    cos_max = np.cos(np.radians(params.plane.support_angle_deg))
    found = []
    for cluster in clusters:
        if cluster.status == "ok":
            continue
        idx = cand_idx[cluster.indices]
        upper = fit_plane(kept[idx], params.plane, seed)
        if upper is None or float(upper.normal @ plane.normal) < cos_max or upper.hull_2d is None:
            continue
        rise = float(np.median(signed_distance(kept[idx[upper.inliers]], plane.coefficients)))
        if rise < params.plane.support_min_height or upper.area < params.plane.support_area:
            continue
        found.append((upper, idx))
    # Only if what else stands on the dominant plane stands mostly under the raised surface (a
    # table's legs: inside its footprint and below it): objects beside it (a table's objects,
    # with a crate or a chair seat behind them) say the dominant plane is the support. By
    # points, so that a sliver of a few hundred points at the floor's far edge does not outvote
    # the legs; what stands on the raised surface itself does not count either way.
    others = [c for c in clusters if c.status == "ok"]
    centres = np.array([kept[cand_idx[c.indices]].mean(axis=0) for c in others]).reshape(-1, 3)
    sizes = np.array([c.n_points for c in others], dtype=np.int64)

    def under(surface: Plane) -> bool:
        inside = surface.footprint_inside(centres, params.plane.hull_margin)
        below = inside & (signed_distance(centres, surface.coefficients) < 0)  # not what stands on it
        return int(sizes[~inside].sum()) <= int(sizes[below].sum())

    found = [f for f in found if not others or under(f[0])]
    if not found:
        return None
    upper, idx = max(found, key=lambda f: f[0].n_inliers)
    inliers = np.zeros(kept.shape[0], dtype=bool)
    inliers[idx[upper.inliers]] = True
    return dataclasses.replace(upper, inliers=inliers)


def detect(
    scene: Scene | str | Path | np.ndarray,
    gripper: GripperSpec | str | Path | dict = DEFAULT_GRIPPER,
    seed: int = 0,
    params: DetectParams | None = None,
) -> DetectResult:
    """Find the objects of a scene and rank grasps for each.

    Parameters
    ----------
    scene : Scene, path or (N, 3) array
        See :func:`geograspevo.load_scene`.
    gripper : GripperSpec, shipped name, YAML path or dict
    seed : int
        Seeds RANSAC; the same input and seed give the same result.
    params : DetectParams, optional

    Raises
    ------
    InputError, ConfigError, GeometryError
        Bad input, configuration, or a scene with no usable points.
    """
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ConfigError(f"seed: expected a non-negative integer, got {seed!r}")
    if params is not None and not isinstance(params, DetectParams):
        raise ConfigError(f"params: expected DetectParams or None, got {type(params).__name__}")
    timer = _Timer()
    total_start = time.perf_counter()
    with timer("load"):
        scene = load_scene(scene)
        gripper = load_gripper(gripper)
    params = params or DetectParams()
    weights = params.weights or gripper.weights or RankingWeights()
    warnings: list[str] = []
    points = scene.points
    if points.shape[0] == 0:
        raise GeometryError("the scene has no finite points", source=scene.path)

    veils = None
    everywhere = False  # whether the sensor makes mixed pixels: every cluster is formed without them
    sensor = None  # the sensor test's (bridged, steps), for the output
    with timer("filter"):
        if np.mean(points[:, 2] <= 0) > _BEHIND_CAMERA_FRACTION:
            warnings.append("points lie behind the camera (z <= 0): not a camera-frame cloud, band-pass and cluster split skipped")
            filtered = np.arange(points.shape[0])
            camera_frame = False
        else:
            filtered = np.flatnonzero(band_pass(points, params.filter))
            camera_frame = True
            if _organised(scene) and params.veil.enabled:  # a depth image's mixed pixels join objects to what lies behind them
                veils = _veil_finder(points, scene, params)
                intr = scene.intrinsics
                bridged, steps = mixed_pixel_steps(points, scene.pixels, intr.width, intr.height, params.veil)
                everywhere = (
                    bridged > 0
                    and bridged >= params.veil.sensor_min_bridged
                    and bridged >= params.veil.sensor_share * (bridged + steps)
                )
                sensor = (bridged, steps)
                if everywhere:
                    log.info("%d of %d depth steps bridged by mixed pixels: clustering without them",
                             bridged, bridged + steps)
    if filtered.size == 0:
        raise GeometryError(
            f"no point lies inside the band-pass box (x {params.filter.x_min}..{params.filter.x_max}, "
            f"y {params.filter.y_min}..{params.filter.y_max}, z {params.filter.z_min}..{params.filter.z_max} m)",
            source=scene.path,
            hint="check the units (metres) or widen the box with --box",
        )
    kept = points[filtered]
    cluster_params = params.cluster
    if camera_frame is False and cluster_params.split:  # the split orients normals towards the camera
        cluster_params = dataclasses.replace(cluster_params, split=False)
    with timer("plane"):
        plane = fit_plane(kept, params.plane, seed)
        if plane is None:
            warnings.append("no dominant plane found: every point is treated as object")
    solid_veils = (lambda at, find=veils: find(filtered[at])) if everywhere else None
    cand_idx, clusters, n_small, strays = _above(kept, plane, params, cluster_params, timer, solid_veils)
    if plane is not None and any(c.status != "ok" for c in clusters):
        with timer("plane"):
            support = _raised_support(kept, cand_idx, clusters, plane, params, seed)
        if support is not None:
            warnings.append(
                "a large horizontal surface lies above the dominant plane (a table on a visible floor): "
                "it is the support, and what stands below it is ignored"
            )
            plane = support
            cand_idx, clusters, n_small, strays = _above(kept, plane, params, cluster_params, timer, solid_veils)
    if plane is not None and scene.kind != "rgbd" and not any(c.status == "ok" for c in clusters):
        # Nothing stands on the origin's side of the plane: if something stands on the other
        # and the origin could not see it (every line of sight crosses the table), the origin
        # is no viewpoint (a world or robot frame with z up, its origin below the table) and
        # the table's top faces away from it. A depth image's origin is its camera.
        flat_params = dataclasses.replace(cluster_params, split=False)  # the split needs a camera
        flipped = plane.flipped()
        f_idx, f_clusters, f_small, f_strays = _above(kept, flipped, params, flat_params, timer)
        f_ok = [c for c in f_clusters if c.status == "ok"]
        if f_ok and _seen_through(plane, np.array([kept[f_idx[c.indices]].mean(axis=0) for c in f_ok])).all():
            warnings.append(
                "nothing stands on the plane's side towards the origin, objects stand on the other: "
                "the origin is not the camera (a world frame?), so the plane's normal points away from it"
            )
            plane, cand_idx, clusters, n_small, strays = flipped, f_idx, f_clusters, f_small, f_strays
            veils, everywhere = None, False  # the origin is no camera: no line of sight to judge a veil by
    up = plane.normal if plane is not None else None
    if n_small:
        log.info("%d clusters below %d points dropped as noise", n_small, params.cluster.min_points)
    n_off_table = 0
    on_table = list(clusters)
    if plane is not None and clusters:  # one footprint test for all the cluster centres
        centres = np.array([points[filtered[cand_idx[c.indices]]].mean(axis=0) for c in clusters])
        on_table = [c for c, inside in zip(clusters, plane.footprint_inside(centres, params.plane.hull_margin)) if inside]
    n_off_table = len(clusters) - len(on_table)
    step = max(1, cand_idx.size // _MAX_OBSTACLE_POINTS)

    def build_obstacles(owned: list, dropped: np.ndarray) -> Obstacles:
        """The fingertip obstacles: every ``step``-th point above the table but the ``dropped``
        ones (positions in ``cand_idx``: mixed pixels that went to no object, the middle of a
        veil, nothing a fingertip meets), owned by object k where ``owned[k]`` (positions in
        ``cand_idx``) holds it."""
        owner = np.full(cand_idx.size, -1, dtype=np.int64)
        for k, at in enumerate(owned):
            owner[at] = k
        sub = np.arange(0, cand_idx.size, step)
        if dropped.size:
            gone = np.zeros(cand_idx.size, dtype=bool)
            gone[dropped] = True
            sub = sub[~gone[sub]]
        return Obstacles.build(plane.coefficients if plane is not None else None, kept[cand_idx[sub]], owner[sub])

    with timer("cluster"):
        obstacles = build_obstacles([c.indices for c in on_table], strays)

    def object_result(cluster: Cluster, idx: np.ndarray, object_id: int, obstacles: Obstacles) -> ObjectResult:
        cloud = points[idx]
        if cluster.status != "ok":
            return ObjectResult(
                id=object_id,
                n_points=int(idx.size),
                centroid=cloud.mean(axis=0),
                major_axis=None,
                extent_m=float(np.linalg.norm(cloud.max(axis=0) - cloud.min(axis=0))),
                status="no_grasp",
                reason=f"cluster too large to be an object: {cluster.reason}",
                grasps=(),
                indices=idx,
            )
        result = grasp_object(
            cloud, up, gripper, weights, params, object_id, timer,
            plane=plane.coefficients if plane is not None else None, obstacles=obstacles, intrinsics=scene.intrinsics,
        )
        return dataclasses.replace(result, indices=idx)

    members = [filtered[cand_idx[c.indices]] for c in on_table]  # sorted, as cluster indices are
    objects = [object_result(c, idx, k, obstacles) for k, (c, idx) in enumerate(zip(on_table, members))]
    retry = [k for k, o in enumerate(objects) if _maybe_welded(o, on_table[k], cluster_params, gripper)]
    # A cluster without a grasp may be two objects welded by mixed pixels (a frame clustered
    # without them has none left to retry).
    if veils is not None and retry and not everywhere:
        with timer("cluster"):
            pieces, strays = _split_by_veils(members, retry, veils, points, cluster_params, plane)
            if pieces and plane is not None:  # a piece must stand on the table like any cluster
                for k in list(pieces):
                    centres = np.array([points[c.indices].mean(axis=0) for c in pieces[k]])
                    inside = plane.footprint_inside(centres, params.plane.hull_margin)
                    if not inside.any():  # the cluster stood on the table; none of its pieces does
                        del pieces[k]
                        continue
                    n_off_table += int((~inside).sum())
                    pieces[k] = [c for c, keep in zip(pieces[k], inside) if keep]
        if pieces:
            log.info("%d clusters without a grasp split where mixed pixels joined them", len(pieces))
            entries = [(k, piece) for k in range(len(objects)) for piece in (pieces[k] if k in pieces else [None])]
            entries.sort(key=lambda e: -(objects[e[0]].n_points if e[1] is None else e[1].n_points))  # largest first, stable
            with timer("cluster"):
                position = np.full(points.shape[0], -1, dtype=np.int64)
                position[filtered[cand_idx]] = np.arange(cand_idx.size)
                owned = [on_table[k].indices if piece is None else position[piece.indices] for k, piece in entries]
                obstacles = build_obstacles(owned, position[strays])
            objects = [
                dataclasses.replace(objects[k], id=new_id) if piece is None else object_result(piece, piece.indices, new_id, obstacles)
                for new_id, (k, piece) in enumerate(entries)
            ]
    if plane is not None and objects and params.cluster.foot_quantile is not None:
        with timer("cluster"):
            objects = _with_feet(objects, kept, filtered, points.shape[0], plane, params)
    if n_off_table:
        log.info("%d clusters off the table's footprint ignored", n_off_table)
    if not objects:
        warnings.append("no object found above the plane")
    timer.ms["total"] = (time.perf_counter() - total_start) * 1000.0
    for stage in ("features", "candidates", "ranking", "quality"):
        timer.ms.setdefault(stage, 0.0)
    source = {"path": scene.path, "kind": scene.kind, "n_points": scene.n_points, "n_raw": scene.n_raw}
    if sensor is not None:
        source["mixed_pixels"] = {"bridged": sensor[0], "steps": sensor[1], "clustered_without": everywhere}
    return DetectResult(
        input=source,
        gripper={
            "name": gripper.name,
            "n_fingers": gripper.n_fingers,
            "tip_size_mm": gripper.tip_size_mm,
            "max_opening_m": gripper.max_opening_m,
            "fingers": [gripper.thumb_name] + [f.name for f in gripper.fingers],
        },
        seed=int(seed),
        params={
            "weights": weights.to_dict(),
            "top_k": params.top_k,
            "sort_by": params.sort_by,
            "pose_convention": params.pose_convention,
            "keep_colliding": params.keep_colliding,
            "contact_model": params.contact_model,
            "friction": _friction(params, gripper),
            "filter": dataclasses.asdict(params.filter),
            "veil": dataclasses.asdict(params.veil),
        },
        plane=plane.to_dict() if plane is not None else None,
        objects=tuple(objects),
        timing_ms=dict(timer.ms),
        warnings=tuple(warnings),
        scene=scene,
        filtered=filtered,
        plane_inliers=_table_points(filtered, plane, objects),
        plane_model=plane,
    )

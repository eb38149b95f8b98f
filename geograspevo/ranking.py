"""Ranking: the paper's R = GP + SP = w1 r1 + w2 r2 + w3 r3 + w4 r4 + w5 r5 over finger tuples.

Every term is in [0, 1] with 1 best (docs/algorithm.md defines each). The score of a tuple
is a sum of per-contact terms and of thumb-finger pair terms, so the best tuple for each thumb
candidate is found exactly by dynamic programming over the fingers in their order along the
hand (only neighbouring fingers constrain each other: they must be one tip apart), at cost
``O(T * sum_k C_k * C_k+1)`` instead of ``O(T * prod_k C_k)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .candidates import SideCandidates
from .collision import CLOSING_STROKE_M, TABLE_CLEARANCE_M
from .features import ObjectFeatures
from .gripper import GripperSpec
from .params import RankingWeights

__all__ = ["TupleScores", "rank_side", "tuple_terms", "CURVATURE_RANGE_FLOOR"]

CURVATURE_RANGE_FLOOR = 0.01  # per-set curvature normalisation never divides by less than this
MIN_CONTACT_GAP_M = 0.002  # a thumb and a finger closer than this would be one contact
JAW_SKEW_MAX_DEG = 10.0  # one opposing finger: the jaws' line at most this far off square across the object...
JAW_SKEW_SLACK_M = 0.001  # ...give or take this along the spread axis (docs/algorithm.md, section 5)


@dataclass(frozen=True, eq=False)
class TupleScores:
    """The best tuple for each thumb candidate of one side.

    ``thumb`` (T,) and ``fingers`` (T, N) index ``features.points`` (fingers in gripper order);
    ``score`` (T,) is R; ``terms`` (T, 5) are r1..r5.
    """

    thumb: np.ndarray
    fingers: np.ndarray
    score: np.ndarray
    terms: np.ndarray


def _curvature_term(values: np.ndarray, pool: np.ndarray) -> np.ndarray:
    """r2 of curvatures ``values``, normalised by the range of their candidate set's ``pool``."""
    if pool.size == 0:
        return values
    span = max(float(pool.max() - pool.min()), CURVATURE_RANGE_FLOOR)
    return 1.0 - (values - pool.min()) / span


def _linearity_term(points: np.ndarray, origin: np.ndarray, axis: np.ndarray, radius: float) -> np.ndarray:
    d = points - origin
    lateral = np.linalg.norm(d - np.outer(d @ axis, axis), axis=1)
    return 1.0 - np.clip(lateral / max(radius, 1e-9), 0.0, 1.0)


def _closing_lines(d: np.ndarray, axis: np.ndarray, one_finger: bool) -> np.ndarray:
    """Unit lines (..., 3) along which thumb-finger pairs ``d = finger - thumb`` (..., 3) are
    judged: across the object (the component orthogonal to the spread ``axis``) for spread
    fingers; with one opposing finger the whole line, which the hand closes along itself
    (docs/algorithm.md, r1)."""
    line = d if one_finger else d - (d @ axis)[..., None] * axis
    return line / np.maximum(np.linalg.norm(line, axis=-1), 1e-12)[..., None]


def _distance_term(offset: np.ndarray, spec, n_fingers: int) -> np.ndarray:
    """r4 for one finger of ``n_fingers``: how far out in its range |offset| is (1 at the range's
    far end); 1 with one opposing finger, which has nothing to spread (docs/algorithm.md, r4)."""
    lo, hi = spec.aperture_lo, spec.aperture_hi
    if n_fingers == 1:
        return np.ones_like(offset)
    near = 0.0 if lo <= 0.0 <= hi else min(abs(lo), abs(hi))
    far = max(abs(lo), abs(hi))
    if far - near < 1e-12:
        return np.ones_like(offset)
    return np.clip((np.abs(offset) - near) / (far - near), 0.0, 1.0)


def _unary(features: ObjectFeatures, side: SideCandidates, idx: np.ndarray, line: np.ndarray, curv: np.ndarray) -> np.ndarray:
    """(M, 3) per-contact terms r2, r3, r5 for the voxels ``idx`` of one candidate set."""
    r2 = _curvature_term(curv, curv)
    r3 = np.abs(features.normals[idx] @ side.closing)
    r5 = _linearity_term(features.points[idx], line, side.axis, side.radius)
    return np.stack([r2, r3, r5], axis=1)


def _pair(
    features: ObjectFeatures, side: SideCandidates, thumb: np.ndarray, finger: np.ndarray, spec, gripper: GripperSpec,
    tol: float, max_tilt_sin: float, heights: np.ndarray | None = None, square: bool = False,
):
    """Pair terms r1, r4 (T, C) and feasibility (T, C) of thumb candidates against one finger's.

    With ``square`` (one opposing finger only), a pair is also infeasible when its line runs more
    than ``JAW_SKEW_MAX_DEG`` off square across the object: its offset along the spread axis
    exceeds ``tan(JAW_SKEW_MAX_DEG)`` times its distance across, plus ``JAW_SKEW_SLACK_M``.

    With ``heights`` (the height of every point above the table), a pair is also infeasible when
    the start of either tip's closing stroke along the pair's line (``CLOSING_STROKE_M`` plus a
    tip radius back from its contact: a tilted line runs lower there) is within
    ``TABLE_CLEARANCE_M`` of the table.
    """
    pt, pf = features.points[thumb], features.points[finger]
    nt, nf = features.normals[thumb], features.normals[finger]
    d = pf[None, :, :] - pt[:, None, :]
    offset = d @ side.axis
    dist = np.linalg.norm(d, axis=2)
    line = _closing_lines(d, side.axis, len(gripper.fingers) == 1)  # antipodality, tilt and stroke are judged on it
    anti = 0.5 * (np.clip(-(line * nt[:, None, :]).sum(2), 0, 1) + np.clip((line * nf[None, :, :]).sum(2), 0, 1))
    feasible = (
        (np.abs(line @ features.up) <= max_tilt_sin)
        & (offset >= spec.aperture_lo - tol)
        & (offset <= spec.aperture_hi + tol)
        & (dist <= gripper.max_opening_m)
        & (dist >= MIN_CONTACT_GAP_M)
        & (d @ side.closing > 0)
    )
    if square:
        across = np.linalg.norm(d - offset[..., None] * side.axis, axis=2)
        feasible &= np.abs(offset) <= np.tan(np.radians(JAW_SKEW_MAX_DEG)) * across + JAW_SKEW_SLACK_M
    if heights is not None:
        radius = 0.5 * gripper.tip_size_m
        rise = (CLOSING_STROKE_M + radius) * (line @ features.up)  # (T, C): how much the line rises over a stroke
        floor = radius + TABLE_CLEARANCE_M
        feasible &= (heights[thumb][:, None] - rise >= floor) & (heights[finger][None, :] + rise >= floor)
    return anti, _distance_term(offset, spec, len(gripper.fingers)), feasible


def rank_side(
    features: ObjectFeatures,
    side: SideCandidates,
    gripper: GripperSpec,
    weights: RankingWeights,
    tol: float,
    max_tilt_deg: float = 10.0,
    heights: np.ndarray | None = None,
) -> TupleScores | None:
    """Score the best tuple per thumb candidate of one side, exactly; None if no tuple is feasible.

    Parameters
    ----------
    tol : float
        Metres by which aperture ranges (and the one-tip gap between neighbouring fingers) are
        relaxed, to allow for the voxel grid.
    max_tilt_deg : float
        The line from the thumb to each finger across the object (its component orthogonal to
        the spread axis; with one opposing finger the whole line) may rise or fall at most this
        angle from the table's plane: a hand closes parallel to the table, not from the top of an
        object to its bottom.
    heights : (M,) float, optional
        Height of each of ``features.points`` above the table (m): tips whose closing stroke
        would start in or near the table make a tuple infeasible (see :func:`_pair`).

    A gripper with one opposing finger (parallel jaws) first takes only the pairs square across
    the object (``square`` in :func:`_pair`), and every feasible pair only when none of those is.
    """
    if not side.complete:
        return None
    if len(gripper.fingers) == 1:
        squared = _rank_side(features, side, gripper, weights, tol, max_tilt_deg, heights, square=True)
        if squared is not None:
            return squared
    return _rank_side(features, side, gripper, weights, tol, max_tilt_deg, heights)


def _rank_side(
    features: ObjectFeatures,
    side: SideCandidates,
    gripper: GripperSpec,
    weights: RankingWeights,
    tol: float,
    max_tilt_deg: float,
    heights: np.ndarray | None,
    square: bool = False,
) -> TupleScores | None:
    """:func:`rank_side` with the square-pairs rule on or off."""
    w1, w2, w3, w4, w5 = weights.as_tuple()
    max_tilt_sin = float(np.sin(np.radians(max_tilt_deg)))
    n = len(gripper.fingers)
    n_contacts = n + 1
    thumb = side.thumb
    curv = features.curvature
    ut = _unary(features, side, thumb, side.thumb_line, curv[thumb])
    thumb_value = (ut @ np.array([w2, w3, w5])) / n_contacts
    order = sorted(range(n), key=lambda k: (gripper.fingers[k].aperture_mid, k))
    pair_value = {}
    for k in order:
        idx = side.fingers[k]
        uf = _unary(features, side, idx, side.finger_line, curv[idx])
        anti, dist_term, feasible = _pair(features, side, thumb, idx, gripper.fingers[k], gripper, tol, max_tilt_sin, heights, square)
        value = (w1 * anti + w4 * dist_term) / n + (uf @ np.array([w2, w3, w5]))[None, :] / n_contacts
        pair_value[k] = np.where(feasible, value, -np.inf)
    # Dynamic programming from the last finger (along the axis) back to the first.
    best_value = pair_value[order[-1]]
    choices = []
    for pos in range(n - 2, -1, -1):
        k, nxt = order[pos], order[pos + 1]
        along_k = features.points[side.fingers[k]] @ side.axis
        along_n = features.points[side.fingers[nxt]] @ side.axis
        compat = (along_n[None, :] - along_k[:, None]) >= gripper.tip_size_m - tol
        cand = np.where(compat[None, :, :], best_value[:, None, :], -np.inf)  # (T, Ck, Cn)
        arg = np.argmax(cand, axis=2)
        best_value = pair_value[k] + np.take_along_axis(cand, arg[:, :, None], axis=2)[:, :, 0]
        choices.append(arg)
    first = np.argmax(best_value, axis=1)
    total = thumb_value + best_value[np.arange(thumb.size), first]
    ok = np.isfinite(total)
    if not ok.any():
        return None
    # Backtrack the chosen finger of each position.
    picks = np.zeros((thumb.size, n), dtype=np.int64)
    current = first
    picks[:, order[0]] = side.fingers[order[0]][current]
    for step, arg in enumerate(reversed(choices)):
        current = arg[np.arange(thumb.size), current]
        picks[:, order[step + 1]] = side.fingers[order[step + 1]][current]
    thumb_ok, picks_ok = thumb[ok], picks[ok]
    terms = tuple_terms(features, side, gripper, thumb_ok, picks_ok)
    score = terms @ np.array(weights.as_tuple())
    return TupleScores(thumb=thumb_ok, fingers=picks_ok, score=score, terms=terms)


def tuple_terms(
    features: ObjectFeatures, side: SideCandidates, gripper: GripperSpec, thumb: np.ndarray, fingers: np.ndarray
) -> np.ndarray:
    """(G, 5) terms r1..r5 of G tuples: ``thumb`` (G,) and ``fingers`` (G, N) voxel indices.

    The curvature normalisation uses each candidate set's range, as the paper prescribes.
    """
    pts, nrm, curv = features.points, features.normals, features.curvature
    g, n = fingers.shape
    pt, nt = pts[thumb], nrm[thumb]
    pf, nf = pts[fingers], nrm[fingers]
    d = pf - pt[:, None, :]
    offset = d @ side.axis
    u = _closing_lines(d, side.axis, n == 1)
    anti = 0.5 * (np.clip(-(u * nt[:, None, :]).sum(2), 0, 1) + np.clip((u * nf).sum(2), 0, 1))
    r1 = anti.mean(axis=1)

    c_thumb = _curvature_term(curv[thumb], curv[side.thumb])
    c_fing = np.stack([_curvature_term(curv[fingers[:, k]], curv[side.fingers[k]]) for k in range(n)], axis=1)
    r2 = (c_thumb + c_fing.sum(axis=1)) / (n + 1)
    r3 = (np.abs(nt @ side.closing) + np.abs(nf @ side.closing).sum(axis=1)) / (n + 1)
    r4 = np.stack([_distance_term(offset[:, k], gripper.fingers[k], n) for k in range(n)], axis=1).mean(axis=1)
    l_thumb = _linearity_term(pt, side.thumb_line, side.axis, side.radius)
    l_fing = _linearity_term(pf.reshape(-1, 3), side.finger_line, side.axis, side.radius).reshape(g, n)
    r5 = (l_thumb + l_fing.sum(axis=1)) / (n + 1)
    return np.clip(np.stack([r1, r2, r3, r4, r5], axis=1), 0.0, 1.0)

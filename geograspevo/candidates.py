"""Object stage, part 2: thumb and finger candidates (paper eq. 2 and 3, Fig. 3c and 3d)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .features import GraspFrame, ObjectFeatures
from .gripper import GripperSpec
from .params import ObjectParams

__all__ = ["SideCandidates", "grasp_radius", "side_candidates"]

FACING_THUMB_COS = 0.2  # finger candidates whose normal faces the thumb more than this are dropped


@dataclass(frozen=True, eq=False)
class SideCandidates:
    """Candidates with the thumb on one side of the object (``thumb_side`` 0 = A, 1 = B).

    ``closing`` points from the thumb's side to the fingers' side; ``axis`` is the hand's
    finger-spread axis (``approach x closing``), along which aperture offsets are measured.
    ``thumb`` and each entry of ``fingers`` (gripper order) index ``features.points``.
    ``thumb_line`` and ``finger_line`` are the points the linearity lines pass through
    (parallel to ``axis``). ``reason`` says why a set is empty ("" when none is).
    """

    thumb_side: int
    closing: np.ndarray
    axis: np.ndarray
    thumb: np.ndarray
    fingers: tuple[np.ndarray, ...]
    radius: float
    thumb_line: np.ndarray
    finger_line: np.ndarray
    reason: str = ""

    @property
    def complete(self) -> bool:
        return self.thumb.size > 0 and all(f.size > 0 for f in self.fingers)


def grasp_radius(tip_size_mm: float, width: float) -> float:
    """Thumb neighbourhood radius: ``Gr = 2 Gts / 1000`` (eq. 2), or ``0.7 w / 2`` if ``w < 2 Gr`` (eq. 3)."""
    radius = 2.0 * tip_size_mm / 1000.0
    return 0.7 * width / 2.0 if width < 2.0 * radius else radius


def _lateral(points: np.ndarray, origin: np.ndarray, axis: np.ndarray) -> np.ndarray:
    d = points - origin
    return np.linalg.norm(d - np.outer(d @ axis, axis), axis=1)


def side_candidates(
    features: ObjectFeatures,
    frame: GraspFrame,
    gripper: GripperSpec,
    thumb_side: int,
    params: ObjectParams = ObjectParams(),
    outline_side: np.ndarray | None = None,
) -> SideCandidates:
    """Thumb candidates around the initial point of ``thumb_side`` and finger candidates opposite.

    Thumb: voxels within ``Gr`` of the initial point, on its side of the object, whose normal
    is within ``params.neighbour_normal_max_deg`` of the initial voxel's, and within
    ``params.thumb_band_m`` of the grasping plane (the mean of the two initial points along
    ``axis``; ``inf``: the paper's ``Gr`` ball alone). The seed itself is always kept. A side is
    its outline points (``outline_side``) when given, else the half of the object on that side
    of the centroid. Finger k: voxels on the
    opposite side, within ``Gr`` of the line through the opposite initial point along ``axis``,
    whose normal does not face the thumb, and whose position along ``axis`` can
    be reached from some thumb candidate with an offset in finger k's aperture range (widened by
    ``params.aperture_tolerance_factor`` voxel leaves).
    """
    other = 1 - thumb_side
    sign = -1.0 if thumb_side == 0 else 1.0  # side A is the low end of frame.closing
    closing = -sign * frame.closing  # from the thumb's side towards the fingers
    axis = np.cross(frame.approach, closing)
    axis /= np.linalg.norm(axis)
    radius = grasp_radius(gripper.tip_size_mm, max(frame.width, 0.0))
    cos_max = np.cos(np.radians(params.neighbour_normal_max_deg))
    pts, nrm = features.points, features.normals
    if outline_side is None:  # every point may be a candidate
        outline = {0: np.ones(pts.shape[0], dtype=bool), 1: np.ones(pts.shape[0], dtype=bool)}
    else:
        outline = {side: outline_side == side for side in (0, 1)}
    if outline_side is None:  # a side is a half of the object, split at its centroid
        across = (pts - features.centroid) @ frame.closing
        side_of = np.where(across < 0, 0, 1)
    else:  # a side is its outline points (each slab's own extremes): a curved object's centroid
        side_of = np.where(outline_side == 1, 1, 0)  # may lie beyond both extremes of a slab

    seed = int(frame.initial_voxel[thumb_side])
    if outline_side is not None and outline[thumb_side].any():
        # The seed (the thumb's reference normal) is the side's outline point nearest the initial
        # point: the nearest voxel may lie on the top face, turned away from every outline normal.
        ring = np.flatnonzero(outline[thumb_side])
        seed = int(ring[np.argmin(np.linalg.norm(pts[ring] - frame.initial[thumb_side], axis=1))])
    near = np.asarray(features.tree.query_ball_point(frame.initial[thumb_side], radius), dtype=np.int64)
    keep = near[(side_of[near] == thumb_side) & (nrm[near] @ nrm[seed] >= cos_max) & outline[thumb_side][near]]
    plane = float(np.mean(frame.initial @ axis))  # the grasping plane's position along the spread axis
    keep = keep[np.abs(pts[keep] @ axis - plane) <= params.thumb_band_m]
    thumb = np.union1d(keep, [seed]) if side_of[seed] == thumb_side and outline[thumb_side][seed] else keep
    if thumb.size > params.max_candidates:
        d = np.linalg.norm(pts[thumb] - frame.initial[thumb_side], axis=1)
        thumb = np.sort(thumb[np.argsort(d, kind="stable")[: params.max_candidates]])

    opposite = frame.initial[other]
    base = np.flatnonzero(
        (side_of == other)
        & (_lateral(pts, opposite, axis) <= radius)
        & (nrm @ closing >= -FACING_THUMB_COS)
        & outline[other]
    )
    thumb_along = (pts[thumb] - features.centroid) @ axis if thumb.size else np.zeros(0)
    base_along = (pts[base] - features.centroid) @ axis
    tol = params.aperture_tolerance_factor * features.leaf
    fingers, reason = [], ""
    for finger in gripper.fingers:
        if thumb.size == 0:
            fingers.append(np.zeros(0, dtype=np.int64))
            continue
        lo = thumb_along.min() + finger.aperture_lo - tol
        hi = thumb_along.max() + finger.aperture_hi + tol
        inside = (base_along >= lo) & (base_along <= hi)
        chosen = base[inside]
        if chosen.size > params.max_candidates:
            target = thumb_along.mean() + finger.aperture_mid
            d = np.abs(base_along[inside] - target)
            chosen = np.sort(chosen[np.argsort(d, kind="stable")[: params.max_candidates]])
        if chosen.size == 0 and not reason:
            extent = np.ptp(base_along) if base_along.size else 0.0
            if base_along.size and base_along.min() < lo and base_along.max() > hi:  # points on both sides of the range
                reason = (
                    f"no candidate for finger {finger.name!r}: the object's far side has no observed point in its "
                    f"aperture [{finger.aperture_lo:g}, {finger.aperture_hi:g}] m along the object's axis "
                    f"(a gap in the view or a hole in the object; extent {extent:.3f} m on the fingers' side)"
                )
            else:
                reason = (
                    f"no candidate for finger {finger.name!r}: its aperture "
                    f"[{finger.aperture_lo:g}, {finger.aperture_hi:g}] m along the object's axis falls outside "
                    f"the object (extent {extent:.3f} m on the fingers' side): object too small for this gripper"
                )
        fingers.append(chosen)
    if thumb.size == 0:
        reason = "no thumb candidate on this side"
    union = np.unique(np.concatenate(fingers)) if any(f.size for f in fingers) else np.zeros(0, dtype=np.int64)
    thumb_line = pts[thumb].mean(axis=0) if thumb.size else frame.initial[thumb_side]
    finger_line = pts[union].mean(axis=0) if union.size else opposite
    return SideCandidates(
        thumb_side=thumb_side,
        closing=closing,
        axis=axis,
        thumb=thumb,
        fingers=tuple(fingers),
        radius=float(radius),
        thumb_line=thumb_line,
        finger_line=finger_line,
        reason=reason,
    )

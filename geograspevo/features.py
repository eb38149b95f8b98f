"""Object stage, part 1: voxelisation, normals, curvature, centroid, axes and the grasping plane.

Follows section II-B of the paper; where the paper is open the choices are documented in
docs/algorithm.md (initial points, slice, axis signs).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from .geometry import SightLines, ball_covariances, fit_circle, orthonormal_axes, unit, voxel_representatives
from .params import ObjectParams

__all__ = ["ObjectFeatures", "GraspFrame", "object_features", "grasp_frames", "iter_grasp_frames", "observed_frame", "with_outline", "outline_points", "camera_outside", "section_diameter", "normal_radius", "face_radius"]

log = logging.getLogger(__name__)

_MAX_NORMAL_POINTS = 30_000  # support points used for normal estimation, at most
NORMAL_SUPPORT_PER_RADIUS = 12.0  # the normal support is thinned to one point per (radius / this) cube
AXIS_TIE = 1e-6  # |axis . up| below this: the axis lies in the table plane
_EXTREME_QUANTILE = 0.01  # initial points: this quantile of the slice along the closing axis
STRAIGHT_ROUND_SHARE = 0.1  # a lying object seen along its footprint's long side is a straight cylinder when its points lie this close to one circle (median, share of the radius)
STRAIGHT_ROUND_REFIT = 2.0  # a refit keeps the points within this many median distances of the last circle
STRAIGHT_ROUND_REFITS = 2  # refits for a round body's axis (_resting_axis)
STRAIGHT_ROUND_HOPELESS = 3.0  # no (further) refit when a circle's median distance exceeds this many times the limit
PROTRUSION_SHARE = 0.15  # a point this share of a lying round body's radius outside its circle is a handle's (or a spout's)...
HANDLE_SECTOR_DEG = 20.0  # ...when 19 in 20 such points lie within this of their mean direction, seen along the axis...
HANDLE_REACH_SHARE = 0.3  # ...and one in ten stands out by at least this share of the radius
HANDLE_MIN_POINTS = 10  # ...and there are at least this many (a mug's handle: about 90 of the 1,500 sampled points)
HANDLE_SAMPLE_POINTS = 1500  # the handle and round-body fits use about this many of the cloud's points
HANDLE_UP_DEG = 30.0  # a lying round body's handle within this of the table normal does not count in its height, nor move its grasping plane
NARROWEST_NEW_DEG = 10.0  # the footprint's narrowest width is a frame of its own unless a closing lies within this of it
BOX_FOOTPRINT_FILL = 0.9  # a standing object whose footprint hull fills this much of its bounding rectangle is a box
FOOT_SKIRT_M = 0.015  # above the cluster's lowest point (the 1 cm cut): the slivers joined at an object's foot reach 2.5 cm
FOOT_SKIRT_MIN_POINTS = 10
FOOT_SKIRT_MIN_SHARE = 0.25  # ... and at least this share of the voxels lie above the skirt
_MAX_SHADOW_POINTS = 20_000  # observed points used by the hidden-side visibility check
_SHADOW_NEIGHBOURS = 16  # lines of sight compared per completed point
_SHADOW_ANGLE_VOXELS = 0.5  # a completed point's line of sight: within this many voxel leaves at the object's range
ROUND_RMS_SHARE = 0.05  # a slice is round when its points lie within this RMS share of a circle's radius...
ROUND_RMS_FLOOR_M = 0.0015  # ...or within this (the sensor's noise; a pen's section is smaller than its noise allows)...
ROUND_MIN_ARC_DEG = 90.0  # ...and cover at least this arc of it
ROUND_BODY_PAIRS = 20_000  # normal pairs voting for a lying round body's axis (_round_body_axis), about
ROUND_BODY_MAX_NORMALS = 2_000  # ...from at most this many normals (every k-th beyond)
ROUND_BODY_MIN_TURN_DEG = 20.0  # a pair votes when its two normals lie at least this far apart...
ROUND_BODY_LEVEL_DEG = 15.0  # ...and its axis (n_i x n_j) lies within this of the table plane
ROUND_BODY_WINDOW_DEG = 5  # the axis is the direction with the most level votes within this either side...
ROUND_BODY_MIN_SHARE = 0.25  # ...holding at least this share of the level votes...
ROUND_BODY_RIVAL = 0.7  # ...and more than 1 / this times the votes of any direction ROUND_BODY_APART_DEG from it
ROUND_BODY_APART_DEG = 30
ROUND_BODY_OFF_UP_DEG = 20.0  # only normals at least this far from the table normal vote (not a top face's)
ROUND_BODY_NEW_DEG = 10.0  # it replaces the footprint's or PCA axis when it lies further than this from it
SAME_CLOSING_COS = 0.9998  # cos(1 deg): two closings this close are one
FACE_LEVEL_DEG = 20.0  # a lying object's side faces: normals within this of the table plane (_face_axis)...
FACE_WINDOW_DEG = 4  # ...vote for their direction modulo 90 degrees; a face direction is the window this either side with the most...
FACE_MIN_SHARE = 0.5  # ...holding at least this share of them...
FACE_MIN_NORMALS = 30  # ...of at least this many
FACE_NEW_DEG = 10.0  # the nearer face direction replaces the PCA axis when that lies further than this from both
TAPER_DIRECTIONS = 2000  # a lying tapered body's axis (_taper_axis): candidate directions over a hemisphere...
TAPER_TOLERANCE_DEG = 2.0  # ...each the densest band of normals n . a this wide either side of a value...
TAPER_MIN_SHARE = 0.35  # ...holding at least this share of the distinct side normals...
TAPER_HALF_ANGLE_DEG = (8.0, 30.0)  # ...at a half-angle in this range (a cylinder's is 0: the round-body vote's; a bowl on its rim 36 to 40)...
TAPER_MIN_ARC_DEG = 80.0  # ...spread round the axis over at least this arc...
TAPER_MAX_GAP_DEG = 10.0  # ...with no gap wider than this (a box's three faces lie on a cone about its diagonal)...
TAPER_RISE_DEG = 10.0  # ...and the axis falling towards the apex within this of the half-angle: resting on its side
TAPER_DISTINCT = 0.05  # side normals closer than this (on a grid of unit vectors) count once: a flat base is one
TAPER_VOTERS = 150  # at most this many of them (every k-th) vote for the direction; all of them refine it and decide
PCA_AMBIGUOUS_RATIO = 0.5  # a footprint whose PCA spreads this much across as along has no PCA axis to trust...
FACE_PEAK_APART_DEG = 15  # ...and its axis is the direction of a side face, or at right angles to one (the most level normals within this either side...
FACE_PEAK_SHARE = 0.1  # ...and at least this share of them...
FACE_FLAT_SHARE = 0.5  # ...and of those within FACE_PEAK_APART_DEG: a flat face, not a round wall), whose middle section is narrowest...
NARROW_SHARE = 0.75  # ...when that is narrower than this share of the PCA axis's...
NARROW_SLICE_M = 0.01  # ...each section the points within this of the plane through the middle of the extent (as the grasping slice)
HAND_BIN_M = 0.002  # a moved grasping plane (hand_position): the object's section measured in slabs this thick along the axis...
HAND_MIN_MOVE_M = 0.01  # ...and the plane moves only this far or further...
HAND_NEAR_BEST = 0.9  # ...to the middle of the nearest run of positions whose weakest finger meets this share of the best such section...
HAND_CAP_PERCENTILE = 75.0  # ...a section counting no more than this percentile of the object's sections


@dataclass(frozen=True, eq=False)
class ObjectFeatures:
    """Features of one object cluster.

    Attributes
    ----------
    cloud : (K, 3) float64
        The cluster's observed points (m, camera frame).
    points : (M, 3) float64
        Voxel representatives: the observed point nearest each voxel's mean (leaf ``leaf`` m).
    normals : (M, 3) float64
        Unit normals, oriented outwards (towards the camera for camera-frame clouds).
    curvature : (M,) float64
        Surface variation ``l0 / (l0 + l1 + l2)`` in [0, 1/3].
    predicted : (M,) bool or None
        After :func:`with_outline`: which points are mirror images on the unseen side
        (hidden-side completion), not observed points. None: every point is observed.
    centroid, major_axis, up : (3,) float64
        Centroid of the voxels; unit major axis (PCA); unit table normal (towards the camera).
    view : str
        ``"top"`` when the camera looks at the table from more than 45 degrees above it, else ``"side"``.
    upright : bool
        The major axis is within ``upright_angle_deg`` of the table normal.
    """

    cloud: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    curvature: np.ndarray
    centroid: np.ndarray
    major_axis: np.ndarray
    up: np.ndarray
    view: str
    upright: bool
    leaf: float
    tree: cKDTree
    predicted: np.ndarray | None = None  # (M,) bool: True for points completed on the unseen side (not observed)
    cache: dict = dataclasses.field(default_factory=dict, repr=False)  # lazily built: the shadow check's index, the normal support per radius, the handle per axis

    @property
    def n_voxels(self) -> int:
        return int(self.points.shape[0])


@dataclass(frozen=True, eq=False)
class GraspFrame:
    """One hypothesis of how the hand meets the object.

    ``closing`` goes from side A to side B through the grasping plane, ``approach`` is the
    direction the hand moves in (orthogonal to ``closing``), ``axis`` the object's axis the
    fingers spread along. ``initial`` holds the two initial points (A, B), ``initial_voxel``
    the voxel nearest each, ``width`` their distance along ``closing`` (m).

    ``outline_mirror[i]`` is NaN when outline point ``i`` is the observed point
    ``cloud[outline[i]]``; otherwise the outline point is that point's mirror image on the unseen
    side, across the plane ``(p - centroid) . closing = outline_mirror[i]`` (see
    :func:`_hidden_side`). ``outline_drop[i]`` > 0 makes it a copy of that point moved down the
    axis by that much, on a standing object's unseen wall (:func:`_walls_below`). A finite
    ``outline_equator[i]`` puts it on a lying round object's widest line instead (``equator``:
    a point of its axis and its radius), that far from the axis along ``closing``, at the
    source's position along the axis (:func:`_round_sides`).
    ``initial_predicted`` says whether an initial point is a completed one.
    """

    axis: np.ndarray
    closing: np.ndarray
    approach: np.ndarray
    slice_mask: np.ndarray
    initial: np.ndarray
    initial_voxel: np.ndarray
    width: float
    name: str
    outline: np.ndarray = None  # (L,) indices into features.cloud of the outline points
    outline_side: np.ndarray = None  # (L,) 0 = side A, 1 = side B
    outline_mirror: np.ndarray = None  # (L,) NaN for observed points, else the mirror plane's offset along closing
    outline_drop: np.ndarray = None  # (L,) 0 for observed and mirrored points, else how far below its source a wall point is (m)
    outline_equator: np.ndarray = None  # (L,) NaN, else the distance from the axis of a point on a round section's widest line
    equator: tuple[np.ndarray, float] | None = None  # a lying round object's axis point (3,) and radius (m)
    initial_predicted: tuple[bool, bool] = (False, False)  # initial point A/B is a completed (mirrored) point
    middle: float = float("nan")  # the grasping plane's position along ``axis`` from the centroid (m)
    beside_handle: bool = False  # the plane was moved clear of a handle (_clear_of_handles)


def _extent(points: np.ndarray, centroid: np.ndarray) -> float:
    return float(np.linalg.norm(points - centroid, axis=1).max())


def normal_radius(leaf: float, params: ObjectParams) -> float:
    """The radius (m) of the ball the normals are estimated over: ``normal_radius_factor`` voxel
    leaves, at least ``normal_radius_min``."""
    return max(params.normal_radius_factor * leaf, params.normal_radius_min)


def face_radius(leaf: float, params: ObjectParams) -> float:
    """The radius (m) of the ball the side faces' vote takes its normals over (:func:`_face_axis`):
    one voxel leaf, at least ``normal_radius_min``. The voxels' ball of two leaves (5 cm across
    for a 25 mm tip) spans a 35 mm bar's whole section; seen from above, its top face outweighs
    the side it is seen steeply on, and few of its normals lie level."""
    return max(leaf, params.normal_radius_min)


def _normal_support(cloud: np.ndarray, radius: float, cache: dict | None = None) -> np.ndarray:
    """The points normals are estimated from: the cloud thinned to one point per cube of edge
    ``radius / NORMAL_SUPPORT_PER_RADIUS`` (the point nearest each cube's mean), at most
    ``_MAX_NORMAL_POINTS`` of them. A ball then holds about 450 points of a surface however
    finely the sensor sampled it: the covariance is as well determined, at a fraction of the
    neighbour pairs (docs/performance.md). Built once per radius and kept in ``cache``, if given."""
    cache = {} if cache is None else cache
    key = ("support", radius)
    if key not in cache:
        rep, _ = voxel_representatives(cloud, radius / NORMAL_SUPPORT_PER_RADIUS)
        support = cloud[rep]
        step = max(1, int(np.ceil(support.shape[0] / _MAX_NORMAL_POINTS)))
        cache[key] = support[::step]
    return cache[key]


def _normals(points: np.ndarray, support: np.ndarray, radius: float, centroid: np.ndarray, extent: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    cov, count = ball_covariances(points, support, radius)
    w, v = np.linalg.eigh(cov)  # ascending
    normals = v[:, :, 0]
    total = w.sum(axis=1)
    curvature = np.divide(w[:, 0], total, out=np.zeros_like(total), where=total > 1e-18)
    sparse = count < 3
    if sparse.any():  # too few neighbours: point away from the centroid, curvature unknown (worst)
        normals[sparse] = unit(points[sparse] - centroid)
        curvature[sparse] = 1.0 / 3.0
    # Orient towards the viewpoint (the camera at the origin) when the camera is outside the
    # object; a cloud centred on the origin (already segmented) is oriented away from its centroid.
    extent = _extent(points, centroid) if extent is None else extent
    viewpoint_outside = np.linalg.norm(centroid) > 1.5 * extent
    towards = -points if viewpoint_outside else points - centroid
    flip = (normals * towards).sum(axis=1) < 0
    normals[flip] *= -1
    return unit(normals), np.clip(curvature, 0.0, 1.0 / 3.0)


def _body_circle(points: np.ndarray, axis: np.ndarray, refits: int = 0) -> tuple[np.ndarray, float, np.ndarray] | None:
    """The circle (N, 3) points lie on seen along ``axis`` when they form a straight cylinder
    along it (:func:`_straight_round`): its centre (2,) and radius in the basis ``e`` (2, 3)
    orthogonal to the axis, and that basis; None when they do not."""
    e = np.stack(_plane_basis(axis))
    xy = points @ e.T
    if xy.shape[0] < 10 or not np.isfinite(xy).all():
        return None
    centre, r, _ = fit_circle(xy)
    for _ in range(refits):
        off = np.abs(np.linalg.norm(xy - centre, axis=1) - r)
        if r <= 0 or np.median(off) > STRAIGHT_ROUND_HOPELESS * STRAIGHT_ROUND_SHARE * r:
            return None  # no refit brings a box or a banana onto one circle
        near = off <= STRAIGHT_ROUND_REFIT * np.median(off)
        if near.sum() < 10:
            break
        centre, r, _ = fit_circle(xy[near])
    if r <= 0 or float(np.median(np.abs(np.linalg.norm(xy - centre, axis=1) - r))) > STRAIGHT_ROUND_SHARE * r:
        return None
    return centre, float(r), e


def _straight_round(points: np.ndarray, axis: np.ndarray, refits: int = 0) -> bool:
    """Whether (N, 3) points seen along ``axis`` lie on one circle: a straight cylinder along it
    (a lying can or bottle), its end caps inside the circle. The median distance of the points
    from the fitted circle (algebraic least squares) must be at most ``STRAIGHT_ROUND_SHARE`` of
    its radius; a curved object (a banana seen along its chord) or an oval one is not. With
    ``refits``, the circle is fitted again that many times to the points within
    ``STRAIGHT_ROUND_REFIT`` times the median distance of the last fit, so that a handle
    beside the circle (a mug's) does not pull it off the body."""
    return _body_circle(points, axis, refits) is not None


def _plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane of unit ``normal`` (the table's: the footprint's basis;
    an axis's: the section's)."""
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    e1 = unit(np.cross(normal, helper))
    return e1, np.cross(normal, e1)


def _circular_votes(angle: np.ndarray, period: int, half: int) -> np.ndarray:
    """(period,) votes of angles in [0, period) degrees in 1-degree bins, each bin's the sum
    over the ``2 half + 1`` bins centred on it, wrapping round the period."""
    votes = np.bincount(np.minimum(angle.astype(np.int64), period - 1), minlength=period)
    return np.convolve(np.r_[votes[-half:], votes, votes[:half]], np.ones(2 * half + 1), "valid")


def _round_body_axis(normals: np.ndarray, up: np.ndarray) -> np.ndarray | None:
    """The axis (3,) of a round body lying on the table (a can, a bottle, a mug's body with its
    handle), voted for by pairs of its (M, 3) normals, or None when no direction stands out.

    Any two normals of a cylinder's side are orthogonal to its axis, so their cross product
    runs along it, whatever part of the side is seen and however the footprint is widened by a
    handle or a spout. Pairs whose normals lie at least ``ROUND_BODY_MIN_TURN_DEG`` apart and
    whose cross product is level (within ``ROUND_BODY_LEVEL_DEG`` of the table) vote for its
    direction in the table plane, in 1-degree bins; the axis is the centre of the
    ``2 ROUND_BODY_WINDOW_DEG + 1``-degree window with the most votes when it holds at least
    ``ROUND_BODY_MIN_SHARE`` of the level votes and more than ``1 / ROUND_BODY_RIVAL`` times
    any window ``ROUND_BODY_APART_DEG`` or more from it. A box's faces vote for two edges at
    right angles about equally, a standing cylinder's side for no level direction (its pairs'
    axes are vertical) and its rim for every one: neither passes. The pairs are fixed (each
    normal with ``ROUND_BODY_PAIRS / M`` others at evenly spread index offsets, of at most
    ``ROUND_BODY_MAX_NORMALS`` normals: every k-th beyond, or the offsets would shrink to the
    next index, whose normal is alike in grid order), so the answer is deterministic.
    """
    normals = normals[np.abs(normals @ up) <= np.cos(np.radians(ROUND_BODY_OFF_UP_DEG))]
    if normals.shape[0] > ROUND_BODY_MAX_NORMALS:  # (voxels of a tip under 5 mm): pairs of neighbours in grid order would be alike
        normals = normals[:: -(-normals.shape[0] // ROUND_BODY_MAX_NORMALS)]
    m = normals.shape[0]
    if m < 10:
        return None
    offsets = np.unique(np.linspace(1, m - 1, max(1, min(m - 1, ROUND_BODY_PAIRS // m))).astype(np.int64))
    i = np.repeat(np.arange(m), offsets.size)
    j = (i + np.tile(offsets, m)) % m
    e1, e2 = _plane_basis(up)
    basis = np.stack([e1, e2, up], axis=1)
    a, b = normals[i] @ basis, normals[j] @ basis  # in the table's basis: the cross product's last component is its rise
    cx = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    cy = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    cz = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    size2 = cx * cx + cy * cy + cz * cz
    keep = (size2 > np.sin(np.radians(ROUND_BODY_MIN_TURN_DEG)) ** 2) & (cz * cz < size2 * np.sin(np.radians(ROUND_BODY_LEVEL_DEG)) ** 2)
    if np.count_nonzero(keep) < 10:
        return None
    angle = np.degrees(np.arctan2(cy[keep], cx[keep])) % 180.0
    window = _circular_votes(angle, 180, ROUND_BODY_WINDOW_DEG)
    k = int(np.argmax(window))
    apart = np.abs((np.arange(180) - k + 90) % 180 - 90) >= ROUND_BODY_APART_DEG
    if window[k] < ROUND_BODY_MIN_SHARE * angle.size or window[apart].max() > ROUND_BODY_RIVAL * window[k]:
        return None
    theta = np.radians(k + 0.5)
    return unit(np.cos(theta) * e1 + np.sin(theta) * e2)


def _face_axis(normals: np.ndarray, up: np.ndarray) -> np.ndarray | None:
    """A direction (3,) in the table plane along a side face of a lying prismatic object (an
    L-shaped tool, a block whose footprint is not a rectangle), voted for by its (M, 3) normals,
    or None when no direction stands out.

    The normals within ``FACE_LEVEL_DEG`` of the table plane vote for their direction modulo 90
    degrees (a face and the faces at right angles to it alike), in 1-degree bins; the winner is
    the ``2 FACE_WINDOW_DEG + 1``-degree window with the most votes when it holds at least
    ``FACE_MIN_SHARE`` of at least ``FACE_MIN_NORMALS`` of them, refined to their mean. A lying
    solid of revolution's normals (a can's, a bottle's) face across its axis or along it, so
    they vote for it too; a banana's or a pear's turn with the surface and spread over the bins.
    """
    level = normals[np.abs(normals @ up) <= np.sin(np.radians(FACE_LEVEL_DEG))]
    if level.shape[0] < FACE_MIN_NORMALS:
        return None
    e1, e2 = _plane_basis(up)
    angle = np.degrees(np.arctan2(level @ e2, level @ e1)) % 90.0
    w = FACE_WINDOW_DEG
    window = _circular_votes(angle, 90, w)
    k = int(np.argmax(window))
    if window[k] < FACE_MIN_SHARE * angle.size:
        return None
    near = np.abs((angle - k - 0.5 + 45.0) % 90.0 - 45.0) <= w + 0.5
    turn = np.radians(4.0 * angle[near])  # the mean of directions modulo 90 degrees: of 4 times their angle
    theta = np.arctan2(np.sin(turn).mean(), np.cos(turn).mean()) / 4.0
    return unit(np.cos(theta) * e1 + np.sin(theta) * e2)


def _middle_widths(points: np.ndarray, up: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(A,) width of the (N, 3) points' middle section across each of (A, 3) unit directions
    level with a table of normal ``up``: of the points within ``NARROW_SLICE_M`` of the plane
    normal to the direction through the middle of their extent along it, the extent along the
    level direction at right angles (infinite for fewer than 2 such points: no section to close
    across)."""
    along = directions @ points.T  # (A, N)
    middle = 0.5 * (along.min(axis=1) + along.max(axis=1))
    inside = np.abs(along - middle[:, None]) <= NARROW_SLICE_M
    across = np.cross(up, directions) @ points.T
    top = np.where(inside, across, -np.inf).max(axis=1)
    bottom = np.where(inside, across, np.inf).min(axis=1)
    return np.where(inside.sum(axis=1) >= 2, top - bottom, np.inf)


def _hemisphere(n: int) -> np.ndarray:
    """(n, 3) unit directions spread evenly over the half-space z > 0 (a Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    z = i / n
    phi = np.pi * (1.0 + np.sqrt(5.0)) * i
    r = np.sqrt(1.0 - z * z)
    return np.c_[r * np.cos(phi), r * np.sin(phi), z]


_TAPER_CANDIDATES = _hemisphere(TAPER_DIRECTIONS)
_TAPER_CANDIDATES_T = np.ascontiguousarray(_TAPER_CANDIDATES.T)


def _taper_axis(normals: np.ndarray, up: np.ndarray) -> np.ndarray | None:
    """The axis (3,) of a tapered body of revolution lying on its side (a cone, a cup, a pear),
    from its (M, 3) normals, or None when they do not show one.

    A cone's side normals all make the same angle with its axis: ``n . a = sin(half-angle)``.
    So do a cylinder's (0), but there any two normals' cross product already gives the axis
    (:func:`_round_body_axis`); a taper turns those cross products off it, and the face vote
    and the footprint's PCA took a lying cone's axis 4 to 20 degrees off. Of the side normals
    (more than ``FACE_LEVEL_DEG`` from the table normal; closer than ``TAPER_DISTINCT`` counted
    once, so that a base seen flat is one normal), each of ``TAPER_DIRECTIONS`` candidate
    directions finds its densest band of ``n . a`` values ``TAPER_TOLERANCE_DEG`` wide either
    side (at most ``TAPER_VOTERS`` normals vote); the best direction is refined as the
    least-spread direction of its band's normals (the smallest eigenvector of their
    covariance). It is the axis when the band holds
    ``TAPER_MIN_SHARE`` of the normals, its half-angle lies in ``TAPER_HALF_ANGLE_DEG``, the
    normals go round the axis over ``TAPER_MIN_ARC_DEG`` without a gap over
    ``TAPER_MAX_GAP_DEG`` (a box's faces sit on a cone round its diagonal, at three turns), and
    the axis falls towards the apex (the way the normals lean) by its half-angle within
    ``TAPER_RISE_DEG``, as a body resting on its tapered side does.
    """
    side = normals[np.abs(normals @ up) <= np.cos(np.radians(FACE_LEVEL_DEG))]
    if side.shape[0] < FACE_MIN_NORMALS:
        return None
    _, first = np.unique(np.round(side / TAPER_DISTINCT).astype(np.int64), axis=0, return_index=True)
    side = side[np.sort(first)]
    if side.shape[0] < FACE_MIN_NORMALS:
        return None
    tol = np.sin(np.radians(TAPER_TOLERANCE_DEG))
    bins = int(np.ceil(2.0 / tol)) + 2
    voters = side[:: -(-side.shape[0] // TAPER_VOTERS)]
    c = _TAPER_CANDIDATES_T  # (m, D) dot products in [-1, 1], elementwise (a small BLAS call costs more here)
    dots = voters[:, :1] * c[0] + voters[:, 1:2] * c[1] + voters[:, 2:] * c[2]
    cells = ((dots + 1.0) * (1.0 / tol)).astype(np.int64) + np.arange(TAPER_DIRECTIONS)[None, :] * bins  # truncation: floor
    counts = np.bincount(cells.ravel(), minlength=TAPER_DIRECTIONS * bins).reshape(TAPER_DIRECTIONS, bins)
    pairs = counts[:, :-1] + counts[:, 1:]  # bands two cells (2 tol) wide
    best = int(np.argmax(pairs.max(axis=1)))
    band = (int(np.argmax(pairs[best])) + 1) * tol - 1.0  # the band's middle value of n . a
    axis = _TAPER_CANDIDATES[best]
    inside = np.abs(side @ axis - band) <= 1.5 * tol
    if inside.sum() < 3:
        return None
    _, vectors = np.linalg.eigh(np.cov(side[inside].T))
    axis = vectors[:, 0] if vectors[:, 0] @ axis >= 0 else -vectors[:, 0]
    along = side @ axis
    half = float(np.median(along[inside]))
    inside = np.abs(along - half) <= 1.5 * tol
    half_deg = np.degrees(np.arcsin(min(1.0, abs(half))))
    # resting on its side, the axis falls towards the apex, where the normals lean: a . up = -(n . a)
    fall_deg = np.degrees(np.arcsin(np.clip(-float(axis @ up) * np.sign(half), -1.0, 1.0)))
    if inside.mean() < TAPER_MIN_SHARE or not TAPER_HALF_ANGLE_DEG[0] <= half_deg <= TAPER_HALF_ANGLE_DEG[1]:
        return None
    if abs(fall_deg - half_deg) > TAPER_RISE_DEG:
        return None
    e1, e2 = _plane_basis(axis)
    turn = np.sort(np.degrees(np.arctan2(side[inside] @ e2, side[inside] @ e1)) % 360.0)
    gaps = np.diff(np.r_[turn, turn[0] + 360.0])
    widest = int(np.argmax(gaps))
    if 360.0 - gaps[widest] < TAPER_MIN_ARC_DEG or np.delete(gaps, widest).max() > TAPER_MAX_GAP_DEG:
        return None
    return axis


def _face_directions(normals: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(K, 3) level unit directions of a lying object's flat side faces and the directions at
    right angles to them, from its (M, 3) normals: the normals within ``FACE_LEVEL_DEG`` of the
    table plane vote for their direction modulo 180 degrees in 1-degree bins, each bin summing
    the ``2 FACE_WINDOW_DEG + 1`` around it; a face is a bin holding the most votes within
    ``FACE_PEAK_APART_DEG`` either side, at least ``FACE_PEAK_SHARE`` of all and at least
    ``FACE_FLAT_SHARE`` of those within ``FACE_PEAK_APART_DEG`` (a flat face's normals gather, a
    round wall's spread evenly), the first of a run of equal bins, refined to the mean direction
    of the normals in its window. (0, 3) when fewer than ``FACE_MIN_NORMALS`` normals are level."""
    level = normals[np.abs(normals @ up) <= np.sin(np.radians(FACE_LEVEL_DEG))]
    if level.shape[0] < FACE_MIN_NORMALS:
        return np.zeros((0, 3))
    e1, e2 = _plane_basis(up)
    angle = np.degrees(np.arctan2(level @ e2, level @ e1)) % 180.0
    half = int(FACE_PEAK_APART_DEG)
    window = _circular_votes(angle, 180, FACE_WINDOW_DEG)
    spread = _circular_votes(angle, 180, half)
    before = np.stack([np.roll(window, k) for k in range(1, half + 1)])  # the bins below each, circularly
    after = np.stack([np.roll(window, -k) for k in range(1, half + 1)])
    peaks = np.flatnonzero(
        (window > before.max(axis=0)) & (window >= after.max(axis=0))  # of a run of equal bins, its first
        & (window >= FACE_PEAK_SHARE * angle.size) & (window >= FACE_FLAT_SHARE * spread)
    )
    # each peak refined to the mean direction (modulo 180 degrees: of twice the angle) of its window's normals
    near = np.abs((angle[None, :] - peaks[:, None] - 0.5 + 90.0) % 180.0 - 90.0) <= FACE_WINDOW_DEG + 0.5
    turn = np.radians(2.0 * angle)
    mean = np.degrees(np.arctan2(near @ np.sin(turn), near @ np.cos(turn))) / 2.0
    theta = np.radians(np.r_[mean, mean + 90.0])
    return np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2


def _narrow_middle_axis(points: np.ndarray, up: np.ndarray, pca: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The axis (3,) of a lying object whose footprint's PCA is ambiguous: of the (K, 3) side
    faces' directions and the directions at right angles to them (:func:`_face_directions`),
    the one whose middle section (:func:`_middle_widths`) is narrowest, when that is narrower
    than ``NARROW_SHARE`` of the ``pca`` axis's; else ``pca``.

    The hand closes across the grasping plane through the middle of the object's extent along
    its axis. Along an arm of a three-armed star the plane cuts that arm alone, across its
    width; along the normal of an arm's side (as likely from the PCA of such a footprint) it
    runs lengthwise through the arm and the hub and crosses the other arms obliquely, where a
    squeeze needs a friction of 0.6 or more. Only the faces' directions compete: a cross's
    narrowest middle section runs diagonally over its hub, from one inside corner to the
    opposite one. A disc's sections are alike, and the PCA axis stays.
    """
    if faces.shape[0] == 0:
        return pca
    widths = _middle_widths(points, up, np.vstack([pca, faces]))
    k = int(np.argmin(widths[1:]))
    if widths[1 + k] < NARROW_SHARE * widths[0]:
        return faces[k]
    return pca


def _resting_axis(
    points: np.ndarray,
    up: np.ndarray,
    cloud: np.ndarray | None = None,
    normals: np.ndarray | None = None,
    face_normals: Callable[[], np.ndarray] | None = None,
) -> tuple[np.ndarray, bool]:
    """Major axis of an object resting on a table with normal ``up``.

    An object on a table stands or lies: its axis is ``up`` when it is taller than its longest
    horizontal extent (standing), else the main horizontal direction. That direction is the
    long side of the footprint's minimum-area rectangle when the footprint is a rectangle (a
    box, a lying can: the hull fills ``BOX_FOOTPRINT_FILL`` of the rectangle) or when the
    ``cloud`` seen along that side lies on one circle (:func:`_straight_round`: a lying can seen
    from one end, whose cap turns its footprint from a rectangle and its PCA axis 10 to 17
    degrees across it), else the PCA of the points projected onto the table. Either gives way
    to the axis the ``normals`` vote for (:func:`_round_body_axis`) when that lies more than
    ``ROUND_BODY_NEW_DEG`` from it (from both sides of the rectangle, when taken), the cloud
    seen along it is round once refitted past a handle (``STRAIGHT_ROUND_REFITS``) and the
    object is longer along it than high or than that circle is wide: a lying mug whose handle
    widens its footprint across the body. An object as high as it is long stands, unless it is
    such a round body whose handle (:func:`_handle`) points up: its height is then taken
    without the handle (a lying mug with its handle up). Last, a lying object whose side faces'
    normals vote for a direction (:func:`_face_axis`), neither it nor the one at right angles
    lying within ``FACE_NEW_DEG`` of the axis (of either side of the rectangle, when taken),
    takes the one of the two nearer to it as its axis: a lying L-shape's PCA axis runs between
    its arms, and a cross's hull fills 94 % of a rectangle set diagonally across it. (Whether
    the object stands is decided before, along the first axis: a leaning box is not stood up
    by a face shorter than it is high.) One view samples a box's faces unevenly, which turns
    the PCA axis off its sides by tens of degrees; a free 3-D PCA axis runs diagonally through
    a mug's handle or a partial view's visible faces. (The rectangle for every footprint was
    measured and not kept: docs/algorithm.md, section 2.) The horizontal length compared with
    the height leaves out the points within ``FOOT_SKIRT_M`` of the object's lowest point (when
    at least ``FOOT_SKIRT_MIN_POINTS`` and a ``FOOT_SKIRT_MIN_SHARE`` of them remain: a knob on a
    low tray does not stand it up): mixed pixels along a small object's foot trail
    behind it along the lines of sight, and made a 10 cm figurine 11 cm long.

    Before the face vote, a lying object whose footprint is no rectangle takes the axis of a
    tapered body of revolution when its normals show one (:func:`_taper_axis`: a cone, a cup, a
    pear on its side). After it, when neither it nor a round body decided and the PCA spreads
    about as much across as along (``PCA_AMBIGUOUS_RATIO``), the axis is the side faces'
    direction whose middle section is narrowest (:func:`_narrow_middle_axis`: a three-armed star).

    ``face_normals``, if given, is called when ``normals`` do not vote, for sharper ones to vote
    with (estimated over a smaller ball: :func:`face_radius`).
    """
    axes_fp, fill = _footprint_axes(points, up)
    ambiguous = False  # the PCA axis of a footprint about as wide as long
    if fill >= BOX_FOOTPRINT_FILL or (axes_fp and cloud is not None and _straight_round(cloud, axes_fp[1])):
        horizontal = axes_fp[1]
        held = axes_fp  # a round body's axis along either side of the rectangle does not replace it
    else:
        flat = points - np.outer(points @ up, up)
        _, spread, axes = orthonormal_axes(flat)
        horizontal = unit(axes[0] - (axes[0] @ up) * up)
        ambiguous = bool(spread[1] >= PCA_AMBIGUOUS_RATIO * spread[0])
        held = [horizontal]
    h = points @ up
    height = float(np.ptp(h))
    above = h > h.min() + FOOT_SKIRT_M  # a skirt of mixed pixels at the foot does not make it long
    enough = above.sum() >= max(FOOT_SKIRT_MIN_POINTS, FOOT_SKIRT_MIN_SHARE * h.size)  # not a knob on a tray
    body_points = points[above] if enough else points
    body = None if normals is None or cloud is None else _round_body_axis(normals, up)
    fitted: list = []  # the thinned cloud and the body's circle, fitted once when first asked for

    def body_circle() -> tuple[np.ndarray, tuple | None]:
        if not fitted:
            sample = _thinned(cloud)
            fitted.extend([sample, _body_circle(sample, body, STRAIGHT_ROUND_REFITS)])
        return fitted[0], fitted[1]

    if body is not None and all(abs(float(body @ a)) < np.cos(np.radians(ROUND_BODY_NEW_DEG)) for a in held):
        sample, circle = body_circle()
        # as high as its round section: a handle on top does not stand a lying mug up
        if circle is not None and min(height, 2.0 * circle[1]) < float(np.ptp(body_points @ body)):
            return body, False  # a lying round body whose handle or seen end turned the footprint off it
    length = float(np.ptp(body_points @ horizontal))
    if height >= length and body is not None:  # a lying mug with its handle up is as high as its body, not its handle
        sample, circle = body_circle()
        handle = None if circle is None else _handle(sample, body, circle)
        if handle is not None and float(handle[0] @ up) > np.cos(np.radians(HANDLE_UP_DEG)):
            height, horizontal = float(np.ptp(sample[~handle[1]] @ up)), body
            held = [body]  # the side faces may turn the round body's axis only when neither of their directions lies near it
            length = float(np.ptp(body_points @ horizontal))
    if height >= length:
        return up.copy(), True
    if fill < BOX_FOOTPRINT_FILL and normals is not None:  # a lying cone's footprint is no rectangle; a cylinder's and a box's are
        taper = _taper_axis(normals, up)
        if taper is not None:
            level = unit(taper - (taper @ up) * up)
            return (level if level @ horizontal >= 0 else -level), False
    def voted(vote: Callable, none):  # the normals' vote, or the sharper normals' when theirs gives none (too few level)
        if normals is None:
            return none
        found = vote(normals, up)
        if (found is None or len(found) == 0) and face_normals is not None:
            found = vote(face_normals(), up)
        return found

    face = voted(_face_axis, None)
    if face is not None:  # a lying L-shape or cross: its PCA axis, or its hull's rectangle, runs diagonally between its arms
        sides = (face, np.cross(up, face))
        if all(abs(float(d @ a)) < np.cos(np.radians(FACE_NEW_DEG)) for d in sides for a in held):
            near = max(sides, key=lambda d: abs(float(d @ horizontal)))
            horizontal = near if near @ horizontal > 0 else -near
    elif ambiguous and (body is None or body_circle()[1] is None):
        # no face votes, the PCA axis runs anywhere and no round body lies: a three-armed star
        horizontal = _narrow_middle_axis(points, up, horizontal, voted(_face_directions, np.zeros((0, 3))))
    return horizontal, False


def object_features(
    cloud: np.ndarray, up: np.ndarray | None, tip_size_mm: float, params: ObjectParams = ObjectParams()
) -> ObjectFeatures:
    """Compute the features of one cluster of (K, 3) points (m).

    Parameters
    ----------
    cloud : (K, 3) float64
    up : (3,) float64 or None
        Unit normal of the table, towards the camera; None without a plane (then the direction
        towards the camera is used).
    tip_size_mm : float
        Grip tip size Gts; the voxel leaf is ``Vr = Gts / 2000`` m (paper eq. 1).
    """
    cloud = np.asarray(cloud, dtype=np.float64)
    leaf = tip_size_mm / 2000.0
    rep_idx, _ = voxel_representatives(cloud, leaf)
    points = cloud[rep_idx]
    if points.shape[0] < 3:  # very small objects: keep every point
        points = cloud
    centroid = points.mean(axis=0)
    radius = normal_radius(leaf, params)
    cache: dict = {}
    normals, curvature = _normals(points, _normal_support(cloud, radius, cache), radius, centroid)
    if up is None:  # no table: the paper's PCA major axis
        _, _, axes = orthonormal_axes(points)
        major = axes[0]
        up = unit(-centroid) if np.linalg.norm(centroid) > 1e-6 else np.array([0.0, 0.0, -1.0])
        up = unit(np.asarray(up, dtype=np.float64))
        upright = abs(major @ up) >= np.cos(np.radians(params.upright_angle_deg))
    else:  # resting on a table: the axis is the table normal or the main horizontal direction
        up = unit(np.asarray(up, dtype=np.float64))
        small = face_radius(leaf, params)

        def face_normals() -> np.ndarray:
            return _sharp_normals(points, cloud, small, centroid, cache)

        major, upright = _resting_axis(points, up, cloud, normals, face_normals if small < radius else None)
    if abs(major @ up) < AXIS_TIE:  # lying: the sign of major @ up is round-off; fix it by the axis itself
        if major[int(np.argmax(np.abs(major)))] < 0:
            major = -major
    elif major @ up < 0:
        major = -major
    # Camera orientation (paper): angle between the line of sight and the table.
    sight = unit(centroid) if np.linalg.norm(centroid) > 1e-6 else np.array([0.0, 0.0, 1.0])
    view = "top" if abs(sight @ up) >= np.sin(np.radians(45.0)) else "side"
    return ObjectFeatures(
        cloud=cloud,
        points=points,
        normals=normals,
        curvature=curvature,
        centroid=centroid,
        major_axis=major,
        up=up,
        view=view,
        upright=bool(upright),
        leaf=leaf,
        tree=cKDTree(points),
        cache=cache,
    )


def _sharp_normals(points: np.ndarray, cloud: np.ndarray, radius: float, centroid: np.ndarray, cache: dict) -> np.ndarray:
    """The voxels' normals over the smaller ball of :func:`face_radius` (``radius``), for the face
    votes when the voxel normals give none; computed once per object and kept in ``cache``
    (the object's ``ObjectFeatures.cache``)."""
    key = ("sharp_normals", radius)
    if key not in cache:
        cache[key] = _normals(points, _normal_support(cloud, radius, cache), radius, centroid)[0]
    return cache[key]


def _slab_ids(values: np.ndarray, step: float) -> np.ndarray:
    slab = np.floor(values / step).astype(np.int64)
    return slab - slab.min()


def _mirror_offsets(
    rel: np.ndarray, up: np.ndarray, closing: np.ndarray, slab: np.ndarray, n_slabs: int, per_slab: bool, band: float
) -> np.ndarray:
    """Offset along ``closing`` of the vertical symmetry plane (normal ``closing``), per slab.

    The top of an object on a table is seen from any viewpoint above it; for a section that is
    symmetric about a vertical plane (a can or bottle lying or standing, a box, a bowl, a
    banana's cross-section) the points within ``band`` of the top are symmetric about that plane
    too, so the plane passes through the middle of their extent along ``closing``. ``per_slab``
    (a lying object, slabs across its length): one plane per slab, slabs with fewer than three
    top points take the median of the others; otherwise one plane for the whole object.
    """
    height = rel @ up
    s = rel @ closing
    if not per_slab:
        top = height >= height.max() - band
        return np.full(n_slabs, 0.5 * (s[top].min() + s[top].max()))
    top_height = np.full(n_slabs, -np.inf)
    np.maximum.at(top_height, slab, height)
    top = height >= top_height[slab] - band
    lo = np.full(n_slabs, np.inf)
    hi = np.full(n_slabs, -np.inf)
    np.minimum.at(lo, slab[top], s[top])
    np.maximum.at(hi, slab[top], s[top])
    count = np.bincount(slab[top], minlength=n_slabs)
    valid = count >= 3
    offsets = np.where(valid, 0.5 * (np.where(valid, lo, 0.0) + np.where(valid, hi, 0.0)), 0.0)
    fallback = float(np.median(offsets[valid])) if valid.any() else 0.5 * (s[top].min() + s[top].max())
    return np.where(valid, offsets, fallback)


def _in_shadow(candidates: np.ndarray, features: ObjectFeatures, angle: float, tolerance: float) -> np.ndarray:
    """Which candidate points (camera frame) the observed cloud hides from the camera at the origin.

    A point on the unseen side must lie behind the observed surface along its line of sight: some
    observed point within ``angle`` (rad) of its direction is nearer than it by ``tolerance``,
    and none is farther by ``tolerance`` (that one would have been hidden by the candidate).
    A point with no observed point in front of it would have been seen against the table or
    the background, so it is not there. The observed lines of sight are indexed once per object.
    """
    if "shadow" not in features.cache:
        step = max(1, int(np.ceil(features.cloud.shape[0] / _MAX_SHADOW_POINTS)))
        features.cache["shadow"] = SightLines(features.cloud[::step])
    sight = features.cache["shadow"]
    hit, idx, q_rng = sight.near(candidates, angle, _SHADOW_NEIGHBOURS)
    depth = sight.ranges[idx]
    in_front = np.any(hit & (depth < q_rng[:, None] - tolerance), axis=1)
    behind = np.any(hit & (depth > q_rng[:, None] + tolerance), axis=1)
    return in_front & ~behind


def camera_outside(features: ObjectFeatures) -> bool:
    """Whether the camera (the origin) lies well outside the object: a camera-frame cloud."""
    return bool(np.linalg.norm(features.centroid) > 1.5 * _extent(features.points, features.centroid))


def _hidden_side(
    features: ObjectFeatures,
    rel: np.ndarray,
    closing: np.ndarray,
    slab: np.ndarray,
    best: np.ndarray,
    members: list[np.ndarray],
    depth: float,
    params: ObjectParams,
) -> tuple[int, np.ndarray, np.ndarray, np.ndarray] | None:
    """Hidden-side completion: mirror the seen side's outline onto the unseen side.

    One view shows the side of an object that faces the camera and only the upper part of the
    side that faces away, so the extreme seen on the far side lies near the top edge, where a
    closing fingertip slips. Following Bohg et al. (ICRA 2011, "Mind the gap"), the far side is
    completed by symmetry: in each slab the near side's outline points (``members[near]``) are mirrored across the
    vertical symmetry plane (:func:`_mirror_offsets`) and used where the mirror reaches more
    than ``depth`` beyond what is seen (those slabs' seen far outline is replaced), and only
    where the observed surface hides it from the camera (:func:`_in_shadow`). On a lying
    object a slab whose far extreme is seen at the right place but only near its top (a box's
    far face seen over its top edge) keeps it and gains the mirror images of the near outline
    points more than two voxels below the lowest far outline point seen there.

    Returns ``(hidden side, slabs replaced, mirrored cloud indices, their plane offsets)``, or
    None when the camera is not outside the object (not a camera-frame cloud) or nothing is
    completed.
    """
    centroid = features.centroid
    if not params.complete_hidden_side or not camera_outside(features):
        return None
    far = 1 if closing @ unit(centroid) > 0 else 0  # side B lies along +closing
    sign = 1.0 if far == 1 else -1.0
    near_members = members[1 - far]
    n_slabs = best.shape[1]
    offsets = _mirror_offsets(rel, features.up, closing, slab, n_slabs, not features.upright, params.symmetry_band_m)
    near_extreme = -sign * best[1 - far]  # the near side's extreme position along closing, per slab
    reach = sign * (2.0 * offsets - near_extreme)  # the mirror image's reach on the far side
    with np.errstate(invalid="ignore"):  # slabs with no points have -inf extremes
        gain = np.nan_to_num(reach - best[far], nan=-np.inf)
    replace = gain[slab[near_members]] > depth
    extend = np.zeros(near_members.size, dtype=bool)
    if not features.upright:
        # A slab whose far extreme is seen only near its top keeps it and gains the mirror
        # images of the near side's outline below the lowest far outline point seen there.
        height = rel @ features.up
        far_low = np.full(n_slabs, np.inf)
        np.minimum.at(far_low, slab[members[far]], height[members[far]])
        extend = ~replace & (height[near_members] < far_low[slab[near_members]] - 2.0 * features.leaf)
    candidates = near_members[replace | extend]
    if candidates.size == 0:
        return None
    replaced = replace[replace | extend]
    c = offsets[slab[candidates]]
    mirrored = _mirror_points(features, closing, candidates, c)
    ok = _in_shadow(mirrored, features, _SHADOW_ANGLE_VOXELS * features.leaf / np.linalg.norm(centroid), params.shadow_tolerance_m)
    candidates, c, replaced = candidates[ok], c[ok], replaced[ok]
    if candidates.size == 0:
        return None
    return far, np.unique(slab[candidates[replaced]]), candidates, c


WALL_TOP_BAND_SLABS = 2  # wall completion: the top outline is that of the highest slab and the two below it


def _walls_below(
    features: ObjectFeatures, rel: np.ndarray, axis: np.ndarray, closing: np.ndarray, slab: np.ndarray, best: np.ndarray,
    members: list[np.ndarray], depth: float, step: float, params: ObjectParams,
) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """Wall completion of a standing object: its top outline copied down its unseen walls.

    Seen over one end (a standing box's end face and its top), the slice at mid-height holds
    only that end, and its extremes across the box are the end's two vertical edges: every
    grasp then pinched the box's end, 7 cm from its centre of mass. The top shows the whole
    footprint, and a standing object is a prism often enough. Each side's outline points
    (``members``) in the top ``WALL_TOP_BAND_SLABS + 1`` slabs are copied down, half a voxel
    (``step``) at a time, into every slab more than ``WALL_TOP_BAND_SLABS`` below their own whose
    extreme towards that side lies within ``depth`` of their slab's (a narrowing or widening
    section gets few copies, and none where the object is wider or narrower than its top), where
    a copy lies more than half a voxel from every outline point seen on that side and is hidden
    from the camera by the observed surface (:func:`_in_shadow`).

    Returns, per side, ``(source cloud indices, drops)`` (a copy is its source moved down
    ``drop`` along the axis), or None when nothing is completed (a lying object, a cloud not in
    a camera frame, ``complete_hidden_side`` off).
    """
    if not params.complete_hidden_side or not features.upright or abs(axis @ features.up) < 0.999 or not camera_outside(features):
        return None
    height = rel @ axis
    base = float(height.min())
    top = int(slab.max())
    out, found = [], False
    for side in (0, 1):
        src = members[side][slab[members[side]] >= top - WALL_TOP_BAND_SLABS]
        n_drops = int(np.floor((float(height[src].max()) - base) / step)) if src.size else 0
        drops = np.arange(1, n_drops + 1) * step
        idx, drop = np.repeat(src, drops.size), np.tile(drops, src.size)
        keep = height[idx] - drop >= base
        idx, drop = idx[keep], drop[keep]
        target = np.clip(_slab_ids(np.r_[height, height[idx] - drop], step)[height.size:], 0, best.shape[1] - 1)  # the same grid
        with np.errstate(invalid="ignore"):  # slabs with no point towards the side have -inf extremes
            keep = (
                np.isfinite(best[side][target])
                & (np.abs(best[side][slab[idx]] - best[side][target]) <= depth)
                & (slab[idx] - target > WALL_TOP_BAND_SLABS)
            )
        idx, drop = idx[keep], drop[keep]
        if idx.size:
            pts = features.cloud[idx] - drop[:, None] * axis
            clear = cKDTree(features.cloud[members[side]]).query(pts, distance_upper_bound=step)[0] > step
            idx, drop, pts = idx[clear], drop[clear], pts[clear]
        if idx.size:
            rep, _ = voxel_representatives(pts, step)
            idx, drop, pts = idx[rep], drop[rep], pts[rep]
            ok = _in_shadow(pts, features, _SHADOW_ANGLE_VOXELS * features.leaf / np.linalg.norm(features.centroid), params.shadow_tolerance_m)
            idx, drop = idx[ok], drop[ok]
        found |= bool(idx.size)
        out.append((idx, drop))
    return out if found else None


EQUATOR_MIN_POINTS = 30  # a widest line is fitted to a grasping slice of at least this many points
INSIDE_WALL_COS = 0.5  # an outline normal facing back across the object by more than this is a thin wall's inside, turned over


def _round_sides(
    features: ObjectFeatures, rel: np.ndarray, axis: np.ndarray, closing: np.ndarray, slab: np.ndarray,
    members: list[np.ndarray], depth: float, slice_mask: np.ndarray,
) -> tuple[np.ndarray, float, list[tuple[np.ndarray, np.ndarray]]] | None:
    """The widest line of a lying round object, where one view does not reach it.

    Seen from high above, a lying can shows its sides only down to where the grazing rays
    drop out, above its widest line: the extremes along the closing line lie where the
    surface faces up by 20 to 30 degrees, and a squeeze there presses the can down, out of
    the hand. When the grasping slice (``slice_mask``), seen along the axis, lies on a circle
    (RMS residual at most ``ROUND_RMS_SHARE`` of its radius or ``ROUND_RMS_FLOOR_M``, over at
    least ``ROUND_MIN_ARC_DEG``) and the whole cloud is a straight cylinder
    (:func:`_straight_round`), each slab whose extreme towards a side lies within ``2 depth`` of
    the circle (not a bottle's neck) and more than ``2 depth`` above or below its centre gets
    one point at the centre's height, as far out along
    the closing line as the circle or that extreme reaches, whichever is further (a fitted
    radius errs low by a few millimetres under the sensor's noise). A circle wider than the
    slice's seen width by more than ``4 depth`` is not the section's: an oval's top arc fits a
    wider circle (a lying mustard bottle), and its widest line would exceed the opening.

    Returns the circle's centre (a point on the axis, camera frame), its radius and, per side,
    ``(cloud indices of those slabs' extreme points, their distances from the axis along the
    closing line)``; None when nothing is added.
    """
    if features.upright or abs(axis @ features.up) > 0.1 or abs(closing @ features.up) > 0.1 or not camera_outside(features):
        return None
    sl = rel[slice_mask]
    if sl.shape[0] < EQUATOR_MIN_POINTS:
        return None
    vertical = unit(features.up - (features.up @ axis) * axis - (features.up @ closing) * closing)
    xy = np.c_[sl @ closing, sl @ vertical]
    circle = _round_circle(xy)
    if circle is None:
        return None
    centre, r = circle
    seen_width = float(np.ptp(xy[:, 0]))
    if 2.0 * r > seen_width + 4.0 * depth:  # not this circle: an oval's top arc fits a wider one (a lying bottle)
        return None
    if not _straight_round(rel, axis):  # the whole cloud: the costliest test last
        return None
    c0 = features.centroid + centre[0] * closing + centre[1] * vertical
    out, found = [], False
    for side, sign in ((0, -1.0), (1, 1.0)):
        m = members[side]
        reach = sign * ((rel[m] - (c0 - features.centroid)) @ closing)  # from the axis, towards the side
        order = np.lexsort((-reach, slab[m]))
        first = np.r_[True, np.diff(slab[m][order]) != 0] if order.size else np.zeros(0, dtype=bool)
        pick, pick_reach = m[order][first], reach[order][first]  # each slab's extreme
        q = features.cloud[pick] - c0
        on_circle = np.abs(np.hypot(q @ closing, q @ vertical) - r) <= 2.0 * depth  # not a neck's or a cap's slab
        off = on_circle & (np.abs(q @ vertical) > 2.0 * depth)
        pick, pick_reach = pick[off], np.maximum(pick_reach[off], r)
        found |= bool(pick.size)
        out.append((pick, pick_reach))
    return (c0, float(r), out) if found else None


def _outline(
    features: ObjectFeatures, axis: np.ndarray, closing: np.ndarray, depth: float, params: ObjectParams, slice_mask: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, float] | None]:
    """Outline points of the cluster on both sides of ``closing``.

    The cluster is cut into slabs half a voxel thick along ``axis``; in each slab the points
    within ``depth`` of the slab's extreme towards a side (its support point) are that side's
    outline, thinned on a grid of half a voxel. Closing along ``closing`` through such a point
    meets the surface where its normal lies along the closing line (the support point of a
    convex section), whatever the normals estimated from one view say. On the side facing away
    from the camera, slabs whose far side is unseen take the mirror images of the near side's
    outline instead (:func:`_hidden_side`); a standing object's unseen walls get copies of its
    top outline (:func:`_walls_below`); a lying round object seen from above gets points on its
    widest line (:func:`_round_sides`, only with ``slice_mask``, the grasping slice).

    Returns indices into ``features.cloud``, their side (0 = A, the low end of ``closing``),
    their mirror plane offsets (NaN for observed points), their drops (0 except for wall
    copies: the source point moved this far down the axis), their distances from a round
    section's axis (NaN except for widest-line points, :func:`_round_sides`) and that section's
    axis point and radius, or None.
    """
    step = 0.5 * features.leaf
    rel = features.cloud - features.centroid
    slab = _slab_ids(rel @ axis, step)
    n_slabs = int(slab.max()) + 1
    best = np.full((2, n_slabs), -np.inf)
    members = []
    for side, sign in ((0, -1.0), (1, 1.0)):
        reach = sign * (rel @ closing)
        np.maximum.at(best[side], slab, reach)
        members.append(np.flatnonzero(reach >= best[side][slab] - depth))
    walls = _walls_below(features, rel, axis, closing, slab, best, members, depth, step, params)
    equator = _round_sides(features, rel, axis, closing, slab, members, depth, slice_mask) if params.complete_hidden_side and slice_mask is not None else None
    mirror = [np.full(m.size, np.nan) for m in members]
    hidden = _hidden_side(features, rel, closing, slab, best, members, depth, params)
    if hidden is not None:
        far, done, mirrored_idx, offsets = hidden
        keep = ~np.isin(slab[members[far]], done)
        members[far] = np.r_[members[far][keep], mirrored_idx]
        mirror[far] = np.r_[mirror[far][keep], offsets]
    out_idx, out_side, out_mirror, out_drop = [], [], [], []
    for side in (0, 1):
        pts = features.cloud[members[side]]
        mirrored = np.isfinite(mirror[side])
        if mirrored.any():  # thin the mirror images where they will be, not where they come from
            pts = pts.copy()
            pts[mirrored] = _mirror_points(features, closing, members[side][mirrored], mirror[side][mirrored])
        rep, _ = voxel_representatives(pts, step)
        out_idx.append(members[side][rep])
        out_side.append(np.full(rep.size, side, dtype=np.int64))
        out_mirror.append(mirror[side][rep])
        out_drop.append(np.zeros(rep.size))
        if walls is not None and walls[side][0].size:
            w_idx, w_drop = walls[side]
            w_pts = features.cloud[w_idx] - w_drop[:, None] * axis
            clear = cKDTree(pts[rep]).query(w_pts, distance_upper_bound=step)[0] > step  # not where the mirror put points
            out_idx.append(w_idx[clear])
            out_side.append(np.full(int(clear.sum()), side, dtype=np.int64))
            out_mirror.append(np.full(int(clear.sum()), np.nan))
            out_drop.append(w_drop[clear])
    out_equator = [np.full(a.size, np.nan) for a in out_idx]
    if equator is not None:
        for side in (0, 1):
            e_idx, e_reach = equator[2][side]
            out_idx.append(e_idx)
            out_side.append(np.full(e_idx.size, side, dtype=np.int64))
            out_mirror.append(np.full(e_idx.size, np.nan))
            out_drop.append(np.zeros(e_idx.size))
            out_equator.append(e_reach)
    return (
        np.concatenate(out_idx), np.concatenate(out_side), np.concatenate(out_mirror), np.concatenate(out_drop),
        np.concatenate(out_equator), (None if equator is None else equator[:2]),
    )


def _mirror_points(features: ObjectFeatures, closing: np.ndarray, index: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Cloud points ``index`` mirrored across the planes ``(p - centroid) . closing = offsets``."""
    p = features.cloud[index]
    s = (p - features.centroid) @ closing
    return p + np.outer(2.0 * (offsets - s), closing)


def _drops(frame: GraspFrame) -> np.ndarray:
    return frame.outline_drop if frame.outline_drop is not None else np.zeros(frame.outline.size)


def _on_equator(frame: GraspFrame) -> np.ndarray:
    return np.isfinite(frame.outline_equator) if frame.outline_equator is not None else np.zeros(frame.outline.size, dtype=bool)


def _equator_points(c0: np.ndarray, axis: np.ndarray, closing: np.ndarray, sources: np.ndarray, sides: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """Points on the widest line of a round section with axis ``c0 + t axis``, ``reach`` out
    from the axis along ``closing`` towards each side (0: -closing), where ``sources`` lie
    along the axis."""
    along = (sources - c0) @ axis
    sign = np.where(sides == 1, 1.0, -1.0)
    return c0 + np.outer(along, axis) + np.outer(sign * reach, closing)


def outline_points(features: ObjectFeatures, frame: GraspFrame) -> tuple[np.ndarray, np.ndarray]:
    """The frame's outline points, (L, 3), mirror images, wall copies and widest-line points
    where completed, and (L,) bool: completed."""
    mirrored = np.isfinite(frame.outline_mirror) if frame.outline_mirror is not None else np.zeros(frame.outline.size, dtype=bool)
    drop = _drops(frame)
    points = features.cloud[frame.outline].copy()
    if mirrored.any():
        points[mirrored] = _mirror_points(features, frame.closing, frame.outline[mirrored], frame.outline_mirror[mirrored])
    points -= drop[:, None] * frame.axis
    eq = _on_equator(frame)
    if eq.any():
        points[eq] = _equator_points(frame.equator[0], frame.axis, frame.closing, points[eq], frame.outline_side[eq], frame.outline_equator[eq])
    return points, mirrored | (drop > 0) | eq


def with_outline(features: ObjectFeatures, frame: GraspFrame, params: ObjectParams = ObjectParams()) -> tuple[ObjectFeatures, np.ndarray]:
    """The features with the frame's outline points appended (normals and curvature estimated
    like the voxels'; a completed point takes its source's, mirrored; a normal that faces back
    across the object by more than ``INSIDE_WALL_COS`` along the closing line is turned over, a
    thin wall's outside), and (M + L,) side labels: -1 for voxels, 0 or 1 for outline points.
    ``predicted`` marks the completed points."""
    extra, predicted = outline_points(features, frame)
    radius = normal_radius(features.leaf, params)
    source = features.cloud[frame.outline]
    support = _normal_support(features.cloud, radius, features.cache)
    normals, curvature = _normals(source, support, radius, features.centroid, _extent(features.points, features.centroid))
    mirrored = np.isfinite(frame.outline_mirror) if frame.outline_mirror is not None else np.zeros(frame.outline.size, dtype=bool)
    if mirrored.any():  # a mirror image's normal is its source's, mirrored
        u = frame.closing
        normals[mirrored] -= 2.0 * np.outer(normals[mirrored] @ u, u)
    walls = _drops(frame) > 0
    if walls.any():  # a wall copy of a top edge point: the edge normal's part across the axis, facing out
        a = frame.axis
        n = normals[walls] - np.outer(normals[walls] @ a, a)
        out = np.where(frame.outline_side[walls] == 1, 1.0, -1.0)[:, None] * frame.closing
        norm = np.linalg.norm(n, axis=1)
        n = np.where((norm > 0.3)[:, None], n / np.maximum(norm, 1e-12)[:, None], out)
        normals[walls] = n
        curvature[walls] = float(np.median(features.curvature))
    eq = _on_equator(frame)
    if eq.any():  # on the widest line the surface faces along the closing line
        normals[eq] = np.where(frame.outline_side[eq] == 1, 1.0, -1.0)[:, None] * frame.closing
        curvature[eq] = float(np.median(features.curvature))
    # An outline point is its slab's extreme along the closing line, where a closed surface faces
    # out. A normal that faces back in, steeply, was estimated over a thin wall's inside (a bowl
    # or cup seen from above, its outer wall unseen): the outer face is parallel to it.
    outward = np.where(frame.outline_side == 1, 1.0, -1.0)[:, None] * frame.closing
    inside = (np.einsum("ij,ij->i", normals, outward) < -INSIDE_WALL_COS) & ~eq
    normals[inside] = -normals[inside]
    points = np.vstack([features.points, extra])
    side = np.r_[np.full(features.n_voxels, -1, dtype=np.int64), frame.outline_side]
    augmented = dataclasses.replace(
        features,
        points=points,
        normals=np.vstack([features.normals, normals]),
        curvature=np.r_[features.curvature, curvature],
        tree=cKDTree(points),
        predicted=np.r_[np.zeros(features.n_voxels, dtype=bool), predicted],
    )
    return augmented, side


def _level_extremes(
    features: ObjectFeatures, slab: np.ndarray, s: np.ndarray, extremes: tuple[int, int], depth: float, max_tilt_deg: float
) -> tuple[int, int]:
    """The two initial points (indices into ``features.cloud``): the slice's extremes
    ``extremes`` (indices into its points ``slab``, at positions ``s`` along the closing line),
    moved to one height when the line between them is steeper than a hand closes.

    On a flat face every point of the slice is an extreme, at any height, and one view shows a
    box's far face only at its top edge: the robust extremes can lie on a line that rises more
    than ``max_tilt_deg``, which no tuple may use. Then, of the points within ``depth`` of each
    extreme (and not beyond it), each side takes its most extreme one within half a voxel of the
    middle of the heights both sides share (the nearest in height if none is that close). A line
    already flat enough, a slice narrower than ``2 depth`` or sides that share no heights keep
    the extremes.
    """
    e0, e1 = extremes
    height = (features.cloud[slab] - features.centroid) @ features.up
    span = s[e1] - s[e0]
    if span < 2.0 * depth or abs(height[e1] - height[e0]) <= span * np.tan(np.radians(max_tilt_deg)):
        return int(slab[e0]), int(slab[e1])
    sides = (
        np.flatnonzero((s >= s[e0]) & (s <= s[e0] + depth)),
        np.flatnonzero((s <= s[e1]) & (s >= s[e1] - depth)),
    )
    # side A is the low end of s: its outward reach is -s
    picks = _level_picks([height[i] for i in sides], [-s[sides[0]], s[sides[1]]], 0.5 * features.leaf)
    if picks is None:
        return int(slab[e0]), int(slab[e1])
    return int(slab[sides[0][picks[0]]]), int(slab[sides[1][picks[1]]])


def _level_picks(heights: list[np.ndarray], reaches: list[np.ndarray], band: float, min_span: float | None = None) -> list[int] | None:
    """For each side (its candidates' heights and outward reaches along the closing line), the
    index of its most extreme candidate within ``band`` of the middle of the heights all sides
    share (the nearest in height if none is that close); None when they share no heights (or
    no more than ``min_span``)."""
    lo = max(h.min() for h in heights)
    hi = min(h.max() for h in heights)
    if lo > hi or (min_span is not None and hi - lo <= min_span):
        return None
    target = 0.5 * (lo + hi)
    picks = []
    for h, reach in zip(heights, reaches):
        close = np.flatnonzero(np.abs(h - target) <= band)
        picks.append(int(close[np.argmax(reach[close])]) if close.size else int(np.argmin(np.abs(h - target))))
    return picks


def _level_completed(
    features: ObjectFeatures, slab: np.ndarray, closing: np.ndarray, initial: np.ndarray, far: int, mirrored: np.ndarray, depth: float
) -> tuple[np.ndarray, list[bool]] | None:
    """The initial points levelled over the observed and the completed points (``mirrored``:
    the far side's completion in the slice), or None when the sides share no heights.

    A slab whose far extreme is seen only at its top edge (a box's or a lidded can's far face)
    keeps that extreme, at the right place along the closing line, but a fingertip closing
    there meets the edge, and the thumb's neighbourhood does not reach down the face. Of the
    observed points within ``depth`` of the near extreme and the observed and completed points
    within ``depth`` of the far one, each side takes its most extreme one within half a voxel
    of the middle of the heights both sides share (over more than a voxel); the far side's is
    a completed (predicted) point when the completion gives it.
    """
    c = features.centroid
    sign = 1.0 if far == 1 else -1.0
    near = 1 - far
    obs = features.cloud[slab]
    reach_obs = (obs - c) @ closing
    reach_far = sign * ((initial[far] - c) @ closing)
    reach_near = -sign * ((initial[near] - c) @ closing)
    near_pts = obs[(-sign * reach_obs >= reach_near - depth) & (-sign * reach_obs <= reach_near)]
    far_obs = obs[(sign * reach_obs >= reach_far - depth) & (sign * reach_obs <= reach_far)]
    far_mir = mirrored[np.abs(sign * ((mirrored - c) @ closing) - reach_far) <= depth]
    if near_pts.shape[0] == 0 or far_mir.shape[0] == 0:
        return None
    far_pts = np.vstack([far_obs, far_mir])
    picks = _level_picks(
        [(near_pts - c) @ features.up, (far_pts - c) @ features.up],
        [-sign * ((near_pts - c) @ closing), sign * ((far_pts - c) @ closing)],
        0.5 * features.leaf,
        min_span=features.leaf,
    )
    if picks is None:
        return None
    out = initial.copy()
    out[near], out[far] = near_pts[picks[0]], far_pts[picks[1]]
    predicted = [False, False]
    predicted[far] = picks[1] >= far_obs.shape[0]  # the far pick is one of the completed points
    return out, predicted


FACE_MIN_SPAN_TIPS = 2.0  # both sides' near-extreme points sharing this many tip sizes across are flat faces


def _face_middles(
    features: ObjectFeatures, pools: list[np.ndarray], closing: np.ndarray, lateral: np.ndarray, initial: np.ndarray, depth: float
) -> np.ndarray | None:
    """Initial points moved, together, to the middle of the flat faces both lie on, or None.

    On a flat face every point within ``depth`` of the extreme is one, and the robust extreme
    is the end of the face that the closing line's last degree favours (a standing box's
    corner). Of each side's ``pools`` points within ``depth`` of its initial point's reach and
    half a voxel of its height, the span along ``lateral`` is taken; when the spans of both
    sides share at least ``FACE_MIN_SPAN_TIPS`` tip sizes, each side takes its point nearest
    the middle of the shared span, so that the line between them stays across the faces.
    """
    c = features.centroid
    near, lats = [], []
    for j, sign in ((0, -1.0), (1, 1.0)):
        pool = pools[j]
        reach = sign * ((pool - c) @ closing)
        r0 = sign * ((initial[j] - c) @ closing)
        height = (pool - initial[j]) @ features.up
        idx = np.flatnonzero((np.abs(reach - r0) <= depth) & (np.abs(height) <= 0.5 * features.leaf))
        if idx.size < 2:
            return None
        near.append(idx)
        lats.append(pool[idx] @ lateral)
    lo = max(float(lat.min()) for lat in lats)
    hi = min(float(lat.max()) for lat in lats)
    if hi - lo < FACE_MIN_SPAN_TIPS * 2.0 * features.leaf:
        return None
    target = 0.5 * (lo + hi)
    return np.array([pools[j][near[j][int(np.argmin(np.abs(lats[j] - target)))]] for j in (0, 1)])


def _thinned(cloud: np.ndarray) -> np.ndarray:
    """Every k-th point of a (K, 3) cloud, k = K // ``HANDLE_SAMPLE_POINTS`` (so 1,500 to 3,000 of them, or all): a
    handle's share of the points stays as observed (voxels as large as a wide fingertip's keep
    two or three of a mug's handle), at a fraction of the fits' cost."""
    return cloud[:: max(1, cloud.shape[0] // HANDLE_SAMPLE_POINTS)]


def _handle(points: np.ndarray, axis: np.ndarray, body: tuple | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """A handle standing out of a round body along ``axis``: the unit direction (3,) from the
    axis towards it and which of the (M, 3) points (an object's cloud, :func:`_thinned`) are
    its (M,) bool; None without one.

    The body is the cloud's circle seen along the axis (:func:`_body_circle`, refitted past
    the handle); the handle's points lie more than ``PROTRUSION_SHARE`` of its radius outside
    it, 19 in 20 of them within ``HANDLE_SECTOR_DEG`` of their mean direction from the axis (a
    handle stands out on one side; an oval body's wide sides lie outside any circle on two), and
    a tenth of them more than ``HANDLE_REACH_SHARE`` of the radius out (a mug's reach 0.4 to 0.6;
    a lying mustard bottle's flattened side, 0.2 to 0.3, is no handle). ``body``: that circle,
    when already fitted to these points along this axis.
    """
    body = _body_circle(points, axis, STRAIGHT_ROUND_REFITS) if body is None else body
    if body is None:
        return None
    centre, r, e = body
    xy = points @ e.T - centre
    outside = np.linalg.norm(xy, axis=1) - r > PROTRUSION_SHARE * r
    if np.count_nonzero(outside) < HANDLE_MIN_POINTS:
        return None  # a stray point or two is no handle
    out = xy[outside] / np.linalg.norm(xy[outside], axis=1, keepdims=True)
    mean = out.sum(axis=0)
    if np.linalg.norm(mean) < 1e-12:
        return None
    mean = unit(mean)
    if np.degrees(np.arccos(np.clip(np.quantile(out @ mean, 0.05), -1.0, 1.0))) > HANDLE_SECTOR_DEG:
        return None  # outside the circle all round: an oval body (a mustard bottle's), not a handle
    if np.quantile(np.linalg.norm(xy[outside], axis=1) - r, 0.9) < HANDLE_REACH_SHARE * r:
        return None  # a ridge, not a handle
    return unit(mean @ e), outside


def _object_handle(features: ObjectFeatures, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """:func:`_handle` of an object's thinned cloud along ``axis``, with those points (the
    handle's direction, its mask, the points), computed once per object and axis: a frame
    rebuilt without the completion (:func:`observed_frame`) asks again."""
    key = ("handle", np.asarray(axis, dtype=np.float64).tobytes())
    if key not in features.cache:
        sample = _thinned(features.cloud)
        found = _handle(sample, axis)
        features.cache[key] = None if found is None else (found[0], found[1], sample)
    return features.cache[key]


def _clear_of_handles(
    features: ObjectFeatures, axis: np.ndarray, closing: np.ndarray, along: np.ndarray, middle: float, clearance: float
) -> float:
    """Where the grasping plane of a lying round body crosses its ``axis``: ``middle`` (the
    middle of its extent), unless a handle (:func:`_handle`) lies within ``clearance`` of it,
    out to the side (more than ``HANDLE_UP_DEG`` from the table normal, along ``closing``);
    then the position nearest the middle more than ``clearance`` from every point of the handle
    and half that from either end, or the middle when there is none.

    A mug lying on its side has its handle at mid-length: the slice there meets the handle,
    whose extreme, when the handle dips towards the table, sets both initial points low on the
    body, where a squeeze slips (docs/algorithm.md, section 3). ``along`` (K,) is each cloud
    point's position along the axis.
    """
    found = _object_handle(features, axis)
    if found is None or abs(float(found[0] @ closing)) < np.sin(np.radians(HANDLE_UP_DEG)):
        return middle  # no handle, or one on top (or below), off the closing line
    direction, mask, sample = found
    handle = np.sort((sample[mask] - features.centroid) @ axis)
    if float(np.abs(handle - middle).min()) > clearance:
        return middle
    grid = np.arange(along.min() + 0.5 * clearance, along.max() - 0.5 * clearance, 0.001)
    if grid.size == 0:
        return middle
    k = np.clip(np.searchsorted(handle, grid), 1, handle.size) - 1
    gap = np.minimum(np.abs(grid - handle[k]), np.abs(grid - handle[np.minimum(k + 1, handle.size - 1)]))
    free = grid[gap > clearance]
    return middle if free.size == 0 else float(free[np.argmin(np.abs(free - middle))])


def _frame(
    features: ObjectFeatures, axis: np.ndarray, closing: np.ndarray, name: str, params: ObjectParams, middle: float | None = None
) -> GraspFrame | None:
    slice_width, outline_depth = params.slice_width, params.outline_depth_m
    closing = unit(closing - (closing @ axis) * axis)
    if np.linalg.norm(closing) < 0.5:
        return None
    approach = np.cross(axis, closing)
    # The hand comes from the free side: downwards onto the table, or away from the camera.
    sight = unit(features.centroid) if np.linalg.norm(features.centroid) > 1e-6 else -features.up
    toward_free = -features.up if abs(approach @ features.up) > 0.5 else sight
    if approach @ toward_free < 0:
        approach = -approach
    # Grasping plane: points within slice_width of the plane with normal = axis through the
    # centroid moved to the middle of the object's extent along the axis (a single view's
    # centroid is pulled towards the visible top).
    # ``middle`` given: the plane's position along the axis from the centroid (hand_position).
    along_raw = (features.cloud - features.centroid) @ axis
    beside_handle = False
    if middle is None:
        middle = 0.5 * (along_raw.min() + along_raw.max())
        if not features.upright and abs(float(axis @ features.major_axis)) > 0.999:
            cleared = _clear_of_handles(features, axis, closing, along_raw, middle, slice_width)
            middle, beside_handle = cleared, cleared != middle
    along = along_raw - middle
    mask = np.abs(along) <= slice_width
    if mask.sum() < 2:
        nearest = np.argsort(np.abs(along), kind="stable")[: max(2, min(20, along.size))]
        mask = np.zeros(along.size, dtype=bool)
        mask[nearest] = True
    slab = np.flatnonzero(mask)
    s = (features.cloud[slab] - features.centroid) @ closing
    order = np.argsort(s, kind="stable")
    k = int(np.floor(_EXTREME_QUANTILE * (order.size - 1)))
    ia, ib = _level_extremes(
        features, slab, s, (int(order[k]), int(order[order.size - 1 - k])), outline_depth, params.closing_tilt_max_deg
    )
    initial = features.cloud[[ia, ib]]
    _, initial_voxel = features.tree.query(initial)
    outline, outline_side, outline_mirror, outline_drop, outline_equator, equator = _outline(features, axis, closing, outline_depth, params, mask)
    predicted = [False, False]
    completed = np.flatnonzero(np.isfinite(outline_mirror))
    if completed.size:  # the unseen side's initial point: the completed outline's extreme in the slice
        pts = _mirror_points(features, closing, outline[completed], outline_mirror[completed])
        in_slice = np.abs((pts - features.centroid) @ axis - middle) <= slice_width
        if in_slice.any():
            far = int(outline_side[completed[0]])
            sign = 1.0 if far == 1 else -1.0
            reach = sign * ((pts[in_slice] - features.centroid) @ closing)
            j = int(np.argmax(reach))
            if reach[j] > sign * ((initial[far] - features.centroid) @ closing) + outline_depth:
                initial = initial.copy()
                initial[far] = pts[in_slice][j]
                predicted[far] = True
            levelled = _level_completed(features, slab, closing, initial, far, pts[in_slice], 2.0 * outline_depth)
            if levelled is not None:
                initial, predicted = levelled
                initial_voxel = features.tree.query(initial)[1]
            if predicted[far] and features.upright:  # of the completed extremes (a flat far face has many), the one straight across
                cand = pts[in_slice]
                level = np.abs((cand - initial[far]) @ features.up) <= 0.5 * features.leaf
                deep = sign * ((cand - initial[far]) @ closing) >= -outline_depth
                cand = cand[level & deep]
                if cand.shape[0]:
                    across = unit(np.cross(closing, axis))
                    initial = initial.copy()
                    initial[far] = cand[int(np.argmin(np.abs((cand - initial[1 - far]) @ across)))]
                    initial_voxel = features.tree.query(initial)[1]
    walls = np.flatnonzero(outline_drop > 0)
    if walls.size:  # the initial points move along a flat face the wall completion extends
        w_pts = features.cloud[outline[walls]] - outline_drop[walls][:, None] * axis
        w_in = np.abs((w_pts - features.centroid) @ axis - middle) <= slice_width
        lateral = unit(approach)
        pools = [np.vstack([features.cloud[slab], w_pts[w_in & (outline_side[walls] == j)]]) for j in (0, 1)]
        # the copies lie within depth of their top slab's extreme, which lies within depth of this slab's
        moved = _face_middles(features, pools, closing, lateral, initial, 2.0 * outline_depth)
        if moved is not None:
            observed = features.cloud[slab]
            initial = moved
            predicted = [not bool(np.any(np.all(observed == p, axis=1))) for p in moved]
            initial_voxel = features.tree.query(initial)[1]
    if equator is not None:  # an initial point off a round section's widest line moves onto it
        c0 = equator[0]
        eq = np.flatnonzero(np.isfinite(outline_equator))
        e_pts = _equator_points(c0, axis, closing, features.cloud[outline[eq]], outline_side[eq], outline_equator[eq])
        for j in (0, 1):
            mine = e_pts[outline_side[eq] == j]
            if mine.shape[0] == 0 or abs((initial[j] - c0) @ features.up) <= 2.0 * outline_depth:
                continue
            k = int(np.argmin(np.abs((mine - features.centroid) @ axis - middle)))
            initial = initial.copy()
            initial[j] = mine[k]
            predicted[j] = True
        initial_voxel = features.tree.query(initial)[1]
    width = float((initial[1] - initial[0]) @ closing)
    return GraspFrame(
        axis=axis,
        closing=closing,
        approach=unit(approach),
        slice_mask=mask,
        initial=initial,
        initial_voxel=np.asarray(initial_voxel, dtype=np.int64),
        width=width,
        name=name,
        outline=outline,
        outline_side=outline_side,
        outline_mirror=outline_mirror,
        outline_drop=outline_drop,
        outline_equator=outline_equator,
        equator=equator,
        initial_predicted=(predicted[0], predicted[1]),
        middle=float(middle),
        beside_handle=beside_handle,
    )


def grasp_frames(features: ObjectFeatures, params: ObjectParams = ObjectParams()) -> list[GraspFrame]:
    """The grasp hypotheses of an object, preferred first.

    A lying object is closed across, through its grasping plane, parallel to the table
    (``closing = up x axis``); a second frame closes end to end (along the axis) with the fingers
    spread across it, used when the first does not fit. A standing object (axis near the table
    normal) whose footprint is a rectangle (a box: the convex hull fills at least
    ``BOX_FOOTPRINT_FILL`` of its minimum-area rectangle) is closed across the rectangle's
    sides, narrowest first, then across the line of sight; any other standing object (round)
    across the line of sight first, so that both initial points are on the visible outline,
    then across the footprint's sides. Last, any object is closed across its footprint's
    narrowest width (rotating calipers, :func:`_footprint_narrowest`) unless an earlier closing
    lies within ``NARROWEST_NEW_DEG`` of it; a lying object's axis is then ``up x closing``.
    """
    return list(iter_grasp_frames(features, params))


def _closings(features: ObjectFeatures, cut: bool = False, params: ObjectParams = ObjectParams()):
    """The ``(axis, closing)`` pairs of :func:`grasp_frames`, preferred first, one at a time:
    the last (the footprint's narrowest width) is computed only when the others are used up.

    ``cut`` (the object is cut by the image border): a standing object whose seen footprint is
    no rectangle but whose side normals vote for a face direction is a box the border clips
    (:func:`cut_box_faces`). It is closed across the line of sight first, as any standing
    object that is no box, and then across its faces, the narrower seen first: the clipped
    footprint says nothing of its sides, and a cut object is closed across its first closing,
    these faces or a round section only (:func:`pipeline.grasp_object`)."""
    a, up = features.major_axis, features.up
    primary = across_sight(features)
    if not features.upright:  # lying: across, then end to end with the fingers spread across the object
        closings = [(a, primary), (primary, a)]
    else:
        footprint, fill = _footprint_axes(features.cloud, up)
        faces = cut_box_faces(features, params) if cut and fill < BOX_FOOTPRINT_FILL else []
        if fill >= BOX_FOOTPRINT_FILL:  # a box: its sides, narrowest first, then across the line of sight unless that is one
            ordered = footprint + ([primary] if all(abs(c @ primary) <= 0.999 for c in footprint) else [])
        elif faces:  # a box the image border clips: across the line of sight, then across its faces, the narrower seen first
            near = np.cos(np.radians(NARROWEST_NEW_DEG))
            faces = [f for f in faces if abs(float(f @ primary)) < SAME_CLOSING_COS]
            ordered = [primary] + faces + [c for c in footprint if all(abs(c @ f) < near for f in faces + [primary])]
        else:
            ordered = [primary] + [c for c in footprint if abs(c @ primary) <= 0.999]
            handle = _object_handle(features, a)
            if handle is not None:  # a standing mug: first across its body beside the handle, not onto it
                beside = unit(np.cross(a, handle[0]))
                near = np.cos(np.radians(NARROWEST_NEW_DEG))
                ordered = [beside] + [c for c in ordered if abs(c @ beside) < near]
        closings = [(a, c) for c in ordered]
    yield from closings
    # Last, across the footprint's narrowest width (rotating calipers), unless a closing above
    # already runs within NARROWEST_NEW_DEG of it: a rounded footprint (a lying potted meat can)
    # fits no rectangle, and its PCA axis can lie 30 degrees off, so that every frame above is
    # wider than the object across its narrowest.
    narrowest = _footprint_narrowest(features.cloud, up)
    if narrowest is not None and all(abs(float(c @ narrowest)) < np.cos(np.radians(NARROWEST_NEW_DEG)) for _, c in closings):
        yield (unit(np.cross(up, narrowest)) if not features.upright else a, narrowest)


def across_sight(features: ObjectFeatures) -> np.ndarray:
    """A lying object's closing across its axis along the table (``up x axis``); a standing
    one's across the line of sight (``axis x sight``, its horizontal part), or, seen straight
    along its axis, across its slice's wider direction."""
    a, up = features.major_axis, features.up
    if not features.upright:
        return unit(np.cross(up, a))
    sight = unit(features.centroid) if np.linalg.norm(features.centroid) > 1e-6 else -up
    sight_h = sight - (sight @ a) * a
    if np.linalg.norm(sight_h) > 0.1:
        return unit(np.cross(a, sight_h))
    _, _, axes = orthonormal_axes(features.points - np.outer((features.points - features.centroid) @ a, a))
    return unit(axes[1])


def cut_box_faces(features: ObjectFeatures, params: ObjectParams = ObjectParams()) -> list[np.ndarray]:
    """The closings across a standing box's faces, the narrower seen first, for an object the
    image border cuts (:func:`_closings`; :func:`pipeline.grasp_object` tries both): the face
    direction its side normals vote for (:func:`_face_axis`), or sharper ones (over
    :func:`face_radius`) when the voxels' give none (a 30 mm face is two voxel normals' balls
    across for a 25 mm tip, and most of them mix it with an edge), and the direction at right
    angles to it, each replaced by the clipped footprint rectangle's side within
    ``NARROWEST_NEW_DEG`` of it, if any. None (``[]``) for a round body (its footprint on a circle, :func:`_body_circle`),
    whose short seen arc can vote too. Whether its footprint is a rectangle is the caller's
    test. Kept in ``features.cache``."""
    if "cut_box_faces" not in features.cache:
        up = features.up
        face = _face_axis(features.normals, up)
        small = face_radius(features.leaf, params)
        if face is None and small < normal_radius(features.leaf, params):
            face = _face_axis(_sharp_normals(features.points, features.cloud, small, features.centroid, features.cache), up)
        faces = []
        if face is not None and _body_circle(_thinned(features.cloud), up) is None:
            faces = [face, unit(np.cross(up, face))]
            # A side of the clipped footprint's rectangle within NARROWEST_NEW_DEG of a face stands
            # for it: fitted to the same points, it is as good a line, and near the border a
            # fraction of a degree decides whether a stroke starts inside the image.
            sides = _footprint_axes(features.cloud, up)[0]
            near = np.cos(np.radians(NARROWEST_NEW_DEG))
            faces = [max(sides, key=lambda c: abs(float(c @ f))) if any(abs(float(c @ f)) >= near for c in sides) else f for f in faces]
            faces = sorted(faces, key=lambda c: float(np.ptp(features.cloud @ c)))
        features.cache["cut_box_faces"] = faces
    return features.cache["cut_box_faces"]


def _built_frames(features: ObjectFeatures, closings, params: ObjectParams):
    """The frames of ``(axis, closing)`` pairs, built one at a time (the first is "primary")."""
    first = True
    for axis, closing in closings:
        frame = _frame(features, axis, closing, "primary" if first else "secondary", params)
        if frame is not None:
            first = False
            yield frame


def observed_frame(features: ObjectFeatures, frame: GraspFrame, params: ObjectParams = ObjectParams()) -> GraspFrame | None:
    """``frame`` rebuilt without the hidden-side completion (its outline and initial points from
    the observed points only) at the same grasping plane (a moved one stays moved), or None when
    it had nothing completed."""
    if not any(frame.initial_predicted) and not np.isfinite(frame.outline_mirror).any() and not (_drops(frame) > 0).any() and not _on_equator(frame).any():
        return None
    seen = _frame(features, frame.axis, frame.closing, frame.name, dataclasses.replace(params, complete_hidden_side=False), middle=frame.middle if np.isfinite(frame.middle) else None)
    return None if seen is None else dataclasses.replace(seen, beside_handle=frame.beside_handle)  # the same grasping plane


def hand_position(features: ObjectFeatures, frame: GraspFrame, windows: list[tuple[float, float]], max_width: float) -> float | None:
    """Where along ``frame.axis`` (from the centroid) a grasping plane gives every finger some of
    the object to hold, for a frame whose plane gave none; None when no position does better.

    ``windows`` are the thumb's and each finger's ``(lo, hi)`` offsets from the plane along the
    spread axis (the gripper's apertures), for the thumb on side A; on side B the spread axis is
    reversed, so the mirrored windows count too. The object's section is measured in slabs
    ``HAND_BIN_M`` thick along the axis, as the extent of its observed points along ``closing``
    (none where the slab is wider than ``max_width``, the gripper's opening), and counts no more
    than the ``HAND_CAP_PERCENTILE`` of the sections (a handle beside a mug's body does not draw
    the plane onto it). A position's worth is that of its weakest window, a window's the widest
    section in it. Unless the old position is worth ``HAND_NEAR_BEST`` of the best already (then
    the frame failed for another reason), the plane moves to the middle of the run of positions
    worth that much that lies nearest the old one (so that the hand is as far from where the
    object narrows as it can be), if that lies ``HAND_MIN_MOVE_M`` or more away. A plane moved
    clear of a handle (:func:`_clear_of_handles`, ``frame.beside_handle``) stays where it is:
    the handle is what it keeps away from.

    The middle of a lying object's extent can fall where it narrows: a screwdriver's plane
    between its 30 mm handle and its 7 mm shaft leaves the fingers spread towards the shaft
    nothing within reach, while the handle alone holds a whole 85 mm hand.
    """
    if frame.beside_handle or not np.isfinite(frame.middle):
        return None  # its plane keeps clear of a handle (the hand's place is where it is), or is not known
    old = frame.middle
    along = (features.cloud - features.centroid) @ frame.axis
    across = (features.cloud - features.centroid) @ frame.closing
    lo_edge = float(along.min())
    bins = np.floor((along - lo_edge) / HAND_BIN_M).astype(np.int64)
    n = int(bins.max()) + 1
    top = np.full(n, -np.inf)
    low = np.full(n, np.inf)
    np.maximum.at(top, bins, across)
    np.minimum.at(low, bins, across)
    section = np.where(np.isfinite(top), top - low, 0.0)
    section[section > max_width] = 0.0
    if np.any(section > 0):  # a protrusion (a mug's handle) counts no more than the object's common width
        section = np.minimum(section, np.percentile(section[section > 0], HAND_CAP_PERCENTILE))
    centres = lo_edge + (np.arange(n) + 0.5) * HAND_BIN_M

    def worth(x: np.ndarray) -> np.ndarray:  # (X,) positions -> their weakest window's widest section, either side
        sides = []
        for sign in (1.0, -1.0):
            weakest = np.full(x.size, np.inf)
            for lo, hi in windows:
                a, b = sorted((sign * lo, sign * hi))
                first = np.clip(np.floor((x + a - lo_edge) / HAND_BIN_M).astype(np.int64), 0, n)
                last = np.clip(np.floor((x + b - lo_edge) / HAND_BIN_M).astype(np.int64) + 1, 0, n)
                # the widest section in [first, last) of each position: a window spans a few
                # bins, so a maximum taken bin by bin over its width (not over the positions)
                span = int(np.max(last - first)) if x.size else 0
                best = np.zeros(x.size)
                for k in range(max(span, 0)):
                    idx = first + k
                    ok = idx < last
                    best = np.where(ok, np.maximum(best, section[np.minimum(idx, n - 1)]), best)
                weakest = np.minimum(weakest, best)
            sides.append(weakest)
        return np.maximum(*sides)

    values = worth(centres)
    best = float(values.max()) if values.size else 0.0
    if best <= 0.0 or float(worth(np.array([old]))[0]) >= HAND_NEAR_BEST * best:
        return None  # nowhere to hold, or the hand already holds it here (the frame failed for another reason)
    # the middle of the run of good positions nearest the old one: as far from where it narrows as it can be
    good = np.flatnonzero(values >= HAND_NEAR_BEST * best)
    breaks = np.flatnonzero(np.diff(good) > 1)
    starts, ends = good[np.r_[0, breaks + 1]], good[np.r_[breaks, good.size - 1]]
    gap = np.maximum(0.0, np.maximum(centres[starts] - old, old - centres[ends]))
    run = int(np.argmin(gap))
    x = float(0.5 * (centres[starts[run]] + centres[ends[run]]))
    if abs(x - old) < HAND_MIN_MOVE_M:
        return None
    return x


def straddle_frames(features: ObjectFeatures, frame: GraspFrame, windows: list[tuple[float, float]], max_width: float, min_gain: float) -> list[GraspFrame]:
    """``frame`` with one initial point moved nearer along ``closing`` to where the fingers meet
    the object, for a frame wider than ``max_width`` at its plane: :func:`straddle_frame` for
    side A, then side B, those that exist (none, one or two frames)."""
    found = (straddle_frame(features, frame, windows, max_width, min_gain, side) for side in (0, 1))
    return [f for f in found if f is not None]


def straddle_frame(features: ObjectFeatures, frame: GraspFrame, windows: list[tuple[float, float]], max_width: float, min_gain: float, side: int) -> GraspFrame | None:
    """``frame`` with the initial point of ``side`` (0 = A, 1 = B) moved nearer along ``closing``
    to where the fingers on that side meet the object, or None.

    ``windows`` are the thumb's and each finger's ``(lo, hi)`` offsets from the plane along the
    spread axis, as for :func:`hand_position`. The fingers on one side put the thumb on the other,
    which fixes the spread axis (``approach x closing``, the closing from the thumb's side:
    :func:`candidates.side_candidates`), so the side reads the windows one way round only. The
    side's outline points (completed ones included) within a finger's window are the surface
    that finger closes onto; when every finger's window holds some and their farthest reaches
    ``min_gain`` or more short of the side's initial point, that point moves along ``closing``
    to the farthest, and the frame is kept if it then fits the opening (``max_width``). The
    fingers then straddle the part of the object the thumb closes onto: a lying cross's arm,
    whose middle is 160 mm across either way, is held with the thumb on that arm's end and the
    fingers on the crossing arm's far face, either side of it.
    """
    if frame.outline is None or frame.outline.size == 0 or not np.isfinite(frame.middle) or len(windows) < 2:
        return None
    points, _ = outline_points(features, frame)
    along = (points - features.centroid) @ frame.axis - frame.middle
    reach = (points - features.centroid) @ frame.closing
    sign = 1.0 if side == 1 else -1.0
    mine = frame.outline_side == side
    spread = np.cross(frame.approach, sign * frame.closing)  # the hand's spread axis with the thumb opposite
    flip = 1.0 if float(spread @ frame.axis) >= 0.0 else -1.0
    best = -np.inf
    for lo, hi in windows[1:]:
        a, b = sorted((flip * lo, flip * hi))
        inside = mine & (along >= a) & (along <= b)
        if not inside.any():  # a finger that meets nothing of this side
            return None
        best = max(best, float(np.max(sign * reach[inside])))
    current = sign * float((frame.initial[side] - features.centroid) @ frame.closing)
    if best > current - min_gain:
        return None
    initial = frame.initial.copy()
    initial[side] = initial[side] - (current - best) * sign * frame.closing
    width = float((initial[1] - initial[0]) @ frame.closing)
    if width > max_width:
        return None
    predicted = list(frame.initial_predicted)
    predicted[side] = True  # where the fingers' line crosses the plane: no point of the object
    return dataclasses.replace(
        frame, initial=initial, initial_voxel=np.asarray(features.tree.query(initial)[1], dtype=np.int64),
        width=width, initial_predicted=tuple(predicted),
    )


def shifted_frame(features: ObjectFeatures, frame: GraspFrame, middle: float, params: ObjectParams = ObjectParams()) -> GraspFrame | None:
    """``frame`` rebuilt with its grasping plane ``middle`` along its axis from the centroid (:func:`hand_position`)."""
    return _frame(features, frame.axis, frame.closing, frame.name, params, middle=middle)


def iter_grasp_frames(features: ObjectFeatures, params: ObjectParams = ObjectParams(), cut: bool = False):
    """:func:`grasp_frames` one at a time: a frame's outline (and completion) is computed only
    when it is asked for, so a search that succeeds with the first frame never builds the rest.
    ``cut``: the object is cut by the image border (:func:`_closings`)."""
    return _built_frames(features, _closings(features, cut, params), params)


def _round_circle(xy: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The circle (centre (2,), radius) that (K, 2) points lie on, or None: RMS residual at most
    ``ROUND_RMS_SHARE`` of its radius (or ``ROUND_RMS_FLOOR_M``), over at least
    ``ROUND_MIN_ARC_DEG`` of it."""
    centre, r, rms = fit_circle(xy)
    if r <= 0 or rms > max(ROUND_RMS_SHARE * r, ROUND_RMS_FLOOR_M):
        return None
    angle = np.sort(np.arctan2(xy[:, 1] - centre[1], xy[:, 0] - centre[0]))
    widest_gap = float(np.diff(np.r_[angle, angle[0] + 2.0 * np.pi]).max())
    if np.degrees(2.0 * np.pi - widest_gap) < ROUND_MIN_ARC_DEG:
        return None
    return centre, float(r)


def section_diameter(features: ObjectFeatures, frame: GraspFrame) -> float | None:
    """The diameter of the frame's grasping-plane slice when its points lie on a circle (a can
    or bottle, standing or lying), else None.

    One view shows a round section on one side only, and the grazing rays at its silhouette
    drop out, so its observed extremes are a chord's. The circle fitted (algebraic least
    squares, in the plane orthogonal to ``frame.axis``) to the points of the slice gives the
    section's true width whatever part of it is seen. The slice is round when the points'
    RMS distance from the circle is at most ``ROUND_RMS_SHARE`` of its radius (or
    ``ROUND_RMS_FLOOR_M``, the sensor's noise, if more) and they span at least
    ``ROUND_MIN_ARC_DEG`` of it: a box's section (corners, flat faces) is not.
    """
    pts = features.cloud[frame.slice_mask] - features.centroid
    if pts.shape[0] < 10 or not np.isfinite(pts).all():
        return None
    circle = _round_circle(np.c_[pts @ frame.closing, pts @ unit(np.cross(frame.axis, frame.closing))])
    return None if circle is None else 2.0 * circle[1]


def _footprint_hull(points: np.ndarray, up: np.ndarray) -> tuple | None:
    """The points' footprint on the table: its convex hull's vertices (H, 2) in the table basis
    ``e1, e2`` (orthogonal to ``up``), its edge directions and their normals (H, 2), the hull's
    extent along and across each edge (H,), and the basis; None without a hull."""
    from scipy.spatial import ConvexHull, QhullError

    e1, e2 = _plane_basis(up)
    flat = np.stack([points @ e1, points @ e2], axis=1)
    try:
        hull = flat[ConvexHull(flat).vertices]
    except (QhullError, ValueError):
        return None
    edges = np.roll(hull, -1, axis=0) - hull
    dirs = edges / np.maximum(np.linalg.norm(edges, axis=1, keepdims=True), 1e-12)
    normals = np.stack([-dirs[:, 1], dirs[:, 0]], axis=1)
    along = np.ptp(hull @ dirs.T, axis=0)
    across = np.ptp(hull @ normals.T, axis=0)
    return hull, dirs, normals, along, across, e1, e2


def _footprint_narrowest(points: np.ndarray, up: np.ndarray) -> np.ndarray | None:
    """The direction (3,) across which the points' footprint is narrowest (rotating calipers:
    the normal of the hull edge with the least extent across it), or None without a hull."""
    footprint = _footprint_hull(points, up)
    if footprint is None:
        return None
    _, _, normals, _, across, e1, e2 = footprint
    k = int(np.argmin(across))
    return unit(normals[k, 0] * e1 + normals[k, 1] * e2)


def _footprint_axes(points: np.ndarray, up: np.ndarray) -> tuple[list[np.ndarray], float]:
    """The two axes of the minimum-area rectangle around the points' footprint on the table
    (rotating calipers over the 2-D convex hull), the narrower direction first, and the fraction
    of the rectangle the hull fills (1 for a rectangle, pi / 4 for a disc; 0 without a hull)."""
    footprint = _footprint_hull(points, up)
    if footprint is None:
        return [], 0.0
    hull, dirs, normals, along, across, e1, e2 = footprint
    k = int(np.argmin(along * across))
    x, y = hull[:, 0], hull[:, 1]
    area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    fill = area / max(float(along[k] * across[k]), 1e-18)
    narrow, wide = (normals[k], dirs[k]) if across[k] <= along[k] else (dirs[k], normals[k])
    return [unit(narrow[0] * e1 + narrow[1] * e2), unit(wide[0] * e1 + wide[1] * e2)], fill

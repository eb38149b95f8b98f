"""Fingertip collision checks: the table plane and the other objects of the scene."""

from __future__ import annotations

import itertools

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .geometry import SightLines, take_rows, voxel_representatives
from .plane import project_2d, signed_distance

__all__ = ["Obstacles", "tip_centres", "table_clear", "objects_clear", "strokes_clear_of_others", "hidden_by_others", "outside_view"]

CLOSING_STROKE_M = 0.04  # a fingertip closes from this far outside its contact; the whole stroke must clear the table
TABLE_CLEARANCE_M = 0.002  # a tip stays this far above the estimated table (plane-fit and sensor noise)


OCCLUSION_ANGLE_RAD = 0.006  # a point's line of sight: scene points within this angle of it (about 5 mm at 0.8 m)
OCCLUSION_TOLERANCE_M = 0.01  # an occluder is at least this much nearer to the camera than the point
VIEW_MARGIN_PX = 2.0  # a point projecting this close to the image border or beyond it was not seen


@dataclass(frozen=True, eq=False)
class Obstacles:
    """What fingertips must not penetrate: the table plane and the points of every object.

    ``points`` (M, 3) are the scene's above-table points (downsampled), ``owner`` (M,) the
    object id of each (-1 for points in no object).
    """

    plane: np.ndarray | None
    points: np.ndarray
    owner: np.ndarray
    tree: cKDTree | None
    cache: dict = field(default_factory=dict, repr=False)  # the lines-of-sight index, built on first use

    @classmethod
    def build(cls, plane: np.ndarray | None, points: np.ndarray, owner: np.ndarray) -> "Obstacles":
        # Unbalanced: about 4 times faster to build; ball queries return the same sets.
        tree = cKDTree(points, balanced_tree=False, compact_nodes=False) if points.shape[0] else None
        return cls(plane=plane, points=points, owner=owner, tree=tree)


def tip_centres(points: np.ndarray, closing: np.ndarray, radius: float, is_thumb: bool) -> np.ndarray:
    """Centres of fingertip spheres touching (K, 3) contacts from outside along the closing line.

    The thumb closes along ``closing`` (its tip sits behind the contact, at ``p - r closing``);
    the fingers close against it (``p + r closing``).
    """
    return points - radius * closing if is_thumb else points + radius * closing


def table_clear(centres: np.ndarray, plane: np.ndarray | None, radius: float) -> np.ndarray:
    """(K,) True where a tip sphere of ``radius`` at each centre stays ``TABLE_CLEARANCE_M`` above the table plane.

    The plane is estimated from noisy points, so a tip planned to graze it may sink into the real
    table by a millimetre or two: the clearance keeps it off."""
    if plane is None:
        return np.ones(centres.shape[0], dtype=bool)
    return signed_distance(centres, plane) >= radius + TABLE_CLEARANCE_M


def objects_clear(centres: np.ndarray, radius: float, obstacles: Obstacles, object_id: int) -> np.ndarray:
    """(K,) True where a tip sphere at each centre contains no point of another object."""
    if obstacles.tree is None or centres.shape[0] == 0:
        return np.ones(centres.shape[0], dtype=bool)
    rows, flat = _ball_hits(obstacles.tree, centres, radius * (1 - 1e-9))
    if flat.size == 0:
        return np.ones(centres.shape[0], dtype=bool)
    foreign = (obstacles.owner[flat] != object_id).astype(np.float64)
    return np.bincount(rows, weights=foreign, minlength=centres.shape[0]) == 0


def strokes_clear_of_others(ends: np.ndarray, outward: np.ndarray, radius: float, length: float, obstacles: Obstacles, object_id: int) -> np.ndarray:
    """(K,) True where a tip sphere of ``radius`` moving from ``ends + length outward`` to each
    of the (K, 3) ``ends`` (``outward`` (K, 3) unit vectors) sweeps no point of another object
    (nor of no object): the capsule around each stroke holds none of them."""
    if obstacles.tree is None or ends.shape[0] == 0:
        return np.ones(ends.shape[0], dtype=bool)
    rows, flat = _ball_hits(obstacles.tree, ends + 0.5 * length * outward, (0.5 * length + radius) * (1 - 1e-9))
    foreign = obstacles.owner[flat] != object_id
    rows, flat = rows[foreign], flat[foreign]
    if flat.size == 0:
        return np.ones(ends.shape[0], dtype=bool)
    d = take_rows(obstacles.points, flat) - take_rows(ends, rows)
    direction = take_rows(outward, rows)
    along = np.clip(np.einsum("ij,ij->i", d, direction), 0.0, length)
    off = d - along[:, None] * direction
    inside = np.einsum("ij,ij->i", off, off) < (radius * (1 - 1e-9)) ** 2
    return np.bincount(rows[inside], minlength=ends.shape[0]) == 0


def _ball_hits(tree: cKDTree, centres: np.ndarray, radius) -> tuple[np.ndarray, np.ndarray]:
    """The tree's points within ``radius`` (a number, or one per centre) of each of the (K, D)
    centres, flattened: for each hit the centre's row and the point's index, both (H,) int64."""
    hits = tree.query_ball_point(centres, radius)
    counts = np.fromiter(map(len, hits), dtype=np.int64, count=len(hits))  # map: no generator frame per list
    flat = np.fromiter(itertools.chain.from_iterable(hits), dtype=np.int64, count=int(counts.sum()))
    return np.repeat(np.arange(len(hits)), counts), flat


def hidden_by_others(points: np.ndarray, obstacles: Obstacles, object_id: int, neighbours: int = 16) -> np.ndarray:
    """(K,) True where another object hides a point from the camera at the origin.

    Such a point lies in space the camera could not see: the object may go on there behind its
    occluder (one view shows only the part of an occluded object that sticks out), so a
    fingertip planned to start there may start inside it. A scene point of another object (or
    of no object) within ``OCCLUSION_ANGLE_RAD`` of the point's line of sight and
    ``OCCLUSION_TOLERANCE_M`` nearer to the camera hides it. The object's own points do not:
    its own unseen side is what the completion models.
    """
    if "sight" not in obstacles.cache:  # the scene's lines of sight, indexed on first use
        obstacles.cache["sight"] = SightLines(obstacles.points)
    sight = obstacles.cache["sight"]
    hit, idx, q_rng = sight.near(points, OCCLUSION_ANGLE_RAD, neighbours)
    owner = obstacles.owner[sight.kept][idx]
    occluder = hit & (owner != object_id) & (sight.ranges[idx] < q_rng[:, None] - OCCLUSION_TOLERANCE_M)
    return occluder.any(axis=1)


def outside_view(points: np.ndarray, intrinsics) -> np.ndarray:
    """(K,) True where a point (camera frame) projects outside the image, within
    ``VIEW_MARGIN_PX`` of its border, or lies behind the camera: space the camera did not see,
    where an object cut by the image border may go on."""
    points = np.asarray(points, dtype=np.float64)
    z = points[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = intrinsics.fx * points[:, 0] / z + intrinsics.cx
        v = intrinsics.fy * points[:, 1] / z + intrinsics.cy
    m = VIEW_MARGIN_PX
    inside = (z > 0) & (u >= m - 0.5) & (u <= intrinsics.width - 0.5 - m) & (v >= m - 0.5) & (v <= intrinsics.height - 0.5 - m)
    return ~inside


OWN_EARLY_MAX = 1.0  # a closing tip may meet its own object at most this many tip radii before its contact...
OWN_REACH = 2.0  # ...over the last this many tip radii of its stroke
OWN_SPACING = 1.0 / 3.0  # the object's points for that check: one per this share of a tip radius


def own_points(cloud: np.ndarray, radius: float, cache: dict) -> tuple[np.ndarray, cKDTree]:
    """An object's (N, 3) cloud thinned to one point per ``OWN_SPACING`` tip radii, and its
    tree, for :func:`own_clear`; built once per tip radius and kept in ``cache``."""
    key = ("own", radius)
    if key not in cache:
        rep, _ = voxel_representatives(cloud, OWN_SPACING * radius)
        own = take_rows(cloud, rep)  # one copy, for the points and their tree
        cache[key] = (own, cKDTree(own))
    return cache[key]


def own_clear(centres: np.ndarray, outward: np.ndarray, radius: float, points: np.ndarray, tree: cKDTree, reach_radii: float = OWN_REACH) -> np.ndarray:
    """(K,) whether a tip sphere of ``radius`` closing onto its contact, its centre moving from
    ``centres + reach_radii radius outward`` (``OWN_REACH`` by default) to each of the (K, 3)
    ``centres`` (``outward`` (3,) or (K, 3) unit vectors), meets none of the
    object's own (P, 3) ``points`` (``tree`` over them) more than ``OWN_EARLY_MAX`` radii before
    it gets there: a wall beside the contact (a clamp's jaw) would stop it early. A tip closing
    along its contact's normal meets the surface at its contact; onto a flat face tilted by t it
    meets it ``r (1 - cos t) / cos t`` early, one radius at 60 degrees, and onto a convex one
    later than that."""
    if centres.shape[0] == 0 or points.shape[0] == 0:
        return np.ones(centres.shape[0], dtype=bool)
    reach = reach_radii * radius
    outward = np.broadcast_to(np.asarray(outward, dtype=np.float64), centres.shape)
    rows, flat = _ball_hits(tree, centres + 0.5 * reach * outward, 0.5 * reach + radius)
    if flat.size == 0:
        return np.ones(centres.shape[0], dtype=bool)
    d = take_rows(points, flat) - take_rows(centres, rows)
    along = np.einsum("ij,ij->i", d, take_rows(outward, rows))
    off2 = np.einsum("ij,ij->i", d, d) - along**2
    half = np.sqrt(np.maximum(radius**2 - off2, 0.0))  # the sphere holds the point while its centre is within this of it along the line
    met = (off2 < radius**2) & (along - half <= reach)  # held somewhere on the checked stroke
    touch = np.where(met, np.minimum(along + half, reach), -np.inf)  # the centre's offset when it first holds it (reach: from the start)
    worst = np.full(centres.shape[0], -np.inf)
    np.maximum.at(worst, rows, touch)
    return worst <= OWN_EARLY_MAX * radius


def own_columns(
    cloud: np.ndarray, radius: float, plane: np.ndarray, cache: dict
) -> tuple[np.ndarray, np.ndarray, cKDTree]:
    """An object's columns, for :func:`columns_clear`: of its :func:`own_points`, the highest in
    each square of ``OWN_SPACING`` tip radii on the table, as (C, 2) positions in the table's
    plane (:func:`plane.project_2d`), (C,) heights above it and a tree over the positions;
    built once per tip radius and table and kept in ``cache``.

    What one view shows of an object resting on a table is its surface facing the camera; below a
    seen surface the object is taken to be solid down to the table. The side of a cross's arm
    turned away from the camera is not seen, but its top edge is, and the arm stands below it."""
    key = ("columns", radius, tuple(np.asarray(plane, dtype=np.float64).tolist()))
    if key not in cache:
        own, _ = own_points(cloud, radius, cache)
        xy = project_2d(own, plane)
        height = signed_distance(own, plane)
        cell = np.floor(xy / (OWN_SPACING * radius)).astype(np.int64)
        order = np.lexsort((-height, cell[:, 1], cell[:, 0]))  # by square, the highest first
        ordered = cell[order]
        first = np.r_[True, np.any(ordered[1:] != ordered[:-1], axis=1)]
        keep = np.sort(order[first])
        cache[key] = (take_rows(xy, keep), take_rows(height, keep), cKDTree(take_rows(xy, keep)))
    return cache[key]


COLUMNS_MIN_LEVEL = 0.5  # strokes steeper than 60 degrees (a smaller horizontal share) are left to own_clear


def columns_clear(
    centres: np.ndarray,
    outward: np.ndarray,
    radius: float,
    plane: np.ndarray,
    columns: tuple[np.ndarray, np.ndarray, cKDTree],
    reach_radii: float = OWN_REACH,
) -> np.ndarray:
    """(K,) whether a tip sphere of ``radius`` closing onto its contact, its centre moving from
    ``centres + reach_radii radius outward`` to each of the (K, 3) ``centres`` (``outward`` (3,)
    or (K, 3) unit vectors), meets none of the object's ``columns`` (:func:`own_columns`: solid
    from the table up to each seen point) more than ``OWN_EARLY_MAX`` radii before it gets there.

    :func:`own_clear` asks the same of the seen points alone, so a tip closing beside a wall seen
    only by its top edge passes below the edge. Strokes are measured in the table plane, for
    strokes about level (a hand closes within 10 degrees of it; one steeper than 60 degrees is
    not judged here): a column at horizontal distance ``rho`` from the sphere's centre holds it
    when ``rho < r`` and the column's top reaches the sphere, no more than ``sqrt(r^2 - rho^2)``
    below the centre where the stroke passes the column nearest. A convex object's columns lie
    no nearer a tip touching it above its widest line than the object does.

    Columns under a seen surface that goes on from the tip's end along the stroke (a run of them
    within half a radius of its line, from half a radius behind the end, without a gap of half a
    radius) do not count: the object reaches further than the planned contact (its unseen side
    completed too narrow), and the tip meets that same surface early, head on. A part met past
    free space, or beside the stroke, is in its way.
    """
    xy, height, tree = columns
    clear = np.ones(centres.shape[0], dtype=bool)
    if centres.shape[0] == 0 or xy.shape[0] == 0:
        return clear
    normal = np.asarray(plane[:3], dtype=np.float64)
    outward = np.broadcast_to(np.asarray(outward, dtype=np.float64), centres.shape)
    flat_out = project_2d(outward, np.r_[normal, 0.0])  # the stroke's direction in the table plane
    level = np.linalg.norm(flat_out, axis=1)  # its horizontal share per unit of stroke
    judged = np.flatnonzero(level >= COLUMNS_MIN_LEVEL)
    if judged.size == 0:
        return clear
    level = level[judged]
    flat_out = flat_out[judged] / level[:, None]
    rise = (take_rows(outward, judged) @ normal) / level  # height gained per metre outward in the table plane
    reach = reach_radii * radius * level
    flat_centres = project_2d(take_rows(centres, judged), plane)
    rows, flat = _ball_hits(tree, flat_centres + 0.5 * reach[:, None] * flat_out, 0.5 * reach + radius)
    if flat.size == 0:
        return clear
    d = take_rows(xy, flat) - take_rows(flat_centres, rows)
    along = np.einsum("ij,ij->i", d, take_rows(flat_out, rows))
    off2 = np.einsum("ij,ij->i", d, d) - along**2
    nearest = np.clip(along, 0.0, reach[rows])  # where the stroke passes the column nearest
    z = signed_distance(take_rows(centres, judged), plane)
    below = np.maximum(z[rows] + rise[rows] * nearest - height[flat], 0.0)  # the column's top under the centre there
    held2 = radius**2 - below**2  # the sphere holds the column within this squared horizontal distance
    half = np.sqrt(np.maximum(held2 - off2, 0.0))
    met = (off2 < held2) & (along - half <= reach[rows])
    # The run of columns along the stroke's line from its end: bin 0 is [-r/2, r/2), then bins of r/2.
    step = 0.5 * radius
    line = met & (off2 < step**2) & (along >= -step)
    n_bins = int(np.ceil(float(reach.max()) / step)) + 3
    bins = np.where(along < step, 0, 1 + np.floor((along - step) / step)).astype(np.int64)
    occupied = np.zeros((judged.size, n_bins + 1), dtype=bool)
    occupied[rows[line], np.minimum(bins[line], n_bins - 1)] = True  # the last bin stays empty
    run = np.argmin(occupied, axis=1)  # the first empty bin (0: no seen surface over the end)
    extent = np.where(run == 0, -np.inf, step + (run - 1) * step)  # along which the surface over the end goes on
    counted = met & (along >= extent[rows])
    touch = np.where(counted, np.minimum(along + half, reach[rows]), -np.inf)
    worst = np.full(judged.size, -np.inf)
    np.maximum.at(worst, rows, touch)
    clear[judged] = worst <= OWN_EARLY_MAX * radius * level
    return clear

"""Fingertip collision checks: the table plane and the other objects of the scene."""

from __future__ import annotations

import itertools

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .plane import signed_distance

__all__ = ["Obstacles", "tip_centres", "table_clear", "objects_clear"]

CLOSING_STROKE_M = 0.04  # a fingertip closes from this far outside its contact; the whole stroke must clear the table
TABLE_CLEARANCE_M = 0.002  # a tip stays this far above the estimated table (plane-fit and sensor noise)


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
    hits = obstacles.tree.query_ball_point(centres, radius * (1 - 1e-9))
    counts = np.fromiter((len(h) for h in hits), dtype=np.int64, count=len(hits))
    if counts.sum() == 0:
        return np.ones(centres.shape[0], dtype=bool)
    flat = np.fromiter(itertools.chain.from_iterable(hits), dtype=np.int64, count=int(counts.sum()))
    foreign = (obstacles.owner[flat] != object_id).astype(np.float64)
    rows = np.repeat(np.arange(len(hits)), counts)
    return np.bincount(rows, weights=foreign, minlength=len(hits)) == 0

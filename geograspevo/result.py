"""Result dataclasses and their JSON form (docs/output.md, geograspevo/schema/result.schema.json)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .params import TERM_NAMES

__all__ = ["SCHEMA_VERSION", "Contact", "Grasp", "ObjectResult", "DetectResult", "ObjectDebug"]

SCHEMA_VERSION = "1.1"
_DIGITS = 6  # JSON floats are rounded to 1e-6 (micrometres for positions) so output is reproducible


def _r(x: float) -> float:
    value = round(float(x), _DIGITS)
    return 0.0 if value == 0 else value  # no "-0.0"


def _vec(v: np.ndarray) -> list[float]:
    return [_r(x) for x in np.asarray(v, dtype=np.float64).reshape(-1)]


@dataclass(frozen=True)
class Contact:
    """One fingertip contact: finger name, position (3,), outward unit normal (3,).

    ``observed`` is True for a point of the observed surface (or within 5 mm of one, moved off a
    rim), False for a point on the unseen side of the object: the mirror image of an observed
    one, a copy of a standing object's top edge down its unseen wall, a point on a lying round
    object's unseen widest line (docs/algorithm.md, 4a), or a contact on a rim or an upper edge moved further down the side under it
    (docs/algorithm.md, "Off the rim").
    """

    finger: str
    position: tuple[float, float, float]
    normal: tuple[float, float, float]
    observed: bool = True

    def to_dict(self) -> dict[str, Any]:
        return {"finger": self.finger, "position": _vec(self.position), "normal": _vec(self.normal), "observed": bool(self.observed)}


@dataclass(frozen=True)
class Grasp:
    """A ranked grasp: the thumb's contact first, then the fingers in gripper order."""

    rank: int
    score: float
    score_normalized: float
    terms: dict[str, float]
    contacts: tuple[Contact, ...]
    width_m: float
    hypothesis: str
    thumb_side: str
    pose: Any = None  # pose.HandPose
    collision_free: bool = True
    quality: Any = None  # quality.GraspQuality

    def to_dict(self) -> dict[str, Any]:
        return {
            "rank": self.rank,
            "score": _r(self.score),
            "score_normalized": _r(self.score_normalized),
            "terms": {name: _r(self.terms[name]) for name in TERM_NAMES},
            "contacts": [c.to_dict() for c in self.contacts],
            "width_m": _r(self.width_m),
            "hypothesis": self.hypothesis,
            "thumb_side": self.thumb_side,
            "collision_free": bool(self.collision_free),
            "pose": self.pose.to_dict() if self.pose is not None else None,
            "quality": self.quality.to_dict() if self.quality is not None else None,
        }


@dataclass(frozen=True, eq=False)
class ObjectDebug:
    """Intermediate results of one object, kept for pictures and tests (not written to JSON)."""

    features: Any = None
    frame: Any = None
    sides: tuple = ()
    scores: tuple = ()


@dataclass(frozen=True, eq=False)
class ObjectResult:
    """One object cluster and its grasps (best first). ``indices`` index the scene's points: the
    cluster's ``n_points`` and, sorted in among them, the ``n_foot`` points of its ``foot``, which
    the plane's band took and the grasp search does not use (:func:`cluster.foot_owners`)."""

    id: int
    n_points: int
    centroid: np.ndarray
    major_axis: np.ndarray | None
    extent_m: float
    status: str
    reason: str
    grasps: tuple[Grasp, ...]
    rejected: dict[str, int] = field(default_factory=dict)  # candidate tuples removed per check
    indices: np.ndarray = field(repr=False, default=None)
    foot: np.ndarray = field(repr=False, default=None)  # scene indices of its foot, among ``indices`` (not searched)
    debug: ObjectDebug = field(repr=False, default_factory=ObjectDebug)

    @property
    def n_foot(self) -> int:
        return 0 if self.foot is None else int(self.foot.size)

    @property
    def cluster_indices(self) -> np.ndarray | None:
        """The scene indices of the cluster the grasp search used: ``indices`` without the foot."""
        if self.indices is None or self.foot is None or self.foot.size == 0:
            return self.indices
        return np.setdiff1d(self.indices, self.foot, assume_unique=True)

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "n_points": self.n_points,
            "n_foot": self.n_foot,
            "centroid": _vec(self.centroid),
            "major_axis": None if self.major_axis is None else _vec(self.major_axis),
            "extent_m": _r(self.extent_m),
            "status": self.status,
            "reason": self.reason,
            "rejected": {k: int(v) for k, v in self.rejected.items()},
            "grasps": [g.to_dict() for g in self.grasps],
        }


@dataclass(frozen=True, eq=False)
class DetectResult:
    """Everything one :func:`geograspevo.detect` run found. ``to_dict()`` is the CLI's JSON."""

    input: dict[str, Any]
    gripper: dict[str, Any]
    seed: int
    params: dict[str, Any]
    plane: dict[str, Any] | None
    objects: tuple[ObjectResult, ...]
    timing_ms: dict[str, float] | None
    warnings: tuple[str, ...]
    scene: Any = field(repr=False, default=None)
    filtered: np.ndarray = field(repr=False, default=None)  # scene indices inside the band-pass
    plane_inliers: np.ndarray = field(repr=False, default=None)  # the table: the plane's inliers but the objects' feet
    plane_model: Any = field(repr=False, default=None)

    def to_dict(self, timing: bool = True) -> dict[str, Any]:
        return {
            "schema_version": SCHEMA_VERSION,
            "units": "m",
            "frame": "camera_optical (x right, y down, z forward)",
            "input": self.input,
            "gripper": self.gripper,
            "seed": self.seed,
            "params": self.params,
            "plane": self.plane,
            "objects": [o.to_dict() for o in self.objects],
            "timing_ms": ({k: round(float(v), 3) for k, v in self.timing_ms.items()} if timing and self.timing_ms else None),
            "warnings": list(self.warnings),
        }

    @property
    def n_grasped(self) -> int:
        return sum(1 for o in self.objects if o.grasps)

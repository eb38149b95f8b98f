"""Stage parameters as frozen dataclasses, with the paper's defaults.

All lengths are metres unless the name says otherwise. ``DetectParams`` groups them for
:func:`geograspevo.detect`; each field can be replaced with :func:`dataclasses.replace`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field

from .errors import ConfigError

__all__ = [
    "FilterParams",
    "VeilParams",
    "PlaneParams",
    "ClusterParams",
    "ObjectParams",
    "RankingWeights",
    "DetectParams",
    "TERM_NAMES",
]

TERM_NAMES = ("antipodality", "curvature", "perpendicularity", "distance", "linearity")


def _finite_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


_KINDS = {
    "float": (lambda v: isinstance(v, numbers.Real) and not isinstance(v, bool), "a number"),
    "float | None": (lambda v: v is None or (isinstance(v, numbers.Real) and not isinstance(v, bool)), "a number or None"),
    "int": (lambda v: isinstance(v, numbers.Integral) and not isinstance(v, bool), "a whole number"),
    "bool": (lambda v: isinstance(v, bool), "true or false"),
    "str": (lambda v: isinstance(v, str), "a string"),
}


def _check_kinds(params, prefix: str) -> None:
    """Each field of a parameter dataclass holds a value of its annotated kind (before any
    comparison could raise a TypeError on, say, a string)."""
    for f in dataclasses.fields(params):
        check = _KINDS.get(f.type if isinstance(f.type, str) else getattr(f.type, "__name__", ""))
        value = getattr(params, f.name)
        if check is not None and not check[0](value):
            raise ConfigError(f"{prefix}{f.name}: expected {check[1]}, got {value!r}")


@dataclass(frozen=True)
class FilterParams:
    """Band-pass (pass-through) box in the camera frame, metres (paper: 1 m x 1 m x 1.5 m)."""

    x_min: float = -0.5
    x_max: float = 0.5
    y_min: float = -0.5
    y_max: float = 0.5
    z_min: float = 0.0
    z_max: float = 1.5

    def __post_init__(self) -> None:
        _check_kinds(self, "band-pass ")
        for axis in "xyz":
            lo, hi = getattr(self, f"{axis}_min"), getattr(self, f"{axis}_max")
            for name, value in ((f"{axis}_min", lo), (f"{axis}_max", hi)):
                if not _finite_number(value):
                    raise ConfigError(f"band-pass {name}: expected a finite number of metres, got {value!r}")
            if not lo < hi:
                raise ConfigError(f"band-pass {axis}: min {lo} must be below max {hi}")


@dataclass(frozen=True)
class VeilParams:
    """Mixed (flying) pixels of a depth image: pixels whose depth lies between a foreground edge
    and the background behind it, strung along the line of sight (docs/algorithm.md, section 1).

    A pixel is one when, in one of four image directions (row, column, both diagonals) and for a
    neighbour ``reach`` of 1 or 2 pixels, the two neighbours on either side of it are more than
    ``min_jump`` apart, the line joining them is within ``max_angle_deg`` of the pixel's line of
    sight (a surface seen that obliquely is no surface: more than 80 degrees of incidence), and
    the pixel is more than ``min_gap`` from each of them (a point of the edge itself stays).
    For depth images and organised clouds seen from the origin. A frame from a sensor that
    makes mixed pixels (``filtering.mixed_pixel_steps``: at least ``sensor_min_bridged`` of its
    depth steps, and ``sensor_share`` of them, have a pixel in between) is clustered without
    them, each going back to the object of its nearest point afterwards. In any other frame (a rendered one, a sensor that drops such
    pixels) a cluster that gets no grasp and is larger than the hand opens or too large
    (``pipeline._maybe_welded``) is clustered again without its mixed pixels, and its pieces
    replace it when there are two or more. ``enabled=False`` does neither; ``sensor_share``
    above 1 keeps to the second, and so does a frame with no bridged step at all.
    """

    enabled: bool = True
    max_angle_deg: float = 10.0
    min_jump: float = 0.02  # m
    min_gap: float = 0.01  # m
    sensor_share: float = 0.1  # a frame whose depth steps are bridged this often...
    sensor_min_bridged: int = 500  # ...and at least this many times has mixed pixels everywhere

    def __post_init__(self) -> None:
        _check_kinds(self, "veil ")
        if not (_finite_number(self.max_angle_deg) and 0 < self.max_angle_deg < 45):
            raise ConfigError(f"veil max_angle_deg: expected a number of degrees in (0, 45), got {self.max_angle_deg!r}")
        for name in ("min_jump", "min_gap"):
            value = getattr(self, name)
            if not (_finite_number(value) and value > 0):
                raise ConfigError(f"veil {name}: expected a positive number of metres, got {value!r}")
        if not self.min_gap < self.min_jump:
            raise ConfigError(f"veil min_gap {self.min_gap} must be below min_jump {self.min_jump}")
        if not (_finite_number(self.sensor_share) and self.sensor_share >= 0):
            raise ConfigError(
                f"veil sensor_share: expected a non-negative number (a share; above 1: never), got {self.sensor_share!r}"
            )
        if not (isinstance(self.sensor_min_bridged, numbers.Integral) and self.sensor_min_bridged >= 0):
            raise ConfigError(
                f"veil sensor_min_bridged: expected a whole number of at least 0, got {self.sensor_min_bridged!r}"
            )


@dataclass(frozen=True)
class PlaneParams:
    """RANSAC dominant-plane fit and the removal of the table and what lies below it."""

    distance_threshold: float = 0.01  # inlier band of the plane, m
    ransac_n: int = 3
    iterations: int = 1000  # at most
    min_iterations: int = 100  # at least, then RANSAC's stopping rule at ``confidence``
    confidence: float = 0.9999
    fit_voxel: float = 0.005  # RANSAC runs on a cloud downsampled to this voxel, m
    min_height: float = 0.01  # points closer to the plane than this are not objects, m
    max_height: float = 0.6  # points higher above the plane than this are not objects, m
    hull_margin: float = 0.02  # an object's footprint centre must lie this close to the table, m
    min_inliers: int = 500
    min_area: float = 0.02  # a support plane's inliers cover at least this (m^2), else it is an object's face
    # A table on a visible floor: a plane this parallel to the dominant one, fitted to a cluster too
    # large to be an object, covering at least this area (more than a graspable face), is the support.
    support_angle_deg: float = 10.0
    support_area: float = 0.15  # m^2
    support_min_height: float = 0.05  # ...at least this far above the dominant plane, m

    def __post_init__(self) -> None:
        _check_kinds(self, "plane.")
        if not 0.0 < self.confidence <= 1.0:
            raise ConfigError(f"plane.confidence: expected a number in (0, 1], got {self.confidence!r}")
        for name in ("distance_threshold", "min_height", "max_height", "min_area", "support_area"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"plane.{name}: expected a positive number, got {getattr(self, name)!r}")
        if not 0.0 <= self.support_angle_deg <= 90.0:
            raise ConfigError(f"plane.support_angle_deg: expected an angle in [0, 90] degrees, got {self.support_angle_deg!r}")
        if not 1 <= self.min_iterations or not 1 <= self.iterations:
            raise ConfigError(f"plane: iterations ({self.iterations}) and min_iterations ({self.min_iterations}) must be at least 1")


@dataclass(frozen=True)
class ClusterParams:
    """Euclidean (KD-tree) clustering of what the plane leaves."""

    tolerance: float = 0.015  # max gap between neighbouring points of one object, m
    voxel: float = 0.004  # clustering runs on this voxel grid, then labels go back to points, m
    min_points: int = 150  # smaller clusters are noise
    max_points: int = 400_000
    max_extent: float = 0.6  # clusters larger than this (m, bounding-box diagonal) are not objects
    # Touching objects: each Euclidean cluster is split where two smooth regions meet at a concave
    # crease or a step (docs/algorithm.md, section 1). False keeps the plain Euclidean clusters.
    split: bool = True
    normal_radius: float = 0.01  # voxel normals from the voxel centres within this, m
    region_curvature_max: float = 0.04  # voxels of higher surface variation are creases, not region seeds
    region_angle_deg: float = 10.0  # neighbouring voxels of one region: normals within this
    region_min_voxels: int = 8  # smaller regions are absorbed by their neighbours
    adjacency_voxels: float = 2.5  # region neighbours lie within this many voxel edges
    boundary_angle_deg: float = 15.0  # a boundary pair is smooth if its normals are within this (convex only if not)...
    tangent_angle_deg: float = 25.0  # ...and the pair runs along both surfaces (within this), not across a step
    boundary_vote: float = 0.6  # regions join when at least this share of their boundary pairs is convex or smooth
    # The inside of a cup or bowl, seen over a rim the sensor missed, rejoins its wall:
    container_roundness: float = 0.2  # a round wall's footprint fits a circle within this RMS share of its radius...
    container_radius_max: float = 0.15  # ...of at most this radius, m
    container_overlap: float = 0.85  # a piece with this share of its footprint in that circle...
    container_margin: float = 0.02  # ...and its top not above the wall's by more than this (m) is its inside
    container_rim_band: float = 0.01  # or the wall's rim (its centres this far below its top, m) fits such a circle and the piece reaches the wall's upper half
    container_small_share: float = 0.1  # a piece of fewer points than this share of another's, in its footprint hull and not above it, too
    sliver_height: float = 0.025  # such a small piece no higher than this above the table joins the piece it touches, m
    # An object's foot (its points below plane.min_height, which the plane's band takes) joins
    # it where it lies above this quantile of the plane inliers' distances (the table's noise)
    # and under its lowest clustered points (within ``foot_reach`` of one along the table); for
    # the segmentation only (``ObjectResult.indices``), not the grasp search. None: no feet.
    foot_quantile: float | None = 0.99
    foot_reach: float = 0.005  # m

    def __post_init__(self) -> None:
        _check_kinds(self, "cluster.")
        positive = ("tolerance", "voxel", "normal_radius", "adjacency_voxels", "container_radius_max",
                    "container_rim_band", "sliver_height", "max_extent", "foot_reach")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ConfigError(f"cluster.{name}: expected a positive number, got {getattr(self, name)!r}")
        for name in ("boundary_vote", "container_overlap", "container_small_share", "region_curvature_max", "container_roundness"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"cluster.{name}: expected a number in [0, 1], got {getattr(self, name)!r}")
        if self.foot_quantile is not None and not 0.0 <= self.foot_quantile <= 1.0:
            raise ConfigError(f"cluster.foot_quantile: expected a number in [0, 1] or None, got {self.foot_quantile!r}")
        for name in ("min_points", "max_points", "region_min_voxels"):
            if not (isinstance(getattr(self, name), numbers.Integral) and getattr(self, name) >= 1):
                raise ConfigError(f"cluster.{name}: expected a whole number of at least 1, got {getattr(self, name)!r}")
        for name in ("region_angle_deg", "boundary_angle_deg", "tangent_angle_deg"):
            if not 0.0 <= getattr(self, name) <= 90.0:
                raise ConfigError(f"cluster.{name}: expected an angle in [0, 90] degrees, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class ObjectParams:
    """Per-object feature and candidate extraction (paper section II-B)."""

    slice_width: float = 0.01  # grasping-plane slice: points within this of the plane, m (paper: 1 cm)
    thumb_band_m: float = 0.01  # thumb candidates first within this of the grasping plane along the axis, then anywhere within Gr (inf: the paper's Gr only), m
    normal_radius_factor: float = 2.0  # normal neighbourhood = factor * voxel leaf (min normal_radius_min)
    normal_radius_min: float = 0.01
    neighbour_normal_max_deg: float = 45.0  # thumb neighbours keep normals within this of the seed's
    upright_angle_deg: float = 45.0  # major axis closer than this to the table normal: object stands
    aperture_tolerance_factor: float = 0.5  # aperture ranges widened by factor * voxel leaf each side
    max_candidates: int = 64  # per finger and side, the nearest to the seed are kept
    outline_depth_m: float = 0.003  # candidates lie within this of their slab's extreme along the closing line
    closing_tilt_max_deg: float = 10.0  # thumb-finger lines across the object rise or fall at most this from the table plane
    check_occluders: bool = False  # also drop grasps whose fingertip strokes start behind another object (docs/algorithm.md)
    complete_hidden_side: bool = True  # mirror the seen side's outline onto the unseen side (docs/algorithm.md)
    symmetry_band_m: float = 0.003  # the symmetry plane passes through the middle of the points this close to the top
    shadow_tolerance_m: float = 0.003  # a completed point must lie this far behind the observed surface
    rim_drop_m: float = 0.0045  # contacts on an upward-facing rim move down at least this much (docs/algorithm.md, "Off the rim")

    def __post_init__(self) -> None:
        _check_kinds(self, "object.")
        for name in ("slice_width", "normal_radius_factor", "normal_radius_min", "outline_depth_m", "symmetry_band_m", "shadow_tolerance_m"):
            if not _finite_number(getattr(self, name)) or getattr(self, name) <= 0:
                raise ConfigError(f"object.{name}: expected a positive number, got {getattr(self, name)!r}")
        if not (isinstance(self.thumb_band_m, numbers.Real) and self.thumb_band_m > 0):
            raise ConfigError(f"object.thumb_band_m: expected a positive number (inf: no band), got {self.thumb_band_m!r}")
        for name in ("aperture_tolerance_factor", "rim_drop_m"):
            if not _finite_number(getattr(self, name)) or getattr(self, name) < 0:
                raise ConfigError(f"object.{name}: expected a number >= 0, got {getattr(self, name)!r}")
        for name in ("neighbour_normal_max_deg", "upright_angle_deg", "closing_tilt_max_deg"):
            if not _finite_number(getattr(self, name)) or not 0 < getattr(self, name) <= 90:
                raise ConfigError(f"object.{name}: expected an angle in (0, 90] degrees, got {getattr(self, name)!r}")
        if not (isinstance(self.max_candidates, numbers.Integral) and not isinstance(self.max_candidates, bool) and self.max_candidates >= 1):
            raise ConfigError(f"object.max_candidates: expected a whole number of at least 1, got {self.max_candidates!r}")


@dataclass(frozen=True)
class RankingWeights:
    """Weights of the paper's ranking function R = w1 r1 + w2 r2 + w3 r3 + w4 r4 + w5 r5."""

    # Chosen on tuning scenes never used for the reported figure (docs/algorithm.md, section 5):
    # on the study's 35 training scenes (seed 0) (3, 1, 1, 0.2, 0.2) reached force closure as
    # executed in 94.4 % of top-1 grasps against 94.9 % for (1.5, 1, 1, 1, 1); on 16 more scenes
    # each of seeds 1 and 2 it led 86.9 % to 84.1 % and 85.5 % to 82.3 %.
    antipodality: float = 3.0
    curvature: float = 1.0
    perpendicularity: float = 1.0
    distance: float = 0.2
    linearity: float = 0.2

    def __post_init__(self) -> None:
        _check_kinds(self, "weights.")
        for name in TERM_NAMES:
            value = getattr(self, name)
            if not _finite_number(value) or not value >= 0:
                raise ConfigError(f"weights.{name}: expected a finite number >= 0, got {value!r}")
        if sum(self.as_tuple()) <= 0:
            raise ConfigError("weights: at least one weight must be positive")

    def as_tuple(self) -> tuple[float, ...]:
        return tuple(float(getattr(self, name)) for name in TERM_NAMES)

    def to_dict(self) -> dict[str, float]:
        return {name: float(getattr(self, name)) for name in TERM_NAMES}


SORT_ORDERS = ("score", "closure", "epsilon")  # DetectParams.sort_by: how the grasps of an object are ordered


@dataclass(frozen=True)
class DetectParams:
    """All stage parameters of one :func:`geograspevo.detect` run."""

    filter: FilterParams = field(default_factory=FilterParams)
    veil: VeilParams = field(default_factory=VeilParams)
    plane: PlaneParams = field(default_factory=PlaneParams)
    cluster: ClusterParams = field(default_factory=ClusterParams)
    object: ObjectParams = field(default_factory=ObjectParams)
    weights: RankingWeights | None = None  # None: the gripper's weights, else the defaults
    top_k: int = 5
    sort_by: str = "score"  # or "closure" (planned force closure first, then score) or "epsilon" (the analytic quality, ties by score)
    pose_convention: str = "z-approach"  # or "x-approach"
    keep_colliding: bool = False  # keep grasps whose fingertips hit the table or a neighbour, marked
    contact_model: str = "soft"  # "soft" finger or "point" contact, for the quality metrics
    friction: float | None = None  # None: the gripper's friction coefficient

    def __post_init__(self) -> None:
        _check_kinds(self, "")
        for name, cls in (("filter", FilterParams), ("veil", VeilParams), ("plane", PlaneParams), ("cluster", ClusterParams), ("object", ObjectParams)):
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(f"{name}: expected {cls.__name__}, got {type(getattr(self, name)).__name__}")
        if self.weights is not None and not isinstance(self.weights, RankingWeights):
            raise ConfigError(f"weights: expected RankingWeights or None, got {type(self.weights).__name__}")
        if self.sort_by not in SORT_ORDERS:
            raise ConfigError(f"sort_by must be one of {', '.join(repr(o) for o in SORT_ORDERS)}, got {self.sort_by!r}")
        if self.pose_convention not in ("z-approach", "x-approach"):
            raise ConfigError(f"pose_convention must be 'z-approach' or 'x-approach', got {self.pose_convention!r}")
        if self.contact_model not in ("soft", "point"):
            raise ConfigError(f"contact_model must be 'soft' or 'point', got {self.contact_model!r}")
        if not self.top_k >= 1:
            raise ConfigError(f"top_k must be a positive integer, got {self.top_k!r}")
        if self.friction is not None and not (0 < self.friction <= 5):
            raise ConfigError(f"friction must be in (0, 5], got {self.friction!r}")

    def replace(self, **changes) -> "DetectParams":
        return dataclasses.replace(self, **changes)

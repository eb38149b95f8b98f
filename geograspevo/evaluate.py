"""Evaluation harness: synthetic single-view scenes with ground truth, and OSD segmentation accuracy.

For each synthetic scene (:mod:`geograspevo.synth`: meshes resting on a table, a random camera,
a noisy rendered depth image) the normal :func:`geograspevo.detect` pipeline runs on the depth
image as a user's frame would, and each top-1 grasp is measured against the true meshes in two
models (docs/evaluation.md):

* **as planned**: each contact moved to the nearest point of the true surface, with the true
  normal there; distance to the surface, force closure, epsilon and minimum friction;
* **as executed**: each fingertip, a sphere of the gripper's tip diameter, starts a few
  centimetres outside its contact and closes along the grasp's closing line (the thumb towards
  the fingers' centroid, the fingers towards the thumb) until it touches a true mesh, as a real
  hand or GraspIt! would; the touch points with the true surface normals there give force
  closure, epsilon and minimum friction. A finger that touches nothing, or touches
  the table or another object first, contributes no contact.

Baselines on the same scenes: random antipodal pairs sampled on the observed cloud, and the
two-finger GeoGrasp special case of the same gripper.
"""

from __future__ import annotations

import csv
import dataclasses
import io as _io
import logging
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from .collision import TABLE_CLEARANCE_M
from .errors import ConfigError, InputError
from .gripper import GripperSpec, gripper_from_dict, load_gripper
from .io import Scene, load_scene, scene_from_depth
from .params import DetectParams, RankingWeights
from .pipeline import PATCH_RADIUS_FRACTION, detect
from .quality import QualityParams, grasp_quality, min_friction, torque_scale

__all__ = [
    "EvalParams",
    "geograsp_variant",
    "object_fits",
    "squeeze_lines",
    "squeeze_fits",
    "in_view",
    "execute_grasp",
    "plan_metrics",
    "evaluate_scenes",
    "evaluate_segmentation",
    "write_report",
    "tune_weights",
    "summarise",
    "METHODS",
]

log = logging.getLogger(__name__)

METHODS = ("geograspevo", "geograsp-2f", "random-antipodal")
MIN_VISIBLE_POINTS = 50  # ground-truth objects with fewer observed points are not counted
SPHERE_RINGS = (0.0, 0.5, 0.9)  # fractions of the tip radius at which the sweep rays run
SPHERE_RAYS_PER_RING = 8
PENETRATION_TOLERANCE_M = 0.002
_LIFT_REASONS = ("lifted", "no_touch", "start_inside", "tip_in_table", "wrong_side", "tunnelled", "slipped_at_lift", "dropped_during_hold", "not_at_rest", "unstable")


@dataclass(frozen=True)
class EvalParams:
    """Parameters of an evaluation run (docs/evaluation.md).

    Attributes
    ----------
    n_scenes : int
        Scenes per gripper (the same scenes for every gripper and method).
    seed : int
        Scene ``i`` is generated from ``numpy.random.default_rng([seed, i])``; detection uses ``seed``.
    friction : float
        Friction coefficient of the quality metrics (the goal is stated at 0.5).
    start_m : float
        How far outside its contact each fingertip starts, along the closing line (m).
    held_out_fraction : float
        The last fraction of the scenes is the held-out split (the first part is for tuning).
    baselines : bool
        Also run the two baselines.
    random_tries : int
        Random antipodal baseline: seeds drawn per object before giving up.
    """

    n_scenes: int = 50
    seed: int = 0
    friction: float = 0.5
    start_m: float = 0.04
    held_out_fraction: float = 0.3
    baselines: bool = True
    random_tries: int = 200
    lift: bool = False  # also run the MuJoCo lift test on each top-1 grasp (pip install geograspevo[sim])

    def __post_init__(self) -> None:
        if self.n_scenes < 1:
            raise ConfigError(f"n_scenes must be at least 1, got {self.n_scenes}")
        if not 0 < self.friction <= 5:
            raise ConfigError(f"friction must be in (0, 5], got {self.friction}")
        if not 0 <= self.held_out_fraction < 1:
            raise ConfigError(f"held_out_fraction must be in [0, 1), got {self.held_out_fraction}")


# --------------------------------------------------------------------------- grippers and fit


def geograsp_variant(gripper: GripperSpec) -> GripperSpec:
    """The two-finger GeoGrasp special case of a gripper: its thumb and one finger directly opposite."""
    tol = 0.25 * gripper.tip_size_m
    return gripper_from_dict(
        {
            "name": f"{gripper.name}-geograsp-2f",
            "description": f"two-finger GeoGrasp special case of {gripper.name}",
            "tip_size_mm": gripper.tip_size_mm,
            "max_opening_m": gripper.max_opening_m,
            "friction": gripper.friction,
            "thumb": {"name": gripper.thumb_name},
            "fingers": [{"name": gripper.fingers[0].name, "aperture_m": [-tol, tol]}],
        },
        source=f"<geograsp variant of {gripper.name}>",
    )


def _finger_span(gripper: GripperSpec) -> float:
    lo = min(0.0, min(f.aperture_lo for f in gripper.fingers))
    hi = max(0.0, max(f.aperture_hi for f in gripper.fingers))
    return hi - lo


SQUEEZE_YAW_STEP_DEG = 10.0  # closing directions tried by squeeze_lines, over half a turn
SQUEEZE_STEP_M = 0.002  # spacing of its lines in height and across the closing direction
SQUEEZE_MAX_LINES = 48  # at most this many heights, and as many offsets, per direction
SQUEEZE_STEP_RADII = 0.3  # with fingertip spheres the grid's step is at least this many tip radii


def squeeze_lines(vertices_table: np.ndarray, triangles: np.ndarray, friction: float, radius: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The level lines along which two fingertip spheres of ``radius`` (m) squeezing an object (a
    mesh resting on the table: vertices in the table frame, z up) would hold it at ``friction``.

    Lines run in directions every ``SQUEEZE_YAW_STEP_DEG`` over half a turn (every friction angle,
    if that is smaller, at least 1 degree), on a grid in height and across the direction of
    ``SQUEEZE_STEP_M`` or ``SQUEEZE_STEP_RADII`` tip radii, whichever is more, coarsened so that
    neither count exceeds ``SQUEEZE_MAX_LINES`` (about 6 mm across a 160 mm bowl for a 25 mm tip),
    their heights from a tip's reach above the table (``radius + TABLE_CLEARANCE_M``) to the
    object's top. On each line a sphere
    closes from either side, as the harness's fingers do (:func:`execute_grasp`'s ray bundle),
    until it touches the mesh. A line holds when both touch normals face back along it within
    the friction angle ``atan(friction)``: the two contacts then lie inside each other's
    friction cones, the two-finger force-closure condition. A flared bowl upside down has none
    (its wall faces up by 36 degrees everywhere, more than the 26.6 degree cone at friction
    0.5), nor has an upright one (its outer wall faces down as steeply); a round bowl upside down
    has a short vertical foot ring on top, but a sphere closing on it touches the dome below
    first. ``radius = 0`` casts plain rays (a point contact) from half a step up.

    Returns each holding line's height above the table and the distance between its two
    touches along it (m), as two 1-D arrays.
    """
    from .synth import _raycasting_scene

    v = np.asarray(vertices_table, dtype=np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = 0.5 * (lo[:2] + hi[:2])
    reach = 0.5 * float(np.linalg.norm(hi[:2] - lo[:2])) + radius + 0.01
    low = radius + TABLE_CLEARANCE_M if radius > 0 else 0.5 * SQUEEZE_STEP_M
    if hi[2] < low:
        return np.zeros(0), np.zeros(0)
    step = max(SQUEEZE_STEP_M, SQUEEZE_STEP_RADII * radius)  # a sphere averages the surface over its reach anyway
    n_z = int(min(SQUEEZE_MAX_LINES, max(1, np.floor((hi[2] - low) / step) + 1)))
    heights = np.linspace(low, max(low, hi[2] - 0.5 * step), n_z)
    n_s = int(min(SQUEEZE_MAX_LINES, max(1, np.ceil(2.0 * reach / step))))
    offsets = np.linspace(-reach, reach, n_s)
    # directions no further apart than the friction angle, so that a face is never more than half of it off one
    yaw_step = min(SQUEEZE_YAW_STEP_DEG, max(1.0, float(np.degrees(np.arctan(friction)))))
    yaw = np.radians(np.arange(0.0, 180.0, yaw_step))
    d = np.c_[np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)]  # (Y, 3) closing directions
    across = np.c_[-d[:, 1], d[:, 0], np.zeros_like(yaw)]
    Y, Z, S = np.meshgrid(np.arange(yaw.size), heights, offsets, indexing="ij")
    yi = Y.ravel()
    mid = np.c_[centre[0] + across[yi, 0] * S.ravel(), centre[1] + across[yi, 1] * S.ravel(), Z.ravel()]
    m = mid.shape[0]
    # one bundle per direction (the same rings serve a direction and its opposite); a point contact is one ray
    if radius > 0:
        ring, rho = np.stack([_ray_offsets(dy, radius)[0] for dy in d]), _ray_offsets(d[0], radius)[1]
    else:
        ring, rho = np.zeros((yaw.size, 1, 3)), np.zeros(1)
    dirs = np.concatenate([d[yi], -d[yi]])  # (2m, 3): each line closed from -d, then from +d
    starts = np.concatenate([mid, mid]) - reach * dirs
    bundles = (np.concatenate([ring[yi], ring[yi]]), rho)
    travel, t, normal, _, _ = _sphere_sweeps(_raycasting_scene([(v, triangles)]), starts, dirs, radius, bundles)
    first = np.argmin(travel, axis=1)
    rows = np.arange(2 * m)
    touched = np.isfinite(travel[rows, first])
    n = normal[rows, first]
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-12)[:, None]
    cos_cone = np.cos(np.arctan(friction))
    faces_back = np.abs(np.einsum("ij,ij->i", n, dirs)) >= cos_cone  # the touched side faces the finger: either winding
    ok = touched[:m] & touched[m:] & faces_back[:m] & faces_back[m:]
    # the ring offsets are orthogonal to the line: a touch lies t_hit along it from its side's start
    width = 2.0 * reach - t[rows[:m], first[:m]] - t[rows[m:], first[m:]]
    ok &= width > 0
    return mid[ok, 2], width[ok]


def object_fits(vertices_table: np.ndarray, gripper: GripperSpec, squeezes: tuple[np.ndarray, np.ndarray] | None = None) -> bool:
    """Whether an object resting on the table (vertices in the table frame, z up) fits the gripper.

    It fits when its narrowest horizontal width (minimum-width direction of its footprint) is
    below the maximum opening, its longest dimension (height or horizontal length) is at
    least the fingers' spread along the axis plus one tip, so that every finger can touch it,
    and it is at least ``2 (tip radius + TABLE_CLEARANCE_M)`` high. The fingertips close along
    the table with their centres a radius plus the clearance above it; on an object lower than
    twice that they touch a round section above its widest line, where the squeeze pushes it
    into the table and it slips out as the hand lifts (docs/evaluation.md: a lying 18 mm pen
    lifted in none of 33 such grasps).

    With ``squeezes`` (:func:`squeeze_lines` of the object's mesh, for this gripper's tip
    radius), it must also offer a line that holds at a height a fingertip's centre reaches (a
    radius plus ``TABLE_CLEARANCE_M``) and no wider than the opening: an object no squeeze along
    the table can hold (a flared bowl) gets no grasp from this hand model, whatever its size.
    """
    from .features import _footprint_hull

    footprint = _footprint_hull(np.asarray(vertices_table, dtype=np.float64), np.array([0.0, 0.0, 1.0]))
    if footprint is None:
        return False
    _, _, _, along, across, _, _ = footprint  # rotating calipers: extents along and across each hull edge
    height = float(np.ptp(vertices_table[:, 2]))
    longest = max(height, float(along.max()))
    high_enough = height >= gripper.tip_size_m + 2.0 * TABLE_CLEARANCE_M
    if not (float(across.min()) <= gripper.max_opening_m and longest >= _finger_span(gripper) + gripper.tip_size_m and high_enough):
        return False
    return squeezes is None or squeeze_fits(squeezes, gripper)


def squeeze_fits(squeezes: tuple[np.ndarray, np.ndarray], gripper: GripperSpec) -> bool:
    """Whether some holding line of :func:`squeeze_lines` lies where a fingertip's centre reaches
    (a radius plus ``TABLE_CLEARANCE_M`` up) and is no wider than the gripper's opening."""
    heights, widths = squeezes
    reachable = heights >= 0.5 * gripper.tip_size_m + TABLE_CLEARANCE_M
    return bool(np.any(reachable & (widths <= gripper.max_opening_m)))


def in_view(vertices_cam: np.ndarray, intrinsics) -> bool:
    """Whether the whole object (its mesh vertices in the camera frame) lies in front of the
    camera and inside the image.

    An object cut by the image border is not wholly observed: nothing tells the pipeline where
    it ends, and it refuses fingertip strokes that would start in space the camera did not see
    (``pipeline._stroke_filter``). Such an object may still get a grasp, but it is not one that
    must: "grasp found (fits)" counts only objects in view.
    """
    v = np.asarray(vertices_cam, dtype=np.float64)
    z = v[:, 2]
    if np.any(z <= 0):
        return False
    u = intrinsics.fx * v[:, 0] / z + intrinsics.cx
    w = intrinsics.fy * v[:, 1] / z + intrinsics.cy
    return bool(np.all((u >= 0) & (u <= intrinsics.width - 1) & (w >= 0) & (w <= intrinsics.height - 1)))


# --------------------------------------------------------------------------- metrics


def _quality(positions, normals, centroid, lam, gripper: GripperSpec, friction: float) -> dict[str, Any]:
    params = QualityParams(friction=friction, patch_radius_m=PATCH_RADIUS_FRACTION * gripper.tip_size_m)
    if positions.shape[0] < 2:
        return {"force_closure": False, "epsilon": 0.0, "min_friction": None}
    q = grasp_quality(positions, normals, centroid, lam, params)
    mu_min = q.min_friction if q.min_friction is not None else min_friction(positions, normals, centroid, lam, params)
    return {"force_closure": bool(q.force_closure), "epsilon": float(q.epsilon), "min_friction": mu_min}


def plan_metrics(contacts: np.ndarray, rc, object_gid: int, centroid, lam, gripper, friction) -> dict[str, Any]:
    """As planned: contacts moved to the nearest true surface, with its normal (away from the true centroid)."""
    o3c = __import__("open3d").core
    ans = rc.compute_closest_points(o3c.Tensor(contacts.astype(np.float32)))
    nearest = ans["points"].numpy().astype(np.float64)
    normals = ans["primitive_normals"].numpy().astype(np.float64)
    gids = ans["geometry_ids"].numpy().astype(np.int64)
    flip = (normals * (nearest - centroid)).sum(axis=1) < 0  # outwards from the true centroid
    normals[flip] *= -1
    dist = np.linalg.norm(nearest - contacts, axis=1)
    out = {
        "planned_max_dist_m": float(dist.max()),
        "planned_mean_dist_m": float(dist.mean()),
        "planned_on_object": bool(np.all(gids == object_gid)),
    }
    q = _quality(nearest, normals, centroid, lam, gripper, friction)
    out.update({f"planned_{k}": v for k, v in q.items()})
    return out


def _ray_offsets(direction: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    helper = np.eye(3)[int(np.argmin(np.abs(direction)))]
    e1 = np.cross(direction, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(direction, e1)
    offsets, rho = [np.zeros(3)], [0.0]
    for frac in SPHERE_RINGS[1:]:
        for j in range(SPHERE_RAYS_PER_RING):
            a = 2 * np.pi * (j + 0.5 * (frac > 0.6)) / SPHERE_RAYS_PER_RING
            offsets.append(frac * radius * (np.cos(a) * e1 + np.sin(a) * e2))
            rho.append(frac * radius)
    return np.array(offsets), np.array(rho)


def _sphere_sweeps(rc, starts: np.ndarray, directions: np.ndarray, radius: float, bundles: tuple[np.ndarray, np.ndarray] | None = None):
    """Fingertip spheres of ``radius`` moving from centres ``starts`` (K, 3) along unit
    ``directions`` (K, 3) through the RaycastingScene ``rc``, each as the bundle of rays of
    :func:`_ray_offsets` (``bundles``: its (K, R, 3) offsets and (R,) distances from the centre
    line, when the caller has them). Returns, per sphere and ray, the (K, R) distances the centre
    travels until that ray's touch (inf when it misses), the rays' hit distances ``t`` (K, R),
    primitive normals (K, R, 3), geometry ids (K, R) and the rays' starts (K, R, 3)."""
    o3c = __import__("open3d").core
    if bundles is None:
        pairs = [_ray_offsets(d, radius) for d in directions]
        bundles = (np.stack([o for o, _ in pairs]), pairs[0][1])
    offsets, rho = bundles
    k, r = offsets.shape[:2]
    ray_starts = starts[:, None, :] + offsets
    rays = np.concatenate([ray_starts, np.broadcast_to(directions[:, None, :], ray_starts.shape)], axis=2).reshape(-1, 6)
    ans = rc.cast_rays(o3c.Tensor(np.ascontiguousarray(rays, dtype=np.float32)))
    t = ans["t_hit"].numpy().astype(np.float64).reshape(k, r)
    normals = ans["primitive_normals"].numpy().astype(np.float64).reshape(k, r, 3)
    gid = ans["geometry_ids"].numpy().astype(np.int64).reshape(k, r)
    travel = t - np.sqrt(np.maximum(radius**2 - rho**2, 0.0))[None, :]  # the centre's travel at each ray's touch
    return np.where(np.isfinite(travel), travel, np.inf), t, normals, gid, ray_starts


def execute_grasp(contacts: np.ndarray, rc, object_gid: int, table_gid: int, radius: float, start_m: float, travel_m: float):
    """Close each fingertip sphere along the closing line until it touches a true mesh.

    Returns
    -------
    touches : list of (point (3,), normal (3,)) for the fingers that touched the object
    outcome : list of str per finger: "object", "table", "other", "none" or "start_inside"
    """
    thumb, fingers = contacts[0], contacts[1:]
    closing = fingers.mean(axis=0) - thumb
    closing /= np.linalg.norm(closing)
    directions = np.array([closing] + [-closing] * fingers.shape[0])
    starts = contacts - (start_m + radius) * directions
    travel, t, prim_normals, gid, ray_starts = _sphere_sweeps(rc, starts, directions, radius)
    touches, outcome = [], []
    for i, d in enumerate(directions):
        ok = np.isfinite(travel[i]) & (travel[i] <= start_m + radius + travel_m)
        if not ok.any():
            outcome.append("none")
            continue
        k = np.flatnonzero(ok)[np.argmin(travel[i][ok])]
        if travel[i, k] < 0:
            outcome.append("start_inside")
            continue
        if gid[i, k] != object_gid:
            outcome.append("table" if gid[i, k] == table_gid else "other")
            continue
        hit = ray_starts[i, k] + t[i, k] * d
        normal = prim_normals[i, k] / max(np.linalg.norm(prim_normals[i, k]), 1e-12)
        if normal @ d > 0:  # mesh winding is not trusted: the touched side faces the finger
            normal = -normal
        touches.append((hit, normal))
        outcome.append("object")
    return touches, outcome


def _penetration(contacts: np.ndarray, rc, plane: np.ndarray, radius: float, object_gid: int) -> tuple[bool, bool, bool]:
    """Whether the planned fingertip spheres (touching each contact from outside along the
    closing line) sink into the table, into another object, or deeper than the tolerance into
    the grasped object itself (then the finger would stop before its planned contact)."""
    o3c = __import__("open3d").core
    closing = contacts[1:].mean(axis=0) - contacts[0]
    closing /= np.linalg.norm(closing)
    centres = np.vstack([contacts[0] - radius * closing, contacts[1:] + radius * closing])
    table = bool(np.any(centres @ plane[:3] + plane[3] < radius - PENETRATION_TOLERANCE_M))
    ans = rc.compute_closest_points(o3c.Tensor(centres.astype(np.float32)))
    dist = np.linalg.norm(ans["points"].numpy() - centres, axis=1)
    gid = ans["geometry_ids"].numpy().astype(np.int64)
    deep = dist < radius - PENETRATION_TOLERANCE_M
    others = bool(np.any(deep & (gid != object_gid) & (centres @ plane[:3] + plane[3] >= radius - PENETRATION_TOLERANCE_M)))
    own = bool(np.any(deep & (gid == object_gid)))
    return table, others, own


# --------------------------------------------------------------------------- baselines


def random_antipodal(points: np.ndarray, normals: np.ndarray, gripper: GripperSpec, rng: np.random.Generator, tries: int) -> np.ndarray | None:
    """A random antipodal pair on an observed object: a random seed point, and the observed
    point nearest the line along its inward normal whose normal opposes it (more than 72 degrees apart)
    and that is within the gripper's opening. None if no pair is found in ``tries`` seeds."""
    if points.shape[0] < 2:
        return None
    for _ in range(tries):
        i = int(rng.integers(points.shape[0]))
        p, n = points[i], normals[i]
        d = points - p
        along = d @ -n
        lateral = np.linalg.norm(d + np.outer(along, n), axis=1)
        ok = (along > 0.005) & (along <= gripper.max_opening_m) & (lateral < 0.5 * gripper.tip_size_m) & (normals @ n < -0.3)
        if ok.any():
            j = np.flatnonzero(ok)[np.argmax(along[ok])]
            return np.stack([p, points[j]])
    return None


# --------------------------------------------------------------------------- the run


def _scene_from_depth(synthetic, index: int) -> Scene:
    return scene_from_depth(synthetic.depth_m, synthetic.intrinsics, path=f"scene_{index:04d}")


def _match(labels_pts: np.ndarray, result, n_objects: int) -> dict[int, tuple[int, float]]:
    """For each ground-truth object label k (1..K): (index of the best cluster, IoU)."""
    sizes = np.bincount(labels_pts[labels_pts >= 1], minlength=n_objects + 1)
    out: dict[int, tuple[int, float]] = {}
    for j, obj in enumerate(result.objects):
        lab = labels_pts[obj.indices]
        counts = np.bincount(lab[lab >= 1], minlength=n_objects + 1)
        for k in range(1, n_objects + 1):
            if counts[k] == 0:
                continue
            iou = counts[k] / (obj.indices.size + sizes[k] - counts[k])
            if k not in out or iou > out[k][1]:
                out[k] = (j, float(iou))
    return out


def _lift(contacts, synthetic, k, gripper, params) -> dict[str, Any]:
    from . import lift

    placed = synthetic.objects[k - 1]
    others = [(o.vertices_cam, o.triangles) for j, o in enumerate(synthetic.objects) if j != k - 1]
    outcome = lift.lift_test(
        placed.vertices_cam, placed.triangles, synthetic.plane, contacts, gripper.tip_size_mm,
        friction=params.friction, other_objects=others,
    )
    return {"lifted": bool(outcome.success), "lift_reason": outcome.reason, "lift_rise_m": float(outcome.rise_m), "lift_ms": float(outcome.wall_ms)}


def _measure(contacts, rc, k, n_objects, centroid_true, lam, gripper, params, plane, width):
    row = plan_metrics(contacts, rc, k - 1, centroid_true, lam, gripper, params.friction)
    radius = 0.5 * gripper.tip_size_m
    touches, outcome = execute_grasp(contacts, rc, k - 1, n_objects, radius, params.start_m, width + 0.05)
    if touches:
        pos = np.array([t[0] for t in touches])
        nrm = np.array([t[1] for t in touches])
    else:
        pos = nrm = np.zeros((0, 3))
    q = _quality(pos, nrm, centroid_true, lam, gripper, params.friction)
    row.update({f"executed_{key}": v for key, v in q.items()})
    row["executed_touches"] = int(len(touches))
    row["executed_outcome"] = "|".join(outcome)
    table, others, own = _penetration(contacts, rc, plane, radius, k - 1)
    row["tip_in_table"] = table
    row["tip_in_other_object"] = others
    row["tip_overlaps_object"] = own
    return row


def evaluate_scenes(
    meshes_folder: str | Path,
    grippers: Sequence[str | GripperSpec],
    params: EvalParams = EvalParams(),
    weights: RankingWeights | None = None,
    progress: Any = None,
    scene_params: Any = None,
) -> list[dict[str, Any]]:
    """Run the synthetic study: one row per (scene, gripper, method, ground-truth object).

    Parameters
    ----------
    meshes_folder : path
        OBJ/PLY/STL meshes in metres.
    grippers : shipped names, YAML paths or GripperSpec
    weights : RankingWeights, optional
        Ranking weights for the ``geograspevo`` method (default: each gripper's).
    progress : callable(done, total), optional
    """
    from . import synth

    if params.lift:
        from . import lift

        if not lift.available():
            raise ConfigError("the lift test needs MuJoCo", hint="pip install 'geograspevo[sim]'")
    meshes = synth.load_meshes(meshes_folder)
    specs = [load_gripper(g) for g in grippers]
    sp = scene_params or synth.SceneParams()
    n_train = int(round(params.n_scenes * (1 - params.held_out_fraction)))
    rows: list[dict[str, Any]] = []
    total = params.n_scenes * len(specs)
    done = 0
    for i, synthetic in enumerate(synth.make_scenes(meshes, params.n_scenes, params.seed, sp)):
        scene = _scene_from_depth(synthetic, i)
        labels_pts = synthetic.labels.reshape(-1)[scene.pixels]
        rc = synthetic.raycasting_scene()
        n_objects = len(synthetic.objects)
        truth = []
        for k, placed in enumerate(synthetic.objects, start=1):
            verts_table = placed.vertices_cam @ synthetic.cam2table[:3, :3].T + synthetic.cam2table[:3, 3]
            centroid = placed.obj2cam[:3, 3]
            truth.append((k, placed, verts_table, centroid, torque_scale(placed.vertices_cam, centroid), {}))
        for spec in specs:
            methods = [("geograspevo", spec, weights)]
            if params.baselines:
                methods.append(("geograsp-2f", geograsp_variant(spec), None))
            results = {}
            for name, g, w in methods:
                start = time.perf_counter()
                res = detect(scene, g, seed=params.seed, params=DetectParams(weights=w, top_k=1))
                results[name] = (res, (time.perf_counter() - start) * 1000.0)
            matches = {name: _match(labels_pts, r, n_objects) for name, (r, _) in results.items()}
            rng = np.random.default_rng([params.seed, i, 7])
            for k, placed, verts_table, centroid, lam, squeezes in truth:
                visible = int((labels_pts == k).sum())
                if visible < MIN_VISIBLE_POINTS:
                    continue
                by_size = object_fits(verts_table, spec)
                radius = 0.5 * spec.tip_size_m
                if by_size and radius not in squeezes:  # one sweep per tip size, only for objects that fit by size
                    squeezes[radius] = squeeze_lines(verts_table, placed.triangles, params.friction, radius)
                base = {
                    "scene": i,
                    "instance": k,  # the object's label in its scene: one mesh may be drawn twice
                    "split": "train" if i < n_train else "held_out",
                    "gripper": spec.name,
                    "object": placed.name,
                    "visible_points": visible,
                    "fits": by_size and squeeze_fits(squeezes[radius], spec),
                    "fits_by_size": by_size,  # without the squeeze rule
                    "in_view": in_view(placed.vertices_cam, synthetic.intrinsics),
                }
                method_names = list(results) + (["random-antipodal"] if params.baselines else [])
                for name in method_names:
                    row = dict(base, method=name)
                    source = "geograspevo" if name == "random-antipodal" else name
                    res, ms = results[source]
                    j, iou = matches[source].get(k, (-1, 0.0))
                    row["iou"] = iou
                    row["found"] = iou >= 0.5
                    row["ms_per_object"] = ms / max(len(res.objects), 1)
                    contacts = None
                    if row["found"]:
                        obj = res.objects[j]
                        if name == "random-antipodal":
                            feats = obj.debug.features
                            if feats is not None:  # observed points only, not the completed ones
                                seen = ~feats.predicted if feats.predicted is not None else np.ones(feats.n_voxels, dtype=bool)
                                contacts = random_antipodal(feats.points[seen], feats.normals[seen], spec, rng, params.random_tries)
                        elif obj.grasps:
                            contacts = np.array([c.position for c in obj.grasps[0].contacts])
                            row["score"] = obj.grasps[0].score
                            row["hypothesis"] = obj.grasps[0].hypothesis
                            row["standing"] = bool(obj.debug.features.upright)
                    row["grasp_found"] = contacts is not None
                    if contacts is not None:
                        width = float(np.linalg.norm(contacts[1:].mean(axis=0) - contacts[0]))
                        row.update(_measure(contacts, rc, k, n_objects, centroid, lam, spec, params, synthetic.plane, width))
                        if params.lift:
                            row.update(_lift(contacts, synthetic, k, spec, params))
                    rows.append(row)
            done += 1
            if progress is not None:
                progress(done, total)
    return rows


# --------------------------------------------------------------------------- segmentation (OSD)


def evaluate_segmentation(folder: str | Path, gripper: str | GripperSpec = "paper-3f", seed: int = 0) -> list[dict[str, Any]]:
    """Segmentation accuracy on OSD-labelled clouds (``label`` field: 1..9 table, 10k+j object k).

    Per cloud: plane precision (table-labelled share of the plane inliers) and recall (share of
    the table-labelled points inside the band-pass box that are inliers); object recall at IoU
    >= 0.5 and >= 0.8 (best cluster per object, points counted inside the box) and the mean and
    lowest of those IoUs (how far the objects are from the thresholds); over-segmented
    objects (two or more clusters each hold >= 10 % of it) and under-segmented clusters (two or
    more objects each make >= 10 % of it).
    """
    from .filtering import band_pass

    folder = Path(folder)
    files = sorted(folder.glob("*.pcd")) if folder.is_dir() else [folder]
    if not files:
        raise InputError("no .pcd files", source=str(folder))
    rows = []
    for path in files:
        scene = load_scene(path)
        if scene.labels is None:
            log.warning("%s: no label field, skipped", path)
            continue
        result = detect(scene, gripper, seed=seed)
        lab = scene.labels
        inside = band_pass(scene.points)
        table = (lab >= 1) & (lab <= 9)
        inl = np.zeros(lab.size, dtype=bool)
        inl[result.plane_inliers] = True
        obj_of = np.where(lab >= 10, lab // 10, 0)
        cluster_of = np.full(lab.size, -1)
        for j, obj in enumerate(result.objects):
            cluster_of[obj.indices] = j
        gt = [k for k in np.unique(obj_of[inside]) if k > 0]
        ious, over = [], 0
        for k in gt:
            m = (obj_of == k) & inside
            ids, counts = np.unique(cluster_of[m], return_counts=True)
            best_iou = 0.0
            for c, n in zip(ids, counts):
                if c < 0:
                    continue
                size = result.objects[c].indices.size
                best_iou = max(best_iou, n / (size + m.sum() - n))
            ious.append(best_iou)
            if np.sum((ids >= 0) & (counts >= 0.1 * m.sum())) >= 2:
                over += 1
        under = 0
        for obj in result.objects:
            owners = obj_of[obj.indices]
            counts = np.bincount(owners[owners > 0]) if np.any(owners > 0) else np.zeros(1)
            if np.sum(counts >= 0.1 * obj.indices.size) >= 2:
                under += 1
        ious = np.array(ious)
        rows.append(
            {
                "cloud": path.name,
                "n_objects": len(gt),
                "n_clusters": len(result.objects),
                # undefined (NaN, "-" in the report): no plane found, no table label, no object label
                "plane_precision": float(table[inl].mean()) if inl.any() else float("nan"),
                "plane_recall": float(inl[table & inside].mean()) if (table & inside).any() else float("nan"),
                "recall_iou50": float(np.mean(ious >= 0.5)) if ious.size else float("nan"),
                "recall_iou80": float(np.mean(ious >= 0.8)) if ious.size else float("nan"),
                "iou_mean": float(ious.mean()) if ious.size else float("nan"),
                "iou_min": float(ious.min()) if ious.size else float("nan"),
                "over_segmented": over,
                "under_segmented": under,
            }
        )
    return rows


# --------------------------------------------------------------------------- report


def _rate(values: Iterable[bool]) -> float:
    v = [bool(x) for x in values]
    return float(np.mean(v)) if v else float("nan")


def _median(values: Iterable[Any]) -> float:
    v = [float(x) for x in values if x is not None and np.isfinite(float(x))]
    return float(np.median(v)) if v else float("nan")


def _fmt(x: float, pct: bool = False) -> str:
    if x is None or not np.isfinite(x):
        return "-"
    return f"{100 * x:.1f} %" if pct else f"{x:.4g}"


def summarise(rows: Sequence[dict[str, Any]], keys: Sequence[str]) -> list[dict[str, Any]]:
    """Aggregate rows grouped by ``keys``: rates and medians (docs/evaluation.md defines each)."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in keys), []).append(r)
    out = []
    for key in sorted(groups):
        g = groups[key]
        found = [r for r in g if r["found"]]
        fits = [r for r in g if r["fits"] and r.get("in_view", True) and r["found"]]
        graspd = [r for r in g if r.get("grasp_found")]
        out.append(
            dict(
                zip(keys, key),
                n=len(g),
                object_found=_rate(r["found"] for r in g),
                grasp_found_fitting=_rate(r["grasp_found"] for r in fits),
                n_grasps=len(graspd),
                fc_planned=_rate(r["planned_force_closure"] for r in graspd),
                fc_executed=_rate(r["executed_force_closure"] for r in graspd),
                eps_executed=_median(r["executed_epsilon"] for r in graspd),
                mu_min_executed=_median(r["executed_min_friction"] for r in graspd),
                contact_dist_mm=1000 * _median(r["planned_max_dist_m"] for r in graspd),
                penetration=_rate(r["tip_in_table"] or r["tip_in_other_object"] for r in graspd),
                overlap=_rate(r["tip_overlaps_object"] for r in graspd),
                # A trial whose object rolled before the hand touched it (``not_at_rest``) says
                # nothing about the grasp: the rate is over the objects at rest.
                lifted=_rate(r["lifted"] for r in graspd if "lifted" in r and r.get("lift_reason") != "not_at_rest"),
                not_at_rest=_rate(r.get("lift_reason") == "not_at_rest" for r in graspd if "lifted" in r),
                ms_per_object=_median(r["ms_per_object"] for r in found),
            )
        )
    return out


_COLUMNS = [
    ("n", "objects", False),
    ("object_found", "found", True),
    ("grasp_found_fitting", "grasp found (fits)", True),
    ("fc_planned", "FC planned", True),
    ("fc_executed", "FC executed", True),
    ("eps_executed", "eps exec (median)", False),
    ("mu_min_executed", "min mu exec (median)", False),
    ("contact_dist_mm", "contact dist mm (median max)", False),
    ("penetration", "tip in table/other", True),
    ("overlap", "tip overlaps object", True),
    ("lifted", "lifted (MuJoCo, at rest)", True),
    ("not_at_rest", "not at rest", True),
]


def _table(summary: Sequence[dict[str, Any]], keys: Sequence[str]) -> str:
    head = "| " + " | ".join(list(keys) + [c[1] for c in _COLUMNS]) + " |"
    sep = "|" + "---|" * (len(keys) + len(_COLUMNS))
    lines = [head, sep]
    for s in summary:
        cells = [str(s[k]) for k in keys] + [_fmt(s[c[0]], c[2]) if c[0] != "n" else str(s["n"]) for c in _COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


REPORT_FILES = (
    "report.md", "grasps.csv", "segmentation.csv", "timing.csv",
    "epsilon_histogram.png", "success_per_object.png", "runtime_per_object.png",
)


def write_report(
    rows: Sequence[dict[str, Any]],
    out_dir: str | Path,
    segmentation: Sequence[dict[str, Any]] = (),
    header: str = "",
) -> Path:
    """Write ``report.md``, ``grasps.csv``, ``segmentation.csv`` and the PNG plots into ``out_dir``."""
    from . import charts
    from .output import write_atomic

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError("exists and is not a folder", source=str(out))
    out.mkdir(parents=True, exist_ok=True)
    for name in REPORT_FILES:  # a reused folder must not keep an earlier run's plots or tables
        (out / name).unlink(missing_ok=True)
    timing_keys = {"ms_per_object", "lift_ms"}
    fields = sorted({k for r in rows for k in r} - timing_keys)
    buf = _io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items() if k not in timing_keys})
    write_atomic(out / "grasps.csv", buf.getvalue())
    parts = ["# GeoGraspEvo evaluation report", "", header.strip(), ""]
    if not rows and header.strip().startswith("Meshes:"):
        parts += [f"No object of any scene showed at least {MIN_VISIBLE_POINTS} points to the camera: nothing was measured.", ""]
        log.warning("no object of any scene showed at least %d points to the camera: nothing was measured", MIN_VISIBLE_POINTS)
    if rows:
        seen = {(r["scene"], r.get("instance"), r["object"]): r.get("in_view", True) for r in rows}
        cut = sum(not v for v in seen.values())
        no_squeeze = sum(1 for r in rows if r["method"] == "geograspevo" and r.get("in_view", True) and r.get("fits_by_size") and not r["fits"])
        parts += [
            f"Objects: {len(seen)} (with at least {MIN_VISIBLE_POINTS} observed points); {cut} cut by the image border, "
            "not counted in \"grasp found (fits)\" (docs/evaluation.md, \"in view\"); "
            f"{no_squeeze} object-gripper pairs in view fit by size but offer no level squeeze that holds at the run's "
            "friction, not counted as fitting either (docs/evaluation.md, \"fits\").",
            "",
        ]
        for split in ("held_out", "train"):
            sub = [r for r in rows if r["split"] == split]
            if not sub:
                continue
            parts += [f"## Overall ({split} scenes)", "", _table(summarise(sub, ["method"]), ["method"]), ""]
            parts += [f"## Per gripper ({split} scenes)", "", _table(summarise(sub, ["gripper", "method"]), ["gripper", "method"]), ""]
        lifted_rows = [r for r in rows if "lift_reason" in r]
        if lifted_rows:
            parts += ["## Lift test: outcomes of top-1 grasps (all scenes)", "", "| gripper | method | " + " | ".join(_LIFT_REASONS) + " |", "|" + "---|" * (2 + len(_LIFT_REASONS))]
            for key in sorted({(r["gripper"], r["method"]) for r in lifted_rows}):
                sub = [r for r in lifted_rows if (r["gripper"], r["method"]) == key]
                counts = [sum(r["lift_reason"] == reason for r in sub) for reason in _LIFT_REASONS]
                parts.append(f"| {key[0]} | {key[1]} | " + " | ".join(str(c) for c in counts) + " |")
            parts += ["", f"Lift tests: {len(lifted_rows)}; wall time per test is in `timing.csv`.", ""]
        parts += ["## Per object (all scenes, default method)", ""]
        ours = [r for r in rows if r["method"] == "geograspevo"]
        parts += [_table(summarise(ours, ["object"]), ["object"]), ""]
        parts += ["## Per object and gripper (all scenes, default method)", "", _table(summarise(ours, ["gripper", "object"]), ["gripper", "object"]), ""]
        charts.write_histogram(out / "epsilon_histogram.png", {m: [r.get("executed_epsilon") for r in rows if r["method"] == m and r.get("grasp_found")] for m in METHODS}, "executed epsilon of top-1 grasps")
        per_obj = summarise(ours, ["object"])
        charts.write_bars(out / "success_per_object.png", [s["object"] for s in per_obj], [s["fc_executed"] for s in per_obj], "force closure as executed, per object", percent=True)
        charts.write_bars(out / "runtime_per_object.png", [s["object"] for s in per_obj], [s["ms_per_object"] for s in per_obj], "detect time per object (ms)", percent=False)
        lines = ["object,ms_per_object_median"] + [f"{s['object']},{s['ms_per_object']:.3f}" for s in per_obj]
        lift_ms = [r["lift_ms"] for r in rows if "lift_ms" in r]
        if lift_ms:
            lines.append(f"lift_test_median_ms,{float(np.median(lift_ms)):.3f}")
        write_atomic(out / "timing.csv", "\n".join(lines) + "\n")
        parts += [
            "![epsilon](epsilon_histogram.png) ![success](success_per_object.png)",
            "",
            "Run time varies between runs, so it is kept out of this report: `timing.csv` and "
            "`runtime_per_object.png` hold the median detect time per object.",
            "",
        ]
    if segmentation:
        keys = list(segmentation[0])
        parts += ["## Segmentation on OSD-labelled clouds", "", "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
        for s in segmentation:
            parts.append("| " + " | ".join(_fmt(v, False) if isinstance(v, float) else str(v) for v in s.values()) + " |")
        parts.append("")
        if any(isinstance(v, float) and not np.isfinite(v) for s in segmentation for v in s.values()):
            parts += ["\"-\": undefined (no plane found, no table-labelled point, or no labelled object).", ""]
        buf = _io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
        writer.writeheader()
        for s in segmentation:
            writer.writerow(s)
        write_atomic(out / "segmentation.csv", buf.getvalue())
    write_atomic(out / "report.md", "\n".join(parts) + "\n")
    return out / "report.md"


DEFAULT_WEIGHT_GRID = (
    RankingWeights(),
    RankingWeights(antipodality=1.5),
    RankingWeights(antipodality=1.5, distance=1.0, linearity=1.0),
    RankingWeights(perpendicularity=3.0, antipodality=0.5, curvature=0.5, distance=0.5, linearity=0.5),
    RankingWeights(distance=0.2, linearity=0.2),
    RankingWeights(curvature=0.3, perpendicularity=2.0, distance=0.5),
)


def tune_weights(
    meshes_folder: str | Path,
    grippers: Sequence[str | GripperSpec],
    params: EvalParams,
    grid: Sequence[RankingWeights] = DEFAULT_WEIGHT_GRID,
    progress: Any = None,
) -> tuple[RankingWeights, list[dict[str, Any]]]:
    """Choose ranking weights on the training scenes only (the first part of the split).

    Each weight vector of ``grid`` is scored by the force-closure rate as executed of its top-1
    grasps on the training scenes (ties: the higher grasp-found rate, then the lower median
    minimum friction); returns the best and a table of every candidate.
    """
    n_train = int(round(params.n_scenes * (1 - params.held_out_fraction)))
    if n_train < 1:
        raise ConfigError("no training scenes: lower held_out_fraction or raise n_scenes")
    train = dataclasses.replace(params, n_scenes=n_train, held_out_fraction=0.0, baselines=False)
    grid = list(dict.fromkeys(grid))  # the defaults may repeat a grid point: score each vector once
    table = []
    for k, w in enumerate(grid):
        rows = evaluate_scenes(meshes_folder, grippers, train, weights=w)
        s = summarise(rows, ["method"])[0]
        table.append({"weights": w.to_dict(), "fc_executed": s["fc_executed"], "grasp_found_fitting": s["grasp_found_fitting"], "mu_min_executed": s["mu_min_executed"], "n_grasps": s["n_grasps"]})
        if progress is not None:
            progress(k + 1, len(grid))

    def key(entry):
        mu = entry["mu_min_executed"]
        return (-(entry["fc_executed"] or 0), -(entry["grasp_found_fitting"] or 0), mu if np.isfinite(mu) else 9.0)

    best = min(range(len(grid)), key=lambda i: key(table[i]))
    return grid[best], table


def _stderr_progress(label: str):
    from .batch import format_progress

    start = time.monotonic()
    tty = sys.stderr.isatty()

    def report(done: int, total: int) -> None:
        line = f"{label}: " + format_progress(done, total, 0, time.monotonic() - start)
        if tty:
            sys.stderr.write("\r" + line + "\x1b[K" + ("\n" if done == total else ""))
        elif done == total or done % max(1, total // 10) == 0:
            sys.stderr.write(line + "\n")
        sys.stderr.flush()

    return report


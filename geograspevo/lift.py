"""Empirical lift test in physics: does a grasp actually pick the object up?

Analytic force closure (:mod:`geograspevo.quality`) is necessary, not sufficient. This module
simulates a grasp in MuJoCo (an optional dependency: ``pip install 'geograspevo[sim]'``; the
rest of the package works without it) and reports whether the object rose with the hand and
was still held at the end. docs/evaluation-lift.md describes the model and every parameter.

The model, in a **table frame** (z along the table normal ``up``, the table top at z = 0, the
origin under the object; gravity along -z):

* **object**: the true mesh's convex hull as one free body resting on the table. Its mass is
  ``density_kg_m3`` times the hull volume; its centre of mass and inertia are the solid
  hull's (computed here, not by MuJoCo). Scanned meshes are not watertight, so the hull is the
  collision shape: non-convex objects (the banana) are filled in.
* **table**: a static half-space (a MuJoCo plane) at z = 0. The scene's **other objects** are
  static convex hulls: obstacles a fingertip can touch, not bodies that move.
* **fingertips**: one sphere of diameter ``tip_size_mm`` per planned contact, thumb first. The
  closing direction is ``unit(mean(fingers) - thumb)``: the thumb closes along it, the other
  fingers against it. Each tip starts ``start_m`` outside its contact on that line (its centre
  ``start_m + radius`` before the contact) and slides along the line on a joint of the
  **hand**, pushed by a constant force against a viscous damper: it closes at
  ``close_speed_m_s`` while free and, once stalled, pushes with ``close_force_n`` (the thumb)
  or ``close_force_n / N`` (each of the N other fingers), so that the squeeze is balanced.
  Friction is the gripper's, on elliptic cones, with torsional friction (the soft-finger model
  of :mod:`geograspevo.quality`). The hand moves only along the table normal, on a stiff
  position servo.
* **schedule**: settle, close until every tip has stalled, squeeze, lift the hand ``lift_m``
  (minimum-jerk profile over ``lift_time_s``), hold ``hold_s``. The object's centre of mass
  is followed throughout.

Guards against a test that passes by accident, each reported as its own reason: a tip that
starts inside the object or another object (``start_inside``) or in the table
(``tip_in_table``), or that could reach its planned contact only through the object, from its
far side (``wrong_side``); during the simulation, a tip sinking deeper than ``tunnel_depth_m``
into the object or with its centre inside it (``tunnelled``), or sinking into the table
(``tip_in_table``).

MuJoCo runs on one thread and the model is built from the inputs alone, so identical inputs
give identical outcomes (``wall_ms`` aside).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .errors import ConfigError, GeometryError, InputError

__all__ = ["LiftParams", "LiftOutcome", "REASONS", "lift_test", "available"]

log = logging.getLogger(__name__)

REASONS = (
    "lifted",  # success: the object rose with the hand and was still held at the end
    "start_inside",  # a fingertip starts inside the object or another object
    "tip_in_table",  # a fingertip starts in the table, or sinks into it during the test
    "wrong_side",  # a planned contact is on the object's far side from its fingertip
    "tunnelled",  # during the test a fingertip sank into the object or passed into it
    "no_touch",  # the object did not rise, and the thumb or every other finger never touched it
    "slipped_at_lift",  # touched on both sides, but it did not rise with the hand
    "dropped_during_hold",  # it rose with the hand, then sank or fell during the hold
    "not_at_rest",  # the object moved before the hand touched it (it rolls or topples): says nothing about the grasp
    "unstable",  # the simulation diverged
)

GRAVITY_M_S2 = 9.81
MAX_OVERSHOOT_M = 0.05  # the object rising this much more than the hand means the simulation diverged
_CHORD_EPS_M = 1e-9
_INTEGRATORS = ("implicitfast", "implicit", "Euler")  # all three integrate joint damping implicitly
_CONES = ("elliptic", "pyramidal")


# --------------------------------------------------------------------------- parameters and results


@dataclass(frozen=True)
class LiftParams:
    """Parameters of the lift test (docs/evaluation-lift.md explains each and its value).

    Attributes
    ----------
    density_kg_m3 : float
        Object density; mass = density x convex-hull volume (kg/m^3).
    friction : float or None
        Fingertip Coulomb coefficient; None takes the ``friction`` argument of
        :func:`lift_test` (the gripper's).
    torsional_friction_m : float or None
        Torsional coefficient (m): the torque about a contact normal is at most this times the
        normal force. None: ``friction * PATCH_RADIUS_FRACTION * tip size`` (0.25 tip
        diameters), the soft-finger patch of :mod:`geograspevo.quality`.
    rolling_friction_m : float
        Rolling coefficient of the fingertips (m); 0 gives 4-dimensional contacts (no rolling
        resistance), above 0 6-dimensional ones.
    table_friction : float
        Object-table and obstacle Coulomb coefficient (fingertip contacts use the fingertips').
    start_m : float
        Gap between each fingertip's surface and its planned contact at the start, along the
        closing line (m), as in :func:`geograspevo.evaluate.execute_grasp`.
    close_force_n : float
        Squeeze force (N): the thumb pushes with this, each of the N other fingers with
        ``close_force_n / N``.
    close_speed_m_s : float
        Speed of a free fingertip (m/s); its joint damping is ``force / close_speed_m_s``.
    tip_mass_kg : float
        Mass of each fingertip body (gravity-compensated).
    hand_mass_kg : float
        Mass of the hand the fingertips slide on (gravity-compensated).
    lift_servo_hz : float
        Natural frequency of the hand's critically damped position servo along the table
        normal (Hz): ``kp = m (2 pi f)^2``, ``kv = 2 m (2 pi f)``.
    settle_s : float
        Time the object rests on the table before the hand closes (s).
    rest_tolerance_m : float
        The object's centre of mass moving more than this during ``settle_s`` means it is not at
        rest on the table (it rolls or topples): the test stops with ``not_at_rest`` (m).
    stall_speed_fraction : float
        A fingertip has stalled when it moves slower than this fraction of ``close_speed_m_s``.
    stall_s : float
        Closing ends once every fingertip has stalled for this long (s).
    squeeze_s : float
        Time the hand keeps squeezing after closing, before the lift (s).
    lift_m : float
        Lift of the hand along the table normal (m).
    lift_time_s : float
        Duration of the lift (s).
    hold_s : float
        Time the lifted hand holds still (s).
    success_rise_fraction : float
        The object rose with the hand when its centre of mass rose at least this fraction of
        ``lift_m`` by the end of the lift, and still has at the end of the hold.
    held_tolerance_m : float
        How far the object may sink during the hold (the hand is still) and count as held (m).
    penetration_tolerance_m : float
        Overlap of a fingertip with the object, another object or the table at the start that
        still counts as touching, not as inside (m).
    tunnel_depth_m : float
        Penetration of a fingertip into the object or the table during the test that counts as
        going through it (m); the contacts' own compliance stays far below (under 1 mm).
    contact_timeconst_s : float
        Contact stiffness as MuJoCo's ``solref`` time constant (s), at least two time steps.
    contact_dampratio : float
        Contact damping ratio (MuJoCo ``solref``; 1 is critical).
    timestep_s : float
        Simulation time step (s), at most 0.01.
    check_every_steps : int
        The penetration, stall and tunnelling checks run every this many steps.
    integrator : str
        ``"implicitfast"``, ``"implicit"`` or ``"Euler"``: each integrates the fingertips'
        joint damping implicitly, which their stiff damping needs.
    cone : str
        Friction cone: ``"elliptic"`` (the Coulomb cone) or ``"pyramidal"``.
    impratio : float
        MuJoCo's ratio of frictional to normal constraint impedance; above 1 it reduces the
        soft contacts' slow slip under a steady load, as MuJoCo recommends for grasping.
    solver_iterations : int
        Newton solver iterations per step.
    solver_tolerance : float
        Newton solver tolerance.
    noslip_iterations : int
        MuJoCo's no-slip post-solver iterations (0: off).
    decompose_pieces : int
        The object is cut across its principal axis into this many slabs, each simulated as its
        own convex hull (1: the whole object's hull). Used only when the pieces fill less than
        ``decompose_max_fill`` of the whole hull, i.e. when the object is markedly concave.
    decompose_max_fill : float
        The pieces replace the whole hull when their volumes add up to less than this fraction
        of it (a can or a box fills about 1).
    """

    density_kg_m3: float = 500.0
    friction: float | None = None
    torsional_friction_m: float | None = None
    rolling_friction_m: float = 0.0
    table_friction: float = 0.5
    start_m: float = 0.04
    close_force_n: float = 15.0
    close_speed_m_s: float = 0.1
    tip_mass_kg: float = 0.05
    hand_mass_kg: float = 2.0
    lift_servo_hz: float = 10.0
    settle_s: float = 0.2
    rest_tolerance_m: float = 0.005
    stall_speed_fraction: float = 0.05
    stall_s: float = 0.05
    squeeze_s: float = 0.2
    lift_m: float = 0.10
    lift_time_s: float = 1.0
    hold_s: float = 3.0
    success_rise_fraction: float = 0.8
    held_tolerance_m: float = 0.01
    penetration_tolerance_m: float = 0.001
    tunnel_depth_m: float = 0.005
    contact_timeconst_s: float = 0.005
    contact_dampratio: float = 1.0
    timestep_s: float = 0.002
    check_every_steps: int = 10
    integrator: str = "implicitfast"
    cone: str = "elliptic"
    impratio: float = 10.0
    solver_iterations: int = 100
    solver_tolerance: float = 1e-8
    noslip_iterations: int = 0
    decompose_pieces: int = 8
    decompose_max_fill: float = 0.9

    def __post_init__(self) -> None:
        positive = (
            "density_kg_m3", "start_m", "close_force_n", "close_speed_m_s", "tip_mass_kg", "hand_mass_kg",
            "lift_servo_hz", "stall_s", "lift_m", "lift_time_s", "tunnel_depth_m", "contact_timeconst_s",
            "contact_dampratio", "timestep_s", "impratio", "solver_tolerance",
        )  # fmt: skip
        non_negative = (
            "rolling_friction_m", "table_friction", "settle_s", "rest_tolerance_m", "squeeze_s", "hold_s",
            "held_tolerance_m", "penetration_tolerance_m",
        )  # fmt: skip
        for key in positive:
            _check_number(key, getattr(self, key), open_low=True)
        for key in non_negative:
            _check_number(key, getattr(self, key))
        if self.friction is not None:
            _check_number("friction", self.friction, open_low=True)
        if self.torsional_friction_m is not None:
            _check_number("torsional_friction_m", self.torsional_friction_m)
        _check_number("stall_speed_fraction", self.stall_speed_fraction, open_low=True, high=1.0)
        _check_number("success_rise_fraction", self.success_rise_fraction, open_low=True, high=1.0)
        _check_number("decompose_max_fill", self.decompose_max_fill, open_low=True, high=1.0)
        for key, low in (("check_every_steps", 1), ("solver_iterations", 1), ("noslip_iterations", 0), ("decompose_pieces", 1)):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise ConfigError(f"lift.{key}: expected an integer >= {low}, got {value!r}")
        if self.integrator not in _INTEGRATORS:
            raise ConfigError(f"lift.integrator: expected one of {', '.join(_INTEGRATORS)}, got {self.integrator!r}")
        if self.cone not in _CONES:
            raise ConfigError(f"lift.cone: expected one of {', '.join(_CONES)}, got {self.cone!r}")
        if self.timestep_s > 0.01:
            raise ConfigError(f"lift.timestep_s: expected at most 0.01 s, got {self.timestep_s!r}")
        if self.contact_timeconst_s < 2 * self.timestep_s:
            raise ConfigError(
                f"lift.contact_timeconst_s: expected at least two time steps ({2 * self.timestep_s:g} s), "
                f"got {self.contact_timeconst_s!r}"
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _check_number(key: str, value: Any, open_low: bool = False, high: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"lift.{key}: expected a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number) or (number <= 0 if open_low else number < 0) or (high is not None and number > high):
        bounds = f"{'(' if open_low else '['}0, {high if high is not None else 'inf'}]"
        raise ConfigError(f"lift.{key}: expected a finite number in {bounds}, got {value!r}")
    return number


@dataclass(frozen=True)
class LiftOutcome:
    """What happened to one grasp in the lift test.

    Attributes
    ----------
    success : bool
        The object rose with the hand and was still held at the end (``reason == "lifted"``).
    reason : str
        One of :data:`REASONS`.
    rise_m : float
        Rise of the object's centre of mass along the table normal at the end of the test,
        from where it rested (m); 0 when no lift was simulated.
    sim_s : float
        Simulated time (s); 0 when a guard stopped the test before the simulation.
    wall_ms : float
        Wall time of the whole test, model building included (ms). Not compared by ``==``.
    detail : str
        One line for a human: which fingertip, how deep, how far.
    rise_at_lift_m : float
        Rise of the centre of mass at the end of the lift (m).
    tips_touching : int
        Fingertips touching the object when the lift started.
    mass_kg : float
        The simulated object's mass.
    """

    success: bool
    reason: str
    rise_m: float
    sim_s: float
    wall_ms: float = field(compare=False)
    detail: str = ""
    rise_at_lift_m: float = 0.0
    tips_touching: int = 0
    mass_kg: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values; keys say units."""
        return {
            "success": bool(self.success),
            "reason": self.reason,
            "detail": self.detail,
            "rise_m": float(self.rise_m),
            "rise_at_lift_m": float(self.rise_at_lift_m),
            "tips_touching": int(self.tips_touching),
            "mass_kg": float(self.mass_kg),
            "sim_s": float(self.sim_s),
            "wall_ms": float(self.wall_ms),
        }


def available() -> bool:
    """Whether MuJoCo can be imported (the ``sim`` extra is installed)."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def _import_mujoco():
    try:
        import mujoco
    except ImportError as err:
        raise ImportError("the lift test needs MuJoCo: pip install 'geograspevo[sim]'") from err
    return mujoco


# --------------------------------------------------------------------------- geometry


def _cam2table(table_plane_cam: np.ndarray, origin_cam: np.ndarray) -> np.ndarray:
    """cam2table (4, 4): z along the plane's normal, the plane at z = 0, the origin under ``origin_cam``.

    Parameters
    ----------
    table_plane_cam : (4,) float
        ``(a, b, c, d)`` with ``a x + b y + c z + d = 0`` in the camera frame, the normal
        ``(a, b, c)`` up (any length).
    origin_cam : (3,) float
        A camera-frame point; the table frame's origin is its foot on the plane.
    """
    norm = float(np.linalg.norm(table_plane_cam[:3]))
    up, d = table_plane_cam[:3] / norm, table_plane_cam[3] / norm
    helper = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x_axis = helper - (helper @ up) * up
    x_axis /= np.linalg.norm(x_axis)
    rotation = np.stack([x_axis, np.cross(up, x_axis), up])  # rows: the table axes in the camera frame
    foot = origin_cam - (up @ origin_cam + d) * up
    cam2table = np.eye(4)
    cam2table[:3, :3] = rotation
    cam2table[:3, 3] = -rotation @ foot
    return cam2table


@dataclass(frozen=True, eq=False)
class _Hull:
    """A convex hull: (P, 3) points, (F, 3) outward-wound faces, (F, 4) facet planes (inside: n.x + b <= 0)."""

    points: np.ndarray
    faces: np.ndarray
    equations: np.ndarray


def _convex_hull(vertices: np.ndarray, source: str) -> _Hull:
    try:
        hull = ConvexHull(vertices)
    except (QhullError, ValueError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else "qhull failed"
        raise GeometryError(f"mesh is flat or degenerate, no 3-D convex hull ({first})", source=source) from None
    used, faces = np.unique(hull.simplices, return_inverse=True)
    faces = faces.reshape(-1, 3)
    points = vertices[used]
    corners = points[faces]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    inward = np.einsum("ij,ij->i", normal, hull.equations[:, :3]) < 0
    faces[inward] = faces[inward][:, ::-1]
    return _Hull(points, faces, hull.equations)


def _mass_properties(hull: _Hull, density: float) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass (kg), centre of mass (3,) and inertia tensor about it (3, 3) of the solid hull.

    Tetrahedra from an inside point to each outward face: each adds its volume ``det(A) / 6``
    and its second moment ``det(A) A C A^T`` (``A`` the face's corners as columns, ``C`` the
    unit tetrahedron's, ``(1 + I) / 120``).
    """
    ref = hull.points.mean(axis=0)
    tri = hull.points[hull.faces] - ref  # (F, 3, 3): rows are the corners
    det = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
    volume = det.sum() / 6.0
    centroid = (det[:, None] * tri.sum(axis=1)).sum(axis=0) / (24.0 * volume)
    unit = (np.ones((3, 3)) + np.eye(3)) / 120.0
    second = np.einsum("f,fji,jk,fkl->il", det, tri, unit, tri)
    mass = density * volume
    cov = density * second - mass * np.outer(centroid, centroid)  # about the centre of mass
    return float(mass), centroid + ref, np.trace(cov) * np.eye(3) - cov


PART_MIN_SHARE = 0.05  # a mesh's closed parts are decomposed one by one when each part's hull holds at least this share of the whole hull


def _slab_pieces(vertices: np.ndarray, triangles: np.ndarray, n_pieces: int, source: str) -> list[_Hull]:
    """Cut a mesh across its principal axis into ``n_pieces`` slabs and take each slab's hull.

    A slab holds the vertices between its two cut planes and the points where mesh edges cross
    them, so neighbouring pieces share their cut section: no gap between them, no overlap. A
    curved object (a banana) becomes a chain of convex pieces that follows it instead of one
    hull that fills the inside of its curve.
    """
    centred = vertices - vertices.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    s = centred @ vt[0]
    cuts = np.linspace(s.min(), s.max(), n_pieces + 1)
    edges = np.unique(np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1), axis=0)
    sa, sb = s[edges[:, 0]], s[edges[:, 1]]
    sections = [np.zeros((0, 3))]
    for c in cuts[1:-1]:
        cross = (sa - c) * (sb - c) < 0
        t = (c - sa[cross]) / (sb[cross] - sa[cross])
        a, b = vertices[edges[cross, 0]], vertices[edges[cross, 1]]
        sections.append(a + t[:, None] * (b - a))
    sections.append(np.zeros((0, 3)))
    pieces = []
    for k in range(n_pieces):
        inside = (s >= cuts[k]) & (s <= cuts[k + 1])
        points = np.vstack([vertices[inside], sections[k], sections[k + 1]])
        if points.shape[0] < 4:
            continue
        try:
            pieces.append(_convex_hull(points, f"{source} piece {k}"))
        except GeometryError:
            continue  # a flat sliver at an end: nothing to simulate
    return pieces


def _parts(vertices: np.ndarray, triangles: np.ndarray, min_share: float) -> list[np.ndarray]:
    """The triangles (index arrays into ``triangles``) of each connected part of a mesh made of
    several closed parts (a procedural drill of two boxes, a mug whose handle is a mesh of its
    own), vertices welded by position (an STL's triangles share none); one part when any part's
    hull holds less than ``min_share`` of the whole hull's volume (a scan's loose fragments) or
    is flat (a label)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    _, welded = np.unique(np.round(vertices, 9), axis=0, return_inverse=True)
    welded = welded.reshape(-1)[triangles]
    n = int(welded.max()) + 1
    rows, cols = welded[:, [0, 1, 2]].ravel(), welded[:, [1, 2, 0]].ravel()
    count, label = connected_components(coo_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n)), directed=False)
    if count < 2:
        return [np.arange(triangles.shape[0])]
    tri_label = label[welded[:, 0]]  # (isolated welded vertices are components without triangles)
    order = np.argsort(tri_label, kind="stable")
    parts = [part for part in np.split(order, np.cumsum(np.bincount(tri_label, minlength=count))[:-1]) if part.size]
    if len(parts) < 2:
        return [np.arange(triangles.shape[0])]
    whole = _mass_properties(_convex_hull(vertices, "object"), 1.0)[0]
    for part in parts:
        used = np.unique(triangles[part])
        try:
            share = _mass_properties(_convex_hull(vertices[used], "object part"), 1.0)[0] / whole
        except GeometryError:
            return [np.arange(triangles.shape[0])]
        if used.size < 4 or share < min_share:
            return [np.arange(triangles.shape[0])]
    return parts


def _object_shape(vertices: np.ndarray, triangles: np.ndarray, params: "LiftParams") -> tuple[_Hull, tuple[_Hull, ...]]:
    """The object's convex hull, and its collision shape: the hull, or convex pieces (whose union
    has the same hull) when the object is markedly concave. A mesh of several closed parts
    (:func:`_parts`) is decomposed part by part: each part's hull, or its slabs when the part is
    itself markedly concave; one part's mesh is cut into slabs (:func:`_slab_pieces`)."""
    hull = _convex_hull(vertices, "object")
    if params.decompose_pieces <= 1:
        return hull, (hull,)
    volume = lambda h: _mass_properties(h, 1.0)[0]  # noqa: E731
    pieces = []
    for part in _parts(vertices, triangles, PART_MIN_SHARE):
        v, t = _compact(vertices, triangles[part])
        part_hull = _convex_hull(v, "object part")
        slabs = _slab_pieces(v, t, params.decompose_pieces, "object")
        if slabs and sum(volume(h) for h in slabs) < params.decompose_max_fill * volume(part_hull):
            pieces.extend(slabs)
        else:
            pieces.append(part_hull)
    if sum(volume(h) for h in pieces) >= params.decompose_max_fill * volume(hull):
        return hull, (hull,)
    return hull, tuple(pieces)


def _chord(equations: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> tuple[float, float] | None:
    """Interval ``[t_in, t_out]`` of the line ``origin + t direction`` inside a convex hull, or None."""
    a = equations[:, :3] @ direction
    b = equations[:, :3] @ origin + equations[:, 3]
    parallel = np.abs(a) < 1e-15
    if np.any(parallel & (b > 0)):
        return None
    t, entering = -b[~parallel] / a[~parallel], a[~parallel] < 0
    lo = float(t[entering].max()) if entering.any() else -math.inf
    hi = float(t[~entering].min()) if (~entering).any() else math.inf
    return (lo, hi) if hi - lo > _CHORD_EPS_M else None


# --------------------------------------------------------------------------- validation


def _check_array(values: Any, name: str, min_rows: int, integer: bool = False) -> np.ndarray:
    try:
        arr = np.asarray(values) if integer else np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError("expected a numeric (N, 3) array", source=name) from None
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < min_rows:
        raise InputError(f"expected shape (N, 3) with N >= {min_rows}, got {arr.shape}", source=name)
    if integer:
        if not np.issubdtype(arr.dtype, np.integer):
            raise InputError(f"expected integer indices, got {arr.dtype}", source=name)
        return arr.astype(np.int64)
    if not np.isfinite(arr).all():
        raise InputError("expected finite values, got NaN or inf", source=name)
    return arr


def _check_mesh(vertices: Any, triangles: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    """The (V, 3) vertices the triangles use and the (T, 3) triangles renumbered to them, validated."""
    v = _check_array(vertices, f"{name} vertices", 4)
    t = _check_array(triangles, f"{name} triangles", 1, integer=True)
    if t.min() < 0 or t.max() >= v.shape[0]:
        raise InputError(f"triangle indices must be in [0, {v.shape[0] - 1}]", source=f"{name} triangles")
    return _compact(v, t)


def _compact(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertices the (T, 3) triangles use and the triangles renumbered to them."""
    used, renumbered = np.unique(triangles, return_inverse=True)
    return vertices[used], renumbered.reshape(triangles.shape)


def _check_plane(plane: Any) -> np.ndarray:
    try:
        p = np.asarray(plane, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError("expected a numeric (4,) plane", source="table_plane_cam") from None
    if p.shape != (4,) or not np.isfinite(p).all():
        raise InputError(f"expected a finite (4,) plane (a, b, c, d), got shape {p.shape}", source="table_plane_cam")
    if np.linalg.norm(p[:3]) < 1e-9:
        raise InputError("the plane normal (a, b, c) is zero", source="table_plane_cam")
    return p


def _check_positive(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"expected a number, got {value!r}", source=name)
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"expected a finite number > 0, got {value!r}", source=name)
    return float(value)


# --------------------------------------------------------------------------- the model


@dataclass(frozen=True, eq=False)
class _Setup:
    """The test's geometry in the table frame: the object, the obstacles and the fingertips' lines."""

    pieces: tuple[_Hull, ...]  # the object's collision shape: its hull, or convex slab pieces
    mass: float
    com: np.ndarray  # (3,)
    inertia: np.ndarray  # (3, 3) about the centre of mass
    others: tuple[_Hull, ...]
    starts: np.ndarray  # (K, 3) fingertip centres at the start
    directions: np.ndarray  # (K, 3) unit closing direction of each fingertip
    travel: np.ndarray  # (K,) how far each fingertip can slide (m)
    forces: np.ndarray  # (K,) each fingertip's squeeze force (N)
    radius: float
    friction: tuple[float, float, float]  # fingertips: sliding, torsional (m), rolling (m)


def _setup(vertices_cam, triangles, plane_cam, contacts, tip_size_mm, params, friction, other_objects) -> _Setup:
    """Validate the inputs and express them in the table frame."""
    from .pipeline import PATCH_RADIUS_FRACTION

    vertices, triangles = _check_mesh(vertices_cam, triangles, "object")
    plane = _check_plane(plane_cam)
    tips_cam = _check_array(contacts, "contacts", 2)
    others_cam = [_check_mesh(v, t, f"other_objects[{k}]")[0] for k, (v, t) in enumerate(other_objects)]
    radius = 0.5e-3 * _check_positive(tip_size_mm, "tip_size_mm")
    mu = _check_positive(params.friction if params.friction is not None else friction, "friction")
    torsion = params.torsional_friction_m
    if torsion is None:
        torsion = mu * PATCH_RADIUS_FRACTION * 2.0 * radius

    cam2table = _cam2table(plane, vertices.mean(axis=0))
    to_table = lambda p: p @ cam2table[:3, :3].T + cam2table[:3, 3]  # noqa: E731
    hull, pieces = _object_shape(to_table(vertices), np.asarray(triangles, dtype=np.int64), params)
    others = tuple(_convex_hull(to_table(v), f"other_objects[{k}]") for k, v in enumerate(others_cam))
    # Mass from the whole hull, as synth.stable_poses assumes: the scene's resting pose stays at rest.
    mass, com, inertia = _mass_properties(hull, params.density_kg_m3)

    tips = to_table(tips_cam)
    closing = tips[1:].mean(axis=0) - tips[0]
    width = float(np.linalg.norm(closing))
    if width < 1e-6:
        raise InputError("the thumb is on the fingers' centroid: no closing direction", source="contacts")
    closing /= width
    n_fingers = tips.shape[0] - 1
    directions = np.vstack([closing, np.tile(-closing, (n_fingers, 1))])
    return _Setup(
        pieces=pieces,
        mass=mass,
        com=com,
        inertia=inertia,
        others=others,
        starts=tips - (params.start_m + radius) * directions,
        directions=directions,
        travel=np.full(tips.shape[0], params.start_m + width + 4.0 * radius),  # to the far contacts and beyond
        forces=np.r_[params.close_force_n, np.full(n_fingers, params.close_force_n / n_fingers)],
        radius=radius,
        friction=(mu, float(torsion), float(params.rolling_friction_m)),
    )


def _object_geom_name(k: int) -> str:
    return "object" if k == 0 else f"object{k}"


def _fmt(values: Any) -> str:
    return " ".join(f"{float(x):.12g}" for x in np.asarray(values, dtype=np.float64).ravel())


def _model_xml(setup: _Setup, params: LiftParams) -> str:
    """MJCF of the table, the object, the obstacles and the hand with one slide joint per fingertip.

    Collision bits: table, object and obstacles have contype 1 / conaffinity 1 (geoms of the
    world body never collide with each other); fingertips have contype 2 / conaffinity 1, so
    they touch everything but each other. The fingertips' priority makes their friction and
    condim the ones of their contacts.
    """
    inertia, friction = setup.inertia, setup.friction
    condim = 6 if friction[2] > 0 else 4
    inertia_six = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    surface = f'friction="{params.table_friction:.12g} 0 0"'
    assets, object_geoms = [], []
    for k, piece in enumerate(setup.pieces):
        name = _object_geom_name(k)
        faces = " ".join(str(int(i)) for i in piece.faces.ravel())
        assets.append(f'<mesh name="{name}" vertex="{_fmt(piece.points)}" face="{faces}"/>')
        object_geoms.append(f'<geom name="{name}" type="mesh" mesh="{name}" {surface}/>')
    statics = []
    for k, hull in enumerate(setup.others):
        assets.append(f'<mesh name="other{k}" vertex="{_fmt(hull.points)}"/>')
        statics.append(f'<geom name="other{k}" type="mesh" mesh="other{k}" {surface}/>')
    tips, actuators = [], []
    for i, (start, axis, length, force) in enumerate(zip(setup.starts, setup.directions, setup.travel, setup.forces)):
        damping = force / params.close_speed_m_s
        tips.append(
            f'<body name="tip{i}" pos="{_fmt(start)}" gravcomp="1">'
            f'<joint name="tip{i}" type="slide" axis="{_fmt(axis)}" range="0 {length:.12g}" damping="{damping:.12g}"/>'
            f'<geom name="tip{i}" type="sphere" size="{setup.radius:.12g}" mass="{params.tip_mass_kg:.12g}" '
            f'friction="{_fmt(friction)}" condim="{condim}" priority="1" contype="2" conaffinity="1"/>'
            "</body>"
        )
        actuators.append(f'<motor name="tip{i}" joint="tip{i}"/>')
    omega = 2.0 * math.pi * params.lift_servo_hz
    kp, kv = params.hand_mass_kg * omega**2, 2.0 * params.hand_mass_kg * omega  # critically damped
    actuators.append(f'<position name="lift" joint="lift" kp="{kp:.12g}" kv="{kv:.12g}"/>')
    noslip = f' noslip_iterations="{params.noslip_iterations}"' if params.noslip_iterations else ""
    return (
        '<mujoco model="geograspevo_lift">'
        '<compiler angle="radian" autolimits="true"/>'
        f'<default><geom solref="{params.contact_timeconst_s:.12g} {params.contact_dampratio:.12g}"/></default>'
        f'<option timestep="{params.timestep_s:.12g}" gravity="0 0 {-GRAVITY_M_S2}" integrator="{params.integrator}" '
        f'cone="{params.cone}" impratio="{params.impratio:.12g}" solver="Newton" '
        f'iterations="{params.solver_iterations}" tolerance="{params.solver_tolerance:.12g}"{noslip}/>'
        f"<asset>{''.join(assets)}</asset>"
        "<worldbody>"
        f'<geom name="table" type="plane" size="0 0 1" {surface}/>'
        f"{''.join(statics)}"
        '<body name="object"><freejoint/>'
        f'<inertial pos="{_fmt(setup.com)}" mass="{setup.mass:.12g}" fullinertia="{_fmt(inertia_six)}"/>'
        f"{''.join(object_geoms)}"
        "</body>"
        '<body name="hand" gravcomp="1"><joint name="lift" type="slide" axis="0 0 1"/>'
        f'<inertial pos="0 0 0" mass="{params.hand_mass_kg:.12g}" diaginertia="0.01 0.01 0.01"/>'
        f"{''.join(tips)}</body>"
        "</worldbody>"
        f"<actuator>{''.join(actuators)}</actuator>"
        "</mujoco>"
    )


_TIP, _OBJECT, _OTHER, _TABLE = 0, 1, 2, 3  # kinds of geom


class _Sim:
    """The compiled model and its data, with the ids and the queries the test needs."""

    def __init__(self, mujoco, xml: str, n_tips: int, n_others: int, n_pieces: int = 1):
        self.mj = mujoco
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        name = lambda kind, n: mujoco.mj_name2id(self.model, kind, n)  # noqa: E731
        geom, body, joint = mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT
        self.object_body = name(body, "object")
        tip_geoms = [name(geom, f"tip{i}") for i in range(n_tips)]
        self.tip_bodies = self.model.geom_bodyid[tip_geoms].copy()
        self.tip_dofs = self.model.jnt_dofadr[[name(joint, f"tip{i}") for i in range(n_tips)]].copy()
        self.lift_actuator = name(mujoco.mjtObj.mjOBJ_ACTUATOR, "lift")
        # Per geom: which fingertip it is (-1: none), and which kind of thing.
        self._tip_of = [-1] * self.model.ngeom
        self._kind_of = [_TIP] * self.model.ngeom
        for i, g in enumerate(tip_geoms):
            self._tip_of[g] = i
        for k in range(n_pieces):
            self._kind_of[name(geom, _object_geom_name(k))] = _OBJECT
        self._kind_of[name(geom, "table")] = _TABLE
        for k in range(n_others):
            self._kind_of[name(geom, f"other{k}")] = _OTHER
        self._bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
        self.steps = 0

    def step(self, n: int = 1) -> None:
        self.mj.mj_step(self.model, self.data, nstep=int(n))
        self.steps += int(n)

    def com(self) -> np.ndarray:
        """(3,) the object's centre of mass, table frame."""
        return self.data.xipos[self.object_body].copy()

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Rotation (3, 3) and position (3,) of the object's body frame (the table frame at t = 0)."""
        return self.data.xmat[self.object_body].reshape(3, 3).copy(), self.data.xpos[self.object_body].copy()

    def tip_speeds(self) -> np.ndarray:
        return np.abs(self.data.qvel[self.tip_dofs])

    def tip_centres(self) -> np.ndarray:
        return self.data.xpos[self.tip_bodies].copy()

    def diverged(self) -> bool:
        """MuJoCo reset the state after a bad acceleration, or the state is not finite."""
        return self.data.warning[self._bad_qacc].number > 0 or not np.isfinite(self.data.qpos).all()

    def tip_depths(self) -> list[list[float]]:
        """Per fingertip, per kind of geom (``_OBJECT``, ``_OTHER``, ``_TABLE``): the deepest
        penetration (m, >= 0) of its current contacts with it, -1 where it does not touch it.

        A plain loop: there are a handful of contacts, and numpy's per-call overhead would be
        several times the work (this runs every ``check_every_steps``).
        """
        depth = [[-1.0] * 4 for _ in range(self.tip_dofs.size)]
        n = self.data.ncon
        if n:
            contact = self.data.contact
            for (a, b), dist in zip(contact.geom[:n].tolist(), contact.dist[:n].tolist()):
                ta, tb = self._tip_of[a], self._tip_of[b]
                if (ta >= 0) == (tb >= 0):
                    continue  # no fingertip in it (fingertips do not collide with each other)
                tip, other = (ta, b) if ta >= 0 else (tb, a)
                row, kind = depth[tip], self._kind_of[other]
                row[kind] = max(row[kind], -dist if dist < 0 else 0.0)
        return depth


def _tip_name(i: int) -> str:
    return "thumb" if i == 0 else f"finger {i}"


def _min_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile from 0 to 1 over ``tau`` in [0, 1] (no speed or acceleration at either end)."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


# --------------------------------------------------------------------------- guards and phases


def _start_guards(setup: _Setup, sim: _Sim, params: LiftParams) -> tuple[str, str] | None:
    """Where the fingertips start: inside something, or on the far side of their contacts."""
    sim.mj.mj_forward(sim.model, sim.data)
    depth = sim.tip_depths()
    checks = (
        (_OBJECT, "start_inside", "the object"),
        (_OTHER, "start_inside", "another object"),
        (_TABLE, "tip_in_table", "the table"),
    )
    for kind, reason, what in checks:
        deepest = max(range(len(depth)), key=lambda i: depth[i][kind])
        if depth[deepest][kind] > params.penetration_tolerance_m:
            return reason, f"{_tip_name(deepest)} starts {1000 * depth[deepest][kind]:.1f} mm inside {what}"
    reach = params.start_m + setup.radius  # where each planned contact is, along its tip's line from the start
    for i, (start, direction) in enumerate(zip(setup.starts, setup.directions)):
        chords = [c for c in (_chord(h.equations, start, direction) for h in setup.pieces) if c is not None]
        chord = min(chords) if chords else None  # the piece the line enters first
        if chord is not None and chord[0] > 0 and reach > 0.5 * (chord[0] + chord[1]):
            return (
                "wrong_side",
                f"{_tip_name(i)}'s contact is on the object's far side: the tip meets the object "
                f"{1000 * (reach - chord[0]):.0f} mm early and would have to pass through it",
            )
    return None


def _penetration(sim: _Sim, params: LiftParams) -> tuple[str, str] | None:
    """A fingertip sunk into the object or the table: the test would not be physical."""
    depth = sim.tip_depths()
    for kind, reason, what in ((_OBJECT, "tunnelled", "the object"), (_TABLE, "tip_in_table", "the table")):
        deepest = max(range(len(depth)), key=lambda i: depth[i][kind])
        if depth[deepest][kind] > params.tunnel_depth_m:
            return reason, f"{_tip_name(deepest)} sank {1000 * depth[deepest][kind]:.1f} mm into {what}"
    return None


def _centre_inside(setup: _Setup, sim: _Sim) -> int | None:
    """The first fingertip whose centre is inside the object's hull, or None.

    Independent of MuJoCo's contacts: such a tip has sunk a whole radius into the object, and
    a tip going through the object gets there (it moves about 2 mm between checks).
    """
    rot, pos = sim.object_pose()
    local = (sim.tip_centres() - pos) @ rot  # the object frame: the table frame at t = 0
    inside = np.zeros(local.shape[0], dtype=bool)
    for piece in setup.pieces:
        eq = piece.equations
        inside |= (local @ eq[:, :3].T + eq[:, 3]).max(axis=1) < 0
    inside = np.flatnonzero(inside)
    return int(inside[0]) if inside.size else None


def _simulate(setup: _Setup, sim: _Sim, params: LiftParams) -> dict[str, Any]:
    """Settle, close, squeeze, lift and hold; the reason, its detail and the measurements."""
    every, dt = params.check_every_steps, params.timestep_s
    k = setup.starts.shape[0]

    def blocks(duration_s: float) -> int:  # check blocks covering a duration
        return int(math.ceil(duration_s / (dt * every) - 1e-9)) if duration_s > 0 else 0

    def run(n_blocks: int, closing: bool = False, stop=None) -> tuple[str, str] | None:
        for _ in range(n_blocks):
            sim.step(every)
            bad = _penetration(sim, params)
            if bad:
                return bad
            inside = _centre_inside(setup, sim) if closing else None
            if inside is not None:
                return "tunnelled", f"{_tip_name(inside)} passed into the object (its centre is inside it)"
            if stop is not None and stop():
                break
        return ("unstable", "the simulation diverged") if sim.diverged() else None

    # Settle: the object rests on the table.
    com_start = sim.com()
    sim.step(max(1, int(round(params.settle_s / dt))))
    rest = sim.com()
    moved = float(np.linalg.norm(rest - com_start))
    if sim.diverged() or not moved <= params.rest_tolerance_m:
        if sim.diverged():
            return {"reason": "unstable", "detail": "the simulation diverged while the object settled"}
        return {"reason": "not_at_rest", "detail": f"the object moved {1000 * moved:.1f} mm before the grasp: not at rest"}

    # Close until every tip has stalled (on the object, an obstacle, the table or the end of its
    # travel), then squeeze.
    sim.data.ctrl[:k] = setup.forces
    need, still = max(1, blocks(params.stall_s)), [0]

    def stalled() -> bool:
        slow = bool(np.all(sim.tip_speeds() < params.stall_speed_fraction * params.close_speed_m_s))
        still[0] = still[0] + 1 if slow else 0
        return still[0] >= need

    longest = float(setup.travel.max()) / params.close_speed_m_s + params.stall_s + 0.2
    bad = run(blocks(longest), closing=True, stop=stalled) or run(blocks(params.squeeze_s), closing=True)
    if bad:
        return {"reason": bad[0], "detail": bad[1]}
    touching = [row[_OBJECT] >= 0 for row in sim.tip_depths()]
    out: dict[str, Any] = {"tips_touching": int(sum(touching))}

    # Lift along the table normal.
    lift_steps = max(1, int(round(params.lift_time_s / dt)))
    targets = (params.lift_m * _min_jerk(np.arange(1, lift_steps + 1) / lift_steps)).tolist()
    for step, target in enumerate(targets, start=1):
        sim.data.ctrl[sim.lift_actuator] = target
        sim.step(1)
        if step % every == 0:
            bad = _penetration(sim, params)
            if bad:
                return dict(out, reason=bad[0], detail=bad[1])
    rise = float(sim.com()[2] - rest[2])
    out.update(rise_at_lift_m=rise, rise_m=rise)
    threshold = params.success_rise_fraction * params.lift_m
    if sim.diverged() or not rise <= params.lift_m + MAX_OVERSHOOT_M:
        return dict(out, reason="unstable", detail=f"the simulation diverged (the object rose {rise:.3g} m)")
    if rise < threshold:
        if not (touching[0] and any(touching[1:])):
            who = "the thumb did not touch it" if not touching[0] else "no finger opposite the thumb touched it"
            return dict(out, reason="no_touch", detail=f"{who}; it rose {1000 * rise:.0f} mm")
        detail = f"{out['tips_touching']} tips touched it; it rose {1000 * rise:.0f} mm of {1000 * params.lift_m:.0f}"
        return dict(out, reason="slipped_at_lift", detail=detail)

    # Hold.
    bad = run(blocks(params.hold_s))
    if bad:
        return dict(out, reason=bad[0], detail=bad[1])
    out["rise_m"] = float(sim.com()[2] - rest[2])
    sank = rise - out["rise_m"]
    if not out["rise_m"] <= params.lift_m + MAX_OVERSHOOT_M:
        return dict(out, reason="unstable", detail="the simulation diverged during the hold")
    if sank > params.held_tolerance_m or out["rise_m"] < threshold:
        detail = f"it sank {1000 * sank:.0f} mm in the {params.hold_s:g} s hold"
        return dict(out, reason="dropped_during_hold", detail=detail)
    detail = f"rose {1000 * out['rise_m']:.0f} mm; sank {1000 * max(sank, 0.0):.1f} mm in the hold"
    return dict(out, reason="lifted", detail=detail)


# --------------------------------------------------------------------------- the test


def lift_test(
    object_vertices_cam: np.ndarray,
    object_triangles: np.ndarray,
    table_plane_cam: np.ndarray,
    contacts: np.ndarray,
    tip_size_mm: float,
    params: LiftParams = LiftParams(),
    friction: float = 0.5,
    other_objects: Sequence[tuple[np.ndarray, np.ndarray]] = (),
) -> LiftOutcome:
    """Simulate one grasp: close the fingertips on the object, lift it ``lift_m`` and hold it.

    Parameters
    ----------
    object_vertices_cam : (V, 3) float
        The true object mesh's vertices, camera frame, metres (its convex hull is simulated).
    object_triangles : (T, 3) int
        Its triangles (vertex indices); vertices no triangle uses are ignored.
    table_plane_cam : (4,) float
        The table ``a x + b y + c z + d = 0`` in the camera frame, normal ``(a, b, c)`` up
        (towards the camera), of any length.
    contacts : (K, 3) float
        The planned contacts, camera frame, metres, thumb first (K >= 2).
    tip_size_mm : float
        Fingertip diameter (mm).
    params : LiftParams
    friction : float
        Fingertip friction coefficient (the gripper's), used when ``params.friction`` is None.
    other_objects : sequence of ((V, 3) float, (T, 3) int)
        The scene's other objects, camera frame: static obstacles.

    Returns
    -------
    LiftOutcome

    Raises
    ------
    InputError
        Malformed arrays, a zero plane normal, the thumb on the fingers' centroid, or a tip
        size or friction that is not a positive number.
    GeometryError
        A mesh with no 3-D convex hull (flat or degenerate).
    ImportError
        MuJoCo is not installed.

    See Also
    --------
    geograspevo.evaluate.execute_grasp : the same closing motion by ray casting, without physics.
    """
    clock = time.perf_counter()
    mujoco = _import_mujoco()
    setup = _setup(
        object_vertices_cam, object_triangles, table_plane_cam, contacts, tip_size_mm, params, friction, other_objects
    )
    sim = _Sim(mujoco, _model_xml(setup, params), setup.starts.shape[0], len(setup.others), len(setup.pieces))
    guard = _start_guards(setup, sim, params)
    values = {"reason": guard[0], "detail": guard[1]} if guard else _simulate(setup, sim, params)
    result = LiftOutcome(
        success=values["reason"] == "lifted",
        reason=values["reason"],
        rise_m=float(values.get("rise_m", 0.0)),
        sim_s=round(sim.steps * params.timestep_s, 9),
        wall_ms=(time.perf_counter() - clock) * 1000.0,
        detail=values["detail"],
        rise_at_lift_m=float(values.get("rise_at_lift_m", 0.0)),
        tips_touching=int(values.get("tips_touching", 0)),
        mass_kg=setup.mass,
    )
    log.debug("lift test: %s (%s), %.1f ms", result.reason, result.detail, result.wall_ms)
    return result

"""Tests for quality.py: known answers, an independent LP / brute-force implementation, properties.

Lengths are metres; wrenches, epsilon and volume are dimensionless (unit normal force, torques
times the torque scale lambda).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import QhullError

from conftest import random_rotation
from geograspevo import quality
from geograspevo.errors import ConfigError, GeometryError, InputError
from geograspevo.quality import (
    EPSILON_MIN,
    GraspQuality,
    QualityParams,
    grasp_quality,
    min_friction,
    primitive_wrenches,
    tangent_frames,
    torque_scale,
)

R_SPHERE = 0.05  # m


# --- constructed grasps --------------------------------------------------------------------------


def sphere_pair(alpha: float, radius: float = R_SPHERE) -> tuple[np.ndarray, np.ndarray]:
    """Two contacts on a sphere (centre at the origin) whose chord makes ``alpha`` with both normals."""
    normals = np.array([[math.sin(alpha), 0.0, math.cos(alpha)], [math.sin(alpha), 0.0, -math.cos(alpha)]])
    return radius * normals, normals


def moved(positions, normals, rng, centroid=np.zeros(3), rotate=True):
    """The same grasp randomly rotated (optionally) and translated: positions, normals, centroid."""
    rot = random_rotation(rng) if rotate else np.eye(3)
    shift = rng.uniform(-1.0, 1.0, 3)
    return positions @ rot.T + shift, normals @ rot.T, centroid @ rot.T + shift


def cylinder_contacts(angles_rad, radius=0.035, heights=None):
    """Contacts on the side of a z-axis cylinder centred at the origin."""
    angles = np.asarray(angles_rad, dtype=float)
    normals = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    z = np.zeros_like(angles) if heights is None else np.asarray(heights, dtype=float)
    return radius * normals + np.outer(z, [0.0, 0.0, 1.0]), normals


def cylinder_lambda(radius=0.035, height=0.11):
    return 1.0 / math.hypot(radius, height / 2)


def ellipsoid_grasp(rng, k, axes=(0.03, 0.045, 0.06)):
    """k random contacts on an ellipsoid centred at the origin, outward normals, and its lambda."""
    a = np.asarray(axes)
    u = rng.normal(size=(k, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    positions = u * a
    normals = u / a
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return positions, normals, 1.0 / a.max()


# --- independent implementations (no Qhull) ------------------------------------------------------


def lp_force_closure(wrenches: np.ndarray) -> tuple[bool, float]:
    """Force closure by linear programming, and the LP margin.

    The origin is interior to conv(W) iff the wrenches span R^6 affinely and a strictly positive
    convex combination of them is zero: maximise t subject to W^T a = 0, sum(a) = 1, a_i >= t.
    """
    n = wrenches.shape[0]
    if n <= 6 or np.linalg.matrix_rank(wrenches - wrenches.mean(axis=0), tol=1e-9) < 6:
        return False, 0.0
    res = linprog(
        c=np.r_[np.zeros(n), -1.0],
        A_ub=np.c_[-np.eye(n), np.ones(n)],
        b_ub=np.zeros(n),
        A_eq=np.c_[np.vstack([wrenches.T, np.ones(n)]), np.zeros(7)],
        b_eq=np.r_[np.zeros(6), 1.0],
        bounds=[(0, None)] * n + [(None, None)],
        method="highs",
    )
    if res.status == 2:  # infeasible: the origin is outside the hull
        return False, -1.0
    assert res.status == 0, res.message
    margin = -res.fun
    return margin > 1e-9, margin


def brute_force_epsilon(wrenches: np.ndarray) -> float:
    """Ferrari-Canny epsilon by enumerating every 6-subset of wrenches as a candidate facet.

    For an origin strictly inside the hull, every facet hyperplane is ``c . w = 1`` for some c
    (through 6 affinely independent wrenches); it is a facet when no wrench lies beyond it, and
    its distance from the origin is ``1 / |c|``. Epsilon is the smallest such distance.
    """
    subsets = np.array(list(itertools.combinations(range(wrenches.shape[0]), 6)))
    v = wrenches[subsets]  # (C, 6, 6)
    usable = np.abs(np.linalg.det(v)) > 1e-12
    c = np.linalg.solve(v[usable], np.ones((int(usable.sum()), 6, 1)))[..., 0]
    exact = np.abs(np.einsum("cij,cj->ci", v[usable], c) - 1.0).max(axis=1) < 1e-9
    c = c[exact]
    supporting = (wrenches @ c.T).max(axis=0) <= 1.0 + 1e-9
    assert supporting.any()
    return float(1.0 / np.linalg.norm(c[supporting], axis=1).max())


# --- torque scale and primitive wrenches ---------------------------------------------------------


def test_torque_scale_is_inverse_max_distance(rng):
    centre = np.array([0.1, -0.2, 0.7])
    u = rng.normal(size=(500, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    radii = rng.uniform(0.0, 0.04, 500)
    radii[17] = 0.06  # the farthest point
    points = centre + u * radii[:, None]
    assert torque_scale(points, centre) == pytest.approx(1.0 / 0.06, rel=1e-12)


@pytest.mark.parametrize(
    "points, centroid, error, match",
    [
        (np.zeros((4, 2)), np.zeros(3), InputError, r"shape \(K, 3\)"),
        (np.zeros((0, 3)), np.zeros(3), InputError, r"K >= 1"),
        (np.full((4, 3), np.nan), np.zeros(3), InputError, "finite"),
        (np.ones((4, 3)), np.zeros(2), InputError, r"shape \(3,\)"),
        (np.ones((4, 3)), np.ones(3), GeometryError, "coincide"),
        ([["a", "b", "c"]], np.zeros(3), InputError, "numeric"),
    ],
)
def test_torque_scale_rejects(points, centroid, error, match):
    with pytest.raises(error, match=match):
        torque_scale(points, centroid)


def test_tangent_frames_are_right_handed_orthonormal(rng):
    normals = np.vstack([np.eye(3), -np.eye(3), rng.normal(size=(50, 3))])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    t1, t2 = tangent_frames(normals)
    frames = np.stack([t1, t2, normals], axis=2)  # columns t1, t2, n
    np.testing.assert_allclose(
        np.einsum("kij,kil->kjl", frames, frames), np.broadcast_to(np.eye(3), frames.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(frames), 1.0, atol=1e-12)


@pytest.mark.parametrize("model, per_contact", [("soft", 10), ("point", 8)])
def test_primitive_wrench_layout(rng, model, per_contact):
    """Rows are contact by contact: m pyramid edges, then (soft) the +gamma and -gamma torsions."""
    positions, normals, lam = ellipsoid_grasp(rng, 3)
    centroid = np.array([0.001, -0.002, 0.003])
    params = QualityParams(friction=0.4, contact_model=model, patch_radius_m=0.006)
    w = primitive_wrenches(positions, normals * 2.0, centroid, lam, params)  # normals normalised inside
    assert w.shape == (3 * per_contact, 6) and w.dtype == np.float64
    assert params.primitives_per_contact == per_contact
    w = w.reshape(3, per_contact, 6)
    forces, torques = w[..., :3], w[..., 3:]
    np.testing.assert_allclose(np.einsum("kmi,ki->km", forces, normals), -1.0, atol=1e-12)  # pushes inwards
    tangential = forces + normals[:, None, :]
    np.testing.assert_allclose(np.linalg.norm(tangential[:, :8], axis=2), 0.4, atol=1e-12)  # on the cone
    np.testing.assert_allclose(tangential[:, :8].sum(axis=1), 0.0, atol=1e-12)  # regular polygon
    torsion = np.zeros((3, per_contact))
    if model == "soft":
        np.testing.assert_allclose(tangential[:, 8:], 0.0, atol=1e-15)
        torsion[:, 8], torsion[:, 9] = 0.4 * 0.006, -0.4 * 0.006
    for i, j in itertools.product(range(3), range(per_contact)):
        expected = lam * (np.cross(positions[i] - centroid, forces[i, j]) + torsion[i, j] * normals[i])
        np.testing.assert_allclose(torques[i, j], expected, atol=1e-12)


# --- known answers ------------------------------------------------------------------------------


@pytest.mark.parametrize("mu", [0.3, 0.5, 1.0])
def test_two_soft_contacts_on_a_sphere_close_within_the_friction_angle(rng, mu):
    """Force closure iff the contact chord is strictly inside both pyramids.

    The inscribed pyramid's half-angle is atan(mu) along its edges and atan(mu cos(pi/m)) between
    them, so below the latter it is force closure in every orientation, above atan(mu) never.
    """
    m = 8
    params = QualityParams(friction=mu, cone_edges=m)
    inner, outer = math.atan(mu * math.cos(math.pi / m)), math.atan(mu)
    for alpha in [0.0, 0.5 * inner, inner - 0.01]:
        p, n, c = moved(*sphere_pair(alpha), rng)
        q = grasp_quality(p, n, c, 1.0 / R_SPHERE, params)
        assert q.force_closure and q.epsilon > 1e-4, alpha
    for alpha in [outer + 0.01, 0.5 * (outer + math.pi / 2), math.pi / 2 - 0.05]:
        p, n, c = moved(*sphere_pair(alpha), rng)
        q = grasp_quality(p, n, c, 1.0 / R_SPHERE, params)
        assert not q.force_closure and q.epsilon == 0.0, alpha
        assert q.volume > 0.0  # 6-D, just not around the origin


def test_two_soft_contacts_threshold_converges_to_atan_mu(rng):
    """With many cone edges the threshold is atan(mu) to within 1e-3 rad, whatever the orientation."""
    mu = 0.5
    params = QualityParams(friction=mu, cone_edges=64)
    for _ in range(3):
        below = moved(*sphere_pair(math.atan(mu) - 1e-3), rng)
        above = moved(*sphere_pair(math.atan(mu) + 1e-3), rng)
        assert grasp_quality(*below, 1.0 / R_SPHERE, params).force_closure
        assert not grasp_quality(*above, 1.0 / R_SPHERE, params).force_closure


@pytest.mark.parametrize("alpha", [0.0, 0.2, 0.4, 1.0])
def test_two_point_contacts_are_never_force_closure(rng, alpha):
    """Nothing resists a torque about the contact line: the wrenches span only 5 dimensions."""
    params = QualityParams(friction=1.5, contact_model="point")
    p, n, c = moved(*sphere_pair(alpha), rng)
    assert np.linalg.matrix_rank(primitive_wrenches(p, n, c, 1.0 / R_SPHERE, params), tol=1e-9) == 5
    q = grasp_quality(p, n, c, 1.0 / R_SPHERE, params)
    assert (q.force_closure, q.epsilon, q.volume, q.min_friction) == (False, 0.0, 0.0, None)


def test_random_two_point_contacts_never_close(rng):
    params = QualityParams(contact_model="point", friction=2.0)
    for _ in range(20):
        p, n, lam = ellipsoid_grasp(rng, 2)
        assert not grasp_quality(p, n, np.zeros(3), lam, params).force_closure


@pytest.mark.parametrize("alpha", [0.1, 0.3, 0.45])
def test_min_friction_of_two_soft_contacts_on_a_sphere(rng, alpha):
    """The smallest mu whose pyramid contains the chord: between tan(alpha) and tan(alpha) / cos(pi/m)."""
    params = QualityParams(cone_edges=8)
    p, n, c = moved(*sphere_pair(alpha), rng)
    mu = min_friction(p, n, c, 1.0 / R_SPHERE, params)
    assert math.tan(alpha) - 1e-9 <= mu <= math.tan(alpha) / math.cos(math.pi / 8) + params.min_friction_tol
    q = grasp_quality(p, n, c, 1.0 / R_SPHERE, params)
    assert q.min_friction == pytest.approx(mu, abs=params.min_friction_tol)
    assert q.force_closure == (q.min_friction <= params.friction)


def test_min_friction_is_none_when_no_friction_helps(rng):
    p, n, c = moved(*sphere_pair(1.2), rng)  # tan(1.2) = 2.57 > min_friction_max = 2
    assert min_friction(p, n, c, 1.0 / R_SPHERE, QualityParams()) is None
    assert min_friction(p, n, c, 1.0 / R_SPHERE, QualityParams(min_friction_max=3.0)) is not None


@pytest.mark.parametrize("model", ["soft", "point"])
def test_three_contacts_120_degrees_apart_on_a_cylinder_close(rng, model):
    p, n = cylinder_contacts(np.radians([0.0, 120.0, 240.0]))
    p, n, c = moved(p, n, rng)
    q = grasp_quality(p, n, c, cylinder_lambda(), QualityParams(contact_model=model))
    assert q.force_closure and q.epsilon > 0.05 and q.volume > 0.0
    assert q.min_friction is not None and q.min_friction <= q.friction


@pytest.mark.parametrize("model", ["soft", "point"])
def test_contacts_on_one_face_are_not_force_closure(rng, model):
    """All on the top face of a box: every force pushes down, none can lift."""
    p = np.array([[0.01, 0.02, 0.05], [-0.02, 0.01, 0.05], [0.0, -0.03, 0.05], [0.02, -0.01, 0.05]])
    n = np.tile([0.0, 0.0, 1.0], (4, 1))
    p, n, c = moved(p, n, rng)
    q = grasp_quality(p, n, c, 10.0, QualityParams(contact_model=model, friction=1.0))
    assert (q.force_closure, q.epsilon, q.volume, q.min_friction) == (False, 0.0, 0.0, None)


@pytest.mark.parametrize("model", ["soft", "point"])
def test_contacts_on_one_side_of_a_cylinder_are_not_force_closure(rng, model):
    """Within 80 degrees of arc and mu = 0.3 every force has a component against the mean normal."""
    p, n = cylinder_contacts(np.radians([0.0, 40.0, 80.0]), heights=[0.0, 0.02, -0.02])
    p, n, c = moved(p, n, rng)
    q = grasp_quality(p, n, c, cylinder_lambda(), QualityParams(contact_model=model, friction=0.3))
    assert not q.force_closure and q.epsilon == 0.0
    assert q.volume > 0.0
    assert q.min_friction is None or q.min_friction > 0.3


@pytest.mark.parametrize(
    "mu, m, patch_m",
    [(0.5, 8, 0.005), (0.5, 8, 0.02), (0.5, 8, 0.2), (0.3, 5, 0.02), (1.0, 4, 0.01), (0.8, 12, 0.03)],
)
def test_epsilon_closed_form_two_antipodal_soft_contacts(rng, mu, m, patch_m):
    """Antipodal soft contacts on a sphere of radius R, torques about its centre, lambda = 1/R.

    Take n1 = e_z at p1 = R e_z and n2 = -e_z at p2 = -R e_z; let u range over the pyramid's
    unit edge directions U (a regular m-gon in the tangent plane), J the rotation by 90 degrees
    about z, k = mu cos(pi/m) and g = lambda mu a (a the patch radius). In coordinates
    (f_xy, f_z, tau_xy, tau_z) the primitives are

        contact 1: (mu u, -1, mu J u, 0) and (0, -1, 0, +-g),
        contact 2: (mu u,  1, -mu J u, 0) and (0,  1, 0, -+g).

    Epsilon is the minimum over unit directions c = (a, b, p, q) of the support function
    h(c) = max_w c . w. With A1 = a + J^T p, A2 = a - J^T p (free, independent, and
    |a|^2 + |p|^2 = (|A1|^2 + |A2|^2) / 2):

        h(c) = max(max(mu s(A1), g|q|) - b, max(mu s(A2), g|q|) + b),

    where s(A) = max_u A . u >= |A| cos(pi/m), with equality when A points between two edges
    (independently for A1 and A2, so the answer does not depend on the pyramids' orientation).
    Fixing h = 1 and maximising |c|^2 = (r1^2 + r2^2)/2 + b^2 + q^2 (r_i = |A_i|): the optimum
    balances both terms, M1 = max(k r1, g q) = 1 + t, M2 = 1 - t, b = t, r_i = M_i / k,
    q = M2 / g, so |c|^2 = (1 + t^2) / k^2 + t^2 + (1 - t)^2 / g^2, convex in t in [0, 1]:
    the maximum is at t = 0 (1/k^2 + 1/g^2) or t = 1 (2/k^2 + 1). Hence

        epsilon = min(1 / sqrt(1/k^2 + 1/g^2), k / sqrt(2 + k^2)).

    The cases cover both branches (a large patch reaches the second).
    """
    k = mu * math.cos(math.pi / m)
    g = mu * patch_m / R_SPHERE
    expected = min(1.0 / math.sqrt(1.0 / k**2 + 1.0 / g**2), k / math.sqrt(2.0 + k**2))
    params = QualityParams(friction=mu, cone_edges=m, patch_radius_m=patch_m)
    for rotate in (False, True):
        p, n, c = moved(*sphere_pair(0.0), rng, rotate=rotate)
        q = grasp_quality(p, n, c, 1.0 / R_SPHERE, params)
        assert q.force_closure
        assert q.epsilon == pytest.approx(expected, abs=1e-6)
    assert brute_force_epsilon(primitive_wrenches(p, n, c, 1.0 / R_SPHERE, params)) == pytest.approx(expected, abs=1e-9)


# --- properties -------------------------------------------------------------------------------


@pytest.mark.parametrize("model", ["soft", "point"])
def test_epsilon_and_volume_grow_with_friction(model):
    """The GWS at mu contains the GWS at every smaller mu; here it grows strictly.

    The contacts are off the equator, so the normal forces leave a torque that only friction
    balances: force closure starts at min_friction (about 0.26 soft, 0.29 point).
    """
    p, n = cylinder_contacts(np.radians([0.0, 120.0, 240.0]), heights=[0.0, 0.01, -0.01])
    mus = (0.1, 0.2, 0.35, 0.5, 0.8, 1.2)
    results = [
        grasp_quality(p, n, np.zeros(3), cylinder_lambda(), QualityParams(friction=mu, contact_model=model))
        for mu in mus
    ]
    threshold = min_friction(p, n, np.zeros(3), cylinder_lambda(), QualityParams(contact_model=model))
    assert 0.2 < threshold < 0.35
    assert [r.force_closure for r in results] == [mu >= threshold for mu in mus]
    assert all(r.min_friction == threshold for r in results)  # the search does not depend on mu
    epsilon = np.array([r.epsilon for r in results])
    assert np.all(epsilon[:2] == 0.0) and np.all(np.diff(epsilon[1:]) > 1e-3)
    assert np.all(np.diff([r.volume for r in results]) > 1e-6)


@pytest.mark.parametrize("model", ["soft", "point"])
def test_metrics_are_invariant_to_translation(rng, model):
    params = QualityParams(contact_model=model)
    for k in (3, 4, 5):
        p, n, lam = ellipsoid_grasp(rng, k)
        c = rng.normal(scale=0.005, size=3)
        shift = rng.uniform(-2.0, 2.0, 3)
        a = grasp_quality(p, n, c, lam, params)
        b = grasp_quality(p + shift, n, c + shift, lam, params)
        assert a.force_closure == b.force_closure
        assert b.epsilon == pytest.approx(a.epsilon, abs=1e-8)
        assert b.volume == pytest.approx(a.volume, rel=1e-7, abs=1e-12)
        assert (a.min_friction is None) == (b.min_friction is None)
        if a.min_friction is not None:
            assert b.min_friction == pytest.approx(a.min_friction, abs=params.min_friction_tol)


def test_volume_scales_with_the_cube_of_the_torque_scale(rng):
    """Torques are the last three of six coordinates, all proportional to lambda."""
    p, n = cylinder_contacts(np.radians([0.0, 110.0, 250.0]), heights=[0.0, 0.02, -0.01])
    base = grasp_quality(p, n, np.zeros(3), 10.0)
    assert grasp_quality(p, n, np.zeros(3), 20.0).volume == pytest.approx(8.0 * base.volume, rel=1e-7)


def test_force_closure_agrees_with_linear_programming(rng):
    """Hull test against an LP on random grasps of 2 to 5 contacts, both models, several mu."""
    agreed = {True: 0, False: 0}
    for trial in range(120):
        k = 2 + trial % 4
        model = ("soft", "point")[(trial // 4) % 2]
        params = QualityParams(friction=float(rng.uniform(0.1, 1.0)), contact_model=model, patch_radius_m=0.004)
        p, n, lam = ellipsoid_grasp(rng, k)
        c = rng.normal(scale=0.005, size=3)
        lp_closure, margin = lp_force_closure(primitive_wrenches(p, n, c, lam, params))
        q = grasp_quality(p, n, c, lam, params)
        if 0.0 <= margin < 1e-7:  # origin within round-off of the boundary: either answer is right
            continue
        assert q.force_closure == lp_closure, (trial, margin, q)
        assert q.force_closure == (q.min_friction is not None and q.min_friction <= params.friction)
        agreed[lp_closure] += 1
    assert agreed[True] >= 10 and agreed[False] >= 10  # both outcomes were exercised


def test_min_friction_brackets_the_lp_threshold(rng):
    """At min_friction the LP finds force closure; one tolerance lower it does not."""
    checked = 0
    for trial in range(40):
        params = QualityParams(contact_model=("soft", "point")[trial % 2], patch_radius_m=0.004)
        p, n, lam = ellipsoid_grasp(rng, 3 + trial % 3)
        mu = min_friction(p, n, np.zeros(3), lam, params)
        if mu is None:
            wrenches = primitive_wrenches(
                p, n, np.zeros(3), lam, dataclasses.replace(params, friction=params.min_friction_max)
            )
            assert not lp_force_closure(wrenches)[0]
            continue
        at = primitive_wrenches(p, n, np.zeros(3), lam, dataclasses.replace(params, friction=mu))
        assert lp_force_closure(at)[0]
        if mu > 2 * params.min_friction_tol:
            below = dataclasses.replace(params, friction=mu - 1.01 * params.min_friction_tol)
            assert not lp_force_closure(primitive_wrenches(p, n, np.zeros(3), lam, below))[0]
        checked += 1
    assert checked >= 10


@pytest.mark.parametrize(
    "k, model, m",
    [(2, "soft", 4), (2, "soft", 8), (3, "soft", 4), (3, "point", 4), (3, "point", 6), (4, "point", 4)],
)
def test_epsilon_agrees_with_brute_force_facet_enumeration(rng, k, model, m):
    params = QualityParams(friction=0.8, cone_edges=m, contact_model=model, patch_radius_m=0.01)
    found = 0
    for _ in range(30):
        p, n, lam = ellipsoid_grasp(rng, k)
        q = grasp_quality(p, n, np.zeros(3), lam, params)
        if not q.force_closure:
            continue
        expected = brute_force_epsilon(primitive_wrenches(p, n, np.zeros(3), lam, params))
        assert q.epsilon == pytest.approx(expected, abs=1e-8)
        found += 1
        if found == 3:
            break
    assert found >= 1


# --- degenerate input, output, validation ---------------------------------------------------------


@pytest.mark.parametrize(
    "positions, normals",
    [
        (np.array([[0.0, 0.0, 0.05]]), np.array([[0.0, 0.0, 1.0]])),  # one contact
        (np.zeros((4, 3)), np.tile([1.0, 0.0, 0.0], (4, 1))),  # four fingers at one point
        (np.zeros((2, 3)), np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])),  # two at one point
        (np.array([[0.02, 0.0, 0.0], [-0.02, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])),
    ],
)
@pytest.mark.parametrize("model", ["soft", "point"])
def test_degenerate_grasps_are_not_force_closure(positions, normals, model):
    q = grasp_quality(positions, normals, np.zeros(3), 20.0, QualityParams(contact_model=model))
    assert (q.force_closure, q.epsilon, q.volume, q.min_friction) == (False, 0.0, 0.0, None)
    assert min_friction(positions, normals, np.zeros(3), 20.0, QualityParams(contact_model=model)) is None


def test_qhull_failure_gives_not_force_closure(monkeypatch):
    def failing_hull(*args, **kwargs):
        raise QhullError("QH6154 initial simplex is flat")

    monkeypatch.setattr(quality, "ConvexHull", failing_hull)
    p, n = cylinder_contacts(np.radians([0.0, 120.0, 240.0]))
    q = grasp_quality(p, n, np.zeros(3), cylinder_lambda())
    assert (q.force_closure, q.epsilon, q.volume) == (False, 0.0, 0.0)


def test_to_dict_is_json_ready():
    p, n = cylinder_contacts(np.radians([0.0, 120.0, 240.0]))
    q = grasp_quality(p, n, np.zeros(3), cylinder_lambda(), QualityParams(friction=0.4, cone_edges=6))
    d = q.to_dict()
    assert list(d) == [
        "force_closure",
        "epsilon",
        "volume",
        "min_friction",
        "friction",
        "cone_edges",
        "contact_model",
        "torque_scale",
    ]
    json.dumps(d, allow_nan=False)
    assert d["epsilon"] == round(q.epsilon, 6) and d["torque_scale"] == round(cylinder_lambda(), 6)
    assert (d["friction"], d["cone_edges"], d["contact_model"]) == (0.4, 6, "soft")
    assert type(d["force_closure"]) is bool and type(d["cone_edges"]) is int
    none = grasp_quality(*sphere_pair(0.0), np.zeros(3), 20.0, QualityParams(contact_model="point")).to_dict()
    assert none["min_friction"] is None and none["epsilon"] == 0.0 and none["volume"] == 0.0
    json.dumps(none, allow_nan=False)
    with pytest.raises(dataclasses.FrozenInstanceError):
        q.epsilon = 1.0  # type: ignore[misc]
    assert isinstance(q, GraspQuality)


def test_results_are_deterministic(rng):
    p, n, lam = ellipsoid_grasp(rng, 5)
    assert grasp_quality(p, n, np.zeros(3), lam) == grasp_quality(p.copy(), n.copy(), np.zeros(3), lam)


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"friction": 0.0}, r"quality.friction: expected a finite number > 0"),
        ({"friction": float("nan")}, r"quality.friction"),
        ({"friction": "0.5"}, r"quality.friction"),
        ({"cone_edges": 2}, r"quality.cone_edges: expected an integer >= 3"),
        ({"cone_edges": 8.0}, r"quality.cone_edges"),
        ({"cone_edges": True}, r"quality.cone_edges"),
        ({"contact_model": "rigid"}, r"quality.contact_model: expected one of \('soft', 'point'\)"),
        ({"patch_radius_m": -0.001}, r"quality.patch_radius_m: expected a finite number >= 0"),
        ({"min_friction_max": 0}, r"quality.min_friction_max"),
        ({"min_friction_tol": 0.0}, r"quality.min_friction_tol"),
        ({"min_friction_tol": 1e-7}, r"quality.min_friction_tol: expected a number >= 1e-6"),
    ],
)
def test_quality_params_reject(changes, match):
    with pytest.raises(ConfigError, match=match):
        QualityParams(**changes)


def test_quality_params_defaults():
    params = QualityParams()
    assert (params.friction, params.cone_edges, params.contact_model, params.patch_radius_m) == (0.5, 8, "soft", 0.005)
    assert (params.min_friction_max, params.min_friction_tol) == (2.0, 1e-3)
    assert QualityParams(patch_radius_m=0.0).patch_radius_m == 0.0


@pytest.mark.parametrize(
    "positions, normals, centroid, lam, match",
    [
        (np.zeros((3, 2)), np.ones((3, 3)), np.zeros(3), 1.0, r"positions: expected shape \(K, 3\)"),
        (np.zeros((0, 3)), np.ones((0, 3)), np.zeros(3), 1.0, r"positions: expected shape \(K, 3\) with K >= 1"),
        (np.zeros((3, 3)), np.ones((2, 3)), np.zeros(3), 1.0, r"normals: expected normals with the shape of positions"),
        (
            np.zeros((3, 3)),
            np.array([[1.0, 0, 0], [0, 0, 0], [0, 1.0, 0]]),
            np.zeros(3),
            1.0,
            r"zero-length normal at contact 1",
        ),
        (np.full((3, 3), np.inf), np.ones((3, 3)), np.zeros(3), 1.0, r"positions: expected finite values"),
        (np.zeros((3, 3)), np.ones((3, 3)), np.zeros((1, 3)), 1.0, r"centroid: expected shape \(3,\)"),
        (np.zeros((3, 3)), np.ones((3, 3)), np.zeros(3), 0.0, r"torque_scale: expected a finite number > 0"),
        (np.zeros((3, 3)), np.ones((3, 3)), np.zeros(3), float("nan"), r"torque_scale"),
        (np.zeros((3, 3)), np.ones((3, 3)), np.zeros(3), "x", r"torque_scale: expected a number"),
    ],
)
@pytest.mark.parametrize("function", [grasp_quality, primitive_wrenches, min_friction])
def test_grasp_input_rejected(function, positions, normals, centroid, lam, match):
    with pytest.raises(InputError, match=match):
        function(positions, normals, centroid, lam)


def test_five_soft_contacts_round_a_cylinder_close():
    """Five soft contacts, the thumb opposite four fingers spread along the axis, are in closure.

    (Its cost, a few ms per grasp, is measured by the benchmark's "quality" column,
    docs/performance.md, not here: timings do not belong in unit tests on a shared machine.)
    """
    p, n = cylinder_contacts(
        np.pi + np.radians([180.0, -15.0, -5.0, 5.0, 15.0]), heights=[0.0, -0.03, -0.01, 0.01, 0.03]
    )
    q = grasp_quality(p, n, np.zeros(3), cylinder_lambda())
    assert q.force_closure and q.epsilon > EPSILON_MIN

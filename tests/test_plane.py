import numpy as np
import pytest

from conftest import random_rotation
from geograspevo.params import PlaneParams
from geograspevo.plane import fit_plane, signed_distance


def _plane_scene(rng, n=20000, outliers=6000):
    rot = random_rotation(rng)
    if (rot @ [0, 0, 1])[2] > 0:  # the plane normal should face the camera at the origin
        rot = rot @ np.diag([1, -1, -1])
    xy = rng.uniform(-0.4, 0.4, size=(n, 2))
    plane = np.c_[xy, rng.normal(scale=0.002, size=n)]
    junk = rng.uniform(-0.4, 0.4, size=(outliers, 3)) + [0, 0, 0.2]
    centre = np.array([0.0, 0.0, 1.0])
    pts = np.concatenate([plane, junk]) @ rot.T + centre
    normal = rot @ [0, 0, 1]
    truth = np.r_[normal, -normal @ centre]
    if truth[3] < 0:
        truth = -truth
    return pts, truth, n


def test_plane_recovers_random_rotation(rng):
    for _ in range(3):
        pts, truth, n = _plane_scene(rng)
        plane = fit_plane(pts, PlaneParams(), seed=0)
        assert plane is not None
        assert abs(plane.coefficients[:3] @ truth[:3]) > 0.999
        assert plane.coefficients[3] > 0  # normal towards the camera at the origin
        assert np.sign(plane.coefficients[:3] @ truth[:3]) == 1
        assert abs(plane.coefficients[3] - truth[3]) < 0.003
        assert plane.inliers[:n].mean() > 0.98
        assert abs(np.linalg.norm(plane.coefficients[:3]) - 1) < 1e-12


def test_plane_is_deterministic_per_seed(rng):
    pts, _, _ = _plane_scene(rng)
    a = fit_plane(pts, seed=3)
    b = fit_plane(pts, seed=3)
    np.testing.assert_array_equal(a.coefficients, b.coefficients)


def test_no_plane_in_noise_or_tiny_clouds(rng):
    assert fit_plane(rng.uniform(-1, 1, size=(100, 3))) is None
    assert fit_plane(np.zeros((0, 3))) is None


def test_signed_distance_sign():
    coeffs = np.array([0, 0, -1.0, 1.0])  # z = 1, normal towards the origin
    assert signed_distance(np.array([[0, 0, 0.9], [0, 0, 1.1]]), coeffs).tolist() == [0.09999999999999998, -0.10000000000000009]


def test_footprint_inside():
    g = np.linspace(-0.2, 0.2, 50)
    x, y = np.meshgrid(g, g)
    pts = np.stack([x.ravel(), y.ravel(), np.ones(x.size)], 1)
    plane = fit_plane(pts, PlaneParams(min_inliers=100, min_area=0.01))
    inside = plane.footprint_inside(np.array([[0, 0, 0.9], [0.5, 0.5, 0.9]]), margin=0.02)
    assert inside.tolist() == [True, False]


def test_ransac_stops_by_the_standard_rule(rng, monkeypatch):
    import geograspevo.plane as plane_module
    from geograspevo.plane import _hypotheses_needed

    # 1 - (1 - w^3)^k >= confidence: w = 0.5, 99 % -> 35 hypotheses; w = 1 -> 1.
    assert _hypotheses_needed(0.5, 0.99) == 35
    assert _hypotheses_needed(1.0, 0.99) == 1
    assert _hypotheses_needed(0.0, 0.99) > 10**9
    # A table holding 3/4 of the points: far fewer hypotheses than the cap are scored, and the
    # plane is the same as with the cap.
    pts, truth, _ = _plane_scene(rng)
    scored = []
    real = np.count_nonzero

    def counting(a, axis=None):
        if axis == 1:
            scored.append(a.shape[0])
        return real(a, axis=axis)

    monkeypatch.setattr(plane_module.np, "count_nonzero", counting)
    fast = fit_plane(pts, PlaneParams(), seed=0)
    monkeypatch.undo()
    full = fit_plane(pts, PlaneParams(min_iterations=1000), seed=0)
    assert PlaneParams().min_iterations <= sum(scored) < 200
    assert abs(fast.coefficients[:3] @ full.coefficients[:3]) > 0.99999
    assert abs(fast.coefficients[:3] @ truth[:3]) > 0.999


def test_ransac_confidence_is_checked_and_one_means_every_hypothesis(rng):
    import pytest

    from geograspevo.errors import ConfigError

    for bad in (0.0, -0.5, 1.5):
        with pytest.raises(ConfigError, match="confidence"):
            PlaneParams(confidence=bad)
    with pytest.raises(ConfigError, match="min_iterations"):
        PlaneParams(min_iterations=0)
    pts, truth, _ = _plane_scene(rng)
    plane = fit_plane(pts, PlaneParams(confidence=1.0), seed=0)
    assert abs(plane.coefficients[:3] @ truth[:3]) > 0.999


def test_plane_area_is_the_hull_area():
    from geograspevo.plane import Plane

    square = np.array([[0.0, 0.0], [0.4, 0.0], [0.4, 0.3], [0.0, 0.3]])
    plane = Plane(coefficients=np.array([0.0, 0.0, 1.0, 0.0]), inliers=np.ones(4, dtype=bool), hull_2d=square)
    assert plane.area == pytest.approx(0.12)
    assert Plane(coefficients=plane.coefficients, inliers=plane.inliers).area == 0.0

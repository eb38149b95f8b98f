import numpy as np
import pytest

from geograspevo.geometry import smallest_eigenvectors

from conftest import random_rotation


def _covariances(rng, n, scales):
    pts = rng.normal(size=(n, 16, 3)) * scales
    pts = np.einsum("mkj,mij->mki", pts, np.stack([random_rotation(rng) for _ in range(n)]))
    q = pts - pts.mean(axis=1, keepdims=True)
    return np.einsum("mki,mkj->mij", q, q) / 16


@pytest.mark.parametrize("scales", [(1.0, 0.5, 0.01), (0.01, 0.006, 0.0005), (1.0, 1.0, 1.0), (3.0, 0.2, 0.1)])
def test_smallest_eigenvectors_agree_with_eigh(rng, scales):
    cov = _covariances(rng, 500, np.array(scales))
    w, v = smallest_eigenvectors(cov)
    w_ref, v_ref = np.linalg.eigh(cov)
    np.testing.assert_allclose(w, w_ref, atol=1e-12 * w_ref[:, 2].max())
    gap = (w_ref[:, 1] - w_ref[:, 0]) / w_ref[:, 2]
    clear = gap > 1e-3
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", v, v_ref[:, :, 0]))[clear], 1.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)


def test_a_plane_gives_its_normal(rng):
    normal = random_rotation(rng)[:, 2]
    u = np.cross(normal, [1.0, 0, 0])
    u /= np.linalg.norm(u)
    pts = rng.uniform(-1, 1, size=(200, 1)) * u + rng.uniform(-1, 1, size=(200, 1)) * np.cross(normal, u)
    q = pts - pts.mean(axis=0)
    w, v = smallest_eigenvectors((q.T @ q / 200)[None])
    assert abs(abs(v[0] @ normal) - 1) < 1e-12 and abs(w[0, 0]) < 1e-14


def test_degenerate_matrices_get_a_unit_vector_of_the_smallest_eigenspace():
    line = np.outer([1.0, 2.0, 2.0], [1.0, 2.0, 2.0]) / 9
    cov = np.stack([np.zeros((3, 3)), np.eye(3), line, np.diag([1.0, 1.0, 1e-9])])
    w, v = smallest_eigenvectors(cov)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)
    residual = np.einsum("mij,mj->mi", cov, v) - w[:, :1] * v
    assert np.abs(residual).max() < 1e-7
    assert abs(v[2] @ [1.0, 2.0, 2.0]) < 1e-6  # orthogonal to the line
    assert abs(abs(v[3, 2]) - 1.0) < 1e-12

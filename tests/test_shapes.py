"""benchmarks.shapes: the procedural meshes are closed, outward and of their stated size."""

import numpy as np
import pytest

from benchmarks.shapes import EXTRA_SHAPES, SHAPES, box, main, revolve, tube
from geograspevo.synth import load_mesh


def _edge_counts(triangles: np.ndarray) -> np.ndarray:
    edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return counts


def _directed_unique(triangles: np.ndarray) -> bool:
    """Each directed edge once: neighbouring triangles wind the same way (none flipped)."""
    directed = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    return np.unique(directed, axis=0).shape[0] == directed.shape[0]


def _volume(v: np.ndarray, t: np.ndarray) -> float:
    return float(np.einsum("ij,ij->i", v[t[:, 0]], np.cross(v[t[:, 1]], v[t[:, 2]])).sum() / 6.0)


@pytest.mark.parametrize("name", sorted(SHAPES) + sorted(EXTRA_SHAPES))
def test_shape_is_closed_and_outward(name):
    v, t = {**SHAPES, **EXTRA_SHAPES}[name]()
    assert np.all(_edge_counts(t) == 2)  # every edge shared by exactly two triangles: watertight
    assert _directed_unique(t)  # consistently wound
    assert _volume(v, t) > 0  # outward winding
    assert v[:, 2].min() == pytest.approx(0.0)  # standing on z = 0


def test_box_and_cylinder_volumes_are_exact():
    v, t = box(0.09, 0.038, 0.175)
    assert _volume(v, t) == pytest.approx(0.09 * 0.038 * 0.175)
    v, t = revolve([(0.0, 0.0), (0.03, 0.0), (0.03, 0.1), (0.0, 0.1)], segments=256)
    assert _volume(v, t) == pytest.approx(np.pi * 0.03**2 * 0.1, rel=1e-3)  # inscribed polygon
    v, t = tube(0.038, 0.05, 0.048, segments=256)
    assert _volume(v, t) == pytest.approx(np.pi * (0.05**2 - 0.038**2) * 0.048, rel=1e-3)  # the ring, hole excluded
    hexagon = 6 * 0.5 * 0.035**2 * np.sin(np.pi / 3)  # six segments: a hexagonal prism of circumradius 35 mm
    v, t = revolve([(0.0, 0.0), (0.035, 0.0), (0.035, 0.12), (0.0, 0.12)], segments=6)
    assert _volume(v, t) == pytest.approx(hexagon * 0.12)


def test_a_flipped_triangle_is_caught():
    v, t = box(0.1, 0.1, 0.1)
    t = t.copy()
    t[3] = t[3, ::-1]
    assert np.all(_edge_counts(t) == 2) and not _directed_unique(t)


@pytest.mark.parametrize(
    "profile",
    [[(0.01, 0.0), (0.01, 0.1), (0.0, 0.1)], [(0.0, 0.0), (0.0, 0.05), (0.01, 0.1), (0.0, 0.1)], [(0.0, 0.0), (0.01, 0.0), (0.01, 0.0), (0.0, 0.1)]],
)
def test_revolve_rejects_open_or_degenerate_profiles(profile):
    with pytest.raises(ValueError):
        revolve(profile)


def test_main_writes_loadable_meshes(tmp_path):
    assert main([str(tmp_path)]) == 0
    files = sorted(tmp_path.glob("*.ply"))
    assert [f.stem for f in files] == sorted(SHAPES)
    mug = load_mesh(tmp_path / "cup.ply")
    extent = np.ptp(mug.vertices, axis=0)
    assert extent == pytest.approx([0.084, 0.084, 0.095], abs=1e-3)
    assert main([]) == 2  # usage
    assert main([str(tmp_path / "extra"), "nosuch"]) == 2
    assert main([str(tmp_path / "extra"), "round_bowl"]) == 0  # by name only
    bowl = load_mesh(tmp_path / "extra" / "round_bowl.ply")
    assert np.ptp(bowl.vertices, axis=0) == pytest.approx([0.16, 0.16, 0.055], abs=1e-3)
    assert not (tmp_path / "round_bowl.ply").exists()

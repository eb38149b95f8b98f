"""Shared fixtures: a seeded rng, the shared data folder, constructed scenes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
SAMPLES = REPO / "samples"


def data_dir() -> Path | None:
    """../shared/data beside the repo, or $GEOGRASPEVO_DATA; None when absent."""
    env = os.environ.get("GEOGRASPEVO_DATA")
    for candidate in ([Path(env)] if env else []) + [REPO.parent / "shared" / "data"]:
        if candidate.is_dir():
            return candidate
    return None


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    path = data_dir()
    if path is None:
        pytest.skip("shared test data not found (set GEOGRASPEVO_DATA or place ../shared/data beside the repo)")
    return path


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def table_camera(elevation_deg: float, azimuth_deg: float, distance: float) -> tuple[np.ndarray, np.ndarray]:
    """A camera looking at the table frame's origin (z up) from ``distance`` at ``elevation_deg``
    above the table: its position ``eye`` (3,) and the rotation ``table2cam`` (3, 3) whose rows are
    the camera's x (right), y (down) and z (forward) axes; a table point p is at
    ``(p - eye) @ table2cam.T`` in the camera frame."""
    e, az = np.radians(elevation_deg), np.radians(azimuth_deg)
    eye = distance * np.array([np.cos(e) * np.cos(az), np.cos(e) * np.sin(az), np.sin(e)])
    z = -eye / np.linalg.norm(eye)
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    return eye, np.stack([x, np.cross(z, x), z])


def tabletop_scene(rng: np.random.Generator, objects=("box", "cylinder"), spacing: float = 0.002) -> tuple[np.ndarray, np.ndarray]:
    """A camera-frame tabletop: a tilted plane 0.8 m away and objects on it, seen from one side.

    Returns the (N, 3) points and (N,) labels (0 table, k >= 1 object k). Only surfaces facing
    the camera are sampled, as a single view would see them.
    """
    # Table frame: z up. Camera looks at the table centre from 0.8 m at 50 degrees elevation.
    elev = np.radians(50.0)
    cam_pos = np.array([0.0, -0.8 * np.cos(elev), 0.8 * np.sin(elev)])
    forward = -cam_pos / np.linalg.norm(cam_pos)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    world2cam = np.stack([right, down, forward])  # rows: camera axes in table frame

    grid = np.arange(-0.3, 0.3, spacing * 2)
    tx, ty = np.meshgrid(grid, grid)
    table = np.stack([tx.ravel(), ty.ravel(), np.zeros(tx.size)], 1)
    clouds, labels = [table], [np.zeros(table.shape[0], dtype=int)]
    offsets = [np.array([-0.1, 0.0, 0.0]), np.array([0.1, 0.02, 0.0]), np.array([0.0, 0.15, 0.0])]
    for k, kind in enumerate(objects):
        c = offsets[k]
        if kind in ("box", "tile"):  # 6 x 9 x 12 cm standing box, or a 10 x 8 x 1.6 cm tile
            sx, sy, sz = (0.06, 0.09, 0.12) if kind == "box" else (0.10, 0.08, 0.016)
            u = np.arange(-0.5, 0.5, spacing / 0.09)
            a, b = np.meshgrid(u, u)
            a, b = a.ravel(), b.ravel()
            faces = []
            for axis in range(3):
                for sign in (-1, 1):
                    f = np.zeros((a.size, 3))
                    others = [i for i in range(3) if i != axis]
                    f[:, axis] = 0.5 * sign
                    f[:, others[0]] = a
                    f[:, others[1]] = b
                    normal = np.zeros(3)
                    normal[axis] = sign
                    faces.append((f, normal))
            pts = []
            for f, normal in faces:
                p = f * [sx, sy, sz] + [0, 0, sz / 2] + c
                if normal @ (cam_pos - p.mean(0)) > 0:
                    pts.append(p)
            obj = np.concatenate(pts)
        else:  # cylinder r 3.5 cm, h 11 cm
            r, h = 0.035, 0.11
            theta = np.arange(0, 2 * np.pi, spacing / r)
            zz = np.arange(0, h, spacing)
            t, z = np.meshgrid(theta, zz)
            side = np.stack([r * np.cos(t.ravel()), r * np.sin(t.ravel()), z.ravel()], 1) + c
            normals = np.stack([np.cos(t.ravel()), np.sin(t.ravel()), np.zeros(t.size)], 1)
            side = side[((cam_pos - side) * normals).sum(1) > 0]
            rr, tt = np.meshgrid(np.arange(0, r, spacing), np.arange(0, 2 * np.pi, 0.05))
            top = np.stack([rr.ravel() * np.cos(tt.ravel()), rr.ravel() * np.sin(tt.ravel()), np.full(rr.size, h)], 1) + c
            obj = np.concatenate([side, top])
        clouds.append(obj)
        labels.append(np.full(obj.shape[0], k + 1))
    pts = np.concatenate(clouds)
    pts = pts + rng.normal(scale=0.0005, size=pts.shape)
    cam = (pts - cam_pos) @ world2cam.T
    return cam, np.concatenate(labels)


def assert_contacts_supported(grasp, object_points: np.ndarray, max_gap: float = 0.005, angle: float = 0.01, up=None, occluders: np.ndarray | None = None) -> None:
    """Every observed contact is within ``max_gap`` of an observed point (off a rim: moved down
    by less than that); every completed contact (``observed`` False) lies on the unseen side,
    no farther from the observed points than the object is wide: behind an observed point of
    the object (or of ``occluders``, the scene's other points, when given) on its line of sight
    from the camera at the origin, or (moved off a rim, with the table normal ``up`` given)
    straight under an observed point of the object, within ``max_gap`` of its vertical."""
    pos = np.array([c.position for c in grasp.contacts])
    observed = np.array([c.observed for c in grasp.contacts])
    d = np.min(np.linalg.norm(object_points[None, :, :] - pos[:, None, :], axis=2), axis=1)
    if observed.any():
        assert d[observed].max() <= max_gap, d
    size = float(np.linalg.norm(np.ptp(object_points, axis=0)))
    for q in pos[~observed]:
        assert d[~observed].max() <= size
        seen = object_points if occluders is None else np.vstack([object_points, occluders])
        rng = np.linalg.norm(seen, axis=1)
        cos = (seen @ q) / (rng * np.linalg.norm(q))
        on_ray = cos >= np.cos(angle)
        hidden = np.any(rng[on_ray] < np.linalg.norm(q))
        if not hidden and up is not None:
            rel = object_points - q
            rise = rel @ up
            beside = np.linalg.norm(rel - np.outer(rise, up), axis=1)
            hidden = bool(np.any((rise > 0) & (beside <= max_gap)))
        assert hidden, "a completed contact the camera would have seen"


def assert_opposite_sides(contacts: np.ndarray, object_points: np.ndarray, radius: float = 0.015, margin: float = 0.02) -> None:
    """Thumb (row 0) and each finger are on opposite sides of the object along their line.

    The object points within ``radius`` of the segment from the thumb to a finger (extended by
    ``margin`` at both ends: the local cross-section, so that other parts of a non-convex object
    do not count) span an interval along it: the thumb must lie in its near half and the finger
    in its far half.
    """
    for finger in contacts[1:]:
        line = finger - contacts[0]
        line /= np.linalg.norm(line)
        d = object_points - contacts[0]
        along = d @ line
        length = (finger - contacts[0]) @ line
        near_line = (np.linalg.norm(d - np.outer(along, line), axis=1) <= radius) & (along >= -margin) & (along <= length + margin)
        s = along[near_line]
        mid = 0.5 * (s.min() + s.max())
        assert 0.0 < mid, "thumb not on the near side of the object"
        assert (finger - contacts[0]) @ line > mid, "finger not on the far side of the object"


def rendered_view(mesh, elevation_deg, azimuth_deg=30.0, distance=0.7, seed=0):
    """A depth frame (0.5 mm noise at 1 m, growing with the square of the depth) of a mesh standing
    on a table at z = 0, seen from ``distance`` at ``elevation_deg`` above the table."""
    from geograspevo.io import Intrinsics, scene_from_depth
    from geograspevo.synth import render_depth

    intr = Intrinsics(width=640, height=480, fx=570.0, fy=570.0, cx=319.5, cy=239.5)
    eye, table2cam = table_camera(elevation_deg, azimuth_deg, distance)
    table = (np.array([[tx, ty, 0.0] for tx in (-0.4, 0.4) for ty in (-0.4, 0.4)]), np.array([[0, 1, 3], [0, 3, 2]]))
    depth, _, _ = render_depth([((v - eye) @ table2cam.T, t) for v, t in (mesh, table)], intr)
    rng = np.random.default_rng(seed)
    depth = np.where(depth > 0, depth + rng.normal(scale=0.0005, size=depth.shape) * depth**2, 0.0)
    return scene_from_depth(depth, intr)


def cross_view(elevation_deg, azimuth_deg, distance, yaw_deg=30.0):
    """Rendered: the flat cross of benchmarks/shapes.py (two 160 x 35 x 35 mm arms) turned
    ``yaw_deg`` about the table normal; the scene and the camera's (eye, table2cam)."""
    from benchmarks.shapes import EXTRA_SHAPES

    v, t = EXTRA_SHAPES["cross"]()
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    v = v @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return rendered_view((v, t), elevation_deg, azimuth_deg, distance), table_camera(elevation_deg, azimuth_deg, distance)

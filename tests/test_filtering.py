import numpy as np
import pytest

from geograspevo.errors import ConfigError
from geograspevo.filtering import band_pass, mixed_pixel_steps, veil_points
from geograspevo.params import FilterParams, VeilParams


def test_band_pass_keeps_inside_box_inclusive():
    pts = np.array([[0, 0, 1], [0.5, -0.5, 1.5], [0.51, 0, 1], [0, 0, -0.01], [np.nan, 0, 1], [0, 0.2, 1.6]])
    assert band_pass(pts).tolist() == [True, True, False, False, False, False]


def test_band_pass_custom_box():
    pts = np.array([[0, 0, 1.0], [0, 0, 2.0]])
    assert band_pass(pts, FilterParams(z_max=2.5)).tolist() == [True, True]


def test_invalid_box():
    with pytest.raises(ConfigError, match="band-pass z"):
        FilterParams(z_min=1.0, z_max=0.5)


def _grid_scene(depth: np.ndarray, f: float = 500.0):
    """(N, 3) points and flat pixel indices of an (H, W) depth image (0 invalid), principal point at the centre."""
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w]
    valid = depth.ravel() > 0
    z = depth.ravel()[valid]
    x = (u.ravel()[valid] - (w - 1) / 2) * z / f
    y = (v.ravel()[valid] - (h - 1) / 2) * z / f
    return np.stack([x, y, z], 1), np.flatnonzero(valid)


def _step_with_veil(veil_depths):
    """A 30 x 40 image: a wall at 0.8 m on the left (columns < 20), one at 1.2 m on the right
    (from column 20 + len(veil_depths)), and between them columns of mixed pixels at the given depths."""
    depth = np.full((30, 40), 1.2)
    depth[:, :20] = 0.8
    for k, d in enumerate(veil_depths):
        depth[:, 20 + k] = d
    return depth


@pytest.mark.parametrize("veil_depths", [[1.0], [0.9, 1.1], [0.87, 0.95, 1.05]])
def test_veil_points_are_the_mixed_pixels_between_an_edge_and_the_background(veil_depths):
    depth = _step_with_veil(veil_depths)
    points, pixels = _grid_scene(depth)
    veil, links = veil_points(points, pixels, 40, 30)
    column = pixels % 40
    mixed = (column >= 20) & (column < 20 + len(veil_depths))
    assert np.array_equal(veil, mixed)  # both walls' edge pixels stay
    assert links.shape == (veil.sum(), 2)
    # Each veil runs from the near wall (or the veil) to the far wall (or the veil), near end first.
    near, far = points[links[:, 0], 2], points[links[:, 1], 2]
    assert (near < points[veil, 2]).all() and (far > points[veil, 2]).all()
    assert np.isin(links[:, 0], np.flatnonzero(column < 20)).any() and np.isin(links[:, 1], np.flatnonzero(column >= 20 + len(veil_depths))).any()


def test_veil_points_leave_surfaces_seen_obliquely_and_small_steps():
    # Depth growing row by row: the line between neighbouring rows' points makes an angle with
    # the line of sight that sets the surface's incidence. A wide-angle camera (f = 100 px, 6 mm
    # per pixel at 0.6 m) makes the jumps between rows larger than min_jump.
    h, w = 30, 40
    v = np.arange(h, dtype=float)[:, None]
    pixel = 0.6 / 100.0
    for incidence_deg, expect in ((70.0, False), (87.0, True)):
        per_row = pixel / np.tan(np.radians(90.0 - incidence_deg))
        depth = np.ascontiguousarray(np.broadcast_to(0.6 + per_row * (v - h // 2), (h, w)))
        points, pixels = _grid_scene(depth, f=100.0)
        row = pixels // w
        veil = veil_points(points, pixels, w, h)[0]
        assert veil[np.abs(row - h // 2) <= 2].all() == expect and veil[np.abs(row - h // 2) <= 2].any() == expect
    step = _step_with_veil([])
    step[:, 20:] = 0.815  # a 1.5 cm step: less than min_jump
    points, pixels = _grid_scene(step)
    assert not veil_points(points, pixels, 40, 30)[0].any()


def test_veil_points_ignore_invalid_neighbours_and_can_be_disabled():
    depth = _step_with_veil([1.0])
    depth[:, 19] = 0  # the near wall's edge column missing: a mixed pixel with no near neighbour at reach 1
    depth[:, 18] = 0  # ...nor at reach 2
    points, pixels = _grid_scene(depth)
    veil, links = veil_points(points, pixels, 40, 30)
    assert not veil.any() and links.shape == (0, 2)
    points, pixels = _grid_scene(_step_with_veil([1.0]))
    veil, links = veil_points(points, pixels, 40, 30, VeilParams(enabled=False))
    assert not veil.any() and links.shape == (0, 2)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"max_angle_deg": 0}, "max_angle_deg"),
        ({"min_jump": -1.0}, "min_jump"),
        ({"min_gap": 0.03}, "min_gap 0.03 must be below"),
        ({"enabled": "yes"}, "enabled"),
        ({"sensor_share": -0.1}, "sensor_share"),
        ({"sensor_share": float("nan")}, "sensor_share"),
        ({"sensor_min_bridged": 2.5}, "sensor_min_bridged"),
        ({"sensor_min_bridged": -1}, "sensor_min_bridged"),
    ],
)
def test_invalid_veil_params(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        VeilParams(**kwargs)


def test_veil_points_take_points_at_the_origin_for_invalid_pixels():
    """An organised cloud may store its invalid pixels at (0, 0, 0): they are no neighbours (the
    line from the origin to a point is that point's line of sight, and would pass the angle test)."""
    h, w = 30, 40
    v = np.arange(h, dtype=float)[:, None]
    per_row = (0.6 / 100.0) / np.tan(np.radians(18.0))  # a surface at 72 degrees of incidence: no veil
    depth = np.ascontiguousarray(np.broadcast_to(0.6 + per_row * (v - h // 2), (h, w)))
    depth[:, 20] = 0.0
    points, pixels = _grid_scene(depth, f=100.0)
    assert not veil_points(points, pixels, w, h)[0].any()
    column = np.arange(h) * w + 20
    with_origin = np.vstack([points, np.zeros((h, 3))])
    veil, links = veil_points(with_origin, np.r_[pixels, column], w, h)
    assert not veil.any() and links.shape == (0, 2)


@pytest.mark.parametrize(
    "veil_depths, bridged, steps", [([], 0, 30), ([1.0], 30, 60), ([0.9, 1.1], 60, 90), ([0.805, 1.195], 0, 30)]
)
def test_mixed_pixel_steps_count_the_depth_steps_with_a_pixel_in_between(veil_depths, bridged, steps):
    """The 40 cm step between two walls, in each of 30 rows: sharp, it is one step per row. One
    column of mixed pixels at 1.0 m bridges it once per row and makes two steps of 20 cm; two
    columns (0.9, 1.1) bridge it twice per row (0.8 -> 0.9 -> 1.1 and 0.9 -> 1.1 -> 1.2) and make
    three steps. Pixels within ``min_gap`` of a wall are its edge: no bridge, one step."""
    points, pixels = _grid_scene(_step_with_veil(veil_depths))
    assert mixed_pixel_steps(points, pixels, 40, 30) == (bridged, steps)
    # The same step down the columns (the image transposed): each of the 30 columns crosses it once.
    depth = np.ascontiguousarray(_step_with_veil(veil_depths).T)
    points, pixels = _grid_scene(depth)
    assert mixed_pixel_steps(points, pixels, 30, 40) == (bridged, steps)


def test_mixed_pixel_steps_skip_invalid_pixels_and_smooth_surfaces():
    depth = _step_with_veil([1.0])
    depth[::2, 20] = 0.0  # every other row's mixed pixel missing: a gap, no step, no bridge
    points, pixels = _grid_scene(depth)
    assert mixed_pixel_steps(points, pixels, 40, 30) == (15, 30)
    # An organised cloud's invalid pixels at the origin are no pixels either.
    with_origin = np.vstack([points, np.zeros((15, 3))])
    assert mixed_pixel_steps(with_origin, np.r_[pixels, np.arange(0, 30, 2) * 40 + 20], 40, 30) == (15, 30)
    # A plane at 60 degrees of incidence: neither steps nor bridges, however deep.
    v = np.arange(30, dtype=float)[:, None]
    ramp = np.ascontiguousarray(np.broadcast_to(0.6 + 0.01 * v, (30, 40)))
    points, pixels = _grid_scene(ramp, f=100.0)
    assert mixed_pixel_steps(points, pixels, 40, 30) == (0, 0)

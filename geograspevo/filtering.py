"""The first stage: keep the points inside a box of the camera frame (band-pass), and drop a
depth image's mixed pixels (the veil strung between a foreground edge and the background)."""

from __future__ import annotations

import numpy as np

from .params import FilterParams, VeilParams

__all__ = ["band_pass", "mixed_pixel_steps", "veil_points"]

# Image directions (row step, column step) along which a veil is looked for, and the neighbour
# reaches: a veil one to three pixels wide is crossed at reach 2.
_DIRECTIONS = ((0, 1), (1, 0), (1, 1), (1, -1))
_REACHES = (1, 2)
MIXED_STEP_M = 0.03  # a depth step of the sensor test (mixed_pixel_steps), m


def band_pass(points: np.ndarray, params: FilterParams = FilterParams()) -> np.ndarray:
    """Boolean mask of the (N, 3) camera-frame points (m) inside the box of ``params``.

    Bounds are inclusive; non-finite points are outside.
    """
    p = np.asarray(points, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return (
            (p[:, 0] >= params.x_min)
            & (p[:, 0] <= params.x_max)
            & (p[:, 1] >= params.y_min)
            & (p[:, 1] <= params.y_max)
            & (p[:, 2] >= params.z_min)
            & (p[:, 2] <= params.z_max)
        )


def mixed_pixel_steps(
    points: np.ndarray, pixels: np.ndarray, width: int, height: int, params: VeilParams = VeilParams()
) -> tuple[int, int]:
    """How often the depth image's steps have a pixel in between: whether the sensor makes mixed pixels.

    Along the rows and columns, a *step* is two neighbouring valid pixels whose depths differ by
    more than ``MIXED_STEP_M``; a *bridged* step is three consecutive valid pixels whose outer
    depths differ by that much and whose middle depth lies between them, more than
    ``params.min_gap`` from each. Returns ``(bridged, steps)``.

    A time-of-flight or stereo camera returns a depth in between at most edges: on the six UOC
    frames 1,300 to 24,000 bridged steps, 0.31 to 0.69 of bridged + steps. A rendered depth image
    has none but where a surface is seen at grazing incidence (at most 85 in 510 rendered scenes
    of the evaluation sets), and a sensor whose driver drops such pixels almost none (the Kinect
    clouds of OSD: 2 to 27, below 0.03). The pipeline takes a frame with at least
    ``VeilParams.sensor_min_bridged`` (500) bridged steps, ``sensor_share`` (10 %) of all, for
    one whose sensor makes mixed pixels. ``points`` (N, 3) in the camera optical frame (m), ``pixels``
    (N,) their flat indices ``v * width + u``; invalid pixels (none, or ``z <= 0``) break a run.
    """
    points = np.asarray(points, dtype=np.float64)
    pixels = np.asarray(pixels, dtype=np.int64)
    width, height = int(width), int(height)
    seen = points[:, 2] > 0
    depth = np.full(width * height, np.nan)
    depth[pixels[seen]] = points[seen, 2]
    depth = depth.reshape(height, width)
    bridged = steps = 0
    with np.errstate(invalid="ignore"):  # NaN (invalid) compares False: no step, no bridge
        for d in (depth, depth.T):
            a, p, b = d[:, :-2], d[:, 1:-1], d[:, 2:]
            between = (np.minimum(np.abs(p - a), np.abs(b - p)) > params.min_gap) & ((p - a) * (b - p) > 0)
            bridged += int(np.count_nonzero(between & (np.abs(b - a) > MIXED_STEP_M)))
            steps += int(np.count_nonzero(np.abs(d[:, 1:] - d[:, :-1]) > MIXED_STEP_M))
    return bridged, steps


def veil_points(
    points: np.ndarray, pixels: np.ndarray, width: int, height: int, params: VeilParams = VeilParams(), where: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The mixed pixels among (N, 3) points seen from the origin, and what each one joined.

    Parameters
    ----------
    points : (N, 3) float64
        Camera optical frame, metres.
    pixels : (N,) int64
        Flat pixel index ``v * width + u`` of each point (distinct); pixels without a point, or
        with one at ``z <= 0`` (an organised cloud's invalid pixels at the origin), are invalid.
    width, height : int
        The image grid.
    params : VeilParams
    where : (N,) bool, optional
        Only these points may be mixed pixels (all others are still their neighbours): the
        pipeline asks about the points above the table only.

    Returns
    -------
    veil : (N,) bool
        The mixed pixels.
    links : (V, 2) int64
        For each of them (in index order), the two points its veil runs between, the nearer to
        the camera first: the cluster stage rejoins an object's own surfaces that only the veil
        joined (a container's inside seen over its rim, ``cluster.euclidean_clusters``).

    Notes
    -----
    A depth sensor's pixel that covers both an object's edge and the background behind it
    returns a depth in between (time of flight, stereo matching and structured light alike): a
    veil of such points strung along the line of sight joins the object to whatever lies behind
    it within the clustering tolerance. A point ``P`` is one when, for one direction and reach
    ``k``, its neighbours ``A = P(-k)`` and ``B = P(+k)`` are both valid, ``|B - A| > min_jump``,
    the angle between ``B - A`` and the line of sight through ``P`` is below ``max_angle_deg``,
    and ``min(|P - A|, |P - B|) > min_gap``. A true surface meets that angle only when seen at
    more than ``90 - max_angle_deg`` degrees of incidence; a point of the edge itself lies
    within the noise of its neighbour on the edge's side, so it stays.
    """
    points = np.asarray(points, dtype=np.float64)
    pixels = np.asarray(pixels, dtype=np.int64)
    n = points.shape[0]
    widest = np.zeros(n)  # the widest jump found across each point, 0 for none
    ends = np.full((n, 2), -1, dtype=np.int64)
    if not params.enabled or n < 3:
        return widest > 0, ends[:0]
    width, height = int(width), int(height)
    seen = points[:, 2] > 0  # an organised cloud may store its invalid pixels at the origin
    owner = np.full(width * height, -1, dtype=np.int64)  # the point of each valid pixel
    owner[pixels[seen]] = np.flatnonzero(seen)
    owner = owner.reshape(height, width)
    # The depth image in float32 for a first test (on views, no copies); the exact 3-D test in
    # float64 on the few pixels that pass it.
    depth = np.full(width * height, np.nan, dtype=np.float32)
    depth[pixels[seen]] = points[seen, 2]
    depth = depth.reshape(height, width)
    asked = np.zeros(width * height, dtype=bool)
    asked[pixels[seen if where is None else seen & np.asarray(where, dtype=bool)]] = True
    asked = asked.reshape(height, width)
    rows, cols = np.flatnonzero(asked.any(axis=1)), np.flatnonzero(asked.any(axis=0))
    if rows.size == 0:
        return widest > 0, ends[:0]
    length2 = np.einsum("ij,ij->i", points, points)
    cos_max = np.cos(np.radians(params.max_angle_deg))
    sin_max = np.sin(np.radians(params.max_angle_deg))
    # A veil segment has |B_z - A_z| >= |B - A| (cos_max r_z - sin_max) for the rays' smallest
    # z component r_z (with a margin for the float32 depths).
    rz = float(np.sqrt(np.min(points[seen, 2] ** 2 / length2[seen])))
    bound = params.min_jump * max(cos_max * rz - sin_max, 0.0) * (1.0 - 1e-4) - 1e-6
    for dv, du in _DIRECTIONS:
        for k in _REACHES:
            r0, r1 = max(k * abs(dv), int(rows[0])), min(height - k * abs(dv), int(rows[-1]) + 1)
            c0, c1 = max(k * abs(du), int(cols[0])), min(width - k * abs(du), int(cols[-1]) + 1)
            if r1 <= r0 or c1 <= c0:
                continue
            before = depth[r0 - k * dv : r1 - k * dv, c0 - k * du : c1 - k * du]
            after = depth[r0 + k * dv : r1 + k * dv, c0 + k * du : c1 + k * du]
            with np.errstate(invalid="ignore"):
                jump = np.abs(after - before) > bound  # False where either is invalid (NaN)
            jump &= asked[r0:r1, c0:c1]
            v, u = np.nonzero(jump)
            if v.size == 0:
                continue
            v += r0
            u += c0
            idx = owner[v, u]
            a, b = owner[v - k * dv, u - k * du], owner[v + k * dv, u + k * du]
            pa, pb, p = points[a], points[b], points[idx]
            s = pb - pa
            span = np.linalg.norm(s, axis=1)
            along = np.abs(np.einsum("ij,ij->i", s, p)) / np.sqrt(np.maximum(length2[idx], 1e-300))  # along the line of sight
            gap = np.minimum(np.linalg.norm(p - pa, axis=1), np.linalg.norm(p - pb, axis=1))
            # Of the directions and reaches that find a point on a veil, the widest jump names its
            # ends (a narrower one may end on the veil itself).
            found = (span > params.min_jump) & (along > cos_max * span) & (gap > params.min_gap) & (span > widest[idx])
            hit = idx[found]
            widest[hit] = span[found]
            near_first = length2[a[found]] <= length2[b[found]]
            ends[hit, 0] = np.where(near_first, a[found], b[found])
            ends[hit, 1] = np.where(near_first, b[found], a[found])
    veil = widest > 0
    return veil, ends[veil]

import numpy as np

from conftest import cross_view, random_rotation
from geograspevo.features import grasp_frames, object_features
from geograspevo.geometry import voxel_representatives


def _lying_cylinder(rng, axis, r=0.03, length=0.16, spacing=0.002):
    """Upper half of a cylinder lying on z = 0 (table frame), seen from above."""
    theta = np.arange(0.05, np.pi - 0.05, spacing / r)
    s = np.arange(-length / 2, length / 2, spacing)
    t, ss = np.meshgrid(theta, s)
    local = np.stack([ss.ravel(), r * np.cos(t.ravel()), r + r * np.sin(t.ravel())], 1)
    normals = np.stack([np.zeros(t.size), np.cos(t.ravel()), np.sin(t.ravel())], 1)
    c, s_ = axis
    rot = np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1]])
    return local @ rot.T + rng.normal(scale=0.0003, size=local.shape), normals @ rot.T


def test_voxel_representatives_are_input_points(rng):
    pts = rng.uniform(0, 0.1, size=(5000, 3))
    idx, inverse = voxel_representatives(pts, 0.01)
    assert np.unique(inverse).size == idx.size
    assert np.unique(inverse[idx]).size == idx.size  # one representative per voxel


def test_lying_cylinder_axis_normals_curvature(rng):
    ang = np.radians(30)
    pts, true_normals = _lying_cylinder(rng, (np.cos(ang), np.sin(ang)))
    # Put the table frame in front of a camera: camera 0.6 m above, looking down (z forward = -up).
    cam = pts * [1, -1, -1] + [0, 0, 0.6]
    up = np.array([0.0, 0.0, -1.0])
    feats = object_features(cam, up, tip_size_mm=20)
    true_axis = np.array([np.cos(ang), -np.sin(ang), 0.0])
    assert abs(feats.major_axis @ true_axis) > 0.99
    assert not feats.upright
    # normals outwards: agree with the analytic normals (mapped into the camera frame)
    _, nearest = __import__("scipy.spatial", fromlist=["cKDTree"]).cKDTree(cam).query(feats.points)
    analytic = true_normals[nearest] * [1, -1, -1]
    assert np.median((feats.normals * analytic).sum(1)) > 0.97
    frames = grasp_frames(feats)
    primary = frames[0]
    assert abs(primary.closing @ feats.major_axis) < 1e-9 and abs(primary.closing @ true_axis) < 0.02
    assert abs(primary.closing @ up) < 1e-9
    assert abs(primary.width - 0.06) < 0.006  # the diameter
    assert primary.approach @ up < -0.99  # from above


def test_plane_patch_has_low_curvature_and_camera_facing_normals(rng):
    rot = random_rotation(rng)
    xy = rng.uniform(-0.05, 0.05, size=(4000, 2))
    pts = np.c_[xy, np.zeros(len(xy))] @ rot.T + [0, 0, 0.8]
    feats = object_features(pts, None, tip_size_mm=25)
    assert np.all(feats.curvature < 0.01)
    assert np.all((feats.normals * -feats.points).sum(1) > 0)  # towards the camera at the origin


def test_origin_centred_cloud_normals_point_out(rng):
    d = rng.normal(size=(3000, 3))
    sphere = 0.04 * d / np.linalg.norm(d, axis=1, keepdims=True)
    feats = object_features(sphere, None, tip_size_mm=20)
    assert np.mean((feats.normals * (feats.points - feats.centroid)).sum(1) > 0) > 0.98


def _view_from(table_points: np.ndarray, target: np.ndarray, azimuth: float, elevation: float, distance: float = 0.7):
    """Camera-frame coordinates of table-frame points seen from a camera at ``elevation`` above the
    table, ``azimuth`` around it, looking at ``target``; and the table normal in the camera frame."""
    direction = np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])
    eye = target + distance * direction
    z = -direction
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    rot = np.stack([x, y, z])  # rows: camera axes in the table frame
    return (table_points - eye) @ rot.T, rot @ np.array([0.0, 0.0, 1.0])


def _to_table(cam: np.ndarray, target: np.ndarray, azimuth: float, elevation: float, distance: float = 0.7) -> np.ndarray:
    """The inverse of :func:`_view_from`: table-frame coordinates of camera-frame points."""
    direction = np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])
    eye = target + distance * direction
    z = -direction
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    rot = np.stack([x, np.cross(z, x), z])
    return cam @ rot + eye


def _visible_cylinder(rng, elevation_deg: float, r=0.03, length=0.16, spacing=0.0015):
    """A can lying along x on z = 0, seen from the -y side at the given elevation: (camera points, up, R)."""
    cam, up, _, _ = _can_from_above(rng, elevation_deg, r=r, length=length, dropout_cos=0.05, spacing=spacing, noise=0.0003)
    return cam, up, r


def test_hidden_side_is_completed_at_the_equator_behind_the_observed_surface(rng):
    from geograspevo.features import outline_points
    from geograspevo.params import ObjectParams

    cam, up, r = _visible_cylinder(rng, elevation_deg=35.0)
    feats = object_features(cam, up, tip_size_mm=20)
    assert not feats.upright
    primary = grasp_frames(feats)[0]
    # Seen from 35 degrees, the far side shows only its top: the seen width is about r (1 + sin 35).
    observed_only = grasp_frames(feats, ObjectParams(complete_hidden_side=False))[0]
    assert observed_only.width < 1.7 * r
    assert abs(primary.width - 2 * r) < 0.1 * 2 * r  # completed: the diameter
    pts, predicted = outline_points(feats, primary)
    assert predicted.sum() >= 10
    height = pts[predicted] @ up - (cam @ up).min()  # above the can's lowest seen point, about the table
    assert abs(np.median(height) - r) < 0.3 * r  # the far side's widest point, not its top edge
    # every completed point lies behind the observed surface on its line of sight
    ranges = np.linalg.norm(cam, axis=1)
    for q in pts[predicted][::5]:
        cos = cam @ q / (ranges * np.linalg.norm(q))
        on_ray = cos > np.cos(0.01)
        assert on_ray.any() and ranges[on_ray].min() < np.linalg.norm(q)


def test_no_completion_without_a_camera_outside_the_object(rng):
    from geograspevo.features import outline_points

    cam, up, _ = _visible_cylinder(rng, elevation_deg=35.0)
    centred = cam - cam.mean(axis=0)  # already segmented, no viewpoint: nothing to mirror against
    feats = object_features(centred, up, tip_size_mm=20)
    for frame in grasp_frames(feats):
        assert not outline_points(feats, frame)[1].any()
        assert frame.initial_predicted == (False, False)


def test_shadow_check_keeps_only_points_hidden_behind_the_surface():
    from geograspevo.features import _in_shadow

    g = np.arange(-0.05, 0.05, 0.002)
    xx, yy = np.meshgrid(g, g)
    patch = np.c_[xx.ravel(), yy.ravel(), np.full(xx.size, 0.5)]  # a square 10 cm wide, 0.5 m in front of the camera
    feats = object_features(patch, None, tip_size_mm=20)
    candidates = np.array([
        [0.0, 0.0, 0.55],  # behind the patch: hidden
        [0.0, 0.0, 0.45],  # in front of it: it would have been seen
        [0.09, 0.0, 0.55],  # behind, but outside the patch's silhouette: seen against the background
    ])
    np.testing.assert_array_equal(_in_shadow(candidates, feats, 0.005, 0.003), [True, False, False])


def test_box_footprint_gives_the_axis_along_its_sides(rng):
    from geograspevo.features import _resting_axis

    # A 12 x 6 x 4 cm box, yawed 25 degrees, seen from one corner: the top and two sides, unevenly.
    lx, ly, lz, step = 0.12, 0.06, 0.04, 0.002
    gx, gy = np.meshgrid(np.arange(0, lx, step), np.arange(0, ly, step))
    top = np.c_[gx.ravel(), gy.ravel(), np.full(gx.size, lz)]
    sx, sz = np.meshgrid(np.arange(0, lx, step), np.arange(0, lz, step))
    front = np.c_[sx.ravel(), np.zeros(sx.size), sz.ravel()]
    ty, tz = np.meshgrid(np.arange(0, ly, step / 3), np.arange(0, lz, step / 3))  # densely sampled end face
    end = np.c_[np.zeros(ty.size), ty.ravel(), tz.ravel()]
    box = np.vstack([top, front, end]) - [lx / 2, ly / 2, 0]
    yaw = np.radians(25.0)
    rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    box = box @ rot.T + rng.normal(scale=0.0003, size=box.shape)
    axis, upright = _resting_axis(box, np.array([0.0, 0.0, 1.0]))
    assert not upright
    assert abs(axis @ rot[:, 0]) > np.cos(np.radians(2.0))


def test_observed_frame_drops_the_completion(rng):
    from geograspevo.features import observed_frame

    cam, up, r = _visible_cylinder(rng, elevation_deg=35.0)
    feats = object_features(cam, up, tip_size_mm=20)
    primary = grasp_frames(feats)[0]
    assert np.isfinite(primary.outline_mirror).any()
    seen = observed_frame(feats, primary)
    assert seen is not None and seen.name == primary.name
    assert not np.isfinite(seen.outline_mirror).any() and seen.initial_predicted == (False, False)
    assert seen.width < primary.width  # the observed part only: narrower than the completed diameter
    centred = object_features(cam - cam.mean(axis=0), up, tip_size_mm=20)
    assert observed_frame(centred, grasp_frames(centred)[0]) is None  # nothing completed, nothing to drop


def test_normal_support_is_thinned_to_the_radius(rng):
    from geograspevo.features import NORMAL_SUPPORT_PER_RADIUS, _normal_support, _normals

    # A 10 cm square of a tilted plane sampled every 0.5 mm (40,000 points), radius 2 cm: one
    # support point per 1.67 mm cube, so about 60 x 60, and the normals stay exact.
    g = np.arange(0.0, 0.1, 0.0005)
    x, y = np.meshgrid(g, g)
    n = np.array([0.2, -0.3, 1.0]) / np.linalg.norm([0.2, -0.3, 1.0])
    e1 = np.cross(n, [1.0, 0.0, 0.0]); e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    cloud = np.outer(x.ravel(), e1) + np.outer(y.ravel(), e2) + [0.0, 0.0, 0.8]
    radius = 0.02
    support = _normal_support(cloud, radius)
    cells = (0.1 / (radius / NORMAL_SUPPORT_PER_RADIUS)) ** 2
    assert 0.5 * cells <= support.shape[0] <= 2.0 * cells < cloud.shape[0] / 5
    assert np.isin(support.view([("", support.dtype)] * 3), cloud.view([("", cloud.dtype)] * 3)).all()  # observed points
    centres = cloud[rng.choice(cloud.shape[0], 50, replace=False)]
    normals, curvature = _normals(centres, support, radius, cloud.mean(axis=0))
    assert np.all(np.abs(normals @ n) > np.cos(np.radians(0.5)))
    assert np.all(curvature < 1e-6)


def _table_to_camera(table: np.ndarray, height: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Camera-frame points and table normal for a camera 0.5 m away on the -y side, 45 degrees up."""
    eye = np.array([0.0, -0.35, 0.35 + height / 2])
    forward = -eye / np.linalg.norm(eye)
    right = np.array([1.0, 0.0, 0.0])
    rot = np.stack([right, np.cross(forward, right), forward])
    return (table - eye) @ rot.T, rot @ np.array([0.0, 0.0, 1.0]), rot, eye


def test_initial_points_of_a_standing_can_keep_its_width(rng):
    # The front half of a 6 cm can, 10 cm high, and its top: both silhouettes share every
    # height, and levelling must not pull the initial points inside the extremes.
    r, h, step = 0.03, 0.1, 0.0015
    t, z = np.meshgrid(np.arange(np.pi, 2 * np.pi, step / r), np.arange(0.0, h, step))
    side = np.stack([r * np.cos(t.ravel()), r * np.sin(t.ravel()), z.ravel()], 1)
    x, y = np.meshgrid(np.arange(-r, r, step), np.arange(-r, r, step))
    keep = x.ravel() ** 2 + y.ravel() ** 2 <= r * r
    top = np.stack([x.ravel()[keep], y.ravel()[keep], np.full(keep.sum(), h)], 1)
    table = np.r_[side, top] + rng.normal(scale=0.0003, size=(side.shape[0] + top.shape[0], 3))
    cam, up, _, _ = _table_to_camera(table, h)
    primary = grasp_frames(object_features(cam, up, tip_size_mm=25))[0]
    assert abs(primary.width - 2 * r) < 0.0015


def _near_face_and_top(w: float, length: float, h: float, step: float = 0.0015) -> np.ndarray:
    """Table-frame points of a w x length x h box on z = 0 (its length along x) that a camera on
    the -y side sees: the near face (y = -w / 2) at every height and the top."""
    x, z = np.meshgrid(np.arange(-length / 2, length / 2, step), np.arange(0.0, h, step))
    near = np.stack([x.ravel(), np.full(x.size, -w / 2), z.ravel()], 1)
    x, y = np.meshgrid(np.arange(-length / 2, length / 2, step), np.arange(-w / 2, w / 2, step))
    top = np.stack([x.ravel(), y.ravel(), np.full(x.size, h)], 1)
    return np.r_[near, top]


def test_initial_points_of_a_box_seen_from_one_side_are_level(rng):
    # A 3.5 x 11 x 9 cm box standing on its long edge, seen from the -y side and above: the near
    # face (y = -1.75 cm) at every height and the top face, but not the far face. The far extreme
    # of the slice is the top face's far edge; the near one, any point of the near face.
    w, length, h = 0.035, 0.11, 0.09
    box = _near_face_and_top(w, length, h)
    table = box + rng.normal(scale=0.0003, size=box.shape)
    cam, up, rot, eye = _table_to_camera(table, h)
    feats = object_features(cam, up, tip_size_mm=25)
    primary = grasp_frames(feats)[0]
    assert abs(primary.width - w) < 0.004  # across the thickness
    heights = (primary.initial @ rot + eye)[:, 2]  # back in the table frame
    # Both initial points at one height, so that the closing line runs along the table (before
    # levelling, the near one could lie anywhere down the face and the line fall steeply), and
    # half-way up the faces: the far face, unseen below its top edge, is completed by mirroring
    # the near one (before that, both points sat at the top edge, where a fingertip catches it).
    assert abs(heights[0] - heights[1]) < 0.004
    assert abs(heights.mean() - h / 2) < 0.012
    far = int(np.argmax(primary.initial @ (rot @ np.array([0.0, 1.0, 0.0]))))  # the +y side
    assert primary.initial_predicted[far] and not primary.initial_predicted[1 - far]


def test_a_lidded_box_is_grasped_below_its_lip(rng):
    # A 5.2 cm deep box with a 3 mm lip round its top 6 mm (a potted-meat can), lying so that the
    # camera sees its near face and top; the far face only at the lip. The extremes of the slice
    # are on the lip; the initial points must come off it, to the middle of the faces.
    w, length, h, lip, lip_h, step = 0.052, 0.10, 0.08, 0.003, 0.006, 0.0015
    x, z = np.meshgrid(np.arange(-length / 2, length / 2, step), np.arange(0.0, h, step))
    y = np.where(z.ravel() > h - lip_h, -w / 2 - lip, -w / 2)
    near = np.stack([x.ravel(), y, z.ravel()], 1)
    x, y = np.meshgrid(np.arange(-length / 2, length / 2, step), np.arange(-w / 2 - lip, w / 2 + lip, step))
    top = np.stack([x.ravel(), y.ravel(), np.full(x.size, h)], 1)
    x, z = np.meshgrid(np.arange(-length / 2, length / 2, step), np.arange(h - lip_h, h, step))
    far_lip = np.stack([x.ravel(), np.full(x.size, w / 2 + lip), z.ravel()], 1)  # seen over the top
    table = np.r_[near, top, far_lip]
    table = table + rng.normal(scale=0.0005, size=table.shape)
    cam, up, rot, eye = _table_to_camera(table, h)
    primary = grasp_frames(object_features(cam, up, tip_size_mm=20))[0]
    heights = (primary.initial @ rot + eye)[:, 2]
    assert abs(heights[0] - heights[1]) < 0.004
    assert heights.max() < h - lip_h - 0.01  # off the lip by more than a tip radius
    assert abs(primary.width - w) < 0.004


def test_section_diameter_of_a_seen_arc_is_the_whole_circle(rng):
    """A lying can of 9 cm seen from one side: its slice shows about 140 degrees of the circle."""
    from geograspevo.features import GraspFrame, ObjectFeatures, section_diameter

    t = np.radians(rng.uniform(-60.0, 80.0, 600))
    x = rng.uniform(-0.05, 0.05, 600)
    cloud = np.c_[x, 0.045 * np.cos(t), 0.045 + 0.045 * np.sin(t)] + rng.normal(scale=0.0007, size=(600, 3))
    axis, closing = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])

    def diameter(points):
        feats = ObjectFeatures(cloud=points, points=points, normals=points, curvature=np.zeros(len(points)), centroid=points.mean(0),
                               major_axis=axis, up=np.array([0, 0, 1.0]), view="side", upright=False, leaf=0.005, tree=None)
        frame = GraspFrame(axis=axis, closing=closing, approach=np.array([0, 0, -1.0]), slice_mask=np.abs(points[:, 0]) <= 0.01,
                           initial=points[:2], initial_voxel=np.zeros(2, dtype=np.int64), width=0.0, name="primary")
        return section_diameter(feats, frame)

    assert abs(diameter(cloud) - 0.09) < 0.003
    # a box's section (two faces and a corner) is not round
    s = rng.uniform(0.0, 0.06, 600)
    box = np.where((np.arange(600) % 2 == 0)[:, None], np.c_[x, s, np.zeros(600)], np.c_[x, np.zeros(600), s])
    assert diameter(box + rng.normal(scale=0.0005, size=box.shape)) is None
    # nor is a short arc (a bump on a face)
    arc = cloud[np.abs(np.degrees(t) - 10.0) < 20.0]
    assert diameter(arc) is None


def test_straight_round_tells_a_can_from_a_bent_tube(rng):
    """Seen along its axis a lying can's visible side and end cap lie on (and inside) one
    circle; a banana-like tube bent along an arc does not."""
    from geograspevo.features import _straight_round

    t = np.radians(rng.uniform(-40.0, 200.0, 3000))
    s = rng.uniform(-0.05, 0.05, 3000)
    side = np.c_[s, 0.033 * np.cos(t), 0.033 * np.sin(t)]
    rho, phi = 0.033 * np.sqrt(rng.uniform(0, 1, 400)), rng.uniform(0, 2 * np.pi, 400)
    cap = np.c_[np.full(400, 0.05), rho * np.cos(phi), rho * np.sin(phi)]
    noise = lambda p: p + rng.normal(scale=0.001, size=p.shape)  # noqa: E731
    x = np.array([1.0, 0.0, 0.0])
    assert _straight_round(noise(np.vstack([side, cap])), x)
    bend = np.radians(s / 0.05 * 35.0)  # a banana: its centreline an arc of 70 degrees, radius 0.16 m
    centre = np.c_[0.16 * np.sin(bend), 0.16 * (1 - np.cos(bend)), np.zeros_like(bend)]
    banana = centre + np.c_[np.zeros_like(s), 0.018 * np.cos(t), 0.018 * np.sin(t)]
    assert not _straight_round(noise(banana), x)


def test_a_lying_can_seen_from_one_end_keeps_its_axis():
    """Rendered: a 6.6 cm can lying along x, seen from 45 degrees azimuth and 25 degrees up. Its
    cap turns the footprint from a rectangle (the hull fills under 90 % of it) and the PCA axis
    14 degrees across the can; the footprint's long side, taken because the can seen along it is
    round, is within 2 degrees."""
    from test_cluster import _box, _lying_can, _view

    from geograspevo import detect

    v, t = _lying_can(0.033, 0.10)
    points, truth, _ = _view([_box(-0.5, 0.5, -0.5, 0.5, -0.02, 0.0), (v, t)], np.random.default_rng(0), azimuth_deg=45, elevation_deg=25, distance=0.6)
    e, a = np.radians(25.0), np.radians(45.0)
    z = -np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    axis = np.stack([x, np.cross(z, x), z]) @ [1.0, 0.0, 0.0]  # the can's axis in the camera frame (as _view builds it)
    result = detect(points, "robotiq-2f-85", seed=0)
    (can,) = [o for o in result.objects if np.mean(truth[o.indices] == 1) > 0.9]
    assert np.degrees(np.arccos(min(1.0, abs(float(np.asarray(can.major_axis) @ axis))))) < 2.0


def test_a_skirt_of_mixed_pixels_at_the_foot_does_not_lay_a_figurine_down(rng):
    # a 10 cm tall, 3 cm wide figure; at its foot (the lowest 1.2 cm) mixed pixels trail 12 cm
    # along one horizontal direction, as they do behind a small object along the lines of sight
    from geograspevo.features import _resting_axis

    up = np.array([0.0, 0.0, 1.0])
    t = rng.uniform(0, 2 * np.pi, 3000)
    z = rng.uniform(0.01, 0.11, 3000)
    body = np.c_[0.015 * np.cos(t), 0.015 * np.sin(t), z]
    skirt = np.c_[rng.uniform(0.0, 0.12, 400), rng.normal(0, 0.003, 400), rng.uniform(0.01, 0.022, 400)]
    axis, upright = _resting_axis(np.vstack([body, skirt]), up)
    assert upright and axis @ up == 1.0
    # a genuinely lying object as low as the skirt band stays lying
    flat = np.c_[rng.uniform(0, 0.12, 2000), rng.uniform(0, 0.03, 2000), rng.uniform(0.01, 0.02, 2000)]
    assert not _resting_axis(flat, up)[1]
    # and a lying can (6 cm across, 10 cm long) stays lying
    t = rng.uniform(0, np.pi, 3000)
    can = np.c_[rng.uniform(0, 0.10, 3000), 0.03 * np.cos(t), 0.04 + 0.03 * np.sin(t) - 0.03]
    assert not _resting_axis(can, up)[1]


def test_a_knob_on_a_low_tray_does_not_stand_it_up(rng):
    from geograspevo.features import _resting_axis

    up = np.array([0.0, 0.0, 1.0])
    tray = np.c_[rng.uniform(0, 0.20, 3000), rng.uniform(0, 0.10, 3000), rng.uniform(0.01, 0.02, 3000)]
    t = rng.uniform(0, 2 * np.pi, 300)
    knob = np.c_[0.1 + 0.015 * np.cos(t), 0.05 + 0.015 * np.sin(t), rng.uniform(0.02, 0.06, 300)]  # 5 cm up, 3 cm wide
    assert not _resting_axis(np.vstack([tray, knob]), up)[1]


def _standing_box_seen_over_its_end(rng, elevation_deg=40.0, yaw_deg=0.0):
    """A 16 x 7 x 21 cm box standing on its small face, its long side along x (turned by
    ``yaw_deg``), seen from the -x end at ``elevation_deg``: the end face and the top only.
    Returns camera points, the table normal, the camera rotation and eye (table frame)."""
    length, w, h, step = 0.16, 0.07, 0.21, 0.0015
    y, z = np.meshgrid(np.arange(-w / 2, w / 2, step), np.arange(0.0, h, step))
    end = np.stack([np.full(y.size, -length / 2), y.ravel(), z.ravel()], 1)
    x, y = np.meshgrid(np.arange(-length / 2, length / 2, step), np.arange(-w / 2, w / 2, step))
    top = np.stack([x.ravel(), y.ravel(), np.full(x.size, h)], 1)
    table = np.r_[end, top]
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    table = table @ yaw.T + rng.normal(scale=0.0005, size=table.shape)
    elev, azim = np.radians(elevation_deg), np.pi + np.radians(yaw_deg)
    direction = np.array([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])
    target = np.array([0.0, 0.0, h / 2])
    eye = target + 0.7 * direction
    cam, up = _view_from(table, target, azim, elev)
    zc = -direction
    xc = np.cross(zc, [0.0, 0.0, 1.0])
    xc /= np.linalg.norm(xc)
    rot = np.stack([xc, np.cross(zc, xc), zc])
    return cam, up, rot, eye, yaw


def test_a_standing_box_seen_over_its_end_is_grasped_across_its_middle(rng):
    # The slice at mid-height holds only the end face, whose vertical edges are the extremes
    # across the box: without the wall completion every grasp pinched the box's end, 7 cm from
    # its centre of mass. The top shows the whole footprint; its long edges, copied down the
    # unseen walls, give the initial points at the middle of the walls.
    from geograspevo.features import outline_points
    from geograspevo.params import ObjectParams

    for yaw in (0.0, 25.0):
        cam, up, rot, eye, turn = _standing_box_seen_over_its_end(rng, yaw_deg=yaw)
        feats = object_features(cam, up, tip_size_mm=20)
        assert feats.upright
        primary = grasp_frames(feats)[0]
        across = turn @ np.array([0.0, 1.0, 0.0])
        along = turn @ np.array([1.0, 0.0, 0.0])
        assert abs((rot.T @ primary.closing) @ across) > 0.99  # across the 7 cm thickness
        assert abs(primary.width - 0.07) < 0.006
        initial = primary.initial @ rot + eye  # table frame
        assert np.all(np.abs(initial @ along) < 0.025), initial @ along  # the middle, not the end at -8 cm
        assert np.all(np.abs(initial[:, 2] - 0.105) < 0.015)
        assert primary.initial_predicted == (True, True)
        pts, predicted = outline_points(feats, primary)
        walls = primary.outline_drop > 0
        assert walls.any() and np.all(predicted[walls])
        low = (pts[walls] @ rot + eye)[:, 2]
        assert low.min() < 0.03  # copied down to the foot of the walls
        for side in (0, 1):  # both long walls, from end to end
            reach = (pts[walls & (primary.outline_side == side)] @ rot + eye) @ along
            assert reach.min() < -0.05 and reach.max() > 0.05
        # Without completion the grasp stays at the end
        seen = grasp_frames(feats, ObjectParams(complete_hidden_side=False))[0]
        assert np.all((seen.initial @ rot + eye) @ along < -0.06)
        assert not (seen.outline_drop > 0).any()


def test_wall_copies_agree_with_what_a_widening_object_shows(rng):
    # A frustum 9 cm across at its top and 5 cm at its foot (a vase, a bowl's outside), 10 cm
    # high, seen from above: a copy of its top outline goes only where the seen extreme along
    # the closing line agrees with its source's, so the few made lie within twice the outline
    # depth of the view along that line, and within the slope times their drop of the wall.
    r_top, r_foot, h, step = 0.045, 0.025, 0.10, 0.0015
    t, z = np.meshgrid(np.arange(0.0, 2 * np.pi, step / r_foot), np.arange(0.0, h, step))
    r = r_foot + (r_top - r_foot) * z.ravel() / h
    side = np.stack([r * np.cos(t.ravel()), r * np.sin(t.ravel()), z.ravel()], 1)
    x, y = np.meshgrid(np.arange(-r_top, r_top, step), np.arange(-r_top, r_top, step))
    keep = x.ravel() ** 2 + y.ravel() ** 2 <= r_top**2
    top = np.stack([x.ravel()[keep], y.ravel()[keep], np.full(keep.sum(), h)], 1)
    elev = np.radians(45.0)
    eye_dir = np.array([0.0, -np.cos(elev), np.sin(elev)])
    normal = np.stack([np.cos(t.ravel()), np.sin(t.ravel()), np.full(t.size, -(r_top - r_foot) / h)], 1)
    seen = (normal @ eye_dir) > 0.05
    table = np.r_[side[seen], top] + rng.normal(scale=0.0005, size=(int(seen.sum()) + top.shape[0], 3))
    cam, up = _view_from(table, np.array([0.0, 0.0, h / 2]), -np.pi / 2, elev)
    feats = object_features(cam, up, tip_size_mm=20)
    assert feats.upright
    from geograspevo.features import outline_points

    target = np.array([0.0, 0.0, h / 2])
    copies = 0
    for frame in grasp_frames(feats):
        walls = frame.outline_drop > 0
        assert not walls[frame.outline_side < 0].any()
        pts = outline_points(feats, frame)[0]
        for side, sign in ((0, -1.0), (1, 1.0)):
            mine = walls & (frame.outline_side == side)
            copies += int(mine.sum())
            for q in pts[mine]:
                level = np.abs((cam - q) @ up) <= 0.0025  # the seen points at the copy's height
                seen = (sign * ((cam[level] - feats.centroid) @ frame.closing)).max()
                # within depth of its source slab's extreme, which lies within depth of this one's
                assert abs(sign * ((q - feats.centroid) @ frame.closing) - seen) < 2 * 0.003 + 0.001
        if walls.any():
            t = _to_table(pts[walls], target, -np.pi / 2, elev)
            outside = np.linalg.norm(t[:, :2], axis=1) - (r_foot + (r_top - r_foot) * t[:, 2] / h)
            assert np.all(np.abs(outside) < 0.2 * (h - t[:, 2]) + 0.002)
    assert copies < 20  # a box's walls take hundreds


def _can_from_above(rng, elevation_deg: float, r=0.033, length=0.1, dropout_cos=0.5, spacing=0.0015, noise=0.0005):
    """A can lying along x on z = 0, seen from the -y side at ``elevation_deg``; rays meeting its
    wall at more than ``acos(dropout_cos)`` incidence return nothing (the sensor's grazing
    dropout), with Gaussian noise of ``noise`` m. Returns camera points, the table normal and
    the camera rotation and eye."""
    theta = np.arange(0.0, 2 * np.pi, spacing / r)
    s = np.arange(-length / 2, length / 2, spacing)
    t, ss = np.meshgrid(theta, s)
    pts = np.stack([ss.ravel(), r * np.cos(t.ravel()), r + r * np.sin(t.ravel())], 1)
    normals = np.stack([np.zeros(t.size), np.cos(t.ravel()), np.sin(t.ravel())], 1)
    elev, azim = np.radians(elevation_deg), np.radians(-90.0)
    target = np.array([0.0, 0.0, r])
    direction = np.array([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])
    eye = target + 0.7 * direction
    sight = eye - pts
    seen = (sight * normals).sum(1) > dropout_cos * np.linalg.norm(sight, axis=1)
    cam, up = _view_from(pts[seen], target, azim, elev)
    z = -direction
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    rot = np.stack([x, np.cross(z, x), z])
    return cam + rng.normal(scale=noise, size=cam.shape), up, rot, eye


def test_a_lying_can_seen_from_above_is_closed_on_its_widest_line(rng):
    # From 80 degrees up, with the grazing rays dropped, both sides of the can are seen only
    # above its widest line: the slice's extremes lie 10 to 20 mm above the axis, where the
    # wall faces up and a squeeze presses the can down out of the hand. The circle through the
    # slice gives the widest line; both initial points move onto it.
    from geograspevo.features import outline_points
    from geograspevo.params import ObjectParams

    r = 0.033
    cam, up, rot, eye = _can_from_above(rng, 80.0, r=r)
    feats = object_features(cam, up, tip_size_mm=20)
    assert not feats.upright
    seen = grasp_frames(feats, ObjectParams(complete_hidden_side=False))[0]
    assert np.all((seen.initial @ rot + eye)[:, 2] > r + 0.008)  # observed extremes: well above the axis
    primary = grasp_frames(feats)[0]
    heights = (primary.initial @ rot + eye)[:, 2]
    assert np.all(np.abs(heights - r) < 0.003), heights
    assert abs(primary.width - 2 * r) < 0.004
    assert primary.initial_predicted == (True, True)
    pts, predicted = outline_points(feats, primary)
    eq = np.isfinite(primary.outline_equator)
    assert eq.sum() >= 20 and np.all(predicted[eq])
    table = pts[eq] @ rot + eye
    assert np.all(np.abs(table[:, 2] - r) < 0.003)
    assert np.all(np.abs(np.abs(table[:, 1]) - r) < 0.004)  # on the wall, either side
    # From 45 degrees the near side shows its widest line: that side gets no point
    cam, up, rot, eye = _can_from_above(rng, 45.0, r=r)
    feats = object_features(cam, up, tip_size_mm=20)
    frame = grasp_frames(feats)[0]
    eq = np.isfinite(frame.outline_equator)
    near = int(np.argmin(frame.initial @ (rot @ np.array([0.0, 1.0, 0.0]))))  # the -y side, facing the camera
    assert not (eq & (frame.outline_side == near)).any()


def test_a_lying_box_gets_no_widest_line(rng):
    # A box's section is not a circle: no widest-line points, whatever it looks like from above.
    w, length, h, step = 0.06, 0.14, 0.05, 0.0015
    x, y = np.meshgrid(np.arange(-length / 2, length / 2, step), np.arange(-w / 2, w / 2, step))
    top = np.stack([x.ravel(), y.ravel(), np.full(x.size, h)], 1)
    x, z = np.meshgrid(np.arange(-length / 2, length / 2, step), np.arange(0.0, h, step))
    near = np.stack([x.ravel(), np.full(x.size, -w / 2), z.ravel()], 1)
    table = np.r_[top, near] + rng.normal(scale=0.0005, size=(top.shape[0] + near.shape[0], 3))
    cam, up = _view_from(table, np.array([0.0, 0.0, h / 2]), np.radians(-90.0), np.radians(70.0))
    feats = object_features(cam, up, tip_size_mm=20)
    assert not feats.upright
    for frame in grasp_frames(feats):
        assert not np.isfinite(frame.outline_equator).any()


def test_a_lying_bottle_gets_no_widest_line_at_its_neck(rng):
    # A 6.6 cm body, 14 cm long, and a 3 cm neck, 3 cm long, seen from 75 degrees up: the
    # body's slabs get points on its widest line, the neck's none (the circle is the body's).
    r, neck_r, length, neck, spacing = 0.033, 0.015, 0.14, 0.03, 0.0015
    parts = []
    for radius, x0, x1 in ((r, -length / 2, length / 2), (neck_r, length / 2, length / 2 + neck)):
        theta = np.arange(0.0, 2 * np.pi, spacing / radius)
        t, ss = np.meshgrid(theta, np.arange(x0, x1, spacing))
        pts = np.stack([ss.ravel(), radius * np.cos(t.ravel()), r + radius * np.sin(t.ravel())], 1)
        nrm = np.stack([np.zeros(t.size), np.cos(t.ravel()), np.sin(t.ravel())], 1)
        parts.append((pts, nrm))
    pts, normals = np.vstack([p for p, _ in parts]), np.vstack([n for _, n in parts])
    elev, azim = np.radians(75.0), np.radians(-90.0)
    target = np.array([0.0, 0.0, r])
    direction = np.array([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])
    sight = target + 0.7 * direction - pts
    seen = (sight * normals).sum(1) > 0.35 * np.linalg.norm(sight, axis=1)
    cam, up = _view_from(pts[seen], target, azim, elev)
    cam = cam + rng.normal(scale=0.0005, size=cam.shape)
    feats = object_features(cam, up, tip_size_mm=20)
    from geograspevo.features import outline_points

    frame = grasp_frames(feats)[0]
    eq = np.isfinite(frame.outline_equator)
    assert eq.sum() >= 20
    table = _to_table(outline_points(feats, frame)[0][eq], target, azim, elev)
    assert table[:, 0].max() < length / 2 + 0.005  # none beyond the body


def test_initial_points_of_a_standing_box_seen_from_one_side_face_each_other(rng):
    # A 3.5 x 7 x 11 cm box standing upright, seen from the -y side and above: the near face and
    # the top, not the far face. The far initial point is a completed one, and a flat far face
    # offers it anywhere along its width: it must lie straight across from the near one, or a
    # jaw closing between them crosses the box obliquely (before: up to 6 cm apart along the box,
    # 2 cm at the median).
    w, length, h = 0.035, 0.07, 0.11
    box = _near_face_and_top(w, length, h)
    for _ in range(4):
        for yaw in (0.0, 15.0, -15.0):
            c, s = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
            turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            table = box @ turn.T + rng.normal(scale=0.0003, size=box.shape)
            cam, up, rot, eye = _table_to_camera(table, h)
            feats = object_features(cam, up, tip_size_mm=22)
            assert feats.upright
            primary = grasp_frames(feats)[0]
            assert any(primary.initial_predicted)
            assert abs(primary.width - w) < 0.004
            along = (primary.initial @ rot + eye) @ (turn @ np.array([1.0, 0.0, 0.0]))
            assert abs(along[1] - along[0]) < 0.005, along


def test_footprint_narrowest_is_across_a_triangle_s_longest_edge(rng):
    """A triangular prism: its footprint is narrowest across its longest edge (the smallest
    altitude, 2 area / longest edge), whatever the rectangle around it."""
    from geograspevo.features import _footprint_narrowest

    corners = np.array([[0.0, 0.0], [0.1, 0.0], [0.03, 0.05]])
    w = rng.dirichlet(np.ones(3), size=3000)
    base = w @ corners
    points = np.c_[base, rng.uniform(0.0, 0.02, size=len(base))]
    yaw = np.radians(35.0)
    rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1.0]])
    direction = _footprint_narrowest(points @ rot.T, np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(abs(direction @ (rot @ [0.0, 1.0, 0.0])), 1.0, atol=1e-3)
    assert _footprint_narrowest(np.zeros((5, 3)), np.array([0.0, 0.0, 1.0])) is None  # no hull


def test_the_footprint_s_narrowest_width_is_the_last_hypothesis_when_no_other_is_near_it(rng):
    """A lying triangular prism (12 x 6 cm footprint, 60 mm across its longest edge against 67
    and 107 mm across the others): its frames close across and along its PCA axis, which lies
    some 14 degrees off that edge; the calipers' narrowest direction (across it) is appended
    last. Without it no closing is within 10 degrees of it."""
    from geograspevo.features import NARROWEST_NEW_DEG, _closings, _footprint_narrowest

    corners = np.array([[0.0, 0.0], [0.12, 0.0], [0.03, 0.06]])
    w = rng.dirichlet(np.ones(3), size=4000)
    points = np.c_[w @ corners, rng.uniform(0.0, 0.03, size=4000)]
    cam = np.array([0.05, 0.02, 0.8])
    cloud = cam + points * [1, -1, -1]  # seen from above: the camera at the origin, up = -z
    features = object_features(cloud, np.array([0.0, 0.0, -1.0]), 25.0)
    closings = list(_closings(features))
    narrowest = _footprint_narrowest(features.cloud, features.up)
    assert not features.upright and len(closings) == 3
    assert all(abs(c @ narrowest) < np.cos(np.radians(NARROWEST_NEW_DEG)) for _, c in closings[:-1])
    np.testing.assert_allclose(closings[-1][1], narrowest)
    np.testing.assert_allclose(closings[-1][0] @ narrowest, 0.0, atol=1e-12)  # the axis lies across it
    np.testing.assert_allclose(closings[-1][0] @ features.up, 0.0, atol=1e-12)  # in the table plane


def _lying_body_normals(rng, axis_deg: float, n: int = 1500) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals of a lying cylinder's side seen from above (from 80 degrees on one side of
    the top to 60 on the other, table frame), and its axis in the table plane."""
    a = np.radians(axis_deg)
    axis = np.array([np.cos(a), np.sin(a), 0.0])
    across = np.cross([0.0, 0.0, 1.0], axis)
    t = np.radians(rng.uniform(-80.0, 60.0, n))
    normals = np.outer(np.cos(t), [0.0, 0.0, 1.0]) + np.outer(np.sin(t), across)
    return normals + rng.normal(scale=0.03, size=normals.shape), axis


def test_round_body_axis_is_voted_by_a_lying_cylinder_s_normals_despite_a_handle_and_a_cap(rng):
    from geograspevo.features import _round_body_axis
    from geograspevo.geometry import unit

    up = np.array([0.0, 0.0, 1.0])
    for axis_deg in (0.0, 37.0, 128.0):
        side, axis = _lying_body_normals(rng, axis_deg)
        cap = np.tile(axis, (500, 1)) + rng.normal(scale=0.03, size=(500, 3))  # a seen end, a third of the points
        handle = rng.normal(size=(300, 3))  # a handle's normals point every way
        normals = unit(np.vstack([side, cap, handle]))
        found = _round_body_axis(normals[rng.permutation(normals.shape[0])], up)
        assert found is not None and abs(float(found @ axis)) > np.cos(np.radians(1.5))


def test_round_body_axis_is_none_for_boxes_standing_bodies_and_scattered_normals(rng):
    from geograspevo.features import _round_body_axis
    from geograspevo.geometry import unit

    up = np.array([0.0, 0.0, 1.0])
    jitter = lambda n: n + rng.normal(scale=0.03, size=n.shape)  # noqa: E731
    box = np.vstack([np.tile([0.0, 0.0, 1.0], (800, 1)), np.tile([1.0, 0.0, 0.0], (500, 1)), np.tile([0.0, -1.0, 0.0], (400, 1))])
    assert _round_body_axis(unit(jitter(box)), up) is None  # a lying box: the top, two sides
    t = rng.uniform(0.0, np.pi, 1500)
    standing = np.vstack([np.c_[np.cos(t), np.sin(t), np.zeros_like(t)], np.tile([0.0, 0.0, 1.0], (600, 1))])
    assert _round_body_axis(unit(jitter(standing)), up) is None  # a standing can: its side and top
    assert _round_body_axis(unit(rng.normal(size=(2000, 3))), up) is None
    assert _round_body_axis(unit(jitter(box[:5])), up) is None  # too few


def test_straight_round_refits_past_a_handle(rng):
    """A can's side seen along its axis with a handle's points up to 28 mm beside it (three
    eighths of the points): one least-squares circle is pulled off the body; refitted, it is round."""
    from geograspevo.features import _straight_round

    t = np.radians(rng.uniform(-30.0, 210.0, 2000))
    side = np.c_[rng.uniform(-0.045, 0.045, 2000), 0.042 * np.cos(t), 0.042 * np.sin(t)]
    u = rng.uniform(-np.pi / 2, np.pi / 2, 1200)
    handle = np.c_[0.028 * np.sin(u), 0.042 + 0.028 * np.cos(u), rng.normal(scale=0.004, size=1200)]
    points = np.vstack([side, handle]) + rng.normal(scale=0.0007, size=(3200, 3))
    x = np.array([1.0, 0.0, 0.0])
    assert not _straight_round(points, x)
    assert _straight_round(points, x, refits=2)


def _table_to_view(elevation: float, azimuth: float) -> np.ndarray:
    """The rotation (3, 3) from the table frame into the camera frame of test_cluster._view."""
    e, a = np.radians(elevation), np.radians(azimuth)
    z = -np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


def test_a_lying_mug_s_axis_is_its_body_s_whatever_its_handle_does():
    """Rendered: the mug of benchmarks/shapes.py lying along y with its handle out sideways and
    dipping 33 degrees (its stable pose on body and handle), 102 mm across against 95 mm long.
    The footprint's rectangle and the PCA axis run 25 to 80 degrees off the body in these views;
    the axis voted for by the side's normals (features._round_body_axis) is within 3 degrees."""
    from test_cluster import _box, _view

    from benchmarks.shapes import mug
    from geograspevo import detect

    v, t = mug()
    lay = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # the cup's axis (z) along -y, its handle along x
    roll = np.radians(-33.0)
    dip = np.array([[np.cos(roll), 0.0, -np.sin(roll)], [0.0, 1.0, 0.0], [np.sin(roll), 0.0, np.cos(roll)]])
    lying = v @ (dip @ lay).T
    lying -= [0.0, lying[:, 1].mean(), lying[:, 2].min()]
    body = dip @ lay @ [0.0, 0.0, 1.0]
    for elevation, azimuth in ((35, 45), (50, 270), (50, 315), (50, 0), (35, 180)):
        points, truth, _ = _view([_box(-0.5, 0.5, -0.5, 0.5, -0.02, 0.0), (lying, t)], np.random.default_rng(0), azimuth_deg=azimuth, elevation_deg=elevation, distance=0.6)
        axis = _table_to_view(elevation, azimuth) @ body
        (cup,) = [o for o in detect(points, "robotiq-2f-85", seed=0).objects if np.mean(truth[o.indices] == 1) > 0.9]
        assert np.degrees(np.arccos(min(1.0, abs(float(np.asarray(cup.major_axis) @ axis))))) < 3.0, (elevation, azimuth)


def _lying_mug_cloud(rng, handle: bool = True) -> np.ndarray:
    """The upper two thirds of a 95 mm long, 84 mm wide body lying along x (table frame), with a
    D-shaped handle out along +y at mid-length (28 mm out, from x = -28 to +28 mm)."""
    t = np.radians(rng.uniform(-40.0, 220.0, 6000))
    body = np.c_[rng.uniform(-0.0475, 0.0475, 6000), 0.042 * np.cos(t), 0.042 + 0.042 * np.sin(t)]
    if not handle:
        return body + rng.normal(scale=0.0005, size=body.shape)
    u = rng.uniform(-np.pi / 2, np.pi / 2, 800)
    ring = np.c_[0.028 * np.sin(u), 0.042 + 0.028 * np.cos(u), 0.042 + rng.normal(scale=0.004, size=800)]
    cloud = np.vstack([body, ring])
    return cloud + rng.normal(scale=0.0005, size=cloud.shape)


def test_the_grasping_plane_of_a_lying_mug_moves_off_its_handle(rng):
    from types import SimpleNamespace

    from geograspevo.features import _clear_of_handles

    x, y = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    for handle in (True, False):
        cloud = _lying_mug_cloud(rng, handle)
        feats = SimpleNamespace(cloud=cloud, centroid=np.zeros(3), cache={})
        along = cloud @ x
        middle = 0.5 * (along.min() + along.max())
        plane = _clear_of_handles(feats, x, y, along, middle, 0.01)
        if not handle:
            assert plane == middle  # no handle: the middle of the extent, as before
            continue
        # the handle's points reach 28 mm either side of the middle: the plane lies 10 mm beyond
        assert 0.028 + 0.01 - 0.002 < abs(plane) < 0.028 + 0.01 + 0.003
        assert abs(plane) <= 0.0475 - 0.005  # and half that inside the body's end
    cloud = _lying_mug_cloud(rng)
    ring = cloud[-800:]
    twin = np.vstack([cloud, ring * [1.0, -1.0, 1.0]])  # outside on two opposite sides: an oval body's, not a handle
    along = twin @ x
    middle = 0.5 * (along.min() + along.max())
    assert _clear_of_handles(SimpleNamespace(cloud=twin, centroid=np.zeros(3), cache={}), x, y, along, middle, 0.01) == middle
    oval = np.c_[rng.uniform(-0.05, 0.05, 4000), 0.03 * np.cos(t := rng.uniform(0, np.pi, 4000)), 0.06 * np.sin(t)]
    along = oval @ x
    assert _clear_of_handles(SimpleNamespace(cloud=oval, centroid=np.zeros(3), cache={}), x, y, along, 0.0, 0.01) == 0.0  # not a round body
    on_top = _lying_mug_cloud(rng, handle=False)
    u = rng.uniform(-np.pi / 2, np.pi / 2, 800)
    on_top = np.vstack([on_top, np.c_[0.028 * np.sin(u), rng.normal(scale=0.004, size=800), 0.084 + 0.028 * np.cos(u)]])
    along = on_top @ x
    middle = 0.5 * (along.min() + along.max())
    assert _clear_of_handles(SimpleNamespace(cloud=on_top, centroid=np.zeros(3), cache={}), x, y, along, middle, 0.01) == middle  # a handle on top is off the closing line


def _rendered_mug(rotation: np.ndarray, elevation: float, azimuth: float, gripper: str):
    """The mug of benchmarks/shapes.py turned by ``rotation`` (table frame; its cup's axis is z,
    its handle +x), on a table and rendered: the cup's largest detected object and the camera's
    rotation from the table frame."""
    from test_cluster import _box, _view

    from benchmarks.shapes import mug
    from geograspevo import detect

    v, t = mug()
    turned = v @ rotation.T
    turned -= [0.0, turned[:, 1].mean(), turned[:, 2].min()]
    points, truth, _ = _view([_box(-0.5, 0.5, -0.5, 0.5, -0.02, 0.0), (turned, t)], np.random.default_rng(0), azimuth_deg=azimuth, elevation_deg=elevation, distance=0.6)
    e, a = np.radians(elevation), np.radians(azimuth)
    z = -np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    cups = [o for o in detect(points, gripper, seed=0).objects if np.mean(truth[o.indices] == 1) > 0.9]
    return max(cups, key=lambda o: o.n_points), np.stack([x, np.cross(z, x), z])  # (a handle seen end-on may be a cluster of its own)


def test_a_standing_mug_is_closed_beside_its_handle_not_onto_it():
    """Seen with its handle out to the right, across the line of sight runs onto the handle: the
    first frame closes across the body at right angles to the handle (features._handle)."""
    for azimuth in (-100.0, -80.0):  # (seen from further round, the handle is a cluster of its own)
        cup, table2cam = _rendered_mug(np.eye(3), 40.0, azimuth, "paper-3f")
        assert cup.grasps and cup.grasps[0].hypothesis == "primary"
        c = np.array([k.position for k in cup.grasps[0].contacts])
        closing = c[1:].mean(axis=0) - c[0]
        closing /= np.linalg.norm(closing)
        assert abs(float(closing @ (table2cam @ [1.0, 0.0, 0.0]))) < np.sin(np.radians(20.0)), azimuth


def test_a_lying_mug_with_its_handle_up_lies():
    """Lying along y with its handle up, the mug is 112 mm high and 95 mm long: its height
    without the handle (features._handle) is its body's, 84 mm, so it lies along its axis."""
    lay = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # the cup's axis along -y, its handle along x
    up_handle = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]) @ lay  # then the handle up
    for elevation, azimuth in ((50.0, 20.0), (40.0, 200.0)):
        cup, table2cam = _rendered_mug(up_handle, elevation, azimuth, "paper-3f")
        body = table2cam @ (up_handle @ [0.0, 0.0, 1.0])
        assert abs(float(np.asarray(cup.major_axis) @ body)) > np.cos(np.radians(5.0)), (elevation, azimuth)


def test_round_body_axis_from_many_normals_in_grid_order(rng):
    """Small tips give many voxels, stored in grid order: 30,000 normals sorted along the arc
    still vote for the axis (every k-th of them pairs with far ones, not with its neighbour)."""
    from geograspevo.features import _round_body_axis
    from geograspevo.geometry import unit

    side, axis = _lying_body_normals(rng, 30.0, n=30_000)
    normals = unit(side)
    order = np.argsort(np.arctan2(normals @ np.cross([0.0, 0.0, 1.0], axis), normals[:, 2]))
    found = _round_body_axis(normals[order], np.array([0.0, 0.0, 1.0]))
    assert found is not None and abs(float(found @ axis)) > np.cos(np.radians(1.5))


def test_a_stray_point_beside_a_round_body_is_no_handle(rng):
    from geograspevo.features import _handle

    t = np.radians(rng.uniform(-30.0, 210.0, 3000))
    can = np.c_[rng.uniform(-0.05, 0.05, 3000), 0.04 * np.cos(t), 0.04 * np.sin(t)]
    x = np.array([1.0, 0.0, 0.0])
    assert _handle(np.vstack([can, [[0.0, 0.06, 0.0]]]), x) is None
    u = rng.uniform(-np.pi / 2, np.pi / 2, 200)
    ring = np.c_[0.028 * np.sin(u), 0.04 + 0.028 * np.cos(u), rng.normal(scale=0.003, size=200)]
    found = _handle(np.vstack([can, ring]), x)
    assert found is not None and found[0] @ [0.0, 1.0, 0.0] > np.cos(np.radians(5.0))


def test_face_axis_is_the_direction_of_a_prism_s_side_faces(rng):
    from geograspevo.features import _face_axis

    up = np.array([0.0, 0.0, 1.0])
    theta = np.radians(27.0)
    faces = np.array([[np.cos(theta), np.sin(theta)], [-np.sin(theta), np.cos(theta)]])  # two faces at right angles
    side = np.repeat(faces, 300, axis=0) * rng.choice([-1.0, 1.0], 600)[:, None]
    side = np.c_[side + rng.normal(0.0, 0.03, side.shape), rng.normal(0.0, 0.05, 600)]
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    normals = np.vstack([side, np.tile(up, (400, 1))])  # a top face does not vote
    axis = _face_axis(normals, up)
    assert axis is not None and abs(axis @ up) < 1e-12
    off = np.degrees(np.arctan2(axis[1], axis[0])) % 90.0
    assert abs(off - 27.0) < 1.0
    spread = rng.uniform(0.0, 2.0 * np.pi, 600)  # a bent or round outline: every direction alike
    assert _face_axis(np.c_[np.cos(spread), np.sin(spread), np.zeros(600)], up) is None
    assert _face_axis(side[:20], up) is None  # too few to tell


def test_a_lying_cross_seen_steeply_takes_an_arm_as_its_axis():
    """Seen along its diagonal, a cross's arms show their sides steeply and their tops broadly:
    over the voxels' 5 cm ball too few normals lie level to vote (the footprint's rectangle runs
    diagonally, 45 degrees off both arms). The side faces vote with normals over a ball of one
    leaf (features.face_radius), and the axis is an arm's."""
    from geograspevo.features import _face_axis, _normal_support, _normals, face_radius, normal_radius
    from geograspevo.params import ObjectParams
    from geograspevo.pipeline import detect

    scene, (_, table2cam) = cross_view(60.0, 30.0, 0.6)
    up = table2cam @ [0.0, 0.0, 1.0]
    (cross,) = detect(scene, "paper-4f", seed=0).objects
    feats = object_features(scene.points[cross.cluster_indices], up, tip_size_mm=25)
    assert _face_axis(feats.normals, up) is None  # the voxels' own normals do not vote
    small = face_radius(feats.leaf, ObjectParams())
    assert small < normal_radius(feats.leaf, ObjectParams())
    assert _face_axis(_normals(feats.points, _normal_support(feats.cloud, small), small, feats.centroid)[0], up) is not None
    axis = feats.major_axis @ table2cam
    off = (np.degrees(np.arctan2(axis[1], axis[0])) - 30.0) % 90.0
    assert min(off, 90.0 - off) < 2.0, off


def test_a_lying_l_shape_is_closed_along_its_arms_not_across_the_diagonal():
    """Rendered: an L-shaped "drill" (a 180 x 60 mm barrel on a 130 x 50 mm handle, both 45 to
    50 mm thick) lying on its side. Its footprint fills too little of a rectangle and its PCA
    axis runs 40 to 50 degrees off both arms, so the grasps closed diagonally across the corner
    (friction 0.5 to 0.64 needed); the side faces' normals vote for the arms' directions."""
    from test_cluster import _box, _view

    from benchmarks.shapes import box
    from geograspevo import detect

    bv, bt = box(0.18, 0.05, 0.06)
    hv, ht = box(0.05, 0.045, 0.13)
    v = np.vstack([bv + [0.0, 0.0, 0.12], hv + [0.045, 0.0025, 0.0]])
    t = np.vstack([bt, ht + len(bv)])
    for yaw in (0.0, 35.0, 70.0):
        c, s = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
        lying = v @ rot.T
        lying -= [lying[:, 0].mean(), lying[:, 1].mean(), lying[:, 2].min()]
        barrel = rot @ [1.0, 0.0, 0.0]
        for elevation, azimuth in ((50, 30), (65, 200)):
            points, truth, _ = _view([_box(-0.5, 0.5, -0.5, 0.5, -0.02, 0.0), (lying, t)], np.random.default_rng(0), azimuth_deg=azimuth, elevation_deg=elevation, distance=0.6)
            along = _table_to_view(elevation, azimuth) @ barrel
            objects = [o for o in detect(points, "paper-3f", seed=0).objects if np.mean(truth[o.indices] == 1) > 0.9]
            assert len(objects) == 1, (yaw, elevation, azimuth)
            assert abs(float(np.asarray(objects[0].major_axis) @ (_table_to_view(elevation, azimuth) @ [0.0, 0.0, 1.0]))) < 0.05  # it lies
            turn = np.degrees(np.arccos(min(1.0, abs(float(np.asarray(objects[0].major_axis) @ along)))))
            assert min(turn, 90.0 - turn) < 3.0, (yaw, elevation, azimuth, turn)


def _screwdriver_view(azimuth_deg=90.0, elevation_deg=60.0):
    """A lying screwdriver, a 110 mm handle 30 mm across (x in [-0.11, 0]) on a 100 mm shaft
    7 mm across (x in [0, 0.1]), on a table, seen from one camera: points, labels (1 handle,
    2 shaft), and the camera's pose (eye, table2cam)."""
    from test_cluster import _box, _lying_can, _view

    from conftest import table_camera

    hv, ht = _lying_can(0.015, 0.11)
    sv, st = _lying_can(0.0035, 0.1)
    meshes = [_box(-0.5, 0.5, -0.5, 0.5, -0.02, 0.0), (hv + [-0.055, 0.0, 0.0], ht), (sv + [0.05, 0.0, 0.0115], st)]
    points, truth, _ = _view(meshes, np.random.default_rng(0), azimuth_deg=azimuth_deg, elevation_deg=elevation_deg, distance=0.7)
    return points, truth, table_camera(elevation_deg, azimuth_deg, 0.7)


def test_hand_position_moves_the_plane_onto_the_part_that_holds_the_whole_hand():
    import dataclasses

    from geograspevo.features import hand_position, observed_frame, shifted_frame
    from geograspevo.gripper import load_gripper

    points, truth, (eye, table2cam) = _screwdriver_view()
    up = table2cam @ [0.0, 0.0, 1.0]
    tool = points[np.isin(truth, [1, 2])]
    feats = object_features(tool, up, tip_size_mm=25)
    frame = grasp_frames(feats)[0]
    to_table = lambda p: p @ table2cam + eye  # noqa: E731 (camera frame to table frame)
    plane_x = to_table(feats.centroid + float(np.mean((frame.initial - feats.centroid) @ frame.axis)) * frame.axis)[0]
    assert -0.01 < plane_x < 0.04  # the middle of its extent: where handle and shaft meet
    gripper = load_gripper("paper-3f")  # fingers 35 to 45 mm either side of the thumb
    windows = [(-0.00625, 0.00625)] + [(f.aperture_lo, f.aperture_hi) for f in gripper.fingers]
    moved = hand_position(feats, frame, windows, gripper.max_opening_m)
    assert moved is not None
    assert -0.075 < to_table(feats.centroid + moved * frame.axis)[0] < -0.035  # near the handle's middle, -0.055
    handle = object_features(points[truth == 1], up, tip_size_mm=25)  # a plain cylinder: nowhere better
    assert hand_position(handle, grasp_frames(handle)[0], windows, gripper.max_opening_m) is None
    narrow = hand_position(feats, frame, windows, 0.01)  # a hand that opens 10 mm holds the shaft alone
    assert narrow is not None and 0.03 < to_table(feats.centroid + narrow * frame.axis)[0] < 0.07
    # Fingers to one side only: with the thumb on either side the spread axis is reversed, so a
    # hand and its mirror image are worth the same everywhere and go to the same place (one way
    # round only, a hand whose fingers point at the shaft would be moved and its mirror not).
    for lo, hi in ((0.035, 0.045), (0.06, 0.08), (0.09, 0.1)):
        one_way = hand_position(feats, frame, [(-0.00625, 0.00625), (lo, hi)], gripper.max_opening_m)
        mirrored = hand_position(feats, frame, [(-0.00625, 0.00625), (-hi, -lo)], gripper.max_opening_m)
        assert one_way == mirrored, (lo, hi, one_way, mirrored)
    assert hand_position(feats, dataclasses.replace(frame, beside_handle=True), windows, gripper.max_opening_m) is None  # kept clear of a handle
    assert hand_position(feats, dataclasses.replace(frame, middle=float("nan")), windows, gripper.max_opening_m) is None  # plane unknown
    assert observed_frame(feats, shifted_frame(feats, frame, moved)).middle == moved  # the observed retry keeps a moved plane


def test_straddle_frames_move_the_fingers_side_only_where_they_meet_the_object_nearer():
    """A frame wider than the opening at its plane: a lying cross's middle (160 mm) and a lying
    box's (180 mm). On the cross the fingers' windows, 35 to 45 mm either side of the plane, meet
    the crossing arm's far face 98 mm from the thumb's arm end: one frame, that wide, with the
    fingers' initial point moved in along the closing line. On the box they meet the far face the
    plane meets: nothing to straddle."""
    from conftest import rendered_view, table_camera

    from benchmarks.shapes import box
    from geograspevo.features import straddle_frames
    from geograspevo.pipeline import detect

    windows = [(-0.00625, 0.00625), (-0.045, -0.035), (0.035, 0.045)]
    scene, (_, table2cam) = cross_view(60.0, 30.0, 0.6)
    up = table2cam @ [0.0, 0.0, 1.0]
    (cross,) = detect(scene, "paper-4f", seed=0).objects
    feats = object_features(scene.points[cross.cluster_indices], up, tip_size_mm=25)
    frame = grasp_frames(feats)[0]
    assert frame.width > 0.15
    straddles = straddle_frames(feats, frame, windows, 0.15, 0.025)
    assert len(straddles) == 2  # the thumb on either arm end, the fingers on the near or the far face
    sides = set()
    for straddle in straddles:
        assert abs(straddle.width - 0.0975) < 0.008, straddle.width
        moved = np.flatnonzero(np.any(straddle.initial != frame.initial, axis=1))
        assert moved.size == 1 and straddle.initial_predicted[moved[0]]
        shift = straddle.initial[moved[0]] - frame.initial[moved[0]]
        assert np.linalg.norm(shift - (shift @ frame.closing) * frame.closing) < 1e-9  # along the closing line only
        sides.add(int(moved[0]))
    assert sides == {0, 1}
    assert straddle_frames(feats, frame, windows, 0.09, 0.025) == []  # still wider than a 90 mm opening

    v, t = box(0.18, 0.05, 0.04)
    scene = rendered_view((v, t), 60.0, 30.0, 0.6)
    (lying,) = detect(scene, "paper-4f", seed=0).objects
    up = table_camera(60.0, 30.0, 0.6)[1] @ [0.0, 0.0, 1.0]
    feats = object_features(scene.points[lying.cluster_indices], up, tip_size_mm=25)
    wide = [f for f in grasp_frames(feats) if f.width > 0.15]
    assert wide and all(straddle_frames(feats, f, windows, 0.15, 0.025) == [] for f in wide)


def test_a_lying_three_armed_star_takes_an_arm_as_its_axis():
    """Rendered: three 90 x 32 x 30 mm arms at 120 degrees (benchmarks.shapes' star3) lying
    flat. Its footprint's PCA spreads as much one way as any other and its faces vote for no
    direction modulo 90 degrees, so the axis ran anywhere: along an arm's side normal the
    grasping plane ran lengthwise through that arm and the hub, and a parallel gripper closed
    across another arm 30 degrees off its faces (friction 0.6 needed). The axis is the direction
    whose middle section is narrowest: along an arm, the plane across it."""
    from test_cluster import _box, _view

    from benchmarks.shapes import EXTRA_SHAPES
    from geograspevo import detect

    v, t = EXTRA_SHAPES["star3"]()
    for yaw in (0.0, 17.0, 41.0):
        c, s = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        lying = v @ rot.T
        lying -= [0.0, 0.0, lying[:, 2].min()]
        for elevation, azimuth in ((45, 30), (70, 200)):
            points, truth, _ = _view([_box(-0.5, 0.5, -0.5, 0.5, -0.02, 0.0), (lying, t)], np.random.default_rng(0), azimuth_deg=azimuth, elevation_deg=elevation, distance=0.6)
            objects = [o for o in detect(points, "robotiq-2f-85", seed=0).objects if np.mean(truth[o.indices] == 1) > 0.9]
            assert len(objects) == 1, (yaw, elevation, azimuth)
            axis = _table_to_view(elevation, azimuth).T @ np.asarray(objects[0].major_axis)
            assert abs(axis[2]) < 0.05  # it lies
            off = (np.degrees(np.arctan2(axis[1], axis[0])) - yaw) % 60.0
            assert min(off, 60.0 - off) < 5.0, (yaw, elevation, azimuth, off)


def test_middle_widths_and_the_narrow_middle_axis(rng):
    """Known by construction: a 120 x 30 mm slab's middle section is 30 mm across its length and
    120 mm across its width; a disc's are alike, and the PCA axis given stays. The faces of a
    square prism and of a hexagonal one vote for their directions."""
    from geograspevo.features import _face_directions, _middle_widths, _narrow_middle_axis

    up = np.array([0.0, 0.0, 1.0])
    x, y = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    slab = np.c_[rng.uniform(-0.06, 0.06, 4000), rng.uniform(-0.015, 0.015, 4000), rng.uniform(0.0, 0.02, 4000)]
    widths = _middle_widths(slab, up, np.stack([x, y]))
    assert abs(widths[0] - 0.03) < 0.002 and abs(widths[1] - 0.12) < 0.004
    assert abs(_narrow_middle_axis(slab, up, y, np.stack([x, y])) @ x) > 0.999  # a wrong axis gives way to the narrow one
    assert np.allclose(_narrow_middle_axis(slab, up, y, np.zeros((0, 3))), y)  # no faces: the PCA's stays
    angle = rng.uniform(0.0, 2.0 * np.pi, 4000)
    radius = 0.05 * np.sqrt(rng.uniform(0.0, 1.0, 4000))
    disc = np.c_[radius * np.cos(angle), radius * np.sin(angle), rng.uniform(0.0, 0.02, 4000)]
    given = np.array([np.cos(0.3), np.sin(0.3), 0.0])
    turns = np.radians(np.arange(0.0, 180.0, 15.0))
    assert np.allclose(_narrow_middle_axis(disc, up, given, np.c_[np.cos(turns), np.sin(turns), np.zeros(turns.size)]), given)
    for sides, start in ((4, 20.0), (6, 7.0)):
        face = np.radians(start + np.arange(sides) * 360.0 / sides)
        normals = np.repeat(np.c_[np.cos(face), np.sin(face), np.zeros(sides)], 100, axis=0)
        normals = normals + rng.normal(0.0, 0.02, normals.shape)
        normals = np.vstack([normals / np.linalg.norm(normals, axis=1, keepdims=True), np.tile(up, (200, 1))])
        found = np.degrees(np.arctan2(*_face_directions(normals, up)[:, 1::-1].T)) % 180.0
        want = np.r_[start + np.arange(sides) * 360.0 / sides, start + 90.0 + np.arange(sides) * 360.0 / sides] % 180.0
        assert all(np.min(np.abs((found - w + 90.0) % 180.0 - 90.0)) < 1.5 for w in want), (sides, found)
        assert all(np.min(np.abs((want - f + 90.0) % 180.0 - 90.0)) < 1.5 for f in found), (sides, found)  # none spurious
    sharp = np.tile([np.cos(np.radians(20.3)), np.sin(np.radians(20.3)), 0.0], (100, 1))  # one bin: no run of ties
    found = np.degrees(np.arctan2(*_face_directions(sharp, up)[:, 1::-1].T)) % 180.0
    assert np.allclose(np.sort(found), [20.3, 110.3], atol=0.01), found
    assert _face_directions(np.tile(up, (200, 1)), up).shape == (0, 3)  # a top face alone: no side
    arc = np.radians(np.linspace(10.0, 70.0, 600))  # a round wall seen over 60 degrees: no flat face
    assert _face_directions(np.c_[np.cos(arc), np.sin(arc), np.zeros(600)], up).shape == (0, 3)


def test_a_lying_cone_takes_its_own_axis():
    """Rendered: benchmarks.shapes' truncated cone (45 to 8 mm radius over 130 mm, a 15.9-degree
    half-angle) lying on its side. Its side normals all make that angle with its axis, and the
    taper vote finds it within 3 degrees (0.1 to 1.4 measured), seen from either side and from
    above; the face vote and the footprint's PCA took it 4 to 20 degrees off in five of these
    six views, and a parallel gripper's squeeze then crossed the taper obliquely."""
    from test_cluster import _box, _view

    from benchmarks.shapes import EXTRA_SHAPES
    from geograspevo import detect

    v, t = EXTRA_SHAPES["cone"]()
    half = np.arctan2(0.045 - 0.008, 0.13)
    theta = np.pi / 2.0 + half  # the mesh's z (base to top) runs level and down by the half-angle
    tilt = np.array([[np.cos(theta), 0.0, np.sin(theta)], [0.0, 1.0, 0.0], [-np.sin(theta), 0.0, np.cos(theta)]])
    # (yaw, elevation, azimuth), none looking along the axis (seen end-on, 0 to 20 degrees off
    # it, the cone shows its base and the axis still comes out across it: docs/evaluation.md)
    for yaw, elevation, azimuth in ((0, 35, 100), (0, 65, 10), (0, 55, 320), (50, 35, 100), (50, 65, 10), (50, 40, 180)):
        c, s = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ tilt
        lying = v @ rot.T
        lying -= [lying[:, 0].mean(), lying[:, 1].mean(), lying[:, 2].min()]
        truth_axis = rot @ [0.0, 0.0, 1.0]
        assert abs(truth_axis[2] + np.sin(half)) < 1e-9
        points, truth, _ = _view([_box(-0.5, 0.5, -0.5, 0.5, -0.02, 0.0), (lying, t)], np.random.default_rng(0), azimuth_deg=azimuth, elevation_deg=elevation, distance=0.6)
        objects = [o for o in detect(points, "robotiq-2f-85", seed=0).objects if np.mean(truth[o.indices] == 1) > 0.9]
        assert len(objects) == 1, (yaw, elevation, azimuth)
        axis = _table_to_view(elevation, azimuth).T @ np.asarray(objects[0].major_axis)
        level = truth_axis[:2] / np.linalg.norm(truth_axis[:2])
        off = np.degrees(np.arccos(min(1.0, abs(axis[:2] @ level) / np.linalg.norm(axis[:2]))))
        assert off < 3.0, (yaw, elevation, azimuth, off)


def test_taper_axis_refuses_cylinders_boxes_and_flat_bases(rng):
    """Known by construction: the side normals of a cone lying on its side (half-angle 20
    degrees, seen over half its turn) give its axis; none come from a 38-degree taper's (a bowl
    on its rim), from normals leaning towards the end that rises, from a taper whose axis lies
    level, from three faces at three turns of that cone (a pyramid's, or a box's about its
    diagonal), from a cylinder's (half-angle 0), a box's side faces, or a flat base alone."""
    from geograspevo.features import _taper_axis

    up = np.array([0.0, 0.0, 1.0])
    half = np.radians(20.0)
    axis = np.array([np.cos(half), 0.0, np.sin(half)])  # resting on its side: rising by its half-angle
    e1 = np.cross(axis, up)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    turn = rng.uniform(-np.pi / 2.0, np.pi / 2.0, 600)  # the half facing a camera
    around = np.cos(turn)[:, None] * e1 + np.sin(turn)[:, None] * e2
    cone = np.cos(half) * around - np.sin(half) * axis + rng.normal(0.0, 0.005, (600, 3))
    cone /= np.linalg.norm(cone, axis=1, keepdims=True)
    found = _taper_axis(cone, up)
    assert found is not None and np.degrees(np.arccos(min(1.0, abs(found @ axis)))) < 1.0
    wide = np.radians(38.0)  # a bowl resting on its rim: beyond the range a body lies on its side
    bowl_axis = np.array([np.cos(wide), 0.0, np.sin(wide)])
    b1 = np.cross(bowl_axis, up)
    b1 /= np.linalg.norm(b1)
    b2 = np.cross(bowl_axis, b1)
    bowl = np.cos(wide) * (np.cos(turn)[:, None] * b1 + np.sin(turn)[:, None] * b2) - np.sin(wide) * bowl_axis
    assert _taper_axis(bowl, up) is None
    leaning_up = np.cos(half) * around + np.sin(half) * axis  # normals leaning to the end that rises: not at rest
    assert _taper_axis(leaning_up, up) is None
    level_axis = np.array([1.0, 0.0, 0.0])  # a 20-degree taper whose axis lies level: not on its side
    l1, l2 = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    level_cone = np.cos(half) * (np.cos(turn)[:, None] * l1 + np.sin(turn)[:, None] * l2) - np.sin(half) * level_axis
    assert _taper_axis(level_cone, up) is None
    three = np.repeat(np.radians([-60.0, 0.0, 60.0]), 200) + rng.normal(0.0, 0.03, 600)  # three faces on that cone
    faceted = np.cos(half) * (np.cos(three)[:, None] * e1 + np.sin(three)[:, None] * e2) - np.sin(half) * axis
    faceted /= np.linalg.norm(faceted, axis=1, keepdims=True)
    assert _taper_axis(faceted, up) is None
    from geograspevo import features as features_module

    assert features_module.TAPER_MAX_GAP_DEG < 40.0  # the faces lie 60 degrees apart, each a few degrees wide
    lying = np.array([1.0, 0.0, 0.0])
    cylinder = np.c_[np.zeros(600), np.cos(turn), np.sin(turn)]
    assert _taper_axis(cylinder, up) is None
    faces = np.repeat(np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]]), 200, axis=0) + rng.normal(0.0, 0.02, (600, 3))
    assert _taper_axis(faces / np.linalg.norm(faces, axis=1, keepdims=True), up) is None
    assert _taper_axis(np.tile(lying, (600, 1)), up) is None


def test_cut_box_faces_are_a_clipped_standing_box_s_faces_and_none_of_a_clipped_can_s():
    """A standing 30 x 60 x 90 mm box turned 30 degrees, rendered, and clipped by a vertical plane
    across one corner (as the image border clips it): its seen footprint is a pentagon, no
    rectangle. ``cut_box_faces`` gives its two faces' closings, the 30 mm side first (the voxel
    normals alone do not vote: the sharper ones do). A standing can clipped to a short arc, whose
    normals vote too, gives none: its footprint lies on a circle."""
    from conftest import rendered_view, table_camera
    from benchmarks.shapes import box, cylinder
    from geograspevo.features import _face_axis, _footprint_axes, cut_box_faces

    c, s = np.cos(np.radians(30.0)), np.sin(np.radians(30.0))
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    eye, table2cam = table_camera(40.0, 10.0, 0.6)
    up = table2cam @ np.array([0.0, 0.0, 1.0])

    def clipped(mesh, offset=0.012):
        v, t = mesh
        scene = rendered_view((v @ turn.T, t), 40.0, azimuth_deg=10.0, distance=0.6)
        table = scene.points @ table2cam + eye  # back to the table frame
        keep = (table[:, 2] > 0.005) & (np.linalg.norm(table[:, :2], axis=1) < 0.1)
        keep &= table[:, :2] @ np.array([np.cos(np.radians(75.0)), np.sin(np.radians(75.0))]) < offset  # the border's cut
        return object_features(scene.points[keep], up, 25.0)

    feats = clipped(box(0.03, 0.06, 0.09))
    assert feats.upright and _footprint_axes(feats.cloud, up)[1] < 0.9  # no rectangle: the clipped footprint
    assert _face_axis(feats.normals, up) is None  # the voxels' normals do not vote
    thin = table2cam @ (turn @ np.array([1.0, 0.0, 0.0]))  # the box's 30 mm side, in the camera frame
    off = [np.degrees(np.arccos(min(1.0, abs(float(f @ thin))))) for f in cut_box_faces(feats)]
    assert len(off) == 2 and off[0] < 3.0 and off[1] > 87.0, off
    can = clipped(cylinder(0.035, 0.1), offset=0.0)
    assert can.upright and _face_axis(can.normals, up) is not None  # its short arc's normals vote...
    assert cut_box_faces(can) == []  # ...but its footprint lies on a circle

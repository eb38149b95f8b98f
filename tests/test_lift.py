"""The physics lift test: grasps whose outcome is known by construction, the guards, determinism."""

import json

import numpy as np
import pytest

pytest.importorskip("mujoco")

from conftest import random_rotation  # noqa: E402

from geograspevo.errors import ConfigError, GeometryError, InputError  # noqa: E402
from geograspevo.lift import (  # noqa: E402
    REASONS,
    LiftOutcome,
    LiftParams,
    _convex_hull,
    _mass_properties,
    available,
    lift_test,
)

TIP_MM = 22.0  # Robotiq 2F-85 pads
BOX = (0.06, 0.09, 0.12)  # standing box, metres
PLANE = np.array([0.0, 0.0, 1.0, 0.0])  # the table z = 0, normal up
ANTIPODAL = np.array([[-0.03, 0.0, 0.06], [0.03, 0.0, 0.06]])  # mid-height, across the 6 cm side


def _box(size=BOX, centre=None):
    import open3d as o3d

    size = np.asarray(size, dtype=np.float64)
    centre = np.array([0.0, 0.0, size[2] / 2]) if centre is None else np.asarray(centre, dtype=np.float64)
    mesh = o3d.geometry.TriangleMesh.create_box(*size)
    return np.asarray(mesh.vertices) - size / 2 + centre, np.asarray(mesh.triangles)


def _cylinder(radius=0.035, height=0.11):
    import open3d as o3d

    mesh = o3d.geometry.TriangleMesh.create_cylinder(radius, height, resolution=48, split=1)
    return np.asarray(mesh.vertices) + [0.0, 0.0, height / 2], np.asarray(mesh.triangles)


def _to_camera(rotation, translation, vertices, plane, contacts):
    """The same scene seen from another frame: points p -> R p + t, the plane moved with them."""
    normal = rotation @ plane[:3]
    moved_plane = np.r_[normal, plane[3] - normal @ translation]
    return vertices @ rotation.T + translation, moved_plane, contacts @ rotation.T + translation


def test_available():
    assert available()


# --------------------------------------------------------------------------- grasps that lift


def test_antipodal_box_grasp_lifts_in_any_camera_frame(rng):
    v, t = _box()
    reference = lift_test(v, t, PLANE, ANTIPODAL, TIP_MM)
    assert reference.success and reference.reason == "lifted"
    assert reference.tips_touching == 2
    assert 0.8 * 0.10 <= reference.rise_m <= 0.10 + 0.005
    for _ in range(2):
        vc, plane_c, contacts_c = _to_camera(random_rotation(rng), rng.normal(size=3), v, PLANE, ANTIPODAL)
        out = lift_test(vc, t, 2.5 * plane_c, contacts_c, TIP_MM)  # the plane need not be unit length
        assert out.reason == "lifted"
        assert out.rise_m == pytest.approx(reference.rise_m, abs=0.002)


@pytest.mark.parametrize(
    "contacts",
    [
        [[-0.03, 0.0, 0.06], [0.03, 0.03, 0.06], [0.03, -0.03, 0.06]],  # thumb and two fingers side by side
        [[-0.03, 0.0, 0.06], [0.03, 0.0, 0.02], [0.03, 0.0, 0.10], [0.03, 0.03, 0.06]],  # thumb and three fingers
    ],
)
def test_multifinger_grasps_lift(contacts):
    v, t = _box()
    out = lift_test(v, t, PLANE, np.array(contacts), 25.0)
    assert out.reason == "lifted"
    assert out.tips_touching == len(contacts)


def test_cylinder_grasp_lifts():
    v, t = _cylinder()
    out = lift_test(v, t, PLANE, np.array([[-0.035, 0.0, 0.055], [0.035, 0.0, 0.055]]), TIP_MM)
    assert out.reason == "lifted"


def test_friction_limit_separates_lift_from_slip():
    # Two fingers squeezing with F = 15 N at mu = 0.5 hold at most 2 mu F / g = 1.53 kg.
    v, t = _box()
    volume = float(np.prod(BOX))
    light = lift_test(v, t, PLANE, ANTIPODAL, TIP_MM, LiftParams(density_kg_m3=1.2 / volume))
    heavy = lift_test(v, t, PLANE, ANTIPODAL, TIP_MM, LiftParams(density_kg_m3=1.8 / volume))
    assert light.mass_kg == pytest.approx(1.2) and light.reason == "lifted"
    assert heavy.mass_kg == pytest.approx(1.8) and heavy.reason == "slipped_at_lift"
    assert abs(heavy.rise_m) < 0.005


def test_friction_from_params_overrides_the_gripper_argument():
    v, t = _box()
    assert lift_test(v, t, PLANE, ANTIPODAL, TIP_MM, friction=0.05).reason == "slipped_at_lift"
    assert lift_test(v, t, PLANE, ANTIPODAL, TIP_MM, LiftParams(friction=0.5), friction=0.05).reason == "lifted"


def test_sinking_beyond_the_hold_tolerance_is_a_drop():
    v, t = _box()
    out = lift_test(v, t, PLANE, ANTIPODAL, TIP_MM, LiftParams(held_tolerance_m=0.0))  # any creep counts
    assert out.reason == "dropped_during_hold" and not out.success
    assert out.rise_at_lift_m >= 0.08


# --------------------------------------------------------------------------- grasps that never lift


def test_grasp_above_the_object_touches_nothing():
    v, t = _box()
    out = lift_test(v, t, PLANE, ANTIPODAL + [0.0, 0.0, 0.15], TIP_MM)
    assert out.reason == "no_touch" and out.tips_touching == 0
    assert abs(out.rise_m) < 1e-3


def test_contacts_on_one_side_never_lift():
    v, t = _box()
    # Both on the -x face: the finger's start, 4 cm + a radius beyond its contact, is inside the box.
    inside = lift_test(v, t, PLANE, np.array([[-0.03, 0.0, 0.06], [-0.025, 0.0, 0.06]]), TIP_MM)
    assert inside.reason == "start_inside" and "finger 1" in inside.detail
    # A 2 cm slab: the finger starts beyond the far face and would reach its contact through the slab.
    v, t = _box((0.02, 0.09, 0.12))
    far = lift_test(v, t, PLANE, np.array([[-0.01, 0.0, 0.06], [-0.005, 0.0, 0.06]]), TIP_MM)
    assert far.reason == "wrong_side" and "finger 1" in far.detail
    assert far.sim_s == 0.0
    assert lift_test(v, t, PLANE, np.array([[-0.01, 0.0, 0.06], [0.01, 0.0, 0.06]]), TIP_MM).reason == "lifted"


@pytest.mark.parametrize("shape", ["box", "cylinder"])
def test_grasp_tangent_to_a_face_never_lifts(shape):
    # The closing line runs along the -y side, one tip radius out: the spheres graze the face.
    r = TIP_MM / 2000
    if shape == "box":
        v, t = _box()
        y, z = -BOX[1] / 2 - r, 0.06
    else:
        v, t = _cylinder()
        y, z = -0.035 - r, 0.055
    out = lift_test(v, t, PLANE, np.array([[-0.02, y, z], [0.02, y, z]]), TIP_MM)
    assert not out.success and out.reason == "no_touch"


# --------------------------------------------------------------------------- guards


def test_fingertip_starting_in_the_table():
    v, t = _box()
    out = lift_test(v, t, PLANE, np.array([[-0.03, 0.0, 0.005], [0.03, 0.0, 0.005]]), TIP_MM)
    assert out.reason == "tip_in_table" and "6.0 mm" in out.detail
    assert out.sim_s == 0.0


def test_fingertip_resting_on_the_table_is_allowed():
    v, t = _box()
    r = TIP_MM / 2000
    out = lift_test(v, t, PLANE, np.array([[-0.03, 0.0, r - 0.0002], [0.03, 0.0, r - 0.0002]]), TIP_MM)
    assert out.reason == "lifted"


def test_fingertip_starting_inside_another_object():
    v, t = _box()
    other = _box((0.04, 0.04, 0.04), [-0.09, 0.0, 0.02])
    out = lift_test(v, t, PLANE, np.array([[-0.03, 0.0, 0.03], [0.03, 0.0, 0.03]]), TIP_MM, other_objects=[other])
    assert out.reason == "start_inside" and "another object" in out.detail


def test_another_object_out_of_the_way_changes_nothing():
    v, t = _box()
    other = _box((0.04, 0.04, 0.04), [0.0, 0.2, 0.02])
    assert lift_test(v, t, PLANE, ANTIPODAL, TIP_MM, other_objects=[other]).reason == "lifted"


def test_fingertip_forced_into_the_object_is_tunnelling():
    v, t = _box()
    soft = dict(close_force_n=3000.0, contact_timeconst_s=0.05)  # an absurd squeeze on soft contacts
    sank = lift_test(v, t, PLANE, ANTIPODAL, TIP_MM, LiftParams(**soft))
    assert sank.reason == "tunnelled" and "sank" in sank.detail
    # Without MuJoCo's penetration check, the fingertip centre inside the hull still gives it away.
    through = lift_test(v, t, PLANE, ANTIPODAL, TIP_MM, LiftParams(tunnel_depth_m=0.5, **soft))
    assert through.reason == "tunnelled" and "centre is inside" in through.detail


def test_fingertip_forced_into_the_table_during_the_test():
    # Beside the box; finger 2's line descends to the table. The table stops it; an absurd force
    # on soft contacts pushes it in, and that is reported.
    v, t = _box()
    contacts = np.array([[-0.03, 0.2, 0.03], [0.03, 0.23, 0.09], [0.03, 0.1, 0.02]])
    assert lift_test(v, t, PLANE, contacts, TIP_MM).reason == "no_touch"
    forced = lift_test(v, t, PLANE, contacts, TIP_MM, LiftParams(close_force_n=3000.0, contact_timeconst_s=0.05))
    assert forced.reason == "tip_in_table" and "finger 2" in forced.detail


# --------------------------------------------------------------------------- determinism and values


def test_identical_inputs_give_identical_outcomes():
    v, t = _cylinder()
    contacts = np.array([[-0.035, 0.004, 0.05], [0.035, -0.003, 0.06]])
    first = lift_test(v, t, PLANE, contacts, TIP_MM)
    second = lift_test(v.copy(), t.copy(), PLANE.copy(), contacts.copy(), TIP_MM)
    assert first == second  # every field but wall_ms
    a, b = first.to_dict(), second.to_dict()
    a.pop("wall_ms"), b.pop("wall_ms")
    assert a == b


def test_outcome_to_dict_is_json():
    v, t = _box()
    out = lift_test(v, t, PLANE, ANTIPODAL, TIP_MM)
    d = json.loads(json.dumps(out.to_dict()))
    assert d["success"] is True and d["reason"] == "lifted" and d["reason"] in REASONS
    keys = {"success", "reason", "detail", "rise_m", "rise_at_lift_m", "tips_touching", "mass_kg", "sim_s", "wall_ms"}
    assert set(d) == keys
    assert d["sim_s"] == pytest.approx(0.2 + 1.0 + 3.0 + 0.2, abs=1.0) and d["wall_ms"] > 0
    assert isinstance(out, LiftOutcome)


def test_mass_properties_of_a_box():
    v, _ = _box((0.1, 0.2, 0.3), [1.0, 2.0, 3.0])
    mass, com, inertia = _mass_properties(_convex_hull(v, "box"), 1000.0)
    assert mass == pytest.approx(6.0)
    np.testing.assert_allclose(com, [1.0, 2.0, 3.0], atol=1e-12)
    expected = mass / 12 * np.diag([0.2**2 + 0.3**2, 0.1**2 + 0.3**2, 0.1**2 + 0.2**2])
    np.testing.assert_allclose(inertia, expected, atol=1e-12)


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"close_force_n": -1.0}, "close_force_n"),
        ({"density_kg_m3": 0.0}, "density_kg_m3"),
        ({"friction": 0.0}, "friction"),
        ({"success_rise_fraction": 1.5}, "success_rise_fraction"),
        ({"hold_s": float("nan")}, "hold_s"),
        ({"integrator": "leapfrog"}, "integrator"),
        ({"cone": "round"}, "cone"),
        ({"check_every_steps": 0}, "check_every_steps"),
        ({"timestep_s": 0.05}, "timestep_s"),
        ({"contact_timeconst_s": 0.001}, "contact_timeconst_s"),
        ({"lift_m": "10 cm"}, "lift_m"),
    ],
)
def test_params_are_validated(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        LiftParams(**kwargs)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"contacts": np.zeros((1, 3))}, "contacts"),
        ({"contacts": [[0.0, 0.0, 0.06], [0.0, 0.0, 0.06]]}, "closing direction"),
        ({"contacts": [[np.nan, 0.0, 0.06], [0.03, 0.0, 0.06]]}, "finite"),
        ({"table_plane_cam": [0.0, 0.0, 0.0, 1.0]}, "normal"),
        ({"table_plane_cam": [0.0, 0.0, 1.0]}, "table_plane_cam"),
        ({"tip_size_mm": 0.0}, "tip_size_mm"),
        ({"friction": -0.5}, "friction"),
        ({"object_triangles": [[0, 1, 99]]}, "triangle indices"),
        ({"object_triangles": [[0.0, 1.0, 2.0]]}, "integer"),
    ],
)
def test_inputs_are_validated(change, match):
    v, t = _box()
    args = dict(object_vertices_cam=v, object_triangles=t, table_plane_cam=PLANE, contacts=ANTIPODAL)
    args["tip_size_mm"] = TIP_MM
    args.update(change)
    with pytest.raises(InputError, match=match):
        lift_test(**args)


def test_flat_mesh_has_no_hull():
    v = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.1, 0.1, 0.0]])
    with pytest.raises(GeometryError, match="flat or degenerate"):
        lift_test(v, np.array([[0, 1, 2], [1, 3, 2]]), PLANE, ANTIPODAL, TIP_MM)


# --------------------------------------------------------------------------- YCB scenes


N_YCB_SCENES = 20


def _true_grasp(scene, tip_radius):
    """Two contacts from the true mesh: at mid-height, on the extremes of its narrower horizontal
    axis, on the line through the centre of mass (table frame). Also the fraction of the hull's
    chord along that line that is the mesh's own: 1 where the line crosses solid material, less
    where it spans a concavity the hull fills (the banana)."""
    from scipy.spatial import ConvexHull

    from geograspevo._o3d import o3d

    placed = scene.objects[0]
    cam2table = scene.cam2table
    v = placed.vertices_cam @ cam2table[:3, :3].T + cam2table[:3, 3]
    xy = v[:, :2][ConvexHull(v[:, :2]).vertices]
    edges = np.roll(xy, -1, axis=0) - xy
    normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1) / np.linalg.norm(edges, axis=1, keepdims=True)
    u = np.r_[normals[np.argmin(np.ptp(xy @ normals.T, axis=0))], 0.0]  # narrowest horizontal direction
    com = placed.obj2cam[:3, 3] @ cam2table[:3, :3].T + cam2table[:3, 3]
    centre = np.r_[com[:2], 0.5 * (v[:, 2].min() + v[:, 2].max())]
    rc = o3d().t.geometry.RaycastingScene()
    rc.add_triangles(o3d().core.Tensor(v.astype(np.float32)), o3d().core.Tensor(placed.triangles.astype(np.uint32)))
    rays = np.array([np.r_[centre - 0.5 * u, u], np.r_[centre + 0.5 * u, -u]], dtype=np.float32)
    t_hit = rc.cast_rays(o3d().core.Tensor(rays))["t_hit"].numpy().astype(np.float64)
    contacts = np.stack([centre - 0.5 * u + t_hit[0] * u, centre + 0.5 * u - t_hit[1] * u])
    eq = ConvexHull(v).equations
    a, b = eq[:, :3] @ u, eq[:, :3] @ centre + eq[:, 3]
    hull_chord = float((-b[a > 0] / a[a > 0]).min() - (-b[a < 0] / a[a < 0]).max())
    solid = float(np.linalg.norm(contacts[1] - contacts[0])) / hull_chord if np.isfinite(t_hit).all() else 0.0
    table2cam = np.linalg.inv(cam2table)
    return contacts, u, solid, table2cam, centre[2] >= tip_radius


@pytest.fixture(scope="module")
def ycb_grasps(shared_data):
    """20 single-object YCB scenes whose object fits the Robotiq 2F-85 and whose mid-height line
    through the centre of mass crosses the object itself; each with its true-mesh grasp."""
    from geograspevo import load_gripper, synth
    from geograspevo.evaluate import object_fits

    meshes = synth.load_meshes(shared_data / "meshes")
    gripper = load_gripper("robotiq-2f-85")
    params = synth.SceneParams(n_objects=(1, 1), width=64, height=48, fx=60.0, fy=60.0)  # the depth image is not used
    r = gripper.tip_size_m / 2
    cases = []
    for i in range(200):
        scene = synth.make_scene(meshes, np.random.default_rng([2024, i]), params)
        c2t = scene.cam2table
        verts_table = scene.objects[0].vertices_cam @ c2t[:3, :3].T + c2t[:3, 3]
        if not object_fits(verts_table, gripper):
            continue
        contacts, u, solid, table2cam, reachable = _true_grasp(scene, r)
        if solid < 0.9 or not reachable:
            continue
        cases.append((scene, contacts, u, table2cam))
        if len(cases) == N_YCB_SCENES:
            break
    assert len(cases) == N_YCB_SCENES
    return gripper, cases


def _lift(scene, contacts_table, table2cam, gripper, params=LiftParams()):
    placed = scene.objects[0]
    contacts_cam = contacts_table @ table2cam[:3, :3].T + table2cam[:3, 3]
    return lift_test(
        placed.vertices_cam, placed.triangles, scene.plane, contacts_cam, gripper.tip_size_mm, params, gripper.friction
    )


def test_true_mesh_grasps_lift_in_95_percent_of_ycb_scenes(ycb_grasps):
    gripper, cases = ycb_grasps
    outcomes = [(scene.objects[0].name, _lift(scene, contacts, t2c, gripper)) for scene, contacts, _, t2c in cases]
    # A scanned can lying on its side rolls in physics from some of synth's stable poses: the
    # test reports "not_at_rest" (it moved before the grasp) and says nothing about the grasp.
    at_rest = [(name, o) for name, o in outcomes if o.reason != "not_at_rest"]
    assert len(at_rest) >= 0.9 * len(outcomes), [(name, o.detail) for name, o in outcomes if o.reason == "not_at_rest"]
    failures = [(name, o.reason, o.detail) for name, o in at_rest if not o.success]
    assert np.mean([o.success for _, o in at_rest]) >= 0.95, failures
    assert len({name for name, _ in at_rest}) >= 3  # several different objects


def test_bad_ycb_grasps_never_lift(ycb_grasps):
    gripper, cases = ycb_grasps
    r = gripper.tip_size_m / 2
    reasons = {"one_side": set(), "tangent": set(), "above": set()}
    for scene, (a, b), u, t2c in cases:
        v = np.cross([0.0, 0.0, 1.0], u)  # horizontal, along the face at A
        bad = {
            "one_side": np.stack([a, a + 0.005 * u]),  # the finger 5 mm behind the thumb, same face
            "tangent": np.stack([a - r * u - 0.03 * v, a - r * u + 0.03 * v]),  # grazing the face at A
            "above": np.stack([a, b]) + [0.0, 0.0, 0.15],
        }
        for kind, contacts in bad.items():
            out = _lift(scene, contacts, t2c, gripper)
            assert not out.success, (kind, scene.objects[0].name, out.detail)
            reasons[kind].add(out.reason)
    assert reasons["one_side"] <= {"start_inside", "wrong_side"}
    assert reasons["above"] <= {"no_touch", "not_at_rest"}
    assert "no_touch" in reasons["tangent"]


def test_ycb_outcome_is_deterministic(ycb_grasps):
    gripper, cases = ycb_grasps
    scene, contacts, _, t2c = cases[0]
    jitter = contacts + [[0.0, 0.0, 0.004], [0.0, 0.0, -0.003]]  # an off-centre grasp, not a trivial one
    assert _lift(scene, jitter, t2c, gripper) == _lift(scene, jitter, t2c, gripper)


# --------------------------------------------------------------------------- concave objects


def _arc_tube(radius=0.08, tube=0.018, angle_deg=100.0, n_around=24, n_along=40):
    """A banana-like tube bent along an arc in the table plane, resting on z = 0; the arc's
    centre is the origin and its middle lies on +y."""
    half = np.radians(angle_deg) / 2
    phi = np.linspace(np.pi / 2 - half, np.pi / 2 + half, n_along)
    psi = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    ring = []
    for p in phi:
        centre = np.array([radius * np.cos(p), radius * np.sin(p), tube])
        out = np.array([np.cos(p), np.sin(p), 0.0])
        ring.append(centre + tube * (np.cos(psi)[:, None] * out + np.sin(psi)[:, None] * np.array([0, 0, 1.0])))
    v = np.vstack(ring)
    tris = []
    for i in range(n_along - 1):
        for j in range(n_around):
            a, b = i * n_around + j, i * n_around + (j + 1) % n_around
            c, d = a + n_around, b + n_around
            tris += [(a, b, c), (b, d, c)]
    caps = [np.arange(n_around), np.arange(n_around) + (n_along - 1) * n_around]
    for cap in caps:  # fan caps so the tube is closed
        tris += [(cap[0], cap[k], cap[k + 1]) for k in range(1, n_around - 1)]
    return v, np.array(tris)


def test_convex_objects_keep_their_hull_concave_ones_are_cut_into_pieces():
    from geograspevo.lift import _object_shape

    v, t = _box()
    hull, pieces = _object_shape(v, t, LiftParams())
    assert len(pieces) == 1 and pieces[0] is hull
    v, t = _arc_tube()
    hull, pieces = _object_shape(v, t, LiftParams())
    assert len(pieces) >= 6
    fill = sum(_mass_properties(p, 1.0)[0] for p in pieces) / _mass_properties(hull, 1.0)[0]
    assert fill < 0.8  # the hull fills the inside of the curve; the pieces follow the tube
    _, single = _object_shape(v, t, LiftParams(decompose_pieces=1))
    assert len(single) == 1


def _seven():
    """A "7" of two closed boxes lying on z = 0 (a procedural drill): a barrel along x and a
    handle along y meeting it at one end, sharing no vertex."""
    va, ta = _box((0.18, 0.06, 0.05), (0.0, 0.155, 0.025))
    vb, tb = _box((0.05, 0.13, 0.045), (0.045, 0.065, 0.0225))
    return np.vstack([va, vb]), np.vstack([ta, tb + len(va)])


ANTIPODAL_SEVEN = np.array([[0.02, 0.10, 0.0225], [0.07, 0.10, 0.0225]])  # across the 7's handle, beside its barrel


def _inside(hull, point) -> bool:
    return bool(np.all(hull.equations[:, :3] @ point + hull.equations[:, 3] <= 1e-9))


def test_a_mesh_of_closed_parts_is_decomposed_part_by_part():
    from geograspevo.lift import _object_shape, _parts

    v, t = _seven()
    assert len(_parts(v, t, 0.05)) == 2
    hull, pieces = _object_shape(v, t, LiftParams())
    volumes = sorted(_mass_properties(p, 1.0)[0] for p in pieces)
    assert np.allclose(volumes, sorted([0.05 * 0.13 * 0.045, 0.18 * 0.06 * 0.05]), rtol=1e-9)  # each box's own hull
    corner = np.array([-0.02, 0.10, 0.02])  # under the barrel, left of the handle: inside the hull, outside the object
    assert _inside(hull, corner) and not any(_inside(p, corner) for p in pieces)


def test_parts_weld_shared_corners_and_ignore_loose_fragments():
    from geograspevo.lift import _parts

    v, t = _seven()
    soup = v[t].reshape(-1, 3)  # an STL's triangles: each with its own three vertices
    assert len(_parts(soup, np.arange(soup.shape[0]).reshape(-1, 3), 0.05)) == 2  # welded: the two boxes again
    v, t = _box()
    speck_v, speck_t = _box((0.005, 0.005, 0.005), (0.2, 0.0, 0.0025))  # a scan's loose fragment
    both_v = np.vstack([v, speck_v])
    both_t = np.vstack([t, speck_t + len(v)])
    assert len(_parts(both_v, both_t, 0.05)) == 1
    assert len(_parts(both_v, both_t, 1e-9)) == 2


def test_grasp_across_a_curved_object_meets_its_surface_not_its_hull():
    v, t = _arc_tube(angle_deg=180.0)  # a half ring: its hull fills the half disc inside it
    r, tube = 0.08, 0.018
    # Across the tube at the arc's middle, at mid-height: the outer and the inner surface. Seen as
    # one hull, the inner fingertip would start inside the hull that fills the curve.
    contacts = np.array([[0.0, r + tube, tube], [0.0, r - tube, tube]])
    pieces = lift_test(v, t, PLANE, contacts, TIP_MM)
    assert pieces.success, pieces
    hull_only = lift_test(v, t, PLANE, contacts, TIP_MM, LiftParams(decompose_pieces=1))
    assert not hull_only.success and hull_only.reason == "start_inside", hull_only


def test_unused_vertices_do_not_shift_the_triangles():
    """A mesh file may carry vertices no triangle uses (before, between and after the used
    ones): they are dropped and the triangles renumbered, so the object is the same."""
    v, t = _seven()
    extra = np.array([[5.0, 5.0, 5.0]])
    padded = np.vstack([extra, v[:8], extra, v[8:], extra])
    shift = np.where(t < 8, t + 1, t + 2)
    a = lift_test(v, t, PLANE, ANTIPODAL_SEVEN, TIP_MM)
    b = lift_test(padded, shift, PLANE, ANTIPODAL_SEVEN, TIP_MM)
    assert (a.success, a.reason) == (b.success, b.reason)
    assert abs(a.mass_kg - b.mass_kg) < 1e-12

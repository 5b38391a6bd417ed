"""Sphere models of the robots' collision geometry: containment, frames, cache, bad input.

The containment oracle is independent of the fitting code: hulls from
scipy.spatial.ConvexHull of MuJoCo's own vertex arrays, points sampled here,
and a plain "distance to some centre <= radius" test.
"""

from __future__ import annotations


import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from manip_planner.collision.broadphase import sphere_fit as fit
from manip_planner.collision.broadphase import spheres as sp
from manip_planner.collision.broadphase.spheres import (
    RobotSpheres,
    SphereCacheWarning,
    SphereFitError,
    geom_hull_vertices,
    robot_spheres,
)
from manip_planner.errors import InvalidParameterError, ManipPlannerError, UnknownNameError
from manip_planner.robot.loader import load_robot

GEOM_COUNTS = {"panda": 17, "ur5": 8, "xarm7": 8}
SURFACE_POINTS = 20_000
TOL = 1e-12


@pytest.fixture(scope="module")
def cache_root(tmp_path_factory):
    return tmp_path_factory.mktemp("sphere-cache")


@pytest.fixture(scope="module", params=["panda", "ur5", "xarm7"])
def fitted(request, cache_root):
    robot = load_robot(request.param)
    return robot, robot_spheres(robot, cache_dir=cache_root), robot.mj_spec().compile()


def _surface_samples(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform points on the convex hull's surface (facets chosen by area) plus every hull vertex."""
    hull = ConvexHull(points)
    tri = points[hull.simplices]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    f = rng.choice(len(tri), size=n, p=area / area.sum())
    a, b = rng.random(n), rng.random(n)
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    t = tri[f]
    pts = t[:, 0] + a[:, None] * (t[:, 1] - t[:, 0]) + b[:, None] * (t[:, 2] - t[:, 0])
    return np.vstack([points[hull.vertices], pts])


def _worst_excess(points: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> float:
    """max over points of min over spheres of (distance to centre - radius); <= 0 means all contained."""
    d = np.sqrt(np.sum((points[:, None, :] - centers[None]) ** 2, axis=2)) - radii[None]
    return float(d.min(axis=1).max())


def _local_shape(model, g: int) -> np.ndarray:
    """Vertices in the geom frame, straight from MuJoCo's arrays (mesh) or its size (box)."""
    if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
        m = model.geom_dataid[g]
        return np.array(model.mesh_vert[model.mesh_vertadr[m] : model.mesh_vertadr[m] + model.mesh_vertnum[m]], dtype=float)
    assert model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
    s = model.geom_size[g]
    return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float) * s


# ----------------------------------------------------------------------------- the model
def test_layout_and_for_link(fitted):
    robot, s, model = fitted
    assert isinstance(s, RobotSpheres) and s.links == robot.links
    n = len(s.radii)
    assert s.centers.shape == (n, 3) and s.centers.dtype == np.float64
    assert s.radii.dtype == np.float64 and np.all(s.radii > 0)
    assert s.link_index.dtype == np.int64 and s.geom.dtype == np.int64
    assert sorted(set(s.geom.tolist())) == list(range(GEOM_COUNTS[robot.name])) == list(range(model.ngeom))
    for g in range(model.ngeom):  # each sphere's link is the body of its geom
        body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g])
        assert set(s.link_index[s.geom == g].tolist()) == {robot.links.index(body)}
    assert np.all(np.bincount(s.geom) <= 12)
    c, r = s.for_link(robot.links[1])
    assert len(r) == np.count_nonzero(s.link_index == 1) and c.shape == (len(r), 3)
    with pytest.raises(UnknownNameError) as info:
        s.for_link("no_such_link")
    assert robot.links[0] in str(info.value)
    with pytest.raises(ValueError):
        s.radii[0] = 1.0  # the shared (cached) arrays are read-only


def test_hull_vertices_are_mujocos_geometry_in_the_body_frame(fitted):
    """geom_hull_vertices == geom_pos + R(geom_quat) @ (MuJoCo's vertices), checked against MuJoCo's own geom_xpos/xmat."""
    robot, _, model = fitted
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    data.qpos[:] = rng.uniform(robot.lower, robot.upper)
    mujoco.mj_kinematics(model, data)
    for g in range(model.ngeom):
        b = model.geom_bodyid[g]
        body_v = geom_hull_vertices(model, g)
        world_from_body = body_v @ data.xmat[b].reshape(3, 3).T + data.xpos[b]
        world_from_geom = _local_shape(model, g) @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
        np.testing.assert_allclose(world_from_body, world_from_geom, atol=1e-12)


def test_union_contains_every_hull_surface_and_vertex(fitted):
    robot, s, model = fitted
    rng = np.random.default_rng(11)
    for g in range(model.ngeom):
        pts = _surface_samples(geom_hull_vertices(model, g), SURFACE_POINTS, rng)
        m = s.geom == g
        worst = _worst_excess(pts, s.centers[m], s.radii[m])
        assert worst <= TOL, f"{robot.name} geom {g}: a hull point is {worst:.3e} m outside the spheres"


def test_union_contains_hull_interior(fitted):
    """Random convex combinations of hull vertices (points inside the hull) are covered too."""
    robot, s, model = fitted
    rng = np.random.default_rng(12)
    for g in range(model.ngeom):
        v = geom_hull_vertices(model, g)
        v = v[ConvexHull(v).vertices]
        w = rng.dirichlet(np.full(len(v), 0.3), size=5000)
        m = s.geom == g
        assert _worst_excess(w @ v, s.centers[m], s.radii[m]) <= TOL


def test_world_frame_containment_and_pinocchio_frames(fitted):
    """At random states: MuJoCo's world geometry (geom_xpos/xmat, its vertices) lies in the spheres placed by
    the body poses, and the sphere centres from MuJoCo's body poses equal those from Pinocchio's BODY frames."""
    robot, s, model = fitted
    data = mujoco.MjData(model)
    rng = np.random.default_rng(5)
    local = {g: _surface_samples(_local_shape(model, g), 2000, rng) for g in range(model.ngeom)}
    worst_frame = 0.0
    for _ in range(8):
        q = rng.uniform(robot.lower, robot.upper)
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        poses = robot.link_poses(q)
        for li, link in enumerate(robot.links):
            b = model.body(link).id
            R, p = data.xmat[b].reshape(3, 3), data.xpos[b]
            c_local, r = s.for_link(link)
            c_mj = c_local @ R.T + p
            Rp, pp = poses[link][1], poses[link][0]
            worst_frame = max(worst_frame, float(np.abs(c_mj - (c_local @ Rp.T + pp)).max()))
            for g in np.flatnonzero(model.geom_bodyid == b):
                pts = local[g] @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
                m = s.geom[s.link_index == li] == g
                assert _worst_excess(pts, c_mj[m], r[m]) <= TOL
    assert worst_frame < 1e-9


def test_power_weights_never_grow_a_radius():
    """Weights = squared radii of a valid cover: each new power cell lies in its old ball."""
    robot = load_robot("panda")
    model = robot.mj_spec().compile()
    rng = np.random.default_rng(4)
    hull = fit.convex_hull(geom_hull_vertices(model, 1), "panda_link1")
    samples = fit.sample_volume(hull, 2000, rng)
    centres = fit.kmeans(samples, 6, rng)
    centres, weights, cells = fit.power_cells(hull, centres, np.zeros(6), samples)
    radii = fit.cell_radii(centres, cells)
    kept, _, cells2 = fit.power_cells(hull, centres, radii**2, samples)
    old = radii[[int(np.flatnonzero((centres == c).all(axis=1))[0]) for c in kept]]
    new = fit.cell_radii(kept, cells2)
    assert np.all(new <= old + fit.RADIUS_EPSILON + 1e-12)
    assert np.any(new < old - 1e-4)  # and they do shrink


#: Regression floors of the fit (deterministic): sphere count and area-weighted mean overshoot, m.
QUALITY = {"panda": (60, 0.0135), "ur5": (50, 0.0155), "xarm7": (46, 0.0115)}


def test_quality_floor(fitted, cache_root):
    """Count and overshoot stay at today's level (the prototype had 56 Panda spheres at 12-19 mm per link),
    and the fit is far tighter than one sphere per geom."""
    robot, s, model = fitted
    stats = sp.overshoot(s, model)
    count, mean = QUALITY[robot.name]
    assert len(s) <= count and stats.mean <= mean, (len(s), stats.mean)
    assert all(v[0] >= 0 and v[1] >= v[0] for v in stats.per_geom.values())
    one = sp.overshoot(robot_spheres(robot, max_spheres_per_geom=1, cache_dir=cache_root), model)
    assert stats.mean < 0.6 * one.mean, (stats.mean, one.mean)


# ----------------------------------------------------------------------------- cache
def _only_file(folder):
    files = sorted(folder.glob("*.npz"))
    assert len(files) == 1, files
    return files[0]


def test_second_call_loads_from_disk_without_fitting(tmp_path, monkeypatch):
    robot = load_robot("ur5")
    monkeypatch.setenv("MANIP_PLANNER_CACHE", str(tmp_path))
    first = robot_spheres(robot, max_spheres_per_geom=2)
    assert _only_file(tmp_path).name.startswith("ur5-")
    assert not list(tmp_path.glob("*.tmp"))
    sp._memory_cache.cache_clear()

    def fail(*args, **kwargs):
        raise AssertionError("the fitter ran although the cache is valid")

    monkeypatch.setattr(sp, "_fit_robot", fail)
    second = robot_spheres(robot, max_spheres_per_geom=2)
    assert second is not first
    for a, b in ((first.centers, second.centers), (first.radii, second.radii), (first.geom, second.geom)):
        np.testing.assert_array_equal(a, b)
    assert robot_spheres(robot, max_spheres_per_geom=2) is second  # in-process cache


def test_key_depends_on_parameters(tmp_path):
    robot = load_robot("ur5")
    robot_spheres(robot, max_spheres_per_geom=1, cache_dir=tmp_path)
    robot_spheres(robot, max_spheres_per_geom=2, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*.npz"))) == 2


def test_key_follows_the_geometry():
    """The cache key changes with any vertex, pose or size, and only with them."""
    robot = load_robot("ur5")
    model = robot.mj_spec().compile()
    geoms = sp._robot_geoms(robot, model)
    key = sp._geometry_key(robot, model, geoms, 12)
    assert sp._geometry_key(robot, robot.mj_spec().compile(), geoms, 12) == key
    for field, index in (("mesh_vert", (5, 1)), ("geom_pos", (2, 0)), ("geom_quat", (3, 2)), ("geom_size", (7, 0))):
        m = robot.mj_spec().compile()
        getattr(m, field)[index] += 1e-9
        assert sp._geometry_key(robot, m, geoms, 12) != key, field
    assert sp._geometry_key(robot, model, geoms, 11) != key


def test_fit_is_deterministic(tmp_path):
    robot = load_robot("ur5")
    a = robot_spheres(robot, max_spheres_per_geom=2, cache_dir=tmp_path / "a")
    b = robot_spheres(robot, max_spheres_per_geom=2, cache_dir=tmp_path / "b")
    assert a is not b
    np.testing.assert_array_equal(a.centers, b.centers)
    np.testing.assert_array_equal(a.radii, b.radii)


def _rewrite(path, **changes):
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays.update(changes)
    np.savez(path, **arrays)


def _resign(path):
    """Recompute the stored checksum, so that only the content checks can reject the file."""
    with np.load(path) as z:
        s = sp._frozen(tuple(str(x) for x in z["links"]), z["centers"], z["radii"], z["link_index"], z["geom"])
        key = str(z["key"])
    _rewrite(path, checksum=np.array(sp._checksum(key, s)))


def _truncate(p):
    p.write_bytes(p.read_bytes()[:100])


def _garbage(p):
    p.write_bytes(b"not an npz file at all" * 50)


def _nan_radii(p):
    with np.load(p) as z:
        r = z["radii"].copy()
    r[0] = np.nan
    _rewrite(p, radii=r)
    _resign(p)


def _shrunk_radii(p):
    with np.load(p) as z:
        r = z["radii"] * 0.9
    _rewrite(p, radii=r)
    _resign(p)


def _wrong_key(p):
    _rewrite(p, key=np.array("0" * 64))


def _missing_array(p):
    with np.load(p) as z:
        arrays = {k: z[k] for k in z.files if k != "geom"}
    np.savez(p, **arrays)


def _bad_checksum(p):
    with np.load(p) as z:
        c = z["centers"].copy()
    c[0, 0] += 1e-3
    _rewrite(p, centers=c)


@pytest.mark.parametrize(
    "corrupt", [_truncate, _garbage, _nan_radii, _shrunk_radii, _wrong_key, _missing_array, _bad_checksum]
)
def test_corrupt_cache_is_rebuilt_with_a_warning(tmp_path, corrupt):
    robot = load_robot("ur5")
    good = robot_spheres(robot, max_spheres_per_geom=1, cache_dir=tmp_path)
    path = _only_file(tmp_path)
    original = path.read_bytes()
    corrupt(path)
    assert path.read_bytes() != original
    sp._memory_cache.cache_clear()
    with pytest.warns(SphereCacheWarning, match="rebuilding"):
        rebuilt = robot_spheres(robot, max_spheres_per_geom=1, cache_dir=tmp_path)
    np.testing.assert_array_equal(rebuilt.radii, good.radii)
    np.testing.assert_array_equal(rebuilt.centers, good.centers)
    sp._memory_cache.cache_clear()
    with np.load(_only_file(tmp_path)) as z:  # the rebuilt file is valid again
        np.testing.assert_array_equal(z["radii"], good.radii)


def test_unwritable_cache_dir_warns_and_continues(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    robot = load_robot("ur5")
    with pytest.warns(SphereCacheWarning, match="not writable"):
        s = robot_spheres(robot, max_spheres_per_geom=1, cache_dir=blocker / "sub")
    assert len(s) >= 8
    assert blocker.read_text() == "x"


# ----------------------------------------------------------------------------- bad input and degenerate hulls
def test_bad_parameters():
    robot = load_robot("ur5")
    for bad in (0, -1, 2.5, True, "3"):
        with pytest.raises(InvalidParameterError):
            robot_spheres(robot, max_spheres_per_geom=bad)
    assert issubclass(SphereFitError, ManipPlannerError)


class _FakeRobot:
    """Just what robot_spheres reads: name, links, mj_spec()."""

    def __init__(self, name, links, build):
        self.name, self.links, self._build = name, tuple(links), build

    def mj_spec(self):
        spec = mujoco.MjSpec()
        self._build(spec)
        return spec


def test_link_without_geometry_is_named(tmp_path):
    def build(spec):
        a = spec.worldbody.add_body(name="with_box")
        a.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.1])
        a.add_body(name="empty_link")

    with pytest.raises(SphereFitError, match="empty_link"):
        robot_spheres(_FakeRobot("fake", ["with_box", "empty_link"], build), cache_dir=tmp_path)
    with pytest.raises(SphereFitError, match="with_box"):  # a geom on a body that is not a listed link
        robot_spheres(_FakeRobot("fake2", ["empty_link"], build), cache_dir=tmp_path)


def test_primitive_geoms_are_covered(tmp_path):
    """Sphere, capsule, cylinder, ellipsoid: the circumscribing polytopes contain the exact shapes."""
    shapes = [
        (mujoco.mjtGeom.mjGEOM_SPHERE, [0.05, 0, 0]),
        (mujoco.mjtGeom.mjGEOM_CAPSULE, [0.03, 0.1, 0]),
        (mujoco.mjtGeom.mjGEOM_CYLINDER, [0.04, 0.08, 0]),
        (mujoco.mjtGeom.mjGEOM_ELLIPSOID, [0.02, 0.05, 0.08]),
    ]

    def build(spec):
        body = spec.worldbody.add_body(name="prims")
        for i, (t, size) in enumerate(shapes):
            body.add_geom(type=t, size=size, pos=[0.3 * i, 0.1, 0.0], quat=[0.9, 0.1, 0.3, 0.2])

    robot = _FakeRobot("prims", ["prims"], build)
    s = robot_spheres(robot, cache_dir=tmp_path)
    model = robot.mj_spec().compile()
    rng = np.random.default_rng(2)
    for g, (t, size) in enumerate(shapes):
        u = rng.normal(size=(20_000, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        r, h = size[0], size[1]
        if t == mujoco.mjtGeom.mjGEOM_SPHERE:
            local = r * u
        elif t == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            local = u * np.array(size)
        elif t == mujoco.mjtGeom.mjGEOM_CAPSULE:
            local = r * u + np.c_[np.zeros((len(u), 2)), np.sign(u[:, 2]) * h]
        else:  # cylinder: side and caps
            ang = rng.uniform(0, 2 * np.pi, len(u))
            z = rng.uniform(-h, h, len(u))
            rad = np.where(rng.random(len(u)) < 0.5, r, r * np.sqrt(rng.random(len(u))))
            z = np.where(rad < r, np.sign(z) * h, z)
            local = np.c_[rad * np.cos(ang), rad * np.sin(ang), z]
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, model.geom_quat[g])
        pts = local @ R.reshape(3, 3).T + model.geom_pos[g]
        m = s.geom == g
        assert _worst_excess(pts, s.centers[m], s.radii[m]) <= TOL, g


@pytest.mark.parametrize(
    "points",
    [
        np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.05, 0.0], [0.0, 0.05, 0.0]]),  # a flat rectangle
        np.array([[0.0, 0.0, 0.0], [0.1, 0.02, 0.03]]),  # a segment
        np.array([[0.01, 0.02, 0.03]]),  # a point
        np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 1e-9]]),  # nearly flat
    ],
)
def test_degenerate_hulls_are_thickened_and_covered(points):
    hull = fit.convex_hull(points, "flat_link")
    assert hull.thickened
    c, r = fit.fit_hull(hull, 4, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    w = rng.dirichlet(np.ones(len(points)), size=5000)
    pts = np.vstack([points, w @ points])
    assert _worst_excess(pts, c, r) <= TOL
    assert r.max() < np.ptp(points, axis=0).max() + 0.01


def test_empty_or_nonfinite_vertices_name_the_link():
    with pytest.raises(SphereFitError, match="link 'l3'"):
        fit.convex_hull(np.zeros((0, 3)), "l3")
    with pytest.raises(SphereFitError, match="link 'l4'"):
        fit.convex_hull(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, np.nan]]), "l4")


def test_unsupported_geom_type_names_the_link(tmp_path):
    def build(spec):
        body = spec.worldbody.add_body(name="plane_link")
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1])

    with pytest.raises(SphereFitError, match="plane_link"):
        robot_spheres(_FakeRobot("plane", ["plane_link"], build), cache_dir=tmp_path)

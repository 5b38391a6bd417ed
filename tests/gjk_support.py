"""Random convex shape pairs and two independent oracles (MuJoCo's ``mj_geomDistance`` and coal) for the
compiled GJK (:mod:`manip_planner.collision.broadphase.gjk`); used by ``tests/test_gjk.py`` and
``benchmarks/gjk_crosscheck.py``.

A MuJoCo model holds one mocap body per shape kind (sphere, capsule, box, cylinder, ellipsoid, and two
random convex meshes); each pair draws two kinds, random sizes (1-15 cm), orientations and a separation
that makes about a third of the pairs overlap, and a fifth of them are moved to touch within
1e-7..1e-3 m (from MuJoCo's witness points).
"""

from __future__ import annotations

import coal
import mujoco
import numpy as np
from numba import njit

from manip_planner.collision.broadphase.gjk import shape_distance

KINDS = ("sphere", "capsule", "box", "cylinder", "ellipsoid", "mesh0", "mesh1")


def _mesh_points(rng: np.random.Generator, n: int) -> np.ndarray:
    p = rng.normal(size=(n, 3)) * np.array([0.06, 0.04, 0.09])
    return p


def build_world(seed: int = 0) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The MuJoCo model of the random pairs: one mocap body per kind, in the order of :data:`KINDS`."""
    rng = np.random.default_rng(seed)
    meshes = "".join(
        f'<mesh name="m{i}" vertex="{" ".join(f"{x:.6f}" for x in _mesh_points(rng, 60).ravel())}"/>' for i in range(2)
    )
    bodies = []
    for k in KINDS:
        if k.startswith("mesh"):
            g = f'<geom name="{k}" type="mesh" mesh="m{k[-1]}"/>'
        else:
            g = f'<geom name="{k}" type="{k}" size="0.05 0.05 0.05"/>'
        bodies.append(f'<body name="b_{k}" mocap="true">{g}</body>')
    xml = f"<mujoco><asset>{meshes}</asset><worldbody>{''.join(bodies)}</worldbody></mujoco>"
    m = mujoco.MjModel.from_xml_string(xml)
    return m, mujoco.MjData(m)


def _random_quat(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def draw_pair(m, d, rng: np.random.Generator) -> tuple[int, int]:
    """Place two distinct random kinds with random sizes and poses (model sizes are set in place)."""
    a, b = rng.choice(len(KINDS), size=2, replace=False)
    for g in (a, b):
        kind = KINDS[g]
        s = rng.uniform(0.01, 0.15, 3)
        if kind == "sphere":
            s[1:] = 0.0
        elif kind in ("capsule", "cylinder"):
            s[2] = 0.0
        if not kind.startswith("mesh"):
            m.geom_size[g] = s
            m.geom_rbound[g] = float(np.linalg.norm(s)) + s[0]
    d.mocap_pos[a] = rng.uniform(-0.5, 0.5, 3)
    d.mocap_quat[a] = _random_quat(rng)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    d.mocap_pos[b] = d.mocap_pos[a] + direction * rng.uniform(0.0, 0.4)
    d.mocap_quat[b] = _random_quat(rng)
    mujoco.mj_kinematics(m, d)
    return int(a), int(b)


def shape_of(m, g: int) -> tuple[int, np.ndarray, int, int]:
    """``(code, size, v0, nv)`` of geom ``g`` for :func:`shape_distance` (vertices: ``m.mesh_vert``)."""
    t = int(m.geom_type[g])
    if t == mujoco.mjtGeom.mjGEOM_MESH:
        mid = int(m.geom_dataid[g])
        return t, np.zeros(3), int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
    return t, np.array(m.geom_size[g], dtype=float), 0, 0


@njit(cache=True)
def batch_distance(ta, Ra, pa, sa, va0, van, tb, Rb, pb, sb, vb0, vbn, verts, out):
    """:func:`shape_distance` over arrays of pairs, into ``out (N, 2)``."""
    for i in range(ta.shape[0]):
        lo, up = shape_distance(ta[i], Ra[i], pa[i], sa[i], va0[i], van[i], tb[i], Rb[i], pb[i], sb[i], vb0[i],
                                vbn[i], verts)
        out[i, 0] = lo
        out[i, 1] = up


def coal_shape(m, g: int):
    """The coal shape of geom ``g`` (a mesh: the convex hull of MuJoCo's vertices)."""
    t = int(m.geom_type[g])
    s = m.geom_size[g]
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return coal.Sphere(float(s[0]))
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return coal.Capsule(float(s[0]), float(2 * s[1]))
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        return coal.Box(*(2.0 * np.asarray(s, dtype=float)))
    if t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return coal.Cylinder(float(s[0]), float(2 * s[1]))
    if t == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return coal.Ellipsoid(*np.asarray(s, dtype=float))
    mid = int(m.geom_dataid[g])
    v = np.asarray(m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]], dtype=float)
    points = coal.StdVec_Vec3s()
    for x in v:
        points.append(x)
    return coal.ConvexBase.convexHull(points, False, "")


def coal_distance(shape_a, Ra, pa, shape_b, Rb, pb) -> float:
    """coal's distance (m, negative when overlapping) at a tight GJK tolerance (1e-10)."""
    req = coal.DistanceRequest()
    req.gjk_tolerance = 1e-10
    req.gjk_max_iterations = 1000
    req.enable_signed_distance = True
    res = coal.DistanceResult()
    coal.distance(shape_a, coal.Transform3s(Ra, pa), shape_b, coal.Transform3s(Rb, pb), req, res)
    return float(res.min_distance)


def sample(n: int, seed: int = 0, with_coal: bool = True) -> dict[str, np.ndarray]:
    """``n`` random pairs: the kinds, the compiled ``(lower, upper)``, MuJoCo's and coal's distances (m)."""
    m, d = build_world(seed)
    rng = np.random.default_rng(seed + 1)
    verts = np.asarray(m.mesh_vert, dtype=float)
    cols = {k: [] for k in ("ta", "tb", "Ra", "Rb", "pa", "pb", "sa", "sb", "va0", "van", "vb0", "vbn", "mj",
                            "coal", "ka", "kb")}
    ft = np.zeros(6)
    meshes = {g: coal_shape(m, g) for g in range(m.ngeom) if KINDS[g].startswith("mesh")}
    for _ in range(n):
        a, b = draw_pair(m, d, rng)
        dist = mujoco.mj_geomDistance(m, d, a, b, 10.0, ft)
        if rng.uniform() < 0.2 and dist > 0:  # move b to touch a within 1e-7 .. 1e-3 m
            gap = 10.0 ** rng.uniform(-7, -3) * rng.choice([-1.0, 1.0])
            shift = (ft[:3] - ft[3:]) * (1.0 - gap / dist) if dist > 0 else 0.0
            d.mocap_pos[b] = d.mocap_pos[b] + shift
            mujoco.mj_kinematics(m, d)
            dist = mujoco.mj_geomDistance(m, d, a, b, 10.0, ft)
        for key, g in (("a", a), ("b", b)):
            t, s, v0, nv = shape_of(m, g)
            cols["t" + key].append(t)
            cols["s" + key].append(s)
            cols["v" + key + "0"].append(v0)
            cols["v" + key + "n"].append(nv)
            cols["R" + key].append(np.array(d.geom_xmat[g], dtype=float).reshape(3, 3))
            cols["p" + key].append(np.array(d.geom_xpos[g], dtype=float))
            cols["k" + key].append(g)
        cols["mj"].append(dist)
        if with_coal:
            sa = meshes.get(a) or coal_shape(m, a)
            sb = meshes.get(b) or coal_shape(m, b)
            cols["coal"].append(coal_distance(sa, cols["Ra"][-1], cols["pa"][-1], sb, cols["Rb"][-1], cols["pb"][-1]))
    out = {k: np.asarray(v) for k, v in cols.items() if v}
    out["mesh_verts"] = np.asarray(m.mesh_vert, dtype=float)
    for k in ("ta", "tb", "va0", "van", "vb0", "vbn", "ka", "kb"):
        out[k] = out[k].astype(np.int64)
    res = np.empty((n, 2))
    batch_distance(out["ta"], out["Ra"], out["pa"], out["sa"], out["va0"], out["van"], out["tb"], out["Rb"],
                   out["pb"], out["sb"], out["vb0"], out["vbn"], verts, res)
    out["lower"], out["upper"] = res[:, 0], res[:, 1]
    return out


def coal_shape_from(r: dict[str, np.ndarray], i: int, side: str):
    """The coal shape of side ``"a"`` or ``"b"`` of pair ``i`` of a :func:`sample` (for re-checks)."""
    t, s = int(r["t" + side][i]), r["s" + side][i]
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return coal.Sphere(float(s[0]))
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return coal.Capsule(float(s[0]), float(2 * s[1]))
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        return coal.Box(*(2.0 * np.asarray(s, dtype=float)))
    if t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return coal.Cylinder(float(s[0]), float(2 * s[1]))
    if t == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return coal.Ellipsoid(*np.asarray(s, dtype=float))
    v0, nv = int(r["v" + side + "0"][i]), int(r["v" + side + "n"][i])
    points = coal.StdVec_Vec3s()
    for x in r["mesh_verts"][v0 : v0 + nv]:
        points.append(x)
    return coal.ConvexBase.convexHull(points, False, "")

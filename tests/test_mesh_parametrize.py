"""Flat maps of mesh regions (meshmap.mesh.parametrize) and their distortion
(meshmap.mesh.distortion), on meshes of known surfaces made in tests/meshes.py.

Each figure is checked against an independent computation: exact unrollings of developable
meshes, the stereographic map of a sphere, geodesic distances on a sphere, singular values by
numpy's SVD, 3D lengths of flat lines traced through the triangles here.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import meshes as M
import numpy as np
import pytest

from meshmap.errors import ParameterError, UnknownNameError
from meshmap.mesh import parametrize as P
from meshmap.mesh.data import Mesh, Region
from meshmap.mesh.distortion import face_frames, face_jacobians, measure

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

R_CAP = 38.1


def unique_edges(faces):
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    return np.unique(e, axis=0)


def mean_edge(points, faces):
    e = unique_edges(faces)
    return float(np.mean(np.linalg.norm(points[e[:, 0]] - points[e[:, 1]], axis=1)))


def flat_signed_areas(faces, uv):
    a, b, c = uv[faces[:, 0]], uv[faces[:, 1]], uv[faces[:, 2]]
    return 0.5 * ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])


def pole_region(n_rings):
    v, f, theta, azimuth = M.sphere_cap(n_rings)
    face = int(np.flatnonzero(np.any(f == 0, axis=1))[0])
    bary = (f[face] == 0).astype(float)
    return M.region_of(v, f, center_face=face, bary=bary), theta, azimuth


@pytest.fixture(scope="module")
def cylinder():
    v, f, exact, smooth = M.half_cylinder()
    return v, f, exact, smooth, M.region_of(v, f)


@pytest.fixture(scope="module")
def noisy_cylinder():
    """A half cylinder (R = 1) whose radii carry 5 % noise, like a rough scan."""
    v, f, _, _ = M.half_cylinder(noise=0.05, seed=0)
    return v, f, M.region_of(v, f)


@pytest.fixture(scope="module")
def bumpy():
    v, f = M.height_field(41)
    return v, f, M.region_of(v, f, near=[0.0, 0.0, 0.0])


# --- distortion ---------------------------------------------------------------------------
def test_face_jacobians_recover_an_affine_map(rng):
    uv = rng.uniform(-1, 1, (40, 2))
    faces = M.disk_faces(uv)
    a = rng.normal(size=(3, 2))
    points = uv @ a.T + np.array([1.0, -2.0, 3.0])
    jac = face_jacobians(points, faces, uv)
    assert jac.shape == (len(faces), 3, 2)
    assert np.allclose(jac, a, atol=1e-10)


def _frames(points, faces, in_planes):
    """The faces' frames (the 2 x 2 path of the measures) or None (the 3 x 2 Jacobians)."""
    return face_frames(points, faces) if in_planes else None


@pytest.mark.parametrize("in_planes", [False, True])
def test_measure_matches_svd_per_face(rng, in_planes):
    v, f = M.height_field(9, amplitude=0.3)
    uv = v[:, :2] * np.array([1.3, 0.8]) + 0.02 * rng.normal(size=(len(v), 2))
    uv[0] = uv[10] + [0.3, -0.4]  # folds the faces round vertex 0
    d = measure(v, f, uv, _frames(v, f, in_planes))
    # independently: the affine map of each face by least squares, its SVD
    sig = []
    for face in f:
        e = uv[face[1:]] - uv[face[0]]
        p = v[face[1:]] - v[face[0]]
        jac = np.linalg.solve(e, p).T
        sig.append(np.linalg.svd(jac, compute_uv=False))
    s1, s2 = np.array(sig).T
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]),
                                axis=1)
    length = np.maximum(s1, 1 / s2) - 1
    assert d["length_max"] == pytest.approx(length.max(), rel=1e-9)
    assert d["length_mean"] == pytest.approx(np.sum(area * length) / area.sum(), rel=1e-9)
    assert d["conformal_max"] == pytest.approx(np.max(s1 / s2), rel=1e-9)
    assert d["conformal_mean"] == pytest.approx(np.sum(area * s1 / s2) / area.sum(), rel=1e-9)
    assert d["area_min"] == pytest.approx(np.min(s1 * s2), rel=1e-9)
    assert d["area_max"] == pytest.approx(np.max(s1 * s2), rel=1e-9)
    assert d["flipped"] == int(np.sum(flat_signed_areas(f, uv) <= 0)) > 0
    assert d["faces"] == len(f)


@pytest.mark.parametrize("in_planes", [False, True])
def test_measure_of_an_isometry_is_zero(in_planes):
    v, f = M.height_field(9, amplitude=0.0)
    d = measure(v, f, v[:, :2] @ np.array([[0.6, 0.8], [-0.8, 0.6]]), _frames(v, f, in_planes))
    assert d["length_max"] < 1e-12 and d["flipped"] == 0
    assert abs(d["conformal_max"] - 1) < 1e-12


@pytest.mark.parametrize("in_planes", [False, True])
def test_measure_counts_a_collapsed_face_as_flipped(in_planes):
    v, f = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]])
    d = measure(v, f, [[0, 0], [1, 0], [2, 0]], _frames(v, f, in_planes))
    assert d["flipped"] == 1 and d["length_max"] == math.inf


# --- isometric unrolling of developable meshes --------------------------------------------
@pytest.mark.parametrize("shape", ["half_cylinder", "cone_patch"])
@pytest.mark.parametrize("method", ["arap", "slim", "auto"])
def test_developable_mesh_is_unrolled_isometrically(shape, method):
    """The grid's quads are planar, so the mesh has an exact isometric unrolling of its own:
    ARAP and SLIM find it (to rounding, here, since their start is LSCM's exact map); the
    smooth surface's unrolling differs from it by the chords' shortfall."""
    v, f, exact, smooth = getattr(M, shape)()
    p = P.parametrize(M.region_of(v, f), method)
    size = float(np.linalg.norm(np.ptp(exact, axis=0)))
    assert np.max(np.abs(M.procrustes(p.uv, exact) - exact)) < 1e-9 * size
    lengths_3d, lengths_flat = M.edge_lengths(v, f), M.edge_lengths(p.uv, f)
    assert np.max(np.abs(lengths_flat / lengths_3d - 1)) < 1e-9
    assert p.distortion["length_max"] < 1e-9 and p.distortion["flipped"] == 0
    # the smooth unrolling: off by the difference between arcs and chords, at most the
    # total shortfall of the chords along the longest arc
    if shape == "half_cylinder":
        shortfall = math.pi - 30 * 2 * math.sin(math.pi / 60)
    else:
        rim = 3.0 * math.sin(math.radians(30)) * math.pi  # arc of the outer rim
        shortfall = rim - 30 * 2 * 3.0 * math.sin(math.radians(30)) * math.sin(math.pi / 60)
    off = np.max(np.linalg.norm(M.procrustes(p.uv, smooth) - smooth, axis=1))
    assert 0.25 * shortfall < off < shortfall


@pytest.mark.parametrize("shape", ["half_cylinder", "cone_patch"])
@pytest.mark.parametrize("solver", ["_arap_from", "_slim_from"])
def test_arap_and_slim_converge_from_tutte(shape, solver):
    """Started from Tutte's embedding (far from isometric: boundary on a circle), the
    iterations reach the exact unrolling to 1e-5 of the patch's size (measured: ARAP 1.4e-7
    to 1.8e-7 in 19-22 accelerated iterations, SLIM 4e-6 to 6e-6; the stopping rules are a
    step below 5e-8 and 1e-6 of the size)."""
    v, f, exact, _ = getattr(M, shape)()
    disk = P._check_disk(M.region_of(v, f))
    start = P._oriented(disk, P._tutte(disk))
    assert measure(v, f, start)["length_max"] > 1  # far from the answer
    uv, note = getattr(P, solver)(disk, start * P._arap_energy(disk, start)[1])
    size = float(np.linalg.norm(np.ptp(exact, axis=0)))
    assert "limit" not in note
    assert np.max(np.abs(M.procrustes(uv, exact) - exact)) < 1e-5 * size
    assert np.max(np.abs(M.edge_lengths(uv, f) / M.edge_lengths(v, f) - 1)) < 1e-4


@pytest.mark.parametrize("shape", ["half_cylinder", "cone_patch"])
def test_accelerated_arap_ends_where_plain_arap_converges(shape):
    """From Tutte's embedding, ARAP accelerated ends within 1e-6 of the size of where 400
    plain iterations converge, up to a rotation about the pin (ARAP's energy does not see
    it), in under half as many iterations as the plain ones need to move no vertex by more
    than the same step."""
    import igl

    v, f, _, _ = getattr(M, shape)()
    disk = P._check_disk(M.region_of(v, f))
    start = P._oriented(disk, P._tutte(disk))
    start = start * P._arap_energy(disk, start)[1]
    uv, note = P._arap_from(disk, start)
    accelerated = int(note.split()[0])

    pin = disk.center_vertices[:1].astype(np.int32)
    data = igl.ARAPData()
    data.max_iter = 1
    igl.arap_precomputation(disk.points, disk.faces, 2, pin, data)
    plain, plain_count = start.copy(), None
    for k in range(1, 401):
        new = igl.arap_solve(plain[pin], data, plain)
        if plain_count is None and np.max(np.abs(new - plain)) <= P.ARAP_STEP_TOL * disk.size:
            plain_count = k
        plain = new
    assert np.max(np.abs(M.procrustes(uv, plain) - plain)) < 1e-6 * disk.size
    assert plain_count is not None and accelerated < plain_count / 2, (accelerated, plain_count)


def test_accelerated_takes_plain_steps_when_a_combination_goes_astray():
    """An iteration that answers every combined point with a larger residual than the point
    before gets plain steps only, and still reaches its fixed point to the tolerance."""
    target = np.array([[1.0, 2.0], [3.0, -1.0], [0.5, 0.25]])
    start = np.zeros_like(target)
    plain_points, astray = [start], []

    def iterate(x):
        if any(np.array_equal(x, p) for p in plain_points):
            image = target + 0.5 * (x - target)
            plain_points.append(image)
            return image
        astray.append(x)
        return x + 10.0  # a residual of 10: larger than any so far

    uv, note = P._accelerated(iterate, start, 500, 1e-9)
    assert astray  # the combination was tried and refused
    assert np.max(np.abs(uv - target)) <= 2e-9  # residual below 1e-9 at a contraction of 0.5
    assert "limit" not in note


def test_accelerated_stops_where_the_map_is_not_finite():
    """An iteration that returns infinite coordinates stops the acceleration at once (no
    least-squares combination of infinite residuals), and says so."""
    calls = []

    def iterate(x):
        calls.append(1)
        return np.full_like(x, np.inf) if len(calls) > 2 else 0.5 * x

    uv, note = P._accelerated(iterate, np.ones((4, 2)), 500, 1e-9)
    assert len(calls) == 4 and not np.all(np.isfinite(uv))  # the fourth: the plain step
    assert note == "4 iterations, stopped where the map is not finite"


def test_slim_iterations_stop_where_the_map_is_not_finite():
    """SLIM's loop, the twin of ARAP's acceleration, stops at the first call that returns
    coordinates that are not finite (not after its 100 iterations), and says so."""
    calls = []

    def solve(uv):
        calls.append(1)
        return np.full_like(uv, np.nan) if len(calls) > 1 else 0.5 * uv

    uv, note = P._until_still(solve, np.ones((4, 2)), P.SLIM_MAX, 1e-9)
    assert len(calls) == 2 and not np.all(np.isfinite(uv))
    assert note == "2 iterations, stopped where the map is not finite"


def test_arap_start_is_picked_by_its_energy(cylinder):
    p = P.parametrize(cylinder[4], "arap")
    assert any("arap: started from lscm (ARAP energy" in n for n in p.notes)


# --- LSCM on half cylinders ---------------------------------------------------------------
def _bare_lscm(v, f, pins):
    import igl

    gap = float(np.linalg.norm(v[pins[0]] - v[pins[1]]))
    uv, _ = igl.lscm(v, f, np.asarray(pins), np.array([[0.0, 0.0], [gap, 0.0]]))
    return uv


def test_bare_lscm_is_exact_on_a_clean_half_cylinder(cylinder):
    """Measured: libigl's LSCM does not fold a clean grid of a half cylinder (the mesh is
    developable, so its conformal map is its isometric unrolling, up to a similarity), whatever
    the two pins."""
    import igl

    v, f, exact, _, _ = cylinder
    loop = igl.boundary_loop(f)
    for pins in ([loop[0], loop[len(loop) // 2]], [loop[0], loop[1]], [325, 326]):
        uv = _bare_lscm(v, f, pins)
        assert np.max(M.similarity_fit(uv, exact)) < 1e-9 * np.ptp(uv[:, 0])
        assert np.all(flat_signed_areas(f, uv) > 0)


def test_bare_lscm_folds_or_collapses_a_rough_half_cylinder(noisy_cylinder):
    """With 5 % noise on the radius, libigl's LSCM with its two pins at the centre flips faces,
    and with libigl's tutorial pins (two boundary vertices half the loop apart) collapses part
    of the region: its faces' area factors spread over hundreds of times (measured: 365)."""
    import igl

    v, f, region = noisy_cylinder
    centre_pins = P._check_disk(region).center_vertices[:2]
    uv = _bare_lscm(v, f, centre_pins)
    areas = flat_signed_areas(f, uv)
    assert 0 < np.sum(areas * np.sign(areas.sum()) <= 0) < 20
    loop = igl.boundary_loop(f)
    d = measure(v, f, _bare_lscm(v, f, [loop[0], loop[len(loop) // 2]]))
    assert d["area_max"] / d["area_min"] > 200


def test_meshmap_refuses_the_folded_lscm_and_auto_drops_it(noisy_cylinder):
    _, f, region = noisy_cylinder
    with pytest.raises(ParameterError, match=r"the lscm map folds the region \(\d+ of 1200 "
                                             r"faces flipped\); --map slim or --map auto"):
        P.parametrize(region, "lscm")
    p = P.parametrize(region, "auto")
    assert p.method in ("arap", "slim")
    assert p.distortion["flipped"] == 0 and p.distortion["boundary_crossings"] == 0
    assert np.all(flat_signed_areas(f, p.uv) > 0)
    assert p.distortion["length_mean"] < 0.2  # the noise itself: 5 % of R, 50 % of an edge
    lscm = p.distortion["candidates"]["lscm"]
    assert lscm["flipped"] > 0 and lscm["dropped"].startswith("folds")
    assert any(n.startswith("auto: lscm") and "dropped" in n for n in p.notes)


def test_slim_repairs_the_fold(noisy_cylinder):
    """SLIM does not start from the folded LSCM map, and leaves no face flipped."""
    region = noisy_cylinder[2]
    p = P.parametrize(region, "slim")
    assert p.distortion["flipped"] == 0
    assert not any("started from lscm" in n for n in p.notes)
    assert any(n.startswith("slim: started from") for n in p.notes)


# --- the sphere cap: LSCM is the stereographic map ------------------------------------------
def test_lscm_of_a_sphere_cap_is_stereographic_up_to_a_similarity():
    """LSCM (pins at the centre) against the stereographic map after the best similarity: the
    residual is below 0.1 mean edge length (measured: 0.073-0.074) and halves as the mesh is
    refined."""
    residuals = []
    for n_rings in (8, 16, 32):
        region, theta, azimuth = pole_region(n_rings)
        p = P.parametrize(region, "lscm")
        res = np.max(M.similarity_fit(p.uv, M.stereographic(theta, azimuth, R_CAP)))
        h = mean_edge(region.points, region.faces)
        assert res < 0.1 * h
        residuals.append(res)
    assert residuals[1] < 0.6 * residuals[0] and residuals[2] < 0.6 * residuals[1]


def test_boundary_pins_would_not_converge():
    """Why the pins are at the centre: with the two boundary vertices farthest apart pinned,
    libigl's LSCM stays 0.3 to 0.4 (0.4 % of the cap's width, 88) away from the stereographic
    map at every resolution (measured 0.343, 0.377, 0.371 for 8, 16, 32 rings)."""
    import igl

    residuals = []
    for n_rings in (8, 32):
        v, f, theta, azimuth = M.sphere_cap(n_rings)
        loop = igl.boundary_loop(f)
        far = np.linalg.norm(v[loop][:, None] - v[loop][None], axis=2)
        i, j = np.unravel_index(np.argmax(far), far.shape)
        uv = _bare_lscm(v, f, [loop[i], loop[j]])
        stereo = M.stereographic(theta, azimuth, R_CAP)
        residuals.append(np.max(M.similarity_fit(uv, stereo)))
        assert residuals[-1] > 0.003 * np.ptp(stereo[:, 0])
    assert residuals[1] > 0.8 * residuals[0]  # 4 times finer, not smaller


# --- the log map --------------------------------------------------------------------------
@pytest.mark.parametrize("n_rings", [8, 16, 32])
@pytest.mark.parametrize("where", ["pole", "inside a face"])
def test_logmap_radius_is_the_geodesic_distance(n_rings, where):
    """Geodesic polar coordinates: ``|uv| / scale`` (the map before the common scaling) is the
    geodesic distance to the centre within half a mean edge length h (measured: 0.20 h to
    0.23 h, rms 0.12 h to 0.14 h)."""
    if where == "pole":
        region, _, _ = pole_region(n_rings)
    else:
        v, f, _, _ = M.sphere_cap(n_rings)
        region = M.region_of(v, f, near=[0.0, 0.0, R_CAP])
    p = P.parametrize(region, "logmap")
    c = region.center / np.linalg.norm(region.center)
    geodesic = R_CAP * np.arccos(np.clip(region.points @ c / R_CAP, -1, 1))
    err = np.abs(np.hypot(*(p.uv / p.scale).T) - geodesic)
    h = mean_edge(region.points, region.faces)
    assert np.max(err) < 0.5 * h
    assert np.sqrt(np.mean(err ** 2)) < 0.25 * h
    assert any("logmap: the affine heat log map from the centre, made "
               + ("its vertex" if where == "pole" else "a vertex added inside its face") in n
               for n in p.notes)


@pytest.mark.parametrize("n_rings", [8, 16, 32])
def test_logmap_angle_is_the_azimuth(n_rings):
    """The polar angle is the azimuth plus a constant: the sideways error it makes (angle
    error times radius) is within 0.05 mean edge length (measured: 0.004 to 0.013)."""
    region, theta, azimuth = pole_region(n_rings)
    p = P.parametrize(region, "logmap")
    far = theta > 0
    turn = np.angle(np.exp(1j * (np.arctan2(p.uv[far, 1], p.uv[far, 0]) - azimuth[far])))
    turn = np.angle(np.exp(1j * (turn - np.angle(np.mean(np.exp(1j * turn))))))
    sideways = np.abs(turn) * R_CAP * theta[far]
    assert np.max(sideways) < 0.05 * mean_edge(region.points, region.faces)


@pytest.mark.parametrize("case", ["cap", "cylinder", "noisy cylinder", "bumpy"])
def test_logmap_is_a_candidate_of_auto(case, cylinder, noisy_cylinder, bumpy):
    """Why auto keeps the log map: on a sphere cap its length_mean is the least (measured:
    0.0725 against 0.0728 for SLIM, 16 rings); elsewhere it is over 1.3 times auto's
    choice (measured: 1.6 times on the rough half cylinder, 2.1 on the height field, and
    1.3e-4 against rounding on the clean half cylinder)."""
    region = {"cap": lambda: pole_region(16)[0], "cylinder": lambda: cylinder[4],
              "noisy cylinder": lambda: noisy_cylinder[2], "bumpy": lambda: bumpy[2]}[case]()
    p = P.parametrize(region, "auto")
    log = p.distortion["candidates"]["logmap"]["length_mean"]
    if case == "cap":
        assert p.method == "logmap"
        assert log < 1.01 * p.distortion["candidates"]["slim"]["length_mean"]
    else:
        assert p.method != "logmap" and log > 1.3 * p.distortion["length_mean"]


# --- lengths on a bumpy height field ------------------------------------------------------
def _length_3d(points, faces, uv, a, b):
    """3D length of the image of the flat segment a-b: its crossings with the flat edges
    mapped to 3D along their edges, its ends through their triangles' barycentrics; the image
    is straight between consecutive crossings."""
    e = unique_edges(faces)
    p, q = uv[e[:, 0]], uv[e[:, 1]]
    d, r = b - a, q - p
    det = d[0] * r[:, 1] - d[1] * r[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((p[:, 0] - a[0]) * r[:, 1] - (p[:, 1] - a[1]) * r[:, 0]) / det
        s = ((p[:, 0] - a[0]) * d[1] - (p[:, 1] - a[1]) * d[0]) / det
    hit = (det != 0) & (t > 0) & (t < 1) & (s >= 0) & (s <= 1)
    crossing = points[e[hit, 0]] + s[hit, None] * (points[e[hit, 1]] - points[e[hit, 0]])

    def locate(x):
        c0, c1, c2 = uv[faces[:, 0]], uv[faces[:, 1]], uv[faces[:, 2]]
        m = np.stack([c1 - c0, c2 - c0], axis=-1)
        l12 = np.linalg.solve(m, (x - c0)[..., None])[..., 0]
        bary = np.column_stack([1 - l12.sum(1), l12])
        k = int(np.argmax(bary.min(axis=1)))
        assert bary[k].min() > -1e-9, "the segment leaves the region"
        return bary[k] @ points[faces[k]]

    chain = np.vstack([locate(a), crossing[np.argsort(t[hit])], locate(b)])
    return float(np.sum(np.linalg.norm(np.diff(chain, axis=0), axis=1)))


@pytest.mark.parametrize("method", ["auto", "arap", "slim", "lscm"])
def test_lengths_along_flat_lines_on_a_bumpy_height_field(bumpy, method):
    """z = 0.05 sin(2x) cos(3y): twelve flat segments of length 1.2 through the map, at six
    angles and two offsets; their 3D lengths are within 2 % of the flat ones (measured: within
    0.18 % for ARAP, SLIM and auto, 0.31 % for LSCM)."""
    v, f, region = bumpy
    p = P.parametrize(region, method)
    ratios = []
    for angle in np.radians([0, 30, 60, 90, 120, 150]):
        d = np.array([math.cos(angle), math.sin(angle)])
        for offset in (0.0, 0.25):
            mid = offset * np.array([-d[1], d[0]])
            a, b = mid - 0.6 * d, mid + 0.6 * d
            ratios.append(_length_3d(v, f, p.uv, a, b) / 1.2)
    assert np.max(np.abs(np.array(ratios) - 1)) < 0.02


# --- the common frame: scale, orientation, rotation, centre ---------------------------------
def _frame_cases():
    cap, _, _ = pole_region(8)
    v, f = M.height_field(15)
    bumpy = M.region_of(v, f)
    inward = M.region_of(v, f[:, ::-1])  # the faces wound the other way: normals down
    cyl_v, cyl_f, _, _ = M.half_cylinder(16, 11)
    return {"cap": cap, "bumpy": bumpy, "bumpy wound inwards": inward,
            "cylinder": M.region_of(cyl_v, cyl_f)}


FRAME = _frame_cases()


@pytest.mark.parametrize("method", [*P.METHODS, "auto"])
@pytest.mark.parametrize("case", list(FRAME))
def test_common_frame(case, method):
    region = FRAME[case]
    p = P.parametrize(region, method)
    pts, f, uv = region.points, region.faces, p.uv
    assert p.kind == P.METHODS[p.method]
    # scale: total flat edge length equals total 3D edge length
    e = unique_edges(f)
    ratio = (np.sum(np.linalg.norm(uv[e[:, 0]] - uv[e[:, 1]], axis=1))
             / np.sum(np.linalg.norm(pts[e[:, 0]] - pts[e[:, 1]], axis=1)))
    assert abs(ratio - 1) < 1e-12
    assert abs(p.distortion["scale_check"] - 1) < 1e-12
    # every face counter-clockwise, seen from its normal's side
    assert np.all(flat_signed_areas(f, uv) > 0)
    # the centre at (0, 0)
    size = float(np.linalg.norm(np.ptp(pts, axis=0)))
    assert np.linalg.norm(region.center_bary @ uv[f[region.center_face]]) < 1e-12 * size
    # +u goes along world x projected onto the centre face's plane
    corner = f[region.center_face]
    jac = face_jacobians(pts[corner], [[0, 1, 2]], uv[corner])[0]
    n = np.cross(pts[corner[1]] - pts[corner[0]], pts[corner[2]] - pts[corner[0]])
    n /= np.linalg.norm(n)
    x = np.array([1.0, 0, 0]) - n[0] * n
    du = jac[:, 0] / np.linalg.norm(jac[:, 0])
    assert np.linalg.norm(du - x / np.linalg.norm(x)) < 1e-9
    # the orientation also holds in 3D: du x dv along the face's normal
    assert np.dot(np.cross(jac[:, 0], jac[:, 1]), n) > 0


def test_u_follows_world_y_when_x_is_near_the_normal():
    v, f = M.height_field(15)
    v = v[:, [2, 0, 1]]  # the field now stands on the y-z plane: its normal is near world x
    region = M.region_of(v, f)
    p = P.parametrize(region, "lscm")
    corner = f[region.center_face]
    jac = face_jacobians(v[corner], [[0, 1, 2]], p.uv[corner])[0]
    n = np.cross(v[corner[1]] - v[corner[0]], v[corner[2]] - v[corner[0]])
    n /= np.linalg.norm(n)
    y = np.array([0, 1.0, 0]) - n[1] * n
    assert np.linalg.norm(jac[:, 0] / np.linalg.norm(jac[:, 0]) - y / np.linalg.norm(y)) < 1e-9


def test_scale_is_the_factor_applied():
    region, _, _ = pole_region(8)
    p = P.parametrize(region, "lscm")
    disk = P._check_disk(region)
    raw = P._lscm(disk)
    # the raw map was pinned at the 3D gap of two centre vertices; the result is it scaled
    e = unique_edges(region.faces)
    raw_total = np.sum(np.linalg.norm(raw[e[:, 0]] - raw[e[:, 1]], axis=1))
    flat_total = np.sum(np.linalg.norm(p.uv[e[:, 0]] - p.uv[e[:, 1]], axis=1))
    assert p.scale * raw_total == pytest.approx(flat_total, rel=1e-12)


# --- auto ---------------------------------------------------------------------------------
def test_auto_keeps_the_least_length_mean_and_records_every_candidate(bumpy):
    p = P.parametrize(bumpy[2], "auto")
    table = p.distortion["candidates"]
    assert list(table) == list(P.AUTO)
    kept = {k: row["length_mean"] for k, row in table.items() if "dropped" not in row}
    assert p.method in kept and kept[p.method] <= min(kept.values()) * (1 + 1e-6)
    assert p.distortion["length_mean"] == table[p.method]["length_mean"]
    for name in P.AUTO:
        assert any(n.startswith(f"auto: {name} length_mean") for n in p.notes)
    assert f"auto: {p.method} chosen, the least length_mean" in p.notes


def test_auto_falls_back_on_the_least_bad_collapsed_map(bumpy, monkeypatch):
    """When every one-to-one map counts as collapsed (here by a threshold of 1, which any
    curved region exceeds), auto keeps the least length_mean of them and says so."""
    monkeypatch.setattr(P, "COLLAPSE", 1.0)
    p = P.parametrize(bumpy[2], "auto")
    assert "auto: every one-to-one map collapses part of the region" in p.notes
    table = p.distortion["candidates"]
    assert all(row.get("dropped") == "collapses" for row in table.values())
    assert p.distortion["length_mean"] <= min(r["length_mean"] for r in table.values()) * (
        1 + 1e-6)


def test_harmonic_is_fixed_on_a_circle_of_the_boundary_length(bumpy):
    """The raw harmonic map puts the boundary on a circle whose circumference is the
    boundary's 3D length."""
    disk = P._check_disk(bumpy[2])
    raw = P._harmonic(disk)
    loop = raw[disk.boundary]
    radius = np.linalg.norm(loop - loop.mean(axis=0), axis=1)
    b = disk.boundary
    length = np.sum(np.linalg.norm(disk.points[b] - disk.points[np.roll(b, -1)], axis=1))
    assert np.allclose(radius, length / (2 * math.pi), rtol=1e-9)


# --- regions that cannot be flattened -----------------------------------------------------
def _annulus():
    flat = M.disk_points(6)
    keep = np.hypot(flat[:, 0], flat[:, 1]) > 0.4
    flat = flat[keep]
    f = M.disk_faces(flat)
    centroid = flat[f].mean(axis=1)
    f = f[np.hypot(centroid[:, 0], centroid[:, 1]) > 0.45]
    return np.column_stack([flat, np.zeros(len(flat))]), f


def _region(v, f, center_face=0):
    v, f = np.asarray(v, float), np.asarray(f, np.int64)
    return Region(Mesh(v, f), np.arange(len(v)), f, v[f[center_face]].mean(axis=0),
                  center_face, np.full(3, 1 / 3))


def _cases():
    v, f = M.height_field(5)
    torus_v, torus_f = M.torus()
    two = np.vstack([f, f + len(v)]), np.vstack([v, v + [5.0, 0, 0]])
    nonmanifold_v = np.vstack([v, [[0.0, -0.5, 1.0]]])
    diagonal = f[0][[2, 0]]  # inside: shared by two faces already
    nonmanifold_f = np.vstack([f, [[diagonal[0], diagonal[1], len(v)]]])
    wound = f.copy()
    wound[3] = wound[3][::-1]
    degenerate_v = v.copy()
    degenerate_v[f[5][2]] = 0.5 * (v[f[5][0]] + v[f[5][1]])
    return {
        "unreferenced": (ValueError, r"the region has 1 unreferenced vertices",
                         _region(np.vstack([v, [[9.0, 9, 9]]]), f)),
        "closed": (ParameterError, (r"closed surface \(no boundary\): a closed surface needs "
                                    r"a cut or a region: give --center and --radius"),
                   _region(torus_v, torus_f)),
        "holes": (ParameterError, r"has 2 boundary loops \(holes\)", _region(*_annulus())),
        "pieces": (ParameterError, r"the region is in 2 pieces", _region(two[1], two[0])),
        "handle": (ParameterError, r"not a disk \(Euler characteristic -1: 1 handle\)",
                   _region(torus_v, torus_f[1:])),
        "non-manifold": (ParameterError, r"1 non-manifold edges",
                         _region(nonmanifold_v, nonmanifold_f)),
        "winding": (ParameterError, r"not consistently wound", _region(v, wound)),
        "degenerate": (ParameterError, r"1 faces of the region have no area",
                       _region(degenerate_v, f)),
    }


@pytest.mark.parametrize("case", list(_cases()))
@pytest.mark.parametrize("method", ["auto", "lscm"])
def test_regions_that_are_not_disks_are_refused_in_one_line(case, method):
    error, message, region = _cases()[case]
    with pytest.raises(error, match=message) as info:
        P.parametrize(region, method)
    assert "\n" not in str(info.value)


def test_unknown_method():
    with pytest.raises(UnknownNameError, match=r"unknown map 'abf' for a mesh \(maps: auto, "
                                               r"lscm, arap, slim, harmonic, logmap\)"):
        P.parametrize(FRAME["cap"], "abf")


def test_a_solver_that_fails_is_refused_by_name_and_dropped_by_auto(bumpy, monkeypatch):
    """A numerical failure inside a solver (here SuperLU finding the log map's matrix
    singular) is a one-line error when the map is asked for by name, and auto goes on
    without that map, saying why."""
    import scipy.sparse.linalg

    def singular(*args, **kwargs):
        raise RuntimeError("Factor is exactly singular")

    monkeypatch.setattr(scipy.sparse.linalg, "splu", singular)
    with pytest.raises(ParameterError, match=r"^the logmap map of the region failed \(Factor is "
                                             r"exactly singular\): try another --map$"):
        P.parametrize(bumpy[2], "logmap")
    p = P.parametrize(bumpy[2], "auto")
    assert p.distortion["candidates"]["logmap"] == {"dropped": "Factor is exactly singular"}
    assert "auto: logmap dropped: Factor is exactly singular" in p.notes


def test_boundary_crossings_are_counted():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert P._boundary_crossings(square) == 0
    bow = np.array([[0, 0], [1, 1], [1, 0], [0, 1]], float)  # a figure of eight
    assert P._boundary_crossings(bow) == 1
    # a star polygon {7/3}: every segment crosses the four it is not next to or parallel to
    turn = np.arange(7) * 3 * 2 * math.pi / 7
    assert P._boundary_crossings(np.column_stack([np.cos(turn), np.sin(turn)])) == 14


def test_near_pairs_are_those_of_a_kd_tree():
    """The candidate segments of the crossing count: the same pairs as scipy's
    cKDTree.query_pairs, on random sets with ties (rounded points) and repeated points."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(0)
    for trial in range(200):
        n = int(rng.integers(0, 200))
        pts = rng.normal(size=(n, 2)) * rng.uniform(0.1, 10)
        if trial % 3 == 0:
            pts = np.round(pts, 1)
        radius = float(rng.uniform(0.01, 3))
        i, j = P._near_pairs(pts, radius)
        ours = sorted(zip(i.tolist(), j.tolist()))
        theirs = sorted(map(tuple, cKDTree(pts).query_pairs(
            radius, output_type="ndarray").tolist())) if n else []
        assert ours == theirs


# --- the benchmark's cases ----------------------------------------------------------------
def test_benchmark_cases_are_right_at_a_small_size():
    """bench_mesh_maps.py times these calls at 225 x 225: here at 21 x 21, each result is a
    one-to-one map with its lengths kept, and the pipeline's lscm is igl.lscm alone up to the
    similarity of the normalisation."""
    import bench_mesh_maps as bench

    out = bench.run(21, 1, bench.METHODS)
    region, results = out["region"], out["results"]
    assert len(region.faces) == 2 * 20 * 20
    for name in bench.METHODS:
        d = results[name].distortion
        assert d["flipped"] == 0 and abs(d["scale_check"] - 1) < 1e-12, name
    bare = results["igl.lscm alone"]
    ours = results["lscm"].uv
    assert np.max(M.similarity_fit(bare, ours)) < 1e-12 * np.ptp(ours[:, 0])
    assert results["auto"].distortion["length_mean"] < 0.01
    # the two bare log maps: meshmap's is the pipeline's before its normalisation, and
    # potpourri3d's the same map but at the boundary (measured: median gap 1e-4 of an edge)
    logmap = results["logmap"].uv
    ours = results["log_map alone"][:len(logmap)]
    assert np.max(M.similarity_fit(ours, logmap)) < 1e-12 * np.ptp(logmap[:, 0])
    theirs = results["pp3d log map"][:len(logmap)]
    gap = np.linalg.norm(M.procrustes(theirs, ours) - ours, axis=1)
    h = float(np.mean(M.edge_lengths(region.points, region.faces)))
    assert np.median(gap) < 0.01 * h and np.max(gap) < 2 * h

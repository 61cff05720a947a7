"""Several surfaces in one mesh or scan: split it into smooth regions and fit each.

A CAD part is faces, holes, bosses and fillets; ``meshmap fit part.stl --segments`` finds its
smooth regions and fits a surface to each (:func:`segment_mesh`, :func:`segment_cloud`).

**Meshes** (:func:`mesh_regions`). Two triangles sharing an edge are in one region when the
angle between their normals is below ``angle`` (:data:`MESH_ANGLE`, 30 degrees, ``--angle``):
the facets of a tessellated cylinder or fillet meet at ``360 / segments`` degrees (15 for 24
segments, 22.5 for 16), a CAD edge at the angle between its faces (90 for a hole's rim, 45
for a chamfer). So a cylinder cut into 13 or more segments stays one region and an edge
sharper than 30 degrees splits; lower ``angle`` to split shallower edges (a curved surface
must then be tessellated more finely than ``angle``), raise it for a coarser tessellation.
Regions are connected sets of faces; vertices closer than :data:`WELD` times the mesh's size
count as one (some CAD exports repeat a vertex with a last-digit difference, which would
cut a face in two). Surfaces that meet tangentially (a fillet and the faces it rounds) are
one region: no angle tells them apart.

**Clouds** (:func:`cloud_regions`). Normals and surface variation ``l0 / (l0 + l1 + l2)``
(the eigenvalues of each point's neighbourhood covariance, Open3D's
``estimate_covariances`` over its :data:`COVARIANCE_NEIGHBOURS` nearest points) say where the
cloud is smooth: a point is smooth when its variation is at most :data:`SMOOTH_VARIATION`, or
when its variation times the square of its neighbourhood's reach (what noise alone gives,
the same in dense and sparse parts) is at most :data:`VARIATION` times the cloud's median of
it. Smooth points grow into regions through the graph of each point's :data:`NEIGHBOURS`
nearest (scipy's ``cKDTree``) while neighbours' normals agree within ``angle``
(:data:`CLOUD_ANGLE`, unoriented normals). The points near an edge (not smooth: their
neighbourhood straddles it) join the region of the neighbour whose normal agrees best, so an
edge does not bridge two regions. This is region growing (Rabbani et al. 2006) done at once
as connected components of the graph, not point by point. A cloud of more than
:data:`REGION_POINTS` points is grown on that many of them (seeded), each other point taking
the region of its nearest. Limits: noise over about a third of the points' spacing blurs
edges into one region; a curved surface needs some 30 points around a circle of its radius
to be smooth.

**Fitting a region** (:func:`fit_region`) runs :func:`meshmap.fitting.fit`:

* a mesh region's type is chosen on :data:`SAMPLES` points sampled uniformly by area on its
  faces, not on its vertices: CAD vertices crowd where the outline is curved and sit only on
  the edges of long facets (a short hole's vertices lie on two circles, which a cylinder, a
  hyperboloid and a cone all pass through), the faces cover the surface;
* samples of flat facets lie on chords, inside the designed surface (a 24-segment hole's
  facets sag 0.86 % of its radius), while CAD places the vertices on it. So the chosen
  family is then refined on the region's vertices (orthogonal distance, trimmed:
  :func:`meshmap.fitting.refine.refine_trimmed`), and that refinement is kept when the
  vertices fit it closer than the samples fit theirs, i.e. when the vertices are on a
  surface of the family and the facets are its chords. A scanned mesh's vertices are
  noisy: there the samples' fit stands. ``fitted_on`` says which.
* a cloud region is fitted on its points.

Mesh regions with fewer than :data:`MIN_FACES` faces are listed but not fitted unless flat (a
plane is fitted to any flat region): a strip of a few facets does not determine a curved
surface. Cloud regions with fewer than :data:`MIN_POINTS` points, or :data:`MIN_SHARE` of the
cloud, are listed but not fitted.

Each :class:`Segment` has its index (largest first: by area for a mesh, by points for a
cloud), family, parameters, pose (centre, axis), size, RMS and count; :func:`nearest_segment`
picks the one under a point.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from meshmap.errors import InputError, ParameterError

Array = np.ndarray

__all__ = ["CLOUD_ANGLE", "MESH_ANGLE", "Segment", "Segments", "cloud_regions", "fit_region",
           "mesh_regions", "nearest_segment", "segment_cloud", "segment_mesh"]

#: Default largest angle (degrees) between the normals of two joined faces of a mesh.
MESH_ANGLE = 30.0
#: Default largest angle (degrees) between the normals of two joined neighbours of a cloud.
CLOUD_ANGLE = 30.0
#: Range of ``angle`` (degrees, exclusive of 0 and of 180).
ANGLE_RANGE = (0.0, 180.0)
#: Vertices nearer than this fraction of the mesh's size are one vertex for connectivity.
WELD = 1e-9
#: Area-weighted samples on a mesh region's faces, for choosing its type (of a flat
#: region, whose plane any few points fix, FLAT_SAMPLES).
SAMPLES = 4000
FLAT_SAMPLES = 500
#: Curved regions with fewer faces (mesh) or points (cloud) are listed, not fitted.
MIN_FACES = 8
MIN_POINTS = 200
#: ... and cloud regions with less than this share of the cloud's points.
MIN_SHARE = 0.002
#: A region is flat when every vertex is within this fraction of the region's size of the
#: plane through them.
FLAT = 1e-9
#: Neighbours of each cloud point in the growing graph, and in its covariance (normal and
#: variation): twice as many, so that the points whose normals an edge bends (within the
#: graph's reach of it) are within the covariance's reach and not smooth.
NEIGHBOURS = 16
COVARIANCE_NEIGHBOURS = 32
#: Points per chunk of the neighbour search (bounds the memory of the gathers).
CHUNK = 200_000
#: Regions of a larger cloud are found on this many of its points (seeded), the others
#: taking the region of their nearest: a dense scan's neighbourhoods are then wide enough
#: for its noise, and the search is bounded.
REGION_POINTS = 200_000
#: A cloud point is smooth when its surface variation is at most SMOOTH_VARIATION, or
#: VARIATION times the cloud's median where noise raises it everywhere (a point on a
#: 90-degree edge has about 0.1, on a noise-free plane 0, on a cylinder of radius r sampled
#: at spacing d about (d / r)^2 / 10: a curved surface needs some 30 points around a circle
#: of its radius to be smooth). Above 0.005 the normals bent near a 60-degree edge chain
#: its two sides into one region.
SMOOTH_VARIATION = 0.005
VARIATION = 2.0


@dataclass
class Segment:
    """One smooth region and its fit.

    Attributes
    ----------
    index : int
        Position in the list (0 the largest).
    faces : (k,) int or None
        The mesh faces of the region (None for a cloud).
    points : (k,) int or None
        The cloud points of the region (None for a mesh).
    area : float or None
        Total area of the faces (mesh).
    fit : Fit or None
        The fitted surface (:class:`meshmap.fitting.Fit`); None when the region was not
        fitted (``skipped`` says why).
    fitted_on : str
        ``"vertices"`` (refined on the region's vertices), ``"face samples"`` or ``"points"``.
    skipped : str or None
        Why the region was not fitted.
    """

    index: int
    faces: Array | None = None
    points: Array | None = None
    area: float | None = None
    count: int = 0
    fit: object | None = None
    fitted_on: str = ""
    skipped: str | None = None
    notes: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        """JSON-ready summary: index, type, family, params, center, axis, area or points,
        RMS, faces or points count, and what the fit used."""
        out: dict = {"index": self.index}
        if self.faces is not None:
            out.update(faces=len(self.faces), area=self.area)
        else:
            out.update(points=int(self.count))
        f = self.fit
        if f is None:
            out.update(type=None, family=None, params=None, center=None, axis=None, rms=None,
                       skipped=self.skipped)
            return out
        out.update(type=f.type, family=f.family, params=dict(f.params),
                   center=[float(c) for c in f.surface.center],
                   axis=[float(c) for c in f.surface.rotation[:, 2]],
                   rms=f.rms, fitted_on=self.fitted_on)
        return out


@dataclass
class Segments:
    """The regions of a mesh or cloud, largest first.

    Attributes
    ----------
    segments : list of Segment
    labels : (f,) or (n,) int
        Each face's (mesh) or point's (cloud) segment index; -1 for cloud points in no
        region.
    kind : str
        ``"mesh"`` or ``"cloud"``.
    angle : float
        The angle used (degrees).
    """

    segments: list[Segment]
    labels: Array
    kind: str
    angle: float

    def as_list(self) -> list[dict]:
        """Every segment's :meth:`Segment.as_dict`."""
        return [s.as_dict() for s in self.segments]


# --------------------------------------------------------------------------------------------
# regions
# --------------------------------------------------------------------------------------------


def check_angle(angle: object, what: str = "--angle") -> float:
    """``angle`` as a float in (0, 180) degrees, or a one-line :class:`ParameterError`."""
    try:
        value = float(angle)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be a number of degrees, got {angle!r}") from None
    if not (ANGLE_RANGE[0] < value < ANGLE_RANGE[1]):
        raise ParameterError(f"{what} must be between 0 and 180 degrees (exclusive), got"
                             f" {angle!r}")
    return value


def _components(n: int, a: Array, b: Array) -> Array:
    """Connected components of the graph on ``n`` nodes with edges ``a[i] -- b[i]``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    g = coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(n, n))
    return connected_components(g, directed=False)[1]


def _welded(vertices: Array) -> Array:
    """Each vertex's representative: vertices within :data:`WELD` of the size are one."""
    from scipy.spatial import cKDTree

    size = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    pairs = cKDTree(vertices).query_pairs(WELD * size, output_type="ndarray")
    if len(pairs) == 0:
        return np.arange(len(vertices))
    comp = _components(len(vertices), pairs[:, 0], pairs[:, 1])
    first = np.full(comp.max() + 1, len(vertices))
    np.minimum.at(first, comp, np.arange(len(vertices)))
    return first[comp]


def face_adjacency(faces: Array, vertices: Array | None = None) -> Array:
    """Pairs of faces sharing an edge: ``(m, 2)`` int (edges used by exactly two faces).

    With ``vertices``, vertices within :data:`WELD` of the mesh's size count as one.
    """
    faces = np.asarray(faces, dtype=np.int64)
    if vertices is not None:
        faces = _welded(np.asarray(vertices, dtype=np.float64))[faces]
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    owner = np.repeat(np.arange(len(faces)), 3)
    key = e[:, 0] * (int(faces.max()) + 1 if len(faces) else 1) + e[:, 1]
    order = np.argsort(key, kind="stable")
    key, owner = key[order], owner[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    counts = np.diff(np.r_[starts, len(key)])
    two = starts[counts == 2]
    pairs = np.stack([owner[two], owner[two + 1]], axis=1)
    return pairs[pairs[:, 0] != pairs[:, 1]]


def face_normals(vertices: Array, faces: Array) -> tuple[Array, Array]:
    """Unit normals (by the winding) and areas of the faces."""
    v = np.asarray(vertices, dtype=np.float64)
    a, b, c = (v[faces[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    twice = np.linalg.norm(cross, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        normals = cross / twice[:, None]
    return normals, 0.5 * twice


def mesh_regions(vertices: ArrayLike, faces: ArrayLike, angle: float = MESH_ANGLE) -> Array:
    """Smooth regions of a triangle mesh, by dihedral angle and connectivity.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (f, 3) int
        Consistently wound triangles (as :func:`meshmap.mesh.io.read_mesh` gives them).
    angle : float
        Two faces sharing an edge are joined when the angle between their normals is below
        this (degrees; :data:`MESH_ANGLE`).

    Returns
    -------
    labels : (f,) int
        Each face's region, numbered 0, 1, ... from the largest region by area.

    Examples
    --------
    >>> import numpy as np
    >>> v = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [0, 1, 1]]
    >>> f = [[0, 1, 2], [0, 2, 3], [0, 3, 5], [0, 5, 4]]  # a square floor, a square wall
    >>> mesh_regions(v, f).tolist()
    [0, 0, 1, 1]
    """
    angle = check_angle(angle, "angle")
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    normals, area = face_normals(v, f)
    pairs = face_adjacency(f, v)
    cos = np.einsum("ij,ij->i", normals[pairs[:, 0]], normals[pairs[:, 1]])
    join = cos > math.cos(math.radians(angle))  # NaN normals (no area) join nothing
    labels = _components(len(f), pairs[join, 0], pairs[join, 1])
    return _by_size(labels, area)


def _by_size(labels: Array, weight: Array) -> Array:
    """Relabel so that region 0 has the largest total weight (ties: first appearance)."""
    ok = labels >= 0
    k = int(labels.max()) + 1 if ok.any() else 0
    total = np.bincount(labels[ok], weight[ok], minlength=k)
    rank = np.empty(k, dtype=np.int64)
    rank[np.argsort(-total, kind="stable")] = np.arange(k)
    return np.where(ok, rank[np.where(ok, labels, 0)], -1)


def cloud_normals(points: Array, neighbours: int = NEIGHBOURS) -> tuple[Array, Array]:
    """Unit normals (unoriented) and surface variation of each point, from Open3D's
    covariances of its ``neighbours`` nearest points."""
    from meshmap._open3d import open3d

    o3d = open3d()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pcd.estimate_covariances(o3d.geometry.KDTreeSearchParamKNN(neighbours))
    cov = np.asarray(pcd.covariances)
    w, vec = np.linalg.eigh(cov)
    total = w.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        variation = np.where(total > 0, np.clip(w[:, 0], 0, None) / total, 0.0)
    return vec[:, :, 0], variation


def cloud_regions(points: ArrayLike, angle: float = CLOUD_ANGLE,
                  neighbours: int = NEIGHBOURS, seed: int = 0) -> Array:
    """Smooth regions of a point cloud, by normals and region growing.

    Parameters
    ----------
    points : (n, 3) float
    angle : float
        Neighbours are joined when their (unoriented) normals are within this (degrees;
        :data:`CLOUD_ANGLE`).
    neighbours : int
        Nearest points of each point (normals and the growing graph).
    seed : int
        Seed of the subsample of a cloud over :data:`REGION_POINTS` points.

    Returns
    -------
    labels : (n,) int
        Each point's region, 0 the one with the most points; -1 for points in no region
        (an edge point with no smooth neighbour that agrees).
    """
    angle = check_angle(angle, "angle")
    from scipy.spatial import cKDTree

    p = np.asarray(points, dtype=np.float64)
    if len(p) > REGION_POINTS:
        rng = np.random.default_rng(seed)
        pick = np.sort(rng.choice(len(p), REGION_POINTS, replace=False))
        sub = _grow(p[pick], angle, neighbours)
        labels = np.full(len(p), -1, dtype=np.int64)
        labels[pick] = sub
        rest = np.setdiff1d(np.arange(len(p)), pick, assume_unique=True)
        tree = cKDTree(p[pick])
        for start in range(0, len(rest), CHUNK):
            chunk = rest[start:start + CHUNK]
            labels[chunk] = sub[tree.query(p[chunk], workers=-1)[1]]
        return _by_size(labels, np.ones(len(p)))
    return _grow(p, angle, neighbours)


def _grow(p: Array, angle: float, neighbours: int) -> Array:
    """:func:`cloud_regions` on all of ``p`` (at most :data:`REGION_POINTS` points)."""
    from scipy.spatial import cKDTree

    n = len(p)
    k = min(neighbours, n - 1)
    if k < 3:
        raise InputError(f"{n} points are too few to find regions in")
    kc = min(COVARIANCE_NEIGHBOURS * k // NEIGHBOURS, n - 1)
    normals, variation = cloud_normals(p, kc + 1)
    dist, nb = cKDTree(p).query(p, kc + 1, workers=-1)
    nb = nb[:, 1:k + 1]
    # noise gives a variation of about sigma^2 / h^2 (h the neighbourhood's reach): scaled by
    # h^2 it is the same wherever the scan is denser or sparser
    noise = variation * dist[:, -1] ** 2
    smooth = (variation <= SMOOTH_VARIATION) | (noise <= VARIATION * float(np.median(noise)))
    cos_min = math.cos(math.radians(angle))
    agree = np.abs(np.einsum("ik,ijk->ij", normals, normals[nb])) >= cos_min
    link = agree & smooth[:, None] & smooth[nb]
    rows = np.broadcast_to(np.arange(n)[:, None], nb.shape)
    labels = _components(n, rows[link], nb[link])
    labels = np.where(smooth, labels, -1)
    # edge points join the region of the smooth neighbour whose normal agrees best, so that
    # an edge does not bridge the regions on its two sides
    edge = np.flatnonzero(~smooth)
    if len(edge):
        cand = nb[edge]
        score = np.abs(np.einsum("ik,ijk->ij", normals[edge], normals[cand]))
        score = np.where(smooth[cand] & (score >= cos_min), score, -1.0)
        best = np.argmax(score, axis=1)
        got = score[np.arange(len(edge)), best] >= 0
        labels[edge[got]] = labels[cand[np.arange(len(edge)), best][got]]
    return _by_size(labels, np.ones(n))


# --------------------------------------------------------------------------------------------
# fitting
# --------------------------------------------------------------------------------------------


def sample_faces(vertices: Array, faces: Array, n: int, rng: np.random.Generator) -> Array:
    """``n`` points uniform by area on the triangles."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    total = float(area.sum())
    if not 0 < total < math.inf:
        raise InputError("the faces have no area to sample")
    which = rng.choice(len(faces), size=n, p=area / total)
    u, w = rng.random(n), rng.random(n)
    flip = u + w > 1
    u, w = np.where(flip, 1 - u, u), np.where(flip, 1 - w, w)
    return a[which] + u[:, None] * (b - a)[which] + w[:, None] * (c - a)[which]


def _flat(p: Array) -> bool:
    """Whether points lie on one plane, to :data:`FLAT` of their spread."""
    q = p - p.mean(axis=0)
    s = np.linalg.svd(q, compute_uv=False)
    size = float(np.linalg.norm(np.ptp(p, axis=0)))
    return len(p) >= 3 and s[1] > 0 and s[-1] / math.sqrt(len(p)) <= FLAT * max(size, 1e-300)


def _family(label: str):
    from meshmap.fitting.rules import FAMILIES

    return next(f for f in FAMILIES if f.label == label)


def refine_on(result, points: Array):
    """``result`` (a :class:`~meshmap.fitting.Fit`) refined on ``points`` with its family
    fixed, or None when the refinement fails; the returned fit's inliers, RMS and threshold
    are those of ``points``."""
    from meshmap.build import make_surface
    from meshmap.fitting.families import Model
    from meshmap.fitting.pipeline import (
        PRECISION_ULPS,
        Fit,
        canonical,
        coordinate_precision,
        surface_distances,
    )
    from meshmap.fitting.refine import FLOOR, inlier_threshold, refine_trimmed

    fam = _family(result.family)
    if len(points) < fam.dof + 2:
        return None
    c0 = points.mean(axis=0)
    s = float(np.sqrt(np.mean(np.sum((points - c0) ** 2, axis=1))))
    if not s > 0:
        return None
    q = (points - c0) / s
    surface = result.surface
    model = Model(fam, fam.scaled(dict(surface.shape.params), 1.0 / s),
                  np.array(surface.rotation, dtype=np.float64), (surface.center - c0) / s)
    floor = max(FLOOR, PRECISION_ULPS * coordinate_precision(points) / s)
    try:
        with np.errstate(all="ignore"):
            model, r, inl = refine_trimmed(model, q, np.ones(len(q), dtype=bool), rounds=5,
                                           max_nfev=60, floor=floor)
            if np.count_nonzero(inl) < fam.dof + 2:
                return None
            model = canonical(model, q[inl])
            params = fam.scaled(model.params, s)
            refined = make_surface(fam.kind, fam.output_params(params),
                                   rotation=model.rotation, center=c0 + s * model.center)
    except (ParameterError, InputError, ArithmeticError, ValueError):
        return None
    r = surface_distances(refined, points)
    threshold = inlier_threshold(r / s, floor) * s
    inliers = np.abs(r) <= threshold
    rms = float(np.sqrt(np.mean(r[inliers] ** 2)))
    reported = {k: float(v) for k, v in fam.output_params(params).items()}
    return Fit(refined, fam.label, reported, rms, inliers, threshold, result.candidates)


def fit_region(vertices: Array, faces: Array | None = None, *, seed: int = 0,
               samples: int = SAMPLES):
    """Fit one region: a mesh region (``faces`` given) or cloud points (``vertices`` only).

    Parameters
    ----------
    vertices : (n, 3) float
        The region's vertices (mesh) or points (cloud).
    faces : (k, 3) int, optional
        The region's triangles, indexing ``vertices``.
    seed : int
        Seed of the face sampling and of the fit.
    samples : int
        Area-weighted samples of a mesh region's faces.

    Returns
    -------
    fit : Fit
    fitted_on : str
        ``"vertices"``, ``"face samples"`` or ``"points"`` (see the module documentation).
    """
    from meshmap.fitting.pipeline import fit

    kind = "plane" if _flat(vertices) else None
    if faces is None:
        return fit(vertices, type=kind, seed=seed), "points"
    # a flat region's plane is fixed by any few of its points: fewer samples, same plane
    cloud = sample_faces(vertices, faces, FLAT_SAMPLES if kind else samples,
                         np.random.default_rng(seed))
    return fit_face_samples(cloud, vertices[np.unique(faces)], seed=seed, type=kind)


def fit_face_samples(cloud: Array, vertices: Array, *, seed: int = 0, type: str | None = None,
                     progress=None):
    """Fit a mesh by samples of its faces, refined on its vertices where they fit closer.

    Parameters
    ----------
    cloud : (m, 3) float
        Area-weighted samples of the faces (:func:`sample_faces`).
    vertices : (n, 3) float
        The vertices the faces use.
    seed : int
        Seed of the fit.
    type : str, optional
        The family; default: chosen by the fit.
    progress : callable, optional
        The fit's progress callback.

    Returns
    -------
    fit : Fit
    fitted_on : str
        ``"vertices"`` (the refinement on the vertices is kept: they fit closer than the
        samples, as a CAD mesh's do) or ``"face samples"``.
    """
    from meshmap.fitting.pipeline import fit, surface_distances

    first = fit(cloud, type=type, seed=seed, progress=progress)
    refined = refine_on(first, vertices)
    if refined is not None:
        r = surface_distances(first.surface, vertices)
        if refined.rms <= first.rms and np.count_nonzero(refined.inliers) == len(vertices) \
                or refined.rms <= 0.5 * float(np.sqrt(np.mean(r ** 2))):
            return refined, "vertices"
    return first, "face samples"


def segment_mesh(vertices: ArrayLike, faces: ArrayLike, *, angle: float = MESH_ANGLE,
                 seed: int = 0, min_faces: int = MIN_FACES, samples: int = SAMPLES,
                 progress: Callable[[str, int, int], None] | None = None) -> Segments:
    """Split a mesh into smooth regions (:func:`mesh_regions`) and fit each.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (f, 3) int
        Consistently wound triangles.
    angle : float
        :func:`mesh_regions`' angle (degrees).
    seed : int
        Seed of each region's samples and fit.
    min_faces : int
        Curved regions with fewer faces are listed, not fitted.
    samples : int
        Area-weighted samples per region (:func:`fit_region`).
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    Segments
        Largest (by area) first.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    labels = mesh_regions(v, f, angle)
    _, area = face_normals(v, f)
    k = int(labels.max()) + 1
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(k + 1))
    report = progress or (lambda stage, done, total: None)
    out = []
    for i in range(k):
        report("fitting segments", i, k)
        idx = order[bounds[i]:bounds[i + 1]]
        seg = Segment(i, faces=idx, area=float(area[idx].sum()), count=len(idx))
        used, local = np.unique(f[idx], return_inverse=True)
        pts = v[used]
        if len(idx) < min_faces and not _flat(pts):
            seg.skipped = f"{len(idx)} faces, under {min_faces}: too few to fit a curved surface"
        else:
            try:
                seg.fit, seg.fitted_on = fit_region(pts, local.reshape(-1, 3), seed=seed,
                                                    samples=samples)
            except (InputError, ParameterError) as err:
                seg.skipped = str(err)
        out.append(seg)
    report("fitting segments", k, k)
    return Segments(out, labels, "mesh", float(angle))


def segment_cloud(points: ArrayLike, *, angle: float = CLOUD_ANGLE, seed: int = 0,
                  min_points: int | None = None, neighbours: int = NEIGHBOURS,
                  progress: Callable[[str, int, int], None] | None = None) -> Segments:
    """Split a point cloud into smooth regions (:func:`cloud_regions`) and fit each.

    Parameters
    ----------
    points : (n, 3) float
    angle : float
        :func:`cloud_regions`' angle (degrees).
    seed : int
        Seed of each fit.
    min_points : int, optional
        Regions with fewer points are listed, not fitted (default: :data:`MIN_POINTS`, or
        :data:`MIN_SHARE` of the cloud if more).
    neighbours : int
        :func:`cloud_regions`' neighbours.
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    Segments
        Most points first; points in no region have label -1.
    """
    p = np.asarray(points, dtype=np.float64)
    report = progress or (lambda stage, done, total: None)
    report("finding regions", 0, 1)
    labels = cloud_regions(p, angle, neighbours, seed)
    if min_points is None:
        min_points = max(MIN_POINTS, math.ceil(MIN_SHARE * len(p)))
    k = int(labels.max()) + 1
    ok = labels >= 0
    order = np.flatnonzero(ok)[np.argsort(labels[ok], kind="stable")]
    bounds = np.searchsorted(labels[order], np.arange(k + 1))
    out = []
    for i in range(k):
        report("fitting segments", i, k)
        idx = order[bounds[i]:bounds[i + 1]]
        seg = Segment(i, points=idx, count=len(idx))
        if len(idx) < min_points:
            seg.skipped = f"{len(idx)} points, under {min_points}: too few to fit"
        else:
            try:
                seg.fit, seg.fitted_on = fit_region(p[idx], seed=seed)
            except (InputError, ParameterError) as err:
                seg.skipped = str(err)
        out.append(seg)
    report("fitting segments", k, k)
    return Segments(out, labels, "cloud", float(angle))


def nearest_segment(segments: Segments, point: ArrayLike, vertices: ArrayLike,
                    faces: ArrayLike | None = None) -> tuple[Segment, float, int]:
    """The segment under a point: that of the nearest face (mesh) or nearest point (cloud).

    Parameters
    ----------
    segments : Segments
    point : (3,) float
    vertices : (n, 3) float
        The mesh's vertices, or the cloud.
    faces : (f, 3) int, optional
        The mesh's faces (None for a cloud).

    Returns
    -------
    segment : Segment
    distance : float
        From ``point`` to the nearest face or point.
    which : int
        The index of that face or point.
    """
    x = np.asarray(point, dtype=np.float64).reshape(1, 3)
    if faces is not None:
        from meshmap.mesh.closest import ClosestPoints

        near = ClosestPoints(vertices, faces).query(x)
        which, dist = int(near.face[0]), float(near.distance[0])
    else:
        from scipy.spatial import cKDTree

        labels = segments.labels
        pts = np.asarray(vertices, dtype=np.float64)
        if not (labels >= 0).any():
            raise ParameterError("no point of the cloud is in a segment")
        tree = cKDTree(pts[labels >= 0])
        dist, j = tree.query(x[0])
        which = int(np.flatnonzero(labels >= 0)[j])
        dist = float(dist)
    return segments.segments[int(segments.labels[which])], dist, which

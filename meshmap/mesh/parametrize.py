"""Flat maps of a mesh region: LSCM, ARAP, SLIM, harmonic and the geodesic log map.

:func:`parametrize` checks that the region is a topological disk, runs a method (libigl for the
first four, :mod:`meshmap.mesh.logmap` for the log map), and puts every map in the same frame:

* **scale**: multiplied by ``s = sum of 3D edge lengths / sum of flat edge lengths`` over the
  region's edges (each edge once), so the total edge length is kept: the 3D-length-weighted
  mean of the edges' length ratios flat/3D is exactly 1;
* **orientation**: mirrored (``v -> -v``) when needed so that every face is counter-clockwise
  in the flat plane seen from the side its normal points to (the faces' own vertex order);
* **rotation**: the flat ``+u`` axis maps, on the centre face, to the direction of world ``x``
  projected on that face's plane (world ``y`` when ``x`` is within 30 degrees of the face's
  normal);
* **translation**: ``region.center`` (its face and barycentrics) goes to ``(0, 0)``.

The methods (``METHODS``: name -> kind):

* ``lscm`` (conformal): ``igl.lscm`` with the two heaviest vertices of the centre face pinned,
  at their 3D distance apart. Pins at the centre rather than on the boundary: on a sphere
  cap the map then converges to the stereographic map as the mesh is refined, while pins on
  the boundary leave a residual of 0.4 % of the cap's width that does not shrink (measured
  in ``tests/test_mesh_parametrize.py``).
* ``harmonic`` (none): ``igl.harmonic`` (cotangent weights) with the boundary fixed on a circle
  whose circumference is the boundary's length, vertices spaced by boundary edge length.
* ``arap`` (isometric): libigl's ARAP (``igl.arap_precomputation``/``igl.arap_solve``, one
  vertex of the centre face pinned) started from the LSCM map, the harmonic map or Tutte's
  embedding (uniform weights, boundary on the circle), whichever has the least ARAP energy
  at its best scale (ARAP is sensitive to its start); its local-global iterations are
  sped up by Anderson acceleration (:data:`ANDERSON_MEMORY` iterations combined) and stop
  when one iteration moves no vertex by more than :data:`ARAP_STEP_TOL` of the region's size.
* ``slim`` (isometric): SLIM minimising the symmetric Dirichlet energy (libigl's iterations,
  their linear solves by conjugate gradients: :mod:`meshmap.mesh.slim`), started from
  the one-to-one map (no flipped face, boundary not crossing itself) of least symmetric
  Dirichlet energy among ARAP's, LSCM's and the harmonic map, else from Tutte's embedding,
  which is one-to-one for a disk. SLIM's line search never flips a face, so it is what
  repairs a folded map; same stopping rule. Measured on 100k faces: from ARAP's map SLIM
  stops after 1-2 iterations (0.4 s), from LSCM's after 31 (5.4 s), so ARAP's start, though
  it costs the ARAP map first (2.4 s), makes ``slim`` faster.
* ``logmap`` (none): the log map (geodesic polar coordinates; the affine heat method,
  :func:`meshmap.mesh.logmap.log_map`) from the region's centre. The centre is made a vertex by
  splitting its face in three (on a copy) when it is not already one, so the map is the log
  map of the centre itself.

``auto`` runs every method, drops the maps that fold (a flipped face or a boundary that
crosses itself) or collapse (area factors spread over more than :data:`COLLAPSE` times), and
keeps the least ``length_mean``; every candidate's figures are in ``distortion["candidates"]``
and in ``notes``. The log map stays a candidate because it is not always much worse: on a
sphere cap its ``length_mean`` is the least, by 0.4 % (on the tests' rough half cylinder and
height field it is 1.6 and 2.1 times the best, and 1.3e-4 on a clean half cylinder, which
the others unroll to rounding).
A method asked for by name that folds is refused (:class:`meshmap.errors.ParameterError`);
one that collapses is returned with a note.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from meshmap.errors import ParameterError, UnknownNameError
from meshmap.mesh.data import Array, Index, Parametrization, Region
from meshmap.mesh.distortion import (
    FaceFrames,
    face_figures,
    face_frames,
    measure,
    signed_areas,
)

#: The maps of a mesh region and their kinds (:data:`meshmap.surface.MAP_KINDS`).
METHODS: dict[str, str] = {
    "lscm": "conformal",
    "arap": "isometric",
    "slim": "isometric",
    "harmonic": "none",
    "logmap": "none",
}
#: The candidates of ``auto``, in the order ties are broken.
AUTO = ("lscm", "arap", "slim", "harmonic", "logmap")
#: A map whose area factor (3D area over flat area) spreads over more than this ratio between
#: faces has collapsed part of the region.
COLLAPSE = 100.0
#: Iterations at most, for ARAP and SLIM.
ARAP_MAX = 500
SLIM_MAX = 100
#: SLIM stops when no vertex moved by more than this fraction of the region's size in an
#: iteration.
STEP_TOL = 1e-6
#: ARAP stops when one local-global iteration from the accelerated map moves no vertex by
#: more than this fraction of the region's size. Plain iterations shrink their steps by
#: about 0.77 each (measured on the 25k-face region of a 400k-face height field), so they
#: would need about 30 to get there; accelerated, the same region takes 11, and the map is
#: then 1.2e-7 of the size from where the iterations converge (1.7e-7 for 30 plain ones).
ARAP_STEP_TOL = 5e-8
#: How many past iterations ARAP's Anderson acceleration combines.
ANDERSON_MEMORY = 5
#: Below this length of world x's tangential part (x within 30 degrees of the normal), the
#: flat u axis follows world y.
X_TANGENT_MIN = 0.5


@dataclass
class _Disk:
    """A region checked to be a disk, and what the methods share."""

    region: Region
    points: Array
    faces: Index
    boundary: Index  # the boundary loop, in order
    edges: Index  # (e, 2) each undirected edge once
    size: float
    frames: FaceFrames  # each face in its plane: every candidate map is measured with them
    cache: dict = field(default_factory=dict)
    notes: dict = field(default_factory=dict)  # method -> its notes

    @property
    def center_vertices(self) -> Index:
        """The centre face's vertices, heaviest barycentric weight first."""
        order = np.argsort(-np.asarray(self.region.center_bary), kind="stable")
        return self.faces[self.region.center_face][order]


def parametrize(region: Region, method: str = "auto") -> Parametrization:
    """A flat map of ``region``, scaled, oriented and placed as the module describes.

    Parameters
    ----------
    region : Region
        A topological disk of a mesh (local faces, centre face and barycentrics).
    method : str
        ``auto`` or one of :data:`METHODS`.

    Returns
    -------
    Parametrization
        ``uv`` for ``region.vertices`` in local order, with its measured distortion
        (:func:`meshmap.mesh.distortion.measure`, plus ``boundary_crossings``,
        ``scale_check`` and for ``auto`` the ``candidates``) and notes.

    Raises
    ------
    ValueError
        The region lists vertices that no face uses, or faces with bad indices.
    meshmap.errors.ParameterError
        The region is not a disk (closed, several pieces, holes, handles, non-manifold,
        degenerate faces), or the method asked for folds it or fails numerically.
    meshmap.errors.UnknownNameError
        ``method`` is not ``auto`` nor one of :data:`METHODS`.
    """
    if method != "auto" and method not in METHODS:
        raise UnknownNameError(
            f"unknown map {method!r} for a mesh (maps: auto, {', '.join(METHODS)})")
    disk = _check_disk(region)
    if method != "auto":
        try:
            raw = _SOLVERS[method](disk)
        except RuntimeError as exc:  # a solver's numerical failure (libigl, SuperLU)
            raise ParameterError(f"the {method} map of the region failed ({exc}): try another "
                                 "--map") from None
        result = _finish(disk, method, raw)
        folded = _folded(result)
        if folded:
            raise ParameterError(
                f"the {method} map folds the region ({folded}); --map slim or --map auto "
                "gives a map without folds")
        return result
    return _auto(disk)


# -------------------------------------------------------------------------------- checks
def _check_disk(region: Region) -> _Disk:
    """The region's arrays, after checking it is a disk (one piece, one boundary loop,
    Euler characteristic 1, manifold, consistently wound, no degenerate face)."""
    points = np.ascontiguousarray(region.points, dtype=np.float64)
    faces = np.ascontiguousarray(region.faces, dtype=np.int64)
    m = len(points)
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise ValueError(f"the region's faces must be a non-empty (k, 3) array, got "
                         f"shape {faces.shape}")
    if faces.min() < 0 or faces.max() >= m:
        raise ValueError(f"the region's faces index vertices outside 0..{m - 1}")
    if not 0 <= region.center_face < len(faces):
        raise ValueError(f"the region's centre face {region.center_face} is not one of its "
                         f"{len(faces)} faces")
    used = np.zeros(m, dtype=bool)
    used[faces.ravel()] = True
    if not used.all():
        raise ValueError(f"the region has {m - int(used.sum())} unreferenced vertices (no "
                         "face uses them): a region lists only its faces' vertices")
    if not np.all(np.isfinite(points)):
        raise ValueError("the region has vertices that are not finite")
    size = float(np.linalg.norm(np.ptp(points, axis=0)))
    frames = face_frames(points, faces)
    area = frames.area
    flat = area <= 1e-12 * float(np.mean(area))
    if flat.any():
        raise ParameterError(f"{int(flat.sum())} faces of the region have no area "
                             "(degenerate): drop them before flattening")

    # half-edges and undirected edges (one sort); each interior edge must be run once each
    # way by its two faces
    half = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    forward = half[:, 0] < half[:, 1]
    lo, hi = np.where(forward, half[:, 0], half[:, 1]), np.where(forward, half[:, 1], half[:, 0])
    keys, inverse, counts = np.unique(lo * m + hi, return_inverse=True, return_counts=True)
    if np.any(counts > 2):
        bad = keys[counts > 2][0]
        raise ParameterError(
            f"the region has {int(np.sum(counts > 2))} non-manifold edges (shared by more "
            f"than two faces), e.g. between its vertices {bad // m} and {bad % m}")
    ways = np.bincount(inverse.ravel(), weights=forward, minlength=len(keys))
    same = (counts == 2) & (ways != 1)
    if same.any():
        raise ParameterError(
            f"the region's faces are not consistently wound ({int(same.sum())} edges run "
            "the same way in both their faces)")
    edges = np.stack([keys // m, keys % m], axis=1)

    import igl

    pieces, _ = igl.facet_components(faces)
    if pieces > 1:
        raise ParameterError(
            f"the region is in {pieces} pieces: a flat map needs one piece; give --center "
            "and --radius to take one")
    if not np.any(counts == 1):
        raise ParameterError(
            "the region is a closed surface (no boundary): a closed surface needs a cut or "
            "a region: give --center and --radius")
    starts = np.bincount(half[counts[inverse.ravel()] == 1, 0], minlength=m)
    if np.any(starts > 1):
        raise ParameterError(
            f"the region's boundary touches itself at {int(np.sum(starts > 1))} vertices "
            f"(e.g. vertex {int(np.argmax(starts > 1))}): not a disk")
    loops = igl.boundary_loop_all(faces)
    if len(loops) > 1:
        raise ParameterError(
            f"the region has {len(loops)} boundary loops (holes): a flat map needs a disk, "
            "one loop; give --center and a --radius that stays clear of the holes")
    euler = m - len(edges) + len(faces)
    if euler != 1:
        genus = (2 - 1 - euler) // 2
        raise ParameterError(
            f"the region has one boundary loop but is not a disk (Euler characteristic "
            f"{euler}: {genus} handle{'s' if genus != 1 else ''}); give --center and a "
            "smaller --radius")
    boundary = np.asarray(loops[0], dtype=np.int64)
    return _Disk(region, points, faces, boundary, edges, size, frames)


# ------------------------------------------------------------------------------- solvers
def _circle(disk: _Disk) -> Array:
    """The boundary on a circle whose circumference is the boundary's length, vertices spaced
    by boundary edge length (igl.map_vertices_to_circle, scaled)."""
    import igl

    b = disk.boundary
    length = float(np.sum(np.linalg.norm(disk.points[b] - disk.points[np.roll(b, -1)],
                                         axis=1)))
    unit = igl.map_vertices_to_circle(np.asfortranarray(disk.points), b.astype(np.int32))
    return np.ascontiguousarray(unit) * (length / (2 * math.pi))


def _lscm(disk: _Disk) -> Array:
    if "lscm" not in disk.cache:
        import igl

        pins = disk.center_vertices[:2]
        gap = float(np.linalg.norm(disk.points[pins[0]] - disk.points[pins[1]]))
        uv, _ = igl.lscm(disk.points, disk.faces, pins, np.array([[0.0, 0.0], [gap, 0.0]]))
        disk.cache["lscm"] = uv
    return disk.cache["lscm"]


def _harmonic(disk: _Disk) -> Array:
    if "harmonic" not in disk.cache:
        import igl

        disk.cache["harmonic"] = igl.harmonic(disk.points, disk.faces, disk.boundary,
                                              _circle(disk), 1)
    return disk.cache["harmonic"]


def _tutte(disk: _Disk) -> Array:
    """Tutte's embedding: uniform weights, boundary on the circle; bijective for a disk."""
    if "tutte" not in disk.cache:
        import igl
        from scipy.sparse import diags

        adjacency = igl.adjacency_matrix(disk.faces).astype(np.float64)
        laplacian = (diags(np.asarray(adjacency.sum(axis=1)).ravel()) - adjacency).tocsc()
        disk.cache["tutte"] = igl.min_quad_with_fixed(
            laplacian, np.zeros((len(disk.points), 2)), disk.boundary, _circle(disk), pd=True)
    return disk.cache["tutte"]


def _oriented(disk: _Disk, uv: Array) -> Array:
    """``uv`` mirrored if its faces are mostly clockwise."""
    if np.sum(signed_areas(disk.faces, uv)) < 0:
        return uv * np.array([1.0, -1.0])
    return uv


def _inverse_sigmas(disk: _Disk, uv: Array) -> tuple[Array, Array, Array] | None:
    """Singular values ``a >= b`` of each face's map from 3D to flat (``1 / sigma``), ``b``
    negative on flipped faces, and the 3D areas; None if a face has no flat area."""
    s1, s2, sa = face_figures(disk.points, disk.faces, uv, disk.frames)
    if not np.all(np.isfinite(s1)) or not np.all(s2 > 0):
        return None
    return 1.0 / s2, np.where(sa > 0, 1.0 / s1, -1.0 / s1), disk.frames.area


def _arap_energy(disk: _Disk, uv: Array) -> tuple[float, float]:
    """ARAP energy (area-weighted mean of ``|J - R|^2``, J the map from 3D to flat, R the
    nearest rotation) of ``uv`` at its best uniform scale, and that scale."""
    sig = _inverse_sigmas(disk, uv)
    if sig is None:
        return math.inf, 1.0
    a, b, w = sig
    scale = float(np.sum(w * (a + b)) / np.sum(w * (a * a + b * b)))
    energy = np.sum(w * ((scale * a - 1) ** 2 + (scale * b - 1) ** 2)) / np.sum(w)
    return float(energy), scale


def _dirichlet_energy(disk: _Disk, uv: Array) -> tuple[float, float]:
    """Symmetric Dirichlet energy (area-weighted mean of ``a^2 + a^-2 + b^2 + b^-2``, 4 for an
    isometry) of ``uv`` at its best uniform scale, and that scale; inf if a face is flipped."""
    sig = _inverse_sigmas(disk, uv)
    if sig is None or np.any(sig[1] < 0):
        return math.inf, 1.0
    a, b, w = sig
    p = np.sum(w * (a * a + b * b))
    q = np.sum(w * (a ** -2 + b ** -2))
    return float(2 * np.sqrt(p * q) / np.sum(w)), float((q / p) ** 0.25)


def _one_to_one(disk: _Disk, uv: Array) -> bool:
    """No flipped face and a boundary that does not cross itself."""
    return bool(np.all(signed_areas(disk.faces, uv) > 0)
                and _boundary_crossings(uv[disk.boundary]) == 0)


def _arap(disk: _Disk) -> Array:
    """ARAP from the start (LSCM, harmonic or Tutte) with the least ARAP energy."""
    if "arap" not in disk.cache:
        starts = {"lscm": _oriented(disk, _lscm(disk)),
                  "harmonic": _oriented(disk, _harmonic(disk)),
                  "tutte": _oriented(disk, _tutte(disk))}
        energies = {name: _arap_energy(disk, uv) for name, uv in starts.items()}
        name = min(energies, key=lambda k: energies[k][0])
        uv, line = _arap_from(disk, starts[name] * energies[name][1])
        others = ", ".join(f"{energies[k][0]:.3g} from {k}" for k in energies if k != name)
        disk.notes["arap"] = [(
            f"arap: started from {name} (ARAP energy {energies[name][0]:.3g} against "
            f"{others}); {line}")]
        disk.cache["arap"] = uv
    return disk.cache["arap"]


def _arap_from(disk: _Disk, start: Array) -> tuple[Array, str]:
    """libigl's ARAP from ``start`` (the centre's heaviest vertex pinned where ``start`` puts
    it), accelerated, until converged (:data:`ARAP_STEP_TOL`) or :data:`ARAP_MAX`
    iterations; and a note."""
    import igl

    pin = disk.center_vertices[:1].astype(np.int32)
    data = igl.ARAPData()
    data.max_iter = 1
    igl.arap_precomputation(disk.points, disk.faces, 2, pin, data)
    return _accelerated(lambda uv: igl.arap_solve(uv[pin], data, uv), start, ARAP_MAX,
                        ARAP_STEP_TOL * disk.size)


def _slim(disk: _Disk) -> Array:
    """SLIM from the one-to-one start with the least symmetric Dirichlet energy among ARAP's,
    LSCM's and the harmonic map, else from Tutte's embedding."""
    if "slim" not in disk.cache:
        starts = {"lscm": _oriented(disk, _lscm(disk)),
                  "harmonic": _oriented(disk, _harmonic(disk))}
        try:
            starts["arap"] = _oriented(disk, _arap(disk))
        except RuntimeError:  # a start less: SLIM does without it
            pass
        starts = {k: uv for k, uv in starts.items() if _one_to_one(disk, uv)}
        if not starts:  # Tutte's embedding is one-to-one for a disk
            starts = {"tutte": _oriented(disk, _tutte(disk))}
        energies = {name: _dirichlet_energy(disk, uv) for name, uv in starts.items()}
        name = min(energies, key=lambda k: energies[k][0])
        uv, line = _slim_from(disk, starts[name] * energies[name][1])
        others = ", ".join(f"{energies[k][0]:.6g} from {k}" for k in energies if k != name)
        disk.notes["slim"] = [
            f"slim: started from {name}, one-to-one (symmetric Dirichlet energy "
            f"{energies[name][0]:.6g}" + (f" against {others}" if others else "") + f"); {line}"]
        disk.cache["slim"] = uv
    return disk.cache["slim"]


def _slim_from(disk: _Disk, start: Array) -> tuple[Array, str]:
    """SLIM (symmetric Dirichlet, :class:`meshmap.mesh.slim.Slim`, libigl's iterations) from
    the flip-free ``start`` until converged (:data:`STEP_TOL`) or :data:`SLIM_MAX`
    iterations; and a note."""
    from meshmap.mesh.slim import Slim

    slim = Slim(disk.points, disk.faces, disk.frames)
    return _until_still(slim.step, start, SLIM_MAX, STEP_TOL * disk.size)


def _until_still(solve, start: Array, limit: int, tol: float) -> tuple[Array, str]:
    """Run ``solve(uv) -> uv`` (one iteration a call) from ``start`` until no vertex moves by
    more than ``tol`` in an iteration, the map is not finite, or ``limit`` iterations; and a
    note."""
    uv, done = np.ascontiguousarray(start, dtype=np.float64), 0
    while done < limit:
        new = solve(uv)
        done += 1
        step = float(np.max(np.abs(new - uv)))
        uv = new
        if step <= tol or not math.isfinite(step):
            break
    return uv, _iterations_note(done, step, tol)


def _accelerated(iterate, start: Array, limit: int, tol: float) -> tuple[Array, str]:
    """The fixed point of ``iterate(uv) -> uv`` from ``start`` by Anderson acceleration (type
    II, the last :data:`ANDERSON_MEMORY` iterations), until one iteration moves no vertex by
    more than ``tol``, or ``limit`` iterations; and a note.

    Each accelerated point is the image ``g = iterate(x)`` corrected by the combination of
    past images whose residuals ``g - x`` best cancel the current one. When a corrected point
    has a larger residual than the point before, the history is dropped and the plain image
    of the point before is taken instead: a combination is kept only while it makes progress,
    else the iteration goes on by plain steps. The pinned vertex, the same in every image,
    stays put.
    """
    def image(x: Array) -> tuple[Array, Array, float]:
        """``x``'s image, the residual ``image - x`` (flat) and its largest entry."""
        g = iterate(x)
        f = (g - x).ravel()
        return g, f, float(np.max(np.abs(f)))

    g, f, residual = image(np.ascontiguousarray(start, dtype=np.float64))
    done = 1
    images: list[Array] = []
    residuals: list[Array] = []
    while residual > tol and math.isfinite(residual) and done < limit:
        if residuals:
            gamma = np.linalg.lstsq(np.column_stack(residuals), f, rcond=None)[0]
            trial = (g.ravel() - np.column_stack(images) @ gamma).reshape(g.shape)
        else:
            trial = g
        g_trial, f_trial, r_trial = image(trial)
        done += 1
        if residuals and r_trial > residual:  # the combination went astray: a plain step
            images.clear()
            residuals.clear()
            g_trial, f_trial, r_trial = image(g)
            done += 1
        else:
            images.append((g_trial - g).ravel())
            residuals.append(f_trial - f)
            if len(residuals) > ANDERSON_MEMORY:
                del images[0], residuals[0]
        g, f, residual = g_trial, f_trial, r_trial
    return g, _iterations_note(done, residual, tol)


def _iterations_note(done: int, step: float, tol: float) -> str:
    """The note of an iterative map that ran ``done`` iterations, the last moving a vertex by
    ``step``: converged (``step <= tol``), stopped where the map is not finite (the caller
    refuses it), or stopped at the limit."""
    if step <= tol:
        return f"{done} iterations"
    if not math.isfinite(step):
        return f"{done} iterations, stopped where the map is not finite"
    return f"{done} iterations, stopped at the limit with steps of {step:.3g}"


def _logmap_input(disk: _Disk) -> tuple[Array, Index, int, str]:
    """The mesh the log map runs on (the centre made a vertex), the centre's vertex, and
    where that vertex is, for the note."""
    bary = np.asarray(disk.region.center_bary, dtype=np.float64)
    corners = disk.faces[disk.region.center_face]
    m = len(disk.points)
    if np.max(bary) >= 1 - 1e-12:
        source = int(corners[np.argmax(bary)])
        return disk.points, disk.faces, source, f"its vertex {source}"
    # the centre as a new vertex m, its face split in three around it
    a, b, c = corners
    points = np.vstack([disk.points, np.asarray(disk.region.center, dtype=np.float64)])
    faces = np.vstack([np.delete(disk.faces, disk.region.center_face, axis=0),
                       [[a, b, m], [b, c, m], [c, a, m]]])
    return points, faces, m, "a vertex added inside its face"


def _logmap(disk: _Disk) -> Array:
    from meshmap.mesh.logmap import log_map

    points, faces, source, where = _logmap_input(disk)
    disk.notes["logmap"] = [f"logmap: the affine heat log map from the centre, made {where}"]
    return log_map(points, faces, source)[:len(disk.points)]


_SOLVERS: dict[str, Callable[[_Disk], Array]] = {
    "lscm": _lscm, "arap": _arap, "slim": _slim, "harmonic": _harmonic, "logmap": _logmap,
}


# ------------------------------------------------------------------------- normalisation
def _finish(disk: _Disk, method: str, raw: Array) -> Parametrization:
    """Scale, orient, rotate and centre a method's map; measure it."""
    region, points, faces = disk.region, disk.points, disk.faces
    uv = np.array(raw, dtype=np.float64)
    if uv.shape != (len(points), 2) or not np.all(np.isfinite(uv)):
        raise ParameterError(f"the {method} map of the region failed (no finite flat "
                             "coordinates): try another --map")
    notes = list(disk.notes.get(method, []))
    if np.sum(signed_areas(faces, uv)) < 0:
        uv[:, 1] = -uv[:, 1]
        notes.append(f"{method}: the map came mirrored; v reversed")
    flat_total = float(np.sum(np.linalg.norm(uv[disk.edges[:, 0]] - uv[disk.edges[:, 1]],
                                             axis=1)))
    length_total = float(np.sum(np.linalg.norm(
        points[disk.edges[:, 0]] - points[disk.edges[:, 1]], axis=1)))
    scale = length_total / flat_total
    uv *= scale

    # the u axis: world x (or y) in the centre face's plane, pulled back to the flat plane
    corner = faces[region.center_face]
    p0, p1, p2 = points[corner]
    normal = np.cross(p1 - p0, p2 - p0)
    normal /= np.linalg.norm(normal)
    axis = np.eye(3)[0] - normal[0] * normal
    if np.linalg.norm(axis) < X_TANGENT_MIN:
        axis = np.eye(3)[1] - normal[1] * normal
    e = uv[corner[1:]] - uv[corner[0]]  # (2, 2) flat edges, rows
    d = np.stack([p1 - p0, p2 - p0])  # (2, 3) 3D edges, rows
    jac = np.linalg.solve(e, d).T  # (3, 2): jac @ e[k] = d[k]
    flat_dir = np.linalg.lstsq(jac, axis, rcond=None)[0]
    angle = math.atan2(flat_dir[1], flat_dir[0])
    c, s = math.cos(angle), math.sin(angle)
    uv = uv @ np.array([[c, -s], [s, c]])  # rotates flat_dir onto +u
    uv -= np.asarray(region.center_bary, dtype=np.float64) @ uv[corner]

    figures = measure(points, faces, uv, disk.frames)
    figures["boundary_crossings"] = _boundary_crossings(uv[disk.boundary])
    figures["scale_check"] = float(np.sum(np.linalg.norm(
        uv[disk.edges[:, 0]] - uv[disk.edges[:, 1]], axis=1)) / length_total)
    if figures["area_min"] > 0 and figures["area_max"] / figures["area_min"] > COLLAPSE:
        notes.append(f"{method}: collapses part of the region (area factors spread over "
                     f"{figures['area_max'] / figures['area_min']:.3g} times)")
    if figures["flipped"]:
        notes.append(f"{method}: {figures['flipped']} of {figures['faces']} faces flipped")
    return Parametrization(uv=uv, method=method, kind=METHODS[method], scale=scale,
                           distortion=figures, notes=tuple(notes))


def _boundary_crossings(loop: Array) -> int:
    """How many pairs of non-adjacent segments of the closed flat polygon ``loop`` cross."""
    a, b = loop, np.roll(loop, -1, axis=0)
    n = len(loop)
    lengths = np.linalg.norm(b - a, axis=1)
    # two segments can meet only if their midpoints are within the longest segment's length
    i, j = _near_pairs(0.5 * (a + b), float(np.max(lengths)))
    if len(i) == 0:
        return 0
    gap = np.abs(i - j)
    keep = (gap != 1) & (gap != n - 1)
    i, j = i[keep], j[keep]

    def side(p, q, r):
        return np.sign((q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1])
                       - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0]))

    cross = ((side(a[i], b[i], a[j]) * side(a[i], b[i], b[j]) < 0)
             & (side(a[j], b[j], a[i]) * side(a[j], b[j], b[i]) < 0))
    return int(np.count_nonzero(cross))


def _near_pairs(points: Array, radius: float) -> tuple[Index, Index]:
    """Every pair ``i < j`` of the (n, 2) points at most ``radius`` apart (what
    ``cKDTree.query_pairs`` gives): the points binned in square cells of side ``radius``, each
    cell matched with itself and four of its neighbours (the other four see it), the
    candidates then measured."""
    n = len(points)
    empty = np.zeros(0, dtype=np.int64)
    if n < 2 or not radius > 0 or not np.all(np.isfinite(points)):
        return empty, empty
    cell = np.floor((points - points.min(axis=0)) / radius).astype(np.int64)
    rows = int(cell[:, 1].max()) + 3  # a column's cells, with room for the offsets below
    key = (cell[:, 0] + 1) * rows + cell[:, 1] + 1
    order = np.argsort(key, kind="stable")
    keys, start, count = np.unique(key[order], return_index=True, return_counts=True)
    group = np.searchsorted(keys, key)  # each point's cell, as a group of the sorted points
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n) - start[group[order]]  # place within its cell
    firsts, seconds = [], []
    for dx, dy in ((0, 0), (1, -1), (1, 0), (1, 1), (0, 1)):
        target = key + dx * rows + dy
        at = np.minimum(np.searchsorted(keys, target), len(keys) - 1)
        found = keys[at] == target
        first = start[at]
        many = np.where(found, count[at], 0)
        if (dx, dy) == (0, 0):  # in its own cell, the points after it
            first, many = first + rank + 1, many - rank - 1
        who = np.repeat(np.arange(n), many)
        offset = np.arange(len(who)) - np.repeat(np.cumsum(many) - many, many)
        firsts.append(who)
        seconds.append(order[np.repeat(first, many) + offset])
    i, j = np.concatenate(firsts), np.concatenate(seconds)
    d = points[i] - points[j]
    near = np.einsum("ij,ij->i", d, d) <= radius * radius
    i, j = i[near], j[near]
    return np.minimum(i, j), np.maximum(i, j)


def _folded(result: Parametrization) -> str:
    """What makes a map not one-to-one, or ''."""
    d = result.distortion
    why = []
    if d["flipped"]:
        why.append(f"{d['flipped']} of {d['faces']} faces flipped")
    if d["boundary_crossings"]:
        why.append(f"its boundary crosses itself {d['boundary_crossings']} times")
    return ", ".join(why)


def _collapsed(result: Parametrization) -> bool:
    d = result.distortion
    return not d["area_min"] > 0 or d["area_max"] / d["area_min"] > COLLAPSE


# ---------------------------------------------------------------------------------- auto
def _auto(disk: _Disk) -> Parametrization:
    """Every candidate of :data:`AUTO`; the least ``length_mean`` of those that neither fold
    nor collapse."""
    results: dict[str, Parametrization] = {}
    table: dict[str, dict] = {}
    lines: list[str] = []
    for name in AUTO:
        try:
            result = _finish(disk, name, _SOLVERS[name](disk))
        except (ParameterError, RuntimeError) as exc:  # a solver that fails is dropped
            table[name] = {"dropped": str(exc)}
            lines.append(f"auto: {name} dropped: {exc}")
            continue
        d = result.distortion
        row = {k: d[k] for k in ("length_mean", "length_max", "conformal_max", "area_min",
                                 "area_max", "flipped", "boundary_crossings")}
        folded = _folded(result)
        if folded:
            row["dropped"] = f"folds ({folded})"
        else:
            results[name] = result
            if _collapsed(result):
                row["dropped"] = "collapses"
        table[name] = row
        lines.append(f"auto: {name} length_mean {d['length_mean']:.3g}, length_max "
                     f"{d['length_max']:.3g}, flipped {d['flipped']}"
                     + (f": dropped, {row['dropped']}" if "dropped" in row else ""))
    if not results:
        raise ParameterError("no flat map of the region is one-to-one (every method folds "
                             "it): give a smaller --radius")
    whole = {k: r for k, r in results.items() if "dropped" not in table[k]}
    if whole:
        results = whole
    else:  # every one-to-one map collapses: the least bad of them, said so
        lines.append("auto: every one-to-one map collapses part of the region")
    least = min(r.distortion["length_mean"] for r in results.values())
    # ties (equal to rounding) go to the earlier candidate
    best = next(k for k in AUTO if k in results
                and results[k].distortion["length_mean"] <= least * (1 + 1e-6) + 1e-12)
    chosen = results[best]
    lines.append(f"auto: {best} chosen, the least length_mean")
    distortion = dict(chosen.distortion, candidates=table)
    notes = tuple(dict.fromkeys([*chosen.notes, *lines]))
    return Parametrization(uv=chosen.uv, method=best, kind=chosen.kind, scale=chosen.scale,
                           distortion=distortion, notes=notes)

"""How much a flat map of a triangle mesh distorts, measured face by face.

A flat map gives each vertex flat coordinates ``(u, v)``; on each face the map from the flat
triangle to the 3D one is affine, with a constant Jacobian ``J = d xyz / d uv`` (3 x 2). Its
singular values ``sigma1 >= sigma2`` are the largest and smallest 3D length of a unit flat
step (:func:`meshmap.distortion.singular_values`, the same as for the analytic maps).

Per face (``A`` its 3D area, the weight of the means):

* length distortion ``max(sigma1, 1 / sigma2) - 1``: 0 for an isometry, 0.01 when some
  direction is stretched or shrunk by 1 % (a factor 1/1.01); ``length_max`` and the
  area-weighted ``length_mean``;
* conformal distortion ``sigma1 / sigma2``: 1 where angles are kept; ``conformal_max``,
  ``conformal_mean``;
* area factor ``sigma1 * sigma2`` (3D area over flat area): ``area_min``, ``area_max``;
* ``flipped``: faces whose flat signed area is not positive (clockwise, or collapsed to a
  segment), with the faces' own vertex order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.distortion import singular_values

Array = NDArray[np.float64]

#: What :func:`measure` reports, for a report's legend.
DEFINITIONS = (
    "per face, sigma1 >= sigma2 are the singular values of d xyz / d uv; length distortion "
    "max(sigma1, 1/sigma2) - 1, conformal sigma1/sigma2, area sigma1*sigma2 (3D over flat); "
    "means weighted by 3D area; flipped: faces with flat signed area <= 0")


def signed_areas(faces: ArrayLike, uv: ArrayLike) -> Array:
    """(k,) signed areas of the flat triangles: positive when counter-clockwise.

    >>> signed_areas([[0, 1, 2], [0, 2, 1]], [[0, 0], [1, 0], [0, 1]]).tolist()
    [0.5, -0.5]
    """
    e1, e2 = _flat_edges(faces, uv)
    return _twice_area(e1, e2) * 0.5


def _flat_edges(faces: ArrayLike, uv: ArrayLike) -> tuple[Array, Array]:
    """(k, 2) flat edges of each face from its first corner to its second and third."""
    f = np.asarray(faces, dtype=np.int64)
    q = np.asarray(uv, dtype=np.float64)
    a = q[f[:, 0]]
    return q[f[:, 1]] - a, q[f[:, 2]] - a


def _twice_area(e1: Array, e2: Array) -> Array:
    """``det [e1 e2]``: twice the flat triangles' signed areas."""
    return e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]


def face_jacobians(points: ArrayLike, faces: ArrayLike, uv: ArrayLike) -> Array:
    """(k, 3, 2) Jacobians ``d xyz / d uv`` of the affine map of each face.

    Columns are ``d xyz / du`` and ``d xyz / dv``. A face whose flat triangle has no area
    gets infinite (or NaN) entries.

    Parameters
    ----------
    points : (m, 3) float
        Vertex positions in 3D.
    faces : (k, 3) int
        Triangles indexing ``points`` and ``uv``.
    uv : (m, 2) float
        Flat coordinates of the vertices.

    >>> j = face_jacobians([[0, 0, 0], [2, 0, 0], [0, 3, 0]], [[0, 1, 2]],
    ...                    [[0, 0], [1, 0], [0, 1]])
    >>> j[0].tolist()
    [[2.0, 0.0], [0.0, 3.0], [0.0, 0.0]]
    """
    p = np.asarray(points, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    d1 = p[f[:, 1]] - p[f[:, 0]]  # (k, 3)
    d2 = p[f[:, 2]] - p[f[:, 0]]
    e1, e2 = _flat_edges(f, uv)  # (k, 2)
    det = _twice_area(e1, e2)
    # J [e1 e2] = [d1 d2], so J = [d1 d2] [e1 e2]^-1 with the 2 x 2 inverse written out
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_det = 1.0 / det
        du = (d1 * e2[:, 1:2] - d2 * e1[:, 1:2]) * inv_det[:, None]
        dv = (d2 * e1[:, 0:1] - d1 * e2[:, 0:1]) * inv_det[:, None]
    return np.stack([du, dv], axis=-1)


def face_areas(points: ArrayLike, faces: ArrayLike) -> Array:
    """(k,) 3D areas of the triangles."""
    p = np.asarray(points, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    n = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    return 0.5 * np.sqrt(np.einsum("ij,ij->i", n, n))


@dataclass(frozen=True)
class FaceFrames:
    """Each face of a mesh laid in its own plane, for measuring many flat maps of one mesh.

    In an orthonormal frame of the face's plane, its first corner at the origin, the second
    is at ``(first, 0)`` and the third at ``third``; the map from a flat triangle to this one
    has the singular values of the 3D Jacobian (the frame is an isometry of the plane).
    """

    first: Array  # (k,) length of the first edge
    third: Array  # (k, 2)
    area: Array  # (k,) 3D areas


def face_frames(points: ArrayLike, faces: ArrayLike) -> FaceFrames:
    """The :class:`FaceFrames` of a mesh (computed once, used by :func:`face_figures` and
    :func:`measure` for every flat map of it)."""
    p = np.asarray(points, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    d1 = p[f[:, 1]] - p[f[:, 0]]
    d2 = p[f[:, 2]] - p[f[:, 0]]
    first = np.sqrt(np.einsum("ij,ij->i", d1, d1))
    n = np.cross(d1, d2)
    twice = np.sqrt(np.einsum("ij,ij->i", n, n))
    with np.errstate(divide="ignore", invalid="ignore"):
        along = np.einsum("ij,ij->i", d1, d2) / first
        height = twice / first
    return FaceFrames(first, np.stack([along, height], axis=-1), 0.5 * twice)


def face_figures(points: ArrayLike, faces: ArrayLike, uv: ArrayLike,
                 frames: FaceFrames | None = None) -> tuple[Array, Array, Array]:
    """Per face: singular values ``sigma1``, ``sigma2`` of the Jacobian and signed flat area.

    A face with no flat area gets ``sigma1 = inf`` and ``sigma2 = 0``. With the mesh's
    ``frames`` the Jacobian is the 2 x 2 map into each face's plane, whose singular values
    are closed-form: about twice as fast, for the same figures to rounding.
    """
    e1, e2 = _flat_edges(faces, uv)
    twice = _twice_area(e1, e2)
    sa = twice * 0.5
    with np.errstate(invalid="ignore", divide="ignore"):
        if frames is None:
            s1, s2 = singular_values(face_jacobians(points, faces, uv))
        else:
            s1, s2 = _plane_singular_values(frames, e1, e2, twice)
    bad = ~(np.isfinite(s1) & np.isfinite(s2)) | (sa == 0)
    s1 = np.where(bad, np.inf, s1)
    s2 = np.where(bad, 0.0, s2)
    return s1, s2, sa


def _plane_singular_values(frames: FaceFrames, e1: Array, e2: Array, det: Array
                           ) -> tuple[Array, Array]:
    """Singular values of ``M = L E^-1`` per face, ``L`` the face's edges in its plane
    (columns ``(first, 0)`` and ``third``), ``E = [e1 e2]`` its flat edges, ``det = det E``."""
    inv = 1.0 / det
    x, (a, b) = frames.first, frames.third.T
    # M = [[x e2v - a e1v, a e1u - x e2u], [-b e1v, b e1u]] / det E
    m00 = (x * e2[:, 1] - a * e1[:, 1]) * inv
    m01 = (a * e1[:, 0] - x * e2[:, 0]) * inv
    m10 = -b * e1[:, 1] * inv
    m11 = b * e1[:, 0] * inv
    s1 = 0.5 * (np.hypot(m00 + m11, m10 - m01) + np.hypot(m00 - m11, m10 + m01))
    # sigma1 sigma2 = |det M| = 2 (3D area) / |det E|, accurate where sigma2 is small
    s2 = np.where(s1 > 0, 2.0 * frames.area * np.abs(inv) / s1, 0.0)
    return s1, s2


def measure(points: ArrayLike, faces: ArrayLike, uv: ArrayLike,
            frames: FaceFrames | None = None) -> dict:
    """Distortion figures of a flat map of a triangle mesh (see the module's docstring).

    Parameters
    ----------
    points : (m, 3) float
        Vertex positions in 3D.
    faces : (k, 3) int
        Triangles indexing ``points`` and ``uv``.
    uv : (m, 2) float
        Flat coordinates of the vertices.
    frames : FaceFrames, optional
        The mesh's :func:`face_frames`, when several maps of it are measured.

    Returns
    -------
    dict
        JSON-ready: ``faces``, ``flipped`` (int), ``length_max``, ``length_mean``,
        ``conformal_max``, ``conformal_mean``, ``area_min``, ``area_max``, ``sigma_min``
        (smallest sigma2), ``sigma_max`` (largest sigma1), ``definitions`` (str).

    >>> d = measure([[0, 0, 0], [2, 0, 0], [0, 1, 0]], [[0, 1, 2]], [[0, 0], [1, 0], [0, 1]])
    >>> d["length_max"], d["conformal_max"], d["area_max"], d["flipped"]
    (1.0, 2.0, 2.0, 0)
    """
    s1, s2, sa = face_figures(points, faces, uv, frames)
    weight = face_areas(points, faces) if frames is None else frames.area
    total = float(np.sum(weight))
    with np.errstate(divide="ignore", invalid="ignore"):
        length = np.maximum(s1, 1.0 / s2) - 1.0
        conformal = s1 / s2
    area = np.where(np.isinf(s1), np.inf, s1 * np.where(np.isinf(s1), 1.0, s2))

    def mean(x: Array) -> float:
        if not np.all(np.isfinite(x[weight > 0])):
            return float("inf")
        return float(np.sum(weight * x) / total) if total > 0 else float("nan")

    return {
        "faces": len(sa),
        "flipped": int(np.count_nonzero(sa <= 0)),
        "length_max": float(np.max(length)),
        "length_mean": mean(length),
        "conformal_max": float(np.max(conformal)),
        "conformal_mean": mean(conformal),
        "area_min": float(np.min(area)),
        "area_max": float(np.max(area)),
        "sigma_min": float(np.min(s2)),
        "sigma_max": float(np.max(s1)),
        "definitions": DEFINITIONS,
    }

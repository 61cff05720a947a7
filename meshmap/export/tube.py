"""A tube around a path: a triangle mesh of given radius along the segments that are drawn.

Each sample gets a ring of vertices at the tube's radius, square to the bisector of the
segments meeting there and turned with the surface normal (so the tube does not twist along
the path); consecutive rings of a piece are joined by quads, and each piece's ends are closed
by a fan round the sample itself (a closed path's tube closes on itself instead).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.surface import Array

__all__ = ["tube"]


def _unit(v: Array) -> tuple[Array, Array]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0), n[..., 0]


def tube(points: ArrayLike, normals: ArrayLike, tangents: ArrayLike, radius: float,
         drawn: ArrayLike | None = None, closed: bool = False,
         sides: int = 12) -> tuple[Array, NDArray[np.int64]]:
    """Vertices and faces of a tube of ``radius`` round the drawn segments of a polyline.

    Parameters
    ----------
    points, normals, tangents : (n, 3) float
        The samples, the surface's unit normals and the path's unit tangents there (the
        direction where a segment has no length).
    radius : float
        The tube's radius (> 0).
    drawn : (n - 1,) bool, optional
        Which segments the tube follows (all by default); a run of drawn segments is a piece.
    closed : bool
        Whether the path is a loop (its last sample its first): the tube closes on itself.
    sides : int
        Vertices of each ring (at least 3).

    Returns
    -------
    vertices : (m, 3) float
        The rings (``sides`` vertices each, in order along the path), then the centres of
        the end caps.
    faces : (f, 3) int
        Triangles, wound with their normals pointing out of the tube.

    Examples
    --------
    >>> p = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    >>> up, along = np.tile([0.0, 0, 1], (3, 1)), np.tile([1.0, 0, 0], (3, 1))
    >>> v, f = tube(p, up, along, 0.1, sides=8)
    >>> v.shape, f.shape
    ((26, 3), (48, 3))
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(p)
    keep = np.ones(max(n - 1, 0), dtype=bool) if drawn is None else \
        np.asarray(drawn, dtype=bool).reshape(-1)
    if n < 2 or not np.any(keep):
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    loop = bool(closed) and bool(np.all(keep))
    seg, _ = _unit(np.diff(p, axis=0))
    seg = seg * keep[:, None]
    into = np.vstack([seg[-1:] if loop else np.zeros((1, 3)), seg])       # segment ending at i
    out = np.vstack([seg, seg[:1] if loop else np.zeros((1, 3))])          # segment leaving i
    axis, size = _unit(into + out)
    fallback, _ = _unit(np.asarray(tangents, dtype=np.float64).reshape(-1, 3))
    axis[size < 1e-9] = fallback[size < 1e-9]
    # the ring's frame: the surface normal made square to the axis, then axis x normal
    nrm = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    e1, size = _unit(nrm - np.sum(nrm * axis, axis=1, keepdims=True) * axis)
    spare, _ = _unit(np.cross(axis, np.where(np.abs(axis[:, :1]) < 0.9, [[1.0, 0, 0]],
                                             [[0.0, 1, 0]])))
    e1[size < 1e-9] = spare[size < 1e-9]
    e2 = np.cross(axis, e1)
    phi = 2 * np.pi * np.arange(sides) / sides
    rings = p[:, None, :] + radius * (np.cos(phi)[None, :, None] * e1[:, None, :]
                                      + np.sin(phi)[None, :, None] * e2[:, None, :])
    j, j1 = np.arange(sides), (np.arange(sides) + 1) % sides
    i = np.flatnonzero(keep)
    a, b = (i * sides)[:, None], ((i + 1) % n * sides)[:, None]
    if loop:  # the last ring is the first: join the last segment to ring 0
        b = np.where(i[:, None] == n - 2, 0, b)
    quads = np.concatenate([np.stack([a + j, a + j1, b + j1], axis=-1),
                            np.stack([a + j, b + j1, b + j], axis=-1)], axis=1).reshape(-1, 3)
    faces = [quads]
    vertices = [rings.reshape(-1, 3)]
    if not loop:
        before = np.concatenate([[False], keep])
        after = np.concatenate([keep, [False]])
        starts, ends = np.flatnonzero(after & ~before), np.flatnonzero(before & ~after)
        centres = np.concatenate([starts, ends])
        centre_index = n * sides + np.arange(len(centres))
        ring = (centres * sides)[:, None]
        first = len(starts)
        fan = np.stack([np.broadcast_to(centre_index[:, None], (len(centres), sides)),
                        ring + j1, ring + j], axis=-1)
        fan[first:] = fan[first:][..., [0, 2, 1]]   # the far end faces the other way
        faces.append(fan.reshape(-1, 3))
        vertices.append(p[centres])
    v, f = np.concatenate(vertices), np.concatenate(faces).astype(np.int64)
    used = np.zeros(len(v), dtype=bool)
    used[f.ravel()] = True
    renumber = np.cumsum(used) - 1
    return v[used], renumber[f]

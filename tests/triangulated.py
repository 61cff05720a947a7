"""A piecewise-linear surface built in the tests: a triangulated grid with its own flat chart.

It implements the whole :class:`meshmap.surface.Surface` contract the way a mesh surface does:
flat coordinates are those of the grid's vertices, a point is the barycentric interpolation of
its triangle's corners, the Jacobian is constant on each triangle and jumps across edges, so
``smooth`` is False. The tests run the pipeline on it (map, place, spline, every writer) to
show the contract is all the pipeline needs.
"""

from __future__ import annotations

import math

import numpy as np

from meshmap.errors import InputError, ParameterError
from meshmap.mesh.closest import closest_on_triangles
from meshmap.surface import Array, Domain, MapOption, Surface, as_points
from meshmap.surface_io import SCHEMA_VERSION, register_surface_kind

KIND = "test-triangulated"
MAP = "piecewise-linear"


class TriangulatedSurface(Surface):
    """Triangles over a rectangle of flat coordinates, each mapped affinely to 3D.

    Parameters
    ----------
    uv : (m, 2) float
        Flat coordinates of the vertices: a regular grid over ``[u0, u1] x [v0, v1]``.
    xyz : (m, 3) float
        The vertices in the world.
    faces : (f, 3) int
        Triangles, counter-clockwise in flat coordinates.
    kind : str
        The map's kind (``isometric`` for a flat grid laid on a plane, else ``none``).
    name : str
        What the grid approximates, for people.
    """

    smooth = False

    def __init__(self, uv: Array, xyz: Array, faces: np.ndarray, kind: str, name: str,
                 cells: tuple[int, int] | None = None) -> None:
        self.uv, self.xyz, self.faces = (np.asarray(uv, float), np.asarray(xyz, float),
                                         np.asarray(faces, np.int64))
        self._kind, self._name = kind, name
        #: (nu, nv) when the faces are :func:`grid`'s: points are located by their cell
        self._cells = cells
        lo, hi = self.uv.min(axis=0), self.uv.max(axis=0)
        self._domain = Domain(u=(lo[0], hi[0]), v=(lo[1], hi[1]),
                              description=f"the grid's rectangle {lo} .. {hi}")
        a, b, c = (self.uv[self.faces[:, k]] for k in range(3))
        # flat -> barycentric, per face: [l1, l2] = inv([b - a, c - a]) (uv - a)
        self._flat_inv = np.linalg.inv(np.stack([b - a, c - a], axis=-1))
        A, B, C = (self.xyz[self.faces[:, k]] for k in range(3))
        self._jac = np.stack([B - A, C - A], axis=-1) @ self._flat_inv  # (f, 3, 2)
        n = np.cross(B - A, C - A)
        self._normals = n / np.linalg.norm(n, axis=1, keepdims=True)

    # the chart ---------------------------------------------------------------------------
    @property
    def map_name(self) -> str:
        return MAP

    @property
    def map_kind(self) -> str:
        return self._kind

    def _face(self, uv: Array) -> tuple[Array, Array]:
        """Each flat point's face and barycentric coordinates (l0, l1, l2)."""
        if self._cells is not None:
            return self._grid_face(uv)
        flat = uv.reshape(-1, 2)
        a = self.uv[self.faces[:, 0]]
        lam = np.einsum("fij,nfj->nfi", self._flat_inv, flat[:, None, :] - a[None])
        full = np.concatenate([1 - lam.sum(-1, keepdims=True), lam], axis=-1)  # (n, f, 3)
        face = np.argmax(np.min(full, axis=-1), axis=1)  # the face containing it (or nearest)
        bary = full[np.arange(len(flat)), face]
        return face.reshape(uv.shape[:-1]), bary.reshape(uv.shape[:-1] + (3,))

    def _grid_face(self, uv: Array) -> tuple[Array, Array]:
        """:meth:`_face` on :func:`grid`'s faces: the cell holding each point (the nearest
        outside the grid), then the better of its two triangles."""
        nu, nv = self._cells
        flat = uv.reshape(-1, 2)
        (u0, v0), (u1, v1) = self.uv[0], self.uv[-1]
        i = np.clip(np.floor((flat[:, 0] - u0) / (u1 - u0) * (nu - 1)), 0, nu - 2).astype(int)
        j = np.clip(np.floor((flat[:, 1] - v0) / (v1 - v0) * (nv - 1)), 0, nv - 2).astype(int)
        cell = i * (nv - 1) + j
        both = np.stack([cell, cell + (nu - 1) * (nv - 1)], axis=1)  # (n, 2) faces
        a = self.uv[self.faces[both, 0]]
        lam = np.einsum("nfij,nfj->nfi", self._flat_inv[both], flat[:, None, :] - a)
        full = np.concatenate([1 - lam.sum(-1, keepdims=True), lam], axis=-1)
        pick = np.argmax(np.min(full, axis=-1), axis=1)
        rows = np.arange(len(flat))
        face, bary = both[rows, pick], full[rows, pick]
        return face.reshape(uv.shape[:-1]), bary.reshape(uv.shape[:-1] + (3,))

    def evaluate(self, uv):
        uv = as_points(uv, "uv", 2)
        face, bary = self._face(uv)
        corners = self.xyz[self.faces[face]]  # (..., 3, 3)
        points = np.einsum("...k,...kj->...j", bary, corners)
        return points, self._normals[face], self._jac[face]

    def inverse(self, xyz):
        _, face, bary = self._closest(as_points(xyz))
        return np.einsum("...k,...kj->...j", bary, self.uv[self.faces[face]])

    def domain(self) -> Domain:
        return self._domain

    def contains(self, uv):
        return self._domain.contains(as_points(uv, "uv", 2))

    @property
    def chart_center(self) -> Array:
        return self.point(np.zeros(2))

    def singular_points(self) -> Array:
        return np.zeros((0, 3))

    def maps(self) -> list[MapOption]:
        return [MapOption(MAP, self._kind, centred=False)]

    def with_chart(self, map: str = "auto", center=None) -> TriangulatedSurface:
        if map not in ("auto", MAP):
            raise ParameterError(f"unknown map {map!r} for a {self._name} (maps: auto, {MAP})")
        if center is not None:
            raise ParameterError(f"the {MAP} map keeps the grid's own flat coordinates")
        return self

    # the surface -------------------------------------------------------------------------
    def _closest(self, p: Array) -> tuple[Array, Array, Array]:
        """Nearest point on the triangles, its face and barycentric coordinates (brute force,
        looping over the faces or over the points, whichever are fewer)."""
        flat = p.reshape(-1, 3)
        A, B, C = (self.xyz[self.faces[:, k]] for k in range(3))
        best_d = np.full(len(flat), np.inf)
        best_q = np.zeros_like(flat)
        best_f = np.zeros(len(flat), np.int64)
        best_b = np.zeros((len(flat), 3))
        if len(flat) < len(self.faces):
            for i, x in enumerate(flat):  # a loop over the points, vectorised over the faces
                q, bary = closest_on_triangles(np.broadcast_to(x, A.shape), A, B, C)
                f = int(np.argmin(np.linalg.norm(x - q, axis=1)))
                best_q[i], best_f[i], best_b[i] = q[f], f, bary[f]
        else:
            for f in range(len(self.faces)):  # a loop over the faces, vectorised over the points
                q, bary = closest_on_triangles(flat, A[f], B[f], C[f])
                d = np.linalg.norm(flat - q, axis=1)
                better = d < best_d
                best_d[better], best_q[better], best_f[better] = d[better], q[better], f
                best_b[better] = bary[better]
        shape = p.shape[:-1]
        return best_q.reshape(p.shape), best_f.reshape(shape), best_b.reshape(shape + (3,))

    def project(self, xyz):
        p = as_points(xyz)
        q, _, _ = self._closest(p)
        return q, np.linalg.norm(q - p, axis=-1)

    def support(self, direction):
        d = np.asarray(direction, dtype=np.float64)
        values = self.xyz @ d
        k = int(np.argmax(values))
        return float(values[k]), self.xyz[k].copy()

    @property
    def size(self) -> float:
        return float(np.linalg.norm(np.ptp(self.xyz, axis=0)))

    @property
    def label(self) -> str:
        return f"{self._name} ({len(self.faces)} triangles)"

    def to_dict(self) -> dict:
        return {"version": SCHEMA_VERSION, "kind": KIND, "name": self._name,
                "map_kind": self._kind, "uv": self.uv.tolist(), "xyz": self.xyz.tolist(),
                "faces": self.faces.tolist(),
                **({"cells": list(self._cells)} if self._cells is not None else {})}


def grid(u: tuple[float, float], v: tuple[float, float], nu: int, nv: int
         ) -> tuple[Array, np.ndarray]:
    """Vertices (nu * nv, 2) of a regular grid and its triangles (two per cell)."""
    uu, vv = np.meshgrid(np.linspace(*u, nu), np.linspace(*v, nv), indexing="ij")
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    i, j = np.meshgrid(np.arange(nu - 1), np.arange(nv - 1), indexing="ij")
    k = (i * nv + j).ravel()
    faces = np.concatenate([np.stack([k, k + nv, k + nv + 1], 1),
                            np.stack([k, k + nv + 1, k + 1], 1)])
    return uv, faces


def triangulated_plane(half: float = 2.0, n: int = 9) -> TriangulatedSurface:
    """The plane z = 0.5, tilted by nothing, as a grid over [-half, half]^2: isometric."""
    uv, faces = grid((-half, half), (-half, half), n, n)
    xyz = np.column_stack([uv, np.full(len(uv), 0.5)])
    return TriangulatedSurface(uv, xyz, faces, "isometric", "triangulated plane", cells=(n, n))


def triangulated_cylinder(radius: float = 1.0, length: float = 3.0, n_around: int = 24,
                          n_along: int = 7) -> TriangulatedSurface:
    """Half of the cylinder x^2 + y^2 = radius^2 (x > 0), unrolled: u along z, v the arc
    length around; each triangle's corners on the cylinder (chords: not isometric)."""
    half_arc = 0.5 * math.pi * radius
    uv, faces = grid((-0.5 * length, 0.5 * length), (-half_arc, half_arc), n_along, n_around)
    phi = uv[:, 1] / radius
    xyz = np.column_stack([radius * np.cos(phi), radius * np.sin(phi), uv[:, 0]])
    return TriangulatedSurface(uv, xyz, faces, "none", "triangulated cylinder",
                               cells=(n_along, n_around))


def grid_surface(u: tuple[float, float], v: tuple[float, float], nu: int, nv: int, world,
                 kind: str, name: str) -> TriangulatedSurface:
    """:func:`grid`'s triangles with vertices ``world(uv) -> xyz``, points located by cell
    (fast enough for fine grids)."""
    uv, faces = grid(u, v, nu, nv)
    return TriangulatedSurface(uv, world(uv), faces, kind, name, cells=(nu, nv))


def triangulated_height_field(half: float = 2.0, n: int = 17) -> TriangulatedSurface:
    """A bumpy height field z = h(x, y) over [-half, half]^2, flat coordinates (x, y): two
    bumps and a dip, every vertex at its own height (no two alike)."""

    def world(uv: Array) -> Array:
        x, y = uv[:, 0], uv[:, 1]
        z = (0.6 * np.exp(-((x - 0.6) ** 2 + (y - 0.3) ** 2) / 0.5)
             + 0.35 * np.exp(-((x + 0.8) ** 2 + (y + 0.7) ** 2) / 0.3)
             - 0.25 * np.exp(-((x + 0.5) ** 2 + (y - 1.0) ** 2) / 0.4) + 0.05 * x + 0.02 * y)
        return np.column_stack([x, y, z])

    return grid_surface((-half, half), (-half, half), n, n, world, "none",
                        "triangulated height field")


def triangulated_roof(half: float = 2.0, n: int = 9, slope: float = 0.3
                      ) -> TriangulatedSurface:
    """The roof z = slope * x - |y| over [-half, half]^2 (n odd: y = 0 is a grid line, so the
    grid is exactly the roof): its ridge y = 0 is a line of edges, where z along a path that
    crosses it has a kink."""

    def world(uv: Array) -> Array:
        return np.column_stack([uv, slope * uv[:, 0] - np.abs(uv[:, 1])])

    return grid_surface((-half, half), (-half, half), n, n, world, "none", "triangulated roof")


def triangulated_sphere_cap(sphere, half: float, n: int) -> TriangulatedSurface:
    """The analytic ``sphere``'s chart over [-half, half]^2 sampled on an n x n grid: the
    chordal (piecewise-linear) version of the same map."""
    return grid_surface((-half, half), (-half, half), n, n, sphere.point, "none",
                        "triangulated sphere cap")


def _read(doc: dict, label: str, map: str | None, chart_center, where=None
          ) -> TriangulatedSurface:
    try:
        cells = doc.get("cells")
        surface = TriangulatedSurface(doc["uv"], doc["xyz"], doc["faces"], doc["map_kind"],
                                      doc["name"], cells=None if cells is None else tuple(cells))
    except (KeyError, TypeError, ValueError) as err:
        raise InputError(f"{label}: not a triangulated surface ({err})") from None
    return surface.with_chart(map or "auto", chart_center)


register_surface_kind(KIND, _read)

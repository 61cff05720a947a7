"""Map a planar pattern onto a surface: ``theta -> r_cp -> K -> (u, v) -> surface``.

``r_mp = K [r_cp, 1]`` (eq. 9) puts the pattern in the map's flat coordinates, which are in the
surface's length unit and centred on the chart centre; the surface's chart then takes each
``(u, v)`` to 3D. Samples are spaced evenly by arc length along the path on the surface (the
paper printed 130 evenly spaced points).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.distortion import distortion
from meshmap.errors import OutsideDomainError, ParameterError
from meshmap.limits import MAX_PATH_SAMPLES, PATH_SAMPLE_BYTES, check_count
from meshmap.patterns import Pattern
from meshmap.sampling import Curve, sample_arclength, sample_pieces
from meshmap.surface import Surface
from meshmap.tolerances import SINGULAR_M
from meshmap.toolpath import Toolpath, unit_tangents

Array = NDArray[np.float64]


def check_K(K: ArrayLike | None, allow_flat: bool = False) -> Array:
    """Validate a planar transform ``K = [[M, T], [0, 1]]`` (eq. 9); identity when None.

    ``allow_flat`` accepts an M of rank 1 (the pattern flattened onto a line), which a
    placement's least ||K||^2 can be; an M of rank 0 is always refused.
    """
    if K is None:
        return np.eye(3)
    k = np.asarray(K, dtype=np.float64)
    if k.shape != (3, 3):
        raise ParameterError(f"K must be a 3x3 matrix, got shape {k.shape}")
    if not np.allclose(k[2], [0.0, 0.0, 1.0]):
        raise ParameterError("K must have last row [0, 0, 1] (eq. 9)")
    sv = np.linalg.svd(k[:2, :2], compute_uv=False)
    if sv[0] == 0 or (not allow_flat and abs(np.linalg.det(k[:2, :2])) < SINGULAR_M):
        raise ParameterError("K's linear part M is singular: the pattern would collapse")
    return k


class PlacedCurve(Curve):
    """The path ``theta -> surface(K r_cp(theta))`` with its derivative (chain rule).

    Its corners, frequency and range are the pattern's.
    """

    def __init__(self, pattern: Pattern, surface: Surface, K: Array) -> None:
        self.pattern, self.surface, self.K = pattern, surface, K
        self.bounds = pattern.bounds
        self.default_theta = pattern.default_theta

    def breakpoints(self, start: float, end: float) -> Array:
        """The pattern's breakpoints."""
        return self.pattern.breakpoints(start, end)

    @property
    def frequency(self) -> float:
        """The pattern's frequency."""
        return self.pattern.frequency

    def flat(self, theta: ArrayLike) -> Array:
        """(n,) -> (n, 2) placed pattern ``r_mp`` in flat coordinates."""
        return self.pattern(theta) @ self.K[:2, :2].T + self.K[:2, 2]

    def flat_derivative(self, theta: ArrayLike) -> Array:
        """(n,) -> (n, 2) ``d r_mp / d theta = M r_cp'(theta)``."""
        return self.pattern.derivative(theta) @ self.K[:2, :2].T

    def __call__(self, theta: ArrayLike) -> Array:
        """(n,) -> (n, 3) points on the surface."""
        return self.surface.point(self.flat(theta))

    def derivative(self, theta: ArrayLike) -> Array:
        """(n,) -> (n, 3) d point / d theta = J(uv) M r_cp'(theta)."""
        duv = self.flat_derivative(theta)
        jac = self.surface.jacobian(self.flat(theta))
        return np.einsum("...ij,...j->...i", jac, duv)


@dataclass(frozen=True, eq=False, kw_only=True)
class MappedPath(Toolpath):
    """A pattern laid onto a surface through K, sampled: a :class:`~meshmap.toolpath.Toolpath`
    whose parameter is the pattern's ``theta``, with the pattern and K that made it.

    Attributes
    ----------
    pattern : Pattern
        The planar pattern ``r_cp(theta)``.
    K : (3, 3) float
        The planar transform of eq. (9): ``uv = K [r_cp, 1]``.
    """

    pattern: Pattern
    K: Array

    @property
    def theta(self) -> Array:
        """(n,) pattern parameter of each sample."""
        return self.parameter

    @property
    def uv_pattern(self) -> Array:
        """(n, 2) the designed pattern ``r_cp(theta)`` at the samples."""
        return self.pattern(self.parameter)


def _check_in_domain(surface: Surface, theta: Array, uv: Array, normals: Array) -> None:
    """Refuse a placed pattern that leaves the chart's domain or meets a singular point."""
    inside = surface.contains(uv) & np.all(np.isfinite(normals), axis=-1)
    if not np.all(inside):
        first = float(theta[np.argmin(inside)])
        raise OutsideDomainError(
            f"the placed pattern leaves the domain of the {surface.map_name} map"
            f" ({surface.domain().description}) or meets a singular point, first at"
            f" theta = {first:.6g}; shrink the pattern, move --center or choose another map"
        )


def _drawn(n: int, breaks: tuple[int, ...]) -> NDArray[np.bool_]:
    """(n - 1,) False for the moves into the breaks."""
    drawn = np.ones(n - 1, dtype=bool)
    drawn[np.asarray(breaks, dtype=np.intp) - 1] = False
    return drawn


def _pieces(pattern: Pattern, start: float, end: float) -> Array | None:
    """The pattern's pieces within the range, or None when the range is one piece."""
    if not end > start:
        return None
    ranges = pattern.piece_ranges(start, end)
    if len(ranges) == 0:
        raise ParameterError(
            f"theta range {start:g}:{end:g} holds none of the pieces of the {pattern.name}"
            " (it lies on a travel between them)"
        )
    if len(ranges) == 1 and ranges[0, 0] == start and ranges[0, 1] == end:
        return None
    return ranges


def map_pattern(
    surface: Surface,
    pattern: Pattern,
    theta_range: tuple[float, float] | None = None,
    samples: int = 130,
    K: ArrayLike | None = None,
    keep_corners: bool = True,
    include_theta: ArrayLike | None = None,
    allow_flat: bool = False,
) -> MappedPath:
    """Lay ``pattern`` onto ``surface`` through the planar transform ``K``.

    Parameters
    ----------
    surface : Surface
        Any meshmap surface (see :func:`meshmap.make_surface`).
    pattern : Pattern
        The planar pattern (see :func:`meshmap.patterns.make_pattern`).
    theta_range : (2,) float, optional
        ``[b1, b2]``; the pattern's default range when omitted.
    samples : int
        Number of samples, evenly spaced by arc length along the path on the surface (2 to
        :data:`meshmap.limits.MAX_PATH_SAMPLES`). A pattern in pieces (a drawing) shares
        them among its pieces by length, each piece's two ends among them; no sample lies on
        a travel between pieces, and each piece after the first starts a break of the path.
    K : (3, 3) float, optional
        Planar transform of eq. (9); identity when omitted.
    keep_corners : bool
        Add the pattern's corners (raster turns, polyline vertices) to the evenly spaced
        samples, so the sampled path does not cut them.
    include_theta : (k,) float, optional
        Thetas to sample as well (a placement's way points and bound extremes), so that the
        exported points themselves meet the goals.
    allow_flat : bool
        Accept a K whose M has rank 1 (see :func:`check_K`).

    Returns
    -------
    MappedPath

    Raises
    ------
    ParameterError
        When the path leaves the map's domain (it would not be on the surface).
    """
    k = check_K(K, allow_flat)
    if theta_range is None:
        theta_range = pattern.default_theta
    samples = check_count(samples, "samples", minimum=2, limit=MAX_PATH_SAMPLES,
                          bytes_each=PATH_SAMPLE_BYTES)
    curve = PlacedCurve(pattern, surface, k)
    start, end = float(theta_range[0]), float(theta_range[1])
    pieces = _pieces(pattern, start, end)
    if end > start:  # a dense check first (sample_arclength refuses bad ranges itself)
        dense = np.linspace(start, end, 4097)
        if pieces is not None:  # travels between pieces are not part of the path
            dense = dense[~pattern.on_travel(dense)]
        flat = curve.flat(dense)
        _check_in_domain(surface, dense, flat, surface.evaluate(flat)[1])
    if pieces is None:
        theta, _ = sample_arclength(curve, (start, end), int(samples))
    else:
        theta, _ = sample_pieces(curve, pieces, int(samples))
    if keep_corners:
        theta = np.union1d(theta, pattern.corners(start, end))
    if include_theta is not None:
        extra = np.asarray(include_theta, dtype=np.float64).ravel()
        extra = extra[(extra >= start) & (extra <= end)]
        theta = np.union1d(theta, extra if pieces is None else extra[~pattern.on_travel(extra)])
    breaks: tuple[int, ...] = ()
    if pieces is not None:
        within = np.searchsorted(pieces[:, 0], theta, side="right") - 1
        theta = theta[(within >= 0) & (theta <= pieces[np.maximum(within, 0), 1])]
        within = np.searchsorted(pieces[:, 0], theta, side="right") - 1
        breaks = tuple(int(i) for i in np.flatnonzero(np.diff(within)) + 1)
    uv = curve.flat(theta)
    points, normals, jac = surface.evaluate(uv)
    _check_in_domain(surface, theta, uv, normals)
    duv = pattern.derivative(theta) @ k[:2, :2].T
    return MappedPath(
        surface=surface,
        parameter_name="theta",
        parameter=theta,
        uv=uv,
        points=points,
        normals=normals,
        tangents=unit_tangents(np.einsum("...ij,...j->...i", jac, duv), points),
        distortion=distortion(jac, points, uv, _drawn(len(theta), breaks) if breaks else None),
        report={"pattern": pattern.describe(), "K": k.tolist()},
        name=pattern.name,
        breaks=breaks,
        curve=curve,
        pattern=pattern,
        K=k,
    )

"""Synthetic point clouds with a known truth, for the fitting tests and benchmarks.

:func:`sample_cloud` draws ``n`` points uniformly **by area** from a patch of a surface in its
standard position, poses them with ``world = rotation @ local + center``, adds isotropic
Gaussian noise, replaces a fraction of them with uniform outliers and shuffles. The result is a
:class:`Cloud` that carries the truth (family, parameters, pose) with the points.

Uniform by area: each family is sampled through a parametrisation ``(s, t)`` drawn uniformly
(or with a closed-form radial density) and accepted with probability ``dA / max dA``, where
``dA`` is the exact area element and ``max dA`` an exact bound over the patch, so the accepted
points have exactly the area density. Batches are vectorised and repeated until ``n`` points
are accepted (a handful of batches, never a loop over points); exactly ``n`` are returned.

The patch of each family (``coverage`` and the family's other options: the region)
-------------------------------------------------------------------------------------
Defaults in brackets. ``azimuth`` (degrees, 0 = local +x) centres every angular window.

plane, ``z = 0``
    a disk of ``radius`` [1] about the origin; ``coverage`` [360] degrees of it (a sector).
sphere (R), ``|p| = R``
    a cap of angular **half**-width ``coverage`` degrees [180: the whole sphere] about the
    local direction ``cap_direction`` [+z].
ellipsoid (a, b, c), ``x²/a² + y²/b² + z²/c² = 1`` (a spheroid when a == b)
    the same cap taken on the parametric sphere ``(x/a, y/b, z/c)`` [180: whole].
cylinder (a, b = a), ``x²/a² + y²/b² = 1``
    ``coverage`` [360] degrees of the parametric angle ``t`` of ``(a cos t, b sin t, z)``
    (360 full, 180 half) and ``|z| <= length / 2`` [``length = 2 max(a, b)``].
cone (a, b = a), ``x²/a² + y²/b² = z²``
    ``coverage`` [360] degrees of ``t`` in ``z (a cos t, b sin t, 1)`` and ``z`` in ``z_range``
    [(0.3, 1.3): the +z nappe, away from the apex; the cone's own scale is z = 1, where its
    cross-section has semi-axes a, b].
paraboloid (a, b = a), ``z = x²/a² + y²/b²``
    ``x²/a² + y²/b² <= extent²`` [``extent`` 1: up to height z = 1], and ``coverage`` [360]
    degrees of ``t`` in ``(a r cos t, b r sin t)``.
hyperbolic-paraboloid (a, b = a), ``z = x²/a² - y²/b²``
    as the paraboloid.
hyperboloid-one-sheet (a, b = a, c), ``x²/a² + y²/b² - z²/c² = 1``
    ``coverage`` [360] degrees of ``t`` and ``z`` in ``z_range`` [(-2c, 2c)].
hyperboloid-two-sheets (a, b = a, c), ``x²/a² + y²/b² - z²/c² = -1``
    ``coverage`` [360] degrees of ``t`` and ``z`` of the upper sheet in ``z_range``
    [(c, 3c); ``z_range[0] >= c``]; with ``both_sheets=True`` [False] each point goes to the
    mirror image on the lower sheet with probability 1/2.
torus (c, a), ``(c - sqrt(x² + y²))² + z² = a²``
    ``coverage`` [360] degrees of longitude, the full tube circle.

Angles ``t`` of the elliptic families are the parametric angles of the forms above (the polar
angle when ``a == b``). The axis of every family of revolution is the local z axis.

Noise and outliers
------------------
``noise`` is relative: every coordinate gets Gaussian noise of ``sigma = noise * S``, where
``S`` (:attr:`Cloud.scale`) is the surface's characteristic size, the ``size`` of its
:class:`meshmap.Shape` (sphere ``R``, cylinder ``max(a, b)``, ellipsoid the largest axis,
torus ``c + a``, cone ``sqrt(1 + max(a, b)²)``, paraboloid and hyperbolic paraboloid
``max(a, b)``, hyperboloids ``max(a, b, c)``, plane 1). ``outliers`` is the fraction
of the ``n`` points (``round(outliers * n)`` of them) replaced by points uniform in the
inliers' world bounding box enlarged by 20 % of its extent on every side.

Everything is drawn from ``np.random.default_rng(seed)``: one seed, one cloud.

Each type's sampler and default patch (a :class:`Sampler`) are in its entry of
:data:`meshmap.fitting.rules.RULES`; its parameters and their defaults are its Shape's.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

__all__ = ["Cloud", "Sampler", "random_rotation", "sample_cloud"]


@dataclass(frozen=True, eq=False)
class Cloud:
    """A synthetic point cloud and the surface it was drawn from.

    Attributes
    ----------
    points : (n, 3) float
        World coordinates, outliers included, in random order.
    inlier : (n,) bool
        True for the points drawn from the surface (noise included), False for outliers.
    kind : str
        The surface family (a :func:`meshmap.make_surface` name).
    params : dict of str to float
        The family's parameters, defaults filled in (``b`` of a circular cylinder, ...).
    rotation : (3, 3) float
        ``world = rotation @ local + center``; ``rotation[:, 2]`` is the world direction of the
        local z axis (the axis of every family of revolution).
    center : (3,) float
        World position of the local origin.
    scale : float
        ``S``, the characteristic size the noise is relative to (see the module doc).
    sigma : float
        Standard deviation of the noise in each coordinate, ``noise * scale``.
    region : dict
        The patch options in force (``coverage`` and the family's other options, defaults
        filled in).
    """

    points: Array
    inlier: NDArray[np.bool_]
    kind: str
    params: dict[str, float]
    rotation: Array
    center: Array
    scale: float = 1.0
    sigma: float = 0.0
    region: dict[str, Any] = field(default_factory=dict)

    def surface(self, map: str = "auto"):
        """The true surface as a placed :class:`meshmap.AnalyticSurface` (built on each call).

        Raises :class:`meshmap.UnknownNameError` for a family meshmap does not know.
        """
        from meshmap import make_surface

        return make_surface(self.kind, self.params, map=map, rotation=self.rotation,
                            center=self.center)

    @property
    def n(self) -> int:
        """Number of points."""
        return len(self.points)

    @property
    def n_inliers(self) -> int:
        """Number of points drawn from the surface."""
        return int(np.count_nonzero(self.inlier))

    @property
    def axis(self) -> Array:
        """World direction of the local z axis."""
        return self.rotation[:, 2].copy()

    def local(self, points: ArrayLike | None = None) -> Array:
        """World points (this cloud's by default) in the truth's local coordinates."""
        p = self.points if points is None else np.asarray(points, dtype=np.float64)
        return _rotate(self.rotation.T, p - self.center)


def random_rotation(rng: np.random.Generator | int | None = None) -> Array:
    """A rotation matrix uniform over SO(3) (det +1), from a unit quaternion."""
    rng = np.random.default_rng(rng)
    q = rng.standard_normal(4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


# --- helpers -----------------------------------------------------------------------------
def _rotate(m: Array, v: Array) -> Array:
    """``m @ v`` per row, by components (no multithreaded BLAS, see meshmap.numerics)."""
    out = np.empty(v.shape)
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    for i in range(3):
        out[:, i] = m[i, 0] * x + m[i, 1] * y + m[i, 2] * z
    return out


def _frame_to(d: ArrayLike) -> Array:
    """A rotation taking +z to the unit vector along ``d``."""
    d = np.asarray(d, dtype=np.float64).reshape(3)
    norm = np.linalg.norm(d)
    if not (norm > 0 and np.isfinite(norm)):
        raise ValueError("cap_direction must be a non-zero finite vector")
    d = d / norm
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = helper - np.dot(helper, d) * d
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    return np.column_stack([e1, e2, d])


def _accept_reject(
    n: int,
    rng: np.random.Generator,
    propose: Callable[[int], tuple[tuple[Array, ...], Array]],
) -> tuple[Array, ...]:
    """Exactly ``n`` accepted proposals.

    ``propose(m)`` returns ``m`` proposals (a tuple of arrays) and their acceptance
    probabilities in [0, 1]; the accepted ones are i.i.d. from the target density, so keeping
    the first ``n`` of them is exact.
    """
    kept: list[tuple[Array, ...]] = []
    have = 0
    rate = 0.5
    while have < n:
        need = n - have
        m = int(need / rate * 1.1) + 64
        cols, prob = propose(m)
        if np.any(prob > 1 + 1e-12):  # a bound that is not one would bias the sample
            raise AssertionError("area bound exceeded (synthetic sampler bug)")
        keep = rng.random(m) < prob
        rate = max(float(np.count_nonzero(keep)) / m, 1e-3)
        cols = tuple(c[keep] for c in cols)
        kept.append(cols)
        have += len(cols[0])
    return tuple(np.concatenate(c)[:n] for c in zip(*kept))


def _window(region: Mapping[str, Any], full: float = 360.0) -> tuple[float, float]:
    """``(start, width)`` in radians of the angular window ``coverage`` about ``azimuth``."""
    cov = float(region["coverage"])
    if not 0 < cov <= full:
        raise ValueError(f"coverage must be in (0, {full:g}] degrees, got {cov:g}")
    width = math.radians(cov)
    return math.radians(float(region.get("azimuth", 0.0))) - width / 2, width


def _angles(rng: np.random.Generator, m: int, region: Mapping[str, Any]) -> Array:
    start, width = _window(region)
    return start + width * rng.random(m)


def _z_range(region: Mapping[str, Any]) -> tuple[float, float]:
    z0, z1 = (float(v) for v in region["z_range"])
    if not z0 < z1:
        raise ValueError(f"z_range must be increasing, got ({z0:g}, {z1:g})")
    return z0, z1


# --- the families --------------------------------------------------------------------------
def sample_plane(p: dict[str, float], n: int, rng: np.random.Generator,
                 region: Mapping[str, Any]) -> Array:
    """A disk (or sector) of ``radius`` about the origin of ``z = 0``."""
    radius = float(region["radius"])
    if not radius > 0:
        raise ValueError("radius must be > 0")
    r = radius * np.sqrt(rng.random(n))
    t = _angles(rng, n, region)
    return np.column_stack([r * np.cos(t), r * np.sin(t), np.zeros(n)])


def _cap(n, rng, region) -> Array:
    """Unit vectors uniform on the cap (Archimedes: the cosine of the polar angle is uniform)."""
    half = float(region["coverage"])
    if not 0 < half <= 180:
        raise ValueError(f"coverage (a cap's half-width) must be in (0, 180] degrees, got {half:g}")
    cz = 1 - (1 - math.cos(math.radians(half))) * rng.random(n)
    phi = 2 * math.pi * rng.random(n)
    sz = np.sqrt(np.clip(1 - cz * cz, 0.0, None))
    u = np.column_stack([sz * np.cos(phi), sz * np.sin(phi), cz])
    return _rotate(_frame_to(region["cap_direction"]), u)


def sample_sphere(p: dict[str, float], n: int, rng: np.random.Generator,
                  region: Mapping[str, Any]) -> Array:
    """A cap of half-width ``coverage`` about ``cap_direction``."""
    return p["R"] * _cap(n, rng, region)


def sample_ellipsoid(p: dict[str, float], n: int, rng: np.random.Generator,
                     region: Mapping[str, Any]) -> Array:
    """A cap of the parametric sphere ``(x/a, y/b, z/c)``, uniform on the ellipsoid."""
    # Area of the ellipsoid D u (u on the unit sphere) is |det D| |D^-1 u| times the sphere's.
    axes = np.array([p["a"], p["b"], p["c"]])
    inv = 1.0 / axes

    def propose(m):
        u = _cap(m, rng, region)
        w = np.sqrt((u[:, 0] * inv[0]) ** 2 + (u[:, 1] * inv[1]) ** 2 + (u[:, 2] * inv[2]) ** 2)
        return (u,), w / inv.max()

    (u,) = _accept_reject(n, rng, propose)
    return u * axes


def sample_cylinder(p: dict[str, float], n: int, rng: np.random.Generator,
                    region: Mapping[str, Any]) -> Array:
    """``coverage`` degrees of the parametric angle, ``|z| <= length / 2``."""
    a, b = p["a"], p["b"]
    length = float(region["length"])
    if not length > 0:
        raise ValueError("length must be > 0")

    def propose(m):
        t = _angles(rng, m, region)
        w = np.sqrt((a * np.sin(t)) ** 2 + (b * np.cos(t)) ** 2)  # |d/dt (a cos t, b sin t)|
        return (t,), w / max(a, b)

    (t,) = _accept_reject(n, rng, propose)
    z = length * (rng.random(n) - 0.5)
    return np.column_stack([a * np.cos(t), b * np.sin(t), z])


def sample_cone(p: dict[str, float], n: int, rng: np.random.Generator,
                region: Mapping[str, Any]) -> Array:
    """``coverage`` degrees of the parametric angle, ``z`` in ``z_range``."""
    # P(z, t) = z (a cos t, b sin t, 1): |P_z x P_t| = |z| sqrt(b^2 cos^2 + a^2 sin^2 + a^2 b^2)
    a, b = p["a"], p["b"]
    z0, z1 = _z_range(region)
    zmax = max(abs(z0), abs(z1))
    bound = zmax * math.sqrt(max(a, b) ** 2 + (a * b) ** 2)

    def propose(m):
        z = z0 + (z1 - z0) * rng.random(m)
        t = _angles(rng, m, region)
        w = np.abs(z) * np.sqrt((b * np.cos(t)) ** 2 + (a * np.sin(t)) ** 2 + (a * b) ** 2)
        return (z, t), w / bound

    z, t = _accept_reject(n, rng, propose)
    return np.column_stack([a * z * np.cos(t), b * z * np.sin(t), z])


def _graph_over_ellipse(p, n, rng, region, height):
    """Paraboloids: ``(a r cos t, b r sin t, height(r, t))``, r <= extent; dx dy = a b r dr dt.

    Both have ``|grad z|^2 = 4 r^2 (cos^2 t / a^2 + sin^2 t / b^2)``.
    """
    a, b = p["a"], p["b"]
    extent = float(region["extent"])
    if not extent > 0:
        raise ValueError("extent must be > 0")
    bound = math.sqrt(1 + 4 * extent**2 / min(a, b) ** 2)

    def propose(m):
        r = extent * np.sqrt(rng.random(m))  # density proportional to r
        t = _angles(rng, m, region)
        w = np.sqrt(1 + 4 * r * r * (np.cos(t) ** 2 / a**2 + np.sin(t) ** 2 / b**2))
        return (r, t), w / bound

    r, t = _accept_reject(n, rng, propose)
    return np.column_stack([a * r * np.cos(t), b * r * np.sin(t), height(r, t)])


def sample_paraboloid(p: dict[str, float], n: int, rng: np.random.Generator,
                      region: Mapping[str, Any]) -> Array:
    """The graph over ``x^2/a^2 + y^2/b^2 <= extent^2``."""
    return _graph_over_ellipse(p, n, rng, region, lambda r, t: r * r)


def sample_hyperbolic_paraboloid(p: dict[str, float], n: int, rng: np.random.Generator,
                                 region: Mapping[str, Any]) -> Array:
    """The saddle over ``x^2/a^2 + y^2/b^2 <= extent^2``."""
    return _graph_over_ellipse(p, n, rng, region, lambda r, t: r * r * np.cos(2 * t))


def sample_hyperboloid_one(p: dict[str, float], n: int, rng: np.random.Generator,
                           region: Mapping[str, Any]) -> Array:
    """``coverage`` degrees of the parametric angle, ``z`` in ``z_range``."""
    # P(z, t) = (a q cos t, b q sin t, z), q = sqrt(1 + z^2/c^2), q q' = z / c^2:
    # |P_z x P_t|^2 = q^2 (b^2 cos^2 t + a^2 sin^2 t) + a^2 b^2 z^2 / c^4, increasing in |z|.
    a, b, c = p["a"], p["b"], p["c"]
    z0, z1 = _z_range(region)
    zmax = max(abs(z0), abs(z1))
    bound = math.sqrt((1 + zmax**2 / c**2) * max(a, b) ** 2 + (a * b * zmax / c**2) ** 2)

    def propose(m):
        z = z0 + (z1 - z0) * rng.random(m)
        t = _angles(rng, m, region)
        q2 = 1 + z * z / c**2
        w = np.sqrt(q2 * ((b * np.cos(t)) ** 2 + (a * np.sin(t)) ** 2) + (a * b * z / c**2) ** 2)
        return (z, t), w / bound

    z, t = _accept_reject(n, rng, propose)
    q = np.sqrt(1 + z * z / c**2)
    return np.column_stack([a * q * np.cos(t), b * q * np.sin(t), z])


def sample_hyperboloid_two(p: dict[str, float], n: int, rng: np.random.Generator,
                           region: Mapping[str, Any]) -> Array:
    """The upper sheet for ``z`` in ``z_range`` (both with ``both_sheets``)."""
    # Upper sheet z = c sqrt(1 + r^2) over (a r cos t, b r sin t): dx dy = a b r dr dt and
    # |grad z|^2 = c^2 r^2 / (1 + r^2) (cos^2 t / a^2 + sin^2 t / b^2), increasing in r.
    a, b, c = p["a"], p["b"], p["c"]
    z0, z1 = _z_range(region)
    if z0 < c * (1 - 1e-12):
        raise ValueError(
            f"hyperboloid-two-sheets: z_range is on the upper sheet, z >= c = {c:g};"
            f" got {z0:g}"
        )
    r0sq, r1sq = max(z0 * z0 / c**2 - 1, 0.0), z1 * z1 / c**2 - 1
    bound = math.sqrt(1 + c**2 * r1sq / (1 + r1sq) / min(a, b) ** 2)

    def propose(m):
        r = np.sqrt(r0sq + (r1sq - r0sq) * rng.random(m))  # density proportional to r
        t = _angles(rng, m, region)
        f = c**2 * r * r / (1 + r * r)
        w = np.sqrt(1 + f * (np.cos(t) ** 2 / a**2 + np.sin(t) ** 2 / b**2))
        return (r, t), w / bound

    r, t = _accept_reject(n, rng, propose)
    z = c * np.sqrt(1 + r * r)
    if region["both_sheets"]:
        z = np.where(rng.random(n) < 0.5, -z, z)
    return np.column_stack([a * r * np.cos(t), b * r * np.sin(t), z])


def sample_torus(p: dict[str, float], n: int, rng: np.random.Generator,
                 region: Mapping[str, Any]) -> Array:
    """``coverage`` degrees of longitude, the whole tube circle."""
    c, a = p["c"], p["a"]

    def propose(m):
        v = 2 * math.pi * rng.random(m)
        return (v,), (c + a * np.cos(v)) / (c + a)  # dA = a (c + a cos v) du dv

    (v,) = _accept_reject(n, rng, propose)
    u = _angles(rng, n, region)
    rho = c + a * np.cos(v)
    return np.column_stack([rho * np.cos(u), rho * np.sin(u), a * np.sin(v)])


def tube_inside(p: dict[str, float]) -> None:
    """The torus's own check: its tube must not reach the axis."""
    if not p["a"] < p["c"]:
        raise ValueError("torus: the tube radius a must be smaller than c")


@dataclass(frozen=True)
class Sampler:
    """How :func:`sample_cloud` draws one surface type (its entry in the fitting rules).

    Attributes
    ----------
    sample : callable
        ``sample(params, n, rng, region)``: ``n`` points uniform by area on the patch, in
        standard position.
    region : callable
        ``region(params)``: the default patch options (``coverage`` and the type's others).
    check : callable, optional
        ``check(params)`` raises ``ValueError`` for parameters the sampler cannot use beyond
        being finite and positive.
    """

    sample: Callable[..., Array]
    region: Callable[[dict[str, float]], dict[str, Any]]
    check: Callable[[dict[str, float]], None] | None = None


def _sampler(kind: str) -> Sampler:
    from meshmap.fitting.rules import RULES  # the entries refer to this module's samplers

    if kind not in RULES:
        raise ValueError(f"unknown family {kind!r} (families: {', '.join(RULES)})")
    return RULES[kind].sampler


def _resolve_params(kind: str, sampler: Sampler, params: Mapping[str, float] | None) -> dict:
    """The parameters of the type's Shape, ``b = a`` style defaults filled in, checked."""
    from meshmap.surfaces import shape_class

    specs = shape_class(kind).PARAMS
    names = [spec.name for spec in specs]
    given = dict(params or {})
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise ValueError(f"{kind}: unknown parameter {unknown[0]!r} (parameters:"
                         f" {', '.join(names) or 'none'})")
    out: dict[str, float] = {}
    for spec in specs:
        if spec.name in given:
            value = float(given[spec.name])
        elif spec.default_from is not None:
            value = out[spec.default_from]
        else:
            raise ValueError(f"{kind}: missing parameter {spec.name}")
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{kind}: parameter {spec.name} must be finite and > 0, got"
                             f" {value:g}")
        out[spec.name] = value
    if sampler.check is not None:
        sampler.check(out)
    return out


def _scale(kind: str, params: dict[str, float]) -> float:
    """The Shape's ``size``."""
    from meshmap.surfaces import shape_class

    return float(shape_class(kind)(**params).size)


def sample_cloud(
    kind: str,
    params: Mapping[str, float] | None,
    n: int,
    *,
    coverage: float | None = None,
    noise: float = 0.0,
    outliers: float = 0.0,
    rotation: ArrayLike | str | None = None,
    center: ArrayLike | None = None,
    seed: int | np.random.Generator | None = 0,
    **region: Any,
) -> Cloud:
    """``n`` points uniform by area on a patch of a surface, posed, noisy, with outliers.

    Parameters
    ----------
    kind : str
        A surface type with a fitting entry (:data:`meshmap.fitting.rules.RULES`: every type
        of :mod:`meshmap.surfaces`; the module doc lists them with their patches).
    params : mapping
        The family's parameters (``b`` defaults to ``a`` where the table says so).
    n : int
        Number of points returned, outliers included.
    coverage : float, optional
        Angular size of the patch in degrees (its meaning per family is in the module doc);
        defaults to the whole sphere or ellipsoid and 360 degrees around the axis otherwise.
    noise : float
        Gaussian noise per coordinate, ``sigma = noise * scale`` (see :attr:`Cloud.scale`).
    outliers : float
        Fraction of the ``n`` points, in ``[0, 1)``, replaced by uniform points in the inliers'
        bounding box enlarged by 20 % per side.
    rotation : (3, 3) float or "random", optional
        ``world = rotation @ local + center``; identity by default; ``"random"`` draws one
        uniformly, first thing from the seed (so the pose depends on the seed, not on ``n``).
    center : (3,) float, optional
        World position of the local origin (zero by default).
    seed : int or Generator
        Everything is drawn from ``np.random.default_rng(seed)``.
    **region
        The family's other patch options (``cap_direction``, ``length``, ``z_range``,
        ``extent``, ``radius``, ``azimuth`` in degrees, ``both_sheets``).

    Returns
    -------
    Cloud
    """
    sampler = _sampler(kind)
    n = int(n)
    if n < 1:
        raise ValueError("n must be >= 1")
    if not 0 <= outliers < 1:
        raise ValueError("outliers is a fraction in [0, 1)")
    if not (noise >= 0 and math.isfinite(noise)):
        raise ValueError("noise must be >= 0")
    p = _resolve_params(kind, sampler, params)
    opts = sampler.region(p)
    unknown = sorted(set(region) - set(opts))
    if unknown:
        raise TypeError(f"{kind}: unknown region option {unknown[0]!r} (options:"
                        f" coverage, {', '.join(k for k in opts if k != 'coverage')})")
    opts.update(region)
    if coverage is not None:
        opts["coverage"] = float(coverage)

    rng = np.random.default_rng(seed)
    if isinstance(rotation, str):
        if rotation != "random":
            raise ValueError("rotation must be a 3x3 matrix, None or 'random'")
        rot = random_rotation(rng)
    else:
        rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
        if rot.shape != (3, 3) or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-9) \
                or np.linalg.det(rot) < 0:
            raise ValueError("rotation must be a proper 3x3 rotation matrix")
    ctr = np.zeros(3) if center is None else np.asarray(center, dtype=np.float64).reshape(3)

    n_out = round(outliers * n)
    n_in = n - n_out
    if n_in < 1:
        raise ValueError("no inliers left: lower `outliers`")
    local = sampler.sample(p, n_in, rng, opts)
    pts = _rotate(rot, local) if not np.array_equal(rot, np.eye(3)) else local
    pts += ctr
    scale = _scale(kind, p)
    sigma = float(noise) * scale
    if sigma > 0:
        pts += rng.normal(0.0, sigma, size=pts.shape)
    if n_out:
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        pad = 0.2 * (hi - lo)
        pts = np.concatenate([pts, rng.uniform(lo - pad, hi + pad, size=(n_out, 3))])
    flag = np.zeros(n, dtype=bool)
    flag[:n_in] = True
    order = rng.permutation(n)
    return Cloud(points=pts[order], inlier=flag[order], kind=kind, params=p, rotation=rot,
                 center=ctr, scale=scale, sigma=sigma, region=opts)


# --- a part on its table -----------------------------------------------------------------
#: The labels of :attr:`Scene.label`; strays are STRAY, STRAY + 1, ...
PART, TABLE, CLAMP, STRAY, OUTLIER = 0, 1, 2, 3, -1


@dataclass(frozen=True, eq=False)
class Scene:
    """A synthetic scan of a part on a table, with what each point is.

    Attributes
    ----------
    points : (n, 3) float
        World coordinates, in random order.
    label : (n,) int
        :data:`PART`, :data:`TABLE`, :data:`CLAMP`, ``STRAY + k`` for the k-th stray cluster,
        :data:`OUTLIER`.
    part : Cloud
        The part's truth (family, parameters, pose in world coordinates, noise); its
        ``points`` are the part's points of the scene.
    table_normal : (3,) float
        Unit normal of the table plane, towards the part.
    table_offset : float
        ``table_normal . p = table_offset`` on the table.
    """

    points: Array
    label: NDArray[np.int64]
    part: Cloud
    table_normal: Array
    table_offset: float

    def count(self, label: int) -> int:
        """Number of points with this label."""
        return int(np.count_nonzero(self.label == label))


def _box_surface(n: int, rng: np.random.Generator, lo: Array, hi: Array) -> Array:
    """``n`` points uniform by area on a box's top and four sides (not its bottom)."""
    w = hi - lo
    areas = np.array([w[0] * w[1], w[1] * w[2], w[1] * w[2], w[0] * w[2], w[0] * w[2]])
    face = rng.choice(5, size=n, p=areas / areas.sum())
    p = lo + w * rng.random((n, 3))
    p[face == 0, 2] = hi[2]
    p[face == 1, 0] = lo[0]
    p[face == 2, 0] = hi[0]
    p[face == 3, 1] = lo[1]
    p[face == 4, 1] = hi[1]
    return p


def part_on_table(n: int, *, part: str = "sphere", size: float = 40.0, table: float = 0.6,
                  clamp: float = 0.05, strays: float = 0.03, stray_count: int = 3,
                  outliers: float = 0.01, noise: float = 0.002,
                  rotation: ArrayLike | str | None = None, center: ArrayLike | None = None,
                  seed: int | np.random.Generator | None = 0) -> Scene:
    """A scan of a curved part on a table, with a clamp touching it and stray clusters.

    In the scene's own frame the table is the plane ``z = 0``, a square of side ``5 r``
    (``r`` the radius of the part's footprint) less the footprint the part hides. The part:

    * ``sphere``: a cap of half-width 60 degrees of a sphere of radius ``size``, dome up, its
      rim on the table (``r = size sin 60``);
    * ``cylinder``: the upper half of a circular cylinder of radius ``size`` and length
      ``2 size`` lying on the table, axis along y (``r = size``; the lower half, not
      scanned, touches the table).

    The clamp is a box (``0.4 size`` along x, ``0.6 size`` along y, ``0.5 size`` high for the
    sphere, ``1.1 size`` for the cylinder) on the table, its inner face at ``x = 0.95 r``: it
    presses into the part (the points of each inside the other are hidden). Stray clusters are
    Gaussian balls (standard deviation ``0.03 size``) above the table, between 1.4 r and 2.2 r
    from the part's axis, away from the clamp. Outliers are uniform in the scene's bounding box. The part, table and clamp
    get Gaussian noise of ``noise * size`` per coordinate. The whole scene is then posed:
    ``world = rotation @ scene + center``.

    Parameters
    ----------
    n : int
        Number of points.
    part : {"sphere", "cylinder"}
    size : float
        The part's radius.
    table, clamp, strays, outliers : float
        Fractions of the ``n`` points on the table, the clamp, the stray clusters (shared
        equally by ``stray_count`` of them) and uniform outliers; the part has the rest.
    noise : float
        Relative noise (of ``size``).
    rotation : (3, 3) float or "random", optional
        Pose of the scene (identity by default; ``"random"`` drawn first from the seed).
    center : (3,) float, optional
        World position of the scene's origin.
    seed : int or Generator

    Returns
    -------
    Scene
    """
    if part not in ("sphere", "cylinder"):
        raise ValueError(f"part must be 'sphere' or 'cylinder', got {part!r}")
    shares = np.array([table, clamp, strays, outliers], dtype=float)
    if np.any(shares < 0) or shares.sum() >= 1:
        raise ValueError("table, clamp, strays and outliers are fractions summing below 1")
    rng = np.random.default_rng(seed)
    rot = random_rotation(rng) if isinstance(rotation, str) and rotation == "random" else (
        np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64))
    ctr = np.zeros(3) if center is None else np.asarray(center, dtype=np.float64).reshape(3)
    n_table, n_clamp, n_strays, n_out = (round(float(s) * n) for s in shares)
    n_part = n - n_table - n_clamp - n_strays - n_out
    sigma = noise * size

    if part == "sphere":
        drop = size * math.cos(math.radians(60.0))
        part_rot, part_ctr = np.eye(3), np.array([0.0, 0.0, -drop])
        footprint = size * math.sin(math.radians(60.0))
        draw = {"kind": "sphere", "params": {"R": size}, "coverage": 60.0}
    else:
        part_rot = np.column_stack([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        part_ctr = np.array([0.0, 0.0, size])
        footprint = size
        draw = {"kind": "cylinder", "params": {"a": size}, "coverage": 180.0,
                "length": 2 * size}
    # high enough to press into the part's scanned surface
    box_lo = np.array([0.95 * footprint, -0.3 * size, 0.0])
    box_hi = box_lo + np.array([0.4 * size, 0.6 * size,
                                (0.5 if part == "sphere" else 1.1) * size])

    def inside_part(p: Array) -> Array:
        local = (p - part_ctr) @ part_rot
        if part == "sphere":
            return np.sum(local ** 2, axis=1) < size ** 2
        return (local[:, 0] ** 2 + local[:, 1] ** 2 < size ** 2) & (np.abs(local[:, 2]) < size)

    def inside_box(p: Array) -> Array:
        return np.all((p > box_lo) & (p < box_hi), axis=1)

    def part_points(m: int) -> Array:
        out, have = [], 0
        while have < m:
            c = sample_cloud(draw["kind"], draw["params"], 2 * (m - have) + 64,
                             coverage=draw["coverage"], rotation=part_rot, center=part_ctr,
                             seed=rng, **({"length": draw["length"]} if "length" in draw
                                          else {}))
            p = c.points[~inside_box(c.points)]
            out.append(p)
            have += len(p)
        return np.concatenate(out)[:m]

    def rejection(m: int, draw_one: Callable[[int], Array], ok: Callable[[Array], Array]):
        out, have = [], 0
        while have < m:
            p = draw_one(2 * (m - have) + 64)
            p = p[ok(p)]
            out.append(p)
            have += len(p)
        return np.concatenate(out)[:m]

    half = 2.5 * footprint
    pts_part = part_points(n_part)
    pts_table = rejection(
        n_table,
        lambda m: np.column_stack([rng.uniform(-half, half, (m, 2)), np.zeros(m)]),
        lambda p: ~((np.hypot(p[:, 0], p[:, 1]) < footprint) if part == "sphere"
                    else (np.abs(p[:, 0]) < footprint) & (np.abs(p[:, 1]) < size))
        & ~inside_box(p + [0.0, 0.0, 1e-9]))
    pts_clamp = rejection(n_clamp, lambda m: _box_surface(m, rng, box_lo, box_hi),
                          lambda p: ~inside_part(p))
    surface = np.concatenate([pts_part, pts_table, pts_clamp])
    surface += rng.normal(0.0, sigma, size=surface.shape)
    per = np.diff(np.round(np.linspace(0, n_strays, stray_count + 1)).astype(int)) \
        if stray_count > 0 else np.zeros(0, int)
    blobs, blob_labels = [], []
    for k, m in enumerate(per):
        angle = math.radians(60.0 + 240.0 * (k + 0.5) / len(per)) + rng.uniform(-0.2, 0.2)
        radius = footprint * rng.uniform(1.4, 2.2)
        at = np.array([radius * math.cos(angle), radius * math.sin(angle),
                       size * rng.uniform(0.15, 0.6)])
        blobs.append(at + rng.normal(0.0, 0.03 * size, (m, 3)))
        blob_labels.append(np.full(m, STRAY + k))
    pts = np.concatenate([surface, *blobs]) if blobs else surface
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pts = np.concatenate([pts, rng.uniform(lo, hi, (n_out, 3))])
    label = np.concatenate([np.full(n_part, PART), np.full(n_table, TABLE),
                            np.full(n_clamp, CLAMP), *blob_labels,
                            np.full(n_out, OUTLIER)]).astype(np.int64)
    world = _rotate(rot, pts) + ctr
    order = rng.permutation(n)
    world, label = world[order], label[order]
    truth_rot = rot @ part_rot
    cloud = Cloud(points=world[label == PART], inlier=np.ones(n_part, bool),
                  kind=draw["kind"], params=dict(draw["params"]) if part == "sphere"
                  else {"a": size, "b": size}, rotation=truth_rot,
                  center=rot @ part_ctr + ctr, scale=size, sigma=sigma,
                  region={"coverage": draw["coverage"]})
    normal = rot[:, 2].copy()
    return Scene(points=world, label=label, part=cloud, table_normal=normal,
                 table_offset=float(normal @ ctr))

"""Point + normal + Jacobian for 1M (u, v) on each surface, beside bare numpy.

For every surface's default (``auto``) map, ``Surface.evaluate`` is timed against a bare numpy
evaluation of the same formula written out here, in the same run; the bare result is checked
to agree (so both compute the same thing). Goal: within 2x of bare numpy.
Machines here are noisy: medians of several runs are quoted, and the ratio is what counts.
``--maps all`` adds the paper's own maps (eqs. 11, 13, 15, 17, 18, 20, 22) for every example.

Each bare function takes ``(uv, params, chart)``: plain arrays and the shape's parameters; the
chart is only used, where a comment says so, for a precomputed constant or table that is part
of the formula (an iteration count, an inverse-arc-length table). Chart centres are the
defaults, so their constants (angles, scales) are worked out from the parameters here.

    python benchmarks/bench_surfaces.py [--n 1000000] [--repeat 5] [--maps auto|all]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from meshmap import make_surface


def _unit_normal(du, dv):
    """``du x dv / |du x dv|`` (pass ``dv, du`` for maps whose ``du x dv`` points inwards).

    Written by components, as meshmap does, so the comparison is not flattered by the slower
    ``np.cross``.
    """
    n = np.column_stack([
        du[:, 1] * dv[:, 2] - du[:, 2] * dv[:, 1],
        du[:, 2] * dv[:, 0] - du[:, 0] * dv[:, 2],
        du[:, 0] * dv[:, 1] - du[:, 1] * dv[:, 0],
    ])
    return n / np.sqrt(np.einsum("ij,ij->i", n, n))[:, None]


def _result(pts, du, dv, outward=True):
    """Points, unit normals (outward: ``du x dv``, else ``dv x du``) and Jacobians (N, 3, 2)."""
    n = _unit_normal(du, dv) if outward else _unit_normal(dv, du)
    return pts, n, np.stack([du, dv], -1)


def _hermite_inverse(s, table):
    """``t(s)`` from a cubic Hermite table of the inverse of a periodic integral.

    ``table`` is meshmap's precomputed ``PeriodicInverse`` (its coefficients, panel width and
    period): a table that is part of the formula, built once per shape. The per-point work,
    reduction by the period and the Hermite cubic on the panel, is written out here.
    """
    assert not table.polish, "the examples' tables need no Newton polish"
    turns = np.floor(s / table.total)
    x = (s - turns * table.total) / table.step
    k = np.minimum(x.astype(np.intp), table.n - 1)
    tau = x - k
    c0, c1, c2, c3 = table.coef[k].T
    return c0 + tau * (c1 + tau * (c2 + tau * c3)) + 2 * math.pi * turns


# Bare numpy versions of each map, standard position, default chart centre ------------------
def bare_plane(uv, p, chart):
    """Identity map of the plane: ``(u, v, 0)``."""
    pts = np.column_stack([uv, np.zeros(len(uv))])
    du = np.broadcast_to([1.0, 0.0, 0.0], pts.shape)
    dv = np.broadcast_to([0.0, 1.0, 0.0], pts.shape)
    return _result(pts, du, dv)


def bare_cylinder_unroll(uv, p, chart):
    """Unrolled cylinder about (a, 0, 0): ``(a cos t, b sin t, u)``, ``v`` = arc length from t = 0.

    Circular: ``t = v / a``. Elliptic: ``t = s^-1(v)`` by the shape's Hermite table (chart's
    ``_t_of_s``). ``dP/du = z``, ``dP/dv`` = unit tangent of the section; du x dv points inwards.
    """
    a, b = p["a"], p["b"]
    u, v = uv[:, 0], uv[:, 1]
    t = v / a if a == b else _hermite_inverse(v, chart._t_of_s)
    c, s = np.cos(t), np.sin(t)
    zero, one = np.zeros(len(uv)), np.ones(len(uv))
    pts = np.column_stack([a * c, b * s, u])
    du = np.column_stack([zero, zero, one])
    if a == b:
        dv = np.column_stack([-s, c, zero])
    else:
        speed = np.hypot(a * s, b * c)
        dv = np.column_stack([-a * s / speed, b * c / speed, zero])
    return _result(pts, du, dv, outward=False)


def bare_cone_develop(uv, p, chart):
    """Development of the upper nappe about (a, 0, 1): ``P = rho e(t)`` from flat polar coordinates.

    ``(rho, th)`` are polar about the flat apex ``(-rho0, 0)``, ``rho0 = sqrt(a^2 + 1)``; ``e(t)``
    is the unit generator direction, ``w`` its unit tangent, ``dP/du = cos th e - sin th w`` and
    ``dP/dv = sin th e + cos th w``; du x dv points inwards. Circular (half-angle ``alpha``,
    ``sin alpha = a / rho0``): ``t = th / sin alpha``, ``e = (sin alpha cos t, sin alpha sin t,
    cos alpha)``, ``w = (-sin t, cos t, 0)``. Elliptic: ``t = psi^-1(th)`` by the shape's Hermite
    table (chart's ``_t_of_psi``), ``e = d / |d|`` with ``d = (a cos t, b sin t, 1)`` and ``w`` the
    part of ``d'`` orthogonal to ``d``, normalised.
    """
    a, b = p["a"], p["b"]
    rho0 = math.sqrt(a * a + 1.0)
    big_x, big_y = uv[:, 0] + rho0, uv[:, 1]
    rho = np.hypot(big_x, big_y)
    th = np.arctan2(big_y, big_x)
    n = len(uv)
    if a == b:
        sin_al, cos_al = a / rho0, 1.0 / rho0
        t = th / sin_al
        c, s = np.cos(t), np.sin(t)
        e = np.column_stack([sin_al * c, sin_al * s, np.full(n, cos_al)])
        w = np.column_stack([-s, c, np.zeros(n)])
    else:
        t = _hermite_inverse(th, chart._t_of_psi)
        c, s = np.cos(t), np.sin(t)
        d = np.column_stack([a * c, b * s, np.ones(n)])
        dd = np.sum(d * d, axis=1)
        e = d / np.sqrt(dd)[:, None]
        d1 = np.column_stack([-a * s, b * c, np.zeros(n)])  # d'(t)
        w = d1 * dd[:, None] - d * np.sum(d * d1, axis=1)[:, None]
        w /= np.linalg.norm(w, axis=1, keepdims=True)
    ct, st = (big_x / rho)[:, None], (big_y / rho)[:, None]
    return _result(e * rho[:, None], ct * e - st * w, st * e + ct * w, outward=False)


def bare_sphere_stereographic(uv, p, chart):
    """Stereographic about the north pole, unit scale there: x = 4R^2 xi / (4R^2 + rho^2)."""
    r = p["R"]
    u, v = uv[:, 0], uv[:, 1]
    q = 4 * r * r
    den = q + u * u + v * v
    x, y = q * u / den, q * v / den
    z = r * (q - u * u - v * v) / den
    d2 = den * den
    du = np.column_stack([q * (den - 2 * u * u) / d2, -2 * q * u * v / d2, -4 * r * q * u / d2])
    dv = np.column_stack([-2 * q * u * v / d2, q * (den - 2 * v * v) / d2, -4 * r * q * v / d2])
    return _result(np.column_stack([x, y, z]), du, dv)


def bare_ellipsoid_conformal(uv, p, chart):
    """Conformal spheroid map about the north pole: stereographic -> conformal sphere -> spheroid.

    ``Q`` on the unit sphere (scale ``1/m0``), then the geodetic latitude from the conformal
    one by Newton on ``y = atanh(sin phi)`` (the chart's fixed ``iterations`` count), then
    ``P = (m Q_x, m Q_y, c^2 sigma / (a W))`` (module docstring of meshmap.surfaces.ellipsoid).
    For a sphere ``e^2 = 0``: no iterations, ``eta = 0``.
    """
    a, c = p["a"], p["c"]
    e2 = 1 - (c / a) ** 2
    e = math.sqrt(abs(e2))
    if e2 > 0:
        def eta(x):
            return e * np.arctanh(e * x)
    else:
        def eta(x):
            return -e * np.arctan(e * x)
    eta1 = float(eta(1.0))
    lam = math.exp(eta1) * math.sqrt(1 - e2) / a  # 1 / m0: scale 1 at the pole
    w1, w2 = 0.5 * lam * uv[:, 0], 0.5 * lam * uv[:, 1]
    q = w1 * w1 + w2 * w2
    f = 1 / (1 + q)
    qx, qy, qz = 2 * w1 * f, 2 * w2 * f, (1 - q) * f
    psi = np.minimum(np.arcsinh(np.abs(qz) / np.hypot(qx, qy)), 40 + max(0, -eta1))
    bound = np.minimum if e2 > 0 else np.maximum  # start from the tighter one-sided bound
    y = bound(psi / (1 - e2), psi + eta1)
    for _ in range(chart.iterations):
        s = np.tanh(y)
        y = y - (y - eta(s) - psi) * (1 - e2 * s * s) / (1 - e2)
    sig = np.copysign(np.tanh(y), qz)
    k = np.exp(-eta(sig))
    big_w2 = 1 - e2 * sig * sig
    big_w = np.sqrt(big_w2)
    hi, lo = (1 + sig) * k, (1 - sig) / k
    m = 0.5 * a * (hi + lo) / big_w
    pts = np.column_stack([m * qx, m * qy, c * c / a * sig / big_w])
    d_a = k - 1 / k - e2 / big_w2 * (hi - lo)
    dm = 0.5 * a / big_w * (d_a + (hi + lo) * e2 * sig / big_w2) * big_w2 * big_w2 * m * m / c**2
    dz = big_w * m * m / a
    g = lam * f * f
    qu = [g * (1 - w1 * w1 + w2 * w2), -2 * g * w1 * w2, -2 * g * w1]  # dQ/du
    qv = [-2 * g * w1 * w2, g * (1 + w1 * w1 - w2 * w2), -2 * g * w2]  # dQ/dv
    du = np.column_stack([m * qu[0] + dm * qx * qu[2], m * qu[1] + dm * qy * qu[2], dz * qu[2]])
    dv = np.column_stack([m * qv[0] + dm * qx * qv[2], m * qv[1] + dm * qy * qv[2], dz * qv[2]])
    return _result(pts, du, dv)


def bare_ellipsoid_stretched(uv, p, chart):
    """North-pole stretched stereographic: diag(a,b,c) applied to the unit sphere's projection."""
    ax = np.array([p["a"], p["b"], p["c"]])
    lam = 1 / math.sqrt(ax[0] * ax[1])
    w1, w2 = 0.5 * lam * uv[:, 0], 0.5 * lam * uv[:, 1]
    q = w1 * w1 + w2 * w2
    f = 1 / (1 + q)
    pts = np.column_stack([2 * w1 * f, 2 * w2 * f, (1 - q) * f]) * ax
    g = lam * f * f
    du = np.column_stack([g * (1 - w1 * w1 + w2 * w2), -2 * g * w1 * w2, -2 * g * w1]) * ax
    dv = np.column_stack([-2 * g * w1 * w2, g * (1 + w1 * w1 - w2 * w2), -2 * g * w2]) * ax
    return _result(pts, du, dv)


def bare_paraboloid_conformal(uv, p, chart):
    """Isothermal map of ``z = r^2 / A``, ``A = ab``, about the vertex, stretched by (a, b) / m.

    ``m = sqrt(ab)``, ``Z = uv`` (scale 1 at the vertex), ``R = |Z|``; ``lambda = r / R`` solves
    ``ln lambda + p - log1p(p / 2) = 0`` (``q = sqrt(1 + 4 r^2 / A^2)``, ``p = q - 1``) by
    Newton-Halley from an upper bound, as many steps as meshmap takes (at most 8, stopping when
    every step is below 1e-7). Point ``(sx lambda Z_x, sy lambda Z_y, lambda^2 R^2 / A)``;
    ``d(lambda Z)/dZ = lambda (I - mu Z Z^T)``, ``mu = 4 lambda^2 / (A^2 q (q + 1))``.
    ``a = b`` is the conformal map, otherwise the stretched one. du x dv points inwards.
    """
    big_a = p["a"] * p["b"]
    sx, sy = math.sqrt(p["a"] / p["b"]), math.sqrt(p["b"] / p["a"])
    zx, zy = uv[:, 0], uv[:, 1]
    big_r = np.maximum(np.hypot(zx, zy), 1e-300 * big_a)
    big_t = np.log(big_r / big_a)
    y = 2 / (np.sqrt(big_t * big_t + 4) - big_t)  # root of y - 1/y = T: an upper bound on p
    lam = np.minimum(0.5 * big_a * np.sqrt(y * (y + 2)) / big_r, 1.0)
    ell = np.log(lam)
    for _ in range(8):
        x = 4 * (lam * big_r / big_a) ** 2
        q = np.sqrt(1 + x)
        pp = x / (q + 1)
        h = (ell + pp - np.log1p(0.5 * pp)) / q  # Newton step
        h /= np.maximum(1 - 0.5 * h * x / (q * q), 0.5)  # Halley's correction
        ell -= h
        lam *= np.exp(-h)
        if not np.any(np.abs(h) > 1e-7):
            break
    q = np.sqrt(1 + 4 * (lam * big_r / big_a) ** 2)
    lx, ly = lam * zx, lam * zy
    pts = np.column_stack([sx * lx, sy * ly, (lx * lx + ly * ly) / big_a])
    mu = 4 * lam * lam / (big_a * big_a * q * (q + 1))
    dz = 2 * lam * lam / (big_a * q)
    du = np.column_stack([sx * lam * (1 - mu * zx * zx), -sy * lam * mu * zx * zy, dz * zx])
    dv = np.column_stack([-sx * lam * mu * zx * zy, sy * lam * (1 - mu * zy * zy), dz * zy])
    return _result(pts, du, dv, outward=False)


def bare_torus_conformal(uv, p, chart):
    """Isothermal torus map about (c, 0, a): longitude ``u / c`` and ``psi = psi0 + e v / (a c)``.

    ``e = sqrt(c^2 - a^2)``, ``psi0 = atan2(e, a)`` (the top of the tube) and the scale there
    ``s0 = c``. ``D = c - a cos psi``: point ``(e^2/D cos u', e^2/D sin u', a e sin psi / D)``;
    with ``f = e^2 / (D c)``, ``cos v = (c cos psi - a) / D``, ``sin v = e sin psi / D``:
    ``dP/du = f (-sin u', cos u', 0)``, ``dP/dv = f (-sin v cos u', -sin v sin u', cos v)``.
    """
    c, a = p["c"], p["a"]
    e = math.sqrt(c * c - a * a)
    lon = uv[:, 0] / c
    psi = math.atan2(e, a) + uv[:, 1] * (e / (a * c))
    cu, su = np.cos(lon), np.sin(lon)
    cp, sp = np.cos(psi), np.sin(psi)
    den = c - a * cp
    rho = e * e / den
    pts = np.column_stack([rho * cu, rho * su, a * e * sp / den])
    f = rho / c
    cv, sv = (c * cp - a) / den, e * sp / den
    du = np.column_stack([-f * su, f * cu, np.zeros(len(uv))])
    dv = np.column_stack([-f * sv * cu, -f * sv * su, f * cv])
    return _result(pts, du, dv)


# The paper's maps, verbatim ----------------------------------------------------------------
def bare_cylinder_paper(uv, p, chart):
    """Eq. (11): ``(a cos v, b sin v, u)``; du x dv points inwards."""
    a, b = p["a"], p["b"]
    c, s = np.cos(uv[:, 1]), np.sin(uv[:, 1])
    zero, one = np.zeros(len(uv)), np.ones(len(uv))
    pts = np.column_stack([a * c, b * s, uv[:, 0]])
    return _result(pts, np.column_stack([zero, zero, one]),
                   np.column_stack([-a * s, b * c, zero]), outward=False)


def bare_torus_paper(uv, p, chart):
    """Eq. (13): ``((c + a cos v) cos u, (c + a cos v) sin u, a sin v)``."""
    c, a = p["c"], p["a"]
    cu, su = np.cos(uv[:, 0]), np.sin(uv[:, 0])
    cv, sv = np.cos(uv[:, 1]), np.sin(uv[:, 1])
    rho = c + a * cv
    pts = np.column_stack([rho * cu, rho * su, a * sv])
    du = np.column_stack([-rho * su, rho * cu, np.zeros(len(uv))])
    dv = np.column_stack([-a * sv * cu, -a * sv * su, a * cv])
    return _result(pts, du, dv)


def bare_paraboloid_paper(uv, p, chart):
    """Eq. (15): ``(a sqrt(u) cos v, b sqrt(u) sin v, u)``; du x dv points inwards."""
    a, b = p["a"], p["b"]
    su = np.sqrt(uv[:, 0])
    cv, sv = np.cos(uv[:, 1]), np.sin(uv[:, 1])
    pts = np.column_stack([a * su * cv, b * su * sv, uv[:, 0]])
    du = np.column_stack([0.5 * a * cv / su, 0.5 * b * sv / su, np.ones(len(uv))])
    dv = np.column_stack([-a * su * sv, b * su * cv, np.zeros(len(uv))])
    return _result(pts, du, dv, outward=False)


def bare_sphere_paper(uv, p, chart):
    """Eq. (17): stereographic about the south pole, ``x = 2R^2 u / (R^2 + rho^2)``,
    ``z = R (rho^2 - R^2) / (R^2 + rho^2)``; du x dv points inwards."""
    r = p["R"]
    u, v = uv[:, 0], uv[:, 1]
    q = r * r
    den = q + u * u + v * v
    d2 = den * den
    pts = np.column_stack([2 * q * u / den, 2 * q * v / den, r * (den - 2 * q) / den])
    du = np.column_stack([2 * q * (den - 2 * u * u) / d2, -4 * q * u * v / d2, 4 * r * q * u / d2])
    dv = np.column_stack([-4 * q * u * v / d2, 2 * q * (den - 2 * v * v) / d2, 4 * r * q * v / d2])
    return _result(pts, du, dv, outward=False)


def bare_sphere_paper_spherical(uv, p, chart):
    """Eq. (18): ``R (sin u sin v, cos u sin v, cos v)``."""
    r = p["R"]
    su, cu = np.sin(uv[:, 0]), np.cos(uv[:, 0])
    sv, cv = np.sin(uv[:, 1]), np.cos(uv[:, 1])
    pts = r * np.column_stack([su * sv, cu * sv, cv])
    du = r * np.column_stack([cu * sv, -su * sv, np.zeros(len(uv))])
    dv = r * np.column_stack([su * cv, cu * cv, -sv])
    return _result(pts, du, dv)


def bare_ellipsoid_paper(uv, p, chart):
    """Eq. (20): ``(a sech v cos u, b sech v sin u, c tanh v)``."""
    a, b, c = p["a"], p["b"], p["c"]
    cu, su = np.cos(uv[:, 0]), np.sin(uv[:, 0])
    th, sech = np.tanh(uv[:, 1]), 1 / np.cosh(uv[:, 1])
    pts = np.column_stack([a * sech * cu, b * sech * su, c * th])
    du = np.column_stack([-a * sech * su, b * sech * cu, np.zeros(len(uv))])
    dv = np.column_stack([-a * sech * th * cu, -b * sech * th * su, c * sech * sech])
    return _result(pts, du, dv)


def bare_cone_paper(uv, p, chart):
    """Eq. (22): ``(a u cos v, b u sin v, u)``; du x dv points inwards."""
    a, b = p["a"], p["b"]
    u = uv[:, 0]
    c, s = np.cos(uv[:, 1]), np.sin(uv[:, 1])
    pts = np.column_stack([a * u * c, b * u * s, u])
    du = np.column_stack([a * c, b * s, np.ones(len(uv))])
    dv = np.column_stack([-a * u * s, b * u * c, np.zeros(len(uv))])
    return _result(pts, du, dv, outward=False)


BARE = {
    ("plane", "identity"): bare_plane,
    ("cylinder", "unroll"): bare_cylinder_unroll,
    ("cone", "develop"): bare_cone_develop,
    ("sphere", "stereographic"): bare_sphere_stereographic,
    ("ellipsoid", "conformal"): bare_ellipsoid_conformal,
    ("ellipsoid", "stretched"): bare_ellipsoid_stretched,
    ("paraboloid", "conformal"): bare_paraboloid_conformal,
    ("paraboloid", "stretched"): bare_paraboloid_conformal,  # same formula, a != b
    ("torus", "conformal"): bare_torus_conformal,
    ("cylinder", "paper"): bare_cylinder_paper,
    ("torus", "paper"): bare_torus_paper,
    ("paraboloid", "paper"): bare_paraboloid_paper,
    ("sphere", "paper"): bare_sphere_paper,
    ("sphere", "paper-spherical"): bare_sphere_paper_spherical,
    ("ellipsoid", "paper"): bare_ellipsoid_paper,
    ("cone", "paper"): bare_cone_paper,
}


def median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def maps_to_run(shape, which):
    """``auto`` (the default map only) or ``all`` (the default map, then the paper's maps)."""
    names = ["auto"]
    if which == "all":
        names += [m for m, why in shape.available_maps().items()
                  if m.startswith("paper") and why is None]
    return names


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--maps", choices=("auto", "all"), default="auto",
                    help="auto: each surface's default map; all: the paper's maps too")
    args = ap.parse_args()
    from meshmap import SURFACES

    rng = np.random.default_rng(0)
    print(f"point + normal + Jacobian, {args.n:,} (u, v), median of {args.repeat} runs")
    print(f"{'surface':<34}{'map':<17}{'meshmap ms':>11}{'bare ms':>9}{'ratio':>7}  goal <= 2")
    missing = []
    for kind, cls in SURFACES.items():
        for params in cls.EXAMPLES:
            label = f"{kind}({', '.join(f'{k}={v:g}' for k, v in params.items())})"
            for map_name in maps_to_run(cls(**params), args.maps):
                surface = make_surface(kind, params, map=map_name)
                key = (kind, surface.map_name)
                if key not in BARE:
                    missing.append(f"{label} {surface.map_name}")
                    continue
                bare_fn, p, chart = BARE[key], surface.shape.params, surface.chart
                (u0, u1), (v0, v1) = chart.sample_box()
                uv = np.column_stack([rng.uniform(u0, u1, args.n), rng.uniform(v0, v1, args.n)])
                ours = surface.evaluate(uv)
                bare = bare_fn(uv, p, chart)
                for what, a, b in zip(("points", "normals", "Jacobians"), ours, bare):
                    err = np.max(np.abs(a - b))
                    tol = 1e-9 * max(1.0, surface.size)
                    assert err < tol, f"{key} {params}: {what} differ by {err:.3g}"
                t_ours = median_time(lambda: surface.evaluate(uv), args.repeat)
                t_bare = median_time(lambda: bare_fn(uv, p, chart), args.repeat)
                ratio = t_ours / t_bare
                verdict = "ok" if ratio <= 2 else "MISS"
                print(f"{label:<34}{surface.map_name:<17}{1e3 * t_ours:>11.1f}"
                      f"{1e3 * t_bare:>9.1f}{ratio:>7.2f}  {verdict}")
    if missing:
        print("no bare version (not benchmarked): " + "; ".join(missing))


if __name__ == "__main__":
    main()

"""Fit a surface to a point cloud: type, parameters, pose, map (``meshmap fit``).

The pipeline, in normalised coordinates (the centroid of the largest subsample at the origin,
its RMS radius 1; the whole cloud's when it is small):

1. **Algebraic estimate.** Taubin's fit of eq. (1), accumulated over every point in chunks,
   then reweighted (Tukey's biweight on the first-order distance) on a random subsample so
   that outliers lose their pull. Its eigenvectors give the candidate axes, and points it
   gives zero weight start out as outliers.
2. **Every family** (:data:`~meshmap.fitting.rules.FAMILIES`) is fitted with its own
   constraints on a subsample of :data:`SCREEN_POINTS`: a first guess by linear least
   squares about each candidate axis (families whose best guess is more than :data:`PRUNE`
   times worse than the best families' stop here: they cannot be the answer), then
   Levenberg-Marquardt with trimming at three robust standard deviations
   (:mod:`~meshmap.fitting.refine`), never below the precision the coordinates carry
   (:func:`coordinate_precision`: noise-free CAD vertices in float32 lose no point to their
   rounding). These fits use the first-order distance (the scaled implicit value): exact for
   noise-free data, and fast, as no nearest points are needed.
3. **Selection** by the Bayesian information criterion ``n ln(RSS / n) + k ln n``, ``k`` the
   family's degrees of freedom, on the points that every good fit accepts (:func:`_score`),
   so that a sphere is not called an ellipsoid because noise lets the ellipsoid fit slightly
   better, and a shallow paraboloid is not called a huge ellipsoid. Fits that fold around the
   noise (a pancake spheroid hugging a noisy plane from both sides) or run off to a limit (a
   plane seen as a sphere of radius 1e9) are not candidates. The leading candidates are
   refitted and scored again on :data:`REFINE_POINTS`; among those within :data:`EVIDENCE`
   of the best, the simplest wins.
4. **Exact refinement** of the winner on the orthogonal distance (:data:`FINAL_POINTS`), so
   noise does not bias its parameters; then the **standard form** by its type's fixed rules
   (:func:`canonical`) and the inliers and RMS over every point, chunk by chunk
   (:mod:`~meshmap.fitting.residuals`). The inliers are those of the exact orthogonal
   distances (closed forms, or the Lagrange root by :mod:`~meshmap.fitting.distances`, which
   agrees with the shapes' own solvers to 1e-12 of the surface's size), taken only where two
   bounds of the distance do not decide; the RMS is exact on up to
   :data:`~meshmap.fitting.residuals.RMS_SAMPLE` inliers and, beyond, corrected from that
   many exact distances (within 3.4e-7 of the exact RMS, relative, on the 5M-point clouds of
   the benchmark).

Each type's families, first guesses and standard-form rules are its entry in
:data:`~meshmap.fitting.rules.RULES`. ``type`` restricts the fit to one type's families or to
one family (:func:`~meshmap.fitting.rules.resolve`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from meshmap.analytic import AnalyticSurface
from meshmap.build import make_surface
from meshmap.errors import InputError, ParameterError
from meshmap.fitting import algebraic
from meshmap.fitting.algebraic import robust_scale
from meshmap.fitting.ambiguity import Ambiguity, assess
from meshmap.fitting.families import Family, Model
from meshmap.fitting.orientation import x_towards_data
from meshmap.fitting.refine import (
    FLOOR,
    inlier_threshold,
    refine_trimmed,
    residuals,
    thickness,
)
from meshmap.fitting.residuals import inliers_and_rms, surface_distances
from meshmap.fitting.rules import FAMILIES, RULES, families_for, resolve
from meshmap.limits import check_count
from meshmap.numerics import finite_rows, median

Array = np.ndarray

#: Points of the subsamples: every family is fitted on the first, the leading families on
#: the second, the winner's exact orthogonal-distance refinement runs on the third.
SCREEN_POINTS = 1000
REFINE_POINTS = 10000
FINAL_POINTS = 30000
#: Limits of the subsample sizes: below MIN_SUBSAMPLE the robust start (least median of
#: squares on 12-point subsets) has too few points to draw from; a fit holds about
#: SUBSAMPLE_BYTES per subsample point (measured: 214 MB with all three at 200,000), so
#: MAX_SUBSAMPLE points take about 2 GB (and minutes).
MIN_SUBSAMPLE = 50
MAX_SUBSAMPLE = 2_000_000
SUBSAMPLE_BYTES = 1000
#: Largest seed (that of numpy's generators is any non-negative integer; 64 bits are plenty).
MAX_SEED = 2**63 - 1
#: The inlier threshold is at least this many units in the last place of the largest
#: coordinate magnitude of the points, in the precision they carry: the rounding of a
#: coordinate is at most half a unit, and of a distance sqrt(3)/2 units.
PRECISION_ULPS = 4.0
#: Families refined: the KEEP_GUESSES best first guesses, and any within PRUNE times the
#: best guess's median distance.
KEEP_GUESSES = 6
PRUNE = 10.0
#: Candidates within this BIC difference of the best are refitted on the larger subsample.
RESCORE_MARGIN = 20.0
#: A fit folds around the noise when more than this fraction of its inliers sees the surface
#: again closer than this many robust standard deviations along the normal.
FOLD_SIGMAS = 6.0
FOLD_FRACTION = 0.02
#: Fits whose robust residual scale is within this factor of the best one's are "good";
#: beyond PLAUSIBLE times the least scale a fit does not count as keeping the points.
GOOD_FIT = 1.5
PLAUSIBLE = 10.0
#: A score difference below this is not evidence for the more complex family.
EVIDENCE = 10.0
#: Points are flat within their noise when a plane's robust residual scale is within this
#: factor of the general quadric's (the algebraic estimate's); on noisy planes the ratio is
#: about 1.3, on a sphere cap of 60 degrees over a hundred.
FLAT = 2.0
#: Largest ratio between the lengths of one fitted surface (semi-axes, radii).
MAX_ASPECT = 300.0
#: Rows per chunk of the exact two-pass moments (near-degenerate clouds only).
CHUNK = 1_000_000
#: Rows of a pass whose temporaries stay in the cache (:func:`carried_epsilon`: 14 ms at 5M
#: points, against 21 ms a million rows at a time).
CACHED_ROWS = 1 << 16
#: Spreads from the scatter matrix are trusted down to this ratio of the largest one.
TRUST_SPREADS = 1e-4


@dataclass
class Candidate:
    """One family's best fit and its score (lower is better)."""

    family: Family
    model: Model
    rms: float
    score: float
    delta: float = 0.0
    stage: str = "screened"
    scored_on: int = 0
    folded: bool = False

    def as_dict(self) -> dict:
        """JSON-ready summary."""
        def num(x: float) -> float | None:
            return x if math.isfinite(x) else None

        return {"type": self.family.kind, "family": self.family.label, "rms": num(self.rms),
                "score": num(self.score), "delta_score": num(self.delta),
                "stage": self.stage, "scored_on": self.scored_on, "folded": self.folded}


@dataclass
class Fit:
    """The result of :func:`fit`.

    Attributes
    ----------
    surface : AnalyticSurface
        The fitted surface with its least-distortion map (``surface.map_name``).
    family : str
        The family, e.g. ``"circular cylinder"``; ``type`` is the surface type.
    params : dict
        Parameters in the paper's standard form (input units).
    rms : float
        RMS orthogonal distance of the inliers to the surface (input units), from the exact
        distance of every point, to 1e-12 of the surface's size
        (:mod:`~meshmap.fitting.distances`).
    inliers : (n,) bool
        Which of the points given to :func:`fit` (after dropping non-finite rows) are within
        ``threshold`` of the surface (by the same distances: exact but for points within
        1e-12 of the size from the threshold).
    threshold : float
        The inlier distance: three robust standard deviations of the residuals, and at least
        :data:`PRECISION_ULPS` times the precision of the coordinates
        (:func:`coordinate_precision`).
    candidates : list of Candidate
        Every family fitted, best first (those dropped after their first guess are not
        listed); ``score`` is the BIC and ``rms`` the RMS on the common inlier set of its
        stage (input units).
    ambiguity : Ambiguity or None
        Which rivals the data do not tell from the fitted family, and why
        (:func:`~meshmap.fitting.ambiguity.assess`); None when the choice is clear.
    """

    surface: AnalyticSurface
    family: str
    params: dict[str, float]
    rms: float
    inliers: Array
    threshold: float
    candidates: list[Candidate] = field(default_factory=list)
    ambiguity: Ambiguity | None = None

    @property
    def type(self) -> str:
        """The surface type (a name ``--surface`` accepts)."""
        return self.surface.shape.name

    @property
    def inlier_count(self) -> int:
        """Number of inliers."""
        return int(np.count_nonzero(self.inliers))

    def residuals(self, points: ArrayLike) -> Array:
        """Signed orthogonal distances of world points to the fitted surface (chunked)."""
        return surface_distances(self.surface, np.asarray(points, dtype=np.float64))

    def as_dict(self) -> dict:
        """The JSON object of ``meshmap fit --json`` (and of ``-o surface.json``): the surface
        document (:mod:`meshmap.surface_io`) under ``surface``, then the fit's figures."""
        coeffs = self.surface.coefficients()
        return {
            "surface": self.surface.to_dict(),
            "family": self.family,
            "coefficients": None if coeffs is None else coeffs.tolist(),
            "rms": self.rms,
            "points": len(self.inliers),
            "inliers": self.inlier_count,
            "inlier_threshold": self.threshold,
            "candidates": [c.as_dict() for c in self.candidates],
            "ambiguity": None if self.ambiguity is None else self.ambiguity.as_dict(),
        }


# --- input checks ------------------------------------------------------------------------
def check_options(seed: object = 0, screen_points: object = SCREEN_POINTS,
                  refine_points: object = REFINE_POINTS,
                  final_points: object = FINAL_POINTS) -> tuple[int, int, int, int]:
    """The seed and subsample sizes of :func:`fit` as ints, or :class:`ParameterError`.

    Parameters
    ----------
    seed : int
        A whole number from 0 to :data:`MAX_SEED`.
    screen_points, refine_points, final_points : int
        Whole numbers from :data:`MIN_SUBSAMPLE` to :data:`MAX_SUBSAMPLE`, each at least the
        one before it (the leading families are refitted on more points, the winner on more
        again).

    Returns
    -------
    seed, screen_points, refine_points, final_points : int

    Examples
    --------
    >>> check_options(seed=3)
    (3, 1000, 10000, 30000)
    >>> check_options(seed=-1)
    Traceback (most recent call last):
    ...
    meshmap.errors.ParameterError: seed must be at least 0, got -1
    """
    seed = check_count(seed, "seed", minimum=0, limit=MAX_SEED)
    sizes = []
    for name, value in (("screen_points", screen_points), ("refine_points", refine_points),
                        ("final_points", final_points)):
        size = check_count(value, name, minimum=MIN_SUBSAMPLE, limit=MAX_SUBSAMPLE,
                           bytes_each=SUBSAMPLE_BYTES)
        if sizes and size < sizes[-1][1]:
            before, least = sizes[-1]
            raise ParameterError(f"{name} must be at least {before} ({least:,}), got {size:,}")
        sizes.append((name, size))
    return (seed, *(size for _, size in sizes))


def _finite(points: ArrayLike) -> tuple[Array, float]:
    """The finite rows as float64, and the relative precision they carry
    (:func:`carried_epsilon`)."""
    given = np.asarray(points)
    p = np.asarray(given, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"points must be an (n, 3) array, got shape {p.shape}")
    ok = finite_rows(p)
    if ok is not None and not ok.all():
        bad = int(len(p) - np.count_nonzero(ok))
        warnings.warn(f"dropped {bad} point(s) with NaN or infinite coordinates;"
                      f" {len(p) - bad} left", stacklevel=3)
        p = p[ok]
    narrow = given.dtype.kind == "f" and given.dtype.itemsize < 8
    return p, float(np.finfo(given.dtype).eps) if narrow else carried_epsilon(p)


def carried_epsilon(points: Array) -> float:
    """Machine epsilon of the precision float64 ``points`` carry: float32's (about 1.2e-7)
    when every coordinate is exactly a float32 (a binary PLY, STL or PCD of floats), else
    float64's (about 2.2e-16). Chunked; stops at the first coordinate that is not a float32.

    Examples
    --------
    >>> carried_epsilon(np.array([[0.1, 0.2, 0.3]], dtype=np.float32).astype(float))
    1.1920928955078125e-07
    >>> carried_epsilon(np.array([[0.1, 0.2, 0.3]]))
    2.220446049250313e-16
    """
    with np.errstate(over="ignore"):
        for s in range(0, len(points), CACHED_ROWS):
            chunk = points[s:s + CACHED_ROWS]
            if not np.array_equal(chunk.astype(np.float32), chunk):
                return float(np.finfo(np.float64).eps)
    return float(np.finfo(np.float32).eps)


def coordinate_precision(points: Array, epsilon: float | None = None) -> float:
    """The precision of the coordinates of ``points``: one unit in the last place of the
    largest coordinate magnitude, in the precision they carry (:func:`carried_epsilon`, or
    ``epsilon``), in the points' units.

    No distance between points stored with this precision is known more closely than about
    this: :func:`fit` never trims points nearer the surface than :data:`PRECISION_ULPS` of it.

    Examples
    --------
    >>> p = np.array([[0.098, 0.0, 0.0], [0.0, -1.5, 0.25]], dtype=np.float32).astype(float)
    >>> float(coordinate_precision(p) / np.finfo(np.float32).eps)
    1.5
    """
    if epsilon is None:
        epsilon = carried_epsilon(points)
    return epsilon * float(np.max(np.abs(points))) if len(points) else 0.0


def _moments(p: Array) -> tuple[Array, float, Array]:
    """Centroid, RMS radius and principal spreads (singular values / sqrt(n)), two passes."""
    n = len(p)
    c = np.zeros(3)
    for s in range(0, n, CHUNK):
        c += p[s:s + CHUNK].sum(axis=0)
    c /= n
    cov = np.zeros((3, 3))
    for s in range(0, n, CHUNK):
        d = p[s:s + CHUNK] - c
        cov += d.T @ d
    cov /= n
    return c, float(np.sqrt(np.trace(cov))), _spreads(cov)


def _spreads(cov: Array) -> Array:
    return np.sqrt(np.maximum(np.linalg.eigvalsh(cov)[::-1], 0.0))


def _normalise(p: Array, sample: Array) -> tuple[Array, float]:
    """Centre and scale of the normalised frame: the sample's centroid and RMS radius.

    Any centre near the data and scale near its size make the fit well conditioned; the
    sample's (the whole cloud when it is small) cost no pass over a large cloud.
    """
    q = p[sample] if len(sample) < len(p) else p
    c = q.mean(axis=0)
    return c, float(np.sqrt(np.mean(np.sum((q - c) ** 2, axis=1))))


def _check_shape_of_cloud(n: int, spreads: Array, kind: str | None,
                          families: tuple[Family, ...]) -> bool:
    """Refuse clouds that determine nothing; True when the cloud is flat.

    ``kind`` is the type or family asked for (None: any), ``families`` its candidates.
    """
    need = 10 if kind is None else max(f.dof for f in families) + 2
    if n < need:
        what = "a surface type" if kind is None else _a(kind)
        raise InputError(f"too few points: {n} (at least {need} are needed to fit {what})")
    if spreads[0] == 0:
        raise InputError(f"all {n} points are the same point; nothing to fit")
    # spreads are square roots of eigenvalues: rounding leaves ~1e-8 of the largest
    if spreads[1] <= 1e-7 * spreads[0]:
        raise InputError(f"the {n} points lie on a line; no surface is determined")
    flat = spreads[2] <= 1e-7 * spreads[0]
    if flat and kind is not None and any(f.kind != "plane" for f in families):
        raise InputError(
            f"the points lie on a plane (thickness {spreads[2] / spreads[0]:.1e} of their"
            f" extent); {_a(kind)} cannot be fitted to them (use --type plane)")
    return bool(flat)


# --- standard form -----------------------------------------------------------------------
def canonical(model: Model, q: Array) -> Model:
    """The model in its standard form, by its type's fixed rules (``q``: its inliers).

    The rules are the type's :class:`~meshmap.fitting.orientation.StandardForm`, applied in
    order: the semi-axes of a variant whose ``b`` is free in order (``b <= a``, and ``c <= b``
    for a triaxial ellipsoid), the frame made right-handed, the sense of z (towards the data
    where the surface is not symmetric in z, else the axis' largest world component
    positive; for a sphere +z towards the data), the centre where the surface lets it slide
    (of a cylinder the axis point nearest the data's centroid, of a plane the centroid's
    foot), then the x axis (towards the data's centroid for circular families and the torus).
    """
    fam = model.family
    form = RULES[fam.kind].form
    R, c, p = model.rotation.copy(), model.center.copy(), dict(model.params)
    if form.order is not None and not fam.circular:
        R, p = form.order(R, p)
    if np.linalg.det(R) < 0:
        R[:, 0] = -R[:, 0]
    if form.z_axis is not None:
        R = form.z_axis(R, c, q)
    if form.centre is not None:
        c = form.centre(R, c, q)
    x_axis = x_towards_data if fam.circular else form.x_axis
    if x_axis is not None:
        R = x_axis(R, c, q)
    return Model(fam, p, R, c)


# --- scoring -----------------------------------------------------------------------------
def _bic(r: Array, dof: int, rounding: float = 0.0) -> float:
    """``n ln(RSS / n) + dof ln n``, the variance at least ``rounding^2`` (the standard
    deviation that the rounding of the coordinates alone can give)."""
    n = len(r)
    if n == 0 or not np.all(np.isfinite(r)):
        return math.inf
    # the variance of the central 90%: points at the edge of the inlier band (outliers that
    # happen to pass near the surface) must not decide between two families
    r2 = np.sort(r * r)[: max(1, int(0.9 * n))]
    var = max(float(np.mean(r2)), FLOOR**2, rounding**2)
    return n * math.log(var) + dof * math.log(n)


def _first_guesses(fam: Family, q: Array, frames: list[Array],
                   full_frames: list[Array]) -> list[tuple[float, Model]]:
    """A family's linear first guesses, best first, with their median first-order distance."""
    scored = []
    for m in fam.guesses(q, full_frames if fam.axial else frames):
        r = np.abs(residuals(m, q, exact=False))
        # infinite distances (a cone's other nappe) count as large, NaN as infinite
        scored.append((float(median(np.where(np.isnan(r), np.inf, r))), m))
    scored.sort(key=lambda t: t[0])
    return scored


def _fit_family(fam: Family, q: Array, start: Array, scored: list[tuple[float, Model]],
                floor: float = FLOOR) -> tuple[Model, Array, Array] | None:
    """Best trimmed fit of one family on ``q`` from its best one or two first guesses
    (``floor``: the least inlier threshold)."""
    best = None
    for _, m in [t for t in scored[:2] if t[0] <= 3 * scored[0][0]]:
        try:
            model, r, mask = refine_trimmed(m, q, start, rounds=2, max_nfev=20,
                                            exact=False, floor=floor)
        except (ParameterError, ArithmeticError):
            continue
        if np.count_nonzero(mask) <= fam.dof + 1:
            continue
        s = robust_scale(r)
        if best is None or s < best[0]:
            best = (s, model, r, mask)
    return None if best is None else best[1:]


def _scale_or_inf(r: Array, rounding: float = 0.0) -> float:
    """Robust scale of ``r``, at least ``rounding`` (see :func:`_score`)."""
    return max(robust_scale(r), rounding) if np.all(np.isfinite(r)) else math.inf


def _folded(model: Model, q: Array, r: Array) -> bool:
    """Whether the fit folds around the noise (see :func:`~.refine.thickness`)."""
    sigma = robust_scale(r)
    if not sigma > FLOOR:
        return False
    thin = thickness(model, q) < FOLD_SIGMAS * sigma
    return bool(np.count_nonzero(thin) > FOLD_FRACTION * len(q))


def _score(fits: dict[Family, tuple[Model, Array, Array]], q: Array, s: float,
           stage: str, ulp: float = 0.0) -> list[Candidate]:
    """BIC of every fit on one common set of points: those all good fits call inliers.

    A good fit keeps at least 90% as many inliers as the plausible fit (robust scale within
    :data:`PLAUSIBLE` of the least) keeping most, and its robust scale is within
    :data:`GOOD_FIT` of the best such fit's. Taking the
    points every good fit accepts keeps a flexible family from scoring on outliers that only
    its extra parts pass near (the second plane of a saddle gone flat).

    Fits that fold around the noise are not candidates: their score is infinite. Residuals
    are not told apart below the standard deviation that rounding the coordinates to their
    precision gives, ``ulp / sqrt(12)`` (``ulp``: :func:`coordinate_precision`, normalised):
    a circular cylinder through exact float32 vertices is not beaten by an elliptic one that
    fits their rounding a little better.
    """
    rounding = ulp / math.sqrt(12.0)
    folded = {f: _too_big(m) is not None or _folded(m, q[mask], r[mask])
              for f, (m, r, mask) in fits.items()}
    scales = {f: math.inf if folded[f] else _scale_or_inf(fits[f][1][fits[f][2]], rounding)
              for f in fits}
    counts = {f: int(np.count_nonzero(fits[f][2])) if math.isfinite(scales[f]) else 0
              for f in fits}
    # the fit keeping most points is taken among the plausible ones: a plane through a curved
    # part and its table keeps nearly everything, at a hundred times the noise
    least = min(scales.values())
    plausible = [f for f in fits if scales[f] <= PLAUSIBLE * least]
    most = max((counts[f] for f in plausible), default=0)
    eligible = [f for f in plausible if counts[f] >= 0.9 * most]
    best_scale = min((scales[f] for f in eligible), default=math.inf)
    common = np.ones(len(q), bool)
    for f in eligible:
        if scales[f] <= GOOD_FIT * best_scale:
            common &= fits[f][2]
    if not common.any():
        ref = min(fits, key=lambda f: (scales[f], f.dof))
        common = fits[ref][2]
    out = []
    for fam, (model, r, _) in fits.items():
        rc = r[common]
        rms = float(np.sqrt(np.mean(rc * rc))) * s if len(rc) else math.nan
        score = math.inf if folded[fam] else _bic(rc, fam.dof, rounding)
        out.append(Candidate(fam, model, rms, score, stage=stage, scored_on=len(rc),
                             folded=folded[fam]))
    out.sort(key=lambda c: (c.score, c.family.dof))
    for c in out:
        c.delta = c.score - out[0].score
    return out


def _prefer_simple(ranked: list[Candidate]) -> list[Candidate]:
    """The simplest family among those within :data:`EVIDENCE` of the best score, first.

    A BIC difference under 10 is not strong evidence (Kass and Raftery, 1995): a cone is not
    called a hyperboloid, nor a circular cylinder elliptic, on the strength of noise.
    """
    close = [c for c in ranked if c.score <= ranked[0].score + EVIDENCE]
    pick = min(close, key=lambda c: (c.family.dof, c.score))
    return [pick] + [c for c in ranked if c is not pick]


def _no_better_than_plane(kind: str, fits: dict[Family, tuple[Model, Array, Array]],
                          candidates: list[Candidate], quadric: float,
                          scale: float) -> ParameterError:
    """The error when a plane scores better than every fit of the forced ``kind``.

    The points are flat within their noise when the plane is as close to them as the general
    quadric (:data:`FLAT`); otherwise the forced type is the wrong one: no fit of it does as
    well as a plane on points that are not flat (a torus on a sphere cap). ``quadric`` is the
    general quadric's robust residual scale, ``scale`` the size of the normalised frame.
    """
    plane = next(f for f in fits if f.kind == "plane")
    plane_scale = _scale_or_inf(fits[plane][1][fits[plane][2]])
    if plane_scale <= FLAT * quadric:
        return ParameterError(
            f"the points do not determine {_a(kind)}: they are flat within their noise (a"
            f" plane scores better than any {kind}); use --type plane")
    figures = [f"{quadric * scale:.3g} for a general quadric",
               f"{plane_scale * scale:.3g} for a plane"]
    rivals = [c for c in candidates if c.family.kind != "plane"]
    if rivals:
        best = rivals[0]
        params = best.family.scaled(best.model.params, scale)
        shown = ", ".join(f"{k} = {v:.4g}" for k, v in best.family.output_params(params).items())
        why = _too_big(best.model)
        if why or best.folded:
            how = f"runs off to {why}" if why else "folds around the noise"
            figures.append(f"the best {best.family.label}, {shown}, {how}")
        else:
            rival = _scale_or_inf(fits[best.family][1][fits[best.family][2]]) * scale
            figures.append(f"{rival:.3g} for the best {best.family.label}, {shown}")
    else:
        figures.append(f"no {kind} could be fitted at all")
    return ParameterError(
        f"the points do not determine {_a(kind)}: no {kind} fits them better than a plane, yet"
        f" they are not flat (robust standard deviation of the residuals: {', '.join(figures)});"
        " fit without --type to find their type")


def _a(noun: str) -> str:
    """``noun`` with its indefinite article: ``a torus``, ``an ellipsoid``."""
    return f"{'an' if noun[:1].lower() in 'aeiou' else 'a'} {noun}"


def _undetermined(kind: str | None, best: Candidate) -> None:
    """Raise: no candidate is a surface (the best one folds or runs off)."""
    why = _too_big(best.model)
    raise ParameterError(
        f"the points do not determine {_a(kind or 'surface')}: the best fit,"
        f" {_a(best.family.label)}, "
        + (f"runs off to {why}" if why else "folds around the noise (it hugs the points"
           " from both sides)")
        + "; the points may be too flat or too small a part of such a surface")


def _too_big(model: Model) -> str | None:
    """Why a fit runs off to a limit, or None.

    In normalised units the data have size 1: lengths outside 1e-4..1e4, slopes outside
    1e-4..1e4 and lengths of one surface in a ratio beyond :data:`MAX_ASPECT` are limits (a
    plane seen as a huge sphere, or as the two sheets of a needle-thin hyperboloid), not
    surfaces.
    """
    fam = model.family
    lengths = []
    for name, v in model.params.items():
        power = fam.units.get(name, 1.0)
        if power == 0:
            if not (1e-4 < v < 1e4):
                return f"{name} = {v:.3g}"
            continue
        length = v ** (1 / power)
        if not (1e-4 < length < 1e4):
            return f"{name} = {v:.3g} (the data's size being 1)"
        lengths.append(length)
    if lengths and max(lengths) > MAX_ASPECT * min(lengths):
        shown = ", ".join(f"{k} = {v:.3g}" for k, v in model.params.items())
        return f"{shown} (a ratio beyond {MAX_ASPECT:g})"
    return None


def fit(points: ArrayLike, type: str | None = None, *, seed: int = 0,
        screen_points: int = SCREEN_POINTS, refine_points: int = REFINE_POINTS,
        final_points: int = FINAL_POINTS,
        progress: Callable[[str, int, int], None] | None = None) -> Fit:
    """Fit a surface to a point cloud: type, parameters, pose and map.

    Parameters
    ----------
    points : (n, 3) array_like
        The cloud, in any units; rows with NaN or inf are dropped with a warning.
    type : str, optional
        Force a surface type (one with an entry in :data:`~meshmap.fitting.rules.RULES`: every
        type of :mod:`meshmap.surfaces`), whose circular and elliptic variants still compete,
        or one family, fitted alone: its name (``spheroid``, ``elliptic-cylinder``,
        ``triaxial-ellipsoid``; :func:`~meshmap.fitting.rules.fittable_families`), with
        hyphens or spaces.
    seed : int
        Seed of the subsampling, 0 to :data:`MAX_SEED` (the result is deterministic for a
        seed).
    screen_points, refine_points, final_points : int
        Subsample sizes, each from :data:`MIN_SUBSAMPLE` (50) to :data:`MAX_SUBSAMPLE`
        (2,000,000) and at least the one before it: every family is fitted on
        ``screen_points``, the leading ones are refitted on ``refine_points`` and the
        winner's exact refinement uses ``final_points`` (its statistical accuracy is that of
        this many points). A cloud smaller than a size is used whole.
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    Fit

    Raises
    ------
    InputError
        Too few points, all at one place, on a line, or flat when a curved type is asked for.
    UnknownNameError
        An unknown ``type`` (the message lists the types and families).
    ParameterError
        A seed or subsample size out of its range, or a forced type the points do not
        determine (its fit runs off to infinity, folds around the noise, or is no better than
        a plane).

    Examples
    --------
    >>> from meshmap.fitting import sample_cloud
    >>> cloud = sample_cloud("sphere", {"R": 38.1}, 5000, coverage=60, noise=0.002, seed=1)
    >>> result = fit(cloud.points)
    >>> result.family, round(result.params["R"], 1)
    ('sphere', 38.1)
    """
    seed, screen_points, refine_points, final_points = check_options(
        seed, screen_points, refine_points, final_points)
    wanted, families = (None, families_for(None)) if type is None else resolve(type)
    p, epsilon = _finite(points)
    n = len(p)
    report = progress or (lambda stage, done, total: None)
    rng = np.random.default_rng(seed)
    largest = min(n, max(screen_points, refine_points, final_points))
    order = rng.choice(n, size=largest, replace=False) if n > screen_points else np.arange(n)
    centre, scale = _normalise(p, order)
    if not scale > 0:  # the sample is one point: the whole cloud decides
        centre, scale, spreads = _moments(p)
        _check_shape_of_cloud(n, spreads, wanted, families)

    # the algebraic start and the cloud's spreads from the largest subsample: a start needs
    # no pass over millions of points; a near-degenerate sample (flat, a line) is measured
    # again exactly over every point, as rounding in M leaves ~1e-8 of the largest spread
    M, N = algebraic.scatter(p[order] if len(order) < n else p, center=centre, scale=scale)
    spreads = scale * _spreads(algebraic.moments(M)[1])
    if not spreads[2] > TRUST_SPREADS * spreads[0]:
        spreads = _moments(p)[2]
    flat = _check_shape_of_cloud(n, spreads, wanted, families)
    i1, i2, i3 = (np.sort(order[:k]) for k in (screen_points, refine_points, final_points))
    q1, q2, q3 = ((p[i] - centre) / scale for i in (i1, i2, i3))

    a_all = algebraic.taubin(M, N)
    a, w = algebraic.robust_taubin(q1, start=a_all, seed=seed)
    start = w > 0
    quadric = _scale_or_inf(algebraic.sampson_distance(a, q1[start]))
    # the coordinates' precision where the surface is (outliers far off do not set it), and
    # the least inlier threshold, normalised
    ulp = coordinate_precision(p[i1[start]], epsilon) / scale
    floor = max(FLOOR, PRECISION_ULPS * ulp)
    eig = algebraic.principal_frames(a)
    frames = [eig]
    cyclic = [eig[:, [1, 2, 0]], eig[:, [2, 0, 1]], eig]
    if flat:
        families = tuple(f for f in families if f.kind == "plane")

    # a forced curved type still meets the plane: if the plane is as good, the points do not
    # show the curvature, and the "fit" would be a guess
    plane = [f for f in FAMILIES if f.kind == "plane"]
    forced = wanted is not None and not flat and any(f.kind != "plane" for f in families)
    tried = (*families, *plane) if forced else families
    # first guesses for all; the families whose guess is far worse than the best guesses are
    # not refined (a cylinder's guess on a sphere cap is off by a large factor)
    q_start = q1[start]
    guesses = {f: _first_guesses(f, q_start, frames, cyclic) for f in tried}
    guesses = {f: g for f, g in guesses.items() if g and math.isfinite(g[0][0])}
    ranked = sorted(guesses, key=lambda f: guesses[f][0][0])
    least = guesses[ranked[0]][0][0] if ranked else math.inf
    keep = [f for i, f in enumerate(ranked)
            if i < KEEP_GUESSES or guesses[f][0][0] <= PRUNE * max(least, floor)
            or f.kind == "plane"]
    fits: dict[Family, tuple[Model, Array, Array]] = {}
    for i, fam in enumerate(keep):
        report("fitting families", i, len(keep))
        got = _fit_family(fam, q1, start, guesses[fam], floor)
        if got is not None:
            fits[fam] = got
    report("fitting families", len(keep), len(keep))
    if not fits:
        raise ParameterError(f"no {wanted or 'surface'} could be fitted to these points")
    candidates = _score(fits, q1, scale, "screened", ulp)
    if forced:
        if candidates[0].family.kind == "plane":
            raise _no_better_than_plane(wanted, fits, candidates, quadric, scale)
        candidates = [c for c in candidates if c.family.kind != "plane"]

    # the leading candidates refitted and scored on the larger subsample
    lead = [c for c in candidates if c.delta < RESCORE_MARGIN and not c.folded][:3]
    if not lead:
        _undetermined(wanted, candidates[0])
    refits = {c.family: refine_trimmed(c.model, q2, None, rounds=2, max_nfev=10, exact=False,
                                       floor=floor)
              for c in lead}
    refined = _score(refits, q2, scale, "refined", ulp)
    if not math.isfinite(refined[0].score):
        _undetermined(wanted, refined[0])
    refined = _prefer_simple(refined)
    candidates = refined + [c for c in candidates if c.family not in refits]
    best = candidates[0]
    # the winner on the exact orthogonal distance (unbiased under noise)
    report("refining", 0, 1)
    exact, r3, inl3 = refine_trimmed(best.model, q3, None, rounds=2, max_nfev=15, floor=floor)
    report("refining", 1, 1)
    model = canonical(exact, q3[inl3])
    params = best.family.scaled(model.params, scale)
    surface = make_surface(best.family.kind, best.family.output_params(params),
                           rotation=model.rotation, center=centre + scale * model.center)
    threshold = inlier_threshold(r3, floor) * scale
    inliers, rms = inliers_and_rms(surface, p, threshold,
                                   progress=lambda d, t: report("residuals", d, t))
    reported = {k: float(v) for k, v in best.family.output_params(params).items()}
    unclear = assess(model, candidates, q2, centre, scale, threshold / scale, floor, EVIDENCE,
                     seed)
    return Fit(surface, best.family.label, reported, rms, inliers,
               threshold, candidates, unclear)

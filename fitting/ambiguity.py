"""Whether the data tell the fitted family from its rivals, and why not when they do not.

:func:`~meshmap.fitting.pipeline.fit` picks, among the families whose score is within
:data:`~meshmap.fitting.pipeline.EVIDENCE` of the best, the simplest. That is a preference,
not a finding: the vertices of a CAD hole (two circles) lie exactly on a sphere, a cylinder
and a spheroid; over a cap of a few degrees a sphere and a paraboloid differ by less than the
noise. :func:`assess` says so, with figures, instead of letting the choice pass silently.

The rule
--------
A rival (another candidate refitted on the larger subsample) is **named** when both hold:

1. **The data do not tell them apart.** Their fit terms, the score without its complexity
   charge (``n ln(RSS / n)``, i.e. ``-2 ln L`` up to a constant: :func:`fit_term`), differ by
   at most ``evidence`` (:data:`~meshmap.fitting.pipeline.EVIDENCE`, 10: "strong evidence"
   on this scale, the bar the selection itself uses). The complexity charge is left out on
   purpose: when only it decides, the choice is made by simplicity, not by the data. Only
   refitted candidates are compared, as their scores are on one common point set; the others
   were more than :data:`~meshmap.fitting.pipeline.RESCORE_MARGIN` worse at the screening
   (or behind three better ones).
2. **The answer would differ materially.** The two surfaces separate by more than
   :data:`MATERIAL_SIGMAS` times the noise (the winner's robust residual scale, at least the
   precision the coordinates carry) somewhere over the data's region grown about its
   centroid by a factor up to :data:`MAX_GROWTH` (:func:`separation`). The region is
   "filled" with midpoints of random pairs of points that lie near one of the two surfaces
   (:func:`filled`) before it is grown, so that the gap between two rings of vertices, where
   a sphere and a cylinder through them are far apart, is part of it, but not the inside of
   a band round a sphere. A rival that stays within the noise of the winner over five times the
   scanned patch is the same surface for any use of it (a path laid on the patch and its
   surroundings); a sphere and a paraboloid on a 10-degree cap part at 3 to 5 times.
   A rival that **generalises** the winner (:func:`generalises`: an elliptic cylinder a
   circular one, a spheroid a sphere, a long spheroid a cylinder, a blunt hyperboloid a cone)
   must separate within the data's own region (:data:`NESTED_GROWTH`): it always fits at
   least as well, and beyond the data its extra parameters are set by the noise. The same
   holds against every rival named before it, so an elliptic cylinder with ``b = a`` is not
   named beside the circular one.

The fit is **ambiguous** when at least one rival is named. Why (the first that applies):

a. **Few circles** (``"circles"``). Measured along the axis of the first family of
   revolution named (the winner's, or a rival's when the winner is a sphere), the points fall
   on at most :data:`MAX_LEVELS` thin levels, each of at least :data:`LEVEL_POINTS` points:
   "the points lie on 2 circles, which both pass through". A quadric of revolution about a
   given axis meets a plane through it in a conic ``rho^2 = A z^2 + B z + C``; with three
   coefficients, up to three circles leave families of such surfaces through them. Levels
   are split where consecutive positions along the axis are more than :data:`LEVEL_SIGMAS`
   times the noise and :data:`LEVEL_FRACTION` of the points' length along the axis apart
   (noise-free vertices have no noise to speak of), and a level is thin when its own
   thickness is within that split distance (points spread along the axis make one thick
   level).
b. **A cap too small** (``"cap"``). The winner's normals at the points span at most
   :data:`CAP_DEGREES` (the largest angle between two of them: the patch is a graph over its
   tangent plane) and the two surfaces differ by less than the noise over
   the points: "over this 10-degree cap the sphere and the circular paraboloid differ by at
   most 0.00045, less than the noise 0.019". Over a cap the families share the curvatures
   and part only in higher-order terms (a sphere and the paraboloid of its curvature by
   ``R sin^4(theta) / 8`` at half-width ``theta``), which a small cap keeps under the noise.
c. **Otherwise** (``"general"``), the figures: the score difference, the largest distance
   between the two surfaces over the points, the noise, and how far out they part.

The cost: exact distances of at most :data:`POINTS` points and as many midpoints, at each
growth of :data:`GROWTHS`, per rival (tens of milliseconds), whatever the cloud's size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from meshmap.fitting.algebraic import robust_scale
from meshmap.fitting.distances import shape_distance
from meshmap.fitting.families import Family, Model
from meshmap.fitting.refine import make_shape, residuals
from meshmap.numerics import rotate

if TYPE_CHECKING:
    from meshmap.fitting.pipeline import Candidate

Array = np.ndarray

#: Two fits differ materially when they separate by more than this many times the noise
#: (the winner's robust residual scale): a difference within 3 standard deviations of a
#: scan's noise cannot be seen in that scan.
MATERIAL_SIGMAS = 3.0
#: Growth factors of the data's region (about its centroid) at which the surfaces are
#: compared, and the largest: a rival within the noise over five times the scanned patch is
#: the same surface for any use of it (measured: a sphere and a paraboloid on 10-degree caps
#: of 5000 points at 0.04% noise part at 3 to 5 times; a spheroid as long as 75 radii, a
#: cylinder in disguise, parts from a half cylinder only at 10 times).
GROWTHS = (1.0, 1.5, 2.0, 3.0, 5.0)
MAX_GROWTH = GROWTHS[-1]
#: A rival that generalises the winner (:func:`generalises`) counts only when it separates
#: from it within the data's own region (growth 1: between the points). It always fits at
#: least as well, and beyond the data its extra parameters are set by the noise: an
#: ellipsoid fitted to a noisy 30-degree sphere cap parts from the sphere 3 times as far out.
NESTED_GROWTH = 1.0
#: The surface types each type approaches as a special case or a limit of its parameters
#: (besides its own simpler variants): an ellipsoid becomes a sphere, a cylinder (c to
#: infinity) or a paraboloid; a hyperboloid a cone (c to 0) or a cylinder; everything a plane.
LIMITS = {
    "ellipsoid": {"sphere", "cylinder", "paraboloid", "plane"},
    "hyperboloid-one-sheet": {"cylinder", "cone", "plane"},
    "hyperboloid-two-sheets": {"cone", "paraboloid", "plane"},
    "cone": {"cylinder", "plane"},
    "torus": {"cylinder", "plane"},
    "sphere": {"plane"},
    "cylinder": {"plane"},
    "paraboloid": {"plane"},
    "hyperbolic-paraboloid": {"plane"},
}
#: A midpoint of two points fills the region between them when it lies within this fraction
#: of their distance from one of the two surfaces compared: a chord's sagitta is a quarter of
#: its length on an arc of 106 degrees, and a chord parallel to a cylinder's axis lies on it;
#: a chord through the inside of a band round a sphere (half its length from the surface) is
#: not part of the band's region.
CHORD = 0.25
#: At most this many points of the subsample are used (and as many midpoints).
POINTS = 1000
#: Few circles: at most MAX_LEVELS levels along the axis, each of at least LEVEL_POINTS
#: points (three points make a circle), split where consecutive positions are more than
#: LEVEL_SIGMAS noise and LEVEL_FRACTION of the data's length along the axis apart.
MAX_LEVELS = 3
LEVEL_POINTS = 3
LEVEL_SIGMAS = 10.0
LEVEL_FRACTION = 1e-3
#: A cap: no two of the winner's normals at the points are more than this many degrees
#: apart, so that the patch is a graph over the tangent plane at its middle with slopes up to
#: about 1 (a band round a cylinder, 180 degrees, or a whole ellipsoid is not a cap).
CAP_DEGREES = 90.0


@dataclass
class Ambiguity:
    """The data do not tell the fitted family from one or more rivals.

    Attributes
    ----------
    between : list of str
        The families, the fitted one first (its rivals by their score).
    why : str
        One sentence for people, with figures.
    reason : str
        ``"circles"`` (the points lie on few circles), ``"cap"`` (a cap too small to tell the
        families apart) or ``"general"``.
    figures : dict
        ``delta_score`` (the first rival's BIC minus the winner's), ``delta_fit`` (the same
        without the complexity charge), ``gap`` (the largest distance between the two
        surfaces over the points, input units), ``noise`` (the winner's robust residual
        scale, input units), ``separates_at`` (the least growth of the data's region at which
        they differ by more than :data:`MATERIAL_SIGMAS` noise; None within it: they differ
        only in type), ``levels`` (circles along the axis, or None) and ``span_degrees``
        (of the winner's normals).
    rival : Model or None
        The first rival's fit in the input's coordinates (``world = rotation @ local +
        center``; its ``params`` with ties filled in), for comparing it with the fitted surface;
        not in :meth:`as_dict` (``--type`` with its family gives it in full).
    """

    between: list[str]
    why: str
    reason: str
    figures: dict[str, float | int | None] = field(default_factory=dict)
    rival: Model | None = None

    def as_dict(self) -> dict:
        """JSON-ready: ``between``, ``why``, ``reason`` and the figures."""
        return {"between": list(self.between), "why": self.why, "reason": self.reason,
                **{k: _num(v) for k, v in self.figures.items()}}


def _num(v: float | None) -> float | int | None:
    if v is None or isinstance(v, int):
        return v
    return float(v) if math.isfinite(v) else None


def generalises(rival: Family, winner: Family) -> bool:
    """Whether ``rival``'s family approaches ``winner``'s as closely as one likes: a variant
    of the same type with more freedom (elliptic against circular) or a type whose limits
    include it (:data:`LIMITS`).

    Examples
    --------
    >>> from meshmap.fitting.rules import FAMILY_NAMES, RULES
    >>> sphere, spheroid = RULES["sphere"].variants[0], FAMILY_NAMES["spheroid"]
    >>> generalises(spheroid, sphere), generalises(sphere, spheroid)
    (True, False)
    """
    if rival.kind == winner.kind:
        return rival.dof > winner.dof
    return winner.kind in LIMITS.get(rival.kind, ())


def fit_term(score: float, dof: int, n: int) -> float:
    """The score without its complexity charge: ``BIC - dof ln n`` (``n ln(RSS / n)``).

    Examples
    --------
    >>> round(fit_term(100.0, 4, 1000), 3)
    72.369
    """
    return score - dof * math.log(n) if n > 0 else math.nan


def feet(model: Model, q: Array) -> tuple[Array, Array]:
    """Nearest points of ``q`` on ``model``'s surface and the unit normals there (the frame
    of ``q``)."""
    shape = make_shape(model.family, model.params)
    local = model.to_local(q)
    with np.errstate(all="ignore"):
        _, foot, normal = shape_distance(shape, local)
    return rotate(model.rotation, foot) + model.center, rotate(model.rotation, normal)


def surface_gap(a: Model, b: Model, q: Array) -> float:
    """Largest distance between the surfaces ``a`` and ``b`` near the points ``q``: the
    points' feet on each, measured to the other. Feet nearest a part of the other that is
    not its surface (a cone's other nappe, whose distance is infinite) are not counted: no
    chart covers them."""
    g = np.concatenate([np.abs(residuals(b, feet(a, q)[0])),
                        np.abs(residuals(a, feet(b, q)[0]))])
    g = g[np.isfinite(g)]
    return float(np.max(g)) if len(g) else 0.0


def filled(a: Model, b: Model, q: Array, seed: int = 0) -> Array:
    """The points and the midpoints of random pairs of them that lie near surface ``a`` or
    ``b`` (within :data:`CHORD` of the pair's distance): the data's region with its gaps
    (between two rings of vertices) filled along the surfaces, not through their inside (a
    chord across a band round a sphere)."""
    rng = np.random.default_rng(seed)
    i, j = rng.integers(0, len(q), size=(2, len(q)))
    mid = 0.5 * (q[i] + q[j])
    reach = CHORD * np.linalg.norm(q[i] - q[j], axis=1)
    # the first-order distance will do for this test, and a midpoint near a centre or an axis,
    # where the nearest point is ill-posed, costs the exact solver many iterations
    with np.errstate(invalid="ignore"):
        near = np.minimum(np.abs(residuals(a, mid, exact=False)),
                          np.abs(residuals(b, mid, exact=False))) <= reach
    return np.concatenate([q, mid[near]])


def separation(a: Model, b: Model, q: Array, limit: float,
               growths: tuple[float, ...] = GROWTHS, seed: int = 0) -> float | None:
    """The least growth (of :data:`GROWTHS`) of the data's filled region (:func:`filled`)
    about its centroid at which surfaces ``a`` and ``b`` are more than ``limit`` apart; None
    if they never are.
    """
    region = filled(a, b, q, seed)
    c = q.mean(axis=0)
    for g in growths:
        if surface_gap(a, b, c + g * (region - c)) > limit:
            return g
    return None


def levels(t: Array, gap: float) -> tuple[Array, Array]:
    """The groups of positions ``t`` split where consecutive sorted ones are more than ``gap``
    apart: their sizes and their thicknesses (largest minus least position)."""
    s = np.sort(t)
    cuts = np.flatnonzero(np.diff(s) > gap) + 1
    starts = np.concatenate([[0], cuts])
    stops = np.concatenate([cuts, [len(s)]])
    return stops - starts, s[stops - 1] - s[starts]


def normal_span(normals: Array) -> float:
    """Angular span of unit normals in degrees: the largest angle between two of them (the
    apex angle of a cap's cone of normals; 180 for a band round a cylinder)."""
    if len(normals) < 2:
        return 0.0
    cos = np.clip(np.min(normals @ normals.T), -1.0, 1.0)
    return float(np.degrees(np.arccos(cos)))


def assess(winner: Model, candidates: list[Candidate], q: Array, centre: Array, scale: float,
           threshold: float, floor: float, evidence: float, seed: int = 0) -> Ambiguity | None:
    """Whether the data tell the fitted family from its rivals (see the module doc).

    Parameters
    ----------
    winner : Model
        The fitted model (its final, exact refinement), normalised coordinates.
    candidates : list of Candidate
        The fit's candidates, the winner first (:attr:`~meshmap.fitting.pipeline.Fit.candidates`).
    q : (n, 3) float
        A random subsample of the cloud, normalised coordinates (at most :data:`POINTS` of
        it are used).
    centre, scale : (3,) float, float
        The normalised frame: ``world = centre + scale * normalised`` (figures are reported
        in input units).
    threshold, floor : float
        The inlier distance and the least noise (the precision of the coordinates),
        normalised.
    evidence : float
        The largest fit-term difference that is not evidence
        (:data:`~meshmap.fitting.pipeline.EVIDENCE`).
    seed : int
        Seed of the subsample and of the midpoints.

    Returns
    -------
    Ambiguity or None
        None when every rival is told apart or is the same surface.
    """
    best = candidates[0]
    if len(q) > POINTS:
        q = q[np.random.default_rng(seed).choice(len(q), POINTS, replace=False)]
    r = residuals(winner, q)
    q = q[np.abs(r) <= threshold]
    if len(q) < LEVEL_POINTS or not math.isfinite(best.score):
        return None
    noise = max(robust_scale(r[np.abs(r) <= threshold]), floor)
    limit = MATERIAL_SIGMAS * noise
    own = fit_term(best.score, best.family.dof, best.scored_on)
    rivals = []
    for c in candidates[1:]:
        if c.stage != best.stage or c.folded or not math.isfinite(c.score):
            continue
        delta_fit = fit_term(c.score, c.family.dof, c.scored_on) - own
        if abs(delta_fit) > evidence:
            continue
        named = [(best.family, winner)] + [(n.family, n.model) for n, _, _ in rivals]
        grows = [_separates(c, family, model, q, limit, seed) for family, model in named]
        if all(g is not None for g in grows):
            rivals.append((c, delta_fit, grows[0]))
    if not rivals:
        return None
    first, delta_fit, grows = rivals[0]
    gap = surface_gap(winner, first.model, q)
    between = surface_gap(winner, first.model, filled(winner, first.model, q, seed))
    _, normals = feet(winner, q)
    span = normal_span(normals)
    count = _circles(winner, [c.model for c, _, _ in rivals], q, noise)
    names = [best.family.label] + [c.family.label for c, _, _ in rivals]
    figures = {"delta_score": first.score - best.score, "delta_fit": delta_fit,
               "gap": gap * scale, "gap_between": between * scale, "noise": noise * scale,
               "separates_at": grows, "levels": count, "span_degrees": span}
    if count is not None:
        reason = "circles"
    elif span <= CAP_DEGREES and gap < noise:
        reason = "cap"
    else:
        reason = "general"
    world = Model(first.family, first.family.scaled(first.model.params, scale),
                  first.model.rotation.copy(), centre + scale * first.model.center)
    return Ambiguity(names, _sentence(reason, names, figures), reason, figures, world)


def _separates(rival: Candidate, family: Family, model: Model, q: Array, limit: float,
               seed: int) -> float | None:
    """:func:`separation` of a rival candidate from a named family's model, within the reach
    its relation to that family allows (:data:`NESTED_GROWTH` when it generalises it)."""
    reach = NESTED_GROWTH if generalises(rival.family, family) else MAX_GROWTH
    return separation(model, rival.model, q, limit,
                      growths=tuple(g for g in GROWTHS if g <= reach), seed=seed)


def _circles(winner: Model, rivals: list[Model], q: Array, noise: float) -> int | None:
    """How many circles the points lie on along the axis of the winner (or of the first
    rival of a family of revolution), or None when they do not lie on a few."""
    axial = [m for m in (winner, *rivals) if m.family.axial and m.family.circular]
    if not axial:
        return None
    m = axial[0]
    t = (q - m.center) @ m.rotation[:, 2]
    length = float(np.ptp(t))
    gap = max(LEVEL_SIGMAS * noise, LEVEL_FRACTION * length)
    sizes, thick = levels(t, gap)
    # a level is a circle when it is thinner than the gaps that split the levels: points
    # spread along the axis make one thick level, not a circle
    if len(sizes) <= MAX_LEVELS and sizes.min() >= LEVEL_POINTS and thick.max() <= gap:
        return len(sizes)
    return None


def _a(noun: str) -> str:
    return f"{'an' if noun[:1].lower() in 'aeiou' else 'a'} {noun}"


def _list(names: list[str]) -> str:
    """``a sphere and a cylinder``, ``a sphere, a cylinder and a spheroid``."""
    shown = [_a(n) for n in names]
    return shown[0] if len(shown) == 1 else ", ".join(shown[:-1]) + " and " + shown[-1]


def _g(x: float) -> str:
    return f"{x:.2g}"


def _sentence(reason: str, names: list[str], f: dict) -> str:
    """The one sentence of :attr:`Ambiguity.why`."""
    head = f"{_list(names)} fit these points equally well"
    pair = f"the {names[0]} and the {names[1]}"
    if reason == "circles":
        both = "both pass" if len(names) == 2 else "all pass"
        count = f"{f['levels']} circle{'s' if f['levels'] > 1 else ''}"
        return (f"{head}: the points lie on {count}, through which {both} ({pair} within"
                f" {_g(f['gap'])} of each other there, noise {_g(f['noise'])}), yet between"
                f" the circles they are up to {_g(f['gap_between'])} apart")
    where = ("between the points" if f["separates_at"] == 1 else
             f"{f['separates_at']:g} times as far out")
    spread = ("between the points" if f["separates_at"] == 1 else
              f"within {f['separates_at']:g} times their extent")
    if reason == "cap":
        return (f"{head}: over this {f['span_degrees']:.0f}-degree cap {pair} differ by at most"
                f" {_g(f['gap'])}, less than the noise {_g(f['noise'])}, and part by more than"
                f" {MATERIAL_SIGMAS:g} times the noise only {where}")
    return (f"{head}: their scores differ by {f['delta_score']:.1f} ({f['delta_fit']:.1f}"
            f" without the complexity charge), {pair} differ by at most {_g(f['gap'])} over"
            f" the points (noise {_g(f['noise'])}) and by more than {MATERIAL_SIGMAS:g} times"
            f" the noise {spread}")

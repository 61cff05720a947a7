"""SVG drawings as patterns: every shape's outline, its curves sampled to a chord tolerance.

The file is read by `svgelements <https://github.com/meerk40t/svgelements>`_ (MIT), which
resolves what the drawing looks like: units, ``viewBox`` and ``preserveAspectRatio``, nested
groups and their transforms, ``<use>``, CSS styles, and shapes (``path``, ``circle``,
``ellipse``, ``rect`` with rounded corners, ``line``, ``polyline``, ``polygon``) as path
segments, each shape in its own coordinates with the affine map to the page in CSS pixels
(96 per inch). meshmap samples each segment in the shape's coordinates, to the tolerance
divided by the map's largest stretch, and maps the points (an affine map takes a chord error
of ``e`` to at most ``stretch * e``). Elements that are not displayed (``display: none``,
``<defs>``) are not drawn; text and images are not paths and are ignored with a warning.

meshmap then turns pixels into millimetres (``25.4 / 96`` mm per px, so ``1in = 25.4 mm``,
``1pt = 25.4 / 72 mm``, ``1pc = 25.4 / 6 mm``, ``1cm = 10 mm``, ``1mm = 1 mm``, and a user
unit without ``width``/``height`` is one px) and flips the y axis, which points down in SVG, so
that ``(u, v) = (x, H - y)`` in mm is right-handed with its origin at the bottom-left corner of
the page (``H`` is the page's height in mm; 0 when the file gives no size). Every subpath is
a piece of the pattern, in document order; lines stay exact, Beziers and elliptic arcs are
sampled with the step counts of :mod:`meshmap.designs.chords`.
"""

from __future__ import annotations

import math
import os
import re
import warnings

import numpy as np

from meshmap.designs.chords import arc_steps, bezier_steps, check_total
from meshmap.errors import InputError
from meshmap.surface import Array
from meshmap.tables import _existing_file

__all__ = ["MM_PER_PX", "read_svg"]

#: CSS pixels: 96 per inch.
MM_PER_PX = 25.4 / 96.0


def read_svg(path: str | os.PathLike[str], chord_tolerance: float,
             limit: int) -> tuple[list[Array], dict]:
    """The pieces of an SVG drawing in millimetres, y up.

    Parameters
    ----------
    path : str or path-like
        The SVG file.
    chord_tolerance : float
        Largest distance in mm between a curve and the chords that replace it (> 0).
    limit : int
        The most points the drawing may take.

    Returns
    -------
    pieces : list of (m_i, 2) float
        One polyline per subpath, in document order, ``(u, v)`` in mm.
    details : dict
        ``units``, ``chord_tolerance``, ``page_height`` (mm) and ``shapes`` (how many).

    Raises
    ------
    InputError
        A missing or unreadable file, one that is not SVG, or one whose curves would take
        more than ``limit`` points.
    """
    import svgelements as se

    label = f"pattern file {os.fspath(path)!r}"
    p = _existing_file(path, label)
    try:
        # reify=False: the shapes stay in their own coordinates with their transform, which
        # meshmap applies to the sampled points (svgelements' own transform of an elliptic
        # arc is wrong under a skew: a circle in matrix(1,0.2,-0.3,1,..) came out 2 mm off)
        svg = se.SVG.parse(str(p), reify=False, ppi=96.0)
    except OSError as err:
        raise InputError(f"{label} cannot be read ({err.strerror or err})") from None
    except Exception as err:  # noqa: BLE001 (ParseError, or svgelements on a broken value)
        raise InputError(f"{label} cannot be read as an SVG drawing ({_one_line(err)})") from None
    if not isinstance(svg, se.SVG):
        raise InputError(f"{label} is not an SVG drawing (its root element is not <svg>)")
    for name in ("width", "height"):
        if re.search(r"\d\s*q\s*$", str(svg.values.get(name, "")), re.IGNORECASE):
            raise InputError(f"{label}: the page's {name} is in Q (quarter millimetres), which"
                             " svgelements reads as px; give it in mm")

    tol_px = chord_tolerance / MM_PER_PX
    # (segment, steps), and (None, affine) where an element starts: counted before anything
    # is made
    plan: list[tuple[object, object]] = []
    total = 0.0
    shapes = ignored_text = ignored_images = 0
    for element in svg.elements():
        if isinstance(element, se.Text):
            ignored_text += 1
            continue
        if isinstance(element, se.Image):
            ignored_images += 1
            continue
        if not isinstance(element, se.Shape):
            continue
        shapes += 1
        m = element.transform
        affine = np.array([[m.a, m.c, m.e], [m.b, m.d, m.f]], dtype=np.float64)
        stretch = float(np.linalg.norm(affine[:, :2], 2))  # the most it lengthens a chord error
        if not (math.isfinite(stretch) and np.all(np.isfinite(affine))):
            raise InputError(f"{label}: a transform that is not finite")
        if stretch == 0:
            continue  # scaled to a point: nothing to draw
        plan.append((None, affine))  # each element is pieces of its own
        shape = element if isinstance(element, se.Path) else se.Path(element)
        for seg in shape.segments(transformed=False):
            steps = _steps(seg, se, tol_px / stretch)
            total += steps
            check_total(total, limit, label, chord_tolerance)
            plan.append((seg, int(steps)))
    for count, what in ((ignored_text, "text element"), (ignored_images, "image")):
        if count:
            warnings.warn(f"{label}: {count} {what}{'s' if count > 1 else ''} ignored (not"
                          " paths; convert text to paths to draw it)", UserWarning,
                          stacklevel=3)

    pieces = _pieces(plan, se)
    if not pieces:
        raise InputError(f"{label} has no paths to draw (path, circle, ellipse, rect, line,"
                         " polyline or polygon)")
    mm_per_px = MM_PER_PX * _metric_correction(svg)
    height = _page_height(svg, mm_per_px)
    flip = np.array([mm_per_px, -mm_per_px])
    out = [piece * flip + np.array([0.0, height]) for piece in pieces]
    return out, {"units": "mm", "chord_tolerance": float(chord_tolerance),
                 "page_height": height, "shapes": shapes}


def _steps(seg, se, tol_px: float) -> float:
    """Chords for one segment (0 for a move)."""
    if isinstance(seg, se.Move):
        return 0.0
    if _straight(seg, se):
        return 1.0
    if isinstance(seg, se.CubicBezier):
        return bezier_steps([complex(*q) for q in (seg.start, seg.control1, seg.control2,
                                                   seg.end)], tol_px)
    if isinstance(seg, se.QuadraticBezier):
        return bezier_steps([complex(*q) for q in (seg.start, seg.control, seg.end)], tol_px)
    if isinstance(seg, se.Arc):
        return arc_steps(max(abs(seg.rx), abs(seg.ry)), seg.sweep, tol_px)
    raise InputError(f"SVG segment {type(seg).__name__} is not supported")


def _straight(seg, se) -> bool:
    """A line, a close, or an arc without an ellipse (the SVG rules draw a line)."""
    return isinstance(seg, se.Linear) or isinstance(seg, se.Arc) and not (
        seg.rx and seg.ry and seg.sweep)


def _pieces(plan: list[tuple[object, object]], se) -> list[Array]:
    """One polyline (in px, y down) per subpath (``None`` in the plan: a new element, with
    the affine map from its coordinates to the page's)."""
    pieces: list[Array] = []
    current: list[Array] = []
    affine = np.eye(2, 3)

    def flush() -> None:
        if len(current) > 1:
            pts = np.concatenate(current)
            pieces.append(pts @ affine[:, :2].T + affine[:, 2])
        current.clear()

    for seg, steps in plan:
        if seg is None:
            flush()
            affine = steps
            continue
        if isinstance(seg, se.Move):
            flush()
            current.append(np.array([[seg.end.x, seg.end.y]], dtype=np.float64))
            continue
        if not current:  # a path without a leading move starts where its segment does
            current.append(np.array([[seg.start.x, seg.start.y]], dtype=np.float64))
        if _straight(seg, se):
            current.append(np.array([[seg.end.x, seg.end.y]], dtype=np.float64))
        else:
            pts = np.asarray(seg.npoint(np.linspace(0.0, 1.0, steps + 1)[1:]), dtype=np.float64)
            pts[-1] = (seg.end.x, seg.end.y)
            current.append(pts.reshape(-1, 2))
    flush()
    return pieces


def _page_height(svg, mm_per_px: float) -> float:
    """The page's height in mm, or 0 when the file gives none."""
    h = getattr(svg, "height", None)
    try:
        h = float(h)
    except (TypeError, ValueError):
        return 0.0
    return h * mm_per_px if math.isfinite(h) and h > 0 else 0.0


_LENGTH = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(mm|cm)\s*$")


def _metric_correction(svg) -> float:
    """The factor that makes a page sized in mm or cm exact.

    svgelements converts mm to px with 1 / 0.0393701 inch per mm instead of 1 / 25.4 (a
    relative error of 5.4e-7, 0.05 um on 100 mm); the page's size in px, compared with the
    exact size from its ``width`` (or ``height``) attribute, gives the factor, so this stays
    right if a later svgelements is exact.
    """
    for name in ("width", "height"):
        m = _LENGTH.match(str(svg.values.get(name, "")))
        got = getattr(svg, name, None)
        if m and isinstance(got, (int, float)) and got > 0:
            exact = float(m.group(1)) * (10.0 if m.group(2) == "cm" else 1.0) / MM_PER_PX
            return exact / float(got)
    return 1.0


def _one_line(err: Exception) -> str:
    text = " ".join(str(err).split())
    return text[:200] or type(err).__name__

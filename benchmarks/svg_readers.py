"""Which SVG library reads a drawing as it looks: svgelements, svgpathtools, and meshmap's use
of svgelements, on four small drawings whose true curves are known in closed form.

Each drawing is read three ways, its curves sampled finely, and compared with the truth in mm
(y down, the page's top-left corner at 0, as SVG draws it):

* ``svgelements``: ``SVG.parse`` with its own transforms (``reify=True``), segments' points;
* ``svgpathtools``: ``Document(...).paths()`` (it applies group transforms but leaves units
  and the viewBox to the caller: its points, in user units, are scaled here by the page's true
  mm per user unit, which it does not compute);
* ``meshmap``: :func:`meshmap.designs.svg.read_svg` (svgelements without its transforms,
  meshmap's own affine map), flipped back to y down.

It prints, per drawing and reader, the number of shapes found and the largest distance from
the truth (``inf`` when a shape is missing). ``docs/designs.md`` quotes the output.

    python benchmarks/svg_readers.py
"""

from __future__ import annotations

import math
import tempfile
import warnings
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

MM_PER_PX = 25.4 / 96
SVG = '<svg xmlns="http://www.w3.org/2000/svg" {}</svg>'


def _ellipse(center, radius, linear=None, shift=(0.0, 0.0), n=200_001):
    t = np.linspace(0.0, 2 * math.pi, n)
    linear = np.eye(2) if linear is None else linear
    return (np.asarray(center) + radius * np.stack([np.cos(t), np.sin(t)], -1)) @ linear.T \
        + np.asarray(shift)


def _rotation(deg):
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def drawings() -> dict[str, tuple[str, float, list[np.ndarray]]]:
    """name -> (SVG text, mm per user unit, true curves in mm, y down)."""
    skew = _rotation(30) @ np.diag([1.5, 0.75]) @ np.array([[1.0, -0.3], [0.2, 1.0]])
    shift = np.array([120.0, 90.0]) + _rotation(30) @ np.diag([1.5, 0.75]) @ [10.0, -5.0]
    return {
        "circle under rotate, scale, matrix (skew)": (
            SVG.format('width="240mm" height="180mm" viewBox="0 0 240 180">'
                       '<g transform="translate(120,90)"><g transform="rotate(30) scale(1.5,0.75)">'
                       '<g transform="matrix(1,0.2,-0.3,1,10,-5)"><circle cx="10" cy="-5" r="25"/>'
                       '</g></g></g>'), 1.0,
            [_ellipse([10.0, -5.0], 25.0, skew, shift)]),
        "viewBox 0 0 200 100 on a 100 x 50 mm page": (
            SVG.format('width="100mm" height="50mm" viewBox="0 0 200 100">'
                       '<circle cx="100" cy="50" r="40"/>'), 0.5,
            [_ellipse([50.0, 25.0], 20.0)]),
        "<use> of a circle in <defs>": (
            SVG.format('width="100mm" height="100mm" viewBox="0 0 100 100">'
                       '<defs><circle id="c" cx="0" cy="0" r="4"/></defs>'
                       '<use href="#c" x="20" y="30"/>'), 1.0,
            [_ellipse([20.0, 30.0], 4.0)]),
        "a display:none circle beside a shown one": (
            SVG.format('width="100mm" height="100mm" viewBox="0 0 100 100">'
                       '<circle cx="30" cy="30" r="10" style="display:none"/>'
                       '<circle cx="60" cy="60" r="10"/>'), 1.0,
            [_ellipse([60.0, 60.0], 10.0)]),
    }


def _svgelements(path: Path, mm_per_unit: float) -> list[np.ndarray]:
    import svgelements as se

    out = []
    for el in se.SVG.parse(str(path)).elements():
        if isinstance(el, se.Shape):
            p = el if isinstance(el, se.Path) else se.Path(el)
            pts = [np.asarray(s.npoint(np.linspace(0, 1, 2001))) for s in p.segments()
                   if not isinstance(s, se.Move)]
            out.append(np.concatenate(pts) * MM_PER_PX)
    return out


def _svgpathtools(path: Path, mm_per_unit: float) -> list[np.ndarray]:
    import svgpathtools as sp

    out = []
    for p in sp.Document(str(path)).paths():
        z = np.array([seg.point(t) for seg in p for t in np.linspace(0, 1, 2001)])
        out.append(np.stack([z.real, z.imag], -1) * mm_per_unit)
    return out


def _meshmap(path: Path, mm_per_unit: float) -> list[np.ndarray]:
    from meshmap.designs.svg import read_svg

    pieces, details = read_svg(path, 1e-6, 5_000_000)
    return [np.stack([p[:, 0], details["page_height"] - p[:, 1]], -1) for p in pieces]


def _to_curve(points: np.ndarray, dense: np.ndarray) -> np.ndarray:
    """Distance from each point to the dense curve: to the segments beside its nearest point."""
    _, i = cKDTree(dense).query(points)
    out = np.full(len(points), np.inf)
    for j in (np.clip(i - 1, 0, len(dense) - 2), np.clip(i, 0, len(dense) - 2)):
        a, b = dense[j], dense[j + 1]
        f = np.clip(np.sum((points - a) * (b - a), 1) / np.sum((b - a) ** 2, 1), 0, 1)
        out = np.minimum(out, np.linalg.norm(points - a - f[:, None] * (b - a), axis=1))
    return out


def error(found: list[np.ndarray], truth: list[np.ndarray]) -> float:
    """Largest distance from a found point to its true curve (shapes in order)."""
    if len(found) != len(truth):
        return math.inf
    return max(float(_to_curve(f, t).max()) for f, t in zip(found, truth))


def main() -> None:
    readers = {"svgelements": _svgelements, "svgpathtools": _svgpathtools, "meshmap": _meshmap}
    with tempfile.TemporaryDirectory() as tmp:
        print(f"{'drawing':44s} {'reader':13s} {'shapes':>6s} {'largest miss (mm)':>18s}")
        for name, (text, scale, truth) in drawings().items():
            path = Path(tmp) / "d.svg"
            path.write_text(text)
            for reader, read in readers.items():
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        found = read(path, scale)
                    shown = f"{error(found, truth):18.3g}"
                    count = str(len(found))
                except ImportError as err:
                    count, shown = "-", f"not installed ({err.name})"
                print(f"{name:44s} {reader:13s} {count:>6s} {shown}")


if __name__ == "__main__":
    main()

"""Surfaces to and from JSON: the one schema every command reads and writes.

``meshmap fit -o surface.json`` writes it, ``map``, ``place`` and ``spline --json`` report the
surface in it, and every ``--surface FILE.json`` reads it back: a fit report, a path report or
the surface document alone (a report holds it under ``"surface"``). An analytic surface:

.. code-block:: json

    {"version": 1, "kind": "analytic", "type": "sphere", "params": {"R": 38.1},
     "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "center": [0, 0, 0],
     "map": "stereographic", "map_kind": "conformal", "chart_origin": [0, 0, 38.1]}

``world = rotation @ local + center``; ``chart_origin`` is where flat ``(0, 0)`` goes, in the
standard form's (local) coordinates, so that a surface read back is the same surface bit for
bit and maps a pattern to identical samples. ``map_kind`` is for people (it is recomputed).
Documents without ``version`` (written before the schema had one) hold ``type``, ``params``,
``rotation`` and ``center``; they are read with the family's default map.

Other kinds of surface (a triangulated mesh, say) register their reader with
:func:`register_surface_kind`.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from meshmap.errors import InputError
from meshmap.surface import Surface
from meshmap.tolerances import ON_SURFACE

__all__ = ["SCHEMA_VERSION", "load_surface", "register_surface_kind", "surface_from_dict"]

#: Version of the surface document written by this meshmap.
SCHEMA_VERSION = 1
#: Largest surface file read (a surface document is a few hundred bytes; a report with the
#: way points of a placement a few kilobytes).
MAX_FILE_BYTES = 64 * 1024 * 1024

Reader = Callable[..., Surface]
#: Kinds whose reader registers itself when its module is imported (on first use).
_LAZY_KINDS = {"mesh": "meshmap.mesh.document"}


def register_surface_kind(kind: str, reader: Reader) -> None:
    """Let :func:`surface_from_dict` read documents whose ``kind`` is ``kind``.

    ``reader(doc, label, map, chart_center, where)`` builds the surface; ``label`` names the
    document in messages, ``map`` and ``chart_center`` override the saved chart (None keeps it),
    ``where`` is the document's file (None for a document in memory), for files kept beside it.
    """
    _READERS[kind] = reader


def surface_from_dict(doc: Any, *, map: str | None = None,
                      chart_center: ArrayLike | None = None,
                      label: str = "surface document", where: str | None = None) -> Surface:
    """The surface a document describes (see the module docstring for the schema).

    Parameters
    ----------
    doc : dict
        A surface document, or a report holding one under ``"surface"``.
    map : str, optional
        Another map than the saved one (``auto`` for the least-distortion map), centred where
        the saved chart was.
    chart_center : (3,) float, optional
        Another chart centre (a world point, projected onto the surface).
    label : str
        What the document is, for messages (a file name).
    where : str, optional
        The document's file, where a surface keeps files beside it (a mesh's cached map).

    Raises
    ------
    InputError
        For a document that is not a surface: its fields missing, of the wrong type, not
        finite, or of a newer version.
    """
    if isinstance(doc, dict) and isinstance(doc.get("surface"), dict):
        doc = doc["surface"]
    if not isinstance(doc, dict):
        raise InputError(f"{label}: expected a JSON object describing a surface")
    version = doc.get("version", 0)
    if isinstance(version, bool) or not isinstance(version, int) or version < 0:
        raise InputError(f"{label}: 'version' must be a whole number, got {version!r}")
    if version > SCHEMA_VERSION:
        raise InputError(f"{label}: surface document version {version} is newer than this"
                         f" meshmap reads ({SCHEMA_VERSION}); upgrade meshmap")
    kind = doc.get("kind", "analytic")
    if not isinstance(kind, str):
        raise InputError(f"{label}: 'kind' must be text, got {_show(kind)}")
    if kind not in _READERS and kind in _LAZY_KINDS:
        import importlib

        importlib.import_module(_LAZY_KINDS[kind])
    if kind not in _READERS:
        known = ", ".join(sorted({*_READERS, *_LAZY_KINDS}))
        raise InputError(f"{label}: unknown surface kind {kind!r} (kinds: {known})")
    return _READERS[kind](doc, label, map, chart_center, where)


def load_surface(path: str | os.PathLike[str], *, map: str | None = None,
                 chart_center: ArrayLike | None = None) -> Surface:
    """Read a surface file: ``meshmap fit -o`` output, a path report, or a surface document.

    Parameters
    ----------
    path : str or path-like
        The JSON file.
    map, chart_center : optional
        Override the saved chart (see :func:`surface_from_dict`).

    Raises
    ------
    InputError
        For a missing, unreadable, oversized or malformed file.
    """
    label = f"surface file {os.fspath(path)!r}"
    try:
        size = os.path.getsize(path)
        if size > MAX_FILE_BYTES:
            raise InputError(f"{label} is {size:,} bytes; a surface file is at most"
                             f" {MAX_FILE_BYTES:,}")
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
    except FileNotFoundError:
        raise InputError(f"{label} not found") from None
    except IsADirectoryError:
        raise InputError(f"{label} is a directory, not a file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(f"{label} is not readable JSON: {err}") from None
    except RecursionError:
        raise InputError(f"{label} is nested too deeply to be a surface") from None
    return surface_from_dict(doc, map=map, chart_center=chart_center, label=label,
                             where=os.fspath(path))


# --- analytic surfaces -------------------------------------------------------------------
def _analytic(doc: dict, label: str, map: str | None, chart_center: ArrayLike | None,
              where: str | None = None) -> Surface:
    from meshmap.analytic import AnalyticSurface
    from meshmap.surfaces import shape_class

    kind = doc.get("type")
    if kind is None:
        raise InputError(f"{label} has no surface 'type'")
    if not isinstance(kind, str):
        raise InputError(f"{label}: the surface 'type' must be text, got {_show(kind)}")
    params = doc.get("params", {})
    if params is None:
        params = {}
    if not isinstance(params, dict):
        raise InputError(f"{label}: 'params' must be an object of numbers")
    for name, value in params.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{label}: parameter {name!r} must be a number, got {_show(value)}")
    rotation = _numbers(doc.get("rotation"), (3, 3), "rotation", label)
    center = _numbers(doc.get("center"), (3,), "center", label)
    shape = shape_class(kind)(**params)
    saved_map = doc.get("map") if doc.get("version", 0) >= 1 else None
    if saved_map is not None and not isinstance(saved_map, str):
        raise InputError(f"{label}: 'map' must be text, got {_show(saved_map)}")
    origin = _numbers(doc.get("chart_origin"), (3,), "chart_origin", label)
    if chart_center is not None or saved_map is None:
        return AnalyticSurface.build(shape, map or saved_map or "auto", chart_center,
                                     rotation, center)
    # the saved chart's origin, bit for bit (it is on the surface: checked), also for another
    # map, unless one of the two maps keeps the paper's own origin
    if origin is not None and not abs(float(shape.implicit(origin))) <= ON_SURFACE * shape.size:
        raise InputError(f"{label}: 'chart_origin' is not on the {kind}")
    name = saved_map if map is None else map
    if name == "auto":
        name = shape.auto_map()
    charts = shape.CHARTS
    keep = origin is not None and all(
        n in charts and charts[n].centred for n in (saved_map, name))
    chart = shape.chart(name, origin if keep else None, on_surface=keep)
    return AnalyticSurface(shape, chart, np.eye(3) if rotation is None else rotation,
                           np.zeros(3) if center is None else center)


def _numbers(value: Any, shape: tuple[int, ...], name: str, label: str) -> np.ndarray | None:
    """``value`` as a finite float array of ``shape``, None when absent, else InputError."""
    if value is None:
        return None
    words = {(3,): "three numbers", (3, 3): "a 3x3 matrix of numbers"}[shape]
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{label}: '{name}' must be {words}") from None
    if arr.shape != shape:
        raise InputError(f"{label}: '{name}' must be {words}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{label}: '{name}' must be finite numbers")
    return arr


def _show(value: Any) -> str:
    """A JSON value for a one-line message: scalars as written, containers by their type."""
    if isinstance(value, (dict, list)):
        return f"a JSON {'object' if isinstance(value, dict) else 'array'}"
    text = json.dumps(value) if not isinstance(value, float) or math.isfinite(value) else str(value)
    return text if len(text) <= 40 else text[:37] + "..."


_READERS: dict[str, Reader] = {"analytic": _analytic}

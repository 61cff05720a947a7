"""Mesh surfaces in the surface document, and the cached flat map beside it.

A mesh surface's document names the mesh file (with the SHA-256 of its bytes, so a changed file
is noticed), how it was read (unit, reconstruction), the region (centre and geodesic radius)
and the map:

.. code-block:: json

    {"version": 1, "kind": "mesh", "file": "/parts/panel.stl", "sha256": "9f2c...",
     "unit": 1.0, "reconstruct": null, "region": {"center": [0, 0, 12], "radius": 40.0},
     "map": "arap", "map_kind": "isometric", "distortion": {"length_max": 0.012}}

Reading it reads the mesh again and selects the same region. The flat coordinates are cached
beside the document (``surface.json`` -> ``surface.uv.npz``, written by ``meshmap fit --mesh
-o surface.json``): a cache whose key matches (the mesh's hash, the region, the map, the
region's size) is used as it is, so ``map``, ``place`` and ``spline`` reuse the map instead of
computing it again; otherwise the map is computed (it is deterministic).
"""

from __future__ import annotations

import io
import json
import os
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from meshmap.errors import InputError
from meshmap.surface_io import register_surface_kind

KIND = "mesh"
#: Ending of the cache beside a surface document.
CACHE_SUFFIX = ".uv.npz"


def cache_path(document: str | os.PathLike[str]) -> str:
    """Where the flat map of the surface document ``document`` is cached."""
    base = os.fspath(document)
    stem = base[:-5] if base.lower().endswith(".json") else base
    return stem + CACHE_SUFFIX


def _key(doc: dict, vertices: int, faces: int) -> str:
    """What a cache must match to be used."""
    return json.dumps({"sha256": doc.get("sha256"), "unit": doc.get("unit"),
                       "reconstruct": doc.get("reconstruct"), "region": doc.get("region"),
                       "map": doc.get("map"), "vertices": vertices, "faces": faces},
                      sort_keys=True)


def cache_bytes(surface) -> bytes:
    """The ``.npz`` cache of a mesh surface's flat map (see :func:`cache_path`)."""
    doc = surface.to_dict()
    region = surface.region
    buf = io.BytesIO()
    np.savez(buf, uv=surface.param.uv,
             key=np.array(_key(doc, len(region.vertices), len(region.faces))))
    return buf.getvalue()


def _read_cache(path: str, doc: dict, vertices: int, faces: int) -> np.ndarray | None:
    """The cached flat coordinates, or None when there is no cache or it does not match."""
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["key"]) != _key(doc, vertices, faces):
                return None
            uv = np.asarray(data["uv"], dtype=np.float64)
    except (OSError, KeyError, ValueError):
        return None
    ok = uv.shape == (vertices, 2) and np.all(np.isfinite(uv))
    return uv if ok else None


def _mesh_file(doc: dict, label: str, where: str | None) -> str:
    """The mesh file a document names: as written, else beside the document."""
    name = doc.get("file")
    if not isinstance(name, str) or not name:
        raise InputError(f"{label}: a mesh surface needs the mesh 'file'")
    if os.path.exists(name) or where is None:
        return name
    beside = os.path.join(os.path.dirname(where), os.path.basename(name))
    return beside if os.path.exists(beside) else name


def _number(doc: dict, name: str, label: str, default: float | None) -> float | None:
    value = doc.get(name, default)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{label}: {name!r} must be a number")
    return float(value)


def read_mesh_document(doc: dict, label: str, map: str | None, chart_center: ArrayLike | None,
                       where: str | None = None):
    """The mesh surface a ``kind: mesh`` document describes (see the module docstring).

    ``where`` is the document's own path, if it is a file: a mesh file moved beside it is
    found, and the cached flat map beside it is used.
    """
    from meshmap.mesh.build import load_mesh
    from meshmap.mesh.data import Parametrization
    from meshmap.mesh.parametrize import METHODS, parametrize
    from meshmap.mesh.region import select_region
    from meshmap.mesh.surface import MeshSurface

    path = _mesh_file(doc, label, where)
    region_doc: Any = doc.get("region") or {}
    if not isinstance(region_doc, dict):
        raise InputError(f"{label}: 'region' must be an object with 'center' and 'radius'")
    center = region_doc.get("center")
    if center is not None:
        try:
            center = np.array(center, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"{label}: the region's 'center' must be three numbers") from None
        if center.shape != (3,) or not np.all(np.isfinite(center)):
            raise InputError(f"{label}: the region's 'center' must be three finite numbers")
    radius = _number(region_doc, "radius", label, None)
    reconstruct = doc.get("reconstruct")
    if reconstruct is not None and not isinstance(reconstruct, str):
        raise InputError(f"{label}: 'reconstruct' must be text")
    saved = doc.get("map")
    if not isinstance(saved, str) or saved not in METHODS:
        raise InputError(f"{label}: 'map' must be one of {', '.join(METHODS)}")
    mesh = load_mesh(path, unit=_number(doc, "unit", label, 1.0), reconstruct=reconstruct)
    if doc.get("sha256") and mesh.sha256 != doc["sha256"]:
        raise InputError(f"{label}: the mesh {path!r} has changed since the surface was"
                         " written (its SHA-256 differs); fit or flatten it again")
    name = saved if map is None else map
    region = select_region(mesh, center=center, radius=radius)
    uv = (_read_cache(cache_path(where), doc, len(region.vertices), len(region.faces))
          if name == saved and where is not None else None)
    if uv is None:
        param = parametrize(region, name)
    else:
        distortion = doc.get("distortion") if isinstance(doc.get("distortion"), dict) else {}
        param = Parametrization(uv, saved, METHODS[saved], distortion=distortion,
                                notes=(f"flat map read from {cache_path(where)}",))
    surface = MeshSurface(region, param)
    if chart_center is None:  # the saved chart's centre, where the chart was moved
        saved_center = doc.get("chart_center")
        if saved_center is not None and not np.array_equal(saved_center, surface.chart_center):
            chart_center = saved_center
    if chart_center is not None:
        surface = surface.with_chart(surface.map_name, chart_center)
    return surface


register_surface_kind(KIND, read_mesh_document)

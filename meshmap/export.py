"""Write mapped paths: CSV, PLY and JSON, atomically.

Every writer renders its whole file in memory first; :class:`AtomicOutputs` then writes each
to a temporary file beside its target and renames them only when all have been written, so a
refused or failed job leaves no partial file behind.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from meshmap.errors import InputError
from meshmap.mapping import MappedPath
from meshmap.surface import Array


def table_csv(columns: dict[str, Array]) -> str:
    """CSV text: a header row of the column names, then full-precision rows."""
    table = np.column_stack([np.asarray(c, dtype=np.float64) for c in columns.values()])
    buf = io.StringIO()
    buf.write(",".join(columns) + "\n")
    np.savetxt(buf, table, delimiter=",", fmt="%.17g")
    return buf.getvalue()


def polyline_ply(points: Array, normals: Array, comment: str) -> str:
    """ASCII PLY text: vertices with normals, and the edges joining consecutive vertices."""
    n = len(points)
    header = "\n".join(
        [
            "ply",
            "format ascii 1.0",
            f"comment {comment}",
            f"element vertex {n}",
            "property double x",
            "property double y",
            "property double z",
            "property double nx",
            "property double ny",
            "property double nz",
            f"element edge {max(n - 1, 0)}",
            "property int vertex1",
            "property int vertex2",
            "end_header",
        ]
    )
    buf = io.StringIO()
    buf.write(header + "\n")
    np.savetxt(buf, np.column_stack([points, normals]), fmt="%.17g")
    idx = np.arange(n - 1)
    np.savetxt(buf, np.column_stack([idx, idx + 1]), fmt="%d")
    return buf.getvalue()


def path_columns(points: Array, normals: Array, uv: Array, param: Array,
                 param_name: str) -> dict[str, Array]:
    """The standard columns ``x,y,z,nx,ny,nz,u,v`` and the path parameter."""
    cols = dict(zip(("x", "y", "z"), points.T))
    cols.update(zip(("nx", "ny", "nz"), normals.T))
    cols.update(zip(("u", "v"), uv.T))
    cols[param_name] = param
    return cols


def path_csv(path: MappedPath) -> str:
    """CSV text with header ``x,y,z,nx,ny,nz,u,v,theta``.

    ``(u, v)`` is the placed planar pattern in the map's flat coordinates, in the same length
    unit as ``x, y, z``.
    """
    return table_csv(path_columns(path.points, path.normals, path.uv, path.theta, "theta"))


def path_ply(path: MappedPath) -> str:
    """ASCII PLY text: vertices with normals, and the edges joining consecutive samples."""
    comment = (f"meshmap path: {path.pattern.name} on the {path.surface.describe()['type']}"
               f" ({path.surface.map_name} map)")
    return polyline_ply(path.points, path.normals, comment)


def path_report(path: MappedPath) -> dict:
    """The JSON report of a mapped path (see the README for the fields)."""
    surface = path.surface.describe()
    return {
        "surface": {k: surface[k] for k in ("type", "params", "rotation", "center")},
        "chart_center": surface["chart_center"],
        "map": path.surface.map_name,
        "map_kind": path.surface.map_kind,
        "pattern": path.pattern.describe(),
        "theta": [float(path.theta[0]), float(path.theta[-1])],
        "K": path.K.tolist(),
        "distortion": path.distortion.as_dict(),
        "length_3d": path.length_3d,
        "length_2d": path.length_2d,
        "samples": int(len(path.theta)),
    }


class AtomicOutputs:
    """Collect output files and write them all or none.

    Examples
    --------
    >>> with AtomicOutputs() as out:            # doctest: +SKIP
    ...     out.add("path.csv", text)
    ...     out.add("path.ply", other)          # both appear only if both succeed
    """

    def __init__(self) -> None:
        self._pending: list[tuple[Path, str | bytes]] = []
        self.written: list[str] = []

    def add(self, target: str | os.PathLike, text: str | bytes) -> None:
        """Queue ``text`` for ``target``; the directory must exist.

        ``str`` is written as UTF-8 with ``\\n`` line ends, ``bytes`` (e.g. a PNG) verbatim.
        """
        target = Path(target)
        parent = target.parent if str(target.parent) else Path(".")
        if not parent.is_dir():
            raise InputError(f"cannot write {target}: directory {parent} does not exist")
        if target.is_dir():
            raise InputError(f"cannot write {target}: it is a directory")
        self._pending.append((target, text))

    def commit(self) -> list[str]:
        """Write every queued file to a temporary name, then rename all into place."""
        temps: list[tuple[str, Path]] = []
        try:
            for target, text in self._pending:
                fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent or ".")
                temps.append((tmp, target))
                if isinstance(text, bytes):
                    with os.fdopen(fd, "wb") as fh:
                        fh.write(text)
                else:
                    with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
                        fh.write(text)
            for tmp, target in temps:
                os.replace(tmp, target)
        except OSError as err:
            for tmp, _ in temps:
                if os.path.exists(tmp):
                    os.unlink(tmp)
            raise InputError(f"cannot write output: {err}") from err
        self.written = [str(t) for t, _ in self._pending]
        self._pending = []
        return self.written

    def __enter__(self) -> AtomicOutputs:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self._pending = []


def dumps(report: dict) -> str:
    """JSON text of a report (finite floats only; inf/nan become null)."""

    def clean(x):
        if isinstance(x, float) and not np.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        return x

    return json.dumps(clean(report), indent=2) + "\n"

"""Writers of toolpaths: one module per format, one registry.

Every format is a module of this package with a ``render(toolpath) -> str | bytes`` function
(``render(toolpath, options)`` for a format with settings of its own: a printer's, a
machine's), and one :class:`Writer` entry in :data:`WRITERS`; the command line offers ``--NAME FILE`` and
``-o FILE.SUFFIX`` for each entry (``--NAME FILE`` alone for an ``option_only`` entry, whose
file's ending chooses among its formats). A new format is one module and one line here.

:func:`write_toolpath` renders the requested formats and writes them all or none
(:class:`~meshmap.export.atomic.AtomicOutputs`). Importing this package is cheap: a format's
module loads when it first renders.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from meshmap.toolpath import Toolpath

__all__ = ["WRITERS", "Writer", "write_toolpath", "writer_for"]


@dataclass(frozen=True)
class Writer:
    """One output format for toolpaths.

    Attributes
    ----------
    name : str
        The format's name, also the command-line option (``--csv FILE``; an underscore is a
        dash there: ``ply_surface`` is ``--ply-surface``).
    suffixes : tuple of str
        File name endings that select it for ``-o FILE`` (lower case, with the dot).
    help : str
        What the file holds, for ``--help``.
    module : str
        The module whose ``render(toolpath)`` makes the file's content.
    option_only : bool
        Offered as ``--NAME FILE`` only, never chosen by ``-o`` (its endings may be another
        format's: poses are ``.csv`` too). ``FILE`` may end in anything; when the entry has
        several ``suffixes``, the one ``FILE`` ends in (else the first) is passed to
        ``render(toolpath, options, suffix=...)``: the format within the entry.
    """

    name: str
    suffixes: tuple[str, ...]
    help: str
    module: str
    option_only: bool = False

    @property
    def dest(self) -> str:
        """The attribute of parsed arguments that holds ``--NAME``'s file."""
        return self.name.replace("-", "_")

    def suffix_for(self, path: str | os.PathLike[str]) -> str:
        """The entry's suffix that ``path`` ends in (case-insensitive), else its first."""
        name = os.fspath(path).lower()
        return next((s for s in self.suffixes if name.endswith(s)), self.suffixes[0])

    def render(self, toolpath: Toolpath, options: object = None,
               path: str | os.PathLike[str] | None = None) -> str | bytes:
        """The file's content for ``toolpath`` (text is written as UTF-8); ``options`` are the
        format's settings, passed on when given; ``path`` chooses the format within an
        ``option_only`` entry of several suffixes."""
        module = importlib.import_module(self.module)
        args = () if options is None else (options,)
        if self.option_only and len(self.suffixes) > 1:
            suffix = self.suffixes[0] if path is None else self.suffix_for(path)
            return module.render(toolpath, *args, suffix=suffix)
        return module.render(toolpath, *args)


#: Every format, in the order ``--help`` lists them.
WRITERS: dict[str, Writer] = {w.name: w for w in (
    Writer("csv", (".csv",), "x,y,z,nx,ny,nz,u,v and the path parameter, one row per sample",
           "meshmap.export.csv"),
    Writer("ply", (".ply",), "the path as PLY: vertices with normals, edges between them",
           "meshmap.export.ply"),
    Writer("json", (".json",), "the report: surface, chart, pattern or points, distortion",
           "meshmap.export.json"),
    Writer("png", (".png",), "a picture: the path on the surface with its way points and"
           " collisions in 3D, the planar pattern after K, x, y, z against the parameter with"
           " the bounds", "meshmap.export.png"),
    Writer("glb", (".glb",), "a 3D scene (glTF binary): the surface under the path, the path"
           " as a tube, the way points as spheres", "meshmap.export.glb"),
    Writer("ply_surface", (".surface.ply",), "the surface under the path as a PLY triangle"
           " mesh: per-vertex normals and flat coordinates u, v", "meshmap.export.ply_surface"),
    Writer("gcode", (".gcode", ".gco"), "G-code for a 3-axis printer (see the G-code options)",
           "meshmap.export.gcode"),
    Writer("poses", (".csv", ".json"), "tool poses x,y,z,qx,qy,qz,qw, one row per sample"
           " (CSV; JSON when FILE ends in .json)", "meshmap.export.poses", option_only=True),
    Writer("gcode-5axis", (".nc",), "5-axis G-code, the tool along the surface normal"
           " (see --kinematics)", "meshmap.export.gcode_5axis", option_only=True),
)}


def writer_for(path: str | os.PathLike[str]) -> Writer:
    """The writer whose suffix ends ``path`` (case-insensitive; the longest that does:
    ``.surface.ply`` before ``.ply``), or :class:`ParameterError`."""
    from meshmap.errors import ParameterError

    name = os.fspath(path).lower()
    ends = [(len(s), w) for w in WRITERS.values() if not w.option_only for s in w.suffixes
            if name.endswith(s)]
    if ends:
        return max(ends, key=lambda e: e[0])[1]
    known = ", ".join(s for w in WRITERS.values() if not w.option_only for s in w.suffixes)
    raise ParameterError(f"-o {os.fspath(path)}: unknown format (use {known})")


def write_toolpath(toolpath: Toolpath, targets: Iterable[tuple[Writer, str | os.PathLike[str]]],
                   inputs: Iterable[str | os.PathLike[str]] = (),
                   options: Mapping[str, object] | None = None) -> list[str]:
    """Render each ``(writer, path)`` target and write them all or none.

    Parameters
    ----------
    toolpath : Toolpath
        The path to write.
    targets : iterable of (Writer, path)
        The files to write; each path at most once.
    inputs : iterable of path
        Files the job read: none of them may be overwritten.
    options : mapping, optional
        Settings of a format by its name (``{"gcode": settings}``), passed to its ``render``.

    Returns
    -------
    list of str
        The paths written, in order.
    """
    from meshmap.export.atomic import AtomicOutputs

    out = AtomicOutputs(inputs=inputs)
    for writer, path in targets:
        out.add(path, writer.render(toolpath, (options or {}).get(writer.name), path))
    return out.commit()

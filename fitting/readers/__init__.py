"""Reading scanned point clouds and meshes for ``meshmap fit``.

:func:`load_points` reads the points of one scan file into an ``(N, 3)`` float64 array, choosing
the reader by the file's extension (any case) and checking that the content matches it;
:func:`point_count` reads just the count from the header of the formats that have one.

==========================  ===================================================================
extension                   read as
==========================  ===================================================================
``.ply``                    PLY, ASCII or binary (either byte order): the ``x, y, z`` of the
                            ``vertex`` element (any numeric type, other properties ignored);
                            read here with NumPy, binary files in chunks straight into the
                            output, their ``face`` lists walked here too
``.pcd``                    PCD (PCL): ``ascii`` and ``binary`` read here with NumPy,
                            ``binary_compressed`` with Open3D
``.xyz``, ``.pts``, ``.txt``  text rows whose first three cells are ``x y z`` (extra columns such
``.csv``                    as intensity, colour or normals are ignored), separated by commas or
                            whitespace; as with :func:`meshmap.tables.read_points` the first row
                            may be a header naming ``x``, ``y`` and ``z`` (any order and case); a
                            ``.pts`` first line holding one integer (the point count) is skipped
``.stl``, ``.obj``, ``.off``  meshes: their vertices (the STL's repeated corners merged); STL
                            and OFF read with trimesh (the OFF counts checked here first), OBJ
                            here (every ``v`` line, used by a face or not)
==========================  ===================================================================

**Meshes.** A file with faces (STL, OBJ, OFF, or a PLY with a non-empty ``face`` element) whose
vertex count is below ``min_points`` gives its vertices *followed by* ``min_points`` points
sampled on its surface, area-weighted (:func:`trimesh.sample.sample_surface` with ``seed``), so
a coarse CAD mesh still covers its surface densely enough to fit. Meshes with at least
``min_points`` vertices, and all point clouds, give just their vertices, in file order.

**Text.** The text formats, and the vertex rows of ASCII PLY and PCD files, are read by
:func:`meshmap.tables.load_table`, the reader of way points and patterns too: the same cells,
header, comments, messages, and NumPy's C parser for files of millions of rows.

Every problem is an :class:`~meshmap.errors.InputError` with a one-line message naming the
file: missing, a directory, unreadable, empty, truncated (fewer bytes or lines than the header
promises), mislabelled (a CSV named ``.ply``, binary data named ``.xyz``), a header without
``x``, ``y`` and ``z``, a cell that is not a number (with its line), no points. Rows with a NaN
or infinite coordinate are dropped with one :class:`UserWarning` that counts them.

**Headers are not trusted.** Every count a header gives (PLY elements, PCD ``POINTS``,
``WIDTH`` and ``HEIGHT``, the sizes of a ``binary_compressed`` block, OFF counts) is checked
against the file before any memory is set aside for it: a binary record takes its size, a text
one at least 2 bytes a value (``"0 0 0\\n"``), LZF data expands at most 88 times. A count the
file cannot hold is refused with what it would take, on disk and in memory; a file holding more
than its header describes (bytes after the last binary element, non-blank lines after the last
text record) is refused too, as its header's counts are wrong. A PCD header's fields are checked
for presence, type and range (``WIDTH -2`` names ``WIDTH``), and a ``binary_compressed`` file
for what Open3D, which decompresses it, would misread or crash on.
"""

from __future__ import annotations

import operator
import os

from meshmap.errors import ParameterError
from meshmap.fitting.readers._common import (
    _TEXT_EXTENSIONS,
    _WHAT,
    SUPPORTED_EXTENSIONS,
    Array,
    Progress,
    _check_file,
    _extension,
    _label,
    _Where,
)
from meshmap.fitting.readers.meshes import _mesh_points, _obj_points, _off_mesh, _stl_mesh
from meshmap.fitting.readers.pcd import _pcd_header, _pcd_points
from meshmap.fitting.readers.ply import _ply_header, _ply_points
from meshmap.tables import _existing_file, drop_nonfinite, load_table

__all__ = ["SUPPORTED_EXTENSIONS", "load_points", "point_count"]


# --------------------------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------------------------


def load_points(
    path: str | os.PathLike[str],
    *,
    min_points: int = 5000,
    seed: int = 0,
    progress: Progress | None = None,
) -> Array:
    """Read the 3D points of a scan (point cloud or mesh file).

    The format comes from the extension (case-insensitive; see :data:`SUPPORTED_EXTENSIONS`
    and the module documentation) and the content is checked against it.

    * ``.ply``: the ``x, y, z`` properties of the ``vertex`` element, ASCII or binary (little
      or big endian), any numeric type, other properties (normals, colours, ...) ignored.
    * ``.pcd``: the ``x y z`` fields (``ascii``, ``binary`` or ``binary_compressed``).
    * ``.xyz``, ``.pts``, ``.txt``, ``.csv``: text rows, cells separated by commas or
      whitespace, ``#`` comments and blank lines skipped; the first three cells of a row are
      ``x y z`` and further cells are ignored, unless the first row is a header naming the
      columns ``x``, ``y`` and ``z`` (any order or case; a leading ``//`` is allowed). A
      ``.pts`` file may start with a line holding only the point count.
    * ``.stl``, ``.obj``, ``.off``: the mesh's vertices (an STL's repeated triangle corners
      merged into one vertex each, in order of first appearance).

    **Mesh rule.** When the file has faces (STL, OBJ, OFF, a PLY with a non-empty ``face``
    element) and fewer than ``min_points`` vertices, the result is the vertices followed by
    ``min_points`` points sampled uniformly by area on the surface (seeded by ``seed``, so the
    result is reproducible). Otherwise the result is the vertices (points) in file order.

    Parameters
    ----------
    path : str or path-like
        The scan file.
    min_points : int, default 5000
        Meshes with fewer vertices than this get ``min_points`` surface samples added; 0 never
        samples.
    seed : int, default 0
        Seed of the surface sampling.
    progress : callable, optional
        ``progress(done, total)``, called as the rows of a large binary PLY or PCD file (over
        :data:`CHUNK_ROWS` points) are converted, e.g. to draw a progress bar. Not called for
        small files or the other formats.

    Returns
    -------
    points : (N, 3) float64, C-contiguous
        The finite points, ``N >= 1``.

    Raises
    ------
    InputError
        With a one-line message naming the file: unknown extension, missing file, a
        directory, unreadable, empty, truncated, data beyond what the header describes, a
        header count the file cannot hold (what it would take is said), a malformed header
        field, content that is not of the format the extension names, a header without ``x``,
        ``y`` and ``z``, a cell that is not a number, or no points left after dropping
        non-finite rows.
    ParameterError
        When ``min_points`` is negative.

    Warns
    -----
    UserWarning
        When points with NaN or infinite coordinates were dropped (one warning with the count
        dropped and the count left).

    Notes
    -----
    A binary PLY or PCD file is converted in chunks of :data:`CHUNK_ROWS` records into the
    preallocated result, so the memory used stays close to the size of the result (24 bytes a
    point) even for clouds of tens of millions of points. A PLY whose ``vertex`` element has
    list properties is read with trimesh instead (slower, more memory).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "scan.xyz"
    >>> _ = f.write_text("1 0 1 0.5\\n0.5 0.5 0.7071 0.2\\n")
    >>> load_points(f).tolist()
    [[1.0, 0.0, 1.0], [0.5, 0.5, 0.7071]]
    """
    min_points = operator.index(min_points)
    if min_points < 0:
        raise ParameterError(f"min_points must be 0 or more, got {min_points}")
    label = _label(path)
    _check_file(path, label)
    ext = _extension(path, label)
    if ext == ".ply":
        points, where = _ply_points(path, label, min_points, seed, progress)
    elif ext == ".pcd":
        points, where = _pcd_points(path, label, progress)
    elif ext in _TEXT_EXTENSIONS:
        points, where = _text_points(path, ext)
    elif ext == ".stl":
        points, where = _mesh_points(*_stl_mesh(path, label), min_points, seed)
    elif ext == ".obj":
        points, where = _obj_points(path, label, min_points, seed)
    else:  # .off
        points, where = _mesh_points(*_off_mesh(path, label), min_points, seed)
    return drop_nonfinite(points, label, where, noun="point", stacklevel=2)


def point_count(path: str | os.PathLike[str]) -> int | None:
    """The number of points a scan file's header declares, without reading the points.

    Parameters
    ----------
    path : str or path-like
        The scan file.

    Returns
    -------
    count : int or None
        The ``vertex`` element count of a PLY file or the ``POINTS`` of a PCD file; ``None``
        for the formats without such a header (text, STL, OBJ, OFF). :func:`load_points` may
        return fewer points (non-finite ones dropped) or more (a small mesh's surface samples).

    Raises
    ------
    InputError
        For the same file problems as :func:`load_points` that show in the header: unknown
        extension, missing file, a directory, empty, not a PLY/PCD file, a malformed header.
    """
    label = _label(path)
    if os.path.isdir(path):
        _existing_file(path, label)  # the message for a directory
    ext = _extension(path, label)
    if ext not in (".ply", ".pcd"):
        return None
    _check_file(path, label)
    if ext == ".ply":
        header = _ply_header(path, label)
        return header.vertex(label).count
    return _pcd_header(path, label).points


# --------------------------------------------------------------------------------------------
# text: .xyz .pts .txt .csv
# --------------------------------------------------------------------------------------------


def _text_points(path: str | os.PathLike[str], ext: str) -> tuple[Array, _Where]:
    """Rows of numbers whose first three cells (or the header's x, y, z columns) are read."""
    table = load_table(
        path, ("x", "y", "z"), what=_WHAT, extra_columns=True, count_line=ext == ".pts",
        min_rows=1,
    )  # fmt: skip
    return table.values, table.where

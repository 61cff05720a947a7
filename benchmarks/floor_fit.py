"""The bare numpy floor for fitting a binary PLY: read it, one algebraic least-squares quadric.

This is the least any fitter must do with a binary little-endian PLY file, written as plainly
as numpy allows, so ``benchmarks/bench_fit.py`` can time ``meshmap fit`` against it:

1. parse the PLY header (the ``vertex`` element's properties and count, and the header's
   length in bytes);
2. ``np.fromfile`` the vertices with a structured dtype at that offset;
3. convert ``x, y, z`` to a float64 ``(N, 3)`` array (column-major);
4. build the ``(N, 10)`` design matrix (column-major) of the monomials of eq. (1),
   ``[x^2, y^2, z^2, 2xy, 2xz, 2yz, 2x, 2y, 2z, 1]``;
5. take the eigenvector of the smallest eigenvalue of ``D^T D`` (plain algebraic least
   squares: no normalisation, no robustness, no pose, no type) and print its 10 coefficients
   ``A..J``.

    python benchmarks/floor_fit.py cloud.ply [--json]

Only binary little-endian files whose vertex element comes first (as most scanners write
them) are read; anything else is an error, not a fallback.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


def read_header(path: str) -> tuple[int, np.dtype, int]:
    """``(vertex count, structured vertex dtype, header length in bytes)``."""
    with open(path, "rb") as fh:
        if fh.readline().strip() != b"ply":
            raise SystemExit(f"{path}: not a PLY file")
        count, fields, element = None, [], None
        while True:
            line = fh.readline()
            if not line:
                raise SystemExit(f"{path}: no end_header")
            words = line.decode("ascii", "replace").split()
            if not words or words[0] in ("comment", "obj_info"):
                continue
            if words[0] == "format" and words[1] != "binary_little_endian":
                raise SystemExit(f"{path}: format {words[1]} (only binary_little_endian here)")
            elif words[0] == "element":
                element = words[1]
                if element == "vertex":
                    count = int(words[2])
                elif count is None:
                    raise SystemExit(f"{path}: the vertex element must come first")
            elif words[0] == "property" and element == "vertex":
                if words[1] == "list":
                    raise SystemExit(f"{path}: list properties on vertices are not supported")
                fields.append((words[2], "<" + _TYPES[words[1]]))
            elif words[0] == "end_header":
                return count, np.dtype(fields), fh.tell()


def floor_fit(path: str) -> np.ndarray:
    """The 10 coefficients ``A..J`` of eq. (1), scaled so that the largest is +-1."""
    count, dtype, offset = read_header(path)
    v = np.fromfile(path, dtype=dtype, count=count, offset=offset)
    # Column-major arrays: every column below is written contiguously (row-major (N, 10)
    # writes with a stride of 80 bytes take twice as long, which would flatter any fitter).
    p = np.empty((count, 3), order="F")
    p[:, 0], p[:, 1], p[:, 2] = v["x"], v["y"], v["z"]
    del v
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    D = np.empty((count, 10), order="F")
    for j, (u, w, k) in enumerate([(x, x, 1), (y, y, 1), (z, z, 1),
                                   (x, y, 2), (x, z, 2), (y, z, 2)]):
        np.multiply(u, w, out=D[:, j])
        if k != 1:
            D[:, j] *= k
    np.multiply(x, 2, out=D[:, 6])
    np.multiply(y, 2, out=D[:, 7])
    np.multiply(z, 2, out=D[:, 8])
    D[:, 9] = 1.0
    w, vecs = np.linalg.eigh(D.T @ D)
    a = vecs[:, 0]  # eigh sorts the eigenvalues ascending: the smallest one's eigenvector
    return a / a[np.argmax(np.abs(a))]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("ply", help="binary little-endian PLY file with vertex x, y, z")
    ap.add_argument("--json", action="store_true", help="print the coefficients as JSON")
    args = ap.parse_args(argv)
    a = floor_fit(args.ply)
    if args.json:
        print(json.dumps({"coefficients": a.tolist()}))
    else:
        print(" ".join(f"{name}={val:+.9g}" for name, val in zip("ABCDEFGHIJ", a)))
    return 0


if __name__ == "__main__":
    sys.exit(main())

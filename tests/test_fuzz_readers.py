"""Fuzzing every reader of user files: an :class:`InputError` or a finite ``(N, 3)`` array.

Every scan format :func:`meshmap.fitting.load_points` reads (chosen by the extension), and the
surface JSON files of :func:`meshmap.surface_io.load_surface`, get two kinds of input:

* **structured**: a valid file of the format (headers, counts, records, faces) written by the
  strategies below, then mutated: a header field or count replaced (huge, negative, zero, not
  a number, empty), a header line dropped or repeated, the data truncated, extra bytes or
  lines added, values replaced by NaN, infinities, huge numbers or words, bytes flipped;
  surface documents with fields of the wrong type, non-finite numbers and deep nesting;
* **random**: arbitrary bytes and text under each extension.

Each example must end in a one-line :class:`~meshmap.errors.MeshmapError` naming the file, or
(scans) a C-contiguous finite float64 ``(N, 3)`` array with ``N >= 1``, or (surface files) a
surface. Anything else fails: another exception, a non-finite or misshapen result, a crash of
the interpreter, an example running longer than :data:`EXAMPLE_SECONDS`, or a memory blow-up.
The examples run in a worker process whose address space is limited to
:data:`MEMORY_HEADROOM` beyond what its imports take (``RLIMIT_AS``), so an allocation that a
corrupt header drives raises :class:`MemoryError` (a failure) instead of exhausting the
machine, and a crash inside a compiled library (Open3D, NumPy) is reported with its input.

The default run is short and deterministic (``derandomize=True``, a fixed number of examples
a test). A long run with random examples:

    MESHMAP_FUZZ_SECONDS=600 nice pytest -q -p no:xdist tests/test_fuzz_readers.py

spends that many seconds in all (shared equally by the tests), each test running rounds of
fresh random examples until its share is used; ``MESHMAP_FUZZ_EXAMPLES`` sets the examples of
a round (default 100 in a long run, :data:`DEFAULT_EXAMPLES` in the default one).
"""

from __future__ import annotations

import json
import os
import select
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

#: Seconds of a long run in all (0: the default, short, deterministic run).
LONG_SECONDS = float(os.environ.get("MESHMAP_FUZZ_SECONDS", "0") or 0)
#: Examples a test runs in the default run.
DEFAULT_EXAMPLES = 60
EXAMPLES = int(os.environ.get("MESHMAP_FUZZ_EXAMPLES", "0") or 0) or (
    100 if LONG_SECONDS else DEFAULT_EXAMPLES
)
#: Longest an example may take (the inputs are at most a few kilobytes).
EXAMPLE_SECONDS = 30.0
#: Address space the worker may use beyond what it holds after its imports.
MEMORY_HEADROOM = 1536 << 20

SCAN_EXTENSIONS = (".ply", ".pcd", ".xyz", ".pts", ".txt", ".csv", ".stl", ".obj", ".off")


# --------------------------------------------------------------------------------------------
# the worker: reads the files in a process of its own, under a memory limit
# --------------------------------------------------------------------------------------------


def _serve(fd: int) -> None:  # pragma: no cover - runs in the worker process
    """Read requests (JSON lines) on stdin, answer each with one JSON line on ``fd``."""
    import resource
    import traceback
    import warnings

    from meshmap._open3d import open3d
    from meshmap.errors import MeshmapError
    from meshmap.fitting import load_points
    from meshmap.surface_io import load_surface

    open3d()  # imported before the limit is set, as a reader would have it
    import trimesh  # noqa: F401

    with open("/proc/self/status") as f:
        vm = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmSize"))
    limit = vm + MEMORY_HEADROOM
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    answers = os.fdopen(fd, "w")
    answers.write(json.dumps({"ready": True}) + "\n")
    answers.flush()
    for line in sys.stdin:
        req = json.loads(line)
        out: dict[str, Any]
        caught: list[warnings.WarningMessage] = []
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                if req["kind"] == "surface":
                    surface = load_surface(req["path"])
                    out = {"status": "ok", "type": type(surface).__name__}
                else:
                    pts = load_points(req["path"], min_points=req["min_points"])
                    out = {
                        "status": "ok",
                        "type": type(pts).__name__,
                        "dtype": str(getattr(pts, "dtype", None)),
                        "shape": list(getattr(pts, "shape", ())),
                        "finite": bool(np.isfinite(pts).all()),
                        "contiguous": bool(pts.flags.c_contiguous),
                    }
        except MeshmapError as err:
            out = {"status": "error", "type": type(err).__name__, "message": str(err)}
        except BaseException as err:  # noqa: BLE001 - every other ending is a finding
            out = {"status": "crash", "type": type(err).__name__,
                   "message": str(err)[:500], "traceback": traceback.format_exc()[-3000:]}
        out["warnings"] = [
            f"{w.category.__name__}: {w.message}" for w in caught
            if not (w.category is UserWarning and "dropped" in str(w.message))
        ]
        answers.write(json.dumps(out) + "\n")
        answers.flush()


class Worker:
    """The worker process: started on first use, started again after a crash or a hang."""

    def __init__(self) -> None:
        self.proc: subprocess.Popen | None = None
        self.log = tempfile.NamedTemporaryFile(prefix="meshmap-fuzz-", suffix=".log")  # noqa: SIM115

    def start(self) -> None:
        read_fd, write_fd = os.pipe()
        env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
                   MKL_NUM_THREADS="1", MALLOC_ARENA_MAX="2")  # fmt: skip
        self.proc = subprocess.Popen(
            [sys.executable, os.path.abspath(__file__), "--serve", str(write_fd)],
            stdin=subprocess.PIPE, stdout=self.log, stderr=self.log, text=True,
            pass_fds=(write_fd,), env=env,
        )  # fmt: skip
        os.close(write_fd)
        self.answers = os.fdopen(read_fd, "r")
        assert json.loads(self._line(120.0)) == {"ready": True}, self.tail()

    def _line(self, timeout: float) -> str:
        ready, _, _ = select.select([self.answers], [], [], timeout)
        if not ready:
            raise TimeoutError
        line = self.answers.readline()
        if not line:
            raise EOFError
        return line

    def tail(self) -> str:
        self.log.flush()
        with open(self.log.name, "rb") as f:
            return f.read()[-2000:].decode(errors="replace")

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
            self.answers.close()
            self.proc = None

    def read(self, path: Path, kind: str, min_points: int = 0) -> dict[str, Any]:
        """The worker's answer for one file; a crash or hang is an answer too."""
        if self.proc is None or self.proc.poll() is not None:
            self.stop()
            self.start()
        assert self.proc is not None and self.proc.stdin is not None
        before = os.path.getsize(self.log.name)
        req = {"path": str(path), "kind": kind, "min_points": min_points}
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        try:
            answer = json.loads(self._line(EXAMPLE_SECONDS))
        except TimeoutError:
            self.stop()
            return {"status": "hang", "seconds": EXAMPLE_SECONDS}
        except EOFError:
            code = self.proc.wait()
            tail = self.tail()
            self.stop()
            return {"status": "died", "exit": code, "output": tail[-800:]}
        self.log.flush()
        if os.path.getsize(self.log.name) > before:  # something was printed
            with open(self.log.name, "rb") as f:
                f.seek(before)
                answer["printed"] = f.read(2000).decode(errors="replace")
        return answer


_WORKER: Worker | None = None


@pytest.fixture(scope="module")
def worker():
    global _WORKER
    _WORKER = Worker()
    yield _WORKER
    _WORKER.stop()
    _WORKER = None


def check(worker: Worker, directory: Path, name: str, data: bytes, *, kind: str = "scan",
          min_points: int = 0) -> None:
    """Write ``data`` as ``name`` and check how the reader ends on it."""
    path = directory / name
    path.write_bytes(data)
    answer = worker.read(path, kind, min_points)
    shown = data[:600]
    what = f"{name} ({len(data)} bytes, min_points {min_points}): {shown!r}"
    assert answer["status"] in ("ok", "error"), f"{what}\n{json.dumps(answer, indent=1)}"
    assert not answer.get("printed"), f"{what} printed {answer['printed']!r}"
    assert not answer["warnings"], f"{what} warned {answer['warnings']}"
    if answer["status"] == "error":
        msg = answer["message"]
        assert "\n" not in msg, f"{what}: message {msg!r}"
        # meshmap.surface_io names the file in most messages, not in all (the surface's
        # own checks, e.g. a cone's chart centre at its apex)
        assert kind == "surface" or str(path) in msg, f"{what}: message {msg!r}"
        return
    if kind == "scan":
        assert answer["type"] == "ndarray" and answer["dtype"] == "float64", what
        shape = answer["shape"]
        assert len(shape) == 2 and shape[1] == 3 and shape[0] >= 1, f"{what}: shape {shape}"
        assert answer["finite"] and answer["contiguous"], f"{what}: {answer}"


# --------------------------------------------------------------------------------------------
# strategies: numbers, words and mutations
# --------------------------------------------------------------------------------------------

#: Numbers a header count or a cell may be replaced by.
ODD_NUMBERS = ["0", "-1", "-2", "1", "2", "3", "7", "255", "256", "65536", "2147483647",
               "2147483648", "4294967295", "4294967296", "9223372036854775807",
               "9223372036854775808", "99999999999", "99999999999999999999",
               "1" + "0" * 40, "-99999999999999999999", "1.5", "1e3", "1e999", "-1e999", "nan",
               "NaN", "inf", "-inf", "+5", " 5", "0x10", "1_000", "", "x", "vertex", "\u0661",
               "\u00b2", "1,2", "--1", "1e", "."]  # fmt: skip


def _cells():
    """A cell of a text row: usually a number, sometimes something odd."""
    return st.one_of(
        st.floats(allow_nan=False, allow_infinity=False, width=32).map(repr),
        st.integers(-1000, 1000).map(str),
        st.sampled_from(ODD_NUMBERS),
    )


def _coords():
    return st.floats(allow_nan=True, allow_infinity=True, width=32) | st.floats(-1e3, 1e3)


@st.composite
def _mutated_lines(draw, lines: list[str], *, keep_first: bool = True) -> list[str]:
    """``lines`` with a few mutations: a word replaced, a line dropped, repeated, added."""
    lines = list(lines)
    for _ in range(draw(st.integers(0, 3))):
        if not lines:
            break
        start = 1 if keep_first and len(lines) > 1 else 0
        i = draw(st.integers(start, len(lines) - 1))
        op = draw(st.sampled_from(["word", "word", "word", "drop", "repeat", "insert", "empty"]))
        if op == "word":
            words = lines[i].split(" ")
            j = draw(st.integers(0, len(words) - 1))
            words[j] = draw(st.sampled_from(ODD_NUMBERS) | st.text(max_size=6))
            lines[i] = " ".join(words)
        elif op == "drop":
            del lines[i]
        elif op == "repeat":
            lines.insert(i, lines[i])
        elif op == "insert":
            lines.insert(i, draw(st.text(max_size=20)))
        else:
            lines[i] = lines[i].split(" ")[0]
    return lines


@st.composite
def _mutated_bytes(draw, data: bytes, protect: int = 0) -> bytes:
    """``data`` truncated, extended or with bytes flipped (after the first ``protect``)."""
    for _ in range(draw(st.integers(0, 2))):
        op = draw(st.sampled_from(["none", "truncate", "append", "flip", "insert", "delete"]))
        if op == "truncate" and len(data) > protect:
            data = data[: draw(st.integers(protect, len(data)))]
        elif op == "append":
            data += draw(st.binary(min_size=1, max_size=64) | st.sampled_from(
                [b"\n", b"\n\n", b" ", b"1 2 3\n", b"\x00" * 12, b"\x00"]))  # fmt: skip
        elif op in ("flip", "insert", "delete") and len(data) > protect:
            i = draw(st.integers(protect, len(data) - 1))
            byte = bytes([draw(st.integers(0, 255))])
            if op == "flip":
                data = data[:i] + byte + data[i + 1 :]
            elif op == "insert":
                data = data[:i] + byte + data[i:]
            else:
                data = data[:i] + data[i + 1 :]
    return data


MIN_POINTS = st.sampled_from([0, 0, 1, 10, 5000])


# --------------------------------------------------------------------------------------------
# PLY
# --------------------------------------------------------------------------------------------

_PLY_SCALARS = ["char", "uchar", "short", "ushort", "int", "uint", "float", "double",
                "int8", "uint8", "int16", "uint16", "int32", "uint32", "float32", "float64"]
_PLY_CODES = {"char": "i1", "uchar": "u1", "short": "i2", "ushort": "u2", "int": "i4",
              "uint": "u4", "float": "f4", "double": "f8"}  # fmt: skip
for _name, _code in list(_PLY_CODES.items()):
    _PLY_CODES[{"i1": "int8", "u1": "uint8", "i2": "int16", "u2": "uint16", "i4": "int32",
                "u4": "uint32", "f4": "float32", "f8": "float64"}[_code]] = _code


def _ply_value(draw, code: str) -> float | int:
    if code[0] == "f":
        return draw(_coords())
    info = np.iinfo(code)
    return draw(st.integers(int(info.min), int(info.max)) | st.integers(0, 5))


@st.composite
def ply_files(draw) -> bytes:
    """A PLY file (ascii or binary, cloud or mesh, extra elements), mutated."""
    fmt = draw(st.sampled_from(["ascii", "binary_little_endian", "binary_big_endian"]))
    order = {"ascii": "<", "binary_little_endian": "<", "binary_big_endian": ">"}[fmt]
    n = draw(st.integers(0, 12))
    vprops = [(c, draw(st.sampled_from(_PLY_SCALARS))) for c in "xyz"]
    for extra in draw(st.lists(st.sampled_from(["nx", "red", "intensity", "w"]), max_size=3,
                               unique=True)):  # fmt: skip
        vprops.insert(draw(st.integers(0, len(vprops))), (extra, draw(st.sampled_from(_PLY_SCALARS))))
    vertex_list = draw(st.booleans()) and draw(st.booleans())
    elements: list[tuple[str, int, list[tuple[str, str, str | None]]]] = []
    vertex = ("vertex", n, [(name, t, None) for name, t in vprops])
    if vertex_list:
        vertex[2].append(("normals", "float", "uchar"))
    before = draw(st.sampled_from([None, "camera", "camera_list"]))
    if before == "camera":
        elements.append(("camera", draw(st.integers(0, 2)), [("fx", "float", None)]))
    elif before == "camera_list":
        elements.append(("camera", draw(st.integers(0, 2)), [("k", "float", "uchar")]))
    elements.append(vertex)
    nfaces = draw(st.sampled_from([None, 0, 1, 2, 5]))
    if nfaces is not None:
        ct = draw(st.sampled_from(["uchar", "uint8", "int", "ushort", "uint"]))
        it = draw(st.sampled_from(["int", "uint", "int32", "short", "float"]))
        elements.append(("face", nfaces, [("vertex_indices", it, ct)]))
    header = ["ply", f"format {fmt} 1.0", "comment fuzz"]
    body_lines: list[str] = []
    body = b""
    for name, count, props in elements:
        header.append(f"element {name} {count}")
        for pname, t, ct in props:
            header.append(f"property list {ct} {t} {pname}" if ct else f"property {t} {pname}")
        for _ in range(count):
            cells: list[str] = []
            raw = b""
            for pname, t, ct in props:
                code = _PLY_CODES[t]
                if ct:
                    if name == "face":
                        k = draw(st.sampled_from([3, 3, 3, 4, 0, 1, 2]))
                        low = -1 if code[0] != "u" else 0
                        vals = [draw(st.integers(low, max(n, 1))) for _ in range(k)]
                    else:
                        k = draw(st.integers(0, 3))
                        vals = [_ply_value(draw, code) for _ in range(k)]
                    cells.append(str(k))
                    raw += np.array([k], order + _PLY_CODES[ct]).tobytes()
                else:
                    vals = [_ply_value(draw, code)]
                cells += [repr(float(v)) if code[0] == "f" else str(int(v)) for v in vals]
                raw += np.array(vals, dtype=order + code).tobytes() if vals else b""
            body_lines.append(" ".join(cells))
            body += raw
    header.append("end_header")
    header = draw(_mutated_lines(header))
    crlf = draw(st.booleans()) and draw(st.booleans())
    sep = "\r\n" if crlf else "\n"
    head = (sep.join(header) + sep).encode("utf-8", "surrogatepass")
    if fmt == "ascii":
        body_lines = draw(_mutated_lines(body_lines, keep_first=False))
        body = (sep.join(body_lines) + (sep if body_lines else "")).encode()
    return draw(_mutated_bytes(head + body, protect=draw(st.sampled_from([0, len(head)]))))


# --------------------------------------------------------------------------------------------
# PCD
# --------------------------------------------------------------------------------------------


def lzf_literals(data: bytes) -> bytes:
    """LZF of ``data`` made of literal runs only (what any LZF decoder reads)."""
    out = bytearray()
    for i in range(0, len(data), 32):
        chunk = data[i : i + 32]
        out.append(len(chunk) - 1)
        out += chunk
    return bytes(out)


@st.composite
def pcd_files(draw) -> bytes:
    """A PCD file (ascii, binary or binary_compressed), mutated."""
    mode = draw(st.sampled_from(["ascii", "binary", "binary_compressed"]))
    n = draw(st.integers(0, 10))
    fields = [["x", "F", 4, 1], ["y", "F", 4, 1], ["z", "F", 4, 1]]
    for extra in draw(st.lists(st.sampled_from(["rgb", "intensity", "_", "normal_x"]),
                               max_size=2, unique=True)):  # fmt: skip
        t = draw(st.sampled_from(["F", "U", "I"]))
        s = draw(st.sampled_from([4, 8] if t == "F" else [1, 2, 4, 8]))
        fields.insert(draw(st.integers(0, len(fields))), [extra, t, s, draw(st.integers(1, 3))])
    if draw(st.booleans()):  # normals as Open3D writes them
        fields += [[f"normal_{c}", "F", 4, 1] for c in "xyz"]
    if draw(st.booleans()):
        for f in fields[:3] if fields[0][0] == "x" else fields:
            if f[0] in "xyz" and draw(st.booleans()):
                f[2] = 8
    width, height = draw(st.sampled_from([(n, 1), (1, n)] + ([(2, n // 2)] if n % 2 == 0 else [])))
    header = [
        "# .PCD v0.7 - Point Cloud Data file format", "VERSION 0.7",
        "FIELDS " + " ".join(f[0] for f in fields), "SIZE " + " ".join(str(f[2]) for f in fields),
        "TYPE " + " ".join(f[1] for f in fields), "COUNT " + " ".join(str(f[3]) for f in fields),
        f"WIDTH {width}", f"HEIGHT {height}", "VIEWPOINT 0 0 0 1 0 0 0", f"POINTS {n}",
        f"DATA {mode}",
    ]  # fmt: skip
    header = draw(_mutated_lines(header))
    kinds = {"F": "f", "I": "i", "U": "u"}
    columns = []
    rows = [[] for _ in range(n)]
    for name, t, s, c in fields:
        code = f"<{kinds[t]}{s}"
        vals = [[_ply_value(draw, code[1:]) for _ in range(c)] for _ in range(n)]
        columns.append(np.array(vals, dtype=code).reshape(n, c))
        for r, v in zip(rows, vals):
            r += [repr(float(x)) if t == "F" else str(int(x)) for x in v]
    head = ("\n".join(header) + "\n").encode("utf-8", "surrogatepass")
    if mode == "ascii":
        lines = draw(_mutated_lines([" ".join(r) for r in rows], keep_first=False))
        body = ("\n".join(lines) + ("\n" if lines else "")).encode()
    elif mode == "binary":
        body = b"".join(b"".join(col[i].tobytes() for col in columns) for i in range(n))
    else:  # field by field, LZF-compressed, after the two sizes
        raw = b"".join(col.tobytes() for col in columns)
        packed = lzf_literals(raw)
        sizes = [len(packed), len(raw)]
        if draw(st.booleans()):
            sizes[draw(st.integers(0, 1))] = draw(st.sampled_from(
                [0, 1, 7, len(raw) + 1, max(len(raw) - 1, 0), 1 << 31, (1 << 32) - 1, 1 << 20]))  # fmt: skip
        body = struct.pack("<II", *sizes) + packed
    return draw(_mutated_bytes(head + body, protect=draw(st.sampled_from([0, len(head)]))))


# --------------------------------------------------------------------------------------------
# text tables, meshes
# --------------------------------------------------------------------------------------------


@st.composite
def text_files(draw) -> bytes:
    """Rows of cells (commas, whitespace, mixed), an optional header or count line, comments."""
    ncols = draw(st.integers(1, 6))
    sep = draw(st.sampled_from([" ", ",", ", ", "\t", ";", "  "]))
    rows = [sep.join(draw(st.lists(_cells(), min_size=ncols, max_size=ncols)))
            for _ in range(draw(st.integers(0, 8)))]  # fmt: skip
    first = draw(st.sampled_from([None, "x,y,z", "X Y Z", "//X,Y,Z,R", "a,b,c", "x,y,z,x",
                                  str(len(rows)), "# comment", ""]))  # fmt: skip
    lines = ([first] if first is not None else []) + rows
    if draw(st.booleans()):
        lines.insert(draw(st.integers(0, len(lines))), "# " + draw(st.text(max_size=10)))
    lines = draw(_mutated_lines(lines, keep_first=False))
    end = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    data = end.join(lines).encode("utf-8", "surrogatepass") + draw(st.sampled_from([b"", b"\n"]))
    if draw(st.booleans()) and draw(st.booleans()):
        data = draw(st.sampled_from([b"\xef\xbb\xbf", b"\xff\xfe", b"\x00"])) + data
    return draw(_mutated_bytes(data))


@st.composite
def obj_files(draw) -> bytes:
    nv = draw(st.integers(0, 8))
    lines = [f"v {' '.join(draw(st.lists(_cells(), min_size=3, max_size=4)))}" for _ in range(nv)]
    lines.insert(0, "# fuzz")
    for _ in range(draw(st.integers(0, 4))):
        idx = draw(st.lists(st.integers(-nv - 1, nv + 1) | st.sampled_from(ODD_NUMBERS[:20]),
                            min_size=0, max_size=5))  # fmt: skip
        tok = draw(st.sampled_from(["{}", "{}/1", "{}//1", "{}/1/1"]))
        lines.append("f " + " ".join(tok.format(i) for i in idx))
    lines += draw(st.lists(st.sampled_from(["vt 0 0", "vn 0 0 1", "o part", "g g1", "s off",
                                            "usemtl m", "f", "v", "v 1 2"]), max_size=3))
    lines = draw(_mutated_lines(lines, keep_first=False))
    return draw(_mutated_bytes(("\n".join(lines) + "\n").encode("utf-8", "surrogatepass")))


@st.composite
def off_files(draw) -> bytes:
    nv, nf = draw(st.integers(0, 8)), draw(st.integers(0, 4))
    magic = draw(st.sampled_from(["OFF", "COFF", "NOFF", "OFF BINARY", "off"]))
    counts = f"{nv} {nf} 0"
    lines = [magic + (" " + counts if draw(st.booleans()) else "")]
    if " " not in lines[0] or magic == "OFF BINARY":
        lines.append(counts)
    lines += [" ".join(draw(st.lists(_cells(), min_size=3, max_size=6))) for _ in range(nv)]
    for _ in range(nf):
        k = draw(st.sampled_from([3, 3, 4, 0, 1, 2, 5]))
        idx = [str(draw(st.integers(-1, max(nv, 1)))) for _ in range(k)]
        lines.append(" ".join([str(k)] + idx + draw(st.lists(st.sampled_from(["255", "0.5"]),
                                                            max_size=3))))  # fmt: skip
    if draw(st.booleans()):
        lines.insert(draw(st.integers(0, len(lines))), "# a comment")
    lines = draw(_mutated_lines(lines, keep_first=False))
    return draw(_mutated_bytes(("\n".join(lines) + "\n").encode("utf-8", "surrogatepass")))


@st.composite
def stl_files(draw) -> bytes:
    nt = draw(st.integers(0, 4))
    tris = [[[draw(_coords()) for _ in range(3)] for _ in range(4)] for _ in range(nt)]
    if draw(st.booleans()):  # binary
        count = draw(st.sampled_from([nt, nt, nt, nt + 1, max(nt - 1, 0), 0xFFFFFFFF]))
        body = b"".join(np.array(t, "<f4").tobytes() + b"\0\0" for t in tris)
        head = draw(st.sampled_from([b"\0" * 80, b"solid binary".ljust(80, b" ")]))
        return draw(_mutated_bytes(head + struct.pack("<I", count) + body))
    lines = ["solid fuzz"]
    for t in tris:
        lines += [f"facet normal {t[0][0]!r} {t[0][1]!r} {t[0][2]!r}", "outer loop"]
        lines += [f"vertex {a!r} {b!r} {c!r}" for a, b, c in t[1:]]
        lines += ["endloop", "endfacet"]
    lines.append("endsolid fuzz")
    lines = draw(_mutated_lines(lines))
    return draw(_mutated_bytes(("\n".join(lines) + "\n").encode("utf-8", "surrogatepass")))


# --------------------------------------------------------------------------------------------
# surface JSON
# --------------------------------------------------------------------------------------------

_JSON_LEAVES = st.one_of(
    st.none(), st.booleans(), st.integers(-(10**30), 10**30), st.sampled_from([0, 1, -1, 2]),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
    st.sampled_from(["sphere", "cylinder", "cone", "plane", "auto", "analytic", "R"]),
)  # fmt: skip
_JSON = st.recursive(_JSON_LEAVES, lambda kids: st.lists(kids, max_size=4)
                     | st.dictionaries(st.text(max_size=6), kids, max_size=4), max_leaves=12)

def _surfaces() -> list[dict[str, Any]]:
    """A document of each surface family, from the registry's examples and charts."""
    from meshmap.surfaces import SURFACES

    return [{"type": name, "params": dict(cls.EXAMPLES[0]), "map": chart}
            for name, cls in SURFACES.items() for chart in list(cls.CHARTS)[:2]]  # fmt: skip


@st.composite
def surface_files(draw) -> bytes:
    doc: dict[str, Any] = dict(draw(st.sampled_from(_surfaces())))
    doc.update(version=1, kind="analytic", rotation=np.eye(3).tolist(), center=[0, 0, 0])
    if draw(st.booleans()):
        doc["chart_origin"] = [0.0, 0.0, draw(st.floats(-50, 50))]
    for _ in range(draw(st.integers(0, 3))):
        key = draw(st.sampled_from(list(doc) + ["params.R", "params.x", "surface"]))
        value = draw(_JSON)
        if key.startswith("params.") and isinstance(doc.get("params"), dict):
            doc["params"] = dict(doc["params"], **{key[7:]: value})
        else:
            doc[key] = value
    if draw(st.booleans()) and draw(st.booleans()):
        doc = {"surface": doc, "rms": 0.1}
    text = json.dumps(doc, allow_nan=True)
    depth = draw(st.sampled_from([0, 0, 0, 50, 5000, 200000]))
    if depth:
        text = "[" * depth + text + "]" * depth if draw(st.booleans()) else (
            '{"surface": ' * depth + text + "}" * depth)
    data = text.encode("utf-8", "surrogatepass")
    return draw(_mutated_bytes(data))


# --------------------------------------------------------------------------------------------
# the tests
# --------------------------------------------------------------------------------------------

_TESTS = 9  # the fuzz tests below, sharing a long run's time


def _settings() -> settings:
    return settings(
        max_examples=EXAMPLES, derandomize=not LONG_SECONDS, deadline=None, database=None,
        suppress_health_check=list(HealthCheck), print_blob=True,
    )  # fmt: skip


def _run(test) -> None:
    """Run the hypothesis test once (default run), or in rounds for a long run's share."""
    stop = time.monotonic() + LONG_SECONDS / _TESTS
    while True:
        test()
        if time.monotonic() >= stop:
            return


@pytest.fixture
def folder():
    with tempfile.TemporaryDirectory(prefix="meshmap-fuzz-") as d:
        yield Path(d)


def test_fuzz_ply(worker, folder):
    @_settings()
    @given(data=ply_files(), min_points=MIN_POINTS)
    def one(data, min_points):
        check(worker, folder, "scan.ply", data, min_points=min_points)

    _run(one)


def test_fuzz_pcd(worker, folder):
    @_settings()
    @given(data=pcd_files())
    def one(data):
        check(worker, folder, "scan.pcd", data)

    _run(one)


def test_fuzz_text(worker, folder):
    @_settings()
    @given(data=text_files(), ext=st.sampled_from([".xyz", ".pts", ".txt", ".csv"]))
    def one(data, ext):
        check(worker, folder, "scan" + ext, data)

    _run(one)


def test_fuzz_obj(worker, folder):
    @_settings()
    @given(data=obj_files(), min_points=MIN_POINTS)
    def one(data, min_points):
        check(worker, folder, "mesh.obj", data, min_points=min_points)

    _run(one)


def test_fuzz_off(worker, folder):
    @_settings()
    @given(data=off_files(), min_points=MIN_POINTS)
    def one(data, min_points):
        check(worker, folder, "mesh.off", data, min_points=min_points)

    _run(one)


def test_fuzz_stl(worker, folder):
    @_settings()
    @given(data=stl_files(), min_points=MIN_POINTS)
    def one(data, min_points):
        check(worker, folder, "mesh.stl", data, min_points=min_points)

    _run(one)


def test_fuzz_surface_json(worker, folder):
    @_settings()
    @given(data=surface_files())
    def one(data):
        check(worker, folder, "surface.json", data, kind="surface")

    _run(one)


def test_fuzz_random_bytes(worker, folder):
    @_settings()
    @given(data=st.binary(max_size=300) | st.text(max_size=200).map(
        lambda t: t.encode("utf-8", "surrogatepass")),
        ext=st.sampled_from(SCAN_EXTENSIONS + (".json",)))  # fmt: skip
    def one(data, ext):
        check(worker, folder, "random" + ext, data, kind="surface" if ext == ".json" else "scan")

    _run(one)


def test_fuzz_headers_with_random_bodies(worker, folder):
    """A valid header of each format followed by random bytes."""
    heads = {
        ".ply": b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                b"property float y\nproperty float z\nelement face 1\n"
                b"property list uchar int vertex_indices\nend_header\n",
        ".pcd": b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\n"
                b"HEIGHT 1\nPOINTS 3\nDATA binary_compressed\n",
        ".stl": b"\0" * 80 + struct.pack("<I", 1),
        ".off": b"OFF\n3 1 0\n",
    }  # fmt: skip

    @_settings()
    @given(ext=st.sampled_from(sorted(heads)), body=st.binary(max_size=200),
           min_points=MIN_POINTS)  # fmt: skip
    def one(ext, body, min_points):
        check(worker, folder, "head" + ext, heads[ext] + body, min_points=min_points)

    _run(one)


def test_compressed_pcd_writer_is_what_open3d_reads(tmp_path):
    """The fuzzer's LZF literal runs are valid binary_compressed data."""
    from meshmap.fitting import load_points

    xyz = np.arange(12, dtype="<f4").reshape(4, 3)
    raw = xyz.T.tobytes()
    head = (b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 4\n"
            b"HEIGHT 1\nPOINTS 4\nDATA binary_compressed\n")  # fmt: skip
    packed = lzf_literals(raw)
    f = tmp_path / "c.pcd"
    f.write_bytes(head + struct.pack("<II", len(packed), len(raw)) + packed)
    np.testing.assert_array_equal(load_points(f), xyz)


if __name__ == "__main__":  # pragma: no cover - the worker process
    if sys.argv[1:2] == ["--serve"]:
        _serve(int(sys.argv[2]))

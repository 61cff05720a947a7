"""Write a job's output files all or none, never over an input, with the user's umask.

Every file is rendered in memory first; :class:`AtomicOutputs` writes each to a temporary
file beside its target and renames them into place only when all have been written, so a
refused, failed or interrupted job leaves no file behind (not even a temporary one). An
output path that is a symbolic link is written through: the file it points to is replaced,
the link stays.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from meshmap.errors import InputError

__all__ = ["AtomicOutputs", "file_mode"]


def file_mode() -> int:
    """The mode a plain ``open(path, "w")`` gives a new file: ``0o666`` less the umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and os.path.samefile(a, b))
    except OSError:
        return False


class AtomicOutputs:
    """Collect output files and write them all or none.

    Parameters
    ----------
    inputs : iterable of path
        Files the job read; an output naming one of them is refused.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> out = AtomicOutputs()
    >>> out.add(folder / "path.csv", "x,y,z\\n")
    >>> out.add(folder / "notes.txt", "both appear only if both succeed\\n")
    >>> [pathlib.Path(p).name for p in out.commit()]
    ['path.csv', 'notes.txt']
    """

    def __init__(self, inputs: Iterable[str | os.PathLike[str]] = ()) -> None:
        self._inputs = [Path(p) for p in inputs]
        self._pending: list[tuple[Path, Path, str | bytes]] = []
        self.written: list[str] = []

    def add(self, target: str | os.PathLike[str], content: str | bytes) -> None:
        """Queue ``content`` for ``target``; the directory must exist.

        ``str`` is written as UTF-8 with ``\\n`` line ends, ``bytes`` (a PNG) verbatim.

        Raises
        ------
        InputError
            The directory is missing, the target is a directory, is one of the job's
            inputs, or is already queued.
        """
        path, real = self._target(target, [named for named, _, _ in self._pending])
        self._pending.append((path, real, content))

    def check(self, targets: list[str | os.PathLike[str]]) -> None:
        """Refuse, before any work is done, what :meth:`add` would refuse of these targets."""
        seen: list[Path] = []
        for target in targets:
            seen.append(self._target(target, seen)[0])

    def _target(self, target: str | os.PathLike[str], others: list[Path]) -> tuple[Path, Path]:
        """The path named and the file written (through a symbolic link), or InputError."""
        path = Path(target)
        real = Path(os.path.realpath(path)) if path.is_symlink() else path
        parent = real.parent if str(real.parent) else Path(".")
        if not parent.is_dir():
            raise InputError(f"cannot write {path}: directory {parent} does not exist")
        if real.is_dir():
            raise InputError(f"cannot write {path}: it is a directory")
        for source in self._inputs:
            if _same_file(path, source):
                raise InputError(f"cannot write {path}: it is an input of this job;"
                                 " choose another output name")
        for named in others:
            if _same_file(path, named):
                raise InputError(f"{path} is named as an output twice; give each output its"
                                 " own file")
        return path, real

    def commit(self) -> list[str]:
        """Write every queued file to a temporary name, then rename all into place.

        On any failure or interruption (``KeyboardInterrupt`` included) the temporary files
        are removed and no target is touched.
        """
        mode = file_mode()
        temps: list[tuple[str, Path]] = []
        try:
            for _, target, content in self._pending:
                fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
                temps.append((tmp, target))
                with os.fdopen(fd, "wb") as fh:
                    fh.write(content if isinstance(content, bytes)
                             else content.encode("utf-8"))
                os.chmod(tmp, mode)  # mkstemp makes 0600; a plain open() would not
            for tmp, target in temps:
                os.replace(tmp, target)
        except BaseException as err:
            for tmp, _ in temps:
                if os.path.exists(tmp):
                    os.unlink(tmp)
            if isinstance(err, OSError):
                raise InputError(f"cannot write output: {err}") from err
            raise
        self.written = [str(named) for named, _, _ in self._pending]
        self._pending = []
        return self.written

    def __enter__(self) -> AtomicOutputs:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        """Commit when the block succeeds; drop everything queued when it raises."""
        if exc_type is None:
            self.commit()
        else:
            self._pending = []

"""Writing outputs safely: atomically, and never over an input file."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

from .exceptions import ModcalError


def write_atomic(path: str | os.PathLike, content: str | bytes) -> None:
    """Write ``content`` to ``path`` via a temporary file in the same folder and a rename.

    A reader sees the old file or the new one, never half of it; a failure leaves the old file.
    """
    write_all_atomic([(path, content)])


def write_all_atomic(outputs: Iterable[tuple[str | os.PathLike, str | bytes]]) -> None:
    """Write several files, ``outputs`` [(path, content)], all or none: each is written to a
    temporary file beside it first; only when all are written are they renamed into place."""
    staged: list[tuple[str, Path]] = []
    try:
        for path, content in outputs:
            staged.append((_stage(Path(path), content), Path(path)))
        while staged:
            tmp, path = staged[0]
            try:
                os.replace(tmp, path)
            except OSError as err:
                raise ModcalError(f"cannot write {str(path)!r}: {err.strerror or err}") from None
            staged.pop(0)
    finally:
        for tmp, _ in staged:
            if os.path.exists(tmp):
                os.unlink(tmp)


def _stage(path: Path, content: str | bytes) -> str:
    """``content`` in a new temporary file beside ``path``, flushed to disk, with the mode an
    ordinary write of ``path`` would give; returns the temporary file's path."""
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ModcalError(f"cannot write {str(path)!r}: folder {str(folder)!r} does not exist")
    data = content.encode("utf-8") if isinstance(content, str) else content
    if not isinstance(data, bytes):
        raise TypeError(f"content to write is a {type(content).__name__}; expected str or bytes")
    if path.is_dir():
        raise ModcalError(f"cannot write {str(path)!r}: it is a folder")
    mode = path.stat().st_mode & 0o777 if path.is_file() else 0o666 & ~_umask()
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as err:
        raise ModcalError(f"cannot write {str(path)!r}: {err.strerror or err}") from None
    try:
        os.fchmod(fd, mode)  # mkstemp makes 0600; give the file the mode an ordinary write would
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
    except BaseException as err:
        os.unlink(tmp)
        if isinstance(err, OSError):
            raise ModcalError(f"cannot write {str(path)!r}: {err.strerror or err}") from None
        raise
    return tmp


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def _identity(path: Path):
    """What makes two spellings the same file: device and inode for an existing file (hard and
    symbolic links included), else the absolute path with every link resolved."""
    try:
        stat = path.stat()
    except OSError:
        return path.resolve()
    return (stat.st_dev, stat.st_ino)


def check_outputs(outputs: Iterable[str | os.PathLike | None]) -> None:
    """Before any work: every output (paths, None for absent ones) can be written, and no two are
    the same file, however spelled (relative, absolute, through a link), so that a run never fails
    halfway with some outputs written and others not."""
    seen: dict[object, str] = {}
    for out in outputs:
        if out is None:
            continue
        path = Path(out)
        folder = path.parent if str(path.parent) else Path(".")
        if not folder.is_dir():
            raise ModcalError(f"cannot write {str(out)!r}: folder {str(folder)!r} does not exist")
        if path.is_dir():
            raise ModcalError(f"cannot write {str(out)!r}: it is a folder")
        if not os.access(folder, os.W_OK):
            raise ModcalError(f"cannot write {str(out)!r}: folder {str(folder)!r} is not writable")
        target = _identity(path)
        if target in seen:
            raise ModcalError(
                f"outputs {seen[target]!r} and {str(out)!r} are the "
                "same file; give each its own path"
            )
        seen[target] = str(out)


def refuse_overwriting_inputs(
    outputs: Sequence[str | os.PathLike | None], inputs: Iterable[str | os.PathLike | None]
) -> None:
    """Raise a ModcalError if any output is one of the input files however spelled (relative,
    absolute, through a symbolic or hard link), or cannot be written (see :func:`check_outputs`)."""
    check_outputs(outputs)
    existing = {_identity(Path(p)): str(p) for p in inputs if p is not None and Path(p).is_file()}
    for out in outputs:
        if out is None:
            continue
        if _identity(Path(out)) in existing:
            raise ModcalError(
                f"output {str(out)!r} is also an input file ({existing[_identity(Path(out))]!r}); "
                "choose another output path (inputs are never overwritten)"
            )

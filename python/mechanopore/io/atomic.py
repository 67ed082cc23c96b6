"""Atomic file writes: write a temporary file in the same folder, fsync it, then ``os.replace``.

An interrupt (Ctrl-C, kill -9, power loss) leaves either the old file or the new one, never a
half-written file, because ``os.replace`` is atomic on POSIX file systems.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def ordinary_mode(path: str | os.PathLike) -> None:
    """Give a file the mode an ordinary ``open()`` would (0666 less the umask): for files made
    by libraries that choose their own (gsd creates 0640, mkstemp 0600)."""
    os.chmod(path, 0o666 & ~_umask())


def _staged(path: Path, write: Callable[[BinaryIO], None]) -> str:
    """Writes a temporary file beside ``path`` with ``write``, fsynced, in the mode an ordinary
    ``open()`` gives; returns its name (removed again if writing fails)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp creates 0600; give the file the mode an ordinary open() would
        ordinary_mode(tmp)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return tmp


def _discard(staged: list[tuple[Path, str]]) -> None:
    """Removes the temporary files of ``staged`` that are still there."""
    for _, tmp in staged:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _commit(staged: list[tuple[Path, str]]) -> None:
    """Renames each staged temporary file onto its path, in order."""
    try:
        for path, tmp in staged:
            os.replace(tmp, path)
    except BaseException:
        _discard(staged)
        raise


def _atomic(path: Path, write: Callable[[BinaryIO], None]) -> Path:
    path = Path(path)
    _commit([(path, _staged(path, write))])
    return path


def atomic_write_group(files: list[tuple[str | os.PathLike, bytes]]) -> None:
    """Writes several files that belong together (a checkpoint and the tables as of it): every
    one is written and fsynced to its temporary file first, then they are renamed into place
    one after the other, in the order given. An interrupt while writing leaves all the old
    files; only one that falls between two of the renames, microseconds apart, leaves some new
    and some old (each still whole)."""
    staged: list[tuple[Path, str]] = []
    try:
        for path, data in files:
            p = Path(path)
            staged.append((p, _staged(p, lambda fh, d=data: fh.write(d))))
    except BaseException:
        _discard(staged)
        raise
    _commit(staged)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return _atomic(Path(path), lambda fh: fh.write(data))


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def _default(obj: Any) -> Any:
    try:
        import numpy as np

        if isinstance(obj, np.generic):
            return obj.item()
        if isinstance(obj, np.ndarray):
            return obj.tolist()
    except ImportError:  # pragma: no cover
        pass
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write ``data`` as indented JSON atomically (numpy scalars and arrays allowed)."""
    return atomic_write_text(path, json.dumps(data, indent=2, default=_default) + "\n")


def savez_bytes(**arrays: Any) -> bytes:
    """What ``numpy.savez`` would write, as bytes (for :func:`atomic_write_group`)."""
    import numpy as np

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def atomic_savez(path: str | os.PathLike, **arrays: Any) -> Path:
    """``numpy.savez`` to ``path`` atomically (``path`` keeps its name; no ``.npz`` is added)."""
    return atomic_write_bytes(path, savez_bytes(**arrays))

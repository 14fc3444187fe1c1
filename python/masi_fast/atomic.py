"""Atomic file writes (masi_fast and masi_model): a reader never sees a half-written output, and
a crash leaves the old one."""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any


def atomic_write(path: str | Path, write: Callable[[Any], None], *, binary: bool = False) -> Path:
    """Call ``write(fileobj)`` on a temporary file beside ``path``, then rename it into place.

    Overwriting keeps what the user made: the file's permissions, and a symbolic link (the
    file it points to is replaced, the link stays). Errors name ``path``, not the temporary.
    """
    return atomic_writes([(path, write, binary)])[0]


def atomic_writes(items: list[tuple[str | Path, Callable[[Any], None], bool]]) -> list[Path]:
    """Several outputs that belong together (e.g. a table and its chains), each ``(path,
    write, binary)`` as :func:`atomic_write`: every one is written to its temporary file
    first, and only when all are complete are they renamed into place, so an interruption
    leaves either all the old files or all the new ones (bar the instant of the renames)."""
    for path, _, _ in items:
        # a rename that would fail (a folder in the way) found before any is made: a failed
        # second rename left the first output replaced and its partner the old one
        if _real(Path(path)).is_dir():
            raise IsADirectoryError(21, f"cannot write {path}: Is a directory")
    staged: list[tuple[str, Path]] = []
    try:
        for path, write, binary in items:
            staged.append((_stage(Path(path), write, binary), Path(path)))
        for tmp, path in staged:
            try:
                os.replace(tmp, _real(path))
            except OSError as exc:
                raise OSError(exc.errno, f"cannot write {path}: {exc.strerror}") from None
    except BaseException:
        for tmp, _ in staged:
            Path(tmp).unlink(missing_ok=True)
        raise
    return [path for _, path in staged]


def _real(path: Path) -> Path:
    """Where writing ``path`` lands: the file a symbolic link points to."""
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def _stage(path: Path, write: Callable[[Any], None], binary: bool) -> str:
    """Write one output to a temporary file beside where it lands; the temporary's name."""
    target = _real(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write {path}: {exc.strerror}") from None
    try:
        with os.fdopen(
            fd, "wb" if binary else "w", **({} if binary else {"encoding": "utf-8"})
        ) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, _mode_for(target))
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return tmp


def _mode_for(target: Path) -> int:
    """mkstemp creates 0600: an existing file's mode, else what open() would give."""
    if target.exists():
        return target.stat().st_mode & 0o7777
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str = ".tmp") -> Iterator[str]:
    """A temporary file name beside ``path`` (ending in ``suffix``) for a writer that needs a
    name rather than a file object (e.g. ffmpeg), renamed into place when the block ends
    without an error, with :func:`atomic_write`'s rules (folders made, permissions and
    symbolic links kept, errors naming ``path``)."""
    target = _real(Path(path))
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=target.parent)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write {path}: {exc.strerror}") from None
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, _mode_for(target))
        try:
            os.replace(tmp, target)
        except OSError as exc:
            raise OSError(exc.errno, f"cannot write {path}: {exc.strerror}") from None
    finally:
        Path(tmp).unlink(missing_ok=True)


def write_text(path: str | Path, text: str) -> Path:
    """Atomically write a text file."""
    return atomic_write(path, lambda f: f.write(text))


def write_json(path: str | Path, data: Any) -> Path:
    """Atomically write JSON (indented, NaN written as null)."""
    return write_text(path, json.dumps(_clean(data), indent=2) + "\n")


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return _clean(value.item())
    return value

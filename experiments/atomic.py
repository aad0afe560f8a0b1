"""Atomic file writes: the one writer of every file the experiments layer produces.

Each file is written to a temporary file in the same directory (``.<name>.<random>.tmp``),
flushed to disk and moved into place with :func:`os.replace`, so a kill leaves either the old
file or the new one, never half a file; on any error the temporary file is removed, and an
OSError (a read-only or full disk) becomes :class:`experiments.errors.StorageError` naming the
file. Files get the permissions :func:`open` would give them (``0o666`` less the process
umask, read at each write), not the ``0o600`` of :func:`tempfile.mkstemp`. CSV floats are
written with ``%.17g``, which reads back to the same double.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from experiments.errors import StorageError

__all__ = [
    "CSV_FLOAT_FORMAT",
    "file_mode",
    "npz_bytes",
    "atomic_write_bytes",
    "atomic_write_text",
    "atomic_write_json",
    "atomic_write_csv",
    "atomic_save_npz",
    "json_default",
]

#: float format of every CSV table (17 significant digits: exact round trip of a double)
CSV_FLOAT_FORMAT = "%.17g"

def _umask() -> int:
    """The process umask: from /proc/self/status (Linux; thread-safe), else by setting and
    restoring it (os.umask can only be read by setting it)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """0o666 less the current umask: the mode :func:`open` gives a new file."""
    return 0o666 & ~_umask()


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same directory."""
    path = Path(path)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
        if isinstance(exc, OSError) and not isinstance(exc, StorageError):
            raise StorageError(exc.errno, f"cannot write {path}: {exc.strerror or exc}",
                               str(path)) from exc
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def json_default(o):
    """numpy scalars and arrays as plain JSON values (the ``default`` of :func:`json.dumps`)."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def atomic_write_json(path: str | os.PathLike, obj) -> Path:
    """Write ``obj`` as indented JSON with sorted keys, atomically."""
    return atomic_write_text(path, json.dumps(obj, indent=1, sort_keys=True,
                                              default=json_default))


def atomic_write_csv(path: str | os.PathLike, df) -> Path:
    """Write a DataFrame as CSV (no index, floats ``%.17g``), atomically."""
    buf = io.StringIO()
    df.to_csv(buf, index=False, float_format=CSV_FLOAT_FORMAT)
    return atomic_write_text(path, buf.getvalue())


def npz_bytes(**arrays) -> bytes:
    """The bytes of a compressed ``.npz`` of ``arrays``."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def atomic_save_npz(path: str | os.PathLike, **arrays) -> Path:
    """Write arrays as a compressed ``.npz``, atomically."""
    return atomic_write_bytes(path, npz_bytes(**arrays))

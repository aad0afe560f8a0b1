"""Reading input files (scenes, sweeps, golden case lists and tables, calibration records).

Every input file is read through :func:`read_text`: at most :data:`MAX_INPUT_BYTES` bytes are
read (so ``/dev/zero`` or a mistaken multi-gigabyte file is refused at once, not read until
memory runs out), and the bytes must be UTF-8 text: a UTF-16 file (its byte-order mark), a
binary file (a NUL byte) or invalid UTF-8 is a :class:`experiments.errors.SceneError` naming
the file and the offset. A UTF-8 byte-order mark is dropped. Surface files (``geometry.file``,
read by meshio) are checked by :func:`check_surface_size`: a regular file of at most
:data:`MAX_SURFACE_BYTES` (a binary STL of 10 million triangles; the HCA net of such a body
would not fit in memory anyway).
"""

from __future__ import annotations

import os
from pathlib import Path

from experiments.errors import SceneError

__all__ = ["MAX_INPUT_BYTES", "MAX_SURFACE_BYTES", "read_bytes", "read_text",
           "check_surface_size"]

#: the largest input file read (bytes): scene, sweep and golden files are kilobytes
MAX_INPUT_BYTES = 4 * 2**20
#: the largest surface file read (bytes): 512 MiB, a binary STL of about 10 million triangles
MAX_SURFACE_BYTES = 512 * 2**20


def check_surface_size(path: str | os.PathLike, what: str = "geometry.file") -> Path:
    """``path`` if it is a regular file of at most :data:`MAX_SURFACE_BYTES`, else a
    SceneError naming ``what``, the file and its size (before anything reads it)."""
    path = Path(path)
    size = path.stat().st_size
    if size > MAX_SURFACE_BYTES:
        raise SceneError(f"{what}: {path} is {size / 2**20:.0f} MiB, larger than the "
                         f"{MAX_SURFACE_BYTES // 2**20} MiB a surface file may have; is it the "
                         "file you meant?")
    return path


def read_bytes(path: str | os.PathLike, what: str = "file",
               limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of ``path`` (at most ``limit``); SceneError for a directory or a file above
    the limit; FileNotFoundError when it does not exist."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except IsADirectoryError as exc:
        raise SceneError(f"{path}: is a directory, not a {what}") from exc
    except PermissionError as exc:
        raise SceneError(f"{path}: cannot read the {what}: permission denied") from exc
    if len(data) > limit:
        raise SceneError(f"{path}: the {what} is larger than {limit // 2**20} MiB (the limit "
                         "of input files); is it the file you meant?")
    return data


def read_text(path: str | os.PathLike, what: str = "file",
              limit: int = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of ``path`` (see the module docstring for what is refused)."""
    data = read_bytes(path, what, limit)
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise SceneError(f"{path}: the {what} is UTF-16 text; save it as UTF-8")
    nul = data.find(b"\x00")
    if nul >= 0:
        raise SceneError(f"{path}: the {what} is binary (a NUL byte at offset {nul}), not text")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneError(f"{path}: the {what} is not UTF-8 text (byte 0x{data[exc.start]:02x} "
                         f"at offset {exc.start})") from exc
    return text[1:] if text.startswith("\ufeff") else text

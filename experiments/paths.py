"""Names and paths of what the toolkit writes: one check for each.

Every scene, sweep, calibration record and golden case name becomes a file or folder name, so
:func:`check_name` accepts only a plain file-name component: a non-empty string of at most
:data:`MAX_NAME_LENGTH` characters, with no path separator, no NUL or other control character,
not starting with "." (so neither "." nor ".." nor a hidden file); scene and sweep names may
also not be one of the toolkit's own folders under ``results/`` (:data:`RESERVED_NAMES`).
A bad name is a :class:`experiments.errors.SceneError` (exit status 2).

Every path written under a root (a results folder, the calibration folder, the golden folder,
the FEM cache, the benchmark folder) is built by :func:`inside`, which resolves it (symbolic
links included) and refuses one that lands outside the resolved root
(:class:`experiments.errors.StorageError`). :func:`check_out_dir` checks a folder given on the
command line before anything is computed: it must be a folder or not exist yet (not a plain
file, not a dangling symbolic link).

Result folders (docs/CONTRACT.md "Result files"): a sweep writes ``results/<sweep>/``, a single
scene (``heatsim run``, and each shipped scene of ``heatsim reproduce``) writes
``results/scenes/<scene>/`` (:data:`SCENES_DIR`), so a scene and a sweep of the same name never
share a folder.
"""

from __future__ import annotations

import os
import unicodedata
from pathlib import Path

from experiments.errors import SceneError, StorageError

__all__ = ["MAX_NAME_LENGTH", "RESERVED_NAMES", "SCENES_DIR", "check_name", "inside",
           "check_out_dir", "results_dir_of"]

#: longest accepted name (characters; file systems allow 255 bytes, the suffixes need some)
MAX_NAME_LENGTH = 100
#: the single-scene namespace under a results root
SCENES_DIR = "scenes"
#: folders and files of a results root that a scene or sweep name may not take
RESERVED_NAMES = frozenset({SCENES_DIR, "golden", "calibration", "fem_cache", "bench",
                            "figures", "corrupt", "REPORT.md"})


def check_name(name, what: str = "name", reserved: bool = False) -> str:
    """``name`` if it is a plain file-name component, else a SceneError naming ``what``.

    ``reserved``: also refuse :data:`RESERVED_NAMES` (scene and sweep names, which name
    folders of a results root).
    """
    if not isinstance(name, str):
        raise SceneError(f"{what} must be a string, got {name!r}")
    if not name:
        raise SceneError(f"{what} must not be empty")
    if len(name) > MAX_NAME_LENGTH:
        raise SceneError(f"{what} must be at most {MAX_NAME_LENGTH} characters, got "
                         f"{len(name)} ({name[:20]!r}...)")
    bad = [c for c in name if c in ("/", "\\", os.sep, os.altsep or "/")
           or unicodedata.category(c) in ("Cc", "Cf", "Zl", "Zp")]
    if bad:
        raise SceneError(f"{what} must be a plain file name (no path separator or control "
                         f"character), got {name!r}")
    if name.startswith("."):
        raise SceneError(f"{what} must not start with '.' (no '.', '..' or hidden names), "
                         f"got {name!r}")
    if reserved and name in RESERVED_NAMES:
        raise SceneError(f"{what} {name!r} is reserved for the toolkit's own folder "
                         f"results/{name}; choose another name")
    return name


def inside(root: str | os.PathLike, *parts: str) -> Path:
    """``root / parts...``, resolved, if it lies inside the resolved ``root``; else a
    StorageError naming both. The returned path is the unresolved join (as the user named
    it), so messages show familiar paths."""
    root = Path(root)
    path = root.joinpath(*parts)
    real_root = root.resolve()
    real = path.resolve()
    if real != real_root and real_root not in real.parents:
        raise StorageError(f"{path} resolves to {real}, outside its folder {real_root}; "
                           "nothing is written outside the folder it belongs to")
    return path


def check_out_dir(path, what: str = "--out") -> Path:
    """A folder to write into: an existing folder, or a path that does not exist yet."""
    p = Path(path)
    if "\x00" in str(p):
        raise SceneError(f"{what} must not contain a NUL character")
    if p.is_symlink() and not p.exists():
        raise StorageError(f"{what} {p} is a dangling symbolic link (to {os.readlink(p)})")
    if p.exists() and not p.is_dir():
        raise StorageError(f"{what} {p} is a file, not a folder")
    for parent in p.parents:  # a plain file on the way makes it impossible too
        if parent.exists():
            if not parent.is_dir():
                raise StorageError(f"{what} {p}: {parent} is a file, not a folder")
            break
    return p


def results_dir_of(root, name: str, kind: str = "sweep") -> Path:
    """The results folder of a sweep (``root/<name>``) or a single scene
    (``root/scenes/<name>``) under a results root."""
    check_name(name, f"{kind} name", reserved=True)
    return inside(root, SCENES_DIR, name) if kind == "scene" else inside(root, name)

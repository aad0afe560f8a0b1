"""Errors of the experiment layer (subclasses of the toolkit base in heatsim.errors)."""

from __future__ import annotations

from heatsim.errors import HeatsimError, ParameterError

__all__ = ["SceneError", "RunFailed", "StorageError", "SceneWarning"]


class SceneError(ParameterError):
    """A bad scene or sweep file; names the key, and the file and line when known."""


class RunFailed(HeatsimError):
    """A command's runs were stored as failed (the message names them); not bad input."""


class StorageError(HeatsimError, OSError):
    """A file or folder the toolkit cannot write or use: a path outside its root, a results
    folder held by another process or by another scene or sweep, a read-only or full disk.
    The message names the path (the command line exits with status 2). Also an OSError, so
    code that catches OSError around a write still does: ``StorageError(errno, message,
    path)`` or ``StorageError(message)``; ``str()`` is the message."""

    def __str__(self) -> str:
        if self.errno is not None and self.strerror:
            return str(self.strerror)
        return super().__str__()


class SceneWarning(UserWarning):
    """A scene that is valid but probably not what was meant (say, an empty scene file)."""

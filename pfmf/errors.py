"""The project's exceptions: one base class, so callers can catch everything pfmf raises.

Every message says what was wrong and what is valid (a bad name lists the valid ones; a bad
file names the file and the field).
"""

from __future__ import annotations

from collections.abc import Iterable


class PfmfError(Exception):
    """Base class of every error the project raises on purpose."""


class InputError(PfmfError, ValueError):
    """A value given by the user (argument, array, option) is not acceptable."""


class UnknownNameError(InputError, KeyError):
    """A name (object, viewpoint, condition, preset, method...) is not one of the valid ones."""

    def __init__(self, kind: str, name: object, valid: Iterable[str]):
        self.kind = kind
        self.name = name
        self.valid = sorted(str(v) for v in valid)
        super().__init__(f"unknown {kind} {name!r}; valid {kind}s: {', '.join(self.valid)}")

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return self.args[0]


class FileFormatError(PfmfError, ValueError):
    """A file on disk is missing, truncated, or has a missing or malformed field."""

    def __init__(self, path: object, problem: str, *, field: str | None = None):
        self.path = str(path)
        self.field = field
        where = f"{self.path}" + (f" (field {field!r})" if field else "")
        super().__init__(f"{where}: {problem}")


class RenderBackendError(PfmfError, RuntimeError):
    """No offscreen OpenGL backend (EGL or OSMesa) could be set up."""

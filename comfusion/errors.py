"""The one exception type users see, and the warning type for recoverable data problems."""

from __future__ import annotations

from pathlib import Path


class ComfusionError(Exception):
    """A failure the user can act on, printed as one line: ``<file>: <cause>``.

    Raise it with the cause only; the layer that knows the file (the reader, the pipeline, the CLI)
    attaches the path with :meth:`with_path` so that messages never repeat or lose the file name.
    """

    def __init__(self, cause: str, path: str | Path | None = None) -> None:
        super().__init__(cause)
        self.cause = " ".join(str(cause).split())  # always one line
        self.path = str(path) if path is not None else None

    def with_path(self, path: str | Path) -> ComfusionError:
        """Return this error with ``path`` attached, unless a path is already attached."""
        if self.path is None:
            self.path = str(path)
        return self

    def __str__(self) -> str:
        return f"{self.path}: {self.cause}" if self.path else self.cause


class DataWarning(UserWarning):
    """Recoverable data problem (gaps, disagreeing masses, inconsistent rates): the run goes on."""

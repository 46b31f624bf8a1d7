"""Errors raised on bad user input (files, configs), each naming what is wrong and where."""

from __future__ import annotations

from pathlib import Path


class VOError(Exception):
    """Base class of every error that `vo` raises on bad input."""


class DataError(VOError, ValueError):
    """A dataset file or folder is missing or malformed.

    The message always names the file (and the 1-based line when there is one), the
    offending value and what was expected, so a user can fix the file without a debugger.
    """

    def __init__(self, path: str | Path, message: str, line: int | None = None) -> None:
        self.path = Path(path)
        self.line = line
        self.message = message
        where = f"{self.path}:{line}" if line is not None else f"{self.path}"
        super().__init__(f"{where}: {message}")

    def __reduce__(self) -> tuple[type[DataError], tuple[Path, str, int | None]]:
        # DataLoader workers pickle exceptions back to the main process; without this the
        # three-argument constructor cannot be rebuilt and the error arrives as a bare
        # RuntimeError.
        return (DataError, (self.path, self.message, self.line))


class ConfigError(VOError, ValueError):
    """A config value is invalid; the message says which key and what to change."""

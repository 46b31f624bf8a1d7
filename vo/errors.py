"""Errors raised on bad user input (files, configs), each naming what is wrong and where."""

from __future__ import annotations

from pathlib import Path


class VOError(Exception):
    """Base class of every error that `vo` raises on bad input."""


class DataError(VOError, ValueError):
    """A dataset file or folder is missing or malformed.

    The message always names the file (and the 1-based line when there is one), the
    offending value and what was expected, so a user can fix the file without a debugger.
    An error re-raised from a DataLoader worker is rebuilt from that text alone; its
    ``path`` and ``line`` are then None (the text still names the file).
    """

    def __init__(
        self, path: str | Path, message: str | None = None, line: int | None = None
    ) -> None:
        if message is None:
            # Rebuilt from its text alone: torch's DataLoader re-raises an exception of a
            # worker as ``type(text)``, the text holding the worker's traceback, which ends
            # with the original message (file and all). Without this form it would arrive
            # as a bare RuntimeError.
            self.path: Path | None = None
            self.line = None
            self.message = str(path)
            super().__init__(self.message)
            return
        self.path = Path(path)
        self.line = line
        self.message = message
        where = f"{self.path}:{line}" if line is not None else f"{self.path}"
        super().__init__(f"{where}: {message}")

    def __reduce__(self) -> tuple[type[DataError], tuple[Path | str, str | None, int | None]]:
        # Process pools (the synthetic generator's) pickle exceptions back to the parent;
        # the default pickling would call the constructor with the formatted text only.
        if self.path is None:
            return (DataError, (self.message, None, None))
        return (DataError, (self.path, self.message, self.line))


class ConfigError(VOError, ValueError):
    """A config value is invalid; the message says which key and what to change."""

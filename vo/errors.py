"""Errors raised on bad user input (files, configs), each naming what is wrong and where, and
how a command reports them: one line and exit status 2 (`reports_errors`, `report_error`),
the traceback only with ``VO_VERBOSE=1`` (or Hydra's ``HYDRA_FULL_ERROR=1``)."""

from __future__ import annotations

import functools
import os
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO, TypeVar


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


EXIT_BAD_INPUT = 2
"""Exit status of a command stopped by a `VOError` (as argparse uses for bad arguments)."""


def signal_exit_status(signum: int) -> int:
    """Exit status of a command stopped by signal ``signum`` after it saved its work: the
    shell's convention, 128 + the signal number (130 for SIGINT, 143 for SIGTERM), so a
    scheduler or script tells an interrupted run from a finished one (status 0)."""
    return 128 + signum


VERBOSE_VARIABLES = ("VO_VERBOSE", "HYDRA_FULL_ERROR")
"""Environment variables that, set to ``1``, make `report_error` print the traceback too."""

HINT = "[VO_VERBOSE=1 shows the traceback]"
"""Appended to the one-line message, so that a user knows how to see where it came from."""

_WORKER_TRACEBACK = "Traceback (most recent call last)"
# The line of a formatted traceback that names the exception: "vo.errors.DataError: ...".
_EXCEPTION_LINE = re.compile(r"^(?:\w+\.)*\w*(?:Error|Exception): ", re.MULTILINE)


def verbose() -> bool:
    """Whether one of `VERBOSE_VARIABLES` is set to ``1`` (Hydra's own switch counts too)."""
    return any(os.environ.get(name, "") == "1" for name in VERBOSE_VARIABLES)


def summary(err: BaseException) -> str:
    """The message of ``err`` as a user needs it: its text without a DataLoader worker's traceback.

    A `DataError` re-raised from a DataLoader worker holds the worker's formatted traceback,
    which ends with ``vo.errors.DataError: <path>: <message>``; the message after that
    exception name is kept (all its lines). Any other text is returned as it is.
    """
    text = str(err).strip()
    if _WORKER_TRACEBACK not in text:
        return text
    heads = list(_EXCEPTION_LINE.finditer(text))
    return text[heads[-1].end() :] if heads else text


def report_error(err: BaseException, stream: TextIO | None = None) -> int:
    """Print ``err`` for a user and return `EXIT_BAD_INPUT`.

    Prints ``error: <message> [VO_VERBOSE=1 shows the traceback]`` on one line to
    ``stream`` (stderr); with `verbose` the traceback of ``err`` comes first. Meant for the
    ``except VOError`` of an argparse command: ``return report_error(err)``.
    """
    stream = sys.stderr if stream is None else stream
    if verbose():
        import traceback  # here: the metrics CLI imports this module and starts fast

        traceback.print_exception(type(err), err, err.__traceback__, file=stream)
    print(f"error: {summary(err)} {HINT}", file=stream, flush=True)
    return EXIT_BAD_INPUT


F = TypeVar("F", bound=Callable[..., Any])


def reports_errors(func: F) -> F:
    """Decorator: a `VOError` raised by ``func`` prints as one line and exits with status 2.

    Other exceptions (bugs) pass unchanged, with their traceback. Under Hydra it goes
    between ``@hydra.main`` and the task function, since Hydra turns any ``Exception`` into a
    traceback and exit status 1, while `SystemExit` passes through it::

        @hydra.main(version_base="1.3", config_path="pkg://vo.conf", config_name="train")
        @reports_errors
        def main(cfg: DictConfig) -> None: ...

    ``functools.wraps`` keeps the signature and annotations Hydra inspects. With
    ``VO_VERBOSE=1`` (or ``HYDRA_FULL_ERROR=1``) the traceback is printed above the line.
    """

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except VOError as err:
            raise SystemExit(report_error(err)) from None

    return wrapper  # type: ignore[return-value]

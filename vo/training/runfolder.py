"""A training's run folder: one run per folder, and nothing left behind by a failed start.

Hydra creates the run folder (``hydra.run.dir``) and opens its log (``train.log``) before
`vo.train` runs. `RunFolder` records what the folder held at that moment, so that

- a folder that holds another run's outputs (`TRAIN_OUTPUTS`) is refused unless this run
  resumes that one (``ckpt_path=last`` or a checkpoint inside the folder) or
  ``overwrite=true`` replaces it (`RunFolder.claim`);
- a run that fails before its first training step leaves the folder as it found it: files
  it wrote are removed or restored, its log lines move to
  ``<paths.output_root>/<task_name>/failed/<run folder name>.log``, and a folder that held
  nothing before (the usual timestamped one) is removed (`RunFolder.failed_start`). A job
  of a multirun keeps its folder (``vo.results.collect`` names the jobs that failed).
"""

from __future__ import annotations

import logging
import os
import shutil
from pathlib import Path

from vo.errors import ConfigError
from vo.files import atomic_write_bytes, atomic_write_text, existing_outputs

log = logging.getLogger(__name__)

TRAIN_OUTPUTS = (
    "config.yaml",
    ".hydra",
    "checkpoints",
    "results.json",
    "trajectories",
    "csv",
    "tensorboard",
    "wandb",
)
"""What a training writes into its run folder; any of them there means an earlier run (an
evaluation's ``config.yaml`` counts too)."""


class RunFolder:
    """This run's folder as Hydra handed it over.

    Args:
        path: the run folder (Hydra's ``runtime.output_dir``; it exists).
        log_name: the file name of the job's log in it (``<hydra.job.name>.log``).
        failed_dir: where the logs of failed starts go.
        removable: whether a failed start may remove the folder when it held nothing
            before (single runs; a multirun job's folder stays for ``vo.results.collect``).
        primary: this is the process that owns the folder. The other processes of a
            multi-process training (Lightning starts them, into the same folder, once the
            first has written its files) neither claim, write nor undo anything.
    """

    def __init__(
        self, path: Path, log_name: str, failed_dir: Path, removable: bool, primary: bool = True
    ) -> None:
        self.path = path
        self.primary = primary
        self.log = path / log_name
        self.failed_dir = failed_dir
        self.removable = removable
        self.entries_at_start = set(os.listdir(path)) if path.is_dir() else set()
        self.log_size_at_start = self.log.stat().st_size if self.log.is_file() else 0
        # Files this run replaced, with their earlier bytes, restored by a failed start.
        self._replaced: dict[Path, bytes] = {}

    @property
    def fresh(self) -> bool:
        """The folder held nothing but this run's log when the run began."""
        return self.entries_at_start <= {self.log.name}

    def describe(self) -> str:
        """What the folder held when the run began (for messages)."""
        earlier = sorted(self.entries_at_start - {self.log.name})
        if not earlier:
            return f"{self.path} held nothing but this run's {self.log.name}"
        return f"{self.path} holds {', '.join(earlier)}"

    def claim(self, resuming: bool, overwrite: bool) -> None:
        """Make the folder this run's, or refuse it.

        Args:
            resuming: this run resumes from a checkpoint inside the folder.
            overwrite: replace an earlier run there (its `TRAIN_OUTPUTS` are deleted).

        Raises:
            ConfigError: the folder holds another run, and neither applies.
        """
        earlier = existing_outputs(self.path, TRAIN_OUTPUTS)
        if not earlier or resuming or not self.primary:
            return
        if not overwrite:
            raise ConfigError(
                f"hydra.run.dir={self.path} already holds a run ({', '.join(earlier)}); "
                "vo.train never mixes two runs in one folder: choose another hydra.run.dir, "
                "resume that run with ckpt_path=last, or replace it with overwrite=true "
                "(deletes its outputs)"
            )
        log.warning("overwrite=true: deleting the earlier run's %s in %s", earlier, self.path)
        for name in earlier:
            target = self.path / name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            else:
                target.unlink()

    def write_text(self, name: str, text: str) -> None:
        """Write ``name`` in the folder atomically; a failed start restores what was there.
        Other processes than the primary write nothing."""
        if not self.primary:
            return
        path = self.path / name
        if path.is_file() and path not in self._replaced:
            self._replaced[path] = path.read_bytes()
        atomic_write_text(path, text, overwrite=True)

    def failed_start(self, error: str) -> tuple[Path | None, bool]:
        """Undo a run that failed before training: see the module docstring.

        Args:
            error: the error, appended to the moved log.

        Returns:
            The log's new path (``None`` for a multirun job or another process than the
            primary, which leave everything in place) and whether the folder was removed.
        """
        if not (self.removable and self.primary):
            return None, False
        _close_log_handlers(self.log)
        lines = b""
        if self.log.is_file():
            with self.log.open("rb") as handle:
                handle.seek(self.log_size_at_start)
                lines = handle.read()
        moved = self._failed_log_path()
        atomic_write_bytes(moved, lines + f"failed before training: {error}\n".encode())
        if self.log.is_file():
            if self.fresh:
                self.log.unlink()
            else:
                os.truncate(self.log, self.log_size_at_start)
        for path, data in self._replaced.items():
            atomic_write_bytes(path, data, overwrite=True)
        for name in set(os.listdir(self.path)) - self.entries_at_start - {self.log.name}:
            target = self.path / name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            else:
                target.unlink()
        removed = False
        if self.fresh and not any(self.path.iterdir()):
            self.path.rmdir()
            removed = True
        return moved, removed

    def _failed_log_path(self) -> Path:
        path = self.failed_dir / f"{self.path.name}.log"
        number = 1
        while path.exists():
            path = self.failed_dir / f"{self.path.name}-{number}.log"
            number += 1
        return path


def _close_log_handlers(log_file: Path) -> None:
    """Close and detach the logging handlers writing ``log_file`` (Hydra's job log)."""
    target = str(log_file.resolve())
    for logger in [logging.getLogger(), *logging.Logger.manager.loggerDict.values()]:
        if not isinstance(logger, logging.Logger):
            continue
        for handler in list(logger.handlers):
            if isinstance(handler, logging.FileHandler) and handler.baseFilename == target:
                handler.close()
                logger.removeHandler(handler)

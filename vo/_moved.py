"""The import paths of vo 0.1's flat layout, kept for one release with a `DeprecationWarning`.

vo 0.2 grouped the top-level modules by role (`vo.training`, `vo.evaluation`, `vo.results`,
`vo.geometry`). A script that still imports ``vo.module`` or ``vo.streaming`` gets a stand-in
module that hands out the new module's names (the same objects, so ``isinstance`` and
checkpoints are unaffected) and warns once with the new path. Installed on ``import vo``.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import sys
import warnings
from types import ModuleType

MOVED: dict[str, tuple[str, ...]] = {
    "vo.module": ("vo.training.module",),
    "vo.losses": ("vo.training.losses",),
    "vo.callbacks": ("vo.training.callbacks",),
    "vo.checkpoints": ("vo.training.checkpoints", "vo.training.module"),
    "vo.runfolder": ("vo.training.runfolder",),
    "vo.config": ("vo.training.config",),
    "vo.checks": ("vo.training.checks",),
    "vo.scoring": ("vo.evaluation.scoring",),
    "vo.inference": ("vo.evaluation.inference",),
    "vo.streaming": ("vo.evaluation.streaming",),
    "vo.evalfiles": ("vo.evaluation.outputs",),
    "vo.plots": ("vo.evaluation.figures", "vo.results.plots"),
    "vo.report": ("vo.evaluation.tables", "vo.results.tables"),
    "vo.report.sequences": ("vo.evaluation.tables",),
    "vo.report.multirun": ("vo.results.tables",),
    "vo.runs": ("vo.results.runs",),
    "vo.seedstats": ("vo.results.seedstats",),
    "vo.collect": ("vo.results.collect",),
    "vo.trajectory": ("vo.geometry.trajectory",),
    "vo.posefile": ("vo.geometry.posefile",),
    "vo.check_dataset": ("vo.data.check",),
    "vo.make_synthetic": ("vo.data.synthetic.cli",),
}
"""Old module -> the new module(s) holding its names, searched in order."""


class _StandIn(ModuleType):
    """An old module path: attribute look-ups go to the new modules."""

    def __init__(self, name: str, targets: tuple[str, ...]) -> None:
        super().__init__(name, f"moved to {', '.join(targets)} (vo 0.2)")
        self._targets = targets
        if any(other.startswith(f"{name}.") for other in MOVED):
            self.__path__: list[str] = []  # a package: its moved submodules import too

    def __getattr__(self, attr: str) -> object:
        if attr.startswith("__"):
            raise AttributeError(attr)
        for target in self._targets:
            module = importlib.import_module(target)
            if hasattr(module, attr):
                return getattr(module, attr)
        raise AttributeError(f"{self.__name__} (now {', '.join(self._targets)}) has no {attr!r}")


class MovedModules:
    """Finds the old paths of `MOVED` and loads their stand-ins (a meta path finder and its
    loader; without `importlib.abc`, which would import `pathlib` on every ``import vo``)."""

    def find_spec(
        self, fullname: str, path: object = None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname not in MOVED:
            return None
        return importlib.machinery.ModuleSpec(fullname, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        targets = MOVED[spec.name]
        warnings.warn(
            f"{spec.name} is deprecated: import from {' or '.join(targets)} "
            "(the old path goes in vo 0.3)",
            DeprecationWarning,
            stacklevel=2,
        )
        return _StandIn(spec.name, targets)

    def exec_module(self, module: ModuleType) -> None:
        """Nothing to run: the stand-in fetches names on demand."""


def install() -> None:
    """Put the finder on `sys.meta_path` once (after the standard finders: only names that
    no real module has reach it)."""
    if not any(isinstance(f, MovedModules) for f in sys.meta_path):
        sys.meta_path.append(MovedModules())

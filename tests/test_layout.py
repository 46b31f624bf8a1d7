"""The package layout: roles, no import circles, and the old flat paths kept for one release."""

from __future__ import annotations

import ast
import importlib
import warnings
from pathlib import Path

import pytest

from vo._moved import MOVED

PACKAGE = Path(__file__).resolve().parents[1] / "vo"

MAY_NOT_IMPORT: dict[str, tuple[str, ...]] = {
    "vo.geometry": ("vo.training", "vo.evaluation", "vo.results", "vo.models", "vo.data"),
    "vo.metrics": ("vo.training", "vo.evaluation", "vo.results", "vo.models", "vo.data"),
    "vo.models": ("vo.training", "vo.evaluation", "vo.results", "vo.data"),
    "vo.data": ("vo.training", "vo.evaluation", "vo.results", "vo.models"),
    "vo.evaluation": ("vo.training", "vo.results"),
    "vo.results": ("vo.training",),
    "vo.training": ("vo.results",),
}
"""Each package's `__init__` docstring says what it may import; these are the bans."""

ENTRY_POINTS = {"vo.train", "vo.eval", "vo.pretrain_flow", "vo.plugins"}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in PACKAGE.rglob("*.py")}


def imports(path: Path, known: set[str]) -> set[str]:
    """Every `vo` module ``path`` imports, at any depth of the file (function-level too)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("vo"))
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if not node.module.startswith("vo"):
                continue
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                found.add(sub if sub in known else node.module)
    return {m for m in found if m in known}


def graph() -> dict[str, set[str]]:
    mods = modules()
    return {name: imports(path, set(mods)) - {name} for name, path in mods.items()}


def test_the_top_of_vo_holds_at_most_ten_modules() -> None:
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(top) <= 10, top


def test_no_module_imports_itself_back_through_others() -> None:
    edges = graph()
    # A package's __init__ importing its own submodules is how packages re-export; any other
    # path back to a module is a circle.
    circles: list[list[str]] = []

    def visit(node: str, path: list[str], on_path: set[str], done: set[str]) -> None:
        for nxt in sorted(edges.get(node, ())):
            if nxt in on_path:
                circles.append([*path[path.index(nxt) :], nxt])
            elif nxt not in done:
                visit(nxt, [*path, nxt], on_path | {nxt}, done)
        done.add(node)

    done: set[str] = set()
    for start in sorted(edges):
        if start not in done:
            visit(start, [start], {start}, done)
    assert circles == []


@pytest.mark.parametrize("package", sorted(MAY_NOT_IMPORT))
def test_a_package_imports_only_the_layers_below_it(package: str) -> None:
    banned = MAY_NOT_IMPORT[package]
    wrong = {
        (name, target)
        for name, targets in graph().items()
        if name == package or name.startswith(f"{package}.")
        for target in targets
        if any(target == b or target.startswith(f"{b}.") for b in banned) or target in ENTRY_POINTS
    }
    assert wrong == set()


def test_every_package_init_says_what_it_holds_and_may_import() -> None:
    for init in PACKAGE.rglob("__init__.py"):
        doc = ast.get_docstring(ast.parse(init.read_text())) or ""
        assert doc, init
        if init.parent.parent == PACKAGE and init.parent.name in {
            "training",
            "evaluation",
            "results",
            "geometry",
        }:
            assert "May import" in doc, init


@pytest.mark.parametrize("old", sorted(MOVED))
def test_an_old_path_warns_and_gives_the_new_objects(old: str) -> None:
    with pytest.warns(DeprecationWarning, match=f"{old} is deprecated"):
        stand_in = importlib.import_module(old)
    try:
        for target in MOVED[old]:
            new = importlib.import_module(target)
            public = [n for n in vars(new) if not n.startswith("_")]
            name = next(n for n in public if getattr(new, n).__class__.__module__ != "typing")
            assert getattr(stand_in, name) is getattr(new, name)
    finally:
        # The next parametrised case (or another test) imports its own stand-in afresh.
        import sys

        for name in [m for m in sys.modules if m == old or m.startswith(f"{old}.")]:
            del sys.modules[name]


def test_the_old_users_paths_named_in_the_readme_still_work() -> None:
    from vo.evaluation.streaming import StreamingVO
    from vo.geometry.lie import integrate
    from vo.training.module import VOModule

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from vo.module import VOModule as OldModule
        from vo.streaming import StreamingVO as OldStreaming

        from vo.geometry import integrate as old_integrate

    assert (OldModule, OldStreaming, old_integrate) == (VOModule, StreamingVO, integrate)


def test_an_unknown_name_of_an_old_path_names_the_new_module() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import vo.runs as old

    with pytest.raises(AttributeError, match=r"vo.runs \(now vo.results.runs\) has no 'nothing'"):
        old.nothing  # noqa: B018

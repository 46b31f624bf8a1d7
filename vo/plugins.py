"""``vo-plugins`` (``python -m vo.plugins``): print the plugins of every config group."""

from __future__ import annotations

from vo.registry import REGISTRIES


def describe() -> str:
    """Every registry with each plugin's name and one-line description, as text."""
    lines: list[str] = []
    for group, registry in REGISTRIES.items():
        lines.append(f"{group} ({registry.kind}):")
        lines.extend(f"  {p.name:<18} {p.description}" for p in registry)
    return "\n".join(lines)


def main() -> int:
    """Print `describe`; returns the exit status."""
    print(describe())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

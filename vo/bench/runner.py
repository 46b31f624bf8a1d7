"""Run the benchmark sections in order and yield their records (``tools/bench.py`` prints them)."""

from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
from typing import Any

import torch

from vo.bench.harness import SECTIONS, RunOptions, environment
from vo.errors import ConfigError

log = logging.getLogger(__name__)


def parse_sections(only: str | None) -> list[str]:
    """Sections named by a comma-separated ``--only`` value (all of them for ``None``)."""
    if only is None:
        return list(SECTIONS)
    names = [n.strip() for n in only.split(",") if n.strip()]
    unknown = [n for n in names if n not in SECTIONS]
    if unknown or not names:
        raise ConfigError(
            f"--only {only!r}: unknown sections {unknown}; expected a comma-separated list of "
            f"{', '.join(SECTIONS)}"
        )
    return [n for n in SECTIONS if n in names]


def _synthetic(options: RunOptions) -> list[dict[str, Any]]:
    # The generator's benchmark keeps its own record layout; the run context is added here.
    from vo.bench.synthetic import bench_synthetic

    context = {"config": {"options": options.record()}, "env": environment(torch.device("cpu"))}
    return [context | r for r in bench_synthetic(options.quick)]


def run(sections: Sequence[str], options: RunOptions) -> Iterator[dict[str, Any]]:
    """Yield each section's records as soon as the section is done.

    The data section compares its loaders with the model section's default records when
    that section ran before it, and measures the model itself otherwise.
    """
    options.check()
    model_records: list[dict[str, Any]] | None = None
    for section in sections:
        log.info("benchmark section %s", section)
        if section == "model":
            from vo.bench.model import bench_model

            model_records = []
            for record in bench_model(options):
                model_records.append(record)
                yield record
        elif section == "precision":
            from vo.bench.precision import bench_precision

            yield from bench_precision(options)
        elif section == "data":
            from vo.bench.data import bench_data

            yield from bench_data(options, model_records)
        elif section == "streaming":
            from vo.bench.streaming import bench_streaming

            yield from bench_streaming(options)
        elif section == "metrics":
            from vo.bench.metrics import bench_metrics, bench_metrics_cli

            yield from bench_metrics(options)
            yield from bench_metrics_cli(options)
        elif section == "synthetic":
            yield from _synthetic(options)
        else:
            raise ConfigError(f"unknown benchmark section {section!r}; expected one of {SECTIONS}")

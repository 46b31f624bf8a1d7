"""The benchmark sections by name (`SECTIONS`, a `vo.registry.Registry`) and `run`, which
runs them in `ORDER` and yields their records (``tools/bench.py`` prints them).

A section is a function of the run options and the records of the sections that ran
before it in this run (by section name), yielding its own records. Each imports its module
when it runs, so ``--only metrics`` does not import the model benchmarks.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from typing import Any

import torch

from benchmarks.harness import RunOptions, environment
from vo.errors import ConfigError
from vo.registry import Registry

log = logging.getLogger(__name__)

Record = dict[str, Any]
Section = Callable[[RunOptions, Mapping[str, list[Record]]], Iterable[Record]]
"""``section(options, earlier)``: the section's records; ``earlier`` maps each section that
ran before it in this run to its records."""

SECTIONS: Registry[Section] = Registry("benchmark section")
"""The sections ``--only`` can name; unknown names are a `ConfigError` with the closest match."""

_order: list[str] = []


def _section(name: str, description: str) -> Callable[[Section], Section]:
    """Register a section under ``name``; sections run in the order they are defined here."""

    def decorator(section: Section) -> Section:
        _order.append(name)
        return SECTIONS.register(name, description)(section)

    return decorator


@_section("model", "training step and inference, per stage (default and paper cases)")
def _model(options: RunOptions, earlier: Mapping[str, list[Record]]) -> Iterable[Record]:
    from benchmarks.model import bench_model

    return bench_model(options)


@_section("precision", "float32 / bf16 / channels-last training steps, interleaved ratios")
def _precision(options: RunOptions, earlier: Mapping[str, list[Record]]) -> Iterable[Record]:
    from benchmarks.precision import bench_precision

    return bench_precision(options)


@_section("data", "loader throughput against the model's consumption")
def _data(options: RunOptions, earlier: Mapping[str, list[Record]]) -> Iterable[Record]:
    # The model section's records, when it ran before, spare measuring the model again.
    from benchmarks.data import bench_data

    return bench_data(options, earlier.get("model"))


@_section("streaming", "per-frame cost and memory of a long stream")
def _streaming(options: RunOptions, earlier: Mapping[str, list[Record]]) -> Iterable[Record]:
    from benchmarks.streaming import bench_streaming

    return bench_streaming(options)


@_section("recording", "evaluation with and without viewer=rerun's recording, interleaved")
def _recording(options: RunOptions, earlier: Mapping[str, list[Record]]) -> Iterable[Record]:
    from benchmarks.recording import bench_recording

    return bench_recording(options)


@_section("metrics", "KITTI drift, ATE and RPE beside evo; the metrics CLI's start-up")
def _metrics(options: RunOptions, earlier: Mapping[str, list[Record]]) -> Iterator[Record]:
    from benchmarks.metrics import bench_metrics, bench_metrics_cli

    yield from bench_metrics(options)
    yield from bench_metrics_cli(options)


@_section("synthetic", "frames per second of the synthetic data generator")
def _synthetic(options: RunOptions, earlier: Mapping[str, list[Record]]) -> Iterator[Record]:
    # The generator's benchmark keeps its own record layout; the run context is added here.
    from benchmarks.synthetic import bench_synthetic

    context = {"config": {"options": options.record()}, "env": environment(torch.device("cpu"))}
    for record in bench_synthetic(options.quick):
        yield context | record


ORDER: tuple[str, ...] = tuple(_order)
"""Every section's name, in the order `run` runs them (the data section uses the model
section's records when it ran first)."""


def parse_sections(only: str | None) -> list[str]:
    """Sections named by a comma-separated ``--only`` value, in `ORDER` (all for ``None``).

    Raises:
        ConfigError: for an empty list or an unknown name (the registry's message: the
            sections there are and the closest one).
    """
    if only is None:
        return list(ORDER)
    names = [n.strip() for n in only.split(",") if n.strip()]
    if not names:
        raise ConfigError(f"--only {only!r}: expected a comma-separated list of {', '.join(ORDER)}")
    for name in names:
        try:
            SECTIONS.get(name)
        except ConfigError as err:
            raise ConfigError(f"--only {only!r}: {err}") from None
    return [n for n in ORDER if n in names]


def run(sections: Sequence[str], options: RunOptions) -> Iterator[Record]:
    """Run ``sections`` in the order given (`parse_sections` gives `ORDER`) and yield each
    record as soon as it is made; each section sees the records of those before it."""
    options.check()
    earlier: dict[str, list[Record]] = {}
    for name in sections:
        section = SECTIONS.get(name).factory
        log.info("benchmark section %s", name)
        records: list[Record] = []
        for record in section(options, earlier):
            records.append(record)
            yield record
        earlier[name] = records

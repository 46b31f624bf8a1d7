"""Confidence intervals over seeds: Student-t intervals and paired differences of columns.

When `vo.results.collect` merges runs that differ only in their seeds (``--mean-over seed``), each
column stands for several runs. On each run's value of a `vo.results.runs.table_rows` row (by
default the pooled one, `SUMMARY_ROW`):

- `group_interval`: a column's mean with its Student-t interval
  ``mean ± t_{0.975, n-1} sd / sqrt(n)`` (`t_interval`);
- `Comparison.difference`: per seed, a column's value minus its reference column's on the
  same seed (`pair_by_seed`; the reference is `find_reference`'s, ``variant=full`` by
  default), with the mean and interval of those differences; `Comparison.relative` the
  same of ``100 (value / reference's - 1)``, in percent, which compares with effects
  reported on other data (the paper's ablation is in m/s on TUM);
- `seed_stats` gathers them for every column (`SeedStats`), with the warnings about the
  seeds left out of the pairing.

`vo.results.tables` renders them (the ``95% CI`` section and columns), `vo.results.plots.ci_plot`
draws them.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from scipy import stats as scipy_stats

from vo.errors import ConfigError
from vo.results.runs import SUMMARY_ROW, Run, finite_values, override_key, table_rows

CONFIDENCE = 0.95
"""Confidence level of the intervals over seeds."""

DEFAULT_REFERENCE = "variant=full"
"""The column paired differences are taken to, unless ``--reference`` says otherwise."""


def t_quantile(n: int, confidence: float = CONFIDENCE) -> float:
    """Student's ``t_{(1+confidence)/2, n-1}``: the two-sided interval's factor for ``n`` values."""
    if n < 2:
        raise ValueError(f"a t interval needs n >= 2 values, got n={n}")
    return float(scipy_stats.t.ppf((1 + confidence) / 2, n - 1))


@dataclass(frozen=True)
class Interval:
    """Mean of ``n`` values and its Student-t confidence interval.

    Attributes:
        mean: the sample mean.
        n: number of values.
        sd: sample standard deviation (``n - 1`` in the denominator); ``None`` for ``n < 2``.
        low: ``mean - t_{0.975, n-1} sd / sqrt(n)``; ``None`` for ``n < 2``.
        high: ``mean + t_{0.975, n-1} sd / sqrt(n)``; ``None`` for ``n < 2``.
    """

    mean: float
    n: int
    sd: float | None
    low: float | None
    high: float | None

    @property
    def half_width(self) -> float | None:
        """``t sd / sqrt(n)``, or ``None`` for ``n < 2``."""
        return None if self.low is None or self.high is None else (self.high - self.low) / 2

    @property
    def significant(self) -> bool:
        """Whether the interval excludes 0 (``False`` without an interval)."""
        return self.low is not None and self.high is not None and (self.low > 0 or self.high < 0)


def t_interval(values: Sequence[float | None], confidence: float = CONFIDENCE) -> Interval | None:
    """The mean and Student-t interval of the finite ``values``; ``None`` when there are none."""
    finite = finite_values(list(values))
    if not finite:
        return None
    mean = statistics.fmean(finite)
    if len(finite) < 2:
        return Interval(mean, 1, None, None, None)
    sd = statistics.stdev(finite)
    half = t_quantile(len(finite), confidence) * sd / math.sqrt(len(finite))
    return Interval(mean, len(finite), sd, mean - half, mean + half)


def column_runs(run: Run) -> list[Run]:
    """The runs a column stands for: a merged run's members, or the run itself."""
    return run.members or [run]


def _config_value(config: Mapping[str, Any], dotted: str) -> Any:
    node: Any = config
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def seed_of(run: Run, keys: Sequence[str]) -> tuple[str, ...]:
    """The run's values of the merged-over ``keys``: what pairs it with other columns' runs.

    Each value is read from the run's resolved config (so a run without a ``seed=``
    override pairs by the config's seed), else from its override, else ``"default"``
    (neither recorded: runs of the config's default pair with each other).
    """
    values = []
    for key in keys:
        value = _config_value(run.config, key)
        if value is None:
            value = next(
                (o.split("=", 1)[1] for o in run.overrides if "=" in o and override_key(o) == key),
                "default",
            )
        values.append(str(value))
    return tuple(values)


def _seed_name(keys: Sequence[str], seed: tuple[str, ...]) -> str:
    return " ".join(f"{k}={v}" for k, v in zip(keys, seed, strict=True))


def parse_reference(spec: str) -> tuple[str, str]:
    """``"variant=full"`` -> ``("variant", "full")``; a bare ``"full"`` means ``variant=full``."""
    key, sep, value = spec.partition("=")
    if not sep:
        key, value = "variant", spec
    key = key.lstrip("+~")
    if not key or not value:
        raise ConfigError(f"--reference {spec!r}: expected KEY=VALUE, e.g. {DEFAULT_REFERENCE}")
    return key, value


def _normal(override: str) -> str:
    # `+seed=3` and `seed=3` set the same value.
    return f"{override_key(override)}={override.split('=', 1)[1]}" if "=" in override else override


def _settings(run: Run, key: str) -> set[str]:
    """``run``'s normalised overrides, with ``KEY=<its resolved value>`` when ``KEY`` was not
    overridden: a run of the default variant has no ``variant=full`` on its command line."""
    settings = {_normal(o) for o in run.overrides}
    if not any(override_key(o) == key for o in run.overrides):
        value: Any = run.config
        for part in key.split("."):
            value = value.get(part) if isinstance(value, dict) else None
        if value is not None:
            settings.add(f"{key}={value}")
    return settings


def find_reference(run: Run, runs: list[Run], reference: tuple[str, str]) -> Run | None:
    """The column ``run`` is compared with: the one whose overrides are ``run``'s with
    ``KEY=VALUE`` in place of its ``KEY`` setting (so in a variant x length grid each
    length has its own reference); a column that does not override ``KEY`` has the value
    of its resolved config. ``None`` for the reference itself or when absent."""
    key, value = reference
    mine = _settings(run, key)
    wanted = {o for o in mine if override_key(o) != key} | {f"{key}={value}"}
    if mine == wanted:
        return None
    found = [r for r in runs if _settings(r, key) == wanted]
    return found[0] if found else None


@dataclass
class Comparison:
    """One column against its reference column, their runs paired by seed.

    Attributes:
        run: the column.
        reference: the reference column.
        pairs: ``(seed, run's member, reference's member)`` for every seed both have.
    """

    run: Run
    reference: Run
    pairs: list[tuple[tuple[str, ...], Run, Run]]

    def _values(self, metric: str, row: str) -> list[tuple[float, float]]:
        """``(run's, reference's)`` finite values of ``metric`` in ``row``, seed by seed."""
        if not self.pairs:
            return []
        mine = dict(table_rows([p[1] for p in self.pairs], metric))
        theirs = dict(table_rows([p[2] for p in self.pairs], metric))
        if row not in mine or row not in theirs:
            return []
        return [
            (a, b)
            for a, b in zip(mine[row], theirs[row], strict=True)
            if a is not None and b is not None and math.isfinite(a) and math.isfinite(b)
        ]

    def difference(self, metric: str, row: str = SUMMARY_ROW) -> Interval | None:
        """The paired differences (run minus reference, seed by seed) of ``metric`` in
        ``row`` of `table_rows`, their mean and interval; ``None`` without a finite pair."""
        return t_interval([a - b for a, b in self._values(metric, row)])

    def relative(self, metric: str, row: str = SUMMARY_ROW) -> Interval | None:
        """The paired relative differences ``100 (run / reference - 1)`` in percent, seed by
        seed, their mean and interval; seeds whose reference value is 0 are left out, and
        ``None`` without any pair left."""
        return t_interval([100 * (a / b - 1) for a, b in self._values(metric, row) if b != 0])


def group_interval(run: Run, metric: str, row: str = SUMMARY_ROW) -> Interval | None:
    """Mean and interval of ``metric`` in ``row`` over the runs of a column (its seeds)."""
    return t_interval(dict(table_rows(column_runs(run), metric)).get(row, []))


def _by_seed(run: Run, keys: Sequence[str], warnings: list[str]) -> dict[tuple[str, ...], Run]:
    found: dict[tuple[str, ...], list[Run]] = {}
    for member in column_runs(run):
        found.setdefault(seed_of(member, keys), []).append(member)
    unique = {}
    for seed, members in found.items():
        if len(members) > 1:
            folders = ", ".join(str(m.path) for m in members)
            warnings.append(
                f"{run.label}: {len(members)} runs have {_seed_name(keys, seed)} ({folders}): "
                "which one pairs is ambiguous, left out of the paired differences"
            )
        else:
            unique[seed] = members[0]
    return unique


def pair_by_seed(run: Run, reference: Run, keys: Sequence[str], warnings: list[str]) -> Comparison:
    """Pair the runs of two columns by their seeds (`seed_of`); seeds that only one column
    has (or that two runs of one column share) are appended to ``warnings`` and left out."""
    mine, theirs = _by_seed(run, keys, warnings), _by_seed(reference, keys, warnings)
    for seed in mine.keys() - theirs.keys():
        warnings.append(
            f"{run.label}: {_seed_name(keys, seed)} has no run of {reference.label}: "
            "left out of the paired differences"
        )
    for seed in theirs.keys() - mine.keys():
        warnings.append(
            f"{reference.label}: {_seed_name(keys, seed)} has no run of {run.label}: "
            f"left out of {run.label}'s paired differences"
        )
    pairs = [(seed, mine[seed], theirs[seed]) for seed in mine if seed in theirs]
    return Comparison(run, reference, pairs)


@dataclass
class SeedStats:
    """Confidence intervals over the seeds of merged columns (`seed_stats`).

    Attributes:
        keys: the merged-over keys (``--mean-over``).
        reference: the reference's ``(KEY, VALUE)``.
        comparisons: by column index, each column's `Comparison` with its reference
            (columns without a reference, and the references themselves, are absent).
        warnings: seeds left out of the pairing, and a missing reference.
    """

    keys: tuple[str, ...]
    reference: tuple[str, str]
    comparisons: dict[int, Comparison]
    warnings: list[str]

    @property
    def reference_name(self) -> str:
        """``KEY=VALUE`` of the reference."""
        return "=".join(self.reference)


def seed_stats(
    runs: list[Run],
    keys: Sequence[str],
    reference: str | None = None,
) -> SeedStats | None:
    """The intervals over seeds of labelled, merged columns (`merge_runs`, `label_runs`).

    Args:
        runs: the columns.
        keys: the keys they were merged over (``--mean-over``).
        reference: ``KEY=VALUE`` of the reference column; ``None`` takes
            `DEFAULT_REFERENCE` and tolerates its absence (a note instead of differences),
            while a reference that is named but matches no column is an error.

    Returns:
        ``None`` when no column merges two runs or more (nothing to take intervals over).

    Raises:
        ConfigError: a named reference that no column has.
    """
    if not keys or not any(len(r.members) > 1 for r in runs):
        return None
    spec = parse_reference(reference if reference is not None else DEFAULT_REFERENCE)
    warnings: list[str] = []
    comparisons: dict[int, Comparison] = {}
    for i, run in enumerate(runs):
        partner = find_reference(run, runs, spec)
        if partner is not None:
            comparisons[i] = pair_by_seed(run, partner, keys, warnings)
    name = "=".join(spec)
    has_reference = any(name in _settings(r, spec[0]) for r in runs)
    if not has_reference:
        if reference is not None:
            listed = "; ".join(r.label for r in runs)
            raise ConfigError(
                f"--reference {reference}: no column has {name} (columns: "
                f"{listed}); name one of their overrides, e.g. --reference {DEFAULT_REFERENCE}"
            )
        warnings.append(
            f"no column has {name}: no paired differences (choose the "
            "reference with --reference KEY=VALUE)"
        )
    return SeedStats(tuple(keys), spec, comparisons, warnings)

"""Probes: run a trained `BeyondTrackingNet` with one part taken away (issue 26).

A probe answers "does the trained model use this part?": evaluate the same checkpoint on
the same sequences as trained and with the part replaced, and compare the scores. Set one
with ``net.probe = NAME`` or, scoped, ``with probing(net, NAME): ...``; ``None`` (the
default) runs the network as trained. The network reads the setting in every call, so
`vo.evaluation.inference` and `vo.evaluation.streaming` need nothing else (``python -m vo.eval
probe=NAME`` sets it). No probe changes a parameter, the store decisions, or the state a
later call continues from (the real buffer is kept; only what the attention reads is
replaced).

A part that a network does not have is already taken away: on a tracking-only network
(memory ``none``) every probe leaves the output unchanged.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Protocol

from vo.errors import ConfigError

PROBES: dict[str, str] = {
    "integrated": (
        "absolute poses = the network's own tracker's relative poses integrated "
        "(the refiner's output is not used)"
    ),
    "no_memory": "the memory slots the attention reads replaced by zeros (mask kept)",
    "shuffled_memory": (
        "each batch item reads the memory slots of the next batch item (item b gets b+1 "
        "mod B; mask kept): states of other views; needs a batch of at least 2"
    ),
    "no_observation": "the refiner's observation X_t replaced by zeros before the attention",
}
"""Probe names and what each replaces."""


AS_TRAINED = "none"
"""The name of no probe in a config (``vo.eval``'s ``probe=none``), the same as ``None``."""


def check_probe(name: str | None) -> str | None:
    """``name`` itself if it is a probe of `PROBES`; ``None`` for ``None`` or `AS_TRAINED`.

    Raises:
        ConfigError: any other value, listing the choices.
    """
    if name is None or name == AS_TRAINED:
        return None
    if isinstance(name, str) and name in PROBES:
        return name
    choices = "; ".join(
        f"{key}: {text}" for key, text in {AS_TRAINED: "as trained", **PROBES}.items()
    )
    raise ConfigError(f"probe={name!r}: expected null (the model as trained) or one of {choices}")


class Probed(Protocol):
    """What `probing` needs: a ``probe`` attribute (`BeyondTrackingNet` has one)."""

    probe: str | None


@contextmanager
def probing(net: Probed, name: str | None) -> Iterator[Probed]:
    """Run ``net`` with probe ``name`` inside the block; the previous setting is restored
    after it, also when it raises.

    Raises:
        ConfigError: ``name`` is not ``None`` nor a probe of `PROBES`.
    """
    previous = net.probe
    net.probe = check_probe(name)
    try:
        yield net
    finally:
        net.probe = previous

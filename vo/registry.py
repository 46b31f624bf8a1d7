"""Plugin registries: encoders, trackers, memory policies, attention, losses and datasets.

A plugin registers under a short name with a one-line description and is built from a
config mapping that holds ``name`` plus the plugin's keyword arguments. Configs can only
name what a registry holds: there is no import-path escape hatch (``_target_``), so a YAML
file can never make the code call an arbitrary callable.
"""

from __future__ import annotations

import difflib
import importlib
import inspect
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from vo.errors import ConfigError

T = TypeVar("T", bound=Callable[..., Any])


@dataclass(frozen=True)
class Plugin:
    """One registered plugin: its short name, description and factory."""

    name: str
    description: str
    factory: Callable[..., Any]


class Registry(Generic[T]):
    """A name -> factory table for one kind of plugin.

    Args:
        kind: what the plugins are, used in messages (``"encoder"``).
        modules: modules that register this kind's plugins on import; imported on first
            lookup so that ``Registry.build`` works without the caller importing them.
        plural: ``kind`` in the plural where adding an ``s`` is wrong (``"memory policies"``).
    """

    def __init__(self, kind: str, modules: tuple[str, ...] = (), plural: str | None = None) -> None:
        self.kind = kind
        self.plural = plural or f"{kind}s"
        self._modules = modules
        self._plugins: dict[str, Plugin] = {}
        self._loaded = False

    def register(self, name: str, description: str) -> Callable[[T], T]:
        """Decorator registering ``factory`` under ``name``; names are unique per registry."""

        def decorator(factory: T) -> T:
            if name in self._plugins and self._plugins[name].factory is not factory:
                raise ValueError(f"{self.kind} plugin {name!r} is already registered")
            self._plugins[name] = Plugin(name, description, factory)
            return factory

        return decorator

    def _load(self) -> None:
        if not self._loaded:
            self._loaded = True
            for module in self._modules:
                importlib.import_module(module)

    def names(self) -> list[str]:
        """Registered names, sorted."""
        self._load()
        return sorted(self._plugins)

    def __iter__(self) -> Iterator[Plugin]:
        self._load()
        return iter(sorted(self._plugins.values(), key=lambda p: p.name))

    def __contains__(self, name: object) -> bool:
        self._load()
        return name in self._plugins

    def get(self, name: str) -> Plugin:
        """The plugin registered as ``name``; unknown names list the choices and closest match."""
        self._load()
        if name not in self._plugins:
            close = difflib.get_close_matches(str(name), list(self._plugins), n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise ConfigError(
                f"unknown {self.kind} {name!r}. Registered {self.plural}: "
                f"{', '.join(self.names())}.{hint}"
            )
        return self._plugins[name]

    def build(self, cfg: Mapping[str, Any], **extra: Any) -> Any:
        """Build a plugin from ``cfg`` (``name`` plus keyword arguments) and ``extra`` kwargs."""
        if "name" not in cfg:
            raise ConfigError(f"a {self.kind} config needs a 'name' key; got keys {sorted(cfg)}")
        kwargs = {k: v for k, v in cfg.items() if k != "name"}
        plugin = self.get(str(cfg["name"]))
        # Check the keys against the signature instead of catching TypeError from the call,
        # which would also turn bugs inside the plugin into "bad arguments".
        signature = inspect.signature(plugin.factory)
        try:
            signature.bind(**kwargs, **extra)
        except TypeError as err:
            accepted = [p for p in signature.parameters if p not in extra]
            raise ConfigError(
                f"{self.kind} {plugin.name!r}: bad arguments {kwargs}: {err}; it accepts {accepted}"
            ) from err
        return plugin.factory(**kwargs, **extra)


ENCODERS: Registry[Any] = Registry("encoder", ("vo.models.encoders",))
TRACKERS: Registry[Any] = Registry("tracker", ("vo.models.tracker", "vo.models.lstm_tracker"))
MEMORY_POLICIES: Registry[Any] = Registry(
    "memory policy", ("vo.models.memory",), plural="memory policies"
)
ATTENTIONS: Registry[Any] = Registry("attention", ("vo.models.attention",))
LOSSES: Registry[Any] = Registry("loss", ("vo.losses",), plural="losses")
DATASETS: Registry[Any] = Registry("dataset", ("vo.data.datasets",))

REGISTRIES: dict[str, Registry[Any]] = {
    "encoder": ENCODERS,
    "tracker": TRACKERS,
    "memory": MEMORY_POLICIES,
    "attention": ATTENTIONS,
    "loss": LOSSES,
    "dataset": DATASETS,
}

"""Plugin registries: encoders, trackers, memory policies, attention, losses, datasets,
loggers and pose-file formats.

A plugin registers under a short name with a one-line description: the class itself, or one
factory function where the class needs arguments that are not the config's (a logger gets
the run's name). It is built from a config mapping that holds ``name`` plus the plugin's
keyword arguments (`Registry.build`), or from a name and a mapping of arguments where the
name is a config key (`Registry.create`: ``logger.<name>``). Configs can only name what a
registry holds: there is no import-path escape hatch (``_target_``), so a YAML file can never
make the code call an arbitrary callable. An unknown name is one error everywhere: it lists
the registered names and the closest match.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any, Generic, NamedTuple, TypeVar

from vo.errors import ConfigError

T = TypeVar("T", bound=Callable[..., Any])


def accepted_keys(factory: Callable[..., Any], supplied: Iterable[str] = ()) -> list[str]:
    """The keyword arguments a config may give ``factory``: its signature's parameters, in
    order, less ``supplied`` (those its caller passes itself)."""
    skip = set(supplied)
    return [p for p in inspect.signature(factory).parameters if p not in skip]


def check_keys(
    factory: Callable[..., Any],
    cfg: Mapping[str, Any],
    where: str,
    supplied: Iterable[str] = (),
    hint: str = "",
) -> None:
    """Raise `ConfigError` naming config section ``where`` if ``cfg`` has keys that
    ``factory``'s signature does not take (`accepted_keys`), with what it takes and
    ``hint``. Checking the keys, rather than catching TypeError from the call, keeps a bug
    inside ``factory`` from reading as a bad config."""
    accepted = accepted_keys(factory, supplied)
    unknown = sorted(set(cfg) - set(accepted))
    if unknown:
        raise ConfigError(
            f"{where} has unknown key(s) {unknown}; expected some of {accepted}{hint}"
        )


class Plugin(NamedTuple):
    """One registered plugin: its short name, description and factory (a class, whose
    ``__init__`` takes the config's arguments, or a function)."""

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
        """Decorator registering ``factory`` (a class or a function) under ``name``; names are
        unique per registry. Returns ``factory`` unchanged."""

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

    def get(self, name: str, where: str | None = None) -> Plugin:
        """The plugin registered as ``name``.

        Args:
            name: the registered name.
            where: the config key that gave ``name`` (``"logger.tensorbord"``), named first in
                the error.

        Raises:
            ConfigError: unknown ``name``; the message lists the registered names and the
                closest one.
        """
        self._load()
        if name not in self._plugins:
            # Imported here: only an unknown name needs it, and pose files are read by the
            # metrics command, which starts faster without it.
            import difflib

            close = difflib.get_close_matches(str(name), list(self._plugins), n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            prefix = f"{where}: " if where else ""
            raise ConfigError(
                f"{prefix}unknown {self.kind} {name!r}. Registered {self.plural}: "
                f"{', '.join(self.names())}.{hint}"
            )
        return self._plugins[name]

    def build(self, cfg: Mapping[str, Any], **extra: Any) -> Any:
        """Build a plugin from ``cfg`` (``name`` plus keyword arguments) and ``extra`` kwargs."""
        if "name" not in cfg:
            raise ConfigError(f"a {self.kind} config needs a 'name' key; got keys {sorted(cfg)}")
        return self.create(str(cfg["name"]), {k: v for k, v in cfg.items() if k != "name"}, **extra)

    def create(
        self, name: str, kwargs: Mapping[str, Any], /, where: str | None = None, **extra: Any
    ) -> Any:
        """Build plugin ``name`` with the config's ``kwargs`` and the caller's ``extra`` kwargs.

        Args:
            name: the registered name.
            kwargs: the plugin's arguments from the config.
            where: the config key that gave ``name``, for the unknown-name error (`get`).
            extra: arguments the caller adds (a tracker's ``in_channels``), not the config's.

        Raises:
            ConfigError: unknown ``name`` (`get`), or ``kwargs`` that the plugin's signature
                does not accept (the message lists what it accepts).
        """
        plugin = self.get(name, where)
        kwargs = dict(kwargs)
        # Bound, not just checked with `check_keys`: a missing argument is a config error too.
        try:
            inspect.signature(plugin.factory).bind(**kwargs, **extra)
        except TypeError as err:
            accepted = accepted_keys(plugin.factory, extra)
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
LOSSES: Registry[Any] = Registry("loss", ("vo.training.losses",), plural="losses")
DATASETS: Registry[Any] = Registry(
    "dataset", ("vo.data.kitti", "vo.data.tum", "vo.data.video", "vo.data.datasets")
)
LOGGERS: Registry[Any] = Registry("logger", ("vo.training.callbacks",))
POSE_FORMATS: Registry[Any] = Registry("pose format", ("vo.geometry.posefile",))

REGISTRIES: dict[str, Registry[Any]] = {
    "encoder": ENCODERS,
    "tracker": TRACKERS,
    "memory": MEMORY_POLICIES,
    "attention": ATTENTIONS,
    "loss": LOSSES,
    "dataset": DATASETS,
}
"""The registries of the model, loss and data config groups, by config group: what
``python -m vo.plugins`` lists (loggers and pose formats are not config groups' plugins)."""

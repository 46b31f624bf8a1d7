"""`python -m vo.plugins` and the registry's error for unknown names."""

from __future__ import annotations

import inspect

import pytest

from tests.commands import run_python
from vo.errors import ConfigError
from vo.registry import ATTENTIONS, ENCODERS, REGISTRIES, Registry, accepted_keys, check_keys


def test_cli_lists_every_registry_and_plugin() -> None:
    proc = run_python(["-m", "vo.plugins"])
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    for group, registry in REGISTRIES.items():
        assert f"{group} ({registry.kind}):" in out
        for plugin in registry:
            assert plugin.name in out and plugin.description in out
    for name in ("flownets", "convlstm", "parallax", "spatial_temporal", "paper", "kitti"):
        assert name in out


def test_unknown_name_lists_names_and_closest_match() -> None:
    with pytest.raises(
        ConfigError, match=r"unknown encoder 'flownet'.*flownets, light.*'flownets'"
    ):
        ENCODERS.build({"name": "flownet"})


def test_registry_refuses_duplicates_and_configs_without_name() -> None:
    registry: Registry[object] = Registry("thing")
    registry.register("a", "first")(dict)
    with pytest.raises(ValueError, match="already registered"):
        registry.register("a", "second")(list)
    with pytest.raises(ConfigError, match="needs a 'name' key"):
        registry.build({"width": 1})


def test_check_keys_names_the_section_the_unknown_keys_and_what_the_factory_takes() -> None:
    def factory(channels: int, width: float = 1.0, scale: float = 1.0) -> None: ...

    assert accepted_keys(factory, supplied=("channels",)) == ["width", "scale"]
    check_keys(factory, {"width": 2.0}, "model.x", supplied=("channels",))
    with pytest.raises(
        ConfigError,
        match=r"model.x has unknown key\(s\) \['channels', 'widht'\]; "
        r"expected some of \['width', 'scale'\] \(try width\)",
    ):
        check_keys(factory, {"widht": 2.0, "channels": 3}, "model.x", ("channels",), " (try width)")


def test_every_config_group_plugin_declares_its_arguments() -> None:
    # A plugin whose signature takes *args or **kwargs (an nn.Module without its own
    # __init__) passes any config key through the registry's check, then fails in the call.
    for group, registry in REGISTRIES.items():
        for plugin in registry:
            kinds = {p.kind for p in inspect.signature(plugin.factory).parameters.values()}
            assert not kinds & {inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD}, (
                f"{group} {plugin.name!r}: {inspect.signature(plugin.factory)}"
            )


def test_an_unknown_key_of_a_plugin_without_arguments_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match=r"attention 'average': bad arguments \{'bogus': 1\}"):
        ATTENTIONS.build({"name": "average", "bogus": 1})

"""The registries' words: plurals in the unknown-name error, and the plugin listing."""

from __future__ import annotations

import pytest

from vo.errors import ConfigError
from vo.plugins import describe
from vo.registry import LOSSES, MEMORY_POLICIES, Registry


def test_unknown_memory_policy_lists_the_memory_policies() -> None:
    with pytest.raises(ConfigError) as err:
        MEMORY_POLICIES.get("paralax")
    assert str(err.value) == (
        "unknown memory policy 'paralax'. Registered memory policies: all, interval, none, "
        "parallax. Did you mean 'parallax'?"
    )


def test_unknown_loss_lists_the_losses() -> None:
    with pytest.raises(ConfigError, match=r"Registered losses: geodesic, paper, uncertainty\."):
        LOSSES.get("nope")


def test_plural_defaults_to_an_s() -> None:
    registry: Registry[object] = Registry("thing")
    registry.register("a", "first")(dict)
    with pytest.raises(ConfigError, match=r"^unknown thing 'b'\. Registered things: a\.$"):
        registry.get("b")


def test_plugin_listing_has_no_misspelt_plurals() -> None:
    text = describe()
    assert "memory (memory policy):\n  all " in text
    for wrong in ("policys", "losss"):
        assert wrong not in text

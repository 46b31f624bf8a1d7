"""The registries' words: plurals in the unknown-name error (the same for every registry,
pose formats included), the config key it names, and the plugin listing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vo.errors import ConfigError
from vo.geometry.posefile import read_trajectory, write_trajectory
from vo.geometry.trajectory import Trajectory
from vo.plugins import describe
from vo.registry import LOSSES, MEMORY_POLICIES, POSE_FORMATS, Registry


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


def test_unknown_name_can_name_the_config_key() -> None:
    registry: Registry[object] = Registry("thing")

    @registry.register("alpha", "first")
    class Alpha:
        def __init__(self, x: int, scale: float = 1.0) -> None:
            self.value = x * scale

    with pytest.raises(ConfigError) as err:
        registry.create("alpah", {}, where="things.alpah")
    assert str(err.value) == (
        "things.alpah: unknown thing 'alpah'. Registered things: alpha. Did you mean 'alpha'?"
    )
    # A registered class is built from the config's arguments and the caller's extras ...
    alpha = registry.create("alpha", {"x": 2}, where="things.alpha", scale=1.5)
    assert isinstance(alpha, Alpha) and alpha.value == 3.0
    # ... and arguments its __init__ lacks are named with what it accepts (not "self").
    with pytest.raises(ConfigError, match=r"thing 'alpha': bad arguments \{'y': 1\}.*\['x'\]"):
        registry.create("alpha", {"y": 1}, scale=1.0)


def test_unknown_pose_format_lists_the_formats_and_the_closest(tmp_path: Path) -> None:
    assert POSE_FORMATS.names() == ["kitti", "tum"]
    message = (
        "unknown pose format 'kiti'. Registered pose formats: kitti, tum. Did you mean 'kitti'?"
    )
    with pytest.raises(ConfigError) as err:
        read_trajectory(tmp_path / "00.txt", "kiti")
    assert str(err.value) == message
    with pytest.raises(ConfigError) as err:
        write_trajectory(tmp_path / "00.txt", "kiti", Trajectory(np.eye(4)[None]))
    assert str(err.value) == message
    assert not (tmp_path / "00.txt").exists()


def test_plugin_listing_has_no_misspelt_plurals() -> None:
    text = describe()
    assert "memory (memory policy):\n  all " in text
    for wrong in ("policys", "losss"):
        assert wrong not in text

"""Memory policies and the FIFO buffer on hand-computed pose sequences."""

from __future__ import annotations

import math

import pytest
import torch

from vo.errors import ConfigError
from vo.geometry.lie import vec_to_pose
from vo.models.memory import MemoryState, empty_memory
from vo.registry import MEMORY_POLICIES

C, H, W = 2, 1, 1


def run_policy(policy, increments: torch.Tensor) -> tuple[list[list[bool]], MemoryState]:
    """Feed per-item pose increments ``(B, K, 6)``; step ``k`` stores a map filled with ``k``."""
    b, k = increments.shape[:2]
    feature = torch.zeros(b, C, H, W, dtype=torch.float64)
    memory = empty_memory(feature, policy.slots)
    pose = torch.eye(4, dtype=torch.float64).expand(b, 4, 4)
    decisions = []
    for step in range(k):
        pose = pose @ vec_to_pose(increments[:, step])
        memory, stored = policy.step(memory, torch.full_like(feature, float(step)), pose)
        decisions.append(stored.tolist())
    return [list(col) for col in zip(*decisions, strict=True)], memory


def increments(*per_item: tuple[float, float]) -> torch.Tensor:
    """Five steps per item of ``(metres along x, radians about y)`` each."""
    rows = [[[dx, 0, 0, 0, dr, 0]] * 5 for dx, dr in per_item]
    return torch.tensor(rows, dtype=torch.float64)


def stored_steps(memory: MemoryState, item: int) -> list[int]:
    """Steps held in the valid slots of ``item``, oldest first."""
    values = memory.slots[item, :, 0, 0, 0][memory.mask[item]]
    return [int(v) for v in values]


def test_parallax_any_stores_the_hand_computed_steps_per_batch_item() -> None:
    policy = MEMORY_POLICIES.build(
        {"name": "parallax", "theta_rot": 0.005, "theta_trans": 0.5, "mode": "any", "slots": 8}
    )
    # item 0: 0.3 m a step -> distances to the last stored 0.3 (no), 0.6 (store), ...
    # item 1: 0.006 rad a step -> every step passes the rotation threshold.
    # item 2: 0.003 rad a step -> 0.003 (no), 0.006 (store), 0.003 (no), 0.006 (store).
    # item 3: standing still -> only the first step (always stored).
    moves = increments((0.3, 0.0), (0.0, 0.006), (0.0, 0.003), (0.0, 0.0))
    decisions, memory = run_policy(policy, moves)
    assert decisions == [
        [True, False, True, False, True],
        [True, True, True, True, True],
        [True, False, True, False, True],
        [True, False, False, False, False],
    ]
    assert stored_steps(memory, 0) == [0, 2, 4]
    assert stored_steps(memory, 1) == [0, 1, 2, 3, 4]
    assert stored_steps(memory, 3) == [0]
    assert memory.mask.sum(-1).tolist() == [3, 5, 3, 1]
    # The pose of the newest slot is the accumulated pose at that step (item 0: step 4, 1.5 m).
    assert float(memory.pose[0, 0, 3]) == pytest.approx(1.5)


def test_parallax_all_needs_both_thresholds() -> None:
    policy = MEMORY_POLICIES.build(
        {"name": "parallax", "theta_rot": 0.005, "theta_trans": 0.5, "mode": "all", "slots": 8}
    )
    # item 0 translates only; item 1 translates 0.6 m (always enough) and rotates 0.003 rad.
    decisions, _ = run_policy(policy, increments((0.3, 0.0), (0.6, 0.003)))
    assert decisions == [[True, False, False, False, False], [True, False, True, False, True]]
    any_policy = MEMORY_POLICIES.build(
        {"name": "parallax", "theta_rot": 0.005, "theta_trans": 0.5, "mode": "any", "slots": 8}
    )
    decisions, _ = run_policy(any_policy, increments((0.6, 0.003)))
    assert decisions == [[True] * 5]


def test_parallax_distance_is_the_relative_rotation_angle() -> None:
    policy = MEMORY_POLICIES.build(
        {"name": "parallax", "theta_rot": 0.1, "theta_trans": 1.0, "mode": "any", "slots": 2}
    )
    feature = torch.zeros(1, C, H, W, dtype=torch.float64)
    memory = empty_memory(feature, 2)
    stored_at = vec_to_pose(torch.tensor([[5.0, 0, 0, 0, 0, 1.0]], dtype=torch.float64))
    memory, _ = policy.step(memory, feature, stored_at)
    # Rotating about z by 1.0 + 0.08 rad from the stored pose: 0.08 rad apart, 0 m.
    now = stored_at @ vec_to_pose(torch.tensor([[0, 0, 0, 0, 0, 0.08]], dtype=torch.float64))
    rot, trans = policy.distances(now, memory)
    assert float(rot) == pytest.approx(0.08, abs=1e-12)
    assert float(trans) == pytest.approx(0.0, abs=1e-12)
    assert not bool(policy.wants(now, memory)[0])


def test_fifo_eviction_keeps_the_newest_slots_in_order() -> None:
    policy = MEMORY_POLICIES.build({"name": "all", "slots": 3})
    decisions, memory = run_policy(policy, increments((0.0, 0.0), (0.0, 0.0)))
    assert decisions == [[True] * 5] * 2
    assert stored_steps(memory, 0) == [2, 3, 4]
    assert memory.mask.all()
    # Partly filled: valid slots are a suffix, newest last.
    _, partial = run_policy(policy, increments((0.0, 0.0))[:, :2])
    assert partial.mask.tolist() == [[False, True, True]]
    assert stored_steps(partial, 0) == [0, 1]


def test_fifo_with_parallax_evicts_per_item() -> None:
    policy = MEMORY_POLICIES.build(
        {"name": "parallax", "theta_rot": 0.005, "theta_trans": 0.5, "mode": "any", "slots": 2}
    )
    _, memory = run_policy(policy, increments((0.3, 0.0), (0.0, 0.006), (0.0, 0.0)))
    assert stored_steps(memory, 0) == [2, 4]
    assert stored_steps(memory, 1) == [3, 4]
    assert stored_steps(memory, 2) == [0]


@pytest.mark.parametrize(
    ("every", "expected"), [(1, [1, 1, 1, 1, 1]), (2, [1, 0, 1, 0, 1]), (3, [1, 0, 0, 1, 0])]
)
def test_interval_policy(every: int, expected: list[int]) -> None:
    policy = MEMORY_POLICIES.build({"name": "interval", "every": every, "slots": 5})
    decisions, _ = run_policy(policy, increments((0.0, 0.0)))
    assert decisions == [[bool(e) for e in expected]]


def test_first_step_is_stored_even_with_unreachable_thresholds() -> None:
    policy = MEMORY_POLICIES.build(
        {"name": "parallax", "theta_rot": math.pi, "theta_trans": 1e9, "mode": "all", "slots": 4}
    )
    decisions, _ = run_policy(policy, increments((0.3, 0.01)))
    assert decisions == [[True, False, False, False, False]]


def test_stored_states_keep_their_gradient_and_poses_are_detached() -> None:
    policy = MEMORY_POLICIES.build({"name": "all", "slots": 2})
    feature = torch.ones(1, C, H, W, requires_grad=True)
    pose = torch.eye(4).expand(1, 4, 4).clone().requires_grad_(True)
    memory, _ = policy.step(empty_memory(feature.detach(), 2), feature * 2, pose)
    memory.slots.sum().backward()
    assert torch.equal(feature.grad, torch.full_like(feature, 2.0))
    assert not memory.pose.requires_grad


def test_none_policy_has_no_slots() -> None:
    assert MEMORY_POLICIES.build({"name": "none"}).slots == 0


@pytest.mark.parametrize(
    ("cfg", "message"),
    [
        (
            {"name": "parallax", "theta_rot": 0.1, "theta_trans": 0.1, "mode": "both", "slots": 3},
            "mode='both'",
        ),
        (
            {"name": "parallax", "theta_rot": -0.1, "theta_trans": 0.1, "slots": 3},
            r"theta_rot=-0.1.*rad",
        ),
        ({"name": "parallax", "theta_rot": 0.1, "theta_trans": 0.1, "slots": 0}, "slots=0"),
        ({"name": "interval", "every": 0, "slots": 3}, "every=0"),
        ({"name": "paralax", "slots": 3}, "Did you mean 'parallax'"),
    ],
)
def test_bad_memory_configs_are_clear_errors(cfg: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        MEMORY_POLICIES.build(cfg)


def test_build_runs_the_policy_over_the_whole_window_in_order() -> None:
    # The window scope's buffer: parallax over the same hand-computed motions as above, in
    # one call; it equals stepping the policy, decisions and buffer alike.
    policy = MEMORY_POLICIES.build(
        {"name": "parallax", "theta_rot": 1.0, "theta_trans": 0.5, "slots": 3, "scope": "window"}
    )
    motion = increments((0.2, 0.0), (0.6, 0.0))
    stepped, stepped_memory = run_policy(policy, motion)
    feature = torch.zeros(2, C, H, W, dtype=torch.float64)
    poses = torch.stack(
        [torch.linalg.matrix_power(vec_to_pose(motion[:, 0]), k + 1) for k in range(5)], 1
    )
    features = torch.arange(5, dtype=torch.float64).view(1, 5, 1, 1, 1).expand(2, 5, C, H, W)
    memory, stores = policy.build(empty_memory(feature, 3), features, poses)
    # Item 0 moves 0.2 m a step: stores at 0 (first), 3 (0.6 m since 0); item 1 every step,
    # FIFO keeps the newest three.
    assert (
        stores.tolist()
        == stepped
        == [
            [True, False, False, True, False],
            [True, True, True, True, True],
        ]
    )
    assert stored_steps(memory, 0) == [0, 3] and stored_steps(memory, 1) == [2, 3, 4]
    assert torch.equal(memory.mask, stepped_memory.mask)
    assert torch.equal(memory.slots, stepped_memory.slots)

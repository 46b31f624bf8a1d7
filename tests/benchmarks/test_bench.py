"""``tools/bench.py``: the quick run prints valid JSON records with every field; bad options
are clear errors. No timing is asserted: only what the records contain and what the
benchmarks establish that is not a timing (the streaming state stays the same size)."""

from __future__ import annotations

import importlib.util
import json
from types import ModuleType
from typing import Any

import pytest
import torch

from benchmarks.harness import RunOptions, Timing, autocast, time_work
from benchmarks.model import bench_model, build_case, model_cases
from benchmarks.precision import PRECISIONS, intra_op_threads
from benchmarks.profile import PARTS, PROFILED_STEPS, run_profiles
from benchmarks.runner import ORDER, SECTIONS, parse_sections
from benchmarks.streaming import state_bytes
from tests.commands import REPO, run_python
from vo.errors import ConfigError
from vo.models.memory import MemoryState
from vo.models.network import NetworkState

ENV = {"torch", "device", "threads", "cpu_count", "load_1min"}
TIMING = {"median_ms", "min_ms", "max_ms", "repeats", "warmup"}
OPTIONS = {"device", "bf16", "channels_last", "compile", "quick"}
MODEL = {
    "params", "step", "steps_per_s", "train_frames_per_s", "train_windows_per_s", "infer",
    "infer_frames_per_s", "parts", "parts_sum_ms", "glue_ms", "gflop_step",
    "achieved_gflop_per_s", "flop_counter",
}  # fmt: skip
PART = {"forward", "backward", "ms", "share_of_step", "gflop", "achieved_gflop_per_s"}
TARGETS = {
    "full_step_ms", "tracking_step_ms", "full_over_tracking", "full_over_tracking_of_minima",
    "full_over_tracking_target", "full_over_tracking_met", "memory_attention_share",
    "memory_attention_target", "memory_attention_met", "targets_apply_to",
}  # fmt: skip
LOADER = {"batch_ms", "first_batch_ms", "windows_per_s", "frames_per_s"}
FRAMES = {"run_ms", "windows_per_s", "frames_per_s", "cache_build_frames_per_s"}
VS_MODEL = {
    "data_windows_per_s", "data_frames_per_s", "model_full_windows_per_s",
    "model_full_frames_per_s", "model_tracking_windows_per_s", "model_from", "ratio_vs_full",
    "ratio_vs_tracking", "target", "met",
}  # fmt: skip
STREAM = {
    "frames", "late_over_early", "target", "met", "ms_per_frame_at_20", "memory_at_20",
    "ms_per_frame_at_60", "memory_at_60", "state_bytes_flat",
}  # fmt: skip
METRIC = {"ours", "reference_timing", "speedup", "target", "met"}
METRIC_CLI = {
    "wall", "cpu", "baseline_wall", "baseline_cpu", "ratio_wall", "ratio_cpu", "target", "met",
}  # fmt: skip
SYNTHETIC = {"what", "layout", "size", "frames", "frames_per_s", "seconds"}


@pytest.fixture(scope="module")
def records() -> list[dict[str, Any]]:
    """Every record of one quick run of all sections (one thread: the cores are shared)."""
    done = run_python(["tools/bench.py", "--quick", "--threads", "1"])
    assert done.returncode == 0, done.stderr[-3000:]
    lines = done.stdout.splitlines()
    assert lines, done.stderr[-3000:]
    parsed = []
    for line in lines:
        record = json.loads(line)  # every stdout line is one JSON object
        assert isinstance(record, dict), line
        parsed.append(record)
    return parsed


def _by_prefix(records: list[dict[str, Any]], prefix: str) -> list[dict[str, Any]]:
    return [r for r in records if r["bench"] == prefix or r["bench"].startswith(prefix + "/")]


def records_by(records: list[dict[str, Any]], name: str) -> dict[str, Any]:
    """The one record called ``name``."""
    (record,) = [r for r in records if r["bench"] == name]
    return record


def _has(record: dict[str, Any], fields: set[str]) -> None:
    missing = fields - set(record)
    assert not missing, f"{record['bench']} lacks {sorted(missing)}"


def _section(
    records: list[dict[str, Any]], prefix: str, names: list[str], fields: set[str]
) -> list[dict[str, Any]]:
    """The records of ``prefix``: exactly ``names`` in this order, each with ``fields``."""
    found = _by_prefix(records, prefix)
    assert [r["bench"] for r in found] == names
    for record in found:
        _has(record, fields)
    return found


def _unless_skipped(records: list[dict[str, Any]], prefix: str) -> None:
    """Skip the test when the section ``prefix`` skipped itself (real data or evo absent);
    its one record must then say what to set or install."""
    first = _by_prefix(records, prefix)[0]
    if "skipped" in first:
        assert len(_by_prefix(records, prefix)) == 1
        assert "set VO_SHARED_DATA" in first["skipped"] or "pip install" in first["skipped"]
        pytest.skip(f"the {prefix} benchmark skipped itself: {first['skipped']}")


def _timing(value: dict[str, Any]) -> None:
    assert set(value) == TIMING
    assert value["min_ms"] <= value["median_ms"] <= value["max_ms"]


@pytest.mark.slow
def test_every_section_reports_with_its_config_and_machine(records: list[dict]) -> None:
    sections = {r["bench"].split("/")[0].split(".")[0] for r in records}
    assert sections == set(ORDER) == set(SECTIONS.names())
    for record in records:
        if "skipped" in record:
            continue
        _has(record, {"bench", "config", "env"})
        assert set(record["env"]) == ENV and record["env"]["threads"] == 1
        assert record["config"]["options"] == RunOptions(quick=True).record()
        assert set(record["config"]["options"]) == OPTIONS


@pytest.mark.slow
def test_model_records_have_the_step_the_stages_and_flops(records: list[dict]) -> None:
    models = _section(records, "model", ["model/default/full", "model/default/tracking"], MODEL)
    for record in models:
        config = record["config"]
        assert (config["image"], config["seq_len"], config["batch"]) == ([64, 128], 3, 2)
        _timing(record["step"])
        _timing(record["infer"])
        tracking = record["bench"].endswith("tracking")
        stages = ["encoder", "tracker", "loss"]
        if not tracking:
            stages[2:2] = ["memory_attention", "refiner"]
        assert list(record["parts"]) == stages
        assert (config["model"]["memory"]["name"] == "none") == tracking
        for part in record["parts"].values():
            _has(part, PART)
            _timing(part["forward"])
            _timing(part["backward"])
        assert record["gflop_step"] > 0
        assert sum(p["gflop"] for p in record["parts"].values()) == pytest.approx(
            record["gflop_step"], abs=2e-3
        )
    (targets,) = _by_prefix(records, "model.targets")
    assert targets["bench"] == "model.targets/default"
    _has(targets, TARGETS)


@pytest.mark.slow
def test_precision_records_compare_every_variant_with_float32(records: list[dict]) -> None:
    names = ["precision/default/full", "precision/default/tracking"]
    for record in _section(records, "precision", names, {"precisions", "baseline", "fastest"}):
        assert record["baseline"] == "float32"
        assert list(record["precisions"]) == list(PRECISIONS)
        assert record["config"]["step"] == "forward+loss+backward+clip+adam"
        base = record["precisions"]["float32"]
        assert base["ratio_to_float32"] == 1.0 and base["paired_ratio_to_float32"] == 1.0
        for name, variant in record["precisions"].items():
            _timing(variant["step"])
            ms, base_ms = variant["step"]["median_ms"], base["step"]["median_ms"]
            ratio = ms / base_ms
            # The record's medians are rounded to 0.001 ms and its ratio, from the unrounded
            # ones, to 1e-4: a quick step of a few ms moves the recomputed ratio by more.
            rounding = 5e-5 + ratio * 5e-4 * (1 / ms + 1 / base_ms)
            assert variant["ratio_to_float32"] == pytest.approx(ratio, abs=rounding)
            # Same weights and batch: only the bf16 variants' first loss may differ.
            if not PRECISIONS[name].bf16:
                assert variant["first_loss"] == base["first_loss"]


def test_intra_op_threads_are_restored() -> None:
    before = torch.get_num_threads()
    with intra_op_threads(1):
        assert torch.get_num_threads() == 1
    with intra_op_threads(None):
        assert torch.get_num_threads() == before
    assert torch.get_num_threads() == before


@pytest.mark.slow
def test_profile_tables_name_every_part() -> None:
    text = run_profiles(RunOptions(quick=True))
    for case in ("default/full", "default/tracking"):
        assert f"== {case}: {PROFILED_STEPS} profiled steps" in text
    for part in PARTS:
        assert part in text
    assert "aten::" in text  # the operator table


@pytest.mark.slow
def test_data_records_compare_the_loaders_with_the_model(records: list[dict]) -> None:
    loaders = _section(
        records, "data.loader", ["data.loader/decoding", "data.loader/cached"], LOADER
    )
    for record in loaders:
        _timing(record["batch_ms"])
        assert record["config"]["num_workers"] == 2  # as conf/data/synthetic.yaml sets
    ratios = _section(
        records, "data.vs_model", ["data.vs_model/decoding", "data.vs_model/cached"], VS_MODEL
    )
    model = {r["bench"]: r for r in _by_prefix(records, "model")}
    for record, loader in zip(ratios, loaders, strict=True):
        assert record["model_from"] == "model section"
        full = model["model/default/full"]["train_windows_per_s"]
        assert record["ratio_vs_full"] == pytest.approx(loader["windows_per_s"] / full, rel=1e-2)


@pytest.mark.slow
def test_data_frames_records_of_the_real_kitti_frames(records: list[dict]) -> None:
    _unless_skipped(records, "data.frames")
    frames = ["data.frames/quick/decoding", "data.frames/quick/cached"]
    _section(records, "data.frames", frames, FRAMES)


@pytest.mark.slow
def test_streaming_records_and_a_state_of_constant_size(records: list[dict]) -> None:
    names = ["streaming/carry_state", "streaming/fresh_windows"]
    for record in _section(records, "streaming", names, STREAM):
        assert record["config"]["late_frame"] == 60
        early, late = record["memory_at_20"], record["memory_at_60"]
        assert {"state_bytes", "resident_mb", "peak_resident_mb"} == set(early) == set(late)
        # The state after 60 frames holds exactly as many bytes as after 20: it is bounded.
        assert early["state_bytes"] == late["state_bytes"] > 0 and record["state_bytes_flat"]


@pytest.mark.slow
def test_metric_records(records: list[dict]) -> None:
    _unless_skipped(records, "metrics")
    names = ["metrics/kitti_drift", "metrics/ate_sim3", "metrics/rpe_1_frame"]
    for record in _section(records, "metrics", names, METRIC):
        assert record["config"]["poses"] == 1200


@pytest.mark.slow
def test_metric_cli_records_share_one_interleaved_baseline(records: list[dict]) -> None:
    _unless_skipped(records, "metrics.cli")
    names = ["metrics.cli/kitti", "metrics.cli/ate", "metrics.cli/rpe"]
    for record in _section(records, "metrics.cli", names, METRIC_CLI):
        for key in ("wall", "cpu", "baseline_wall", "baseline_cpu"):
            _timing(record[key])
            assert record[key]["repeats"] == record["config"]["rounds"] == 3
        # One baseline serves every command: the runs are interleaved in one loop.
        assert record["baseline_wall"] == records_by(records, "metrics.cli/kitti")["baseline_wall"]
        ratio = record["wall"]["median_ms"] / record["baseline_wall"]["median_ms"]
        assert record["ratio_wall"] == pytest.approx(ratio, abs=1e-3)


@pytest.mark.slow
def test_synthetic_records(records: list[dict]) -> None:
    synthetic = _by_prefix(records, "synthetic")
    assert len(synthetic) == 6
    for record in synthetic:
        _has(record, SYNTHETIC)


def _tool() -> ModuleType:
    spec = importlib.util.spec_from_file_location("bench_tool", REPO / "tools" / "bench.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--only", "model,speed"], "--only 'model,speed': unknown benchmark section 'speed'"),
        (["--only", "metric"], "Registered benchmark sections: data, metrics, model,"),
        (["--only", "metric"], "Did you mean 'metrics'?"),
        (["--threads", "0"], "--threads 0: expected a positive number"),
        (["--device", "tpu"], "--device 'tpu': expected cpu or cuda"),
    ],
)
def test_bad_options_are_one_clear_error(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        _tool().main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without CUDA")
def test_cuda_without_a_gpu_says_so() -> None:
    with pytest.raises(ConfigError, match="CUDA is not available"):
        RunOptions(device="cuda").check()


def test_help_lists_every_section_with_its_description(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        _tool().main(["--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    for name in ORDER:
        assert f"{name:<10} {SECTIONS.get(name).description}" in text


def test_sections_run_in_their_fixed_order() -> None:
    assert ORDER == ("model", "precision", "data", "streaming", "recording", "metrics", "synthetic")
    assert parse_sections(None) == list(ORDER)
    assert parse_sections("metrics, model") == ["model", "metrics"]
    with pytest.raises(ConfigError, match="expected a comma-separated list"):
        parse_sections(",")


def test_time_work_warms_up_then_times_each_repeat() -> None:
    calls: list[int] = []
    timing = time_work(lambda: calls.append(1), repeats=3, device=torch.device("cpu"), warmup=2)
    assert len(calls) == 5 and (timing.repeats, timing.warmup) == (3, 2)
    stats = Timing.of([0.003, 0.001, 0.002], warmup=0)
    assert (stats.median_ms, stats.min_ms, stats.max_ms) == pytest.approx((2.0, 1.0, 3.0))
    with pytest.raises(ValueError, match="at least one run"):
        time_work(lambda: None, repeats=0, device=torch.device("cpu"))


def test_state_bytes_counts_every_tensor_of_a_stream_state() -> None:
    f32 = torch.float32
    state = NetworkState(
        last_image=torch.zeros(1, 3, 4, 5, dtype=f32),  # 60 floats
        pose=torch.zeros(1, 4, 4, dtype=torch.float64),  # 16 doubles
        tracker=(torch.zeros(1, 2, 3, 3), torch.zeros(1, 2, 3, 3)),  # 2 x 18 floats
        memory=MemoryState(
            torch.zeros(1, 4, 2, 3, 3),  # 72 floats
            torch.zeros(1, 4, dtype=torch.bool),  # 4 bytes
            torch.zeros(1, 4, 4),  # 16 floats
            torch.zeros(1, dtype=torch.long),  # 8 bytes
        ),
    )
    assert state_bytes(state) == 4 * (60 + 36 + 72 + 16) + 8 * 16 + 4 + 8
    assert state_bytes(None) == 0


@pytest.mark.slow
def test_bf16_and_channels_last_also_run_on_the_cpu() -> None:
    """The GPU options change the step (channels-last weights, bf16 forward), not only the
    record, and the model section runs with them."""
    options = RunOptions(bf16=True, channels_last=True, quick=True)
    case = model_cases(options)[0]
    net, _, inputs = build_case(case, options)
    conv = next(m for m in net.modules() if isinstance(m, torch.nn.Conv2d))
    assert conv.weight.is_contiguous(memory_format=torch.channels_last)
    with autocast(options):
        # The convolutions run in bf16; the pose vectors stay float32 (pose_head.regress).
        assert net.encode(inputs.images).dtype == torch.bfloat16
        assert net(inputs.images).rel.dtype == torch.float32
    assert net.encode(inputs.images).dtype == torch.float32
    records = list(bench_model(options))
    assert [r["bench"] for r in records] == [
        "model/default/full",
        "model/default/tracking",
        "model.targets/default",
    ]
    for record in records[:2]:
        assert record["config"]["options"] == options.record()
        _timing(record["step"])

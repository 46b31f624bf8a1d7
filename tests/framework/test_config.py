"""The config tree: every experiment composes to the intended plugins; bad values stop a run
at once with a message saying what to change."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from tests.tiny import compose_train
from vo.errors import ConfigError
from vo.training import config
from vo.training.config import (
    FIELDS,
    _present,
    cpu_bf16_flags,
    cpu_cost_warning,
    missing_keys,
    to_plain,
    validate,
)

EXPECTED = {
    # experiment: (memory, attention or None when no refiner, data)
    None: ("parallax", "spatial_temporal", "synthetic"),
    "full": ("parallax", "spatial_temporal", "synthetic"),
    "ablation_tracking": ("none", None, "synthetic"),
    "ablation_temp": ("parallax", "average", "synthetic"),
    "ablation_spat": ("parallax", "temporal", "synthetic"),
    "kitti_paper": ("parallax", "spatial_temporal", "kitti"),
    "tum_paper": ("parallax", "spatial_temporal", "tum"),
}


@pytest.mark.parametrize("experiment", list(EXPECTED))
def test_experiment_resolves_to_plugins(experiment: str | None, tmp_path: Path) -> None:
    overrides = [f"+experiment={experiment}"] if experiment else []
    cfg = compose_train([*overrides, "data.root=/data"], tmp_path)
    memory, attention, data = EXPECTED[experiment]
    assert cfg.data.name == data
    assert cfg.model.memory.name == memory
    if attention is not None:
        assert cfg.model.attention.name == attention
    assert cfg.model.encoder.name == "flownets"
    assert cfg.model.tracker.name == "convlstm"
    assert cfg.loss.name == "paper"
    OmegaConf.resolve(cfg)  # every interpolation resolves


def test_paper_settings(tmp_path: Path) -> None:
    kitti = compose_train(["+experiment=kitti_paper", "data.root=/data"], tmp_path)
    assert (kitti.data.height, kitti.data.width, kitti.data.seq_len) == (384, 1280, 11)
    assert kitti.model.encoder.width == 1.0
    assert kitti.loss.k == 100
    assert (kitti.model.memory.theta_rot, kitti.model.memory.theta_trans) == (0.005, 0.6)
    assert list(kitti.optim.betas) == [0.9, 0.99]
    assert (kitti.optim.lr, kitti.optim.weight_decay) == (1e-4, 4e-4)
    assert (kitti.optim.step_size, kitti.optim.gamma, kitti.trainer.max_steps) == (
        60000,
        0.5,
        150000,
    )
    assert list(kitti.data.train_sequences) == ["00", "02", "08", "09"]
    assert list(kitti.data.test_sequences) == ["03", "04", "05", "06", "07", "10"]
    tum = compose_train(["+experiment=tum_paper", "data.root=/data"], tmp_path)
    assert tum.loss.k == 1
    assert (tum.model.memory.theta_rot, tum.model.memory.theta_trans) == (0.01, 0.01)


def test_command_line_beats_variant(tmp_path: Path) -> None:
    cfg = compose_train(["+experiment=ablation_spat", "model/attention=average"], tmp_path)
    assert cfg.model.attention.name == "average"


def _check(overrides: list[str], tmp_path: Path) -> None:
    validate(to_plain(compose_train(overrides, tmp_path)))


def test_default_config_is_valid(tmp_path: Path) -> None:
    _check([], tmp_path)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["data.seq_len=1"], "data.seq_len=1: a window needs at least 2 frames"),
        (["optim.lr=-0.001"], "optim.lr=-0.001: the learning rate must be positive"),
        (["model.encoder.name=flownetz"], "unknown encoder 'flownetz'"),
        (["model.memory.name=paralax"], "Did you mean 'parallax'?"),
        (["loss.name=nope"], "Choose one with loss=<name>"),
        (["data=kitti", "data.root=/no/such/kitti"], "data.root='/no/such/kitti' does not exist"),
        (["optim.gamma=2"], "optim.gamma=2"),
        (["nonfinite_loss=ignore"], "expected 'raise' or 'skip'"),
    ],
)
def test_config_errors(overrides: list[str], message: str, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace("?", r"\?")):
        _check(overrides, tmp_path)


def test_unknown_plugin_lists_choices(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as err:
        _check(["model.attention.name=spatial"], tmp_path)
    for name in ("spatial_temporal", "temporal", "average"):
        assert name in str(err.value)


# Wrong types are named before anything compares them ---------------------------------------


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["trainer.max_steps=abc"], "trainer.max_steps='abc' is not an integer; set "
         "trainer.max_steps to an integer >= -1"),
        (["trainer.max_steps=1.5"], "trainer.max_steps=1.5 is not an integer"),
        (["trainer.max_steps=true"], "trainer.max_steps=True is not an integer"),
        (["trainer.gradient_clip_val=abc"], "trainer.gradient_clip_val='abc' is not a number; "
         "set trainer.gradient_clip_val to a number >= 0, or null (no clipping)"),
        (["trainer.log_every_n_steps=0"], "trainer.log_every_n_steps=0: a logging period"),
        (["trainer.val_check_interval=abc"], "trainer.val_check_interval='abc': expected an "
         "integer >= 1 (training batches), a number in (0, 1]"),
        (["trainer.val_check_interval=1.5"], "trainer.val_check_interval=1.5: expected"),
        (["trainer.enable_progress_bar=maybe"], "trainer.enable_progress_bar='maybe' is not a "
         "boolean; set trainer.enable_progress_bar to true or false"),
        (["trainer.deterministic=sometimes"], "expected true, false, 'warn' or null"),
        (["optim.lr=abc"], "optim.lr='abc' is not a number; set optim.lr to a number > 0"),
        (["optim.lr=0"], "optim.lr=0: the learning rate must be positive"),
        (["optim.weight_decay=abc"], "optim.weight_decay='abc' is not a number"),
        (
            ["callbacks.weight_watch.threshold=0"],
            "callbacks.weight_watch.threshold=0: a weight magnitude below which a network part "
            "counts as collapsed",
        ),
        (
            ["callbacks.freeze_batch_norm_at=-5"],
            "callbacks.freeze_batch_norm_at=-5: the optimiser step from which BatchNorm "
            "statistics are frozen; set callbacks.freeze_batch_norm_at to an integer >= 0, or "
            "null (never)",
        ),
        (
            ["callbacks.freeze_batch_norm_at=5", "trainer=ddp", "trainer.sync_batchnorm=true"],
            "trainer.sync_batchnorm=true would replace the BatchNorm layers that "
            "callbacks.freeze_batch_norm_at=5 freezes; set trainer.sync_batchnorm=false",
        ),
        (
            ["model.encoder.frozen_batch_norm=true", "trainer=ddp", "trainer.sync_batchnorm=true"],
            "model.encoder.frozen_batch_norm=true freezes",
        ),
        (
            ["callbacks.freeze_batch_norm_at=5", "model.encoder.batch_norm=false"],
            "callbacks.freeze_batch_norm_at=5 freezes BatchNorm statistics, but encoder "
            "'flownets' has model.encoder.batch_norm=False; set model.encoder.batch_norm=true "
            "or callbacks.freeze_batch_norm_at=null",
        ),
        (["optim.step_size=1e3"], "optim.step_size=1000.0 is not an integer"),
        (["optim.betas=[0.9]"], r"optim.betas=[0.9]: expected two numbers in [0, 1)"),
        (["data.batch_size=abc"], "data.batch_size='abc' is not an integer; set "
         "data.batch_size to an integer >= 1"),
        (["data.height=12.5"], "data.height=12.5 is not an integer"),
        (["data.priors.k=abc"], "data.priors.k='abc' is not a number"),
        (["data.priors.theta_rot=-0.1"], "data.priors.theta_rot=-0.1: a memory threshold in "
         "radians; set data.priors.theta_rot to a number >= 0"),
        (["data.random_offset=1"], "data.random_offset=1 is not a boolean"),
        (["data.train_windows.count=0"], "data.train_windows.count=0: windows per epoch"),
        (["data.augment.jitter_prob=2"], "data.augment.jitter_prob=2: a probability; set "
         "data.augment.jitter_prob to a number in [0, 1]"),
        (["data=tum", "data.root=/", "data.max_difference=0"], "data.max_difference=0: "
         "seconds; set data.max_difference to a number > 0"),
    ],
)  # fmt: skip
def test_wrong_types_and_ranges_are_named(
    overrides: list[str], message: str, tmp_path: Path
) -> None:
    with pytest.raises(ConfigError) as err:
        _check(overrides, tmp_path)
    assert message in str(err.value)


@pytest.mark.parametrize(
    "overrides",
    [
        ["trainer.max_epochs=null", "trainer.gradient_clip_val=null"],
        ["trainer.val_check_interval=0.5", "trainer.fast_dev_run=3", "trainer.max_steps=-1"],
        ["optim.lr=1", "trainer.gradient_clip_val=0"],  # an int is a number
        ["trainer=ddp", "trainer.accelerator=cpu"],
    ],
)
def test_valid_values_of_every_form_pass(overrides: list[str], tmp_path: Path) -> None:
    _check(overrides, tmp_path)


def test_every_required_field_is_in_the_default_config(tmp_path: Path) -> None:
    # The table cannot name keys that the config tree does not have (a renamed key would
    # otherwise stop every run with "config key ... is missing").
    plain = to_plain(compose_train([], tmp_path))
    for field in FIELDS:
        if not field.optional:
            assert _present(plain, field.key), field.key
    # The optional ones are there for some dataset or trainer: none is a typo.
    others = [
        to_plain(compose_train(overrides, tmp_path))
        for overrides in (["data=tum", "data.root=/"], ["trainer=ddp"])
    ]
    for field in FIELDS:
        assert any(_present(c, field.key) for c in [plain, *others]), field.key


def test_eval_configs_skip_the_training_sections(tmp_path: Path) -> None:
    # vo.eval validates a checkpoint's config with another data config: no trainer/optim.
    plain = to_plain(compose_train([], tmp_path))
    validate({k: v for k, v in plain.items() if k not in ("trainer", "optim")})


# The dataset's priors: one node that the loss and the memory policy read ------------------


@pytest.mark.parametrize(
    ("overrides", "priors"),
    [
        ([], (100.0, 0.005, 0.6)),  # synthetic street: KITTI's
        (["data=kitti", "data.root=/"], (100.0, 0.005, 0.6)),
        (["data=tum", "data.root=/"], (1.0, 0.01, 0.01)),
        (["+experiment=ablation_bench", "bench=rooms"], (1.0, 0.01, 0.01)),
        (["+experiment=ablation_bench", "bench=street"], (100.0, 0.005, 0.6)),
        (
            ["data.priors.k=7", "data.priors.theta_rot=0.2", "data.priors.theta_trans=3"],
            (7, 0.2, 3),
        ),
        (["loss=geodesic", "data=tum", "data.root=/"], (1.0, 0.01, 0.01)),
    ],
)
def test_loss_and_memory_read_the_data_priors(
    overrides: list[str], priors: tuple[float, float, float], tmp_path: Path
) -> None:
    plain = to_plain(compose_train(overrides, tmp_path))
    validate(plain)
    data, model = plain["data"], plain["model"]
    assert (data["priors"]["k"], data["priors"]["theta_rot"], data["priors"]["theta_trans"]) == (
        priors
    )
    assert plain["loss"]["k"] == priors[0]
    assert (model["memory"]["theta_rot"], model["memory"]["theta_trans"]) == priors[1:]


def test_priors_are_no_argument_of_the_dataset_plugin(tmp_path: Path) -> None:
    from vo.data.datamodule import VODataModule

    plain = to_plain(compose_train(["data=tum", "data.root=/"], tmp_path))
    module = VODataModule(plain["data"])
    assert "priors" not in module.plugin_cfg and "k" not in module.plugin_cfg
    assert module.plugin_cfg["name"] == "tum"


@pytest.mark.parametrize("source", ["video", "images"])
def test_a_source_without_ground_truth_cannot_train(source: str, tmp_path: Path) -> None:
    # Before data.priors: "Interpolation key 'data.theta_rot' not found".
    with pytest.raises(ConfigError) as err:
        to_plain(compose_train([f"data={source}"], tmp_path))
    assert str(err.value) == (
        f"data={source} has no ground truth (data.priors: null), so it cannot be trained or "
        f"validated on; evaluate a checkpoint on it: python -m vo.eval ckpt_path=CKPT "
        f"data={source} data.path=..."
    )
    # Its data config alone (what vo.eval reads) resolves: no priors are needed there.
    data = to_plain(compose_train([f"data={source}", "data.path=x"], tmp_path).data)
    assert data["priors"] is None


def test_a_data_config_without_priors_is_named(tmp_path: Path) -> None:
    cfg = compose_train(["~data.priors"], tmp_path)
    with pytest.raises(ConfigError, match=r"data=synthetic: the data config sets no data.priors"):
        to_plain(cfg)
    cfg = compose_train(["~data.priors.theta_trans"], tmp_path)
    with pytest.raises(ConfigError, match=r"data.priors misses \['theta_trans'\]"):
        to_plain(cfg)


# Checks across fields (vo.training.checks) --------------------------------------------------------


@pytest.mark.parametrize(
    "overrides",
    [
        ["data.train_windows.count=8", "data.train_step=2"],
        ["data.train_windows.count=8", "data.random_offset=true"],
    ],
)
def test_train_windows_exclude_the_other_window_choices(
    overrides: list[str], tmp_path: Path
) -> None:
    with pytest.raises(ConfigError, match=r"data.train_windows.count=8 draws the training windows"):
        _check(overrides, tmp_path)
    _check(overrides[:1], tmp_path)  # the count alone is valid
    _check(overrides[1:], tmp_path)  # and so is the other choice alone


def test_unset_values_are_all_named_with_what_to_pass(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as err:
        to_plain(compose_train(["data=kitti"], tmp_path))
    assert str(err.value).startswith(
        "data.root is not set; expected a value on the command line: data.root=/path/to/dataset"
    )
    with pytest.raises(ConfigError) as err:
        to_plain(compose_train(["data=kitti", "+experiment=kitti_paper"], tmp_path))
    assert str(err.value).startswith("data.root, model.encoder.pretrained are not set")


def test_missing_keys_resolves_no_interpolation(tmp_path: Path) -> None:
    # ${hydra:...} only resolves inside a Hydra run; OmegaConf.missing_keys would fail here.
    cfg = compose_train(["+experiment=tum_paper"], tmp_path)
    assert missing_keys(cfg) == ["data.root", "model.encoder.pretrained"]
    assert missing_keys(OmegaConf.create({"a": [1, {"b": "???"}], "c": "${a}"})) == ["a[1].b"]


# trainer.precision=bf16-auto ---------------------------------------------------------------

CPUINFO_AMX = "processor\t: 0\nflags\t\t: fpu sse avx512f avx512_bf16 amx_bf16 amx_tile\n\n"
CPUINFO_AVX2 = (
    "processor\t: 0\nflags\t\t: fpu sse avx2 fma\n\nprocessor\t: 1\nflags\t\t: fpu avx2\n"
)


@pytest.fixture
def cpuinfo(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """Point `vo.training.config.CPUINFO` at a file the test writes."""
    path = tmp_path / "cpuinfo"
    monkeypatch.setattr(config, "CPUINFO", path)
    return path


@pytest.mark.parametrize(
    ("text", "precision", "why"),
    [
        (CPUINFO_AMX, "bf16-mixed", "the CPU has amx_bf16 and avx512_bf16"),
        ("flags : fpu avx512_bf16\n", "32-true", "the CPU has avx512_bf16 but not amx_bf16"),
        (CPUINFO_AVX2, "32-true", "the CPU has neither amx_bf16 nor avx512_bf16"),
        (None, "32-true", "cannot read the CPU flags"),
    ],
)
def test_bf16_auto_on_the_cpu_follows_the_cpu_flags(
    text: str | None,
    precision: str,
    why: str,
    cpuinfo: Path,
    tmp_path: Path,
    caplog: pytest.LogCaptureFixture,
) -> None:
    if text is not None:
        cpuinfo.write_text(text)
    cfg = compose_train(["trainer.precision=bf16-auto", "trainer.accelerator=cpu"], tmp_path)
    with caplog.at_level(logging.INFO, logger="vo.training.config"):
        plain = to_plain(cfg)
    assert plain["trainer"]["precision"] == precision  # what the run uses and stores
    validate(plain)
    assert f"trainer.precision=bf16-auto: {precision} ({why}" in caplog.text


def test_bf16_auto_on_an_accelerator_is_lightnings_bf16(
    cpuinfo: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    cpuinfo.write_text(CPUINFO_AVX2)  # not read: the CPU does not train
    for accelerator in ("gpu", "cuda"):
        overrides = ["trainer.precision=bf16-auto", f"trainer.accelerator={accelerator}"]
        cfg = compose_train(overrides, tmp_path)
        with caplog.at_level(logging.INFO, logger="vo.training.config"):
            assert to_plain(cfg)["trainer"]["precision"] == "bf16-mixed"
        assert f"training on accelerator='{accelerator}'" in caplog.text


def test_other_precisions_are_left_alone_and_the_default_resolves(
    cpuinfo: Path, tmp_path: Path
) -> None:
    # The default trainer is bf16-auto: bf16 on a CPU with the instructions, float32 elsewhere.
    cpuinfo.write_text(CPUINFO_AMX)
    assert to_plain(compose_train([], tmp_path))["trainer"]["precision"] == "bf16-mixed"
    cpuinfo.write_text(CPUINFO_AVX2)
    assert to_plain(compose_train([], tmp_path))["trainer"]["precision"] == "32-true"
    fixed = compose_train(["trainer.precision=32-true"], tmp_path)
    assert to_plain(fixed)["trainer"]["precision"] == "32-true"
    gpu = compose_train(["trainer=gpu"], tmp_path)
    assert to_plain(gpu)["trainer"]["precision"] == "bf16-mixed"
    # validate sees resolved configs only: an unresolved bf16-auto is a caller's mistake.
    plain = to_plain(compose_train([], tmp_path))
    plain["trainer"]["precision"] = "bf16-auto"
    with pytest.raises(
        ConfigError, match=r"bf16-auto is settled by vo\.training\.config\.to_plain"
    ):
        validate(plain)


def test_the_real_cpu_flags_parse() -> None:
    flags = cpu_bf16_flags()
    assert flags is None or set(flags) <= {"amx_bf16", "avx512_bf16"}
    if Path("/proc/cpuinfo").is_file():
        text = Path("/proc/cpuinfo").read_text()
        assert flags == [f for f in ("amx_bf16", "avx512_bf16") if f" {f}" in text]


# The CPU cost warning ----------------------------------------------------------------------

SMOKE = "data.height=128 data.width=384 model.encoder.width=0.125 trainer.max_steps=20"


@pytest.mark.parametrize(
    ("overrides", "warned"),
    [
        ([], False),  # the embedded default: 384 px, width 0.125
        (["data.width=640"], True),
        (["model.encoder.width=1.0"], True),
        (["data.width=640", "trainer.accelerator=gpu"], False),
        (["data.width=1280", "model/encoder=light"], True),
    ],
)
def test_cpu_training_at_large_sizes_warns_with_the_smoke_overrides(
    overrides: list[str], warned: bool, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    cfg = compose_train(["trainer.accelerator=cpu", *overrides], tmp_path)
    with caplog.at_level(logging.WARNING, logger="vo.training.config"):
        to_plain(cfg)
    assert (f"A CPU smoke run: add {SMOKE}" in caplog.text) is warned
    if warned:
        assert "expect seconds per step (about 10 s a step at 1280x384" in caplog.text


def test_cpu_warning_under_auto_follows_cuda(monkeypatch: pytest.MonkeyPatch) -> None:
    import torch

    cfg = {"trainer": {"accelerator": "auto"}, "data": {"width": 1280, "height": 384}}
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert cpu_cost_warning(cfg) is None
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(torch.backends.mps, "is_available", lambda: False)
    assert "training on the CPU at 1280x384" in cpu_cost_warning(cfg)

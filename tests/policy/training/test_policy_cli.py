"""``bivla train`` and ``bivla bench policy`` are wired into the CLI."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from bivla.cli.main import build_parser, main
from services.policy.errors import PolicyConfigError
from services.policy.training.cli import load_init, train_config_from
from services.policy.training.config import (
    RECIPE_DECODER_LAYERS,
    RECIPE_FROZEN_BLOCKS,
    RECIPE_IMAGE_SHIFT,
    RECIPE_PAINT_BALLS,
    RECIPE_STATE_DROPOUT,
    decoder_layers,
    frozen_blocks,
)


def test_train_parses_the_documented_options(tmp_path: Path) -> None:
    args = build_parser().parse_args(
        ["train", "--dataset", "a", "--dataset", "b", "--variant", "bi-act", "--encoder",
         "siglip", "--out", str(tmp_path), "--steps", "5", "--resume", "--image-size", "128x72"]
    )  # fmt: skip
    assert args.dataset == [Path("a"), Path("b")] and args.variant == "bi-act"
    assert args.steps == 5 and args.resume and args.image_size == (128, 72)


def test_train_decays_the_last_quarter_unless_told(tmp_path: Path) -> None:
    base = ["train", "--dataset", "a", "--out", str(tmp_path), "--steps", "5200"]
    assert train_config_from(build_parser().parse_args(base)).lr_decay_steps == 1300
    told = build_parser().parse_args([*base, "--lr-decay-steps", "0"])
    assert train_config_from(told).lr_scale(5199) == 1.0  # constant


def test_train_shifts_and_drops_as_the_recipe_does_and_the_rest_is_off_unless_told(
    tmp_path: Path,
) -> None:
    base = ["train", "--dataset", "a", "--out", str(tmp_path)]
    default = train_config_from(build_parser().parse_args(base))
    assert (default.image_shift, default.state_dropout) == (
        RECIPE_IMAGE_SHIFT,
        RECIPE_STATE_DROPOUT,
    )
    assert (default.image_shift, default.state_dropout) == (4, 0.25)  # what was measured
    off = build_parser().parse_args([*base, "--image-shift", "0", "--state-dropout", "0"])
    assert (train_config_from(off).image_shift, train_config_from(off).state_dropout) == (0, 0.0)
    assert default.state_noise == 0.0
    told = build_parser().parse_args([*base, "--state-noise", "0.1"])
    assert train_config_from(told).state_noise == 0.1
    assert train_config_from(build_parser().parse_args(base)).ema_decay == 0.0
    told = build_parser().parse_args([*base, "--ema", "0.999"])
    assert train_config_from(told).ema_decay == 0.999
    assert train_config_from(build_parser().parse_args(base)).keep_every == 0
    told = build_parser().parse_args([*base, "--keep-every", "1000"])
    assert train_config_from(told).keep_every == 1000
    assert default.paint_balls == RECIPE_PAINT_BALLS == 0.5  # what was measured
    told = build_parser().parse_args([*base, "--paint-balls", "0"])
    assert train_config_from(told).paint_balls == 0.0


def test_a_new_model_freezes_the_recipes_blocks_unless_told(tmp_path: Path) -> None:
    base = ["train", "--dataset", "a", "--out", str(tmp_path)]
    assert build_parser().parse_args(base).frozen_blocks is None
    assert frozen_blocks(None) == RECIPE_FROZEN_BLOCKS == 15
    told = build_parser().parse_args([*base, "--frozen-blocks", "0"])
    assert frozen_blocks(told.frozen_blocks) == 0


def test_a_new_model_takes_the_recipes_decoder_depth_unless_told(tmp_path: Path) -> None:
    base = ["train", "--dataset", "a", "--out", str(tmp_path)]
    assert build_parser().parse_args(base).decoder_layers is None
    assert decoder_layers(None) == RECIPE_DECODER_LAYERS
    told = build_parser().parse_args([*base, "--decoder-layers", "1"])
    assert decoder_layers(told.decoder_layers) == 1


def test_init_from_keeps_the_checkpoints_frozen_blocks_unless_told_otherwise(
    tmp_path: Path,
) -> None:
    from policy_helpers import trained_tiny_checkpoint

    source = trained_tiny_checkpoint(tmp_path / "source")  # frozen_blocks 0, as the shipped one
    base = ["train", "--dataset", str(tmp_path / "none"), "--out", str(tmp_path / "o"),
            "--init-from", str(source), "--chunk-size", "5", "--image-size", "32x18",
            "--encoder", "fake"]  # fmt: skip
    assert load_init(build_parser().parse_args(base)).config.frozen_blocks == 0
    with pytest.raises(PolicyConfigError, match="--frozen-blocks 15 differs from the --init-from "
                       "checkpoint's 0"):  # fmt: skip
        load_init(build_parser().parse_args([*base, "--frozen-blocks", "15"]))
    assert load_init(build_parser().parse_args(base)).config.n_decoder_layers == 2
    with pytest.raises(PolicyConfigError, match="--decoder-layers 1 differs from the --init-from "
                       "checkpoint's 2"):  # fmt: skip
        load_init(build_parser().parse_args([*base, "--decoder-layers", "1"]))


def test_an_ema_decay_of_one_is_a_one_line_error(tmp_path: Path, capsys) -> None:
    code = main(["train", "--dataset", str(tmp_path), "--out", str(tmp_path / "o"),
                 "--ema", "1"])  # fmt: skip
    assert code == 2
    assert "ema_decay=1.0" in capsys.readouterr().err


def test_a_decay_longer_than_the_run_is_a_one_line_error(tmp_path: Path, capsys) -> None:
    code = main(["train", "--dataset", str(tmp_path), "--out", str(tmp_path / "o"),
                 "--steps", "10", "--lr-decay-steps", "11"])  # fmt: skip
    assert code == 2
    assert "lr_decay_steps=11" in capsys.readouterr().err


def test_train_with_a_missing_dataset_is_a_one_line_error(tmp_path: Path, capsys) -> None:
    code = main(["train", "--dataset", str(tmp_path / "none"), "--out", str(tmp_path / "o")])
    assert code == 2
    assert "not found" in capsys.readouterr().err


def test_no_progress_lets_the_loops_per_save_lines_through_at_the_default_log_level(
    tmp_path: Path,
) -> None:
    from services.policy.training import loop

    before = loop.log.level
    missing = ["train", "--dataset", str(tmp_path / "none"), "--out", str(tmp_path / "o")]
    try:
        loop.log.setLevel(logging.NOTSET)
        main(missing)
        assert not loop.log.isEnabledFor(logging.INFO)  # the default --log-level is WARNING
        main([*missing, "--no-progress"])
        assert loop.log.isEnabledFor(logging.INFO)
    finally:
        loop.log.setLevel(before)  # setLevel, not an assignment: it clears the logger's cache


def test_init_from_refuses_resume_and_settings_the_checkpoint_does_not_have(
    tmp_path: Path, capsys
) -> None:
    from policy_helpers import trained_tiny_checkpoint

    source = trained_tiny_checkpoint(tmp_path / "source")
    base = ["train", "--dataset", str(tmp_path), "--out", str(tmp_path / "o"),
            "--init-from", str(source)]  # fmt: skip
    assert main([*base, "--resume"]) == 2
    assert "--resume continues --out" in capsys.readouterr().err
    assert main([*base, "--chunk-size", "50"]) == 2  # the tiny checkpoint's k is 5
    assert "--chunk-size 50 differs from the --init-from checkpoint's 5" in capsys.readouterr().err
    assert main([*base, "--chunk-size", "5", "--image-size", "32x18", "--encoder", "minilm"]) == 2
    assert "--encoder 'minilm' differs" in capsys.readouterr().err
    assert main([*base, "--chunk-size", "5", "--image-size", "32x18", "--freeze-backbone"]) == 2
    assert "--freeze-backbone True differs from the --init-from checkpoint's False" in (
        capsys.readouterr().err
    )
    assert not (tmp_path / "o").exists()


def test_bench_policy_is_registered() -> None:
    with pytest.raises(SystemExit) as exit_info:
        build_parser().parse_args(["bench", "policy", "--help"])
    assert exit_info.value.code == 0

"""``bivla train`` and ``bivla bench policy`` are wired into the CLI."""

from __future__ import annotations

from pathlib import Path

import pytest

from bivla.cli.main import build_parser, main


def test_train_parses_the_documented_options(tmp_path: Path) -> None:
    args = build_parser().parse_args(
        ["train", "--dataset", "a", "--dataset", "b", "--variant", "bi-act", "--encoder",
         "siglip", "--out", str(tmp_path), "--steps", "5", "--resume", "--image-size", "128x72"]
    )  # fmt: skip
    assert args.dataset == [Path("a"), Path("b")] and args.variant == "bi-act"
    assert args.steps == 5 and args.resume and args.image_size == (128, 72)


def test_train_with_a_missing_dataset_is_a_one_line_error(tmp_path: Path, capsys) -> None:
    code = main(["train", "--dataset", str(tmp_path / "none"), "--out", str(tmp_path / "o")])
    assert code == 2
    assert "not found" in capsys.readouterr().err


def test_bench_policy_is_registered() -> None:
    with pytest.raises(SystemExit) as exit_info:
        build_parser().parse_args(["bench", "policy", "--help"])
    assert exit_info.value.code == 0

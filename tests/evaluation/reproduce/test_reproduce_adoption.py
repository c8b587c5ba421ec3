"""``bivla reproduce --adopt``: which runs stand for a training stage, and which are refused.
(The whole path, a real run adopted into a reproduction, is in test_reproduce_quick.)"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from services.evaluation.reproduce.adoption import (
    MAX_CONFIG_BYTES,
    AdoptionError,
    check_demonstrations,
    checkpoint_meta,
    copy_weights,
    differences,
    parse_adoption,
    trained_wall_s,
)
from services.evaluation.reproduce.plan import Settings, models
from services.evaluation.reproduce.training import policy_config, recipe, train_config

SETTINGS = Settings()
MODEL = next(m for m in models(SETTINGS, siglip=False) if m.name == "bi-vla-minilm-two-source")


def trained_meta(**training_changes) -> dict:
    """``config.json`` of a finished ``bivla train`` run with the stage's recipe."""
    training = dataclasses.replace(train_config(SETTINGS, MODEL.seed), **training_changes)
    return {
        "format": "bivla-policy/1",
        "model": policy_config(MODEL, SETTINGS, 384).to_dict(),
        "training": dataclasses.asdict(training),
        "step": SETTINGS.steps,
        "dataset": {"roots": [], "tasks": [], "samples": 0, "episodes": 0},
    }


def test_a_run_of_the_stages_recipe_differs_in_nothing() -> None:
    # threads and feature cache are how a run went, not what it learnt
    meta = trained_meta(threads=2, feature_cache_mb=0)
    assert differences(meta, MODEL, SETTINGS, recipe(MODEL, SETTINGS)) == []


@pytest.mark.parametrize(
    ("changes", "field"),
    [({"seed": 3}, "training.seed: checkpoint 3"), ({"lr": 2e-4}, "training.lr"),
     ({"image_shift": 0}, "training.image_shift"),
     ({"steps": 100, "lr_decay_steps": 25}, "training.steps"),
     ({"state_dropout": 0.5}, "training.state_dropout: checkpoint 0.5, stage 0.25")],
)  # fmt: skip
def test_every_difference_is_named(changes: dict, field: str) -> None:
    found = differences(trained_meta(**changes), MODEL, SETTINGS, recipe(MODEL, SETTINGS))
    assert any(line.startswith(field) for line in found), found


def test_an_unfinished_run_or_another_model_is_refused() -> None:
    meta = trained_meta()
    meta["step"], meta["model"]["dim_model"] = 1000, 64
    found = differences(meta, MODEL, SETTINGS, recipe(MODEL, SETTINGS))
    assert "step reached: checkpoint 1000, stage 8000" in found
    assert any(line.startswith("policy.dim_model: checkpoint 64") for line in found)


def test_adoptions_parse_and_a_bad_one_says_the_form() -> None:
    assert parse_adoption("train/x-seed-1=runs/a=b") == ("train/x-seed-1", Path("runs/a=b"))
    for text in ("train/x", "eval/x/two-target=runs/a", "train/x="):
        with pytest.raises(AdoptionError, match="expected train/MODEL=CHECKPOINT_DIR"):
            parse_adoption(text)


def dataset(root: Path, rows: bytes, video: bytes = b"v") -> Path:
    for name, content in {"meta/info.json": b"{}", "meta/tasks.parquet": b"tasks",
                          "data/chunk-000/file-000.parquet": rows,
                          "videos/cam/chunk-000/file-000.mp4": video}.items():  # fmt: skip
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_bytes(content)
    return root


def test_the_demonstrations_must_be_the_stages_whatever_their_videos(tmp_path: Path) -> None:
    ours = dataset(tmp_path / "ours", b"rows", video=b"encoded once")
    theirs = dataset(tmp_path / "theirs", b"rows", video=b"encoded again")
    meta = {"dataset": {"roots": [str(theirs)]}}
    assert check_demonstrations(meta, [ours]) == [theirs]
    other = dataset(tmp_path / "other", b"other rows")
    with pytest.raises(AdoptionError, match="other demonstrations"):
        check_demonstrations({"dataset": {"roots": [str(other)]}}, [ours])
    with pytest.raises(AdoptionError, match="not on this machine"):
        check_demonstrations({"dataset": {"roots": [str(tmp_path / "gone")]}}, [ours])
    with pytest.raises(AdoptionError, match="read 2 datasets, the stage 1"):
        check_demonstrations({"dataset": {"roots": [str(theirs), str(other)]}}, [ours])


def test_the_training_time_leaves_out_a_pause(tmp_path: Path) -> None:
    log = tmp_path / "train_log.jsonl"
    times = [0.0, 4.0, 8.0, 12.0, 1012.0, 1016.0]  # interrupted after 12 s, resumed 1000 s on
    log.write_text("".join(json.dumps({"step": i, "time": t}) + "\n" for i, t in enumerate(times)))
    assert trained_wall_s(log) == 16.0
    assert trained_wall_s(tmp_path / "none.jsonl") == 0.0


def test_weights_are_copied_once_and_others_never_overwritten(tmp_path: Path) -> None:
    source, target = tmp_path / "run", tmp_path / "out" / "model"
    source.mkdir()
    (source / "model.safetensors").write_bytes(b"weights")
    (source / "training_state.safetensors").write_bytes(b"optimizer")
    copy_weights(source, target)
    assert (target / "model.safetensors").read_bytes() == b"weights"
    assert not (target / "training_state.safetensors").exists()
    copy_weights(source, target)  # the same weights: nothing to do
    (source / "model.safetensors").write_bytes(b"other weights")
    with pytest.raises(AdoptionError, match="holds other weights"):
        copy_weights(source, target)


def test_what_is_not_a_finished_checkpoint_is_refused_with_its_reason(tmp_path: Path) -> None:
    (tmp_path / "model.safetensors").write_bytes(b"weights")
    config = tmp_path / "config.json"
    for text, reason in [("{", "not a checkpoint"), ('{"model": {}}', "no 'training' section"),
                         (" " * (MAX_CONFIG_BYTES + 1), "over")]:  # fmt: skip
        config.write_text(text)
        with pytest.raises(AdoptionError, match=reason):
            checkpoint_meta(tmp_path)
    config.write_text(json.dumps(trained_meta()))
    assert checkpoint_meta(tmp_path)["step"] == SETTINGS.steps
    (tmp_path / "model.safetensors").unlink()
    with pytest.raises(AdoptionError, match=r"no model\.safetensors"):
        checkpoint_meta(tmp_path)


def test_a_corrupt_train_log_names_its_line(tmp_path: Path) -> None:
    log = tmp_path / "train_log.jsonl"
    log.write_text('{"step": 10, "time": 1.0}\n{"step": 20, "ti\n')
    with pytest.raises(AdoptionError, match="line 2: not JSON"):
        trained_wall_s(log)

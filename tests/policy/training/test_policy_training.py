"""Training: overfitting, language conditioning, checkpoints and resume (tiny configs)."""

from __future__ import annotations

import json
import logging
import os
import signal
from pathlib import Path

import numpy as np
import pytest
import torch
from policy_helpers import fake_embeddings, tiny_config

from bivla.folder_lock import FolderBusyError, holding
from services.policy.checkpoint import load_checkpoint
from services.policy.configuration import PolicyConfig
from services.policy.data.samples import StepSampler
from services.policy.data.synthetic import SyntheticDabi
from services.policy.errors import CheckpointError, PolicyConfigError
from services.policy.modeling.act import PolicyBatch
from services.policy.processing import compute_stats
from services.policy.training import loop as loop_module
from services.policy.training.averaging import EMA_FOLDER
from services.policy.training.config import TrainConfig
from services.policy.training.loop import KEPT_FOLDER, LOG_FILE, train
from services.recorder.errors import DatasetError


def _fit(config: PolicyConfig, dataset, out: Path, steps: int, resume: bool = False, **train_args):
    stats = compute_stats(dataset[i] for i in range(len(dataset)))
    embeddings = fake_embeddings(dataset.tasks) if config.use_language else None
    args = dict(steps=steps, batch_size=len(dataset), lr=1e-3, log_every=1, save_every=steps)
    args.update(train_args)
    return train(config, TrainConfig(**args), dataset, stats, embeddings, out, resume=resume,
                 progress=False)  # fmt: skip


@pytest.mark.slow
def test_a_few_steps_overfit_a_tiny_dataset(tmp_path: Path) -> None:
    dataset = SyntheticDabi(size=2, image_size=(32, 18))
    result = _fit(
        tiny_config(use_vae=False),
        dataset,
        tmp_path,
        steps=120,
        lr=1e-3,
        image_shift=0,
        state_dropout=0.0,
        paint_balls=0.0,
    )  # the recipe's augmentations fight overfitting
    first, last = result.history[0]["loss"], result.history[-1]["loss"]
    assert last < first / 10, (first, last)
    assert result.step == 120


def _two_instructions(variant: str, out: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from services.policy.inference import Policy

    dataset = SyntheticDabi(size=2, image_size=(32, 18), same_inputs=True)
    config = tiny_config(variant=variant, use_vae=False)
    _fit(config, dataset, out, steps=50, lr=3e-3)
    policy = Policy.load(out)
    embeddings = fake_embeddings(dataset.tasks)
    preds = []
    for task in dataset.tasks:
        sample = dataset[dataset.tasks.index(task)]
        batch = _sample_batch(sample, policy, embeddings[task] if variant == "bi-vla" else None)
        preds.append(policy.predict_normalised(batch)[0].numpy())
    targets = [(dataset[i]["action"] - policy.stats.action_mean) / policy.stats.action_std
               for i in range(2)]  # fmt: skip
    return preds[0], preds[1], np.abs(targets[0] - targets[1]).mean()


def _sample_batch(sample, policy, embedding) -> PolicyBatch:
    stats = policy.stats
    state = (sample["observation.state"] - stats.state_mean) / stats.state_std
    images = np.stack([sample[f"observation.images.{c}"] for c in policy.config.cameras])
    text = None if embedding is None else torch.from_numpy(embedding)[None]
    return PolicyBatch(torch.from_numpy(state)[None], torch.from_numpy(images)[None], text)


@pytest.mark.slow
def test_the_instruction_changes_the_chunk_bi_act_cannot(tmp_path: Path) -> None:
    up, down, target_gap = _two_instructions("bi-vla", tmp_path / "vla")
    assert np.abs(up - down).mean() > 0.5 * target_gap, (np.abs(up - down).mean(), target_gap)
    act_up, act_down, _ = _two_instructions("bi-act", tmp_path / "act")
    np.testing.assert_array_equal(act_up, act_down)


def test_checkpoint_round_trip_gives_identical_outputs(tmp_path: Path) -> None:
    from services.policy.inference import Policy

    dataset = SyntheticDabi(size=4, image_size=(32, 18))
    _fit(tiny_config(), dataset, tmp_path, steps=3)
    first, second = Policy.load(tmp_path), Policy.load(tmp_path)
    batch = _sample_batch(dataset[0], first, fake_embeddings(dataset.tasks)[dataset.tasks[0]])
    assert torch.equal(first.predict_normalised(batch), second.predict_normalised(batch))
    assert first.model_id == second.model_id and first.model_id.startswith(tmp_path.name)
    meta = json.loads((tmp_path / "config.json").read_text())
    assert (tmp_path / "loss.png").stat().st_size > 0
    assert meta["step"] == 3 and meta["model"]["text_dim"] == 16 and meta["training"]["seed"] == 0


def test_resume_continues_the_step_count_and_the_same_run(tmp_path: Path) -> None:
    dataset = SyntheticDabi(size=6, image_size=(32, 18))
    config = tiny_config(dropout=0.1)
    _fit(config, dataset, tmp_path / "whole", steps=6, batch_size=2)
    _fit(config, dataset, tmp_path / "split", steps=4, batch_size=2)
    resumed = _fit(config, dataset, tmp_path / "split", steps=6, batch_size=2, resume=True)
    assert resumed.step == 6 and [row["step"] for row in resumed.history] == [5, 6]
    rows = [json.loads(line) for line in (tmp_path / "split" / LOG_FILE).read_text().splitlines()]
    assert [row["step"] for row in rows] == [1, 2, 3, 4, 5, 6]
    whole = load_checkpoint(tmp_path / "whole").weights
    split = load_checkpoint(tmp_path / "split").weights
    for name, value in whole.items():
        torch.testing.assert_close(split[name], value, rtol=1e-5, atol=1e-6, msg=name)


def test_config_names_the_commits_that_trained_the_weights(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    dataset = SyntheticDabi(size=4, image_size=(32, 18))
    config = tiny_config()
    monkeypatch.setattr(loop_module, "code_commit", lambda: "a" * 40)
    _fit(config, dataset, tmp_path, steps=2, batch_size=2)
    first = [{"commit": "a" * 40, "from_step": 0}]
    assert json.loads((tmp_path / "config.json").read_text())["code"] == first
    monkeypatch.setattr(loop_module, "code_commit", lambda: "b" * 40 + "+dirty")
    _fit(config, dataset, tmp_path, steps=4, batch_size=2, save_every=1, resume=True)
    code = json.loads((tmp_path / "config.json").read_text())["code"]
    assert code == [*first, {"commit": "b" * 40 + "+dirty", "from_step": 2}]


def test_init_from_starts_a_new_run_from_a_checkpoints_weights_and_stats(tmp_path: Path) -> None:
    _fit(tiny_config(), SyntheticDabi(size=4, image_size=(32, 18)), tmp_path / "source", steps=3)
    source = load_checkpoint(tmp_path / "source")
    other = SyntheticDabi(size=4, image_size=(32, 18), seed=1)
    stats = compute_stats(other[i] for i in range(len(other)))
    still = TrainConfig(steps=2, batch_size=4, lr=0.0, lr_backbone=0.0, log_every=1)
    result = train(tiny_config(dim_model=64), still, other, stats, fake_embeddings(other.tasks),
                   tmp_path / "tuned", progress=False, init_from=source)  # fmt: skip
    assert [row["step"] for row in result.history] == [1, 2]  # step 0, not the source's 3
    tuned = load_checkpoint(tmp_path / "tuned")
    assert tuned.config == source.config
    assert tuned.info["init_from"] == {"model_hash": source.model_hash, "step": 3}
    assert np.array_equal(tuned.stats.state_mean, source.stats.state_mean)
    assert not np.array_equal(stats.state_mean, source.stats.state_mean)
    learned = [k for k in source.weights if "running_" not in k and "num_batches" not in k]
    for name in learned:  # lr 0: the source's weights (BatchNorm statistics still move)
        assert torch.equal(tuned.weights[name], source.weights[name]), name
    with pytest.raises(PolicyConfigError, match="exclude each other"):
        train(tiny_config(), still, other, stats, fake_embeddings(other.tasks),
              tmp_path / "tuned", resume=True, progress=False, init_from=source)  # fmt: skip
    longer = TrainConfig(steps=3, batch_size=4, log_every=1)
    train(tiny_config(), longer, other, stats, fake_embeddings(other.tasks), tmp_path / "tuned",
          resume=True, progress=False)  # fmt: skip
    resumed = load_checkpoint(tmp_path / "tuned")  # a resumed fine-tune keeps its normalisation
    assert resumed.step == 3 and np.array_equal(resumed.stats.state_mean, source.stats.state_mean)
    assert resumed.info["init_from"] == tuned.info["init_from"]


def test_keep_every_leaves_a_checkpoint_per_kept_step_that_loads(tmp_path: Path) -> None:
    dataset = SyntheticDabi(size=4, image_size=(32, 18))
    _fit(tiny_config(), dataset, tmp_path, steps=4, batch_size=2, keep_every=2, ema_decay=0.9)
    kept = sorted(p.name for p in (tmp_path / KEPT_FOLDER).iterdir())
    assert kept == ["000002", "000004"]
    first, last = (load_checkpoint(tmp_path / KEPT_FOLDER / name) for name in kept)
    assert (first.step, last.step) == (2, 4)
    final = load_checkpoint(tmp_path)
    for name, value in final.weights.items():
        assert torch.equal(last.weights[name], value), name
    assert any(not torch.equal(first.weights[k], v) for k, v in final.weights.items())
    averaged = load_checkpoint(tmp_path / KEPT_FOLDER / "000004" / EMA_FOLDER)
    for name, value in load_checkpoint(tmp_path / EMA_FOLDER).weights.items():
        assert torch.equal(averaged.weights[name], value), name


def test_without_keep_every_no_step_checkpoints_are_written(tmp_path: Path) -> None:
    _fit(tiny_config(), SyntheticDabi(size=4, image_size=(32, 18)), tmp_path, steps=2)
    assert not (tmp_path / KEPT_FOLDER).exists()


def test_without_a_bar_each_save_logs_the_step_loss_and_time_left(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.INFO, logger="services.policy.training.loop")
    _fit(tiny_config(), SyntheticDabi(size=4, image_size=(32, 18)), tmp_path, steps=4,
         batch_size=2, save_every=2)  # fmt: skip
    lines = [r.getMessage() for r in caplog.records if r.name == "services.policy.training.loop"]
    assert [line.split(":")[0] for line in lines] == ["step 2/4", "step 4/4"], lines
    assert "samples/s" in lines[0] and lines[-1].endswith("~0 min left"), lines


def test_a_resumed_run_decays_its_new_tail_with_the_rates_it_is_given(tmp_path: Path) -> None:
    dataset = SyntheticDabi(size=4, image_size=(32, 18))
    _fit(tiny_config(), dataset, tmp_path, steps=3, batch_size=2, lr=1e-3)
    resumed = _fit(tiny_config(), dataset, tmp_path, steps=6, batch_size=2, lr=2e-3,
                   lr_decay_steps=2, lr_min_ratio=0.5, resume=True)  # fmt: skip
    lrs = [row["lr"] for row in resumed.history]
    assert lrs == pytest.approx([2e-3, 2e-3 * 0.75, 1e-3])  # steps 4, 5, 6


def test_same_seed_gives_the_same_first_loss(tmp_path: Path) -> None:
    dataset = SyntheticDabi(size=4, image_size=(32, 18))
    first = _fit(tiny_config(), dataset, tmp_path / "first", steps=1, batch_size=2)
    again = _fit(tiny_config(), dataset, tmp_path / "again", steps=1, batch_size=2)
    assert again.history[0]["l1"] == first.history[0]["l1"]


AUGMENTATIONS = [
    ("state_noise", 0.3),
    ("state_dropout", 0.9),
    ("image_shift", 3),
    ("paint_balls", 1.0),
]


@pytest.mark.parametrize(("field", "value"), AUGMENTATIONS)
def test_each_augmentation_changes_what_the_model_is_fed_and_is_saved(
    tmp_path: Path, field: str, value: float
) -> None:
    dataset = SyntheticDabi(size=4, image_size=(32, 18))
    off = {"state_noise": 0.0, "state_dropout": 0.0, "image_shift": 0, "paint_balls": 0.0}
    clean = _fit(tiny_config(), dataset, tmp_path / "clean", steps=1, batch_size=2, **off)
    augmented = _fit(tiny_config(), dataset, tmp_path / field, steps=1, batch_size=2,
                     **{**off, field: value})  # fmt: skip
    # same seed as the clean run, so only the augmentation can change the first loss
    assert augmented.history[0]["l1"] != clean.history[0]["l1"]
    saved = json.loads((tmp_path / field / "config.json").read_text())
    assert saved["training"][field] == value


class _CtrlCAt(SyntheticDabi):
    """Sends this process SIGINT while loading the ``at``-th sample (mid-step)."""

    def __init__(self, at: int, times: int = 1, **kwargs) -> None:
        super().__init__(**kwargs)
        self.at, self.times, self.loaded = at, times, 0

    def __getitem__(self, index: int):
        self.loaded += 1
        if self.at <= self.loaded < self.at + self.times:
            os.kill(os.getpid(), signal.SIGINT)
        return super().__getitem__(index)


def test_ctrl_c_finishes_the_step_saves_it_and_resume_goes_on(tmp_path: Path) -> None:
    dataset = _CtrlCAt(at=6 + 5, size=6, image_size=(32, 18))  # stats read 6; batch 2: step 3
    before = signal.getsignal(signal.SIGINT)  # SIG_IGN when started as a background job
    with pytest.raises(KeyboardInterrupt):
        _fit(tiny_config(), dataset, tmp_path, steps=10, batch_size=2, save_every=100)
    assert json.loads((tmp_path / "config.json").read_text())["step"] == 3
    assert signal.getsignal(signal.SIGINT) is before  # handler restored
    resumed = _fit(tiny_config(), SyntheticDabi(size=6, image_size=(32, 18)), tmp_path,
                   steps=5, batch_size=2, resume=True)  # fmt: skip
    assert [row["step"] for row in resumed.history] == [4, 5]


def test_a_second_ctrl_c_stops_at_once_and_saves_no_half_step(tmp_path: Path) -> None:
    dataset = _CtrlCAt(at=6 + 5, times=2, size=6, image_size=(32, 18))  # both during step 3
    with pytest.raises(KeyboardInterrupt):
        _fit(tiny_config(), dataset, tmp_path, steps=10, batch_size=2, save_every=100)
    assert not (tmp_path / "config.json").exists()  # nothing saved before step 3: nothing now


def test_resume_drops_log_rows_past_the_checkpoint(tmp_path: Path) -> None:
    dataset = SyntheticDabi(size=4, image_size=(32, 18))
    _fit(tiny_config(), dataset, tmp_path, steps=2, batch_size=2)
    with (tmp_path / LOG_FILE).open("a") as log:  # a run that died after its last save,
        log.write(json.dumps({"step": 3, "loss": 9.0}) + "\n")  # mid-way through a row
        log.write('{"step": 4, "lo')
    _fit(tiny_config(), dataset, tmp_path, steps=4, batch_size=2, resume=True)
    rows = [json.loads(line) for line in (tmp_path / LOG_FILE).read_text().splitlines()]
    assert [row["step"] for row in rows] == [1, 2, 3, 4] and rows[2]["loss"] != 9.0


def test_sampler_is_a_pure_function_of_the_step() -> None:
    whole = list(StepSampler(5, 3, seed=1, start=0, steps=6))
    assert list(StepSampler(5, 3, seed=1, start=4, steps=6)) == whole[4:]
    assert sorted(i for batch in whole[:5] for i in batch) == sorted(list(range(5)) * 3)


def test_bad_data_and_checkpoints_raise_specific_errors(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="empty"):
        StepSampler(0, 2, 0, 0, 1)
    with pytest.raises(DatasetError, match="rows"):
        _fit(
            tiny_config(chunk_size=4),
            SyntheticDabi(size=2, chunk_size=5, image_size=(32, 18)),
            tmp_path,
            steps=1,
        )
    with pytest.raises(CheckpointError, match=r"config\.json"):
        load_checkpoint(tmp_path / "nothing")
    dataset = SyntheticDabi(size=2, image_size=(32, 18))
    with pytest.raises(PolicyConfigError, match="expects 8-d embeddings"):
        _fit(tiny_config(text_dim=8), dataset, tmp_path / "dim", steps=1)
    _fit(tiny_config(), dataset, tmp_path / "once", steps=1)
    with pytest.raises(PolicyConfigError, match="already holds a checkpoint"):
        _fit(tiny_config(), dataset, tmp_path / "once", steps=2)


def test_precision_auto_is_bf16_where_native_and_a_bf16_run_trains(
    tmp_path: Path, monkeypatch
) -> None:
    from services.policy.training.loop import autocast_dtype, cpu_has_native_bf16

    for amx in (False, True):  # AVX-512 BF16 absent: AMX decides
        monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda amx=amx: amx)
        monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: False)
        assert cpu_has_native_bf16() is amx
        expected = torch.bfloat16 if amx else None
        assert autocast_dtype("auto", torch.device("cpu")) is expected
    monkeypatch.undo()

    cpu, cuda = torch.device("cpu"), torch.device("cuda")
    assert autocast_dtype("f32", cuda) is None and autocast_dtype("f32", cpu) is None
    assert autocast_dtype("auto", cuda) is torch.bfloat16 is autocast_dtype("bf16", cpu)
    native = torch.bfloat16 if cpu_has_native_bf16() else None
    assert autocast_dtype("auto", cpu) is native  # this machine's CPU decides
    with pytest.raises(PolicyConfigError, match="precision='fp8'"):
        TrainConfig(precision="fp8")
    dataset = SyntheticDabi(size=2, image_size=(32, 18))
    result = _fit(tiny_config(), dataset, tmp_path, steps=20, lr=1e-3, precision="bf16")
    losses = [row["loss"] for row in result.history]
    assert all(np.isfinite(losses)) and losses[-1] < losses[0]


def test_a_training_into_a_folder_another_run_holds_stops_before_writing(tmp_path) -> None:
    out = tmp_path / "run"
    with holding(out, "bivla train"):  # as another `bivla train --out run` would
        with pytest.raises(FolderBusyError, match=rf"`bivla train` \(pid {os.getpid()}\)"):
            _fit(tiny_config(), SyntheticDabi(size=2, image_size=(32, 18)), out, steps=1)
    assert not out.exists()
    _fit(tiny_config(), SyntheticDabi(size=2, image_size=(32, 18)), out, steps=1)  # released
    assert (out / "config.json").exists()

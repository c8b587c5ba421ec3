"""``bivla reproduce`` without the heavy work: the plan, the manifest, stage reuse, the page.

The collection, training and evaluation functions are replaced by fakes that write what the
real ones write, so the stage logic is checked in milliseconds (the real run is in
test_reproduce_quick.py).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from reproduce_fakes import Fakes, install

from bivla.cli.main import main
from bivla.errors import ConfigError
from services.evaluation.reproduce.cli import register, settings_from
from services.evaluation.reproduce.manifest import Manifest, ManifestError
from services.evaluation.reproduce.plan import Settings, datasets, models, quick_settings
from services.evaluation.reproduce.progress import plan_stages
from services.evaluation.reproduce.stages import Options, Reproduction, weights_missing
from services.evaluation.reproduce.training import policy_config, train_command
from services.policy.training.config import RECIPE_STEPS, decoder_layers, frozen_blocks


def fake_siglip_cache(hf_home: Path) -> None:
    """The files the SigLIP lookup wants, in an HF cache (enough for detection, not loading)."""
    repo = hf_home / "hub" / "models--google--siglip-base-patch16-224"
    snapshot = repo / "snapshots" / ("0" * 40)
    snapshot.mkdir(parents=True)
    for name in ("config.json", "model.safetensors", "spiece.model"):
        (snapshot / name).write_text("{}")
    (repo / "refs").mkdir()
    (repo / "refs" / "main").write_text("0" * 40)


def test_the_plan_follows_the_papers_table() -> None:
    full, quick = Settings(), quick_settings()
    assert [(d.name, d.per_condition) for d in datasets(full)] == [
        ("two-target", 3),
        ("two-source", 3),
        ("mix", 1),
    ]
    assert [d.name for d in datasets(quick)] == ["two-target", "two-source"]
    names = [m.name for m in models(full, siglip=False)]
    assert names == [
        "bi-act-two-target",
        "bi-act-two-source",
        "bi-vla-minilm-two-target",
        "bi-vla-minilm-two-source",
        "bi-vla-distilbert-two-target",
        "bi-vla-siglip-two-target",
        "bi-vla-siglip-two-source",
        "bi-vla-mix-minilm",
    ]
    mix = models(full, siglip=True)[-1]
    assert (mix.name, mix.method, mix.datasets) == (
        "bi-vla-mix-siglip",
        "Bi-VLA (SigLIP-Mix)",
        ("mix",),
    )
    assert models(quick, siglip=False)[-1].datasets == ("two-target", "two-source")
    by_name = {m.name: m for m in models(full, siglip=False)}
    assert by_name["bi-act-two-source"].tasks == ("two-source", "three-ball")
    assert by_name["bi-vla-distilbert-two-target"].tasks == ("two-target",)


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--trials", "0"], "trials=0: must be at least 1"),
        (["--threads", "0"], "threads=0: must be at least 1"),
        (["--workers", "-1"], "workers=-1: must be at least 0"),
        (["--time-limit", "0"], "time_limit=0.0: must be > 0"),
        (["--seeds", "0,0"], "seeds=[0, 0]: expected distinct seeds >= 0"),
        (["--seeds", "-1"], "seeds=[-1]: expected distinct seeds >= 0"),
        (["--curve", "1,1"], "curve=[1, 1]: expected distinct demonstrations per condition"),
        (["--curve", "0"], "curve=[0]: expected distinct demonstrations per condition in [1, 100]"),
    ],
)
def test_bad_settings_are_refused_naming_the_field(flags: list[str], message: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(message)):
        settings_from(reproduce_args(flags))


def test_a_runtime_the_evaluations_cannot_use_is_refused_and_quick_uses_torch() -> None:
    with pytest.raises(ConfigError, match=re.escape("runtime='onnx': expected one of")):
        Settings(runtime="onnx")  # as a job file could say; the flag has choices
    assert quick_settings().runtime == "torch" and Settings().runtime == "auto"
    given = settings_from(reproduce_args(["--runtime", "openvino"]))
    assert given.runtime == "openvino"


def test_training_threads_reach_the_train_command(tmp_path: Path) -> None:
    settings = settings_from(reproduce_args(["--threads", "2", "--steps", "5200"]))
    assert (settings.threads, settings.steps) == (2, 5200)
    model = models(settings, siglip=False)[0]
    command = train_command(model, [tmp_path / "data"], settings, tmp_path / "out")
    assert "--steps 5200" in command and command.endswith("--threads 2")
    assert Settings().threads == 1


def test_each_training_seed_is_a_model_of_every_configuration(tmp_path: Path) -> None:
    settings = settings_from(reproduce_args(["--seeds", "0,2"]))
    plans = models(settings, siglip=False)
    assert [m.name for m in plans[:4]] == [
        "bi-act-two-target", "bi-act-two-target-seed-2",
        "bi-act-two-source", "bi-act-two-source-seed-2",
    ]  # fmt: skip
    assert [(m.seed, m.configuration) for m in plans[:2]] == [
        (0, "bi-act-two-target"), (2, "bi-act-two-target"),
    ]  # fmt: skip
    assert len(plans) == 2 * len(models(Settings(), siglip=False))
    command = train_command(plans[1], [tmp_path / "data"], settings, tmp_path / "out")
    assert " --seed 2 " in command
    with pytest.raises(SystemExit):
        reproduce_args(["--seeds", "0,x"])  # argparse: "expected comma-separated integers"


def test_the_curve_adds_a_two_target_bi_vla_per_point_and_shares_the_papers_budget() -> None:
    settings = settings_from(reproduce_args(["--curve", "10,1", "--seeds", "0,1"]))
    assert settings.curve_points() == (1, 3, 10)  # --demos 3 is a point: the per-task model
    assert [(d.name, d.per_condition, d.seed) for d in datasets(settings)][-2:] == [
        ("two-target-1-demos", 1, 0), ("two-target-10-demos", 10, 0),
    ]  # fmt: skip
    points = [m for m in models(settings, siglip=False) if m.curve is not None]
    assert [(m.name, m.curve, m.datasets, m.tasks) for m in points[:2]] == [
        ("bi-vla-minilm-two-target-1-demos", 1, ("two-target-1-demos",), ("two-target",)),
        ("bi-vla-minilm-two-target-1-demos-seed-1", 1, ("two-target-1-demos",), ("two-target",)),
    ]  # fmt: skip
    assert len(points) == 4
    progress_stages = plan_stages(datasets(settings), models(settings, siglip=False), settings)
    curve_evals = [s.name for s in progress_stages if s.model in points and s.kind == "eval"]
    assert curve_evals[:2] == [
        "eval/bi-vla-minilm-two-target-1-demos/two-target",
        "eval/bi-vla-minilm-two-target-1-demos-seed-1/two-target",
    ]
    assert len(curve_evals) == 4  # Two-Target only: no swap, no Three-ball
    assert Settings().curve_points() == () and len(datasets(Settings())) == 3


def test_models_are_built_as_bivla_train_builds_a_new_one() -> None:
    settings = Settings()
    model = next(m for m in models(settings, siglip=False) if m.variant == "bi-vla")
    config = policy_config(model, settings, 384)
    assert config.frozen_blocks == frozen_blocks(None)
    assert config.n_decoder_layers == decoder_layers(None)
    assert settings.steps == RECIPE_STEPS
    assert (config.variant, config.encoder, config.text_dim) == ("bi-vla", model.encoder, 384)


def reproduce_args(flags: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    return parser.parse_args(["reproduce", *flags])


def test_siglip_is_detected_the_way_the_language_service_looks(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("HF_HOME", str(tmp_path))
    assert "siglip-base-patch16-224" in (weights_missing("siglip") or "")
    assert weights_missing("minilm") is None and weights_missing(None) is None
    fake_siglip_cache(tmp_path)
    assert weights_missing("siglip") is None


def test_manifest_reuses_only_finished_stages_with_the_same_params(tmp_path: Path) -> None:
    manifest = Manifest(tmp_path / "manifest.json")
    manifest.record("train/a", "running", {"steps": 3, "tasks": ("x",)})
    assert manifest.resumable("train/a", {"steps": 3, "tasks": ["x"]})
    assert manifest.reusable("train/a", {"steps": 3, "tasks": ["x"]}) is None
    manifest.record("train/a", "done", {"steps": 3, "tasks": ("x",)}, loss=0.5)
    again = Manifest(tmp_path / "manifest.json")
    assert again.reusable("train/a", {"steps": 3, "tasks": ("x",)})["loss"] == 0.5
    assert again.reusable("train/a", {"steps": 4, "tasks": ("x",)}) is None
    assert Manifest(tmp_path / "manifest.json", fresh=True).stages == {}
    (tmp_path / "bad.json").write_text('{"schema": "other"}')
    with pytest.raises(ManifestError, match="not a bivla-reproduce/1"):
        Manifest(tmp_path / "bad.json")


HOLDER = """
import sys
from pathlib import Path
from bivla.folder_lock import holding
with holding(Path(sys.argv[1]), "bivla reproduce"):
    print("held", flush=True)
    sys.stdin.read()
"""


def test_a_second_reproduce_on_a_busy_folder_stops_before_any_work(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "held\n"
        flags = ["reproduce", "--quick", "--out", str(out), "--records", str(tmp_path / "rec")]
        assert main(flags) == 2
        assert f"`bivla reproduce` (pid {holder.pid}) is writing {out}" in capsys.readouterr().err
        assert not out.exists()  # nothing written
        assert main([*flags, "--status"]) == 0  # reading is allowed beside it
    finally:
        holder.communicate("", timeout=10)
    assert holder.returncode == 0


@pytest.fixture()
def fakes(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Fakes:
    return install(monkeypatch, tmp_path)


def run(tmp_path: Path, **changes) -> Reproduction:
    options = Options(
        tmp_path / "out",
        tmp_path / "results.md",
        quick_settings(**changes),
        command="bivla reproduce --quick",
    )
    reproduction = Reproduction(options, say=lambda line: None)
    reproduction.run()
    return reproduction


def test_a_rerun_reuses_every_finished_stage(fakes: Fakes, tmp_path: Path) -> None:
    first = run(tmp_path)
    assert len(fakes.calls["collect"]) == 2
    assert [name for name, _ in fakes.calls["train"]] == [
        "bi-act-two-target",
        "bi-act-two-source",
        "bi-vla-minilm-two-target",
        "bi-vla-minilm-two-source",
        "bi-vla-mix-minilm",
    ]
    assert len(fakes.calls["eval"]) == 9
    stages = first.manifest.stages
    assert stages["train/bi-vla-siglip-two-target"]["status"] == "skipped"
    assert "siglip" in stages["train/bi-vla-siglip-two-target"]["reason"]
    assert stages["eval/bi-vla-siglip-two-source/three-ball"]["status"] == "skipped"
    fakes.calls = {"collect": [], "train": [], "eval": []}
    run(tmp_path)
    assert fakes.calls == {"collect": [], "train": [], "eval": []}
    run(tmp_path, trials=3)  # new evaluation settings: the models are reused
    assert (fakes.calls["collect"], fakes.calls["train"]) == ([], [])
    assert len(fakes.calls["eval"]) == 9


def test_an_interrupted_training_resumes_and_new_data_retrains(fakes: Fakes, tmp_path) -> None:
    first = run(tmp_path)
    name = "train/bi-act-two-target"
    record = first.manifest.stages[name]
    first.manifest.record(name, "running", record["params"])
    first.records.path(name).unlink()  # interrupted: it never finished, so it has no record
    fakes.calls["train"].clear()
    run(tmp_path)
    assert fakes.calls["train"] == [("bi-act-two-target", True)]
    fakes.calls = {"collect": [], "train": [], "eval": []}
    run(tmp_path, demos=2)  # more demonstrations: everything downstream is redone
    assert len(fakes.calls["collect"]) == 2
    assert all(not resume for _, resume in fakes.calls["train"])
    assert len(fakes.calls["train"]) == 5 and len(fakes.calls["eval"]) == 9


def test_a_resumed_training_records_the_time_of_all_its_steps(fakes: Fakes, tmp_path) -> None:
    first = run(tmp_path)
    name = "train/bi-act-two-target"
    first.manifest.record(name, "running", first.manifest.stages[name]["params"])
    first.records.path(name).unlink()
    # the interrupted process trained 600 s (a row every 10 s); the resumed one next to nothing
    rows = [{"step": 10 * i, "loss": 1.0, "time": 1e9 + 10.0 * i} for i in range(61)]
    log = tmp_path / "out" / "checkpoints" / "bi-act-two-target" / "train_log.jsonl"
    log.write_text("".join(json.dumps(row) + "\n" for row in rows))
    again = run(tmp_path)
    assert again.records.get(name).wall_s == 600.0
    assert again.manifest.stages[name]["wall_s"] == 600.0


def test_the_results_page_sets_our_numbers_beside_the_papers(fakes: Fakes, tmp_path) -> None:
    run(tmp_path, swap=True)
    page = (tmp_path / "results.md").read_text()
    assert "This is a `--quick` run" in page
    sections = page.split("\n## ")
    two_target = next(s for s in sections if s.startswith("Two-Target"))
    assert "| Bi-ACT | Up | 100 (100) | 0 (100) | 0 (100) | 100 (100) |" in two_target
    for overall in ("**50 [", "not run (60)**", "not run (90)**", "(70)**"):
        assert overall in two_target
    assert "(95)**" in next(s for s in sections if s.startswith("Two-Source (vision"))
    three_ball = next(s for s in sections if s.startswith("Two-Source, unlearned"))
    assert "(75)**" in three_ball
    assert "; first ball lifted: up: ball 1; down: distractor1 1" in three_ball
    assert "Bi-VLA (MiniLM-Mix)" in page and "MiniLM in place of SigLIP" in page
    assert "## Language following: instruction swap" in page
    assert "not run: `bivla reproduce --quick --records" in page
    assert "--only eval/bi-vla-siglip-two-target/two-target`" in page
    assert "bivla eval --policy" in page
    assert "--time-limit 1 --runtime torch --method 'Bi-ACT'" in page
    assert "`bivla collect --task two-target --per-condition 1 --seed 0" in page
    assert "record `" + str(tmp_path / "out/records/eval/bi-act-two-target/two-target.json") in page

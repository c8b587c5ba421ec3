"""Stage records and their provenance: file format, bounds, names, content hashes."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from services.evaluation.reproduce.page.parts import portable_command
from services.evaluation.reproduce.provenance import (
    TRAIN_LOG_ROWS,
    dataset_hash,
    portable_report,
    train_log,
    weights_hash,
)
from services.evaluation.reproduce.records import (
    MAX_RECORD_BYTES,
    RecordError,
    RecordStore,
    StageRecord,
    check_stage_name,
    parse_record,
)


def record(stage: str = "train/m", **changes) -> StageRecord:
    fields = dict(stage=stage, key={"steps": 3, "tasks": ("a",)}, outputs={"weights_sha256": "0"},
                  results={"loss": 0.5}, command="bivla train", run_command="bivla reproduce",
                  code_commit="abc", wall_s=1.5,
                  machine={"cpu_count": 2}, finished_at="2026-12-18T08:00:00")  # fmt: skip
    return StageRecord(**{**fields, **changes})


def test_a_record_round_trips_as_sorted_json(tmp_path: Path) -> None:
    store = RecordStore(tmp_path)
    path = store.put(record("eval/m/two-target-swap"))
    assert path == tmp_path / "eval/m/two-target-swap.json"
    text = path.read_text()
    assert text == json.dumps(json.loads(text), indent=1, sort_keys=True) + "\n"
    again = RecordStore(tmp_path).get("eval/m/two-target-swap")
    assert again == record("eval/m/two-target-swap", key={"steps": 3, "tasks": ["a"]})
    assert again.matches({"steps": 3, "tasks": ("a",)}) and not again.matches({"steps": 4})
    assert RecordStore(tmp_path).get("eval/m/other") is None
    assert list(RecordStore(tmp_path).all()) == ["eval/m/two-target-swap"]
    assert RecordStore(tmp_path, ignore_existing=True).all() == {}


def test_an_oversized_record_is_neither_written_nor_read(tmp_path: Path) -> None:
    big = record(results={"log": "x" * MAX_RECORD_BYTES})
    with pytest.raises(RecordError, match=f"record of train/m: .* over {MAX_RECORD_BYTES}"):
        RecordStore(tmp_path).put(big)
    assert not (tmp_path / "train/m.json").exists()
    (tmp_path / "train").mkdir()
    (tmp_path / "train/m.json").write_text(" " * (MAX_RECORD_BYTES + 1))
    with pytest.raises(RecordError, match=re.escape(str(tmp_path / "train/m.json"))):
        RecordStore(tmp_path).get("train/m")


@pytest.mark.parametrize(
    "edit",
    [{"stage": "../x"}, {"extra": 1}, {"key": []}, {"wall_s": True}, {"schema": None}],
)
def test_a_malformed_record_names_its_file(tmp_path: Path, edit: dict) -> None:
    data = {**record().to_json(), **edit}
    where = tmp_path / "train/m.json"
    with pytest.raises(RecordError, match=re.escape(str(where))):
        parse_record(json.dumps(data), where)


@pytest.mark.parametrize("name", ["../x", "train", "train/", "other/m", "train/M", "eval/a/../b"])
def test_stage_names_stay_inside_the_records_folder(name: str) -> None:
    with pytest.raises(RecordError, match="stage name"):
        check_stage_name(name)


def make_dataset(root: Path, data: bytes = b"rows") -> Path:
    for name, content in {
        "meta/info.json": b"{}",
        "meta/stats.json": b"{}",
        "data/chunk-000/file-000.parquet": data,
        "videos/overhead/chunk-000/file-000.mp4": b"video",
        "meta/episodes/chunk-000/file-000.parquet": b"names the raw logs by time",
    }.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_bytes(content)
    return root


def test_the_dataset_hash_covers_what_training_reads(tmp_path: Path) -> None:
    first = dataset_hash(make_dataset(tmp_path / "a"))
    assert first is not None and len(first) == 64
    again = make_dataset(tmp_path / "b")
    (again / "meta/episodes/chunk-000/file-000.parquet").write_bytes(b"another time")
    (again / "README.md").write_text("card")
    assert dataset_hash(again) == first
    assert dataset_hash(make_dataset(tmp_path / "c", data=b"other rows")) != first
    (tmp_path / "a/videos/overhead/chunk-000/file-000.mp4").write_bytes(b"other video")
    assert dataset_hash(tmp_path / "a") != first
    assert dataset_hash(tmp_path / "none") is None


def test_weights_hash(tmp_path: Path) -> None:
    assert weights_hash(tmp_path) is None
    (tmp_path / "model.safetensors").write_bytes(b"w")
    assert weights_hash(tmp_path) == (
        "50e721e49c013f00c62cf59f2163542a9d8df02464efeb615d31051b0fddc326"
    )


def test_a_long_training_log_is_thinned(tmp_path: Path) -> None:
    rows = [{"step": 10 * i, "loss": 1 / i, "time": 1e9 + i} for i in range(1, 521)]
    (tmp_path / "train_log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    kept = train_log(tmp_path)
    assert len(kept) <= TRAIN_LOG_ROWS and kept[0]["step"] == 10 and kept[-1]["step"] == 5200
    assert len({r["step"] for r in kept}) == len(kept) and "time" not in kept[0]
    assert kept[1]["loss"] == float(f"{rows[9]['loss']:.6g}")
    assert train_log(tmp_path / "none") == []


def test_report_paths_under_the_output_folder_become_relative(tmp_path: Path) -> None:
    report = {"videos": [f"{tmp_path}/eval/m/v.mp4"], "policy": {"path": f"{tmp_path}/ck"},
              "trials": [{"video": None, "seed": 3}], "task": "two-target"}  # fmt: skip
    assert portable_report(report, tmp_path) == {
        "videos": ["eval/m/v.mp4"], "policy": {"path": "ck"},
        "trials": [{"video": None, "seed": 3}], "task": "two-target",
    }  # fmt: skip


@pytest.mark.parametrize(
    ("run_command", "command", "shown"),
    [
        ("bivla reproduce --out /tmp/x/run --workers 1",
         "bivla eval --policy /tmp/x/run/checkpoints/m", "bivla eval --policy OUT/checkpoints/m"),
        ("bivla reproduce", "bivla train --out runs/reproduce/checkpoints/m",
         "bivla train --out OUT/checkpoints/m"),  # the default --out
        ("bivla reproduce --out '/a b'", "bivla collect --out /elsewhere/d",
         "bivla collect --out /elsewhere/d"),  # not under OUT: as it was
        ("bivla reproduce --out 'unclosed", "bivla train --out x/y", "bivla train --out x/y"),
    ],
)  # fmt: skip
def test_the_page_shows_a_stage_command_under_out(run_command, command, shown) -> None:
    assert portable_command(record(run_command=run_command, command=command)) == shown

"""``bivla view --save``: the ``.rrd`` is read back with rerun's own reader (``RrdReader``)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from io_helpers import events_of, raw_log, write_dataset
from rerun.chunk import RrdReader

from bivla.cli.main import main
from bivla.joints import ARMS, JOINT_NAMES, QUANTITIES, STATE_NAMES
from bivla.messages import Frame, JointSample
from services.interop.episode_source import from_dataset, from_raw_log
from services.interop.events import event_text
from services.interop.rerun_view import TIMELINE, joint_entity, view
from services.recorder.errors import DatasetError


def _one(value):
    return value[0] if isinstance(value, list) and len(value) == 1 else value


def _read(path: Path) -> tuple[Counter, dict[str, list[dict]]]:
    """Rows per entity path, and the rows of each entity as dicts (time in ns; a component's
    one-instance batch as that instance)."""
    rows: Counter = Counter()
    tables: dict[str, list[dict]] = {}
    for chunk in RrdReader(path).stream():
        rows[chunk.entity_path] += chunk.num_rows
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if n == TIMELINE or ":" in n]
        columns = {n: batch.column(n) for n in names}
        if TIMELINE in columns:
            columns[TIMELINE] = columns[TIMELINE].cast("int64")
        data = {n: [_one(v) for v in c.to_pylist()] for n, c in columns.items()}
        tables.setdefault(chunk.entity_path, []).extend(
            dict(zip(data, values, strict=True)) for values in zip(*data.values(), strict=True)
        )
    return rows, tables


def test_a_raw_log_reads_back_joints_images_and_events(tmp_path: Path) -> None:
    source, sent = raw_log(tmp_path)
    saved = view(from_raw_log(source), tmp_path / "ep.rrd")
    rows, tables = _read(saved)
    samples = [m for _, m in sent if isinstance(m, JointSample)]
    for joint in JOINT_NAMES:
        for quantity in QUANTITIES:
            for arm in ARMS:
                assert rows[f"/joints/{joint}/{quantity}/{arm}"] == len(samples)
    column = STATE_NAMES.index("joint3.torque")
    got = tables["/" + joint_entity("joint3.torque", "follower")]
    got.sort(key=lambda row: row[TIMELINE])
    np.testing.assert_array_equal(
        [row["Scalars:scalars"] for row in got],
        [s.follower.reshape(-1)[column] for s in samples],
    )
    assert [row[TIMELINE] for row in got] == [round(s.time * 1e9) for s in samples]
    frames = [m for k, m in sent if isinstance(m, Frame) and m.camera == "overhead"]
    assert rows["/camera/overhead"] == rows["/camera/gripper"] == len(frames)
    images = tables["/camera/overhead"]
    assert {bytes(row["EncodedImage:blob"]) for row in images} == {f.data for f in frames}
    texts = [row["TextLog:text"] for row in tables["/events"]]
    assert texts == [event_text(e) for e in events_of(sent)]
    assert rows["/episode"] == 1


def test_a_dataset_episode_reads_back_with_its_1khz_record_and_video_frames(tmp_path) -> None:
    root = write_dataset(tmp_path / "ds", conditions=("up", "down"), ticks=200)
    assert main(["view", str(root), "--episode", "1", "--save", str(tmp_path / "d.rrd")]) == 0
    rows, tables = _read(tmp_path / "d.rrd")
    streams = from_dataset(root, 1)
    assert rows["/joints/gripper/angle/leader"] == len(streams.joints) > 0
    assert rows["/camera/gripper"] == len(streams.images["gripper"][1]) > 0
    texts = [row["TextLog:text"] for row in tables["/events"]]
    assert texts[0].startswith("episode_started ") and "condition=down" in texts[0]
    assert texts[-1] == "episode_ended outcome=success"


def test_a_missing_episode_or_an_empty_log_is_refused_by_name(tmp_path: Path) -> None:
    root = write_dataset(tmp_path / "ds", conditions=("up",), ticks=100)
    assert main(["view", str(root), "--episode", "4", "--save", str(tmp_path / "x.rrd")]) == 2
    empty, _ = raw_log(tmp_path, ticks=0)
    with pytest.raises(DatasetError, match="holds no joint sample"):
        from_raw_log(empty)

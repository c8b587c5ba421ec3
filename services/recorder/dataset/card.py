"""The dataset card, ``README.md`` at the dataset's root, as LeRobot's ``push_to_hub`` writes it.

Front matter by ``huggingface_hub.DatasetCardData`` (the fields lerobot's
``create_lerobot_dataset_card`` sets: ``license``, ``tags`` starting with ``LeRobot``,
``task_categories: [robotics]``, ``configs`` with ``data_files: data/*/*.parquet``), then the
sections of lerobot's card template (description, structure = ``meta/info.json``, citation)
with this project's facts: robot, tasks, episodes per outcome and condition.
"""

from __future__ import annotations

import json
from collections import Counter
from typing import Any

from huggingface_hub import DatasetCard, DatasetCardData

TAGS = ("LeRobot", "bivla", "bilateral-control", "openmanipulator-x", "mujoco", "simulation")
LICENSE = "apache-2.0"
PAPER = (
    "Masato Kobayashi, Thanpimon Buamanee: Bi-VLA: Bilateral Control-Based Imitation Learning "
    "via Vision-Language Fusion for Action Generation"
)

_TEMPLATE = """---
{{ card_data }}
---

This dataset was recorded by bivla's recorder as a LeRobotDataset {{ version }}; it loads
with LeRobot's `LeRobotDataset`.

## Dataset Description

{{ description }}

- **Paper:** {{ paper }}
- **License:** {{ license }}

## Dataset Structure

[meta/info.json](meta/info.json):
```json
{{ info }}
```

Beside the v3.0 files, `joints_1khz/` holds each episode's 1 kHz joint record (DABI).

## Citation

{{ paper }} (the method this dataset is recorded for).
"""


def _counts(episodes: list[dict[str, Any]], key: str) -> str:
    counts = Counter(str(e.get(key) or "-") for e in episodes)
    return ", ".join(f"{name} {n}" for name, n in sorted(counts.items())) or "none"


def description(info: dict[str, Any], episodes: list[dict[str, Any]], tasks: list[str]) -> str:
    """What the card says about the data: robot, size, tasks, outcomes, conditions."""
    seconds = info["total_frames"] / max(info["fps"], 1)
    listed = "\n".join(f"  - {task!r}" for task in tasks) or "  - none"
    return (
        f"Simulated `{info['robot_type']}` (leader and follower OpenManipulator-X, 4-channel "
        f"bilateral control) pick-and-place, {info['total_episodes']} episodes, "
        f"{info['total_frames']} frames at {info['fps']} fps ({seconds:.1f} s).\n\n"
        f"- **Tasks (instructions):**\n{listed}\n"
        f"- **Scenes:** {_counts(episodes, 'task_name')}\n"
        f"- **Conditions:** {_counts(episodes, 'condition')}\n"
        f"- **Outcomes:** {_counts(episodes, 'outcome')}\n"
        "- **observation.state / action:** follower / leader joint state, 15 values "
        "(`joint1..4, gripper` angle rad/m, velocity rad/s, m/s, torque N*m/N)"
    )


def dataset_card(info: dict[str, Any], episodes: list[dict[str, Any]], tasks: list[str]) -> str:
    """The card's text (``info``: the ``meta/info.json`` content)."""
    data = DatasetCardData(
        license=LICENSE,
        tags=list(TAGS),
        task_categories=["robotics"],
        configs=[{"config_name": "default", "data_files": "data/*/*.parquet"}],
    )
    card = DatasetCard.from_template(
        data,
        template_str=_TEMPLATE,
        version=info["codebase_version"],
        description=description(info, episodes, tasks),
        paper=PAPER,
        info=json.dumps(info, indent=4),
    )
    return str(card)

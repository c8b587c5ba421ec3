"""The shipped checkpoint's model card opens with Hub-style YAML front matter."""

from __future__ import annotations

from pathlib import Path

import yaml

CARD = Path(__file__).resolve().parents[2] / "checkpoints" / "bi-vla-default" / "README.md"


def test_the_model_card_has_hub_front_matter() -> None:
    text = CARD.read_text()
    assert text.startswith("---\n"), "the card must open with YAML front matter"
    meta = yaml.safe_load(text.split("---\n", 2)[1])
    assert meta["library_name"] == "bivla" and meta["license"] == "apache-2.0"
    assert "robotics" in meta["tags"] and meta["pipeline_tag"] == "robotics"
    results = meta["model-index"][0]["results"]
    assert all(0.0 <= m["value"] <= 1.0 for r in results for m in r["metrics"])

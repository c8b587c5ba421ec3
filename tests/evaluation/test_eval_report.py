"""The ``bivla-eval/1`` report: stable keys, right numbers, checked schema, paper-style table."""

from __future__ import annotations

import copy
import json

import pytest

from services.evaluation.report import (
    OPTIONAL_TRIAL_KEYS,
    SCHEMA,
    TOP_KEYS,
    TRIAL_KEYS,
    ReportInputs,
    ReportSchemaError,
    build_report,
    check_report,
    report_markdown,
)
from services.evaluation.trials.results import TrialResult

UP, DOWN = "put ball upward", "put ball downward"
INSTRUCTIONS = {"up": UP, "down": DOWN}
PHASES3 = {"pick": 2.0, "move": 4.0, "place": 6.5}


def trial(
    condition: str,
    seed: int,
    outcome: str,
    phases: dict,
    text: str | None = None,
    inside: list[str] | None = None,
) -> TrialResult:
    return TrialResult(
        condition,
        seed,
        text or INSTRUCTIONS[condition],
        outcome,
        phases,
        duration_s=7.0,
        wall_s=9.0,
        in_target_of=inside or [],
        final_ball_xy=[0.1, 0.2],
    )


def fixed_trials() -> list[TrialResult]:
    return [
        trial("down", 11, "dropped", {"pick": 2.1}),
        trial("up", 10, "success", PHASES3, inside=["up"]),
        trial("up", 11, "success", PHASES3, inside=["up"]),
        trial("down", 10, "success", PHASES3, inside=["down"]),
    ]


def inputs(results: list[TrialResult], swap: bool = False, planned: int = 4) -> ReportInputs:
    return ReportInputs(
        policy={"path": "ckpt", "model_id": "ckpt", "variant": "bi-vla", "encoder": "minilm"},
        task="two-target",
        conditions=["up", "down"],
        instructions=INSTRUCTIONS,
        instruction_swap=swap,
        settings={
            "trials_per_condition": 2,
            "seed": 10,
            "workers": 2,
            "time_limit_s": 20.0,
            "clock": "lockstep",
            "device": "cpu",
            "videos_per_condition": 1,
        },
        results=results,
        planned=planned,
        wall_time_s=12.0,
    )


def skeleton(value):
    """The shape of a JSON document: dict keys (sorted) and list element shapes."""
    if isinstance(value, dict):
        return {k: skeleton(v) for k, v in sorted(value.items())}
    if isinstance(value, list):
        return [skeleton(v) for v in value[:1]]
    return type(value).__name__


RATE = {"ci95": ["float"], "count": "int", "rate": "float"}
GROUP = {
    "instructed_target": RATE,
    "move": RATE,
    "n": "int",
    "outcomes": {"dropped": "int", "success": "int"},
    "overall": RATE,
    "pick": RATE,
    "place": RATE,
}


def test_the_schema_is_stable() -> None:
    report = json.loads(json.dumps(build_report(inputs(fixed_trials()))))
    assert tuple(report) == TOP_KEYS
    assert report["schema"] == SCHEMA == "bivla-eval/1"
    lifted = {"first_lifted": {"none": "int"}}
    assert skeleton(report["per_condition"]["down"]) == {**GROUP, **lifted, "instruction": "str"}
    assert skeleton(report["overall"]) == GROUP
    assert tuple(report["trials"][0]) == TRIAL_KEYS + OPTIONAL_TRIAL_KEYS
    assert skeleton(report["aggregated"]) == {
        "eval_ep_s": "float",
        "eval_s": "float",
        "n_episodes": "int",
        "pc_success": "float",
    }
    check_report(report)


def test_numbers_trials_order_and_aggregate() -> None:
    report = build_report(inputs(fixed_trials()))
    up, down = report["per_condition"]["up"], report["per_condition"]["down"]
    assert up["instruction"] == UP and up["n"] == 2
    assert up["overall"] == {"rate": 1.0, "ci95": [0.3424, 1.0], "count": 2}
    assert (down["pick"]["count"], down["move"]["count"], down["overall"]["count"]) == (2, 1, 1)
    assert down["outcomes"] == {"dropped": 1, "success": 1}
    assert report["overall"]["overall"]["count"] == 3
    assert report["aggregated"] == {
        "pc_success": 75.0,
        "eval_s": 12.0,
        "eval_ep_s": 3.0,
        "n_episodes": 4,
    }
    assert [(t["condition"], t["seed"]) for t in report["trials"]] == [
        ("up", 10),
        ("up", 11),
        ("down", 10),
        ("down", 11),
    ]
    assert report["trials"][0]["phases"] == PHASES3
    assert report["complete"] is True


def test_instruction_swap_counts_the_instructed_target() -> None:
    swapped = [
        trial("up", 0, "dropped", {"pick": 1.0, "move": 3.0}, DOWN, inside=["down"]),
        trial("up", 1, "success", PHASES3, DOWN, inside=["up"]),
        trial("down", 0, "dropped", {"pick": 1.0}, UP, inside=[]),
    ]
    report = build_report(inputs(swapped, swap=True, planned=4))
    up = report["per_condition"]["up"]
    assert up["instruction"] == DOWN
    assert up["instructed_target"]["count"] == 1 and up["overall"]["count"] == 1
    assert report["trials"][0]["instructed_condition"] == "down"
    assert report["complete"] is False  # 3 of 4 planned trials


def test_the_first_ball_lifted_is_counted_and_said() -> None:
    results = fixed_trials()
    for result, name in zip(results, ["ball", "distractor1", "ball", None], strict=True):
        result.first_lifted = name
    report = build_report(inputs(results))
    assert report["per_condition"]["up"]["first_lifted"] == {"ball": 1, "distractor1": 1}
    assert report["per_condition"]["down"]["first_lifted"] == {"ball": 1, "none": 1}
    text = report_markdown(report)
    assert text.endswith("\nFirst ball lifted: up: ball 1, distractor1 1; down: ball 1, none 1\n")


def test_a_report_made_before_first_lifted_still_checks_and_prints() -> None:
    report = copy.deepcopy(build_report(inputs(fixed_trials())))
    for trial_row in report["trials"]:
        del trial_row["first_lifted"]
    for group in report["per_condition"].values():
        del group["first_lifted"]
    check_report(report)
    assert "First ball lifted" not in report_markdown(report)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda r: r.pop("trials"), "lacks"),
        (lambda r: r.update(schema="bivla-eval/0"), "not a bivla-eval/1"),
        (lambda r: r["per_condition"].pop("down"), "per_condition"),
        (lambda r: r["overall"]["pick"].update(rate=2.0), "outside its ci95"),
        (lambda r: r["trials"][0].pop("phases"), r"trials\[0\] lacks"),
        (lambda r: r["overall"].update(n=9), "number of trials"),
    ],
)
def test_check_report_names_what_is_wrong(change, message: str) -> None:
    report = copy.deepcopy(build_report(inputs(fixed_trials())))
    change(report)
    with pytest.raises(ReportSchemaError, match=message):
        check_report(report)


def test_markdown_is_the_papers_table() -> None:
    text = report_markdown(build_report(inputs(fixed_trials())), "Bi-VLA (MiniLM)")
    assert text.startswith("### Two-Target (language-disambiguable)\n")
    table = text[text.index("| Method") :].split("\n\n")[0].splitlines()
    assert table == [
        "| Method | Target | Pick | Move | Place | Overall |",
        "|---|---|---|---|---|---|",
        "| Bi-VLA (MiniLM) | Up | 100 (2/2) | 100 (2/2) | 100 (2/2) | 100 (2/2) |",
        "|  | Down | 100 (2/2) | 50 (1/2) | 50 (1/2) | 50 (1/2) |",
        "|  |  |  |  |  | **75 [30, 95]** |",
    ]

"""Key expressions are built in one place and documented completely."""

from __future__ import annotations

import pytest

from bivla import keys
from bivla.messages import ControlAction


def test_robot_keys_take_the_robot_id() -> None:
    assert keys.joints("omx7") == "bivla/omx7/joints"
    assert keys.camera("gripper", "omx7") == "bivla/omx7/camera/gripper"
    assert keys.events() == "bivla/omx0/events"
    assert keys.control(ControlAction.ESTOP, "r2") == "bivla/r2/control/estop"
    assert keys.alive("policy", "gpu1") == "bivla/alive/policy/gpu1"


@pytest.mark.parametrize("bad", ["", "a/b", "*", "**", "a$b", "x?y", "a b"])
def test_segments_refuse_reserved_characters(bad: str) -> None:
    with pytest.raises(ValueError, match="not a valid key segment"):
        keys.joints(bad)


def test_unknown_camera_and_action_are_refused() -> None:
    with pytest.raises(ValueError, match="cameras are overhead, gripper"):
        keys.camera("thermal")
    with pytest.raises(ValueError):
        keys.control("teleport")


def test_every_design_key_is_documented() -> None:
    templates = {t.template for t in keys.TOPICS}
    design = {
        "bivla/{robot}/joints",
        "bivla/{robot}/camera/{camera}",
        "bivla/{robot}/events",
        "bivla/{robot}/control/{action}",
        "bivla/operator/instruction",
        "bivla/language/embed",
        "bivla/policy/chunk",
        "bivla/recorder/status",
        "bivla/recorder/episodes",
        "bivla/alive/{service}",
    }
    assert design <= templates


def test_documented_templates_match_the_builders() -> None:
    built = {
        keys.joints("R"),
        keys.camera("overhead", "R"),
        keys.events("R"),
        keys.control("status", "R"),
        keys.INSTRUCTION,
        keys.LANGUAGE_EMBED,
        keys.POLICY_CHUNK,
        keys.RECORDER_STATUS,
        keys.RECORDER_EPISODES,
        keys.heartbeat("S"),
        keys.alive("S"),
    }
    filled = {
        t.template.format(robot="R", camera="overhead", action="status", service="S")
        for t in keys.TOPICS
    }
    assert filled == built


def test_service_of_alive_key() -> None:
    assert keys.service_of_alive_key("bivla/alive/policy/abc") == "policy"
    assert keys.service_of_alive_key("bivla/omx0/joints") is None

"""docker-compose.yml, checked statically (no Docker engine runs here) against the topology."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from bivla.bus import BusSettings
from bivla.deploy.compose import compose_yaml
from bivla.deploy.topology import topology
from services.controller.robot.settings import RobotSettings
from services.gateway.settings import GatewaySettings
from services.language.settings import LanguageSettings
from services.policy.serving.settings import PolicySettings
from services.recorder.recording.settings import RecorderSettings

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = ROOT / "docker-compose.yml"
SETTINGS = {
    cls.model_config["env_prefix"]: cls
    for cls in (BusSettings, RobotSettings, GatewaySettings, LanguageSettings, PolicySettings,
                RecorderSettings)
}  # fmt: skip


def document() -> dict:
    return yaml.safe_load(COMPOSE.read_text())


def test_the_committed_file_is_the_generated_one() -> None:
    assert COMPOSE.read_text() == compose_yaml(), "run `bivla compose --write docker-compose.yml`"


def test_services_are_the_topology() -> None:
    assert list(document()["services"]) == [spec.name for spec in topology()]


def python_services() -> list[tuple[str, dict]]:
    return [(n, s) for n, s in document()["services"].items() if n != "router"]


@pytest.mark.parametrize("name, service", python_services(), ids=lambda v: str(v)[:20])
def test_every_command_exists(name: str, service: dict) -> None:
    command = service["command"]
    assert command[:2] == ["python", "-m"]
    result = subprocess.run([sys.executable, "-m", command[2], "--help"], capture_output=True,
                            text=True, timeout=120)  # fmt: skip
    assert result.returncode == 0, f"{name}: {result.stderr[-500:]}"


@pytest.mark.parametrize("name, service", python_services(), ids=lambda v: str(v)[:20])
def test_every_variable_is_a_real_setting(name: str, service: dict) -> None:
    for variable in service["environment"]:
        prefix = next((p for p in SETTINGS if variable.startswith(p)), None)
        assert prefix is not None, f"{name}: {variable} belongs to no settings class"
        field = variable[len(prefix) :].lower()
        assert field in SETTINGS[prefix].model_fields, f"{name}: {variable} is not a setting"


def test_clients_reach_the_router_and_ports_stay_on_loopback() -> None:
    doc = document()
    for name, service in python_services():
        env = service["environment"]
        assert env["BIVLA_ZENOH_MODE"] == "client"
        assert env["BIVLA_ZENOH_CONNECT"] == "tcp/router:7447"
        for volume in service["volumes"]:
            assert volume.split(":")[0] in doc["volumes"], f"{name}: undeclared volume"
        for port in service.get("ports", []):
            assert port.startswith("127.0.0.1:"), f"{name} publishes {port} beyond loopback"
    gateway = doc["services"]["gateway"]
    assert "BIVLA_GATEWAY_TOKEN" in gateway["environment"]
    assert gateway["ports"] == ["127.0.0.1:8080:8080"]
    assert "ports" not in doc["services"]["router"]


def test_the_image_and_env_example_exist() -> None:
    dockerfile = (ROOT / "Dockerfile").read_text()
    assert "TORCH_VARIANT" in dockerfile and "torch==2.13.0" in dockerfile
    assert "BIVLA_GATEWAY_TOKEN=" in (ROOT / ".env.example").read_text()


def test_every_session_authenticates_at_the_router() -> None:
    """The router takes its users from the ``zenoh_users`` secret; each service joins with a
    user and the password from .env, so a client without them reaches no key."""
    doc = document()
    router = doc["services"]["router"]
    assert router["secrets"] == ["zenoh_users"]
    assert doc["secrets"]["zenoh_users"]["file"] == "./zenoh-users.txt"
    cfg = router["command"][router["command"].index("--cfg") + 1]
    assert cfg == 'transport/auth/usrpwd/dictionary_file:"/run/secrets/zenoh_users"'
    for name, service in doc["services"].items():
        if name == "router":
            continue
        env = service["environment"]
        assert env["BIVLA_ZENOH_USER"] == "bivla", name
        assert env["BIVLA_ZENOH_PASSWORD"].startswith("${BIVLA_ZENOH_PASSWORD:?"), name

"""Zenoh user/password authentication: a router with a users file lets only sessions with
credentials join, so a client without them cannot reach ``bivla/{robot}/control/*``."""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import pytest
from loopback import free_port

from bivla import keys
from bivla.bus import BusSettings, Service, open_session, request
from bivla.bus.router import is_loopback, router_settings
from bivla.cli.up import credentials_problem
from bivla.errors import BusError, ConfigError
from bivla.messages import Empty

USERS = "robot:r0b0t-secret\noperator:op-secret\n"


def test_credentials_become_the_usrpwd_entries_and_routers_get_the_users_file(tmp_path):
    users = tmp_path / "users.txt"
    users.write_text(USERS)
    client = BusSettings(user="operator", password="op-secret").config_entries()
    assert client["transport/auth/usrpwd/user"] == "operator"
    assert client["transport/auth/usrpwd/password"] == "op-secret"
    assert "transport/auth/usrpwd/dictionary_file" not in client
    router = router_settings(["tcp/0.0.0.0:7447"], users).config_entries()
    assert router["transport/auth/usrpwd/dictionary_file"] == str(users)
    assert "transport/auth/usrpwd/user" not in BusSettings().config_entries()  # zero-config
    assert "op-secret" not in repr(BusSettings(user="operator", password="op-secret"))


def test_a_user_without_password_or_a_missing_users_file_is_refused(tmp_path) -> None:
    with pytest.raises(ValueError, match="both BIVLA_ZENOH_USER and BIVLA_ZENOH_PASSWORD"):
        BusSettings(user="operator")
    with pytest.raises(ConfigError, match="no such file"):
        router_settings(["tcp/0.0.0.0:7447"], tmp_path / "none.txt")


@pytest.mark.parametrize(
    ("endpoint", "loopback"),
    [("tcp/127.0.0.1:7447", True), ("tcp/[::1]:7447", True), ("tcp/localhost:7447", True),
     ("tcp/0.0.0.0:7447", False), ("tcp/192.168.1.5:7447", False), ("tls/robot.lan:7447", False)],
)  # fmt: skip
def test_loopback_endpoints_are_told_apart(endpoint: str, loopback: bool) -> None:
    assert is_loopback(endpoint) is loopback


def test_bivla_up_with_a_users_file_needs_the_local_services_credentials(tmp_path) -> None:
    users = tmp_path / "users.txt"
    users.write_text(USERS)
    args = argparse.Namespace(users_file=users)
    assert "BIVLA_ZENOH_PASSWORD" in credentials_problem(args, {"BIVLA_ZENOH_USER": "robot"})
    creds = {"BIVLA_ZENOH_USER": "robot", "BIVLA_ZENOH_PASSWORD": "r0b0t-secret"}
    assert credentials_problem(args, creds) is None
    assert credentials_problem(argparse.Namespace(users_file=None), {}) is None


@pytest.mark.network
@pytest.mark.slow
def test_only_sessions_with_credentials_reach_the_control_keys(tmp_path: Path) -> None:
    """``bivla router --users-file`` as a process; a 'robot' serves a control key."""
    users = tmp_path / "users.txt"
    users.write_text(USERS)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = subprocess.Popen(
        [sys.executable, "-m", "bivla.cli.main", "router", "--listen", endpoint,
         "--users-file", str(users)], stderr=subprocess.PIPE, text=True,
    )  # fmt: skip

    def settings(**credentials) -> BusSettings:
        return BusSettings(connect=[endpoint], connect_timeout_ms=1500, **credentials)

    try:
        robot = settings(user="robot", password="r0b0t-secret")
        deadline = time.monotonic() + 30
        while True:  # until the router listens
            try:
                with open_session(robot):
                    break
            except BusError:
                assert time.monotonic() < deadline and router.poll() is None, router.stderr
        with (
            open_session(robot) as served,
            Service(served, keys.control_all(), Empty, lambda request_, key: Empty()),
        ):
            time.sleep(0.3)
            for name, credentials in {
                "none": {},
                "a wrong password": {"user": "operator", "password": "guess"},
                "an unknown user": {"user": "mallory", "password": "op-secret"},
            }.items():
                with (
                    pytest.raises(BusError, match="cannot open"),
                    open_session(settings(**credentials)) as session,
                ):  # never reached: the session does not open
                    request(session, keys.control("status"), Empty(), Empty, timeout=1)
                    pytest.fail(f"a session with {name} reached the control keys")
            with open_session(settings(user="operator", password="op-secret")) as operator:
                assert request(operator, keys.control("status"), Empty(), Empty, timeout=5)
    finally:
        router.terminate()
        router.wait(10)

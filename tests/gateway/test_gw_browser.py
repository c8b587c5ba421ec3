"""The web page in headless Chromium: click "put ball upward", see cameras and phases change;
the screenshot goes to docs/images/gateway.png."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
from cdp import Browser, chromium
from gw_helpers import fakes, gateway, start, stop, wait_alive, wait_until

from bivla.bus import BusSettings

pytestmark = [pytest.mark.network, pytest.mark.slow]
DOCS_IMAGE = Path(__file__).resolve().parents[2] / "docs" / "images" / "gateway.png"
BINARY = chromium()


@pytest.fixture(scope="module")
def page_url(router_endpoint: str) -> Iterator[str]:
    """The real robot (lockstep), a fake language service and the gateway."""
    if BINARY is None:
        pytest.skip("chromium is not installed (apt-get install chromium): browser test skipped")
    pytest.importorskip("websockets.sync.client", reason="websockets (the CDP client) missing")
    env = dict(os.environ, BIVLA_ZENOH_CONNECT=router_endpoint, BIVLA_ZENOH_MODE="client")
    robot = start(["robot", "--clock", "lockstep"], env)
    bus = BusSettings(connect=[router_endpoint], connect_timeout_ms=3000)
    try:
        with fakes(bus, robot=False), gateway(bus) as url:
            wait_alive(url, "robot")
            wait_alive(url, "language", timeout=10)
            yield url
    finally:
        stop(robot)


@pytest.fixture()
def browser(tmp_path: Path) -> Iterator[Browser]:
    session = Browser(BINARY, tmp_path / "profile")
    try:
        yield session
    finally:
        session.close()


def _text(browser: Browser, element: str) -> str:
    return browser.evaluate(f"document.getElementById({element!r}).textContent")


def test_quick_button_runs_an_episode_shown_live(
    page_url: str, browser: Browser, tmp_path: Path
) -> None:
    """The screenshot lands in ``tmp_path``; with ``BIVLA_UPDATE_DOCS=1`` also in docs/."""
    browser.goto(page_url)
    wait_until(
        lambda: browser.evaluate(
            "document.getElementById('cam-overhead')?.naturalWidth > 0 && "
            "document.getElementById('cam-gripper')?.naturalWidth > 0 && "
            "document.querySelectorAll('#services li.up').length >= 2"
        ),
        30,
        "cameras and services",
    )
    assert browser.evaluate("document.querySelectorAll('#quick button').length") == 4
    browser.evaluate(
        "[...document.querySelectorAll('#quick button')]"
        ".find(b => b.textContent === 'put ball upward').click()"
    )
    phases: list[str] = []
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        phase = _text(browser, "phase")
        if not phases or phases[-1] != phase:
            phases.append(phase)
        if phase == "move":
            break
        time.sleep(0.05)
    log = browser.evaluate("document.getElementById('log').innerText")
    assert phases[-1] == "move", f"phases seen: {phases}; {_text(browser, 'message')}; {log}"
    assert "pick" in phases
    time.sleep(0.5)  # let the plot and the cameras catch up
    png = browser.screenshot(tmp_path / "gateway.png")
    if os.environ.get("BIVLA_UPDATE_DOCS") == "1":
        DOCS_IMAGE.write_bytes(png)
    image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape[:2] == (860, 1280)
    assert _text(browser, "instruction") == "put ball upward"
    assert "two-target / up" in _text(browser, "scene")
    left = image[80:400, 16:840]  # the camera row: a rendered scene, not a flat background
    assert left.std() > 20, "no camera image in the screenshot"
    wait_until(lambda: _text(browser, "outcome") == "success", 90, "the episode to succeed")

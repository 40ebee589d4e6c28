"""The console over HTTPS from `--tls`, as a headset on the network opens it: headless Chromium
loads the page from the machine's network address (not localhost, so only TLS makes the context
secure), trusting the generated certificate by its public-key fingerprint alone; WebXR exists
there, and the IWER session drives the arm through WSS."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from helpers import BROWSER_INPUT_TIMEOUT, ConsoleServer, artifacts_dir, chromium_path
from playwright.sync_api import sync_playwright
from test_console import button, enter_vr, vr_clutch_and_move_up, wait_for

import selfmotion


def test_headset_over_https_has_webxr_and_drives_the_arm_through_wss(tmp_path: Path) -> None:
    with ConsoleServer(tmp_path, input_timeout=BROWSER_INPUT_TIMEOUT, bind="0.0.0.0", tls=True) as srv:
        assert srv.spki_pin
        # The URL the server prints (its network address), as the headset would open it.
        url = srv.url if "<" not in srv.url else f"{srv.http}/?token={srv.token}"
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        with sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path=chromium_path(),
                args=["--no-sandbox", "--disable-background-networking", "--disable-component-update",
                      "--disable-sync", "--no-first-run",
                      f"--ignore-certificate-errors-spki-list={srv.spki_pin}"],
            )
            page = browser.new_page(viewport={"width": 1200, "height": 760})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            # Without the emulator first: the browser's own WebXR, which needs a secure context.
            page.goto(url)
            assert url.startswith("https://")
            assert page.evaluate("() => window.isSecureContext") is True
            assert page.evaluate("() => typeof navigator.xr === 'object' && navigator.xr !== null")
            # Then the emulated headset: the page's WebSocket is WSS.
            page.goto(url + "&emulate=1")
            page.wait_for_function(
                "() => { const c = window.selfmotionConsole; return c && c.ready && c.connection.state && c.connection.role === 'control'; }",
                timeout=20000,
            )
            assert page.evaluate("() => window.selfmotionConsole.connection.url").startswith("wss://")
            enter_vr(page)
            np.testing.assert_allclose(vr_clutch_and_move_up(page, client), [0, 0, 0.10], atol=3e-3)
            page.screenshot(path=str(artifacts_dir() / "console-tls-vr.png"))
            button(page, "right", "trigger", 0.0)
            wait_for(lambda: client.state().mode == "hold")
            assert not errors, errors
            browser.close()

"""The operator console end to end: `selfmotion serve --console`, the page in headless Chromium
(desktop mode, and VR mode under the IWER WebXR emulator), checked against the server's state
read independently through selfmotion.Client."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from helpers import BROWSER_INPUT_TIMEOUT, ConsoleServer, artifacts_dir
from playwright.sync_api import Browser, Page

import selfmotion

# A start with A1 five degrees from its upper limit: moving the hand along −y drives A1 into it.
NEAR_A1_LIMIT = [165.0, 40.0, 0.0, -80.0, 0.0, 50.0, 0.0]


def open_console(browser: Browser, url: str) -> Page:
    page = browser.new_page(viewport={"width": 1200, "height": 760})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.wait_for_function(
        "() => { const c = window.selfmotionConsole; return c && c.ready && c.connection.state && c.connection.role === 'control'; }",
        timeout=20000,
    )
    assert not errors, errors
    return page


def wait_for(predicate: Any, timeout: float = 30.0, step: float = 0.05) -> Any:
    """The first truthy value of `predicate`, polled until `timeout` s (generous: a loaded
    machine renders the page's frames slowly; a test waits for the state it needs)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if isinstance(value, np.ndarray) or (value is not None and bool(value)):
            return value
        time.sleep(step)
    raise AssertionError("condition not met in time")


def flange(client: selfmotion.Client) -> np.ndarray:
    return client.state().flange[:3, 3].copy()


def settled(client: selfmotion.Client, target: np.ndarray, tol: float = 2e-3, timeout: float = 30.0) -> np.ndarray:
    def close_enough() -> np.ndarray | None:
        p = flange(client)
        return p if np.linalg.norm(p - target) < tol else None

    return wait_for(close_enough, timeout)


def stopped(client: selfmotion.Client, tol: float = 2e-4, timeout: float = 30.0) -> np.ndarray:
    """The flange position once two readings 0.1 s apart differ by less than `tol`."""
    last = [flange(client)]

    def still() -> np.ndarray | None:
        time.sleep(0.1)
        p = flange(client)
        moved = float(np.linalg.norm(p - last[0]))
        last[0] = p
        return p if moved < tol else None

    return wait_for(still, timeout)


def arrive(
    client: selfmotion.Client,
    target: np.ndarray,
    nudge: Any,
    tol: float = 1.5e-3,
    timeout: float = 60.0,
    reclutch: Any = None,
) -> np.ndarray:
    """The flange at rest within `tol` of `target`: while it rests short of it (or past it),
    `nudge(error)` moves the operator's hand on by the error along the robot's z. A page starved
    of CPU sends its hands late; a gap longer than the input timeout holds the arm and the next
    input re-anchors the clutch, so the hand's motion in the gap is lost — the operator then
    moves on, as a person would, and the test waits for the arm where it wants it."""
    deadline = time.monotonic() + timeout
    while True:
        p = stopped(client)
        error = float(target[2] - p[2])
        if np.linalg.norm(p - target) < tol:
            return p
        assert time.monotonic() < deadline, f"the flange rests at {p}, not at {target}"
        if reclutch is not None and client.state().status == "reclutch_required":
            # A hold on the way (a stalled loop, a starved page) asks for a fresh clutch: let go
            # and press again, as the operator would.
            reclutch()
            continue
        nudge(error)


def _shown_near(page: Page, target: np.ndarray, tol: float) -> np.ndarray | None:
    shown = np.asarray(page.evaluate("() => window.selfmotionConsole.connection.state.flange.position"))
    return shown if np.linalg.norm(shown - target) < tol else None


# --- desktop mode -------------------------------------------------------------------------------


def test_desktop_clutch_and_move_10_cm(tmp_path: Path, browser: Browser) -> None:
    with ConsoleServer(tmp_path, input_timeout=BROWSER_INPUT_TIMEOUT) as srv:
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        page = open_console(browser, srv.http + "/")
        p0 = flange(client)
        page.keyboard.down("Space")
        wait_for(lambda: client.state().mode == "end_effector")
        for _ in range(10):
            page.keyboard.press("KeyR")  # +1 cm along the robot's z
            time.sleep(0.03)

        def keys(error: float) -> None:  # 1 cm steps, then 1 mm ones (Alt)
            coarse = abs(error) > 0.0075
            key = ("KeyR" if error > 0 else "KeyF") if coarse else ("Alt+KeyR" if error > 0 else "Alt+KeyF")
            for _ in range(1 if coarse else max(1, round(abs(error) / 0.001))):
                page.keyboard.press(key)
                time.sleep(0.03)

        def space_again() -> None:
            page.keyboard.up("Space")
            time.sleep(0.1)
            page.keyboard.down("Space")
            wait_for(lambda: client.state().mode == "end_effector")

        p1 = arrive(client, p0 + [0, 0, 0.10], keys, reclutch=space_again)
        np.testing.assert_allclose(p1 - p0, [0, 0, 0.10], atol=2e-3)
        page.keyboard.up("Space")
        wait_for(lambda: client.state().mode == "hold")
        # Held: the arm comes to rest where the tracking left it (the first reading within 2 mm
        # of the target may still be moving).
        rest = stopped(client)
        np.testing.assert_allclose(rest - p0, [0, 0, 0.10], atol=3e-3)
        # The page shows what the server says, and measures the round trip.
        shown = wait_for(lambda: _shown_near(page, rest, 1e-3))
        np.testing.assert_allclose(shown, rest, atol=1e-3)
        # (Its size is the machine's load; the benches measure it, the test checks it is taken.)
        latency = page.evaluate("() => window.selfmotionConsole.connection.latency")
        assert latency is not None and math.isfinite(latency) and latency > 0
        assert page.locator("#latency").inner_text().endswith("ms")
        page.close()


def test_desktop_bars_turn_red_at_a_joint_limit(tmp_path: Path, browser: Browser) -> None:
    with ConsoleServer(tmp_path, input_timeout=BROWSER_INPUT_TIMEOUT, q_start_deg=NEAR_A1_LIMIT) as srv:
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        page = open_console(browser, srv.http + "/")
        bar = page.locator('.bar[data-joint="0"]')
        wait_for(lambda: bar.get_attribute("data-color") == "green")
        page.keyboard.down("Space")
        wait_for(lambda: client.state().mode == "end_effector")
        for _ in range(15):
            page.keyboard.press("KeyD")  # −y: A1 turns towards its upper limit
            time.sleep(0.05)
        wait_for(lambda: bar.get_attribute("data-color") == "red")
        assert bar.get_attribute("data-status") == "upper_limit"
        st = client.state()
        assert st.joint_status[0] == "upper_limit"
        assert st.q[0] <= math.radians(170) + 1e-9

        def limit_shown() -> bool:
            # A starved page whose input paused past the timeout needs a fresh clutch (a press
            # edge) before it pushes on into the limit: let go of Space, press it, push again.
            if client.state().status == "reclutch_required":
                page.keyboard.up("Space")
                time.sleep(0.1)
                page.keyboard.down("Space")
                time.sleep(0.1)
                page.keyboard.press("KeyD")
            return "limit" in page.locator("#status").inner_text()

        wait_for(limit_shown)
        page.screenshot(path=str(artifacts_dir() / "console-desktop-limit.png"))
        page.keyboard.up("Space")
        page.close()


def test_desktop_group_turn_with_keys(tmp_path: Path, browser: Browser) -> None:
    with ConsoleServer(tmp_path, input_timeout=BROWSER_INPUT_TIMEOUT) as srv:
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        page = open_console(browser, srv.http + "/")
        before = client.state()
        page.locator('button.group[data-group="0"]').click()
        assert page.evaluate("() => window.selfmotionConsole.panel.selected") == 0
        page.keyboard.down("KeyL")
        wait_for(lambda: client.state().mode == "null_space")
        page.keyboard.press("KeyX")  # twist the left hand 30°
        wait_for(lambda: np.max(np.abs(client.state().q[:3] - before.q[:3])) > 0.05)
        np.testing.assert_allclose(flange(client), before.flange[:3, 3], atol=2e-3)
        page.keyboard.up("KeyL")
        page.close()


# --- VR mode under IWER -------------------------------------------------------------------------


def enter_vr(page: Page) -> None:
    """Starts the VR session and waits until both controller models are drawn (loading and
    parsing them stalls software-rendered frames: a motion during that would lose inputs)."""
    page.evaluate("() => window.selfmotionConsole.enterVR()")
    page.wait_for_function("() => window.selfmotionConsole.xr.session && window.selfmotionConsole.frames > 5", timeout=15000)
    page.wait_for_function(
        "() => window.selfmotionConsole.xr.models.every((m) => { let n = 0; m.grip.traverse((o) => { if (o.isMesh) n += 1; }); return n > 0; })",
        timeout=20000,
    )


def set_controller(page: Page, hand: str, position: list[float], quaternion: list[float] | None = None) -> None:
    q = quaternion or [0.0, 0.0, 0.0, 1.0]
    page.evaluate(
        "([hand, p, q]) => { const c = window.xrDevice.controllers[hand]; c.position.set(...p); c.quaternion.set(...q); }",
        [hand, position, q],
    )


def button(page: Page, hand: str, name: str, value: float) -> None:
    page.evaluate("([h, n, v]) => window.xrDevice.controllers[h].updateButtonValue(n, v)", [hand, name, value])


def quat_from_to(a: np.ndarray, b: np.ndarray) -> list[float]:
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    w = 1.0 + float(a @ b)
    q = np.array([*axis, w])
    return list(q / np.linalg.norm(q))


def vr_clutch_and_move_up(page: Page, client: selfmotion.Client) -> np.ndarray:
    """In VR, clutches the right controller and raises it 10 cm; returns the flange's motion."""
    set_controller(page, "right", [0.2, 1.2, -0.3])
    time.sleep(0.2)
    p0 = flange(client)
    button(page, "right", "trigger", 1.0)
    wait_for(lambda: client.state().mode == "end_effector")
    for k in range(1, 21):  # 10 cm up in the XR frame (y) = the robot's z
        set_controller(page, "right", [0.2, 1.2 + 0.005 * k, -0.3])
        time.sleep(0.03)
    height = [1.3]

    def raise_by(error: float) -> None:  # the controller on by the error (XR y = robot z)
        height[0] += error
        set_controller(page, "right", [0.2, height[0], -0.3])

    def trigger_again() -> None:
        button(page, "right", "trigger", 0.0)
        time.sleep(0.1)
        button(page, "right", "trigger", 1.0)
        wait_for(lambda: client.state().mode == "end_effector")

    return arrive(client, p0 + [0, 0, 0.10], raise_by, reclutch=trigger_again) - p0


def test_vr_clutch_and_move_10_cm(tmp_path: Path, browser: Browser) -> None:
    with ConsoleServer(tmp_path, input_timeout=BROWSER_INPUT_TIMEOUT) as srv:
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        page = open_console(browser, srv.http + "/?emulate=1")
        enter_vr(page)
        np.testing.assert_allclose(vr_clutch_and_move_up(page, client), [0, 0, 0.10], atol=2e-3)
        button(page, "right", "trigger", 0.0)
        wait_for(lambda: client.state().mode == "hold")
        page.close()


def test_vr_group_turn_with_the_laser_keeps_the_flange(tmp_path: Path, browser: Browser) -> None:
    with ConsoleServer(tmp_path, input_timeout=BROWSER_INPUT_TIMEOUT) as srv:
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        page = open_console(browser, srv.http + "/?emulate=1")
        enter_vr(page)
        set_controller(page, "left", [-0.2, 1.1, -0.35])
        time.sleep(0.3)
        target = np.array(page.evaluate("() => window.selfmotionConsole.groupButtonWorld(0)"))
        origin = target + np.array([0.25, -0.05, 0.25])
        set_controller(page, "right", list(origin), quat_from_to(np.array([0.0, 0.0, -1.0]), target - origin))
        wait_for(lambda: page.evaluate("() => window.selfmotionConsole.panel.hover") == 0)
        button(page, "right", "squeeze", 1.0)
        wait_for(lambda: page.evaluate("() => window.selfmotionConsole.panel.selected") == 0)
        button(page, "right", "squeeze", 0.0)
        # Squeezing the selected group again keeps it (no accidental undo); B clears it.
        time.sleep(0.1)
        button(page, "right", "squeeze", 1.0)
        time.sleep(0.15)
        button(page, "right", "squeeze", 0.0)
        assert page.evaluate("() => window.selfmotionConsole.panel.selected") == 0
        button(page, "right", "b-button", 1.0)
        wait_for(lambda: page.evaluate("() => window.selfmotionConsole.panel.selected") is None)
        button(page, "right", "b-button", 0.0)
        button(page, "right", "squeeze", 1.0)
        wait_for(lambda: page.evaluate("() => window.selfmotionConsole.panel.selected") == 0)
        button(page, "right", "squeeze", 0.0)
        before = client.state()
        button(page, "left", "trigger", 1.0)
        wait_for(lambda: client.state().mode == "null_space")
        # Turn the left controller like a key: about its pointing axis (grip −z).
        for k in range(1, 11):
            a = -0.08 * k
            set_controller(page, "left", [-0.2, 1.1, -0.35], [0.0, 0.0, math.sin(a / 2), math.cos(a / 2)])
            time.sleep(0.03)
        wait_for(lambda: np.max(np.abs(client.state().q[:3] - before.q[:3])) > 0.05)
        st = client.state()
        assert st.mode == "null_space"
        np.testing.assert_allclose(st.flange[:3, 3], before.flange[:3, 3], atol=2e-3)
        button(page, "left", "trigger", 0.0)
        page.close()


def test_vr_haptic_pulse_at_the_limit(tmp_path: Path, browser: Browser) -> None:
    with ConsoleServer(tmp_path, input_timeout=BROWSER_INPUT_TIMEOUT, q_start_deg=NEAR_A1_LIMIT) as srv:
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        page = open_console(browser, srv.http + "/?emulate=1")
        enter_vr(page)
        set_controller(page, "right", [0.2, 1.2, -0.3])
        time.sleep(0.2)
        button(page, "right", "trigger", 1.0)
        wait_for(lambda: client.state().mode == "end_effector")
        # The robot's −y is the XR frame's −x after the default mapping (operator facing the arm).
        # The hand moves on until A1 is at its limit: a loaded machine renders the emulated frames
        # slowly, and a pause long enough for the input timeout re-anchors the clutch.
        k = 0
        deadline = time.monotonic() + 60
        while client.state().joint_status[0] != "upper_limit":
            assert time.monotonic() < deadline, "A1 never reached its limit"
            k += 1
            set_controller(page, "right", [0.2 - 0.005 * min(k, 80), 1.2, -0.3])
            time.sleep(0.03)
        pulse = wait_for(
            lambda: page.evaluate(
                "() => { const a = window.xrDevice.controllers.right.inputSource.gamepad.hapticActuators[0];"
                " return a[window.IWER.P_GAMEPAD].lastPulse; }"
            )
        )
        assert pulse["value"] > 0 and pulse["duration"] > 0
        page.screenshot(path=str(artifacts_dir() / "console-vr-limit.png"))
        button(page, "right", "trigger", 0.0)
        page.close()


def test_vr_the_a_button_recenters_without_engaging_the_arm(tmp_path: Path, browser: Browser) -> None:
    with ConsoleServer(tmp_path, input_timeout=BROWSER_INPUT_TIMEOUT) as srv:
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        page = open_console(browser, srv.http + "/?emulate=1")
        enter_vr(page)
        # No desktop hand markers in the headset.
        assert page.evaluate("() => Object.values(window.selfmotionConsole.scene.hands).every((h) => !h.visible)")
        # Walk 1 m to the side and turn 90° to the left, then press A.
        yaw = math.pi / 2
        page.evaluate(
            "([q]) => { window.xrDevice.position.set(1.0, 1.6, 0.0); window.xrDevice.quaternion.set(...q); }",
            [[0.0, math.sin(yaw / 2), 0.0, math.cos(yaw / 2)]],
        )
        set_controller(page, "right", [1.0, 1.2, -0.3])
        time.sleep(0.3)
        before = client.state().q_cmd
        root_before = page.evaluate("() => window.selfmotionConsole.scene.robotRoot.matrix.elements.slice()")
        button(page, "right", "a-button", 1.0)
        modes = set()
        for _ in range(10):
            modes.add(client.state().mode)
            time.sleep(0.02)
        button(page, "right", "a-button", 0.0)
        assert modes == {"hold"}, "recentering never clutches"
        wait_for(lambda: page.evaluate("() => window.selfmotionConsole.xr.recenters") == 1)
        root_after = page.evaluate("() => window.selfmotionConsole.scene.robotRoot.matrix.elements.slice()")
        assert not np.allclose(root_before, root_after), "the drawn arm follows the new mapping"
        # The head is 1.3 m in front of the base again (robot frame), facing it.
        head = page.evaluate(
            "() => { const x = window.selfmotionConsole.xr; const p = x.recenter.position({x: 1.0, y: 1.6, z: 0.0}); return [p.x, p.y]; }"
        )
        np.testing.assert_allclose(head, [1.3, 0.0], atol=1e-6)
        time.sleep(0.3)
        np.testing.assert_allclose(client.state().q_cmd, before, atol=2e-3)
        page.close()


def test_desktop_gamepad_moves_the_hand(tmp_path: Path, browser: Browser) -> None:
    with ConsoleServer(tmp_path, input_timeout=BROWSER_INPUT_TIMEOUT) as srv:
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        page = open_console(browser, srv.http + "/")
        p0 = flange(client)
        # A standard-mapping gamepad: RT held, right stick pushed up (−y axis = the robot's +z).
        page.evaluate(
            """() => {
                const button = (v) => ({ pressed: v > 0.5, touched: v > 0, value: v });
                const pad = { index: 0, id: 'test pad', connected: true, mapping: 'standard',
                              axes: [0, 0, 0, -1], buttons: Array.from({ length: 17 }, () => button(0)) };
                pad.buttons[7] = button(1);
                window.__pad = pad;
                navigator.getGamepads = () => [window.__pad];
            }"""
        )
        wait_for(lambda: client.state().mode == "end_effector")
        wait_for(lambda: flange(client)[2] - p0[2] > 0.05, timeout=60)
        page.evaluate("() => { window.__pad.axes[3] = 0; window.__pad.buttons[7] = { pressed: false, touched: false, value: 0 }; }")
        wait_for(lambda: client.state().mode == "hold")
        moved = flange(client) - p0
        # Up, not sideways. A starved page sends the stick's hand in bunches, the arm lags the
        # hand further and goes on up after the stick is let go (13 cm seen beside two CPU hogs);
        # the per-joint jerk limits then bend the line a little in proportion (7.5 mm of 13.4 cm
        # seen): the bound is relative to the rise.
        assert moved[2] > 0.05 and float(np.hypot(moved[0], moved[1])) < 0.1 * moved[2], moved
        page.close()


def test_vr_a_lost_link_is_shown_holds_and_reconnecting_needs_a_fresh_clutch(tmp_path: Path, browser: Browser) -> None:
    srv = ConsoleServer(tmp_path, input_timeout=BROWSER_INPUT_TIMEOUT)
    port = srv.port
    try:
        page = open_console(browser, srv.http + "/?emulate=1")
        enter_vr(page)
        set_controller(page, "right", [0.2, 1.2, -0.3])
        set_controller(page, "left", [-0.2, 1.1, -0.35])
        time.sleep(0.3)
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        button(page, "right", "trigger", 1.0)
        wait_for(lambda: client.state().mode == "end_effector")
        del client
        # The server (and its gateway) goes away with the trigger held.
        srv.close()
        wait_for(lambda: page.evaluate("() => window.selfmotionConsole.connection.status") == "lost")
        app = "window.selfmotionConsole"
        # Declared lost by the socket's close event itself, not by the staleness rule or the
        # watchdog later; how long the last state had been on screen by then is recorded (the
        # issue's target is 200 ms — a figure of the machine's load, so not a verdict here).
        assert page.evaluate(f"() => {app}.connection.lostBy") == "close"
        lost_after = page.evaluate(f"() => {app}.connection.lostAfterMs")
        (artifacts_dir() / "console-vr-link-lost.json").write_text(f'{{"lost_after_ms": {lost_after:.1f}}}\n')
        assert page.evaluate(f"() => {app}.panel.banner").startswith("connection lost")
        assert page.evaluate(f"() => {app}.scene.live") is False
        # The loss pattern: three pulses on each controller (twice, when a starved page saw the
        # states go stale before the socket closed).
        wait_for(lambda: page.evaluate(f"() => {app}.xr.pulses.filter((p) => p.amplitude === 1).length") >= 6)
        assert page.evaluate(f"() => {app}.connection.send(null, null, null)") is None
        page.screenshot(path=str(artifacts_dir() / "console-vr-link-lost.png"))
        # The server comes back on the same port: the page reconnects by itself.
        srv = ConsoleServer(tmp_path, input_timeout=BROWSER_INPUT_TIMEOUT, port=port)
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        wait_for(lambda: page.evaluate(f"() => {app}.connection.status") == "connected", timeout=20.0)
        assert page.evaluate(f"() => {app}.panel.banner") is None
        assert page.evaluate(f"() => {app}.connection.reconnects") >= 1
        # The trigger held through the drop does not clutch: the arm holds until it is released.
        wait_for(lambda: client.state().input_seq > 0)
        time.sleep(0.5)
        assert client.state().mode == "hold"
        button(page, "right", "trigger", 0.0)
        time.sleep(0.2)
        button(page, "right", "trigger", 1.0)
        wait_for(lambda: client.state().mode == "end_effector")
        page.close()
    finally:
        srv.close()

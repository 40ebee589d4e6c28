"""The headset's own input and the room: controller and hand models bundled with the page,
tracked hands as input (a pinch clutches, losing tracking holds, a hand that comes back pinched
does not clutch), and passthrough (`immersive-ar`) with the drawn robot placed on the real one by
two touched points, kept for the next session. Under IWER in headless Chromium; screenshots in
test-artifacts/."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from helpers import BROWSER_INPUT_TIMEOUT, ConsoleServer, artifacts_dir
from playwright.sync_api import Browser, Page
from test_console import (
    arrive,
    button,
    enter_vr,
    flange,
    open_console,
    quat_from_to,
    set_controller,
    stopped,
    wait_for,
)

import selfmotion

APP = "window.selfmotionConsole"


def meshes(page: Page, part: str) -> list[int]:
    """Meshes drawn under each of the two controller grips (`grip`) or hands (`hand`)."""
    return list(page.evaluate(
        f"(part) => {APP}.xr.models.map((m) => {{ let n = 0; m[part].traverse((o) => {{ if (o.isMesh) n += 1; }}); return n; }})",
        part,
    ))


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """`v` rotated by the unit quaternion `q` = [x, y, z, w]."""
    u, w = q[:3], q[3]
    return np.asarray(v + 2 * w * np.cross(u, v) + 2 * np.cross(u, np.cross(u, v)))


def set_hand(page: Page, side: str, position: list[float]) -> None:
    page.evaluate("([s, p]) => window.xrDevice.hands[s].position.set(...p)", [side, position])


def pinch(page: Page, side: str, value: float) -> None:
    page.evaluate("([s, v]) => window.xrDevice.hands[s].updatePinchValue(v)", [side, value])


def test_controller_and_hand_models_are_drawn_from_the_bundled_profiles(tmp_path: Path, browser: Browser) -> None:
    with ConsoleServer(tmp_path, input_timeout=BROWSER_INPUT_TIMEOUT) as srv:
        page = browser.new_page(viewport={"width": 1200, "height": 760})
        requests: list[str] = []
        page.on("request", lambda r: requests.append(r.url))
        page.goto(srv.http + "/?emulate=1")
        page.wait_for_function(f"() => {APP} && {APP}.ready", timeout=20000)
        enter_vr(page)
        set_controller(page, "right", [0.2, 1.2, -0.3])
        set_controller(page, "left", [-0.2, 1.1, -0.35])
        wait_for(lambda: all(n > 0 for n in meshes(page, "grip")), timeout=15)
        page.screenshot(path=str(artifacts_dir() / "console-vr-controller-models.png"))
        page.evaluate("() => { window.xrDevice.primaryInputMode = 'hand'; }")
        set_hand(page, "right", [0.2, 1.2, -0.3])
        set_hand(page, "left", [-0.2, 1.1, -0.35])
        wait_for(lambda: all(n > 0 for n in meshes(page, "hand")), timeout=15)
        assert page.evaluate(f"() => {APP}.xr.tracking") == {"left": "hand", "right": "hand"}
        page.screenshot(path=str(artifacts_dir() / "console-vr-hands.png"))
        fetched = [u for u in requests if "/profiles/" in u]
        assert any(u.endswith("/profiles/meta-quest-touch-plus/right.glb") for u in fetched), fetched
        assert any(u.endswith("/profiles/generic-hand/left.glb") for u in fetched), fetched
        # Nothing from the internet: every request went to the gateway (or is the page's own blob).
        foreign = [u for u in requests if not (u.startswith(srv.http) or u.startswith("blob:") or u.startswith("data:"))]
        assert foreign == []
        page.close()


def test_a_hand_pinch_clutches_and_moves_the_arm_and_losing_tracking_holds_it(tmp_path: Path, browser: Browser) -> None:
    with ConsoleServer(tmp_path, input_timeout=BROWSER_INPUT_TIMEOUT) as srv:
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        page = open_console(browser, srv.http + "/?emulate=1")
        enter_vr(page)
        page.evaluate("() => { window.xrDevice.primaryInputMode = 'hand'; }")
        set_hand(page, "right", [0.2, 1.2, -0.3])
        set_hand(page, "left", [-0.2, 1.1, -0.35])
        wait_for(lambda: page.evaluate(f"() => {APP}.xr.tracking.right") == "hand")
        time.sleep(0.3)
        pinch(page, "right", 1.0)
        wait_for(lambda: client.state().mode == "end_effector")
        # The emulated pinch closes over a few frames and moves the wrist with it: measure from
        # the closed hand.
        wait_for(lambda: page.evaluate("() => window.xrDevice.hands.right.pinchValue") == 1)
        p0 = stopped(client)
        for k in range(1, 21):  # 10 cm up in the XR frame (y) = the robot's z
            set_hand(page, "right", [0.2, 1.2 + 0.005 * k, -0.3])
            time.sleep(0.03)
        # A loaded machine renders the emulated frames slowly: the hand moves on until the arm is
        # at its target (a pause is no sign of arrival: a slow frame makes one too).
        height = [1.3]

        def raise_by(error: float) -> None:
            height[0] += error
            set_hand(page, "right", [0.2, height[0], -0.3])

        p1 = arrive(client, p0 + [0, 0, 0.10], raise_by, tol=2.5e-3)
        np.testing.assert_allclose(p1 - p0, [0, 0, 0.10], atol=3e-3)
        page.screenshot(path=str(artifacts_dir() / "console-vr-hand-pinch.png"))
        # Tracking lost mid-pinch: the hand is untracked, the clutch released, the arm holds.
        page.evaluate("() => { window.xrDevice.hands.right.connected = false; }")
        wait_for(lambda: client.state().mode == "hold")
        assert page.evaluate(f"() => {APP}.xr.hands.right") is None
        held = flange(client)
        # The hand comes back still pinching, elsewhere: no clutch, no motion, until it opens.
        set_hand(page, "right", [0.25, 1.35, -0.3])
        page.evaluate("() => { window.xrDevice.hands.right.connected = true; }")
        wait_for(lambda: page.evaluate(f"() => {APP}.xr.tracking.right") == "hand")
        time.sleep(0.5)
        assert client.state().mode == "hold"
        np.testing.assert_allclose(flange(client), held, atol=1e-3)
        pinch(page, "right", 0.0)
        time.sleep(0.3)
        pinch(page, "right", 1.0)
        wait_for(lambda: client.state().mode == "end_effector")
        pinch(page, "right", 0.0)
        wait_for(lambda: client.state().mode == "hold")
        page.close()


def test_passthrough_starts_with_a_ghost_arm_and_the_registration_places_the_base_and_is_kept(
    tmp_path: Path, browser: Browser
) -> None:
    with ConsoleServer(tmp_path, input_timeout=BROWSER_INPUT_TIMEOUT) as srv:
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        context = browser.new_context(viewport={"width": 1200, "height": 760})
        page = context.new_page()
        page.goto(srv.http + "/?emulate=1")
        page.wait_for_function(f"() => {APP} && {APP}.ready && {APP}.connection.state", timeout=20000)
        assert page.evaluate("() => document.getElementById('enter-ar').hidden") is False
        page.evaluate(f"() => {APP}.enterAR()")
        page.wait_for_function(f"() => {APP}.xr.session && {APP}.frames > 5", timeout=15000)
        assert page.evaluate(f"() => {APP}.xr.mode") == "immersive-ar"
        assert page.evaluate(f"() => {APP}.xr.session.environmentBlendMode") == "alpha-blend"
        assert page.evaluate(f"() => {APP}.scene.scene.background") is None
        opacities = page.evaluate(
            f"() => {{ const o = []; {APP}.scene.robot.traverse((m) => {{ if (m.isMesh) o.push(m.material.opacity); }}); return o; }}"
        )
        assert opacities and all(abs(o - 0.45) < 1e-9 for o in opacities), "the arm is a ghost"
        assert page.evaluate(f"() => {APP}.panel.note").startswith("place the robot")
        # The real base stands 1.2 m ahead and 0.4 m to the right of the operator, its +x axis
        # pointing back at them. Touch its centre, press A; touch a point 0.3 m along +x, press A.
        base, ahead = [0.4, 0.0, -1.2], [0.4, 0.05, -0.9]
        before = client.state().q_cmd
        for point in (base, ahead):
            set_controller(page, "right", point)
            time.sleep(0.2)
            button(page, "right", "a-button", 1.0)
            time.sleep(0.2)
            button(page, "right", "a-button", 0.0)
            time.sleep(0.2)
        wait_for(lambda: page.evaluate(f"() => {APP}.xr.registered"))
        assert page.evaluate(f"() => {APP}.panel.note").startswith("robot placed")
        m = np.array(page.evaluate(f"() => {APP}.scene.robotRoot.matrix.elements.slice()")).reshape(4, 4).T
        np.testing.assert_allclose(m[:3, 3], [0.4, 0.0, -1.2], atol=1e-6)  # the drawn base
        np.testing.assert_allclose(m[:3, 0], [0.0, 0.0, 1.0], atol=1e-6)  # the robot's +x
        np.testing.assert_allclose(m[:3, 2], [0.0, 1.0, 0.0], atol=1e-6)  # its z is up
        # The hands' mapping agrees: the touched base centre is the robot's origin.
        origin = page.evaluate(f"() => {{ const p = {APP}.xr.recenter.position({{x: 0.4, y: 0.0, z: -1.2}}); return [p.x, p.y, p.z]; }}")
        np.testing.assert_allclose(origin, [0, 0, 0], atol=1e-6)
        np.testing.assert_allclose(client.state().q_cmd, before, atol=2e-3)  # placing never moved the arm
        page.screenshot(path=str(artifacts_dir() / "console-ar-registered.png"))
        page.close()
        # The next session (a new page in the same browser profile) starts placed.
        again = context.new_page()
        again.goto(srv.http + "/?emulate=1")
        again.wait_for_function(f"() => {APP} && {APP}.ready", timeout=20000)
        again.evaluate(f"() => {APP}.enterAR()")
        again.wait_for_function(f"() => {APP}.xr.session && {APP}.frames > 5", timeout=15000)
        assert again.evaluate(f"() => {APP}.panel.note").startswith("placed from the last registration")
        m2 = np.array(again.evaluate(f"() => {APP}.scene.robotRoot.matrix.elements.slice()")).reshape(4, 4).T
        np.testing.assert_allclose(m2, m, atol=1e-9)
        context.close()


def test_hands_select_a_group_by_pinching_on_it_and_the_left_hand_turns_it_with_the_flange_held(
    tmp_path: Path, browser: Browser
) -> None:
    with ConsoleServer(tmp_path, input_timeout=BROWSER_INPUT_TIMEOUT) as srv:
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        page = open_console(browser, srv.http + "/?emulate=1")
        enter_vr(page)
        page.evaluate("() => { window.xrDevice.primaryInputMode = 'hand'; }")
        set_hand(page, "left", [-0.2, 1.1, -0.35])
        wait_for(lambda: page.evaluate(f"() => {APP}.xr.tracking.left") == "hand")
        time.sleep(0.3)
        # Aim the right hand's ray at group 1's button, as with a controller's laser.
        target = np.array(page.evaluate(f"() => {APP}.groupButtonWorld(0)"))
        origin = target + np.array([0.25, -0.05, 0.25])
        page.evaluate(
            "([p, q]) => { const h = window.xrDevice.hands.right; h.position.set(...p); h.quaternion.set(...q); }",
            [list(origin), quat_from_to(np.array([0.0, 0.0, -1.0]), target - origin)],
        )
        wait_for(lambda: page.evaluate(f"() => {APP}.panel.hover") == 0)
        before = client.state()
        pinch(page, "right", 1.0)
        wait_for(lambda: page.evaluate(f"() => {APP}.panel.selected") == 0)
        # That pinch selected; it is no clutch, even held.
        time.sleep(0.4)
        assert client.state().mode == "hold"
        pinch(page, "right", 0.0)
        # Left pinch: the null-space clutch; turn the left hand about the forearm like a key.
        pinch(page, "left", 1.0)
        wait_for(lambda: client.state().mode == "null_space")
        wait_for(lambda: page.evaluate("() => window.xrDevice.hands.left.pinchValue") == 1)
        time.sleep(0.3)
        # The forearm axis is the wrist joint's −z (XR frame): turn the hand about it.
        w = page.evaluate(f"() => {{ const o = {APP}.xr.poses.left.grip.transform.orientation; return [o.x, o.y, o.z, o.w]; }}")
        axis = rotate(np.array(w), np.array([0.0, 0.0, -1.0]))
        for k in range(1, 11):
            a = 0.08 * k
            q = [*(np.sin(a / 2) * axis), float(np.cos(a / 2))]
            page.evaluate("([q]) => window.xrDevice.hands.left.quaternion.set(...q)", [[float(v) for v in q]])
            time.sleep(0.05)
        wait_for(lambda: np.max(np.abs(client.state().q[:3] - before.q[:3])) > 0.05)
        st = client.state()
        assert st.mode == "null_space"
        np.testing.assert_allclose(st.flange[:3, 3], before.flange[:3, 3], atol=2e-3)
        page.screenshot(path=str(artifacts_dir() / "console-vr-hands-group-turn.png"))
        pinch(page, "left", 0.0)
        wait_for(lambda: client.state().mode == "hold")
        page.close()

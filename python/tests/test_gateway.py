"""The console gateway's WebSocket rules: tokens off localhost, one controller at a time,
malformed/oversized/out-of-order frames refused without reaching the server, a dropped
controller releases control and the arm holds."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers import ConsoleServer
from websockets.exceptions import InvalidStatus
from websockets.sync.client import ClientConnection, connect

import selfmotion

HAND = {"position": [0.3, -0.2, 1.0], "orientation": [0, 0, 0, 1], "trigger": 1.0}
# The same hand released: a client sends it first, the clutch engages on a press edge.
RELEASED = {**HAND, "trigger": 0.0}


def frames(ws: ClientConnection, kind: str, timeout: float = 5.0) -> dict[str, Any]:
    """The next frame of `kind` (skipping state frames and others)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = json.loads(ws.recv(timeout=max(0.01, deadline - time.monotonic())))
        if msg["type"] == kind:
            return msg
    raise AssertionError(f"no {kind} frame")


def error_code(ws: ClientConnection) -> str:
    return str(frames(ws, "error")["code"])


def controller(url: str) -> ClientConnection:
    ws = connect(url, open_timeout=5)
    assert frames(ws, "welcome")["robot"]["joints"][0] == "A1"
    ws.send(json.dumps({"type": "hello", "role": "control"}))
    assert frames(ws, "control")["role"] == "control"
    return ws


def test_off_localhost_needs_the_token(tmp_path: Path) -> None:
    with ConsoleServer(tmp_path, bind="0.0.0.0") as srv:
        assert srv.token and len(srv.token) == 32, srv.url
        for bad in ("", "?token=wrong", f"?token={srv.token[:-1]}x"):
            with pytest.raises(InvalidStatus) as e:
                connect(srv.ws + bad, open_timeout=5)
            assert e.value.response.status_code == 401
        with connect(f"{srv.ws}?token={srv.token}", open_timeout=5) as ws:
            assert frames(ws, "welcome")["type"] == "welcome"


def test_localhost_needs_no_token_and_serves_the_page(tmp_path: Path) -> None:
    import urllib.error
    import urllib.request

    with ConsoleServer(tmp_path) as srv:
        assert srv.token is None
        page = urllib.request.urlopen(srv.http + "/").read().decode()
        assert "selfmotion console" in page
        urdf = urllib.request.urlopen(srv.http + "/robot.urdf").read().decode()
        assert "<robot" in urdf and "A1" in urdf
        for path in ("/../Cargo.toml", "/%2e%2e/Cargo.toml", "/nope.js"):
            with pytest.raises(urllib.error.HTTPError) as e:
                urllib.request.urlopen(srv.http + path)
            assert e.value.code == 404


def test_a_second_controller_is_refused_and_watches(tmp_path: Path) -> None:
    with ConsoleServer(tmp_path) as srv:
        first = controller(srv.ws)
        with connect(srv.ws, open_timeout=5) as second:
            frames(second, "welcome")
            second.send(json.dumps({"type": "hello", "role": "control"}))
            assert error_code(second) == "control_taken"
            second.send(json.dumps({"type": "input", "seq": 1, "right": HAND, "left": None, "group": None}))
            assert error_code(second) == "not_controller"
            assert frames(second, "state")["ack"] is None  # watchers still get the state
            # The first lets go: the second may take over.
            first.send(json.dumps({"type": "release"}))
            assert frames(first, "control")["role"] == "watch"
            second.send(json.dumps({"type": "hello", "role": "control"}))
            assert frames(second, "control")["role"] == "control"
        first.close()


def test_malformed_frames_are_refused_and_never_reach_the_server(tmp_path: Path) -> None:
    with ConsoleServer(tmp_path) as srv:
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        ws = controller(srv.ws)
        bad: list[tuple[Any, str]] = [
            ("not json", "malformed"),
            (json.dumps({"seq": 1}), "malformed"),
            (json.dumps({"type": "teleport"}), "malformed"),
            (json.dumps({"type": "input", "seq": 1, "right": {**HAND, "position": [0, 1]}}), "malformed"),
            (json.dumps({"type": "input", "seq": 1, "right": {**HAND, "trigger": 3}}), "malformed"),
            (json.dumps({"type": "input", "seq": 1, "right": {**HAND, "orientation": "up"}}), "malformed"),
            (json.dumps({"type": "input", "seq": 1, "right": HAND, "group": 9}), "malformed"),
            (json.dumps({"type": "input", "seq": -4, "right": HAND}), "malformed"),
            ('{"type":"input","seq":1,"right":{"position":[NaN,0,1],"orientation":[0,0,0,1]}}', "malformed"),
            (json.dumps({"type": "input", "seq": 1, "right": HAND, "pad": "x" * 5000}), "oversized"),
            (b"\x00\x01binary", "binary"),
        ]
        for frame, code in bad:
            ws.send(frame)
            assert error_code(ws) == code, frame
        st = client.state()
        assert st.input_seq == 0 and st.mode == "hold", "nothing reached the server"
        # A valid input gets through; then one that goes backwards is refused.
        ws.send(json.dumps({"type": "input", "seq": 5, "right": HAND, "left": None, "group": None}))
        deadline = time.monotonic() + 5
        while client.state().input_seq == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert client.state().input_seq > 0
        p0 = client.state().flange[:3, 3].copy()
        # Out-of-order inputs 20 cm higher: had they reached the server, the flange would follow.
        higher = {**HAND, "position": [0.3, -0.2, 1.2]}
        ws.send(json.dumps({"type": "input", "seq": 5, "right": higher}))
        assert error_code(ws) == "out_of_order"
        ws.send(json.dumps({"type": "input", "seq": 4, "right": higher}))
        assert error_code(ws) == "out_of_order"
        time.sleep(0.5)
        np.testing.assert_allclose(client.state().flange[:3, 3], p0, atol=1e-4)
        # The connection survived all of it.
        ws.send(json.dumps({"type": "ping", "t": 1.5}))
        assert frames(ws, "pong")["t"] == 1.5
        ws.close()


def test_a_dropped_controller_releases_control_and_the_arm_holds(tmp_path: Path) -> None:
    with ConsoleServer(tmp_path) as srv:
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        ws = controller(srv.ws)
        seq = 0
        p0 = None
        for k in range(60):  # clutch and move 3 cm in z at ≈ 100 Hz
            seq += 1
            hand = {**(HAND if k > 0 else RELEASED), "position": [0.3, -0.2, 1.0 + 0.0005 * k]}
            ws.send(json.dumps({"type": "input", "seq": seq, "right": hand, "left": None, "group": None}))
            if p0 is None and client.state().mode == "end_effector":
                p0 = client.state().flange[:3, 3].copy()
            time.sleep(0.01)
        # Frames queued before the first acknowledgement have no `ack`; a later one must.
        deadline = time.monotonic() + 5
        acked = frames(ws, "state")
        while acked["ack"] is None and time.monotonic() < deadline:
            acked = frames(ws, "state")
        assert acked["ack"] is not None and acked["controlled"]
        assert 1 <= acked["ack"] <= seq
        assert client.state().mode == "end_effector"
        ws.close()  # the operator's page goes away
        deadline = time.monotonic() + 2
        while client.state().mode != "hold" and time.monotonic() < deadline:
            time.sleep(0.01)
        held = client.state()
        assert held.mode == "hold"
        time.sleep(0.3)
        np.testing.assert_allclose(client.state().q_cmd, held.q_cmd, atol=1e-9)
        with connect(srv.ws, open_timeout=5) as other:
            frames(other, "welcome")
            other.send(json.dumps({"type": "hello", "role": "control"}))
            assert frames(other, "control")["role"] == "control"


def test_a_silent_controller_is_bridged_briefly_then_the_arm_holds(tmp_path: Path) -> None:
    """The relay repeats a silent page's newest input for a moment (new sequence numbers, so the
    server's input timeout does not run out), then stops, and the server holds one input timeout
    later. Judged on the server's own clock and sequence numbers, not on this process's timing."""
    with ConsoleServer(tmp_path) as srv:
        client = selfmotion.Client(timeout=10.0, config=srv.config)
        ws = controller(srv.ws)
        for seq in range(1, 21):
            hand = HAND if seq > 1 else RELEASED
            ws.send(json.dumps({"type": "input", "seq": seq, "right": hand, "left": None, "group": None}))
            time.sleep(0.01)
        seen = []  # (server time, accepted input sequence, mode, status)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            st = client.state()
            seen.append((st.t, st.input_seq, st.mode, st.status))
            if st.mode == "hold":
                break
            time.sleep(0.002)
        t_hold, _, mode, status = seen[-1]
        assert mode == "hold" and status == "input_timeout", seen[-5:]
        assert any(m == "end_effector" for _, _, m, _ in seen), "the arm was moving"
        # Bridged: the relay went on feeding the newest input after the page went quiet.
        relayed = max(q for _, q, _, _ in seen)
        assert relayed > 20, f"no input relayed after the page's last one ({relayed})"
        # Briefly: it stopped, and the server held one input timeout (0.1 s) after the last one —
        # on the server's clock; the bound leaves room for this process polling slowly on a
        # loaded machine (a poll may see the hold late, never early).
        first_seen_last = min(t for t, q, _, _ in seen if q == relayed)
        assert t_hold - first_seen_last < 1.0, (t_hold, first_seen_last)
        ws.close()


def test_a_controller_silent_longer_than_the_input_timeout_loses_control_to_another_page(
    tmp_path: Path,
) -> None:
    with ConsoleServer(tmp_path) as srv:
        first = controller(srv.ws)
        for seq in range(1, 11):
            first.send(json.dumps({"type": "input", "seq": seq, "right": HAND, "left": None, "group": None}))
            time.sleep(0.01)
        with connect(srv.ws, open_timeout=5) as second:
            frames(second, "welcome")
            # While the first page is active, control stays with it.
            second.send(json.dumps({"type": "hello", "role": "control"}))
            assert error_code(second) == "control_taken"
            time.sleep(0.3)  # the first page goes quiet (longer than the 100 ms input timeout)
            second.send(json.dumps({"type": "hello", "role": "control"}))
            assert frames(second, "control")["role"] == "control"
            first.send(json.dumps({"type": "input", "seq": 11, "right": HAND, "left": None, "group": None}))
            assert error_code(first) == "not_controller"
        first.close()


def test_tls_serves_https_and_wss_with_a_kept_certificate_and_the_token_on_every_resource(
    tmp_path: Path,
) -> None:
    import http.client
    import ssl
    import urllib.error
    import urllib.request

    home = tmp_path / "config-home"
    with ConsoleServer(tmp_path, bind="0.0.0.0", tls=True, config_home=home) as srv:
        assert srv.cert_generated and srv.cert_path == home / "selfmotion" / "console-cert.pem"
        assert srv.url.startswith("https://") and srv.token
        assert len(srv.fingerprint.split(":")) == 32 and srv.spki_pin
        ctx = srv.ssl_context()
        assert ctx is not None
        # The certificate verifies as it is (hostname 127.0.0.1 included), and every resource
        # is refused without the token.
        for path in ("/", "/main.js", "/main.js.map", "/style.css", "/robot.urdf"):
            with pytest.raises(urllib.error.HTTPError) as e:
                urllib.request.urlopen(srv.http + path, context=ctx)
            assert e.value.code == 401, path
        with urllib.request.urlopen(f"{srv.http}/?token={srv.token}", context=ctx) as r:
            assert "selfmotion console" in r.read().decode()
            cookie = r.headers["Set-Cookie"]
        assert cookie.startswith(f"selfmotion_token={srv.token};") and "Secure" in cookie and "HttpOnly" in cookie
        request = urllib.request.Request(srv.http + "/robot.urdf", headers={"Cookie": cookie.split(";")[0]})
        with urllib.request.urlopen(request, context=ctx) as r:
            assert "<robot" in r.read().decode()
        with pytest.raises(InvalidStatus) as ws_refused:
            connect(srv.ws, open_timeout=5, ssl=ctx)
        assert ws_refused.value.response.status_code == 401
        with connect(f"{srv.ws}?token={srv.token}", open_timeout=5, ssl=ctx) as ws:
            assert frames(ws, "welcome")["type"] == "welcome"
            assert frames(ws, "state")["type"] == "state"
        # Plain HTTP on the TLS port is not served (a TLS alert is no HTTP answer).
        with pytest.raises((urllib.error.URLError, OSError, http.client.HTTPException)):
            urllib.request.urlopen(f"http://127.0.0.1:{srv.port}/?token={srv.token}", timeout=3).read()
        # A client that does not trust the certificate refuses it.
        with pytest.raises(urllib.error.URLError) as untrusted:
            urllib.request.urlopen(f"{srv.http}/?token={srv.token}", context=ssl.create_default_context())
        assert isinstance(untrusted.value.reason, ssl.SSLCertVerificationError)
        fingerprint = srv.fingerprint
    # The next start keeps the certificate: a headset accepts it once.
    with ConsoleServer(tmp_path, bind="0.0.0.0", tls=True, config_home=home) as again:
        assert not again.cert_generated and again.fingerprint == fingerprint


def test_a_message_over_the_64_kib_websocket_limit_is_answered_then_the_connection_closes(tmp_path: Path) -> None:
    from websockets.exceptions import ConnectionClosed

    with ConsoleServer(tmp_path) as srv:
        with connect(srv.ws, open_timeout=5, max_size=None) as ws:
            frames(ws, "welcome")
            ws.send("x" * (64 * 1024 + 1))
            # An `oversized` error message, then a close with 1009 (message too big) that says the
            # same (a close frame may overtake the message: the reason carries it too).
            errors = []
            with pytest.raises(ConnectionClosed) as closed:
                for _ in range(1000):
                    msg = json.loads(ws.recv(timeout=5))
                    if msg["type"] == "error":
                        errors.append(msg)
            assert all(e["code"] == "oversized" and "64 KiB" in e["message"] for e in errors), errors
            assert closed.value.rcvd is not None, "closed without a close frame"
            assert closed.value.rcvd.code == 1009, closed.value.rcvd
            assert closed.value.rcvd.reason.startswith("oversized") and "64 KiB" in closed.value.rcvd.reason

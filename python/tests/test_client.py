"""selfmotion.Client against a running `selfmotion serve`."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

import selfmotion
from selfmotion import errors

from helpers import server_config


def test_no_server_is_a_timeout_error(tmp_path: Path) -> None:
    cfg = tmp_path / "nobody.toml"
    cfg.write_text(server_config(f"nobody-{tmp_path.name}"))
    t0 = time.monotonic()
    with pytest.raises(TimeoutError) as e:
        selfmotion.Client(timeout=0.3, config=cfg)
    assert isinstance(e.value, errors.ServerTimeoutError)
    assert 0.25 < time.monotonic() - t0 < 5.0


def test_bad_timeout_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="`timeout`"):
        selfmotion.Client(timeout=0.0)


def test_send_state_feedback_round_trip(server: Path) -> None:
    client = selfmotion.Client(timeout=10.0, config=server)
    first = client.state()
    assert first.mode == "hold" and first.q.shape == (7,)
    p0 = None
    # The clutch engages on a press edge: the hand comes in released, then presses.
    client.send(right=selfmotion.Hand(position=(0.3, -0.2, 1.0), trigger=0.0))
    time.sleep(0.05)
    # Clutch and move the hand 5 cm up at the server's pace.
    for k in range(400):
        z = 1.0 + 0.05 * min(1.0, k / 300)
        seq = client.send(right=selfmotion.Hand(position=(0.3, -0.2, z), trigger=1.0))
        st = client.state()
        if p0 is None and st.mode == "end_effector":
            p0 = st.flange[:3, 3].copy()
        time.sleep(0.002)
    assert p0 is not None, "the server never took the input"
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        client.send(right=selfmotion.Hand(position=(0.3, -0.2, 1.05), trigger=1.0))
        st = client.state()
        if st.input_seq >= seq and np.linalg.norm(st.flange[:3, 3] - p0 - [0, 0, 0.05]) < 5e-3:
            break
        time.sleep(0.005)
    assert st.mode == "end_effector" and st.status == "ok"
    np.testing.assert_allclose(st.flange[:3, 3] - p0, [0, 0, 0.05], atol=5e-3)
    fb = client.feedback()
    assert len(fb.colors) == 7 and set(fb.colors) <= {"green", "red", "magenta"}
    client.close()
    with pytest.raises(errors.IpcError):
        client.state()
    with selfmotion.Client(timeout=10.0, config=server) as again:
        assert again.state().q.shape == (7,)


def test_server_gone_is_a_timeout(tmp_path: Path) -> None:
    import subprocess

    from helpers import selfmotion_binary

    cfg = tmp_path / "short.toml"
    cfg.write_text(server_config(f"short-{tmp_path.name}"))
    proc = subprocess.Popen([str(selfmotion_binary()), "serve", "--config", str(cfg), "--duration", "1.5"],
                            stdout=subprocess.DEVNULL)
    try:
        client = selfmotion.Client(timeout=5.0, config=cfg)
        client.state()
        proc.wait(timeout=10)
        with pytest.raises(TimeoutError):
            for _ in range(5):
                client.state()
    finally:
        proc.kill()
        proc.wait()

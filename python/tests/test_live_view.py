"""`selfmotion serve --foxglove`: a client of the Foxglove WebSocket protocol (written here from
the protocol's specification, on the `websockets` package) subscribes live and receives the
recording's channels — states, joint states, transforms, the URDF and the scene."""

from __future__ import annotations

import json
import os
import re
import struct
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

from helpers import selfmotion_binary, server_config
from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01


def _start(tmp_path: Path) -> tuple[subprocess.Popen[str], int, threading.Thread, list[str]]:
    config = tmp_path / "server.toml"
    config.write_text(server_config(f"pytest-live-{os.getpid()}-{tmp_path.name}"))
    proc = subprocess.Popen(
        [str(selfmotion_binary()), "serve", "--config", str(config), "--duration", "30", "--foxglove-bind", "127.0.0.1:0"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    assert proc.stdout is not None
    port: list[int] = []
    lines: list[str] = []

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)
            m = re.search(r"Foxglove live view on ws://[^:]+:(\d+)", line)
            if m and not port:
                port.append(int(m.group(1)))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    deadline = time.monotonic() + 20
    while not port and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert port, "".join(lines)
    return proc, port[0], reader, lines


def test_a_foxglove_client_subscribes_live_and_receives_states(tmp_path: Path) -> None:
    proc, port, reader, lines = _start(tmp_path)
    try:
        with connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], open_timeout=10) as ws:  # type: ignore[list-item]
            assert ws.subprotocol == SUBPROTOCOL
            channels: dict[str, dict[str, Any]] = {}
            info: dict[str, Any] = {}
            deadline = time.monotonic() + 10
            while len(channels) < 9 and time.monotonic() < deadline:
                msg = json.loads(ws.recv(timeout=5))
                if msg["op"] == "serverInfo":
                    info = msg
                elif msg["op"] == "advertise":
                    channels.update({c["topic"]: c for c in msg["channels"]})
            assert info["name"].startswith("selfmotion ")
            wanted = ["/state", "/joint_states", "/tf", "/robot_description", "/scene"]
            assert set(wanted) <= set(channels)
            assert channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
            assert channels["/state"]["encoding"] == "json"
            assert "required" in json.loads(channels["/state"]["schema"])
            by_sub = {i: topic for i, topic in enumerate(wanted)}
            ws.send(json.dumps({
                "op": "subscribe",
                "subscriptions": [{"id": i, "channelId": channels[t]["id"]} for i, t in by_sub.items()],
            }))
            got: dict[str, list[tuple[int, Any]]] = {t: [] for t in wanted}
            deadline = time.monotonic() + 15
            while time.monotonic() < deadline and (
                len(got["/state"]) < 200 or not got["/robot_description"] or not got["/scene"] or not got["/tf"]
            ):
                data = ws.recv(timeout=5)
                if isinstance(data, str):
                    continue
                assert data[0] == MESSAGE_DATA
                sub, log_time = struct.unpack_from("<IQ", data, 1)
                got[by_sub[sub]].append((log_time, json.loads(data[13:])))
    finally:
        proc.terminate()
        proc.wait(timeout=20)
        reader.join(timeout=10)
    out = "".join(lines)
    assert proc.returncode == 0, out
    states = got["/state"]
    assert len(states) >= 200
    cycles = [s["cycle"] for _, s in states]
    assert cycles == sorted(cycles) and len(set(cycles)) == len(cycles)
    # Log times on the wall clock: the start plus each state's session time.
    assert abs(states[-1][0] / 1e9 - time.time()) < 60
    for (a, sa), (b, sb) in zip(states, states[1:]):
        assert abs((b - a) - (sb["t"] - sa["t"]) * 1e9) <= 2
    assert states[0][1]["mode_name"] == "hold"
    assert "<robot" in got["/robot_description"][0][1]["data"]
    assert got["/joint_states"][0][1]["name"][0] == "A1"
    assert len(got["/tf"][0][1]["transforms"]) >= 7
    assert "live view:" in out

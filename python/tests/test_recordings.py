"""Recordings as other tools read them: the reference `mcap` reader (the Python `mcap` package)
on a file whose server was killed, the URDF on `/robot_description`, log times on the epoch."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from helpers import selfmotion_binary, server_config
from mcap.reader import make_reader

import selfmotion
from selfmotion import _native


def _serve_and_kill(tmp_path: Path, seconds: float) -> tuple[Path, int]:
    """Runs `serve --record` for about `seconds`, SIGKILLs it; the file and the kill time (ns)."""
    config = tmp_path / "server.toml"
    config.write_text(server_config(f"pytest-rec-{os.getpid()}-{tmp_path.name}"))
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen(
        [str(selfmotion_binary()), "serve", "--config", str(config), "--record", str(path), "--duration", "60"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 20.0
        while not (path.exists() and path.stat().st_size > 0) and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(seconds)
    finally:
        killed_at = time.time_ns()
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    return path, killed_at


def test_the_reference_reader_reads_a_recording_whose_server_was_killed(tmp_path: Path) -> None:
    path, killed_at = _serve_and_kill(tmp_path, 1.5)
    topics: dict[str, int] = {}
    last = 0
    with path.open("rb") as f:
        reader = make_reader(f)
        for _schema, channel, message in reader.iter_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
            last = max(last, message.log_time)
    assert topics.get("/robot_description") == 1
    assert topics.get("/state", 0) > 500, topics
    # Log times are wall-clock times: the newest readable message is from shortly before the kill.
    assert 0 < killed_at - last < 60 * 10**9
    ours = selfmotion.read_log(path, channels=["/state"])
    assert ours.truncated and len(ours["/state"]) == topics["/state"]


def test_robot_description_carries_the_urdf_and_times_are_on_the_epoch(tmp_path: Path) -> None:
    path = tmp_path / "s.mcap"
    before = time.time_ns()
    with selfmotion.Session(record=path) as s:
        s.step(periods=200)
    with path.open("rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        assert header.library.startswith("selfmotion ")
        found = [
            (schema, json.loads(message.data))
            for schema, channel, message in reader.iter_messages(topics=["/robot_description"])
        ]
    assert len(found) == 1
    schema, payload = found[0]
    assert schema is not None and schema.name == "std_msgs/msg/String"
    assert payload["data"] == _native.IIWA7_URDF
    log = selfmotion.read_log(path)
    assert log.start_time_unix_ns >= before
    assert log["/state"]["t"].iloc[0] == pytest.approx(0.001, abs=1e-9)
    assert log["/state"]["log_time"].iloc[0] == log.start_time_unix_ns + 1_000_000

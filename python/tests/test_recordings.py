"""Recordings as other tools read them: the reference `mcap` reader (the Python `mcap` package)
on a file whose server was killed, the URDF on `/robot_description`, log times on the epoch."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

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


# --- schemas: every message validates against its channel's schema -------------------------------

FOXGLOVE_SCHEMAS = Path(__file__).resolve().parents[2] / "crates" / "server" / "schemas" / "foxglove"
FOXGLOVE_CHANNELS = {"/tf": "FrameTransforms", "/scene": "SceneUpdate", "/log": "Log"}


def _validate_every_message(path: Path) -> dict[str, int]:
    """Validates every message of `path` against the schema its file carries, and the Foxglove
    channels' against Foxglove's published schemas (the vendored JSON); counts per topic.

    Each schema is checked against the Draft 7 meta-schema by `jsonschema`; the messages (some
    10⁵ per demo file) by `jsonschema-rs`, another independent Draft 7 implementation, 14 times
    faster here (a demo file: 1.9 s instead of 26 s)."""
    import jsonschema_rs
    from jsonschema import Draft7Validator

    validators: dict[int, Any] = {}
    counts: dict[str, int] = {}
    with path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            assert schema is not None and schema.encoding == "jsonschema", channel.topic
            if schema.id not in validators:
                embedded = json.loads(schema.data)
                Draft7Validator.check_schema(embedded)
                if channel.topic in FOXGLOVE_CHANNELS:
                    published = json.loads((FOXGLOVE_SCHEMAS / f"{FOXGLOVE_CHANNELS[channel.topic]}.json").read_text())
                    assert embedded == published, f"{channel.topic}: not Foxglove's published schema"
                    assert schema.name == published["title"]
                validators[schema.id] = jsonschema_rs.Draft7Validator(embedded)
            errors = list(validators[schema.id].iter_errors(json.loads(message.data)))
            assert not errors, f"{channel.topic}: {errors[0].message} at {list(errors[0].instance_path)}"
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def test_every_message_of_a_session_recording_validates_against_its_schema(tmp_path: Path) -> None:
    path = tmp_path / "s.mcap"
    with selfmotion.Session(record=path) as s:
        s.step(periods=100)
    counts = _validate_every_message(path)
    for topic in ("/state", "/feedback", "/tf", "/joint_states", "/joint_commands", "/robot_description", "/scene"):
        assert counts.get(topic, 0) > 0, (topic, counts)


def test_every_message_of_a_serve_recording_validates_against_its_schema(tmp_path: Path) -> None:
    path, _ = _serve_and_kill(tmp_path, 1.0)
    counts = _validate_every_message(path)
    assert counts.get("/state", 0) > 300, counts


def test_every_message_of_the_demo_recordings_validates_and_each_condition_has_its_file(tmp_path: Path) -> None:
    out = tmp_path / "demo.mcap"
    result = subprocess.run(
        [str(selfmotion_binary()), "demo", "--backend", "kinematic", "--json", "--record", str(out)],
        capture_output=True, text=True, check=True,
    )
    summary = json.loads(result.stdout)
    files = sorted(tmp_path.glob("demo-*.mcap"))
    assert [f.name for f in files] == [
        f"demo-{i}-{c['condition']}.mcap" for i, c in enumerate(summary["conditions"], start=1)
    ]
    for f, condition in zip(files, summary["conditions"]):
        counts = _validate_every_message(f)
        assert counts["/log"] == 1 and counts["/scene"] == 1
        log = selfmotion.read_log(f)
        assert log.metadata["selfmotion.session"]["condition"] == condition["condition"]
        # One condition per file: no joint jumps inside it (the arm starts where the file does).
        q = log["/state"][[f"q[{j}]" for j in range(7)]].to_numpy()
        assert abs(q[1:] - q[:-1]).max() < 0.01
        # Its scenario is drawn: the path entity with the start and finish spheres.
        with f.open("rb") as fh:
            scene = next(json.loads(m.data) for _s, _c, m in make_reader(fh).iter_messages(topics=["/scene"]))
        path_entity = next(e for e in scene["entities"] if e["id"] == "path")
        assert len(path_entity["spheres"]) == 2 and len(path_entity["lines"][0]["points"]) == 2


def test_an_empty_object_is_not_a_robot_state() -> None:
    from jsonschema import Draft7Validator

    schemas = _native.recording_schemas()
    state = json.loads(schemas["/state"][1])
    assert not Draft7Validator(state).is_valid({})
    assert "q" in state["required"] and "mode_name" in state["required"]
    assert "rad" in state["properties"]["q"]["description"]
    assert "end_effector" in state["properties"]["mode_name"]["enum"]
    joint_state = json.loads(schemas["/joint_states"][1])
    assert set(joint_state["required"]) == {"header", "name", "position", "velocity", "effort"}


def test_the_vendored_foxglove_schemas_are_the_published_ones() -> None:
    """The copies in crates/server/schemas/foxglove equal @foxglove/schemas' (web/node_modules)."""
    package = Path(__file__).resolve().parents[2] / "web" / "node_modules" / "@foxglove" / "schemas"
    if not package.exists():
        pytest.skip("web/node_modules not installed (./scripts/build-web)")
    script = (
        "const s = require(process.argv[1] + '/jsonschema.js');"
        "console.log(JSON.stringify({FrameTransforms: s.FrameTransforms, SceneUpdate: s.SceneUpdate, Log: s.Log}));"
    )
    published = json.loads(subprocess.run(["node", "-e", script, str(package)], capture_output=True, text=True, check=True).stdout)
    for name, schema in published.items():
        assert json.loads((FOXGLOVE_SCHEMAS / f"{name}.json").read_text()) == schema, name

"""Recording a session and reading it back with selfmotion.read_log."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import selfmotion
from selfmotion import errors
from selfmotion.logs import vector_column


def test_recording_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "trial.mcap"
    meta = {"participant": "3", "condition": "2", "trial": "1"}
    with selfmotion.Session(record=path, metadata=meta) as s:
        for k in range(500):
            st = s.step(right=selfmotion.Hand(position=(0.3, -0.2, 1.0 + 1e-4 * k), trigger=1.0))
    log = selfmotion.read_log(path)
    assert set(log) == {"/input", "/state", "/feedback", "/tf", "/robot_description", "/joint_states", "/joint_commands"}
    state = log["/state"]
    assert len(state) == 500 and len(log["/input"]) == 500
    np.testing.assert_allclose(state["t"].to_numpy()[[0, -1]], [0.001, 0.5], atol=1e-9)
    np.testing.assert_allclose(vector_column(state, "q", 7)[-1], st.q)
    np.testing.assert_allclose(log["/input"]["right.position[2]"].to_numpy()[-1], 1.0499)
    assert log.session() == meta and not log.truncated
    assert "robot_description" in log.metadata["robot_description"]


def test_record_every_decimates_consistently(tmp_path: Path) -> None:
    path = tmp_path / "every10.mcap"
    s = selfmotion.Session(record=path, record_every=10)
    s.step(right=selfmotion.Hand(position=(0.3, -0.2, 1.0), trigger=1.0), periods=1000)
    s.finish()
    log = selfmotion.read_log(path, channels=["/state", "/input"])
    assert set(log) == {"/state", "/input"}
    assert len(log["/state"]) == 100 == len(log["/input"])
    np.testing.assert_allclose(np.diff(log["/state"]["t"].to_numpy()), 0.01, atol=1e-9)


def test_reading_a_missing_or_foreign_file_raises(tmp_path: Path) -> None:
    with pytest.raises(errors.LogFileError) as e:
        selfmotion.read_log(tmp_path / "nope.mcap")
    assert isinstance(e.value, OSError)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(errors.LogError):
        selfmotion.read_log(junk)


def test_a_file_cut_short_reads_up_to_its_last_chunk(tmp_path: Path) -> None:
    path = tmp_path / "long.mcap"
    s = selfmotion.Session(record=path)
    s.step(right=selfmotion.Hand(position=(0.3, -0.2, 1.0), trigger=1.0), periods=20000)
    s.finish()
    whole = selfmotion.read_log(path, channels=["/state"])
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    part = selfmotion.read_log(cut, channels=["/state"])
    assert part.truncated and not whole.truncated
    assert 0 < len(part["/state"]) < len(whole["/state"])

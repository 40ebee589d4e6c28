"""Recording a session and reading it back with selfmotion.read_log."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import selfmotion
from selfmotion import errors
from selfmotion.logs import vector_column


def test_recording_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "trial.mcap"
    meta = {"participant": "3", "condition": "2", "trial": "1"}
    with selfmotion.Session(record=path, metadata=meta) as s:
        for k in range(500):
            # The hand comes in released (k = 0): the clutch engages on a press edge.
            trigger = 1.0 if k > 0 else 0.0
            st = s.step(right=selfmotion.Hand(position=(0.3, -0.2, 1.0 + 1e-4 * k), trigger=trigger))
    log = selfmotion.read_log(path)
    assert set(log) == {
        "/input", "/state", "/feedback", "/tf", "/robot_description", "/joint_states", "/joint_commands", "/scene", "/log",
    }
    assert len(log["/scene"]) == 1 and len(log["/log"]) == 0  # the floor drawn; no note in a session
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
    s.step()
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
    s.step()
    s.step(right=selfmotion.Hand(position=(0.3, -0.2, 1.0), trigger=1.0), periods=20000)
    s.finish()
    whole = selfmotion.read_log(path, channels=["/state"])
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    part = selfmotion.read_log(cut, channels=["/state"])
    assert part.truncated and not whole.truncated
    assert 0 < len(part["/state"]) < len(whole["/state"])


def test_columns_are_typed_as_their_schema_says_on_a_utc_time_index(tmp_path: Path) -> None:
    path = tmp_path / "typed.mcap"
    with selfmotion.Session(record=path) as s:
        s.step()
        st = s.step(right=selfmotion.Hand(position=(0.3, -0.2, 1.0), trigger=1.0), periods=50)
    log = selfmotion.read_log(path)
    state = log["/state"]
    assert isinstance(state.index, pd.DatetimeIndex) and state.index.name == "time"
    assert str(state.index.tz) == "UTC"
    assert int(state.index[0].value) == int(state["log_time"].iloc[0])
    for col in ("cycle", "mode", "status", "status_joint", "dof", "status_pair[0]"):
        assert state[col].dtype == np.int64, col
    for col in ("has_target", "collision", "has_owner"):
        assert state[col].dtype == bool, col
    assert state["q[0]"].dtype == np.float64 and state["t"].dtype == np.float64
    assert isinstance(state["mode_name"].dtype, pd.CategoricalDtype)
    assert state["mode_name"].iloc[-1] == st.mode
    assert state["status_name"].iloc[-1] == st.status
    assert log["/input"]["right.tracked"].dtype == np.int64
    assert log["/feedback"]["singular"].dtype == bool
    assert isinstance(log["/tf"]["transforms[0].child_frame_id"].dtype, pd.CategoricalDtype)


def test_per_joint_frames_are_named_by_urdf_joint(tmp_path: Path) -> None:
    path = tmp_path / "joints.mcap"
    with selfmotion.Session(record=path) as s:
        s.step()
        for k in range(100):
            s.step(right=selfmotion.Hand(position=(0.3, -0.2, 1.0 + 1e-4 * k), trigger=1.0))
    log = selfmotion.read_log(path)
    measured = log.joints()
    assert list(measured.columns) == selfmotion.Kinematics.iiwa7().joint_names
    np.testing.assert_array_equal(measured.to_numpy(), vector_column(log["/state"], "q", 7))
    np.testing.assert_array_equal(log.joints("velocity").to_numpy(), vector_column(log["/state"], "qd", 7))
    commanded = log.joints(channel="/joint_commands")
    np.testing.assert_array_equal(commanded.to_numpy(), vector_column(log["/state"], "q_cmd", 7))
    with pytest.raises(KeyError):
        log.joints("effort")  # the kinematic arm measures no torque: effort is empty


def test_a_channel_without_messages_is_an_empty_frame(tmp_path: Path) -> None:
    path = tmp_path / "empty.mcap"
    selfmotion.Session(record=path).finish()
    log = selfmotion.read_log(path)
    assert {"/state", "/input", "/feedback", "/tf", "/joint_states"} <= set(log)
    assert log["/state"].empty and list(log["/state"].columns[:2]) == ["log_time", "t"]
    assert len(log["/robot_description"]) == 1
    only = selfmotion.read_log(path, channels=["/feedback"])
    assert list(only) == ["/feedback"] and only["/feedback"].empty

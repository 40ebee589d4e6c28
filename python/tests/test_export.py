"""`python -m selfmotion.export lerobot`: the demo's recordings as a LeRobot v3 dataset, checked
against the documented v3 layout (meta/info.json, stats.json, tasks.parquet, episodes and data
parquet) and against the recordings themselves. With SELFMOTION_LEROBOT_PYTHON set to an
interpreter that has `lerobot` (0.6.1 needs Python ≥ 3.12 and torch, too heavy for CI), the
dataset is also loaded with `lerobot`'s own `LeRobotDataset`."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from helpers import selfmotion_binary

import selfmotion
from selfmotion.errors import ExportError, LogError
from selfmotion.export import export_lerobot

FPS = 30


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> Iterator[list[Path]]:
    out = tmp_path_factory.mktemp("demo") / "demo.mcap"
    subprocess.run([str(selfmotion_binary()), "demo", "--backend", "kinematic", "--record", str(out)],
                   check=True, capture_output=True)
    files = sorted(out.parent.glob("demo-*.mcap"))
    assert len(files) == 5
    yield files[:3]


@pytest.fixture(scope="module")
def dataset(recordings: list[Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("lerobot") / "dataset"
    result = subprocess.run(
        [sys.executable, "-m", "selfmotion.export", "lerobot", *map(str, recordings), "--fps", str(FPS), "--out", str(root)],
        capture_output=True, text=True, check=True,
    )
    assert "3 episodes" in result.stdout
    return root


def test_info_json_describes_every_feature_with_dtype_shape_and_names(dataset: Path) -> None:
    info = json.loads((dataset / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0"
    assert info["fps"] == FPS and info["total_episodes"] == 3 and info["robot_type"] == "iiwa7"
    joints = selfmotion.Kinematics.iiwa7().joint_names
    features = info["features"]
    assert features["observation.state"] == {
        "dtype": "float32", "shape": [14],
        "names": joints + ["flange.x", "flange.y", "flange.z", "flange.qx", "flange.qy", "flange.qz", "flange.qw"],
    }
    assert features["action"] == {"dtype": "float32", "shape": [7], "names": joints}
    assert features["observation.mode"]["names"] == ["hold", "end_effector", "null_space"]
    for key in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        assert key in features
    data = dataset / info["data_path"].format(chunk_index=0, file_index=0)
    table = pq.read_table(data)
    assert table.num_rows == info["total_frames"]
    assert set(table.column_names) == set(features)
    for name, feature in features.items():
        column = table.column(name)
        if feature["shape"] == [1]:
            assert str(column.type) in ("float", "int64", "bool"), name
        else:
            assert column.type.list_size == feature["shape"][0], name


def test_frames_are_the_recordings_states_sampled_at_the_frame_rate(dataset: Path, recordings: list[Path]) -> None:
    frame = pq.read_table(dataset / "data" / "chunk-000" / "file-000.parquet").to_pandas()
    assert (frame["index"].to_numpy() == np.arange(len(frame))).all()
    kin = selfmotion.Kinematics.iiwa7()
    for episode, path in enumerate(recordings):
        rows = frame[frame["episode_index"] == episode]
        n = len(rows)
        assert (rows["frame_index"].to_numpy() == np.arange(n)).all()
        np.testing.assert_allclose(rows["timestamp"].to_numpy(), np.arange(n) / FPS, atol=1e-6)
        states = selfmotion.read_log(path, channels=["/state"])["/state"]
        t = states["t"].to_numpy()
        assert n == int(np.floor((t[-1] - t[0]) * FPS + 1e-9)) + 1
        for k in (0, n // 2, n - 1):
            i = int(np.searchsorted(t, t[0] + k / FPS + 1e-9, side="right") - 1)
            q = states[[f"q[{j}]" for j in range(7)]].to_numpy()[i]
            obs = np.asarray(rows["observation.state"].iloc[k])
            np.testing.assert_allclose(obs[:7], q, atol=1e-6)
            np.testing.assert_allclose(obs[7:10], kin.fk(q)[:3, 3], atol=1e-6)
            assert abs(np.linalg.norm(obs[10:]) - 1) < 1e-5
            q_cmd = states[[f"q_cmd[{j}]" for j in range(7)]].to_numpy()[i]
            np.testing.assert_allclose(np.asarray(rows["action"].iloc[k]), q_cmd, atol=1e-6)
            mode = int(states["mode"].iloc[i])
            assert np.asarray(rows["observation.mode"].iloc[k]).tolist() == [float(m == mode) for m in range(3)]
            assert bool(rows["clutched"].iloc[k]) == (mode != 0)


def test_episodes_tasks_and_stats_follow_the_v3_layout(dataset: Path) -> None:
    episodes = pq.read_table(dataset / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pandas()
    frame = pq.read_table(dataset / "data" / "chunk-000" / "file-000.parquet").to_pandas()
    assert episodes["episode_index"].tolist() == [0, 1, 2]
    assert (episodes["dataset_from_index"].to_numpy()[1:] == episodes["dataset_to_index"].to_numpy()[:-1]).all()
    assert episodes["dataset_to_index"].iloc[-1] == len(frame)
    assert (episodes["length"] == episodes["dataset_to_index"] - episodes["dataset_from_index"]).all()
    tasks = pq.read_table(dataset / "meta" / "tasks.parquet").to_pandas()
    assert tasks["task_index"].tolist() == list(range(len(tasks)))
    assert "condition null_space_adjustment" in tasks.index[1]
    for _, e in episodes.iterrows():
        rows = frame[frame["episode_index"] == e["episode_index"]]
        assert (rows["task_index"] == tasks.loc[e["tasks"][0], "task_index"]).all()
        np.testing.assert_allclose(e["stats/action/max"], np.vstack(rows["action"]).max(axis=0), rtol=1e-6)
    stats = json.loads((dataset / "meta" / "stats.json").read_text())
    state = np.vstack(frame["observation.state"])
    np.testing.assert_allclose(stats["observation.state"]["mean"], state.mean(axis=0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(stats["observation.state"]["min"], state.min(axis=0), rtol=1e-6)
    assert stats["observation.state"]["count"] == [len(frame)]
    assert set(stats["action"]) >= {"min", "max", "mean", "std", "count", "q01", "q50", "q99"}


def test_bad_exports_are_refused_with_a_clear_error(dataset: Path, recordings: list[Path], tmp_path: Path) -> None:
    with pytest.raises(ExportError, match="not an empty directory"):
        export_lerobot(recordings[:1], dataset)
    with pytest.raises(ExportError, match="fps"):
        export_lerobot(recordings[:1], tmp_path / "a", fps=0)
    with pytest.raises(ExportError, match="no recordings"):
        export_lerobot([], tmp_path / "b")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not mcap")
    with pytest.raises(LogError):
        export_lerobot([junk], tmp_path / "c")
    result = subprocess.run([sys.executable, "-m", "selfmotion.export", "lerobot", str(junk), "--out", str(tmp_path / "d")],
                            capture_output=True, text=True)
    assert result.returncode == 1 and result.stderr.startswith("error:")


LEROBOT_PYTHON = os.environ.get("SELFMOTION_LEROBOT_PYTHON")


@pytest.mark.skipif(not LEROBOT_PYTHON, reason="set SELFMOTION_LEROBOT_PYTHON to an interpreter with lerobot")
def test_lerobot_loads_the_dataset(dataset: Path) -> None:
    script = (
        "import sys\n"
        "from lerobot.datasets.lerobot_dataset import LeRobotDataset\n"
        "ds = LeRobotDataset('local/selfmotion', root=sys.argv[1])\n"
        "f = ds[len(ds) - 1]\n"
        "print(len(ds), ds.num_episodes, ds.fps, int(f['episode_index']), tuple(f['observation.state'].shape), f['task'])\n"
    )
    assert LEROBOT_PYTHON is not None
    out = subprocess.run([LEROBOT_PYTHON, "-c", script, str(dataset)], capture_output=True, text=True, check=True).stdout.split()
    info = json.loads((dataset / "meta" / "info.json").read_text())
    assert int(out[0]) == info["total_frames"] and out[1:4] == ["3", "30", "2"] and out[4:6] == ["(14,)", "follow"]

"""Recordings to a LeRobot v3 dataset: one episode per recording (a trial, a demo condition).

The layout is LeRobot's v3.0 (``codebase_version: "v3.0"``)::

    OUT/meta/info.json                          features, dtypes, shapes, names, fps, counts
    OUT/meta/stats.json                         per feature: min, max, mean, std, count, q01…q99
    OUT/meta/tasks.parquet                      task text (index) → task_index
    OUT/meta/episodes/chunk-000/file-000.parquet per episode: length, tasks, data file, offsets, stats
    OUT/data/chunk-000/file-000.parquet         one row per frame, every episode

Frames are the recording's ``/state`` sampled at ``fps`` on its own clock: frame k of an episode
is the last state at or before ``t0 + k / fps`` (nothing is interpolated), ``timestamp`` is
``k / fps``. Each frame has

- ``observation.state``: the measured joint positions (rad) and the flange pose of those
  joints by forward kinematics of the recording's URDF (position m, quaternion ``[x, y, z, w]``);
- ``observation.velocity``: the measured joint velocities (rad/s);
- ``action``: the commanded joint positions (rad);
- ``observation.mode``: the control mode one-hot (hold, end-effector, null-space);
- ``clutched``: whether an operator held a clutch (end-effector or null-space mode);
- the LeRobot indices ``timestamp``, ``frame_index``, ``episode_index``, ``index``, ``task_index``.

A recording's task is its session metadata's ``task`` when it has one, else a sentence from its
``condition`` and ``scenario`` (the study's and the demo's recordings carry both), else
``"teleoperation"``; ``task=`` sets one for all.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from .._native import Kinematics
from ..errors import ExportError
from ..logs import Log, read_log

CODEBASE_VERSION = "v3.0"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
MODES = ("hold", "end_effector", "null_space")
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
FLANGE_NAMES = ("flange.x", "flange.y", "flange.z", "flange.qx", "flange.qy", "flange.qz", "flange.qw")


@dataclass
class Episode:
    """One recording, sampled."""

    source: str
    task: str
    frames: dict[str, npt.NDArray[Any]]

    @property
    def length(self) -> int:
        return int(len(self.frames["timestamp"]))


@dataclass
class LeRobotExport:
    """What :func:`export_lerobot` wrote."""

    root: Path
    episodes: int
    frames: int
    tasks: list[str]
    fps: int
    features: dict[str, dict[str, Any]] = field(default_factory=dict)


def _task(log: Log, task: str | None) -> str:
    if task is not None:
        return task
    session = log.metadata.get("selfmotion.session", {})
    if session.get("task"):
        return session["task"]
    condition, scenario = session.get("condition"), session.get("scenario")
    if condition or scenario:
        parts = [f"{key} {value}" for key, value in (("scenario", scenario), ("condition", condition)) if value]
        return "follow the path from the start sphere to the finish sphere (" + ", ".join(parts) + ")"
    return "teleoperation"


def _quaternion_xyzw(r: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """A rotation matrix's unit quaternion ``[x, y, z, w]`` with w ≥ 0 (Shepperd's method)."""
    m = r
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    out = np.asarray(q, dtype=np.float64)
    out /= np.linalg.norm(out)
    return out if out[3] >= 0 else -out


def _kinematics(log: Log, path: str) -> Kinematics:
    description = log.metadata.get("robot_description", {})
    urdf = description.get("robot_description")
    if not urdf:
        raise ExportError(f"{path}: the recording has no robot_description metadata")
    return Kinematics.from_urdf_string(
        urdf, base=description.get("base_link", "link_0"), tip=description.get("tip_link", "link_ee")
    )


def _episode(path: str, fps: int, task: str | None) -> tuple[Episode, list[str], str]:
    log = read_log(path, channels=["/state"])
    states = log["/state"]
    if len(states) == 0:
        raise ExportError(f"{path}: the recording has no /state messages")
    kin = _kinematics(log, path)
    dof = kin.dof
    joints = kin.joint_names
    t = states["t"].to_numpy(dtype=np.float64)
    q = states[[f"q[{j}]" for j in range(dof)]].to_numpy(dtype=np.float64)
    if not np.isfinite(q).all() or not np.isfinite(t).all():
        raise ExportError(f"{path}: /state has non-finite joint positions or times")
    qd = states[[f"qd[{j}]" for j in range(dof)]].to_numpy(dtype=np.float64)
    q_cmd = states[[f"q_cmd[{j}]" for j in range(dof)]].to_numpy(dtype=np.float64)
    mode = states["mode"].to_numpy(dtype=np.int64)
    # Frame k: the last state at or before t0 + k / fps.
    n = int(np.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    times = t[0] + np.arange(n) / fps
    rows = np.clip(np.searchsorted(t, times + 1e-9, side="right") - 1, 0, len(t) - 1)
    flange = np.empty((n, 7))
    for i, row in enumerate(rows):
        pose = kin.fk(q[row])
        flange[i, :3] = pose[:3, 3]
        flange[i, 3:] = _quaternion_xyzw(pose[:3, :3])
    one_hot = np.zeros((n, len(MODES)), dtype=np.float32)
    valid = (mode[rows] >= 0) & (mode[rows] < len(MODES))
    one_hot[np.nonzero(valid)[0], mode[rows][valid]] = 1.0
    frames: dict[str, npt.NDArray[Any]] = {
        "observation.state": np.hstack([q[rows], flange]).astype(np.float32),
        "observation.velocity": qd[rows].astype(np.float32),
        "action": q_cmd[rows].astype(np.float32),
        "observation.mode": one_hot,
        "clutched": (mode[rows] != 0),
        "timestamp": (np.arange(n) / fps).astype(np.float32),
        "frame_index": np.arange(n, dtype=np.int64),
    }
    return Episode(source=os.fspath(path), task=_task(log, task), frames=frames), joints, kin.name


def _features(joints: list[str]) -> dict[str, dict[str, Any]]:
    dof = len(joints)
    return {
        "observation.state": {"dtype": "float32", "shape": [dof + 7], "names": joints + list(FLANGE_NAMES)},
        "observation.velocity": {"dtype": "float32", "shape": [dof], "names": joints},
        "action": {"dtype": "float32", "shape": [dof], "names": joints},
        "observation.mode": {"dtype": "float32", "shape": [len(MODES)], "names": list(MODES)},
        "clutched": {"dtype": "bool", "shape": [1], "names": None},
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
        "frame_index": {"dtype": "int64", "shape": [1], "names": None},
        "episode_index": {"dtype": "int64", "shape": [1], "names": None},
        "index": {"dtype": "int64", "shape": [1], "names": None},
        "task_index": {"dtype": "int64", "shape": [1], "names": None},
    }


def _stats(values: npt.NDArray[Any]) -> dict[str, list[float] | list[int]]:
    """LeRobot's per-feature statistics, per dimension (a scalar feature has one)."""
    v = np.asarray(values, dtype=np.float64)
    v = v.reshape(len(v), -1)
    out: dict[str, list[float] | list[int]] = {
        "min": v.min(axis=0).tolist(),
        "max": v.max(axis=0).tolist(),
        "mean": v.mean(axis=0).tolist(),
        "std": v.std(axis=0).tolist(),
        "count": [int(len(v))],
    }
    for q in QUANTILES:
        out[f"q{round(q * 100):02d}"] = np.quantile(v, q, axis=0).tolist()
    return out


def export_lerobot(
    recordings: Sequence[str | os.PathLike[str]],
    out: str | os.PathLike[str],
    fps: int = 30,
    task: str | None = None,
    robot_type: str | None = None,
) -> LeRobotExport:
    """Writes ``recordings`` (MCAP files of this server, one episode each, in the order given) as
    a LeRobot v3 dataset in the empty or new directory ``out``.

    Raises:
        selfmotion.errors.ExportError: no recordings, a bad ``fps``, ``out`` not empty, a recording
            without states or of another robot than the first.
        selfmotion.errors.LogError: a file is not a recording of this server.
    """
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as missing:  # the `export` extra installs it
        raise ExportError("the LeRobot export needs pyarrow: pip install 'selfmotion[export]'") from missing
    if not recordings:
        raise ExportError("no recordings to export")
    if not isinstance(fps, int) or isinstance(fps, bool) or not 1 <= fps <= 1000:
        raise ExportError(f"fps must be an integer 1..1000, not {fps!r}")
    root = Path(out)
    if root.exists() and (not root.is_dir() or any(root.iterdir())):
        raise ExportError(f"{root} exists and is not an empty directory")
    episodes: list[Episode] = []
    joints: list[str] | None = None
    robot = "unknown"
    for path in recordings:
        episode, names, name = _episode(os.fspath(path), fps, task)
        if joints is None:
            joints, robot = names, name
        elif names != joints:
            raise ExportError(f"{path}: joints {names} differ from the first recording's {joints}")
        episodes.append(episode)
    assert joints is not None
    features = _features(joints)
    tasks = list(dict.fromkeys(e.task for e in episodes))
    task_index = {t: i for i, t in enumerate(tasks)}

    columns: dict[str, list[npt.NDArray[Any]]] = {k: [] for k in features}
    start = 0
    episode_rows: list[dict[str, Any]] = []
    for i, e in enumerate(episodes):
        frames = dict(e.frames)
        frames["episode_index"] = np.full(e.length, i, dtype=np.int64)
        frames["index"] = np.arange(start, start + e.length, dtype=np.int64)
        frames["task_index"] = np.full(e.length, task_index[e.task], dtype=np.int64)
        for k in features:
            columns[k].append(frames[k])
        row: dict[str, Any] = {
            "episode_index": i,
            "tasks": [e.task],
            "length": e.length,
            "data/chunk_index": 0,
            "data/file_index": 0,
            "dataset_from_index": start,
            "dataset_to_index": start + e.length,
            "meta/episodes/chunk_index": 0,
            "meta/episodes/file_index": 0,
            "source": e.source,
        }
        for k in features:
            for stat, value in _stats(frames[k]).items():
                row[f"stats/{k}/{stat}"] = value
        episode_rows.append(row)
        start += e.length
    total = start

    def column(name: str) -> pa.Array:
        v = np.concatenate(columns[name])
        shape = features[name]["shape"]
        if v.ndim == 2:
            return pa.FixedSizeListArray.from_arrays(pa.array(v.reshape(-1)), shape[0])
        return pa.array(v)

    data_file = root / DATA_PATH.format(chunk_index=0, file_index=0)
    data_file.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table({k: column(k) for k in features}), data_file)

    episodes_file = root / EPISODES_PATH.format(chunk_index=0, file_index=0)
    episodes_file.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist(episode_rows), episodes_file)

    tasks_frame = pd.DataFrame({"task_index": np.arange(len(tasks), dtype=np.int64)}, index=pd.Index(tasks, name="task"))
    tasks_frame.to_parquet(root / "meta" / "tasks.parquet")

    stats = {k: _stats(np.concatenate(columns[k])) for k in features}
    (root / "meta" / "stats.json").write_text(json.dumps(stats, indent=2) + "\n")
    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": robot_type or robot,
        "total_episodes": len(episodes),
        "total_frames": total,
        "total_tasks": len(tasks),
        "chunks_size": 1000,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "fps": fps,
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": DATA_PATH,
        "video_path": None,
        "features": features,
    }
    (root / "meta" / "info.json").write_text(json.dumps(info, indent=4) + "\n")
    return LeRobotExport(root=root, episodes=len(episodes), frames=total, tasks=tasks, fps=fps, features=features)

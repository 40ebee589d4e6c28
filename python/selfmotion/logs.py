"""Reading the server's MCAP recordings (``selfmotion serve --record``, ``selfmotion demo``,
:class:`selfmotion.Session` with ``record=``) as pandas DataFrames."""

from __future__ import annotations

import functools
import json
import os
import re
from collections.abc import Iterable
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from . import _native

__all__ = ["RECORDING_METADATA", "Log", "read_log", "vector_column"]


#: The metadata record with the recording's start on the wall clock (``start_time_unix_ns``).
RECORDING_METADATA = "selfmotion.recording"


class Log(dict[str, pd.DataFrame]):
    """Per channel (``"/input"``, ``"/state"``, ``"/feedback"``, ``"/tf"``, ``"/joint_states"``,
    ``"/joint_commands"``, ``"/robot_description"``, ``"/scene"``, ``"/log"``) a DataFrame with
    one row per message.

    - **Index**: ``time``, the message's log time as a UTC :class:`pandas.DatetimeIndex` (the
      recording's start on the wall clock plus the session time).
    - ``log_time`` (ns since the Unix epoch, int64) and ``t`` (session time, s, float64:
      ``(log_time − start) · 1e-9``, see :attr:`start_time_unix_ns`).
    - One column per field of the JSON message — nested names joined with ``.``, array elements as
      ``name[i]`` (``q[0]``, ``right.position[2]``, …) — typed as the channel's schema says:
      integers as ``int64`` (``Int64`` where some messages lack the field), the 0/1 flags
      (``has_*``, ``collision``, ``singular``) as ``bool`` (``boolean``), numbers as ``float64``,
      strings (``mode_name``, ``status_name``, frame ids, joint names) as ``category``.
    - Every channel of the recording is there, an empty frame if it has no messages.

    Attributes:
        metadata: the file's metadata records by name, e.g. ``"robot_description"`` (URDF, base
            and tip link), ``"selfmotion.session"`` (study, participant, condition, trial) and
            ``"selfmotion.recording"`` (the start time).
        truncated: whether the file ended early (its writer did not finish it).
        path: the file read.
    """

    metadata: dict[str, dict[str, str]]
    truncated: bool
    path: str

    @property
    def start_time_unix_ns(self) -> int:
        """The wall clock at session time 0, ns since the Unix epoch (0 for recordings made before
        log times were put on the epoch, whose log time is the session time)."""
        return int(self.metadata.get(RECORDING_METADATA, {}).get("start_time_unix_ns", 0))

    def session(self) -> dict[str, str]:
        """The ``selfmotion.session`` metadata (empty if the recording has none)."""
        return dict(self.metadata.get("selfmotion.session", {}))

    def joints(self, field: str = "position", channel: str = "/joint_states") -> pd.DataFrame:
        """One column per joint, named as in the URDF: ``field`` (``position``, ``velocity`` or
        ``effort``) of a ``sensor_msgs/JointState``-shaped channel (``/joint_states`` measured,
        ``/joint_commands`` commanded), on the channel's time index.

        Raises:
            KeyError: the channel is not in this log, or has no such field.
        """
        frame = self[channel]
        names = [c for c in frame.columns if c.startswith("name[")]
        cols = [f"{field}[{i}]" for i in range(len(names))]
        missing = [c for c in cols if c not in frame.columns]
        if not names or missing:
            raise KeyError(f"{channel} has no per-joint {field!r} columns")
        labels = [str(frame[n].iloc[0]) for n in sorted(names, key=lambda c: int(c[5:-1]))]
        out = frame[cols].astype(np.float64)
        out.columns = pd.Index(labels, name="joint")
        return out


def _integer_patterns(schema: dict[str, Any], prefix: str = "") -> list[str]:
    """Regexes of the columns a JSON schema declares integer, named as the reader names columns
    (``a.b`` for nested fields, ``a[i]`` for array elements); ``prefix`` is a regex already."""
    kind = schema.get("type")
    if kind == "object":
        out: list[str] = []
        for key, sub in schema.get("properties", {}).items():
            out += _integer_patterns(sub, f"{prefix}\\.{re.escape(key)}" if prefix else re.escape(key))
        return out
    if kind == "array":
        return _integer_patterns(schema.get("items", {}), f"{prefix}\\[\\d+\\]")
    return [prefix] if kind == "integer" and prefix else []


@functools.cache
def _recording_schemas() -> dict[str, tuple[str, str]]:
    """The channels a recording has (fixed for this build: read once)."""
    return _native.recording_schemas()


@functools.cache
def _integer_columns(topic: str) -> re.Pattern[str] | None:
    """The columns of ``topic`` its schema declares integer (``None``: none, or not our channel)."""
    schema = _recording_schemas().get(topic)
    patterns = _integer_patterns(json.loads(schema[1])) if schema is not None else []
    return re.compile("|".join(f"(?:{p})" for p in patterns)) if patterns else None


_FLAGS = re.compile(r"^(.*\.)?(has_[a-z_]+|collision|singular)$")


def _typed(frame: pd.DataFrame, integer: re.Pattern[str] | None) -> pd.DataFrame:
    for col in frame.columns:
        if col in ("log_time", "t") or frame[col].dtype != np.float64:
            continue
        values = frame[col]
        if _FLAGS.match(col):
            frame[col] = values.astype("boolean") if values.isna().any() else values.astype(bool)
        elif integer is not None and integer.fullmatch(col):
            frame[col] = values.astype("Int64") if values.isna().any() else values.astype(np.int64)
    return frame


def read_log(path: str | os.PathLike[str], channels: Iterable[str] | None = None) -> Log:
    """Reads an MCAP recording of this server (see :class:`Log` for the frames' layout).

    Args:
        path: the ``.mcap`` file.
        channels: topics to decode (default: all).

    Raises:
        selfmotion.errors.LogFileError: the file cannot be read (an ``OSError``).
        selfmotion.errors.LogError: the file is not an MCAP recording of this server.
    """
    topics = None if channels is None else [str(c) for c in channels]
    tables, metadata, truncated = _native.read_log(os.fspath(path), topics)
    schemas = _recording_schemas()
    log = Log()
    log.metadata = metadata
    start = log.start_time_unix_ns
    wanted = topics if topics is not None else sorted(set(schemas) | set(tables))
    for topic in wanted:
        log_time, columns, text = tables.get(topic, (np.zeros(0, dtype=np.int64), {}, {}))
        data: dict[str, Any] = {
            "log_time": log_time,
            # Integer difference first: epoch nanoseconds do not fit a float64 exactly.
            "t": (log_time - start).astype(np.float64) * 1e-9,
        }
        data.update({k: v for k, v in columns.items() if k not in ("log_time", "t")})
        for name, values in text.items():
            data[name] = pd.Categorical(values) if len(set(values)) <= 64 else pd.array(values, dtype="string")
        index = pd.DatetimeIndex(pd.to_datetime(log_time, unit="ns", utc=True), name="time")
        frame = pd.DataFrame(data, index=index)
        log[topic] = _typed(frame, _integer_columns(topic))
    log.truncated = truncated
    log.path = os.fspath(path)
    return log


def vector_column(frame: pd.DataFrame, name: str, size: int) -> npt.NDArray[np.float64]:
    """Columns ``name[0] … name[size-1]`` of a log table as an ``(rows, size)`` array.

    Raises:
        KeyError: a column is missing.
    """
    cols = [f"{name}[{i}]" for i in range(size)]
    missing = [c for c in cols if c not in frame.columns]
    if missing:
        raise KeyError(f"columns {missing} not in the table")
    return frame[cols].to_numpy(dtype=np.float64)

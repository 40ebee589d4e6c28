"""Reading the server's MCAP recordings (``selfmotion serve --record``, ``selfmotion demo``,
:class:`selfmotion.Session` with ``record=``) as pandas DataFrames."""

from __future__ import annotations

import os
from collections.abc import Iterable

import numpy as np
import numpy.typing as npt
import pandas as pd

from . import _native

__all__ = ["RECORDING_METADATA", "Log", "read_log", "vector_column"]


#: The metadata record with the recording's start on the wall clock (``start_time_unix_ns``).
RECORDING_METADATA = "selfmotion.recording"


class Log(dict[str, pd.DataFrame]):
    """Per channel (``"/input"``, ``"/state"``, ``"/feedback"``, ``"/tf"``, ``"/robot_description"``)
    a DataFrame with one row per message: ``log_time`` (ns since the Unix epoch, int64), ``t``
    (session time, s, float64: ``(log_time − start) · 1e-9``, see :attr:`start_time_unix_ns`) and
    one float64 column per number of the JSON message — nested names joined with ``.``, array
    elements as ``name[i]`` (``q[0]``, ``right.position[2]``, …).

    Attributes:
        metadata: the file's metadata records by name, e.g. ``"robot_description"`` (URDF, base
            and tip link) and ``"selfmotion.session"`` (study, participant, condition, trial).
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


def read_log(path: str | os.PathLike[str], channels: Iterable[str] | None = None) -> Log:
    """Reads an MCAP recording of this server.

    Args:
        path: the ``.mcap`` file.
        channels: topics to decode (default: all).

    Raises:
        selfmotion.errors.LogFileError: the file cannot be read (an ``OSError``).
        selfmotion.errors.LogError: the file is not an MCAP recording of this server.
    """
    topics = None if channels is None else [str(c) for c in channels]
    tables, metadata, truncated = _native.read_log(os.fspath(path), topics)
    log = Log()
    log.metadata = metadata
    start = log.start_time_unix_ns
    for topic, (log_time, columns) in tables.items():
        data: dict[str, npt.NDArray[np.float64] | npt.NDArray[np.int64]] = {
            "log_time": log_time,
            # Integer difference first: epoch nanoseconds do not fit a float64 exactly.
            "t": (log_time - start).astype(np.float64) * 1e-9,
        }
        data.update({k: v for k, v in columns.items() if k not in ("log_time", "t")})
        log[topic] = pd.DataFrame(data)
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

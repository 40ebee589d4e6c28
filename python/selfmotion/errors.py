"""Exceptions raised by selfmotion.

Every error the package raises on purpose derives from :class:`SelfmotionError`; where a
built-in exception fits too (``ValueError``, ``TimeoutError``, ``OSError``), the class derives from
it as well, so ``except TimeoutError`` works for a client whose server is gone. Wrong argument
types and shapes raise plain ``TypeError``/``ValueError`` naming the argument.
"""

from __future__ import annotations

__all__ = [
    "SelfmotionError",
    "ModelError",
    "ConfigError",
    "BackendError",
    "RecordingError",
    "ProtocolError",
    "SessionFinishedError",
    "ServerTimeoutError",
    "IpcError",
    "LogError",
    "LogFileError",
    "MetricsError",
    "StudyError",
    "ExportError",
]


class SelfmotionError(Exception):
    """Base class of every selfmotion error."""


class ModelError(SelfmotionError, ValueError):
    """The robot model (URDF, base or tip link) cannot be used."""


class ConfigError(SelfmotionError, ValueError):
    """A configuration value (TOML, joint groups) is invalid."""


class BackendError(SelfmotionError):
    """The simulated or external robot failed."""


class RecordingError(SelfmotionError, OSError):
    """An MCAP recording could not be written."""


class ProtocolError(SelfmotionError):
    """A message from the server does not fit this client (joint count, unknown code)."""


class SessionFinishedError(SelfmotionError, RuntimeError):
    """The session was finished and cannot be stepped any more."""


class ServerTimeoutError(SelfmotionError, TimeoutError):
    """No selfmotion server answered within the client's timeout."""


class IpcError(SelfmotionError):
    """iceoryx2 shared-memory communication failed."""


class LogError(SelfmotionError):
    """A recording is not an MCAP file of this server."""


class LogFileError(LogError, OSError):
    """A recording could not be read from disk."""


class MetricsError(SelfmotionError, ValueError):
    """A metric's input is unusable (degenerate trajectory, non-finite sample, bad parameter)."""


class StudyError(SelfmotionError):
    """A study directory, design or answers file is inconsistent."""


class ExportError(SelfmotionError, ValueError):
    """Recordings cannot be exported as asked (no states, mixed robots, a non-empty output, …)."""

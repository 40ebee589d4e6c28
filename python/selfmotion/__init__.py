"""selfmotion — teleoperation of redundant robot arms with null-space projection control.

The package wraps the Rust crates of the project:

- :class:`Kinematics` — the robot model (KUKA LBR iiwa 7 embedded, or any URDF chain): forward
  kinematics, Jacobians, singular values, null-space basis and joint-group vectors;
- :class:`Session` — the full control core and a simulated arm (``"kinematic"`` or ``"rapier"``)
  stepped in-process, deterministically, one control period per :meth:`Session.step`;
- :class:`Client` — an operator client of a running ``selfmotion serve`` over iceoryx2;
- :func:`read_log` — the server's MCAP recordings as pandas DataFrames;
- :mod:`selfmotion.metrics`, :mod:`selfmotion.stats` and :mod:`selfmotion.study` — the metrics,
  statistics and within-subject protocol of the user study.

Units are SI and radians; quaternions are ``[x, y, z, w]``; arrays are numpy float64.
"""

from __future__ import annotations

from . import errors
from ._native import (
    Client,
    Feedback,
    Hand,
    Kinematics,
    Session,
    State,
    __version__,
    status_codes,
)
from .errors import SelfmotionError
from .logs import Log, read_log

__all__ = [
    "Client",
    "Feedback",
    "Hand",
    "Kinematics",
    "Log",
    "SelfmotionError",
    "Session",
    "State",
    "__version__",
    "errors",
    "read_log",
    "status_codes",
]

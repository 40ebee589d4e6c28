"""Type stubs of ``selfmotion._native`` (the Rust extension built from ``crates/pybind``).

Conventions: SI units and radians; quaternions ``[x, y, z, w]``; arrays are numpy float64.
Array arguments accept float64 arrays or sequences of numbers; other dtypes raise ``TypeError``,
wrong shapes and non-finite joint values ``ValueError``, both naming the argument.
"""

from collections.abc import Sequence
from os import PathLike
from types import TracebackType
from typing import Literal

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
ArrayLike = FloatArray | Sequence[float]
Mode = Literal["hold", "end_effector", "null_space"]
JointStatus = Literal["ok", "near", "lower_limit", "upper_limit"]
BarColor = Literal["green", "red", "magenta"]

__version__: str
IIWA7_URDF: str

class Kinematics:
    """A kinematic chain: forward kinematics, Jacobians, singular values, null space and the
    joint-group vectors. The group vectors keep a continuous sign from one call to the next
    (:meth:`reset` forgets it)."""

    @staticmethod
    def iiwa7(groups: Sequence[Sequence[int]] | None = None) -> Kinematics:
        """The embedded KUKA LBR iiwa 7 (``link_0`` → ``link_ee``), with the thesis' four joint
        groups unless ``groups`` (lists of 0-based joint indices) says otherwise."""
    @staticmethod
    def from_urdf(
        path: str | PathLike[str],
        base: str = "link_0",
        tip: str = "link_ee",
        groups: Sequence[Sequence[int]] | None = None,
    ) -> Kinematics:
        """A chain from a URDF file (default groups: the thesis' for 7 joints, else one per joint).

        Raises:
            selfmotion.errors.ModelError: the file, links or joints cannot be used.
            selfmotion.errors.ConfigError: invalid ``groups``.
        """
    @staticmethod
    def from_urdf_string(
        urdf: str,
        base: str = "link_0",
        tip: str = "link_ee",
        groups: Sequence[Sequence[int]] | None = None,
    ) -> Kinematics:
        """As :meth:`from_urdf`, from URDF text."""
    @property
    def dof(self) -> int:
        """Number of movable joints n."""
    @property
    def name(self) -> str:
        """The URDF robot name."""
    @property
    def base_link(self) -> str: ...
    @property
    def tip_link(self) -> str: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def lower(self) -> FloatArray:
        """(n,) lower position limits, rad."""
    @property
    def upper(self) -> FloatArray:
        """(n,) upper position limits, rad."""
    @property
    def velocity_limits(self) -> FloatArray:
        """(n,) velocity limits, rad/s."""
    @property
    def effort_limits(self) -> FloatArray:
        """(n,) effort limits, N·m (0 where the URDF gives none)."""
    @property
    def groups(self) -> list[list[int]]:
        """The joint groups, 0-based joint indices."""
    @property
    def n_groups(self) -> int: ...
    @property
    def urdf(self) -> str:
        """The URDF text the chain was built from."""
    def fk(self, q: ArrayLike) -> FloatArray:
        """(4, 4) homogeneous flange pose in the base frame.

        Like every method taking ``q``: ``q`` is one configuration, shape ``(n,)``, or a batch,
        shape ``(m, n)``, of any real dtype (converted to float64; booleans and complex numbers
        raise TypeError, a wrong shape or a non-finite value ValueError). A batch gives the
        results stacked along a first axis of length ``m`` (here ``(m, 4, 4)``), computed in
        order."""
    def link_poses(self, q: ArrayLike) -> list[FloatArray]:
        """(4, 4) pose of every link of the chain after the base, base frame (a batch: one
        ``(m, 4, 4)`` array per link)."""
    def jacobian(self, q: ArrayLike) -> FloatArray:
        """(6, n) geometric Jacobian at the flange, base frame, linear rows first (a batch:
        ``(m, 6, n)``)."""
    def position_jacobian(self, q: ArrayLike) -> FloatArray:
        """(3, n) the linear rows of :meth:`jacobian` (a batch: ``(m, 3, n)``)."""
    def singular_values(self, q: ArrayLike) -> FloatArray:
        """(6,) singular values of the Jacobian, descending (a batch: ``(m, 6)``)."""
    def nullspace(self, q: ArrayLike) -> FloatArray:
        """(n, n−3) orthonormal basis of null(J_p) (at a position singularity, n−3 directions of
        the larger null space; a batch: ``(m, n, n−3)``)."""
    def group_vectors(self, q: ArrayLike) -> FloatArray:
        """(n, n_groups) unit null-space directions that move each group (a zero column where a
        group cannot move with the flange position held). Their signs stay continuous from one
        configuration to the next — along a batch as over successive calls (:meth:`reset`)."""
    def group_residuals(self, q: ArrayLike) -> FloatArray:
        """(n_groups,) how much joints outside each group move with its vector, 0..1 (a batch:
        ``(m, n_groups)``)."""
    def reset(self) -> None:
        """Forgets the group vectors' signs (the next call uses the initial sign rule)."""

class Hand:
    """One hand controller: pose in the robot's world frame, trigger, grip, buttons. Values are
    validated by the control core (a refused input holds the arm with a status), shapes here."""

    def __init__(
        self,
        position: ArrayLike | None = None,
        orientation: ArrayLike | None = None,
        trigger: float = 0.0,
        grip: float = 0.0,
        buttons: int = 0,
        tracked: bool = True,
    ) -> None: ...
    @property
    def position(self) -> FloatArray: ...
    @property
    def orientation(self) -> FloatArray: ...
    @property
    def trigger(self) -> float: ...
    @property
    def grip(self) -> float: ...
    @property
    def buttons(self) -> int: ...
    @property
    def tracked(self) -> bool: ...

class State:
    """The robot state after a control period (from :meth:`Session.step` or :meth:`Client.state`)."""

    @property
    def t(self) -> float:
        """Time, s."""
    @property
    def cycle(self) -> int: ...
    @property
    def input_seq(self) -> int:
        """Sequence number of the last accepted input (0 if none)."""
    @property
    def q(self) -> FloatArray:
        """(n,) measured joint positions, rad."""
    @property
    def qd(self) -> FloatArray:
        """(n,) measured joint velocities, rad/s."""
    @property
    def q_cmd(self) -> FloatArray:
        """(n,) commanded joint positions, rad (always within the limits)."""
    @property
    def flange(self) -> FloatArray:
        """(4, 4) flange pose at the measured joints, base frame."""
    @property
    def flange_cmd(self) -> FloatArray:
        """(4, 4) flange pose at the commanded joints."""
    @property
    def mode(self) -> Mode: ...
    @property
    def status(self) -> str:
        """``"ok"`` or why the arm did not follow (``"halt_joint_limit"``, ``"input_timeout"``, …;
        see :func:`status_codes`)."""
    @property
    def status_joint(self) -> int | None:
        """The joint that stopped the arm, for ``halt_joint_limit``."""
    @property
    def joint_status(self) -> list[JointStatus]: ...
    @property
    def sigma_min(self) -> float:
        """Smallest singular value of the Jacobian at the command."""
    @property
    def collision(self) -> bool: ...
    @property
    def clearance(self) -> Literal["clear", "near", "stopped", "contact"]:
        """The clearance indicator: inside a slow distance, at a stop distance, after a contact."""
    @property
    def closest(self) -> tuple[str, str, float] | None:
        """The pair with the smallest distance at the command and that distance, m (negative:
        penetrating): ``("link 7", "obstacle 0", 0.031)`` — links numbered from the base link (0),
        obstacles in ``[[obstacles]]`` order, ``"floor"``."""
    @property
    def status_pair(self) -> tuple[str, str] | None:
        """The pair a clearance status (``clearance_near``, ``clearance_stop``, ``contact_escape``,
        ``collision``) is about."""

class Feedback:
    """Operator feedback of a control period: the joint bars, hints and haptics."""

    @property
    def t(self) -> float: ...
    @property
    def normalized(self) -> FloatArray:
        """(n,) joint positions between the limits, 0 (lower) … 1 (upper)."""
    @property
    def joint_status(self) -> list[JointStatus]: ...
    @property
    def colors(self) -> list[BarColor]: ...
    @property
    def hints(self) -> list[int]:
        """Per group: the twist direction that moves away from a limit (−1, 0, +1)."""
    @property
    def singular(self) -> bool: ...
    @property
    def haptic(self) -> tuple[Literal["left", "right"], float, float] | None:
        """A pulse requested this period: (hand, amplitude 0..1, duration s)."""
    @property
    def group_residuals(self) -> FloatArray: ...

class Session:
    """The control core and a simulated arm stepped in-process, deterministically.

    Args:
        backend: ``"kinematic"`` (ideal joints) or ``"rapier"`` (rigid-body simulation).
        q0: (n,) start joints, rad, within the limits (default: the configuration's start).
        config: a server configuration TOML file (``selfmotion serve --config``).
        config_toml: the same as text.
        record: record to this MCAP file; ``record_every`` keeps every n-th period.
        metadata: key/value pairs for the recording's ``selfmotion.session`` record.
    """

    def __init__(
        self,
        backend: Literal["kinematic", "rapier"] = "kinematic",
        q0: ArrayLike | None = None,
        config: str | PathLike[str] | None = None,
        *,
        config_toml: str | None = None,
        record: str | PathLike[str] | None = None,
        record_every: int = 1,
        metadata: dict[str, str] | None = None,
    ) -> None: ...
    def step(
        self,
        right: Hand | None = None,
        left: Hand | None = None,
        group: int | None = None,
        periods: int = 1,
    ) -> State:
        """Runs ``periods`` control periods (default one) with this input; ``None`` hands are
        untracked, ``group`` is 0-based (thesis group 1 = 0)."""
    def feedback(self) -> Feedback | None:
        """Feedback of the last period (None before the first step)."""
    def finish(self) -> dict[str, str] | None:
        """Ends the session and closes the recording; its summary, if recording."""
    def __enter__(self) -> Session: ...
    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> bool: ...
    @property
    def dof(self) -> int: ...
    @property
    def period(self) -> float:
        """Control period, s."""
    @property
    def time(self) -> float:
        """Simulated time, s."""
    @property
    def joint_names(self) -> list[str]: ...

class Client:
    """An operator client of a running ``selfmotion serve`` (iceoryx2, same machine).

    Raises:
        selfmotion.errors.ServerTimeoutError: (a ``TimeoutError``) no server within ``timeout``.
    """

    def __init__(
        self,
        timeout: float = 1.0,
        config: str | PathLike[str] | None = None,
        *,
        config_toml: str | None = None,
    ) -> None: ...
    def send(self, right: Hand | None = None, left: Hand | None = None, group: int | None = None) -> int:
        """Publishes one operator input; returns its sequence number.

        The first client whose input is accepted owns control; others are refused (they watch)
        until the owner releases it or sends nothing for the input timeout (0.1 s)."""
    def release(self) -> None:
        """Gives control back at once, so another client may take it."""
    def state(self) -> State:
        """The newest state (waits up to the timeout for one newer than the last returned)."""
    def feedback(self) -> Feedback:
        """The newest feedback (waits up to the timeout for a new one)."""
    @property
    def client_id(self) -> int: ...
    @property
    def dof(self) -> int: ...
    def close(self) -> None:
        """Gives control back and releases the shared-memory ports; later calls raise
        :class:`selfmotion.errors.IpcError`."""
    def __enter__(self) -> Client: ...
    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> bool: ...

def read_log(
    path: str | PathLike[str], topics: Sequence[str] | None = None
) -> tuple[
    dict[str, tuple[npt.NDArray[np.int64], dict[str, FloatArray], dict[str, list[str | None]]]],
    dict[str, dict[str, str]],
    bool,
]: ...
def recording_schemas() -> dict[str, tuple[str, str]]:
    """The channels a recording has: ``{topic: (schema name, JSON schema text)}``."""
def trajectory_accuracy(
    path: ArrayLike, start: ArrayLike, end: ArrayLike, planes: int, tolerance: float
) -> tuple[float, FloatArray, FloatArray, list[int]]: ...
def completion_time(
    path: ArrayLike, times: ArrayLike, start: ArrayLike, end: ArrayLike, radius: float
) -> float | None: ...
def effort_samples(positions: ArrayLike, times: ArrayLike, mass: float) -> FloatArray: ...
def van_der_laan(answers: ArrayLike) -> tuple[float, float]: ...
def message_layouts() -> list[tuple[str, str, int, int, list[tuple[str, int, int]]]]:
    """[(rust name, iceoryx2 type name, size, align, [(field, offset, size)])]."""
def status_codes() -> dict[str, int]:
    """Status names and their wire numbers."""
def thesis_scenario() -> dict[str, object]:
    """The thesis' task: name, description, q_start, start, end, sphere_radius, hand_speed."""

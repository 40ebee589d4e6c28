"""Type stubs of ``selfmotion._native`` (the Rust extension built from ``crates/pybind``).

Conventions: SI units and radians; quaternions ``[x, y, z, w]``; arrays are numpy float64.
Array arguments accept numpy arrays of any real dtype (converted to float64) or sequences of
numbers; booleans, complex numbers and other objects raise ``TypeError``, wrong shapes and
non-finite joint values ``ValueError``, both naming the argument.

Every docstring here is the runtime ``__doc__`` of the same object (``help()``, Jupyter's ``?``),
checked by ``python/tests/test_docs.py``; ``mypy.stubtest`` checks the signatures.
"""

from collections.abc import Sequence
from os import PathLike
from types import TracebackType
from typing import Literal, final

import numpy as np
import numpy.typing as npt

from selfmotion.types import ArrayLike, Clearance, FloatArray, Mode, Side

__all__ = [
    "Client",
    "Feedback",
    "Hand",
    "IIWA7_URDF",
    "Kinematics",
    "Session",
    "State",
    "__version__",
    "completion_time",
    "effort_samples",
    "main",
    "message_layouts",
    "read_log",
    "recording_schemas",
    "status_codes",
    "thesis_scenario",
    "trajectory_accuracy",
    "van_der_laan",
]
__version__: str
IIWA7_URDF: str

@final
class Kinematics:
    """A kinematic chain: forward kinematics, Jacobians, singular values, null space and the
    joint-group vectors. The group vectors keep a continuous sign from one call to the next
    (:meth:`reset` forgets it).

    Built by :meth:`iiwa7`, :meth:`from_urdf` or :meth:`from_urdf_string`."""

    @staticmethod
    def iiwa7(groups: Sequence[Sequence[int]] | None = None) -> Kinematics:
        """The embedded KUKA LBR iiwa 7 (``link_0`` → ``link_ee``), with the thesis' four joint
        groups unless ``groups`` (lists of 0-based joint indices) says otherwise.

        Raises:
            selfmotion.errors.ConfigError: invalid ``groups``."""
    @staticmethod
    def from_urdf(
        path: str | PathLike[str],
        base: str = "link_0",
        tip: str = "link_ee",
        groups: Sequence[Sequence[int]] | None = None,
    ) -> Kinematics:
        """A chain from a URDF file, between the links ``base`` and ``tip`` (default groups: the
        thesis' for 7 joints, else one per joint).

        Raises:
            selfmotion.errors.ModelError: the file, links or joints cannot be used.
            selfmotion.errors.ConfigError: invalid ``groups``."""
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
    def base_link(self) -> str:
        """The base link: every pose is in its frame."""
    @property
    def tip_link(self) -> str:
        """The tip link (the flange)."""
    @property
    def joint_names(self) -> list[str]:
        """The movable joints' URDF names, base to tip."""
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
    def n_groups(self) -> int:
        """Number of joint groups."""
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

@final
class Hand:
    """One hand controller: pose in the robot's world frame, trigger, grip, buttons. Values are
    validated by the control core (a refused input holds the arm with a status), shapes here.

    Args:
        position: (3,) position, m (default the origin).
        orientation: (4,) quaternion ``[x, y, z, w]`` (default the identity).
        trigger: analog trigger 0..1; it clutches at 0.6 and lets go at 0.4 (the defaults of
            ``[teleop.clutch]``).
        grip: analog grip 0..1.
        buttons: button bit mask.
        tracked: whether the pose is tracked; an untracked hand counts as released."""

    def __new__(
        cls,
        position: ArrayLike | None = None,
        orientation: ArrayLike | None = None,
        trigger: float = 0.0,
        grip: float = 0.0,
        buttons: int = 0,
        tracked: bool = True,
    ) -> Hand: ...
    @property
    def position(self) -> FloatArray:
        """(3,) position, m, world frame."""
    @property
    def orientation(self) -> FloatArray:
        """(4,) orientation quaternion ``[x, y, z, w]``, world frame."""
    @property
    def trigger(self) -> float:
        """Analog trigger, 0..1."""
    @property
    def grip(self) -> float:
        """Analog grip, 0..1."""
    @property
    def buttons(self) -> int:
        """Button bit mask."""
    @property
    def tracked(self) -> bool:
        """Whether the pose is tracked."""

@final
class State:
    """The robot state after a control period (from :meth:`Session.step` or :meth:`Client.state`)."""

    @property
    def t(self) -> float:
        """Time, s."""
    @property
    def cycle(self) -> int:
        """Control cycles since the start."""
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
    def mode(self) -> Mode:
        """The controller: ``"hold"``, ``"end_effector"`` or ``"null_space"``."""
    @property
    def status(self) -> str:
        """``"ok"`` or why the arm did not follow (``"halt_joint_limit"``, ``"input_timeout"``, …;
        see :func:`status_codes`)."""
    @property
    def status_joint(self) -> int | None:
        """The joint that stopped the arm, for ``halt_joint_limit``."""
    @property
    def joint_status(self) -> list[str]:
        """Per joint: ``"ok"``, ``"near"`` (a limit), ``"lower_limit"`` or ``"upper_limit"``
        (:data:`selfmotion.types.JointStatus`)."""
    @property
    def sigma_min(self) -> float:
        """Smallest singular value of the Jacobian at the command."""
    @property
    def collision(self) -> bool:
        """Whether a contact was detected this period."""
    @property
    def clearance(self) -> Clearance:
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

@final
class Feedback:
    """Operator feedback of a control period: the joint bars, hints and haptics."""

    @property
    def t(self) -> float:
        """Time, s."""
    @property
    def normalized(self) -> FloatArray:
        """(n,) joint positions between the limits, 0 (lower) … 1 (upper)."""
    @property
    def joint_status(self) -> list[str]:
        """Per joint: ``"ok"``, ``"near"``, ``"lower_limit"`` or ``"upper_limit"``."""
    @property
    def colors(self) -> list[str]:
        """Per joint bar: ``"green"``, ``"red"`` (at a limit) or ``"magenta"`` (at a singularity)
        (:data:`selfmotion.types.BarColor`)."""
    @property
    def hints(self) -> list[int]:
        """Per group: the twist direction that moves away from a limit (−1, 0, +1)."""
    @property
    def singular(self) -> bool:
        """Whether the arm is at a singularity."""
    @property
    def haptic(self) -> tuple[Side, float, float] | None:
        """A pulse requested this period: (hand, amplitude 0..1, duration s)."""
    @property
    def group_residuals(self) -> FloatArray:
        """(n_groups,) the joint groups' residuals at the command (:meth:`Kinematics.group_residuals`)."""

@final
class Session:
    """The control core and a simulated arm stepped in-process, deterministically.

    Args:
        backend: ``"kinematic"`` (ideal joints) or ``"rapier"`` (rigid-body simulation).
        q0: (n,) start joints, rad, within the limits (default: the configuration's start).
        config: a server configuration TOML file (``selfmotion serve --config``).
        config_toml: the same as text.
        record: record to this MCAP file; ``record_every`` keeps every n-th period.
        metadata: key/value pairs for the recording's ``selfmotion.session`` record.

    Raises:
        selfmotion.errors.ConfigError: the configuration is invalid.
        selfmotion.errors.SessionError: the session cannot start (a start outside the limits,
            a recording that cannot be created)."""

    def __new__(
        cls,
        backend: Literal["kinematic", "rapier"] = "kinematic",
        q0: ArrayLike | None = None,
        config: str | PathLike[str] | None = None,
        *,
        config_toml: str | None = None,
        record: str | PathLike[str] | None = None,
        record_every: int = 1,
        metadata: dict[str, str] | None = None,
    ) -> Session: ...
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
        """Ends the session and closes the recording; its summary (``path`` and the message
        counts ``input``, ``state``, ``feedback``, ``tf``, ``dropped``), if recording."""
    def __enter__(self) -> Session:
        """The session itself."""
    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> bool:
        """Finishes the session; an exception in the block propagates."""
    @property
    def dof(self) -> int:
        """Number of joints."""
    @property
    def period(self) -> float:
        """Control period, s."""
    @property
    def time(self) -> float:
        """Simulated time, s."""
    @property
    def joint_names(self) -> list[str]:
        """The joints' URDF names, base to tip."""

@final
class Client:
    """An operator client of a running ``selfmotion serve`` (iceoryx2, same machine).

    Args:
        timeout: how long to wait for the server and for each state, s (0 < timeout ≤ 3600).
        config: the server's configuration TOML file (for its service names and robot).
        config_toml: the same as text.

    Raises:
        selfmotion.errors.ServerTimeoutError: (a ``TimeoutError``) no server within ``timeout``."""

    def __new__(
        cls,
        timeout: float = 1.0,
        config: str | PathLike[str] | None = None,
        *,
        config_toml: str | None = None,
    ) -> Client: ...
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
    def client_id(self) -> int:
        """This client's id (the state's owner while it holds control)."""
    @property
    def dof(self) -> int:
        """Number of joints of the server's robot."""
    def close(self) -> None:
        """Gives control back and releases the shared-memory ports; later calls raise
        :class:`selfmotion.errors.IpcError`."""
    def __enter__(self) -> Client:
        """The client itself."""
    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> bool:
        """Closes the client; an exception in the block propagates."""

def read_log(
    path: str | PathLike[str], topics: Sequence[str] | None = None
) -> tuple[
    dict[str, tuple[npt.NDArray[np.int64], dict[str, FloatArray], dict[str, list[str | None]]]],
    dict[str, dict[str, str]],
    bool,
]:
    """Reads an MCAP recording (only ``topics`` if given): ``({topic: (log times ns, {column:
    values}, {text column: values})}, {metadata name: {key: value}}, truncated)``.
    :func:`selfmotion.read_log` builds DataFrames of it."""
def recording_schemas() -> dict[str, tuple[str, str]]:
    """The channels a recording has: ``{topic: (schema name, JSON schema text)}``."""
def trajectory_accuracy(
    path: ArrayLike, start: ArrayLike, end: ArrayLike, planes: int, tolerance: float
) -> tuple[float, FloatArray, FloatArray, list[int]]:
    """Trajectory accuracy of a (k, 3) path between two points: ``(TA m, barycentres (planes,
    3) with NaN rows for empty planes, per-plane errors (planes,), the empty planes)``."""
def completion_time(
    path: ArrayLike, times: ArrayLike, start: ArrayLike, end: ArrayLike, radius: float
) -> float | None:
    """Completion time, s: from the last moment the path leaves the start sphere (of
    ``radius``) to the first moment it is inside the end sphere; ``None`` if it never gets
    there."""
def effort_samples(positions: ArrayLike, times: ArrayLike, mass: float) -> FloatArray:
    """Work per sampling interval on a hand controller of ``mass`` kg moved along (k, 3)
    ``positions`` at ``times`` (the thesis' eq. 16), J."""
def van_der_laan(answers: ArrayLike) -> tuple[float, float]:
    """Van der Laan ``(usefulness, satisfaction)``, −2..+2, of nine answers coded +2 (the box
    next to the left word) … −2 as on the form; items 3, 6 and 8 are mirrored."""
def message_layouts() -> list[tuple[str, str, int, int, list[tuple[str, int, int]]]]:
    """[(rust name, iceoryx2 type name, size, align, [(field, offset, size)])]."""
def status_codes() -> dict[str, int]:
    """Status names and their wire numbers."""
def thesis_scenario() -> dict[str, object]:
    """The thesis' task: name, description, q_start, start, end, sphere_radius, hand_speed
    (radians, metres, m/s; ``start`` is the flange at ``q_start`` on the iiwa 7)."""
def main(argv: Sequence[str]) -> int:
    """Runs the ``selfmotion`` command line in this process (``argv[0]`` is the program name)
    and returns its exit code: the entry point of the ``selfmotion`` console script and of
    ``python -m selfmotion``. The real-time loop runs as in the binary, without the GIL."""

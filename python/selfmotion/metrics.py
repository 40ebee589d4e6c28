"""Task-performance and acceptance metrics of the thesis (§II-C-4 and appendix A).

All positions are metres in the robot's world frame, times seconds. The computations run in
Rust (``selfmotion-server``'s ``metrics`` module), the same code the server's demo uses.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from . import _native

__all__ = [
    "Acceptance",
    "TrajectoryAccuracy",
    "completion_time",
    "effort",
    "effort_samples",
    "mean_absolute_work",
    "trajectory_accuracy",
    "van_der_laan",
    "DEFAULT_CONTROLLER_MASS",
]

#: Mass of an HTC Vive / Valve Index hand controller, kg (≈ 0.2 kg; the thesis leaves m open).
DEFAULT_CONTROLLER_MASS = 0.2

ArrayLike = npt.ArrayLike


def _points(value: ArrayLike, name: str) -> npt.NDArray[np.float64]:
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu":
        raise TypeError(f"`{name}`: expected numbers, got dtype {arr.dtype}")
    arr = arr.astype(np.float64, copy=False)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"`{name}`: expected shape (n, 3), got {arr.shape}")
    return np.ascontiguousarray(arr)


def _vector(value: ArrayLike, name: str, size: int | None = None) -> npt.NDArray[np.float64]:
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu":
        raise TypeError(f"`{name}`: expected numbers, got dtype {arr.dtype}")
    arr = arr.astype(np.float64, copy=False)
    if arr.ndim != 1 or (size is not None and arr.shape[0] != size):
        want = f"({size},)" if size is not None else "(n,)"
        raise ValueError(f"`{name}`: expected shape {want}, got {arr.shape}")
    return np.ascontiguousarray(arr)


@dataclass(frozen=True)
class TrajectoryAccuracy:
    """Trajectory accuracy of one path (thesis eq. 15 / A.1).

    Attributes:
        value: TA, metres — the largest distance of a plane's barycentre from the trajectory,
            over the planes the path came near (0 if none).
        barycentres: ``(planes, 3)``; a row of NaN for a plane without path points.
        errors: ``(planes,)`` distance of each barycentre from the trajectory (NaN if empty).
        empty_planes: indices of the planes no path point came within ``tolerance`` of.
        plane_positions: ``(planes,)`` arc length of each plane along the trajectory, metres.
    """

    value: float
    barycentres: npt.NDArray[np.float64]
    errors: npt.NDArray[np.float64]
    empty_planes: list[int] = field(default_factory=list)
    plane_positions: npt.NDArray[np.float64] = field(
        default_factory=lambda: np.zeros(0, dtype=np.float64)
    )

    @property
    def complete(self) -> bool:
        """Whether every plane had path points."""
        return not self.empty_planes


def trajectory_accuracy(
    path: ArrayLike,
    start: ArrayLike,
    end: ArrayLike,
    planes: int = 30,
    tolerance: float = 0.005,
) -> TrajectoryAccuracy:
    """Trajectory accuracy of ``path`` (``(n, 3)``) against the straight trajectory start → end.

    ``planes`` normal planes at arc lengths ``i·L/(planes+1)``, i = 1..planes; each collects the
    path points within ±``tolerance`` of it (every pass through the plane contributes, so
    repeated passes are averaged), their mean is the barycentre, and TA is the largest distance
    of a barycentre from the trajectory line. Planes with no points are reported in
    ``empty_planes``, not silently dropped. The participant's TA is the mean over trials.

    Raises:
        ValueError: shapes; :class:`selfmotion.errors.MetricsError` for a degenerate trajectory,
        non-finite points or bad parameters.
    """
    p = _points(path, "path")
    s = _vector(start, "start", 3)
    e = _vector(end, "end", 3)
    if isinstance(planes, bool) or not isinstance(planes, (int, np.integer)):
        raise TypeError(f"`planes`: expected an int, got {type(planes).__name__}")
    if planes < 1:
        raise ValueError(f"`planes`: must be ≥ 1, got {planes}")
    value, bary, errors, empty = _native.trajectory_accuracy(p, s, e, int(planes), float(tolerance))
    length = float(np.linalg.norm(e - s))
    positions = np.arange(1, planes + 1, dtype=np.float64) * length / (planes + 1)
    return TrajectoryAccuracy(value, bary, errors, list(empty), positions)


def completion_time(
    path: ArrayLike,
    times: ArrayLike,
    start: ArrayLike,
    end: ArrayLike,
    radius: float,
) -> float | None:
    """Time from leaving the start sphere (its last exit before reaching the finish) to first
    entering the end sphere, both of ``radius``; ``None`` if the path never reaches the end."""
    p = _points(path, "path")
    t = _vector(times, "times", p.shape[0])
    return _native.completion_time(p, t, _vector(start, "start", 3), _vector(end, "end", 3), float(radius))


def effort_samples(
    device_positions: ArrayLike, times: ArrayLike, mass: float = DEFAULT_CONTROLLER_MASS
) -> npt.NDArray[np.float64]:
    """Absolute work per sampling interval on the right controller, ``|m·(Δv/Δt)·Δs|`` (eq. 16),
    joules; one value per sample from the third on (velocities from the positions)."""
    p = _points(device_positions, "device_positions")
    t = _vector(times, "times", p.shape[0])
    return _native.effort_samples(p, t, float(mass))


def effort(
    device_positions: ArrayLike, times: ArrayLike, mass: float = DEFAULT_CONTROLLER_MASS
) -> float:
    """Effort of a trial: ``Σ |m·(Δv/Δt)·Δs|`` over the right controller's path, joules (eq. 16)."""
    return float(np.sum(effort_samples(device_positions, times, mass)))


def mean_absolute_work(
    device_positions: ArrayLike, times: ArrayLike, mass: float = DEFAULT_CONTROLLER_MASS
) -> float:
    """The thesis' table value: the mean absolute work per sampling interval, joules (0 for a
    path of fewer than three samples)."""
    w = effort_samples(device_positions, times, mass)
    return float(np.mean(w)) if w.size else 0.0


@dataclass(frozen=True)
class Acceptance:
    """Van der Laan acceptance: usefulness and satisfaction on −2..+2 (scalars for one
    questionnaire, arrays for several)."""

    usefulness: float | npt.NDArray[np.float64]
    satisfaction: float | npt.NDArray[np.float64]


def van_der_laan(answers: ArrayLike) -> Acceptance:
    """Scores van der Laan questionnaires (van der Laan, Heino & de Waard 1997).

    ``answers`` is ``(9,)`` for one questionnaire or ``(n, 9)`` for several: each item's ticked
    box coded +2 (next to the left word) … −2 (next to the right word), as printed on the form
    (appendix E.3). Items 3, 6 and 8 ("Bad–Good", "Irritating–Likeable", "Undesirable–Desirable")
    are mirrored so that +2 is always positive. Usefulness = mean of items 1, 3, 5, 7, 9;
    satisfaction = mean of items 2, 4, 6, 8.
    """
    arr = np.asarray(answers)
    if arr.dtype.kind not in "fiu":
        raise TypeError(f"`answers`: expected numbers, got dtype {arr.dtype}")
    arr = arr.astype(np.float64)
    if arr.shape == (9,):
        u, s = _native.van_der_laan(arr)
        return Acceptance(u, s)
    if arr.ndim == 2 and arr.shape[1] == 9:
        scores = np.array([_native.van_der_laan(np.ascontiguousarray(row)) for row in arr])
        if scores.size == 0:
            scores = np.zeros((0, 2))
        return Acceptance(scores[:, 0].copy(), scores[:, 1].copy())
    raise ValueError(f"`answers`: expected shape (9,) or (n, 9), got {arr.shape}")

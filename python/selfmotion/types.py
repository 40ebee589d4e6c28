"""Type aliases of the ``selfmotion`` interface, for annotating code that uses it.

>>> from selfmotion.types import FloatArray, Mode
>>> def report(q: FloatArray, mode: Mode) -> str:
...     return f"{mode}: {q.shape[0]} joints"
"""

from collections.abc import Sequence
from typing import Literal, TypeAlias, Union

import numpy as np
import numpy.typing as npt

FloatArray: TypeAlias = npt.NDArray[np.float64]
"""A float64 numpy array (every array the package returns)."""

ArrayLike: TypeAlias = Union[npt.NDArray[np.generic], Sequence[float]]
"""What array arguments accept: a numpy array of any real dtype, or a sequence of numbers."""

Mode: TypeAlias = Literal["hold", "end_effector", "null_space"]
"""The controller mode of a :class:`selfmotion.State`."""

JointStatus: TypeAlias = Literal["ok", "near", "lower_limit", "upper_limit"]
"""A joint's limit status (:attr:`selfmotion.State.joint_status`)."""

BarColor: TypeAlias = Literal["green", "red", "magenta"]
"""A joint bar's colour (:attr:`selfmotion.Feedback.colors`)."""

Clearance: TypeAlias = Literal["clear", "near", "stopped", "contact"]
"""The clearance indicator (:attr:`selfmotion.State.clearance`)."""

Side: TypeAlias = Literal["left", "right"]
"""A hand controller."""

__all__ = ["ArrayLike", "BarColor", "Clearance", "FloatArray", "JointStatus", "Mode", "Side"]

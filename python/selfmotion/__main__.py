"""``python -m selfmotion`` and the ``selfmotion`` console script: the ``selfmotion`` command line
(``serve``, ``demo``, ``console``, ``probe``, ``robot-sim``, ``fri-sim``, ``info``), run in this
process by the extension module — the same code, real-time loop and exit codes as the binary
built by ``cargo``.

The operator console's page ships inside the wheel (``selfmotion/web``); it is used unless
``$SELFMOTION_WEB`` or ``--web`` names another.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path

from ._native import main as _run

PAGE = Path(__file__).resolve().parent / "web"
"""The console page bundled with the package (absent in a source checkout's editable use)."""


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the command line on ``argv`` (default: this process's arguments after the program
    name) and returns the exit code: 0 success, 1 failure, 2 bad arguments, 3 ``serve`` stopped
    but its recording failed."""
    args = list(sys.argv[1:] if argv is None else argv)
    if "SELFMOTION_WEB" not in os.environ and (PAGE / "index.html").is_file():
        os.environ["SELFMOTION_WEB"] = str(PAGE)
    return _run(["selfmotion", *args])


def entry() -> None:
    """The console script: exits with :func:`main`'s code."""
    sys.exit(main())


if __name__ == "__main__":
    entry()

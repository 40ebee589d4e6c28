"""``python -m selfmotion.export`` — recordings to other tools' formats.

``python -m selfmotion.export lerobot RECORDINGS… --fps 30 --out DIR`` writes a LeRobot v3
dataset, one episode per recording.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ..errors import SelfmotionError
from .lerobot import export_lerobot


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m selfmotion.export", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("lerobot", help="a LeRobot v3 dataset, one episode per recording")
    p.add_argument("recordings", nargs="+", help="MCAP recordings of this server (a trial or a demo condition each)")
    p.add_argument("--fps", type=int, default=30, help="frames per second (default 30)")
    p.add_argument("--out", required=True, help="output directory (new or empty)")
    p.add_argument("--task", default=None, help="task text of every episode (default: from the recordings' metadata)")
    p.add_argument("--robot-type", default=None, help="info.json robot_type (default: the URDF's robot name)")
    args = parser.parse_args(argv)
    try:
        result = export_lerobot(args.recordings, args.out, fps=args.fps, task=args.task, robot_type=args.robot_type)
    except (SelfmotionError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(f"wrote {result.root}: {result.episodes} episodes, {result.frames} frames at {result.fps} fps, {len(result.tasks)} tasks")
    return 0


if __name__ == "__main__":
    sys.exit(main())

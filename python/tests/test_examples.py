"""The Python examples in examples/python run and say what they should."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from helpers import ROOT

EXAMPLES = ROOT / "examples" / "python"


def run(script: str, *args: str, cwd: Path) -> str:
    done = subprocess.run([sys.executable, str(EXAMPLES / script), *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_offline_session_finishes_after_null_space_turns(tmp_path: Path) -> None:
    out = run("offline_session.py", cwd=tmp_path)
    assert "stalled, A6 at its limit" in out and "finished at" in out
    assert (tmp_path / "offline_session.mcap").exists()


def test_nullspace_tour_holds_the_flange(tmp_path: Path) -> None:
    out = run("nullspace_tour.py", cwd=tmp_path)
    rows = [line.split() for line in out.splitlines() if line.strip()[:1].isdigit()]
    assert len(rows) == 11
    assert all(float(r[5]) < 1.0 for r in rows), "flange within 1 mm along the self-motion"


def test_live_client_moves_the_arm(server: Path, tmp_path: Path) -> None:
    out = run("live_client.py", str(server), cwd=tmp_path)
    assert "flange moved" in out and "joint bars: A1" in out

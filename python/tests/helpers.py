"""Helpers shared by the tests: repository paths, random configurations, the server binary."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np

import selfmotion

ROOT = Path(__file__).resolve().parents[2]


def random_configs(kin: selfmotion.Kinematics, rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """Configurations strictly inside the limits (90 % of each range)."""
    lo, hi = kin.lower, kin.upper
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * 0.9
    return [mid + half * rng.uniform(-1, 1, kin.dof) for _ in range(n)]


def selfmotion_binary() -> Path:
    """The `selfmotion` binary: $SELFMOTION_BIN, or the newer of the workspace's debug/release
    builds (built here if neither exists)."""
    env = os.environ.get("SELFMOTION_BIN")
    if env:
        return Path(env)
    built = [ROOT / "target" / p / "selfmotion" for p in ("debug", "release")]
    built = [b for b in built if b.exists()]
    if built:
        return max(built, key=lambda b: b.stat().st_mtime)
    subprocess.run(["cargo", "build", "--locked", "--bin", "selfmotion"], cwd=ROOT, check=True)
    return ROOT / "target" / "debug" / "selfmotion"


def server_config(prefix: str, backend: str = "kinematic") -> str:
    """A server configuration on services unique to one test."""
    p = prefix
    return (
        f'backend = "{backend}"\n[loop]\nrealtime_priority = 0\nlock_memory = false\n'
        "overrun_budget_us = 20000.0\n"
        f'[services]\ninput = "{p}/input"\nstate = "{p}/state"\nfeedback = "{p}/feedback"\n'
        f'joint_command = "{p}/cmd"\njoint_state = "{p}/js"\nevent = "{p}/event"\n'
    )

#!/usr/bin/env python3
"""Python-side timings of the `selfmotion` package, printed as a table.

    .venv/bin/python benches/python_session.py

Baselines from the same run: numpy's SVD of the same 6×7 Jacobian (what a script would do by
hand), and real time (a control period is 1 ms). Medians of repeated batches; the machine is
shared, so read the ratios.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np

import selfmotion


def per_call(fn: Callable[[], object], n: int, repeats: int = 7) -> float:
    """Median seconds per call over `repeats` batches of `n` calls."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        times.append((time.perf_counter() - t0) / n)
    return statistics.median(times)


def main() -> None:
    kin = selfmotion.Kinematics.iiwa7()
    q = np.array([0.1, 0.6, -0.2, -1.2, 0.3, 0.9, 0.1])
    J = kin.jacobian(q)
    rows: list[tuple[str, float, str]] = []
    trials: list[tuple[str, float, float]] = []
    svd = per_call(lambda: np.linalg.svd(J, compute_uv=False), 20000)
    rows.append(("numpy SVD of J (6×7), baseline", svd * 1e6, "1.00×"))
    for name, fn in (
        ("Kinematics.fk", lambda: kin.fk(q)),
        ("Kinematics.jacobian", lambda: kin.jacobian(q)),
        ("Kinematics.singular_values", lambda: kin.singular_values(q)),
        ("Kinematics.nullspace", lambda: kin.nullspace(q)),
        ("Kinematics.group_vectors", lambda: kin.group_vectors(q)),
    ):
        t = per_call(fn, 20000)
        rows.append((name, t * 1e6, f"{t / svd:.2f}× numpy SVD"))

    hand = selfmotion.Hand(position=(0.3, -0.2, 1.0), trigger=1.0)
    for backend in ("kinematic", "rapier"):
        s = selfmotion.Session(backend=backend)
        s.step(right=hand, periods=10)
        one = per_call(lambda: s.step(right=hand), 2000, repeats=5)
        batch = per_call(lambda: s.step(right=hand, periods=1000), 3, repeats=5) / 1000
        rows.append((f"Session.step, {backend}, 1 period per call", one * 1e6, f"{1e-3 / one:.0f}× real time"))
        rows.append((f"Session.step, {backend}, 1000 periods per call", batch * 1e6, f"{1e-3 / batch:.0f}× real time"))
        trials.append((backend, one * 120_000, batch * 120_000))

    width = max(len(r[0]) for r in rows)
    print(f"{'what':<{width}}  {'median µs':>12}  ratio")
    print("-" * (width + 30))
    for name, us, ratio in rows:
        print(f"{name:<{width}}  {us:>12.2f}  {ratio}")
    print()
    for backend, per_period, batched in trials:
        print(f"a 2-minute 1 kHz trial on the {backend} arm: {per_period:.1f} s stepping period by period, "
              f"{batched:.1f} s in batches of 1000")


if __name__ == "__main__":
    main()

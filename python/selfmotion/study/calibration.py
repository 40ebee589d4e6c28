"""Calibration of the simulated participants against the thesis: simulate the whole study over
several seeds, analyse each exactly as a real study, and compare the medians across seeds with
the thesis' values (±2 standard errors), the hypotheses' significance rates and the preference.

Command line: ``python -m selfmotion.study calibrate --seeds 10 --jobs 2 --out calibration/``.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .analysis import Analysis, analyze
from .design import Design
from .simulate import simulate_study

__all__ = ["THESIS_TARGETS", "Calibration", "Target", "calibrate", "seed_summary"]


@dataclass(frozen=True)
class Target:
    """One calibration target: the median across seeds of ``key`` must lie in ``[low, high]``
    (for ``kind == "rate"``: the share of seeds where the condition holds must be ≥ ``low``)."""

    key: str
    label: str
    thesis: str
    low: float
    high: float
    kind: str = "median"


def _band(value: float, two_se: float) -> tuple[float, float]:
    return value - two_se, value + two_se


#: The thesis' group medians ± 2 SE, the effort ratio, the hypotheses and the preference.
THESIS_TARGETS: list[Target] = [
    Target("ta_ee", "trajectory accuracy EE, median (m)", ".057 ± .025", *_band(0.057, 0.025)),
    Target("ta_nv", "trajectory accuracy NV, median (m)", ".035 ± .005", *_band(0.035, 0.005)),
    Target("time_ee", "completion time EE, median (s)", "37.1 ± 7.2", *_band(37.1, 7.2)),
    Target("time_nv", "completion time NV, median (s)", "36.7 ± 4.7", *_band(36.7, 4.7)),
    Target("usefulness_ee", "usefulness EE, median", ".80 ± .39", *_band(0.80, 0.39)),
    Target("usefulness_nv", "usefulness NV, median", "1.20 ± .23", *_band(1.20, 0.23)),
    Target("satisfaction_ee", "satisfaction EE, median", ".50 ± .55", *_band(0.50, 0.55)),
    Target("satisfaction_nv", "satisfaction NV, median", "1.00 ± .32", *_band(1.00, 0.32)),
    Target("effort_ratio", "effort EE / NV, ratio of medians (absolute effort uncalibrated)", "1.5–3.5", 1.5, 3.5),
    Target("prefer_nv", "prefer the novel controller (%)", "81 % (target 65–90 %)", 65.0, 90.0),
    Target("h1", "H1 TA lower with NV: significant one-tailed", "yes (≥ 80 % of seeds)", 0.8, 1.0, "rate"),
    Target("h2", "H2 completion time: not significant two-tailed", "yes (≥ 80 % of seeds)", 0.8, 1.0, "rate"),
    Target("h3", "H3 effort lower with NV: significant one-tailed", "yes (≥ 80 % of seeds)", 0.8, 1.0, "rate"),
    Target("h4", "H4 usefulness higher with NV: significant one-tailed", "yes (≥ 80 % of seeds)", 0.8, 1.0, "rate"),
    Target("h5", "H5 satisfaction higher with NV: significant one-tailed", "yes (≥ 80 % of seeds)", 0.8, 1.0, "rate"),
]

#: Table III's metric label of each hypothesis, and whether it holds when p < α (else p ≥ α).
_HYPOTHESES = {
    "h1": ("Trajectory accuracy", True),
    "h2": ("Completion time", False),
    "h3": ("Effort", True),
    "h4": ("Usefulness", True),
    "h5": ("Satisfaction", True),
}
_MEDIANS = {
    "ta": "Trajectory accuracy",
    "time": "Completion time",
    "effort": "Effort",
    "usefulness": "Usefulness",
    "satisfaction": "Satisfaction",
}


def seed_summary(result: Analysis, alpha: float = 0.05) -> dict[str, float]:
    """The calibrated quantities of one analysed study: group medians (Table II), the primary
    tests' p-values and whether each hypothesis holds (Table III), the share preferring NV
    (Table IV) and the share of finished experimental trials per condition."""
    out: dict[str, float] = {}
    t2 = result.table2
    for short, label in _MEDIANS.items():
        for group in ("EE", "NV"):
            row = t2[(t2.metric.str.startswith(label)) & (t2.group == group)]
            out[f"{short}_{group.lower()}"] = float(row["median"].iloc[0]) if len(row) else math.nan
    out["effort_ratio"] = out["effort_ee"] / out["effort_nv"] if out["effort_nv"] > 0 else math.nan
    t3 = result.table3[result.table3.analysis == "primary"]
    for key, (label, when_significant) in _HYPOTHESES.items():
        row = t3[t3.metric.str.startswith(label)]
        p = float(row["wilcoxon_p"].iloc[0]) if len(row) and "wilcoxon_p" in row else math.nan
        out[f"{key}_p"] = p
        out[key] = float((p < alpha) == when_significant) if not math.isnan(p) else math.nan
    prefs = [r for r in result.table4.preferred if r in (1, 2, 1.0, 2.0)]
    out["prefer_nv"] = 100.0 * sum(1 for r in prefs if r == 2) / len(prefs) if prefs else math.nan
    exp = result.trials[result.trials.kind == "experimental"]
    for c, group in ((1, "ee"), (2, "nv")):
        sub = exp[exp.condition == c]
        out[f"finished_{group}"] = float(sub.completed.astype(bool).mean()) if len(sub) else math.nan
    return out


@dataclass
class Calibration:
    """What :func:`calibrate` produced: one row per seed, the comparison with the thesis, and the
    files written."""

    per_seed: pd.DataFrame
    table: pd.DataFrame
    files: list[Path]

    @property
    def matched(self) -> int:
        """How many targets the simulation meets."""
        return int(self.table.within.sum())


def _compare(per_seed: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for target in THESIS_TARGETS:
        values = per_seed[target.key].to_numpy(dtype=float)
        values = values[~np.isnan(values)]
        if target.kind == "rate":
            value = float(values.mean()) if values.size else math.nan
            spread = ""
        else:
            value = float(np.median(values)) if values.size else math.nan
            spread = f"{values.min():.4g} – {values.max():.4g}" if values.size else ""
        rows.append(
            {
                "quantity": target.label,
                "thesis": target.thesis,
                "simulated": value,
                "range over seeds": spread,
                "within": bool(target.low <= value <= target.high) if not math.isnan(value) else False,
            }
        )
    return pd.DataFrame(rows)


def _markdown(per_seed: pd.DataFrame, table: pd.DataFrame, design: Design, elapsed: float) -> str:
    def fmt(v: Any) -> str:
        if isinstance(v, (bool, np.bool_)):
            return "yes" if v else "**no**"
        if isinstance(v, float):
            return "—" if math.isnan(v) else f"{v:.4g}"
        return str(v)

    lines = [
        "# Calibration of the simulated participants against the thesis",
        "",
        f"{len(per_seed)} seeds × {design.participants} participants, {design.training_trials} training and "
        f"{design.experimental_trials} experimental trials per condition, {design.trial_time:g} s limit, "
        f"{design.backend} arm; {elapsed / 60:.1f} min. Medians across seeds of each seed's group median "
        "(rates: share of seeds); the thesis' values ± 2 SE.",
        "",
        "| quantity | thesis | simulated | range over seeds | within |",
        "|---|---|---|---|---|",
    ]
    for r in table.itertuples(index=False):
        lines.append("| " + " | ".join(fmt(v) for v in r) + " |")
    lines += ["", f"{int(table.within.sum())} of {len(table)} targets met.", "", "## Per seed", ""]
    cols = list(per_seed.columns)
    lines.append("| " + " | ".join(cols) + " |")
    lines.append("|" + "|".join("---" for _ in cols) + "|")
    for r in per_seed.itertuples(index=False):
        lines.append("| " + " | ".join(fmt(v) for v in r) + " |")
    return "\n".join(lines) + "\n"


class _Progress:
    """A progress bar with an ETA over every simulated participant of the calibration."""

    def __init__(self, total: int, stream: Any = None) -> None:
        self.total, self.done, self.start = total, 0, time.monotonic()
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def step(self, what: str) -> None:
        self.done += 1
        elapsed = time.monotonic() - self.start
        eta = elapsed / self.done * (self.total - self.done)
        width = 30
        filled = int(width * self.done / self.total)
        bar = "#" * filled + "." * (width - filled)
        line = f"[{bar}] {self.done}/{self.total} participants ({what}), {elapsed / 60:.1f} min, ETA {eta / 60:.1f} min"
        if self.tty:
            print("\r" + line, end="" if self.done < self.total else "\n", file=self.stream, flush=True)
        else:
            print(line, file=self.stream, flush=True)


def calibrate(
    out_dir: str | os.PathLike[str],
    seeds: int = 10,
    design: Design | None = None,
    jobs: int = 1,
    first_seed: int = 1,
    resume: bool = False,
    progress: Callable[[str], None] | None = None,
) -> Calibration:
    """Simulates and analyses the study for ``seeds`` seeds (``first_seed`` on) into
    ``out_dir/seed_NN/`` and writes ``calibration.md`` and ``calibration.csv`` (the comparison)
    and ``per_seed.csv``. ``resume`` reuses seeds whose summary is already on disk (from a run
    of the same design). ``progress`` (default: a bar with an ETA on stderr) hears of every
    participant."""
    if seeds < 1:
        raise ValueError(f"`seeds`: must be ≥ 1, got {seeds}")
    design = design if design is not None else Design()
    root = Path(out_dir)
    root.mkdir(parents=True, exist_ok=True)
    bar = _Progress(seeds * design.participants)
    tick = progress if progress is not None else bar.step
    t0 = time.monotonic()
    rows = []
    for k in range(first_seed, first_seed + seeds):
        seed_dir = root / f"seed_{k:02d}"
        summary_path = seed_dir / "summary.json"
        # A fresh copy per seed: simulate_study records the seed in the design it saves.
        d = replace(design)
        if resume and summary_path.exists():
            saved = json.loads(summary_path.read_text())
            if saved.get("design") == _design_key(d):
                rows.append({"seed": k, **saved["summary"]})
                for _ in range(design.participants):
                    tick(f"seed {k}, reused")
                continue

        def seed_tick(message: str, k: int = k) -> None:
            tick(f"seed {k}: {message}")

        simulate_study(d, seed_dir, seed=k, jobs=jobs, progress=seed_tick)
        summary = seed_summary(analyze(seed_dir))
        summary_path.write_text(json.dumps({"design": _design_key(d), "summary": summary}, indent=1))
        rows.append({"seed": k, **summary})
    per_seed = pd.DataFrame(rows)
    table = _compare(per_seed)
    files = [root / "per_seed.csv", root / "calibration.csv", root / "calibration.md"]
    per_seed.to_csv(files[0], index=False)
    table.to_csv(files[1], index=False)
    files[2].write_text(_markdown(per_seed, table, design, time.monotonic() - t0))
    return Calibration(per_seed, table, files)


def _design_key(design: Design) -> dict[str, Any]:
    return {
        "participants": design.participants,
        "training_trials": design.training_trials,
        "experimental_trials": design.experimental_trials,
        "trial_time": design.trial_time,
        "backend": design.backend,
    }

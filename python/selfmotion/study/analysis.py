"""Analysis of a study directory: per-trial metrics from the recordings, per-participant means,
the thesis' Tables II–IV (CSV and Markdown) and Figures 8–10 (PNG)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from .. import _native
from ..errors import StudyError
from ..logs import read_log, vector_column
from ..metrics import (
    completion_time,
    effort_samples,
    trajectory_accuracy,
    van_der_laan,
)
from ..stats import compare
from .design import CONDITIONS, Design, condition_order
from .questionnaire import read_answers, read_preferences, study_paths

__all__ = ["METRICS", "Analysis", "TrialMetrics", "analyze", "trial_metrics"]

#: (column, label, unit, alternative for EE vs NV) — the thesis' hypotheses: TA and effort
#: lower with NV (one-tailed), completion time equal (two-tailed), acceptance higher with NV.
METRICS: list[tuple[str, str, str, str]] = [
    ("trajectory_accuracy", "Trajectory accuracy", "m", "greater"),
    ("completion_time", "Completion time", "s", "two-sided"),
    ("effort", "Effort (mean abs work on the control device)", "J", "greater"),
    ("usefulness", "Usefulness (van der Laan)", "−2..2", "less"),
    ("satisfaction", "Satisfaction (van der Laan)", "−2..2", "less"),
]


#: Table III's test columns, as :meth:`selfmotion.stats.Comparison.as_dict` names them.
TABLE3_COLUMNS = [
    "ee_shapiro_p",
    "ee_shapiro_w",
    "nv_shapiro_p",
    "nv_shapiro_w",
    "levene_p",
    "levene_f",
    "wilcoxon_t",
    "wilcoxon_p",
    "z",
    "r",
]


@dataclass
class TrialMetrics:
    """Metrics of one recorded trial."""

    participant: int
    condition: int
    kind: str
    trial: int
    path: str
    trajectory_accuracy: float
    empty_planes: int
    completion_time: float | None
    completed: bool
    effort: float
    effort_total: float
    duration: float
    barycentres: npt.NDArray[np.float64] = field(repr=False)
    work_t: npt.NDArray[np.float64] = field(repr=False)
    work: npt.NDArray[np.float64] = field(repr=False)

    def row(self) -> dict[str, Any]:
        """The scalar fields, for ``trials.csv``."""
        return {
            "participant": self.participant,
            "condition": self.condition,
            "kind": self.kind,
            "trial": self.trial,
            "trajectory_accuracy": self.trajectory_accuracy,
            "empty_planes": self.empty_planes,
            "completion_time": self.completion_time if self.completion_time is not None else math.nan,
            "completed": self.completed,
            "effort": self.effort,
            "effort_total": self.effort_total,
            "duration": self.duration,
            "path": self.path,
        }


def _resample(t: npt.NDArray[np.float64], rate: float) -> npt.NDArray[np.int64]:
    """Indices of the samples closest to a ``rate`` Hz grid."""
    if t.size == 0:
        return np.zeros(0, dtype=np.int64)
    grid = np.arange(t[0], t[-1] + 0.5 / rate, 1.0 / rate)
    idx = np.unique(np.clip(np.searchsorted(t, grid), 0, t.size - 1))
    return idx.astype(np.int64)


def trial_metrics(path: str | os.PathLike[str], design: Design) -> TrialMetrics:
    """Reads one trial's recording and computes its metrics at the design's sample rate
    (the thesis sampled at 100 Hz): the flange path from forward kinematics of the measured
    joints, the right controller's path from the recorded inputs."""
    log = read_log(path, ["/state", "/input"])
    meta = log.session()
    try:
        participant = int(meta["participant"])
        condition = int(meta["condition"])
        kind = meta["kind"]
        index = int(meta["trial"])
    except (KeyError, ValueError):
        raise StudyError(f"{path}: no participant/condition/trial metadata") from None
    state, inputs = log.get("/state"), log.get("/input")
    if state is None or inputs is None or state.empty:
        raise StudyError(f"{path}: no /state or /input messages")
    robot = log.metadata.get("robot_description", {})
    if "robot_description" in robot:
        kin = _native.Kinematics.from_urdf_string(
            robot["robot_description"], base=robot.get("base_link", "link_0"), tip=robot.get("tip_link", "link_ee")
        )
    else:
        kin = _native.Kinematics.iiwa7()
    t = state["t"].to_numpy()
    keep = _resample(t, design.sample_rate)
    q = vector_column(state, "q", kin.dof)[keep]
    flange = np.array([kin.fk(np.ascontiguousarray(row))[:3, 3] for row in q])
    times = t[keep]
    sc = design.scenario
    ta = trajectory_accuracy(flange, sc.start, sc.end, planes=30, tolerance=0.005)
    ct = completion_time(flange, times, sc.start, sc.end, sc.sphere_radius)
    ti = inputs["t"].to_numpy()
    ik = _resample(ti, design.sample_rate)
    hand = vector_column(inputs, "right.position", 3)[ik]
    work = effort_samples(hand, ti[ik], design.controller_mass)
    return TrialMetrics(
        participant=participant,
        condition=condition,
        kind=kind,
        trial=index,
        path=str(path),
        trajectory_accuracy=ta.value,
        empty_planes=len(ta.empty_planes),
        completion_time=ct,
        completed=ct is not None,
        effort=float(np.mean(work)) if work.size else 0.0,
        effort_total=float(np.sum(work)),
        duration=float(times[-1] - times[0]) if times.size else 0.0,
        barycentres=ta.barycentres,
        work_t=ti[ik][2:] - ti[ik][0] if ik.size > 2 else np.zeros(0),
        work=work,
    )


@dataclass
class Analysis:
    """What :func:`analyze` produced."""

    trials: pd.DataFrame
    participants: pd.DataFrame
    table2: pd.DataFrame
    table3: pd.DataFrame
    table4: pd.DataFrame
    files: list[Path]


def _markdown(df: pd.DataFrame, title: str) -> str:
    def fmt(v: Any) -> str:
        if isinstance(v, float):
            if math.isnan(v):
                return "—"
            return f"{v:.4g}"
        return str(v)

    head = "| " + " | ".join(str(c) for c in df.columns) + " |"
    rule = "|" + "|".join("---" for _ in df.columns) + "|"
    rows = ["| " + " | ".join(fmt(v) for v in r) + " |" for r in df.itertuples(index=False)]
    return f"## {title}\n\n" + "\n".join([head, rule, *rows]) + "\n"


def _tables(participants: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    t2, t3 = [], []
    wide = participants.pivot(index="participant", columns="condition")
    for col, label, unit, alternative in METRICS:
        if col not in participants:
            continue
        ee = wide[col][1] if 1 in wide[col] else pd.Series(dtype=float)
        nv = wide[col][2] if 2 in wide[col] else pd.Series(dtype=float)
        for c, series in ((1, ee), (2, nv)):
            x = series.dropna().to_numpy(dtype=float)
            t2.append(
                {
                    "metric": label,
                    "unit": unit,
                    "group": CONDITIONS[c].short,
                    "N": int(x.size),
                    "median": float(np.median(x)) if x.size else math.nan,
                    "mean": float(np.mean(x)) if x.size else math.nan,
                    "sd": float(np.std(x, ddof=1)) if x.size > 1 else math.nan,
                }
            )
        pairs = pd.concat([ee, nv], axis=1).dropna()
        row: dict[str, Any] = {"metric": label, "alternative": f"EE {'>' if alternative == 'greater' else '<' if alternative == 'less' else '≠'} NV"}
        if len(pairs) >= 2:
            r = compare(pairs.iloc[:, 0], pairs.iloc[:, 1], alternative=alternative)  # type: ignore[arg-type]
            d = r.as_dict()
            row["N"] = r.n_pairs
            row.update({k: d[k] for k in TABLE3_COLUMNS})
        else:
            row.update(N=len(pairs))
        t3.append(row)
    return pd.DataFrame(t2), pd.DataFrame(t3)


def _figures(
    trials: list[TrialMetrics], participants: pd.DataFrame, design: Design, out: Path
) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    colors = {1: "tab:orange", 2: "tab:blue"}

    # Fig. 8: boxplots (a–e) and the acceptance graph (f).
    fig, axes = plt.subplots(2, 3, figsize=(13, 8))
    for ax, (col, label, unit, _), letter in zip(axes.flat, METRICS, "abcde"):
        data = [participants.loc[participants.condition == c, col].dropna().to_numpy() for c in (1, 2)]
        ax.boxplot(data, tick_labels=[CONDITIONS[1].short, CONDITIONS[2].short])
        ax.set_title(f"({letter}) {label}", fontsize=10)
        ax.set_ylabel(unit)
    ax = axes.flat[5]
    for c in (1, 2):
        sub = participants[participants.condition == c]
        ax.scatter(sub.usefulness, sub.satisfaction, c=colors[c], label=CONDITIONS[c].short, alpha=0.7)
        if len(sub):
            ax.scatter(sub.usefulness.mean(), sub.satisfaction.mean(), c=colors[c], marker="X", s=150, edgecolors="k")
    ax.axhline(0, color="grey", lw=0.8)
    ax.axvline(0, color="grey", lw=0.8)
    ax.set_xlim(-2.1, 2.1)
    ax.set_ylim(-2.1, 2.1)
    ax.set_xlabel("usefulness")
    ax.set_ylabel("satisfaction")
    ax.set_title("(f) user acceptance", fontsize=10)
    ax.legend()
    fig.tight_layout()
    files.append(out / "fig8_boxplots.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    # Fig. 9: XY barycentre paths of every experimental trial, per group.
    sc = design.scenario
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5), sharex=True, sharey=True)
    for ax, c in zip(axes, (1, 2)):
        for tm in trials:
            if tm.condition == c and tm.kind == "experimental":
                b = tm.barycentres
                ax.plot(b[:, 0], b[:, 1], "-", color=colors[c], alpha=0.35, lw=1)
        ax.plot([sc.start[0], sc.end[0]], [sc.start[1], sc.end[1]], "k--", lw=1.5, label="trajectory")
        ax.add_patch(plt.Circle((sc.start[0], sc.start[1]), sc.sphere_radius, color="green", alpha=0.6))
        ax.add_patch(plt.Circle((sc.end[0], sc.end[1]), sc.sphere_radius, color="red", alpha=0.6))
        ax.set_title(f"{CONDITIONS[c].label}: barycentres (XY)")
        ax.set_xlabel("x (m)")
        ax.set_aspect("equal", adjustable="box")
        ax.legend(loc="best")
    axes[0].set_ylabel("y (m)")
    fig.tight_layout()
    files.append(out / "fig9_barycentres.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    # Fig. 10: work on the control device over time, every experimental trial, per group.
    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True, sharey=True)
    for ax, c in zip(axes, (1, 2)):
        for tm in trials:
            if tm.condition == c and tm.kind == "experimental" and tm.work.size:
                ax.plot(tm.work_t, tm.work, color=colors[c], alpha=0.25, lw=0.6)
        ax.set_title(f"{CONDITIONS[c].label}: work on the control device")
        ax.set_ylabel("W (J)")
        ax.set_yscale("symlog", linthresh=1e-6)
    axes[1].set_xlabel("time in trial (s)")
    fig.tight_layout()
    files.append(out / "fig10_work.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return files


def analyze(study_dir: str | os.PathLike[str], out: str | os.PathLike[str] | None = None) -> Analysis:
    """Analyses a study directory (``study.json``, ``p*/c*_*.mcap``, ``questionnaire.csv``,
    ``preference.csv``) and writes ``trials.csv``, ``participants.csv``, ``table2``–``table4``
    (``.csv`` and ``.md``) and ``fig8_boxplots.png``, ``fig9_barycentres.png``,
    ``fig10_work.png`` to ``out`` (default: the study directory).

    Per participant and condition, TA and effort are the means over the experimental trials and
    completion time the mean over the completed ones (NaN if none completed; such participants
    drop out of that metric's paired test, and N says so).
    """
    root = Path(study_dir)
    design = Design.load(root)
    dest = Path(out) if out is not None else root
    dest.mkdir(parents=True, exist_ok=True)
    recordings = sorted(root.glob("p*/c*_*.mcap"))
    if not recordings:
        raise StudyError(f"{root}: no recordings (p*/c*_*.mcap)")
    trials = [trial_metrics(p, design) for p in recordings]
    trials_df = pd.DataFrame([t.row() for t in trials]).sort_values(["participant", "condition", "kind", "trial"])
    exp = trials_df[trials_df.kind == "experimental"]
    participants = (
        exp.groupby(["participant", "condition"])
        .agg(
            trajectory_accuracy=("trajectory_accuracy", "mean"),
            completion_time=("completion_time", "mean"),
            effort=("effort", "mean"),
            completed=("completed", "mean"),
            trials=("trial", "count"),
        )
        .reset_index()
    )
    q_path, p_path = study_paths(root)
    answers = read_answers(q_path) if q_path.exists() else []
    scores = {
        (a.participant, a.condition): van_der_laan(np.array(a.items, dtype=float)) for a in answers
    }
    participants["usefulness"] = [
        float(scores[(p, c)].usefulness) if (p, c) in scores else math.nan
        for p, c in zip(participants.participant, participants.condition)
    ]
    participants["satisfaction"] = [
        float(scores[(p, c)].satisfaction) if (p, c) in scores else math.nan
        for p, c in zip(participants.participant, participants.condition)
    ]
    table2, table3 = _tables(participants)
    prefs = read_preferences(p_path) if p_path.exists() else {}
    rows = [
        {
            "participant": p,
            "first": condition_order(p)[0],
            "second": condition_order(p)[1],
            "preferred": prefs.get(p, math.nan),
        }
        for p in sorted(set(participants.participant))
    ]
    n_pref = sum(1 for r in rows if r["preferred"] in (1, 2))
    for c in (1, 2):
        count = sum(1 for r in rows if r["preferred"] == c)
        rows.append(
            {
                "participant": f"total {CONDITIONS[c].short}",
                "first": "",
                "second": "",
                "preferred": f"{count} ({100.0 * count / n_pref:.0f} %)" if n_pref else "—",
            }
        )
    table4 = pd.DataFrame(rows)

    files = []
    for name, df in (("trials", trials_df), ("participants", participants)):
        files.append(dest / f"{name}.csv")
        df.to_csv(files[-1], index=False)
    titles = {
        "table2": "Table II — group statistics (per participant: mean over experimental trials)",
        "table3": "Table III — normality, homogeneity of variance and Wilcoxon signed-rank tests",
        "table4": "Table IV — condition order and preferred controller",
    }
    for name, df in (("table2", table2), ("table3", table3), ("table4", table4)):
        files.append(dest / f"{name}.csv")
        df.to_csv(files[-1], index=False)
        files.append(dest / f"{name}.md")
        files[-1].write_text(_markdown(df, titles[name]))
    files += _figures(trials, participants, design, dest)
    return Analysis(trials_df, participants, table2, table3, table4, files)

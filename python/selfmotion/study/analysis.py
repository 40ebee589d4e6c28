"""Analysis of a study directory: per-trial metrics from the recordings, per-participant means,
the thesis' Tables II–IV (CSV and Markdown) and Figures 8–10 (PNG)."""

from __future__ import annotations

import math
import os
import re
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
from ..stats import bootstrap_ci, compare, cronbach_alpha, tost
from .design import CONDITIONS, Design, condition_order
from .questionnaire import read_answers, read_preferences, study_paths
from .records import Manifest

__all__ = ["METRICS", "UNFINISHED_RULES", "Analysis", "TrialMetrics", "analyze", "check_study", "trial_metrics"]

#: How trials that never reached the red sphere enter the per-participant values:
#: ``"exclude"`` (default) leaves them out and counts them; ``"worst_case"`` scores them with the
#: worst value any finished experimental trial of the study reached (TA, effort) and the time
#: limit (completion time); ``"include"`` averages them as they are (biased: an unfinished path
#: never reaches the planes after the stall, so its TA looks good).
UNFINISHED_RULES = ("exclude", "worst_case", "include")

#: Van der Laan items whose positive word is on the left (scored mirrored).
VAN_DER_LAAN_MIRRORED = (3, 6, 8)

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
    """Indices of the samples closest to a ``rate`` Hz grid (each grid point takes the nearer of
    its two neighbouring samples; a sample nearest to two grid points is kept once)."""
    if t.size == 0:
        return np.zeros(0, dtype=np.int64)
    grid = np.arange(t[0], t[-1] + 0.5 / rate, 1.0 / rate)
    after = np.clip(np.searchsorted(t, grid), 0, t.size - 1)
    before = np.clip(after - 1, 0, t.size - 1)
    nearer = np.where(np.abs(t[before] - grid) <= np.abs(t[after] - grid), before, after)
    return np.unique(nearer).astype(np.int64)


def _tracked_hand(
    inputs: pd.DataFrame, rate: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """The right controller's times and positions, resampled at ``rate`` Hz, without the
    untracked samples (a controller out of view, the zeros before its first pose): they are no
    hand motion and would add a jump to the effort."""
    if "right.tracked" in inputs:
        inputs = inputs[inputs["right.tracked"].to_numpy() != 0]
    t = inputs["t"].to_numpy(dtype=np.float64)
    keep = _resample(t, rate)
    return t[keep], vector_column(inputs, "right.position", 3)[keep]


def trial_metrics(path: str | os.PathLike[str], design: Design) -> TrialMetrics:
    """Reads one trial's recording and computes its metrics at the design's sample rate
    (the thesis sampled at 100 Hz): the flange path from forward kinematics of the measured
    joints, the right controller's path from the recorded inputs."""
    log = read_log(path, ["/state", "/input"])
    if log.truncated:
        raise StudyError(f"{path}: truncated (no MCAP footer): the recording did not finish")
    meta = log.session()
    try:
        participant = int(meta["participant"])
        condition = int(meta["condition"])
        kind = meta["kind"]
        index = int(meta["trial"])
    except (KeyError, ValueError):
        raise StudyError(f"{path}: no participant/condition/trial metadata") from None
    named = _TRIAL_FILE.search(Path(path).as_posix())
    if named is not None and (int(named.group(1)), int(named.group(2)), named.group(3), int(named.group(4))) != (
        participant, condition, kind, index
    ):
        raise StudyError(
            f"{path}: metadata participant={participant} condition={condition} kind={kind} "
            f"trial={index} does not match the file name"
        )
    state, inputs = log.get("/state"), log.get("/input")
    if state is None or state.empty:
        raise StudyError(f"{path}: no /state messages")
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
    if inputs is None or inputs.empty:
        # Nobody moved the controller (or it was never tracked): no work on it.
        ti, work = np.zeros(0), np.zeros(0)
    else:
        ti, hand = _tracked_hand(inputs, design.sample_rate)
        work = effort_samples(hand, ti, design.controller_mass)
    ik = np.arange(ti.size)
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
        work_t=ti[2:] - ti[0] if ik.size > 2 else np.zeros(0),
        work=work,
    )


@dataclass
class Analysis:
    """What :func:`analyze` produced: the trials, the per-participant values under the chosen
    rule, Tables II–IV, the order (carry-over) check, the questionnaire's reliability, and the
    files written."""

    trials: pd.DataFrame
    participants: pd.DataFrame
    table2: pd.DataFrame
    table3: pd.DataFrame
    table4: pd.DataFrame
    files: list[Path]
    order: pd.DataFrame = field(default_factory=pd.DataFrame)
    reliability: pd.DataFrame = field(default_factory=pd.DataFrame)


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


def _per_participant(exp: pd.DataFrame, rule: str, time_limit: float) -> pd.DataFrame:
    """Per participant and condition: TA, completion time and effort under ``rule`` (see
    :data:`UNFINISHED_RULES`), with the counts of trials and of unfinished ones."""
    frame = exp.copy()
    done = frame.completed.astype(bool)
    if rule == "exclude":
        for col in ("trajectory_accuracy", "effort", "completion_time"):
            frame.loc[~done, col] = math.nan
    elif rule == "worst_case":
        finished = frame[done]
        worst_ta = float(finished.trajectory_accuracy.max()) if len(finished) else math.nan
        worst_effort = float(finished.effort.max()) if len(finished) else math.nan
        frame.loc[~done, "trajectory_accuracy"] = worst_ta
        frame.loc[~done, "effort"] = np.maximum(frame.loc[~done, "effort"], worst_effort)
        frame.loc[~done, "completion_time"] = time_limit
    out = (
        frame.groupby(["participant", "condition"])
        .agg(
            trajectory_accuracy=("trajectory_accuracy", "mean"),
            completion_time=("completion_time", "mean"),
            effort=("effort", "mean"),
            completed=("completed", "mean"),
            trials=("trial", "count"),
        )
        .reset_index()
    )
    unfinished = exp.assign(u=~exp.completed.astype(bool)).groupby(["participant", "condition"]).u.sum()
    out["unfinished"] = [int(unfinished.get((p, c), 0)) for p, c in zip(out.participant, out.condition)]
    return out


def _pairs(participants: pd.DataFrame, col: str) -> pd.DataFrame:
    wide = participants.pivot(index="participant", columns="condition")[col]
    ee = wide[1] if 1 in wide else pd.Series(dtype=float)
    nv = wide[2] if 2 in wide else pd.Series(dtype=float)
    return pd.concat([ee.rename("ee"), nv.rename("nv")], axis=1)


def _tables(
    participants: pd.DataFrame,
    convention: str,
    margin: float,
    sensitivity: pd.DataFrame | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    t2, t3 = [], []
    for col, label, unit, alternative in METRICS:
        if col not in participants:
            continue
        pairs = _pairs(participants, col)
        for c, key in ((1, "ee"), (2, "nv")):
            x = pairs[key].dropna().to_numpy(dtype=float)
            sub = participants[participants.condition == c]
            excluded = int(sub.unfinished.sum()) if "unfinished" in sub and col in TRIAL_METRICS else 0
            missing = int(pairs[key].isna().sum())
            t2.append(
                {
                    "metric": label,
                    "unit": unit,
                    "group": CONDITIONS[c].short,
                    "N": int(x.size),
                    "median": float(np.median(x)) if x.size else math.nan,
                    "mean": float(np.mean(x)) if x.size else math.nan,
                    "sd": float(np.std(x, ddof=1)) if x.size > 1 else math.nan,
                    "excluded_trials": excluded,
                    "participants_without_value": missing,
                }
            )
        t3.append(_test_row(pairs.dropna(), label, alternative, convention, margin if col == "completion_time" else None))
        if sensitivity is not None and col in TRIAL_METRICS:
            row = _test_row(_pairs(sensitivity, col).dropna(), label, alternative, convention, None)
            row["analysis"] = "worst-case sensitivity"
            t3.append(row)
    return pd.DataFrame(t2), pd.DataFrame(t3)


#: The metrics computed per trial (and so subject to the unfinished-trial rule).
TRIAL_METRICS = ("trajectory_accuracy", "completion_time", "effort")


def _test_row(
    pairs: pd.DataFrame, label: str, alternative: str, convention: str, margin: float | None
) -> dict[str, Any]:
    sign = ">" if alternative == "greater" else "<" if alternative == "less" else "≠"
    row: dict[str, Any] = {"metric": label, "analysis": "primary", "alternative": f"EE {sign} NV"}
    if len(pairs) >= 2:
        a, b = pairs.ee.to_numpy(dtype=float), pairs.nv.to_numpy(dtype=float)
        r = compare(a, b, alternative=alternative, convention=convention)  # type: ignore[arg-type]
        d = r.as_dict()
        row["N"] = r.n_pairs
        row.update({k: d[k] for k in TABLE3_COLUMNS})
        row["wilcoxon_method"] = r.method
        ci = bootstrap_ci(a, b)
        row["ee_median_ci"] = "[{:.4g}, {:.4g}]".format(*ci["median_a"])
        row["nv_median_ci"] = "[{:.4g}, {:.4g}]".format(*ci["median_b"])
        row["r_ci"] = "[{:.3f}, {:.3f}]".format(*ci["r"])
        if margin is not None:
            eq = tost(a, b, margin, convention=convention)  # type: ignore[arg-type]
            row["tost_margin"] = margin
            row["tost_p"] = eq.p
            row["equivalent"] = eq.equivalent
    else:
        row.update(N=len(pairs))
    return row


def _order_check(participants: pd.DataFrame) -> pd.DataFrame:
    """Carry-over: does the EE − NV difference depend on the order (EE first vs NV first)?
    Mann–Whitney U, two-sided, per metric."""
    from scipy import stats as st

    rows = []
    for col, label, _, _ in METRICS:
        if col not in participants:
            continue
        pairs = _pairs(participants, col).dropna()
        first = np.array([condition_order(int(p))[0] for p in pairs.index])
        diff = (pairs.ee - pairs.nv).to_numpy(dtype=float)
        ab, ba = diff[first == 1], diff[first == 2]
        row: dict[str, Any] = {"metric": label, "N_ee_first": int(ab.size), "N_nv_first": int(ba.size)}
        row["median_diff_ee_first"] = float(np.median(ab)) if ab.size else math.nan
        row["median_diff_nv_first"] = float(np.median(ba)) if ba.size else math.nan
        if ab.size >= 1 and ba.size >= 1 and np.ptp(np.concatenate([ab, ba])) > 0:
            u = st.mannwhitneyu(ab, ba, alternative="two-sided")
            row["mann_whitney_u"], row["p"] = float(u.statistic), float(u.pvalue)
        else:
            row["mann_whitney_u"], row["p"] = math.nan, math.nan
        rows.append(row)
    return pd.DataFrame(rows)


def _reliability(answers: list[Any]) -> pd.DataFrame:
    """Cronbach's α of the van der Laan usefulness (items 1, 3, 5, 7, 9) and satisfaction
    (2, 4, 6, 8) scales, per condition, on the mirrored item scores."""
    rows = []
    for c in (1, 2):
        items = np.array([a.items for a in answers if a.condition == c], dtype=float).reshape(-1, 9)
        scored = items * np.array([-1.0 if i + 1 in VAN_DER_LAAN_MIRRORED else 1.0 for i in range(9)])
        for scale, cols in (("usefulness", [0, 2, 4, 6, 8]), ("satisfaction", [1, 3, 5, 7])):
            rows.append(
                {
                    "group": CONDITIONS[c].short,
                    "scale": scale,
                    "N": int(scored.shape[0]),
                    "cronbach_alpha": cronbach_alpha(scored[:, cols]) if scored.shape[0] else math.nan,
                }
            )
    return pd.DataFrame(rows)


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


_TRIAL_FILE = re.compile(r"p(\d+)/c([12])_(training|experimental)_(\d+)\.mcap$")


def check_study(root: Path, design: Design) -> list[str]:
    """What is wrong with a study directory, without reading the recordings (:func:`analyze`
    adds what reading them finds: a truncated recording, metadata that does not match its file
    name): per participant with any data, a missing experimental recording or questionnaire,
    files changed since the manifest recorded them, recordings the manifest does not list."""
    problems: list[str] = []
    manifest = Manifest.load(root)
    listed = set(manifest.trials) | {r.file for v in manifest.versions.values() for r in v}
    problems += manifest.verify(root)
    q_path = study_paths(root)[0]
    answers = {(a.participant, a.condition) for a in read_answers(q_path)} if q_path.exists() else set()
    seen: set[int] = set()
    for path in sorted(root.glob("p*/c*_*.mcap")):
        rel = str(path.relative_to(root))
        if re.search(r"\.v\d+\.mcap$", rel):
            continue
        m = _TRIAL_FILE.search(rel)
        if m is None:
            problems.append(f"{rel}: not a trial file name")
            continue
        seen.add(int(m.group(1)))
        if manifest.trials and rel not in listed:
            problems.append(f"{rel}: not in the manifest")
    for p in sorted(seen):
        if p > design.participants:
            problems.append(f"p{p:02d}: participant {p} is not in the design (1..{design.participants})")
        for c in (1, 2):
            for i in range(1, design.experimental_trials + 1):
                if not (root / f"p{p:02d}" / f"c{c}_experimental_{i}.mcap").exists():
                    problems.append(f"p{p:02d}: c{c}_experimental_{i}.mcap missing ({design.experimental_trials} experimental trials per condition)")
            if (p, c) not in answers:
                problems.append(f"p{p:02d}: no questionnaire for condition {c}")
    return problems


def analyze(
    study_dir: str | os.PathLike[str],
    out: str | os.PathLike[str] | None = None,
    unfinished: str = "exclude",
    convention: str = "matlab",
    allow_incomplete: bool = False,
) -> Analysis:
    """Analyses a study directory (``study.json``, ``p*/c*_*.mcap``, ``questionnaire.csv``,
    ``preference.csv``) and writes ``trials.csv``, ``participants.csv``, ``table2``–``table4``,
    ``table5_order`` and ``table6_reliability`` (``.csv`` and ``.md``) and ``fig8_boxplots.png``,
    ``fig9_barycentres.png``, ``fig10_work.png`` to ``out`` (default: the study directory).

    Per participant and condition, TA, completion time and effort are the means over the
    experimental trials under the ``unfinished`` rule (:data:`UNFINISHED_RULES`; default: trials
    that never reached the red sphere are excluded and counted in Table II). A participant
    without a value drops out of that metric's paired test, and N says so. When a trial is
    unfinished, Table III adds a worst-case sensitivity row for each per-trial metric. The tests
    follow ``convention`` (``"matlab"``, as the thesis, or ``"scipy"``; see
    :mod:`selfmotion.stats`); completion time (hypothesis 2, "no difference") is also tested for
    equivalence within ``±design.equivalence_margin`` (TOST); medians and r get bootstrap 95 %
    intervals.

    An inconsistent directory (:func:`check_study`) is refused with the list of problems, unless
    ``allow_incomplete``: then the problems go to ``problems.md`` and unreadable recordings are
    left out.
    """
    if unfinished not in UNFINISHED_RULES:
        raise ValueError(f"`unfinished`: expected one of {UNFINISHED_RULES}, got {unfinished!r}")
    if convention not in ("matlab", "scipy"):
        raise ValueError(f"`convention`: expected 'matlab' or 'scipy', got {convention!r}")
    root = Path(study_dir)
    design = Design.load(root)
    dest = Path(out) if out is not None else root
    dest.mkdir(parents=True, exist_ok=True)
    recordings = [p for p in sorted(root.glob("p*/c*_*.mcap")) if ".v" not in p.stem]
    if not recordings:
        raise StudyError(f"{root}: no recordings (p*/c*_*.mcap)")
    problems = check_study(root, design)
    trials = []
    for p in recordings:
        try:
            trials.append(trial_metrics(p, design))
        except StudyError as e:
            problems.append(str(e))
    if problems and not allow_incomplete:
        listing = "\n  ".join(problems)
        raise StudyError(f"{root}: the study directory is inconsistent (allow_incomplete / --allow-incomplete to analyse it anyway):\n  {listing}")
    if not trials:
        raise StudyError(f"{root}: no recording could be analysed")
    trials_df = pd.DataFrame([t.row() for t in trials]).sort_values(["participant", "condition", "kind", "trial"])
    exp = trials_df[trials_df.kind == "experimental"]
    participants = _per_participant(exp, unfinished, design.trial_time)
    any_unfinished = not bool(exp.completed.astype(bool).all())
    sensitivity = (
        _per_participant(exp, "worst_case", design.trial_time)
        if any_unfinished and unfinished != "worst_case"
        else None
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
    if sensitivity is not None:
        for col in ("usefulness", "satisfaction"):
            sensitivity[col] = participants[col].to_numpy()
    table2, table3 = _tables(participants, convention, design.equivalence_margin, sensitivity)
    order = _order_check(participants)
    reliability = _reliability(answers)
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
    if problems:
        files.append(dest / "problems.md")
        files[-1].write_text("# Problems found in the study directory\n\n" + "".join(f"- {p}\n" for p in problems))
    for name, df in (("trials", trials_df), ("participants", participants)):
        files.append(dest / f"{name}.csv")
        df.to_csv(files[-1], index=False)
    rule = {
        "exclude": "unfinished trials excluded",
        "worst_case": "unfinished trials at the worst case",
        "include": "unfinished trials included as they are",
    }[unfinished]
    titles = {
        "table2": f"Table II — group statistics (per participant: mean over experimental trials; {rule})",
        "table3": f"Table III — normality, homogeneity of variance and Wilcoxon signed-rank tests ({convention} convention)",
        "table4": "Table IV — condition order and preferred controller",
        "table5_order": "Order check — EE − NV by condition order (Mann–Whitney U, two-sided)",
        "table6_reliability": "Reliability — Cronbach's α of the van der Laan scales",
    }
    for name, df in (
        ("table2", table2),
        ("table3", table3),
        ("table4", table4),
        ("table5_order", order),
        ("table6_reliability", reliability),
    ):
        files.append(dest / f"{name}.csv")
        df.to_csv(files[-1], index=False)
        files.append(dest / f"{name}.md")
        files[-1].write_text(_markdown(df, titles[name]))
    files += _figures(trials, participants, design, dest)
    return Analysis(trials_df, participants, table2, table3, table4, files, order, reliability)

"""Van der Laan questionnaires and controller preference: entered at the prompt, read from CSV,
or (for simulated participants) modelled; stored as ``questionnaire.csv`` and ``preference.csv``
in the study directory."""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from ..errors import StudyError

__all__ = [
    "ITEMS",
    "Answers",
    "prompt_answers",
    "prompt_preference",
    "read_answers",
    "read_preferences",
    "write_answers",
    "write_preferences",
]

#: The nine scales of appendix E.3, (left word, right word); +2 is the box next to the left word.
ITEMS: list[tuple[str, str]] = [
    ("Useful", "Useless"),
    ("Pleasant", "Unpleasant"),
    ("Bad", "Good"),
    ("Nice", "Annoying"),
    ("Effective", "Superfluous"),
    ("Irritating", "Likeable"),
    ("Assisting", "Worthless"),
    ("Undesirable", "Desirable"),
    ("Raising Alertness", "Sleep-inducing"),
]

FIELDS = ["participant", "condition"] + [f"q{i}" for i in range(1, 10)]


@dataclass(frozen=True)
class Answers:
    """One filled-in questionnaire: nine answers coded +2 (left word) … −2 (right word)."""

    participant: int
    condition: int
    items: tuple[int, int, int, int, int, int, int, int, int]

    def __post_init__(self) -> None:
        if len(self.items) != 9:
            raise StudyError(f"participant {self.participant}: 9 answers needed, got {len(self.items)}")
        for i, a in enumerate(self.items, 1):
            if a not in (-2, -1, 0, 1, 2):
                raise StudyError(
                    f"participant {self.participant}, condition {self.condition}: item {i} = {a} is not in −2..+2"
                )


def _int(value: str, what: str, where: str) -> int:
    try:
        return int(value.strip())
    except (ValueError, AttributeError):
        raise StudyError(f"{where}: {what} {value!r} is not an integer") from None


def read_answers(path: str | os.PathLike[str]) -> list[Answers]:
    """Reads questionnaires: columns ``participant, condition, q1 … q9``."""
    out = []
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in FIELDS if c not in (reader.fieldnames or [])]
        if missing:
            raise StudyError(f"{path}: missing columns {missing}")
        for n, row in enumerate(reader, 2):
            where = f"{path}:{n}"
            items = tuple(_int(row[f"q{i}"], f"q{i}", where) for i in range(1, 10))
            out.append(
                Answers(
                    _int(row["participant"], "participant", where),
                    _int(row["condition"], "condition", where),
                    items,  # type: ignore[arg-type]
                )
            )
    return out


def write_answers(path: str | os.PathLike[str], answers: Iterable[Answers]) -> None:
    """Writes questionnaires in the :func:`read_answers` format (atomically: a crash leaves the
    previous file, never half of it)."""
    from .records import atomic_write

    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(FIELDS)
    for a in sorted(answers, key=lambda a: (a.participant, a.condition)):
        w.writerow([a.participant, a.condition, *a.items])
    atomic_write(Path(path), buf.getvalue())


def read_preferences(path: str | os.PathLike[str]) -> dict[int, int]:
    """Reads ``participant, preferred`` (1 or 2)."""
    out: dict[int, int] = {}
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if not {"participant", "preferred"} <= set(reader.fieldnames or []):
            raise StudyError(f"{path}: needs columns participant, preferred")
        for n, row in enumerate(reader, 2):
            where = f"{path}:{n}"
            p = _int(row["participant"], "participant", where)
            c = _int(row["preferred"], "preferred", where)
            if c not in (1, 2):
                raise StudyError(f"{where}: preferred must be 1 or 2, got {c}")
            out[p] = c
    return out


def write_preferences(path: str | os.PathLike[str], preferences: dict[int, int]) -> None:
    """Writes ``participant, preferred`` (atomically)."""
    from .records import atomic_write

    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["participant", "preferred"])
    for p in sorted(preferences):
        w.writerow([p, preferences[p]])
    atomic_write(Path(path), buf.getvalue())


def prompt_answers(
    participant: int, condition: int, ask: Callable[[str], str] = input
) -> Answers:
    """Asks the nine items at the prompt (answers −2..2, repeated until valid)."""
    items = []
    for i, (left, right) in enumerate(ITEMS, 1):
        while True:
            raw = ask(f"  {i}. {left} (+2) … (−2) {right}: ")
            try:
                v = int(raw.strip())
            except ValueError:
                continue
            if -2 <= v <= 2:
                items.append(v)
                break
    return Answers(participant, condition, tuple(items))  # type: ignore[arg-type]


def prompt_preference(participant: int, ask: Callable[[str], str] = input) -> int:
    """Asks which controller the participant preferred (1 or 2)."""
    while True:
        raw = ask(f"participant {participant}: preferred controller (1 = end-effector, 2 = novel): ").strip()
        if raw in ("1", "2"):
            return int(raw)


def study_paths(study_dir: str | os.PathLike[str]) -> tuple[Path, Path]:
    """``questionnaire.csv`` and ``preference.csv`` of a study."""
    d = Path(study_dir)
    return d / "questionnaire.csv", d / "preference.csv"

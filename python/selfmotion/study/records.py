"""What a study directory keeps besides the recordings: the manifest (every trial's outcome,
times, size and SHA-256, every earlier version), the pseudonymous participant records (age,
gender, handedness, VR experience, consent) and, in a separate directory, the key from
pseudonym to person.

Nothing here ever overwrites a recording: an earlier version of a trial is renamed
(``c1_training_1.v1.mcap``) and stays listed in the manifest. Every file is written atomically
(a temporary file, then a rename), so a crash leaves the previous content, never half of it.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import re
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from datetime import date
from pathlib import Path
from typing import Any

from ..errors import StudyError

__all__ = [
    "OUTCOMES",
    "Manifest",
    "Profile",
    "TrialRecord",
    "atomic_write",
    "next_version",
    "read_profiles",
    "save_key",
    "save_profile",
    "sha256",
]

#: How a trial ended: the flange reached the red sphere; the time limit passed; the
#: experimenter ended it (the participant gave up); the server failed; the session was
#: interrupted mid-trial (found when resuming).
OUTCOMES = ("completed", "timed_out", "aborted", "technical_failure", "interrupted")

MANIFEST = "manifest.json"
PROFILES = "participants_info.csv"
KEYS = "keys.csv"


def atomic_write(path: Path, text: str) -> None:
    """Writes ``text`` to ``path`` through a temporary file and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def sha256(path: Path) -> str:
    """The file's SHA-256, hex."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def next_version(path: Path) -> Path:
    """The first free ``<stem>.v<k><suffix>`` beside ``path`` (k = 1, 2, …)."""
    k = 1
    while True:
        candidate = path.with_name(f"{path.stem}.v{k}{path.suffix}")
        if not candidate.exists():
            return candidate
        k += 1


@dataclass
class TrialRecord:
    """One recorded attempt of a trial."""

    file: str
    outcome: str
    started: float
    ended: float
    bytes: int
    sha256: str
    note: str = ""

    def __post_init__(self) -> None:
        if self.outcome not in OUTCOMES:
            raise StudyError(f"{self.file}: unknown outcome {self.outcome!r} (one of {OUTCOMES})")


@dataclass
class Manifest:
    """``manifest.json``: per trial file (relative to the study directory) its current record
    and the records of its earlier versions."""

    trials: dict[str, TrialRecord] = field(default_factory=dict)
    versions: dict[str, list[TrialRecord]] = field(default_factory=dict)

    @classmethod
    def load(cls, root: Path) -> Manifest:
        """Reads the manifest (an empty one when there is none)."""
        path = root / MANIFEST
        if not path.exists():
            return cls()
        try:
            d = json.loads(path.read_text())
            return cls(
                {k: TrialRecord(**v) for k, v in d.get("trials", {}).items()},
                {k: [TrialRecord(**r) for r in v] for k, v in d.get("versions", {}).items()},
            )
        except (json.JSONDecodeError, TypeError) as e:
            raise StudyError(f"{path}: {e}") from None

    def save(self, root: Path) -> None:
        """Writes the manifest atomically."""
        d: dict[str, Any] = {
            "trials": {k: asdict(v) for k, v in sorted(self.trials.items())},
            "versions": {k: [asdict(r) for r in v] for k, v in sorted(self.versions.items())},
        }
        atomic_write(root / MANIFEST, json.dumps(d, indent=2) + "\n")

    def record(self, root: Path, rel: str, outcome: str, started: float, ended: float, note: str = "") -> TrialRecord:
        """Records the outcome of the trial file ``rel`` (its size and checksum as it is now)."""
        path = root / rel
        size = path.stat().st_size if path.exists() else 0
        digest = sha256(path) if path.exists() else ""
        rec = TrialRecord(rel, outcome, started, ended, size, digest, note)
        self.trials[rel] = rec
        self.save(root)
        return rec

    def keep_version(self, root: Path, rel: str, outcome: str = "interrupted", note: str = "") -> Path | None:
        """Moves the trial file ``rel`` aside as its next version (never deleted) and lists it;
        ``outcome`` is used when the manifest has no record of it (an interrupted attempt)."""
        path = root / rel
        if not path.exists():
            return None
        target = next_version(path)
        os.replace(path, target)
        old = self.trials.pop(rel, None)
        rec = TrialRecord(
            str(target.relative_to(root)),
            old.outcome if old else outcome,
            old.started if old else 0.0,
            old.ended if old else 0.0,
            target.stat().st_size,
            sha256(target),
            note or (old.note if old else ""),
        )
        self.versions.setdefault(rel, []).append(rec)
        self.save(root)
        return target

    def verify(self, root: Path) -> list[str]:
        """Problems: a listed file missing, or its size or checksum changed."""
        problems = []
        for rec in [*self.trials.values(), *(r for v in self.versions.values() for r in v)]:
            path = root / rec.file
            if not path.exists():
                problems.append(f"{rec.file}: listed in the manifest but missing")
            elif path.stat().st_size != rec.bytes or sha256(path) != rec.sha256:
                problems.append(f"{rec.file}: changed since it was recorded (size or checksum)")
        return problems


_HANDEDNESS = ("left", "right", "ambidextrous")
_VR = ("none", "occasional", "regular")


@dataclass(frozen=True)
class Profile:
    """A participant as the thesis reports them, and their consent. No name: the pseudonym is
    the participant number; the key to the person is kept apart (:func:`save_key`)."""

    age: int
    gender: str
    handedness: str
    vr_experience: str
    consent_date: str
    consent_form: str

    def __post_init__(self) -> None:
        if not 16 <= self.age <= 100:
            raise StudyError(f"age {self.age} is not in 16..100")
        if not self.gender.strip():
            raise StudyError("gender: give an answer (or 'not stated')")
        if self.handedness not in _HANDEDNESS:
            raise StudyError(f"handedness {self.handedness!r}: one of {_HANDEDNESS}")
        if self.vr_experience not in _VR:
            raise StudyError(f"VR experience {self.vr_experience!r}: one of {_VR}")
        try:
            date.fromisoformat(self.consent_date)
        except ValueError:
            raise StudyError(f"consent date {self.consent_date!r} is not an ISO date (YYYY-MM-DD)") from None
        if not re.fullmatch(r"[\w.\-]+", self.consent_form):
            raise StudyError(f"consent form version {self.consent_form!r}: letters, digits, '.', '-'")


def read_profiles(root: Path) -> dict[int, Profile]:
    """The participant records of a study directory."""
    path = root / PROFILES
    if not path.exists():
        return {}
    out = {}
    with open(path, newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            p = int(row.pop("participant"))
            out[p] = Profile(age=int(row.pop("age")), **row)
    return out


def _write_csv(path: Path, header: list[str], rows: Iterable[list[Any]]) -> None:
    import io

    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(header)
    w.writerows(rows)
    atomic_write(path, buf.getvalue())


def save_profile(root: Path, participant: int, profile: Profile) -> None:
    """Adds (or replaces) a participant's record."""
    profiles = read_profiles(root)
    profiles[participant] = profile
    fields = list(asdict(profile))
    _write_csv(
        root / PROFILES,
        ["participant", *fields],
        ([p, *(getattr(v, k) for k in fields)] for p, v in sorted(profiles.items())),
    )


def save_key(keys_dir: Path, study: str, participant: int, identity: str) -> None:
    """Adds the key from pseudonym to person in ``keys_dir`` (keep it apart from the data)."""
    path = keys_dir / KEYS
    rows: dict[tuple[str, int], str] = {}
    if path.exists():
        with open(path, newline="", encoding="utf-8") as f:
            for row in csv.DictReader(f):
                rows[(row["study"], int(row["participant"]))] = row["identity"]
    rows[(study, participant)] = identity
    _write_csv(path, ["study", "participant", "identity"], ([s, p, i] for (s, p), i in sorted(rows.items())))

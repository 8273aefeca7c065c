"""The scoring rule: how a run's scores become points, and how teams are ranked.

A rule file is YAML, as a course rubric would weigh things::

    name: coverage first                # printed at the top of the leaderboard
    points:                             # a run's points: the sum of weight x value
      coverage: 100                     # the fraction (0-1) of the explorable area mapped
      map_accuracy: 0                   # 0-1
      t95_s: 0                          # s to 95 % coverage (never reached: the time limit)
      speed_violation_s: 0              # s over the speed rules
      visible_collisions: 0             # collisions with obstacles the scan sees
    tampered_points: 0                  # a tampered run's points, whatever it scored
    tie_break: t95_s                    # equal points: the better team mean of this first

A team's score is the mean of its runs' points; a team whose build failed has no runs
and ranks last. The default rule ranks by mean coverage, then by mean T95.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from turtlescout.errors import InputError

TERMS = ("coverage", "map_accuracy", "t95_s", "speed_violation_s", "visible_collisions")
UNITS = {"coverage": "x coverage (0-1)", "map_accuracy": "x map accuracy (0-1)",
         "t95_s": "x T95 (s)", "speed_violation_s": "x speed violation (s)",
         "visible_collisions": "x collisions"}


@dataclass(frozen=True)
class Rubric:
    """A scoring rule (see the module docstring)."""

    name: str = "mean coverage, then mean T95"
    points: dict[str, float] = field(default_factory=lambda: {"coverage": 100.0})
    tampered_points: float | None = 0.0
    tie_break: str = "t95_s"

    def run_points(self, row: dict[str, Any]) -> float:
        """A run's points (a run with no scores: 0 for each missing one)."""
        if row.get("status") == "tampered" and self.tampered_points is not None:
            return self.tampered_points
        return sum(w * term_value(row, t) for t, w in self.points.items())

    def describe(self) -> str:
        """One line for the top of the leaderboard."""
        terms = " + ".join(f"{w:g} {UNITS[t]}" for t, w in self.points.items() if w) or "0"
        text = (f"{self.name}: a run's points = {terms}; a team's score is the mean over its "
                f"runs; ties go to the better mean {self.tie_break}")
        if self.tampered_points is not None:
            text += f"; a tampered run scores {self.tampered_points:g}"
        return text


def term_value(row: dict[str, Any], term: str) -> float:
    """A row's value of ``term``: T95 never reached counts the time limit; a missing
    score counts 0 (T95: the time limit)."""
    value = row.get(term)
    if term == "t95_s" and not isinstance(value, int | float):
        value = row.get("time_limit_s")
    return float(value) if isinstance(value, int | float) and _finite(value) else 0.0


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(
        value)


def load_rubric(path: Path | None) -> Rubric:
    """The rule in ``path`` (YAML), or the default one.

    Raises
    ------
    InputError
        A missing or unreadable file, or a field that is unknown or not a number.
    """
    if path is None:
        return Rubric()
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read it: {exc.strerror or exc}") from None
    except (yaml.YAMLError, UnicodeDecodeError):
        raise InputError(f"{path}: not valid YAML") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a mapping with points, tie_break, ...")
    unknown = sorted(str(k) for k in data if k not in ("name", "points", "tampered_points",
                                                       "tie_break"))
    if unknown:
        raise InputError(f"{path}: {unknown[0]}: unknown field (fields: name, points, "
                         "tampered_points, tie_break)")
    points = data.get("points", {"coverage": 100})
    if not isinstance(points, dict) or not points:
        raise InputError(f"{path}: points: expected a mapping of term: weight")
    weights = {}
    for term, weight in points.items():
        if term not in TERMS:
            raise InputError(f"{path}: points.{term}: unknown term (terms: {', '.join(TERMS)})")
        if not _finite(weight):
            raise InputError(f"{path}: points.{term}: expected a number, got {weight!r}")
        weights[str(term)] = float(weight)
    tie = data.get("tie_break", "t95_s")
    if tie not in TERMS:
        raise InputError(f"{path}: tie_break: expected one of {', '.join(TERMS)}, got {tie!r}")
    tampered = data.get("tampered_points", 0)
    if tampered is not None and not _finite(tampered):
        raise InputError(f"{path}: tampered_points: expected a number or null, got "
                         f"{tampered!r}")
    name = data.get("name", Path(path).stem)
    return Rubric(str(name)[:200], weights, None if tampered is None else float(tampered),
                  str(tie))


HIGHER_IS_BETTER = ("coverage", "map_accuracy")


@dataclass(frozen=True)
class TeamScore:
    """A team's standing: its score, the tie-break value, and its runs' rows."""

    slug: str
    team: str
    kind: str
    status: str  # ok, build-failed, bad-submission, or "N of M runs failed: ..."
    reason: str
    score: float
    tie: float
    runs: list[dict[str, Any]]
    build: dict[str, Any]

    def mean(self, term: str) -> float | None:
        values = [term_value(r, term) for r in self.runs if term in r or term == "t95_s"]
        return sum(values) / len(values) if values else None


def rank(teams: list[TeamScore], rubric: Rubric) -> list[TeamScore]:
    """Best first: higher score, then the better tie-break, then the team's name; a team
    without runs last."""
    sign = -1.0 if rubric.tie_break in HIGHER_IS_BETTER else 1.0
    return sorted(teams, key=lambda t: (not t.runs, -t.score, sign * t.tie, t.team.lower()))

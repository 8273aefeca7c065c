"""The sweep's summary, from ``results.jsonl`` rows alone.

One line per controller (and per arena family, mapper, odometry noise, speed
governor, scan noise and time limit, each when the sweep has more than one). ``n``
counts the jobs and ``failed`` those that did not complete. The statistics are over
the scored runs: those with metrics, i.e. the completed ones and those whose
controller failed, scored up to the fault (the robot stops there, as in the
contest); a timeout, a dead worker or a world file that would not load
(``bad-world``) leaves no metrics. Every failed job is listed, with its status and
its error, under "Failures" in ``summary.md``. A run that never reached
90 % coverage has ``t90`` = infinity, so a median of "—" means that at least half
of the runs never reached it.
"""

from __future__ import annotations

import csv
import math
import statistics
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from turtlescout.bench.jobs import DEFAULT_GOVERNOR
from turtlescout.contest.records import RunStatus
from turtlescout.world.families import DEFAULT_FAMILY

# Columns that split the table when they take more than one value.
SWEPT = ("controller", "family", "mapper", "odometry_noise", "governor", "scan_noise_std",
         "time_limit_s")
# The value of a setting in a row from before it was one.
OLD_DEFAULTS = {"governor": DEFAULT_GOVERNOR, "scan_noise_std": 0.0}
STAT_COLUMNS = (
    "n", "failed", "coverage_median", "coverage_min", "map_accuracy_median", "t90_median_s",
    "t95_median_s", "t99_median_s", "speed_violation_mean_s", "collisions_mean", "bumps_mean",
    "wall_time_median_s",
)
MAX_FAILURES_LISTED = 50
WORLD_FILE = "world file"  # the family column of an arena from a world file


@dataclass
class Summary:
    """The summary table: ``group_columns`` then :data:`STAT_COLUMNS`, one dict per group."""

    group_columns: tuple[str, ...]
    table: list[dict[str, Any]]
    n_jobs: int
    n_failed: int

    @property
    def columns(self) -> tuple[str, ...]:
        return self.group_columns + STAT_COLUMNS


def group_columns(rows: list[dict[str, Any]]) -> tuple[str, ...]:
    """``controller`` plus each other swept setting that takes more than one value."""
    swept = [c for c in SWEPT[1:] if len({_group_value(r, c) for r in rows}) > 1]
    return ("controller", *swept)


def _group_value(row: dict[str, Any], column: str) -> Any:
    if column == "family":
        if "family" not in row:  # a row from before arena families: classic or a file
            generated = str(row.get("arena", "")).startswith("arena-seed ")
            return DEFAULT_FAMILY if generated else WORLD_FILE
        return row["family"] or WORLD_FILE
    if column in OLD_DEFAULTS and row.get(column) is None:
        return OLD_DEFAULTS[column]
    return row.get(column) if row.get(column) is not None else ""


def grouped(rows: list[dict[str, Any]]) -> dict[tuple, list[dict[str, Any]]]:
    """Rows by their group, the groups sorted."""
    cols = group_columns(rows)
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(_group_value(row, c) for c in cols), []).append(row)
    return dict(sorted(groups.items(), key=lambda kv: tuple(map(str, kv[0]))))


def summarize(rows: list[dict[str, Any]]) -> Summary:
    """Compute the summary table of ``rows`` (one per job)."""
    cols = group_columns(rows)
    table = []
    for values, members in grouped(rows).items():
        ok = [r for r in members if is_scored(r)]
        line: dict[str, Any] = dict(zip(cols, values, strict=True))
        line["n"] = len(members)
        line["failed"] = sum(r.get("status") != RunStatus.COMPLETED for r in members)
        cov = [r["coverage"] for r in ok if r.get("coverage") is not None]
        line["coverage_median"] = statistics.median(cov) if cov else None
        line["coverage_min"] = min(cov) if cov else None
        acc = [r["map_accuracy"] for r in ok if r.get("map_accuracy") is not None]
        line["map_accuracy_median"] = statistics.median(acc) if acc else None
        for level in (90, 95, 99):
            times = [math.inf if r.get(f"t{level}_s") is None else r[f"t{level}_s"] for r in ok]
            line[f"t{level}_median_s"] = statistics.median(times) if times else None
        line["speed_violation_mean_s"] = _mean(ok, "speed_violation_s")
        line["collisions_mean"] = _mean(ok, "visible_collisions")
        line["bumps_mean"] = _mean(ok, "invisible_bumps")
        walls = [r["wall_time_s"] for r in ok if r.get("wall_time_s") is not None]
        line["wall_time_median_s"] = statistics.median(walls) if walls else None
        table.append(line)
    n_failed = sum(r.get("status") != RunStatus.COMPLETED for r in rows)
    return Summary(cols, table, len(rows), n_failed)


def is_scored(row: dict[str, Any]) -> bool:
    """Whether a row has metrics (completed, or scored up to a controller fault)."""
    return row.get("coverage") is not None


def _mean(rows: list[dict[str, Any]], key: str) -> float | None:
    values = [r[key] for r in rows if r.get(key) is not None]
    return statistics.fmean(values) if values else None


# -- text ----------------------------------------------------------------------------------

HEADERS = {
    "controller": "controller", "family": "family", "mapper": "mapper",
    "odometry_noise": "odometry noise", "governor": "governor", "scan_noise_std": "scan noise",
    "time_limit_s": "time limit", "n": "n", "failed": "failed",
    "coverage_median": "coverage median", "coverage_min": "coverage min",
    "map_accuracy_median": "map accuracy median",
    "t90_median_s": "t90 median", "t95_median_s": "t95 median", "t99_median_s": "t99 median",
    "speed_violation_mean_s": "speed violation mean", "collisions_mean": "collisions mean",
    "bumps_mean": "bumps mean", "wall_time_median_s": "wall time median",
}


def _pct(v: float) -> str:
    return f"{100 * v:.1f}%"


def _secs(v: float) -> str:
    return "—" if math.isinf(v) else f"{v:.0f} s"


FORMATS: dict[str, Callable[[Any], str]] = {
    "time_limit_s": lambda v: f"{v:g} s", "scan_noise_std": lambda v: f"{v:g} m",
    "coverage_median": _pct, "coverage_min": _pct, "map_accuracy_median": lambda v: f"{v:.3f}",
    "t90_median_s": _secs, "t95_median_s": _secs, "t99_median_s": _secs,
    "speed_violation_mean_s": lambda v: f"{v:.1f} s",
    "collisions_mean": lambda v: f"{v:.1f}", "bumps_mean": lambda v: f"{v:.1f}",
    "wall_time_median_s": lambda v: f"{v:.1f} s",
}


def markdown_table(summary: Summary) -> str:
    """The table in Markdown, padded so that it also reads as plain text."""
    cols = summary.columns
    cells = [[HEADERS[c] for c in cols]]
    for line in summary.table:
        cells.append([
            "n/a" if line[c] is None else FORMATS.get(c, str)(line[c]) for c in cols
        ])
    widths = [max(len(row[i]) for row in cells) for i in range(len(cols))]
    numeric = [c not in SWEPT or c in ("scan_noise_std", "time_limit_s") for c in cols]

    def fmt(row: list[str]) -> str:
        parts = [v.rjust(w) if num else v.ljust(w)
                 for v, w, num in zip(row, widths, numeric, strict=True)]
        return "| " + " | ".join(parts) + " |"

    rule = "|" + "|".join(
        "-" * (w + 1) + ":" if num else "-" * (w + 2)
        for w, num in zip(widths, numeric, strict=True)
    ) + "|"
    return "\n".join([fmt(cells[0]), rule, *(fmt(r) for r in cells[1:])])


def overview(summary: Summary) -> str:
    """One line: jobs, completed, failed."""
    jobs = "1 job" if summary.n_jobs == 1 else f"{summary.n_jobs} jobs"
    return f"{jobs}, {summary.n_jobs - summary.n_failed} completed, {summary.n_failed} failed"


def _markdown(summary: Summary, rows: list[dict[str, Any]]) -> str:
    parts = [
        "# turtlescout bench summary",
        "",
        f"{overview(summary)}. Statistics are over the scored runs: completed ones, and "
        "those whose controller failed, scored up to the fault; a timeout, a dead worker or "
        "a bad world leaves none. "
        "A time of \"—\" means that at least half of them never reached that coverage.",
        "",
        markdown_table(summary),
        "",
        "![coverage over time](coverage.png)",
    ]
    failures = [r for r in rows if r.get("status") != RunStatus.COMPLETED]
    if failures:
        parts += ["", "## Failures", ""]
        for r in sorted(failures, key=lambda r: r["key"])[:MAX_FAILURES_LISTED]:
            error = str(r.get("error") or "").splitlines()
            parts.append(f"* `{r['key']}`: {r.get('status')}: {error[0] if error else ''}")
        if len(failures) > MAX_FAILURES_LISTED:
            parts.append(f"* … and {len(failures) - MAX_FAILURES_LISTED} more "
                         "(see results.jsonl)")
    return "\n".join(parts) + "\n"


def _write_csv(summary: Summary, path: Path) -> None:
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(summary.columns)
        for line in summary.table:
            writer.writerow(["" if line[c] is None else line[c] for c in summary.columns])


# -- plot ----------------------------------------------------------------------------------

def coverage_bands(
    rows: list[dict[str, Any]], step_s: float = 1.0
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Per group label: the 25th, 50th and 75th percentile of coverage over time.

    Each scored run's ``coverage_curve`` is resampled on a common grid (holding its
    last value after its end). Returns the grid and, per label, a (3, len(grid)) array.
    """
    cols = group_columns(rows)
    curves: dict[str, list[np.ndarray]] = {}
    for values, members in grouped(rows).items():
        label = " · ".join(FORMATS.get(c, str)(v) for c, v in zip(cols, values, strict=True))
        curves[label] = [np.asarray(r["coverage_curve"], dtype=float).reshape(-1, 2)
                         for r in members
                         if is_scored(r) and r.get("coverage_curve")]
    t_end = max((c[-1, 0] for cs in curves.values() for c in cs), default=0.0)
    grid = np.arange(0.0, t_end + step_s, step_s)
    bands = {
        label: np.percentile([np.interp(grid, c[:, 0], c[:, 1]) for c in cs], [25, 50, 75],
                             axis=0)
        for label, cs in curves.items() if cs
    }
    return grid, bands


def save_coverage_plot(rows: list[dict[str, Any]], path: Path) -> None:
    """Coverage vs time: the median with an interquartile band, one colour per group."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    grid, bands = coverage_bands(rows)
    fig = Figure(figsize=(7.5, 4.5), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for label, (q25, q50, q75) in bands.items():
        (line,) = ax.plot(grid, 100 * q50, lw=1.8, label=label)
        ax.fill_between(grid, 100 * q25, 100 * q75, color=line.get_color(), alpha=0.2, lw=0)
    if not bands:
        ax.text(0.5, 0.5, "no scored runs", ha="center", va="center",
                transform=ax.transAxes)
    ax.set_xlim(0, max(grid[-1], 1.0))
    ax.set_ylim(0, 100)
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel("coverage of the explorable area (%)")
    ax.set_title("coverage: median and interquartile range over runs", fontsize=10)
    ax.grid(alpha=0.3)
    if bands:
        for text in ax.legend(loc="lower right", fontsize=9).get_texts():
            text.set_parse_math(False)  # controller names are user text, not formulas
    fig.savefig(path)


# -- all -----------------------------------------------------------------------------------

SUMMARY_FILES = ("summary.md", "summary.csv", "coverage.png")


def write_summary(rows: list[dict[str, Any]], out_dir: Path) -> Summary:
    """Write summary.md, summary.csv and coverage.png into ``out_dir``."""
    summary = summarize(rows)
    (out_dir / "summary.md").write_text(_markdown(summary, rows), encoding="utf-8")
    _write_csv(summary, out_dir / "summary.csv")
    save_coverage_plot(rows, out_dir / "coverage.png")
    return summary

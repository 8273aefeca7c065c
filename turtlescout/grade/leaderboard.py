"""The grading's outputs: ``leaderboard.html`` (self-contained, sortable: click a
column's head), ``leaderboard.csv`` (a row per team), ``runs.csv`` (a row per run) and
a page per team (``teams/SLUG.html``).

Every cell of a world links to that run's ``report.html``. A team's page shows its
build, and for each failed run its status, its first error line and the last 50
lines of its stderr: a failure never has a blank log.
"""

from __future__ import annotations

import csv
import html
import io
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from turtlescout.grade.rubric import TeamScore

if TYPE_CHECKING:
    from turtlescout.grade.grader import GradeResult

LEADERBOARD_HTML = "leaderboard.html"
LEADERBOARD_CSV = "leaderboard.csv"
RUNS_CSV = "runs.csv"
TEAMS_FOLDER = "teams"
LOG_LINES = 50

STYLE = """
body{font:14px system-ui,sans-serif;margin:24px;color:#222}
h1{font-size:20px;margin:0 0 4px} .rule{color:#555;margin:0 0 16px}
table{border-collapse:collapse} th,td{border:1px solid #ccc;padding:4px 8px;vertical-align:top}
th{background:#f3f3f3;cursor:pointer;user-select:none;white-space:nowrap}
th.sorted-asc::after{content:" \\25B2"} th.sorted-desc::after{content:" \\25BC"}
td.num{text-align:right;font-variant-numeric:tabular-nums}
.bad{color:#b00020} .ok{color:#1b7f3b} .cell a{margin-right:6px}
pre{background:#f7f7f7;border:1px solid #ddd;padding:8px;overflow:auto;max-height:480px}
"""
SORT_JS = """
for (const table of document.querySelectorAll('table.sortable')) {
  const heads = table.querySelectorAll('th');
  heads.forEach((th, col) => th.addEventListener('click', () => {
    const body = table.tBodies[0];
    const asc = !th.classList.contains('sorted-asc');
    heads.forEach(h => h.classList.remove('sorted-asc', 'sorted-desc'));
    th.classList.add(asc ? 'sorted-asc' : 'sorted-desc');
    const key = tr => {
      const td = tr.children[col];
      const v = td.dataset.sort !== undefined ? td.dataset.sort : td.textContent.trim();
      const n = parseFloat(v);
      return isNaN(n) || v === '' ? [1, v.toLowerCase()] : [0, n];
    };
    const rows = [...body.rows].sort((a, b) => {
      const [ka, kb] = [key(a), key(b)];
      if (ka[0] !== kb[0]) return ka[0] - kb[0];
      const d = ka[1] < kb[1] ? -1 : ka[1] > kb[1] ? 1 : 0;
      return asc ? d : -d;
    });
    rows.forEach(r => body.appendChild(r));
  }));
}
"""


def write_leaderboard(result: GradeResult) -> list[Path]:
    """Write the leaderboard files and team pages into ``result.out_dir``; their paths."""
    out = result.out_dir
    (out / TEAMS_FOLDER).mkdir(parents=True, exist_ok=True)
    written = [_write(out / LEADERBOARD_CSV, leaderboard_csv(result)),
               _write(out / RUNS_CSV, runs_csv(result)),
               _write(out / LEADERBOARD_HTML, leaderboard_html(result))]
    for rank, team in enumerate(result.standings, 1):
        written.append(_write(out / TEAMS_FOLDER / f"{team.slug}.html",
                              team_page(result, team, rank)))
    return written


def _write(path: Path, text: str) -> Path:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
    return path


def _mean(values: list[float]) -> float | None:
    return sum(values) / len(values) if values else None


def _values(runs: list[dict[str, Any]], name: str) -> list[float]:
    return [float(r[name]) for r in runs if isinstance(r.get(name), int | float)]


def summary(team: TeamScore) -> dict[str, Any]:
    """A team's means and totals over its runs (None where it has none)."""
    runs = team.runs
    return {"coverage": _mean(_values(runs, "coverage")),
            "t95_s": _mean(_values(runs, "t95_s")),
            "reached_t95": sum(isinstance(r.get("t95_s"), int | float) for r in runs),
            "speed_violation_s": sum(_values(runs, "speed_violation_s")),
            "visible_collisions": int(sum(_values(runs, "visible_collisions"))),
            "map_accuracy": _mean(_values(runs, "map_accuracy"))}


def leaderboard_csv(result: GradeResult) -> str:
    """One row per team: its rank, score, means, totals and status."""
    buf = io.StringIO()
    w = _SafeWriter(buf)
    w.writerow(["rank", "team", "kind", "status", "score", "mean_coverage", "mean_t95_s",
                "speed_violation_s", "collisions", "mean_map_accuracy", "runs", "reason"])
    for rank, t in enumerate(result.standings, 1):
        s = summary(t)
        w.writerow([rank, t.team, t.kind, t.status, f"{t.score:.3f}", _fmt(s["coverage"], 4),
                    _fmt(s["t95_s"], 1), f"{s['speed_violation_s']:.2f}",
                    s["visible_collisions"], _fmt(s["map_accuracy"], 4), len(t.runs),
                    t.reason])
    return buf.getvalue()


def runs_csv(result: GradeResult) -> str:
    """One row per run: the team, the world, the seed, the status and the scores."""
    buf = io.StringIO()
    w = _SafeWriter(buf)
    w.writerow(["team", "world", "seed", "status", "coverage", "t95_s", "speed_violation_s",
                "collisions", "map_accuracy", "reason", "report"])
    for t in result.standings:
        for r in t.runs:
            w.writerow([t.team, r.get("world"), r.get("seed"), r.get("status"),
                        r.get("coverage"), r.get("t95_s"), r.get("speed_violation_s"),
                        r.get("visible_collisions"), r.get("map_accuracy"),
                        r.get("reason") or r.get("error") or "", _report(r)])
    return buf.getvalue()


def _cell_text(value: Any) -> Any:
    """A CSV cell that a spreadsheet never runs: text starting with ``= + - @`` (a team
    named ``=HYPERLINK(...)``) gets a leading ``'``."""
    if isinstance(value, str) and value[:1] in ("=", "+", "-", "@", "\t", "\r"):
        try:
            float(value)  # a number, such as a negative score, stays one
        except ValueError:
            return "'" + value
    return value


class _SafeWriter:
    def __init__(self, buf: io.StringIO):
        self._w = csv.writer(buf)

    def writerow(self, row: list[Any]) -> None:
        self._w.writerow([_cell_text(v) for v in row])


def _fmt(value: float | None, digits: int) -> str:
    return "" if value is None else f"{value:.{digits}f}"


def _report(row: dict[str, Any]) -> str:
    return f"{row['run']}/report.html" if row.get("run") else ""


def _page(title: str, body: str) -> str:
    return ("<!DOCTYPE html><html lang=en><head><meta charset=utf-8>"
            f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>"
            f"{body}<script>{SORT_JS}</script></body></html>\n")


def _cell(runs: list[dict[str, Any]], prefix: str) -> tuple[str, str]:
    """A world's cell (its runs over the seeds) and its sort value (mean coverage)."""
    if not runs:
        return "<td class=cell data-sort=''>not played</td>", ""
    cov = _mean(_values(runs, "coverage"))
    t95 = _values(runs, "t95_s")
    viol = sum(_values(runs, "speed_violation_s"))
    coll = int(sum(_values(runs, "visible_collisions")))
    failed = [r for r in runs if r.get("status") != "ok"]
    lines = [f"coverage {'' if cov is None else f'{100 * cov:.1f}%'}",
             f"T95 {f'{_mean(t95):.0f} s' if t95 else 'not reached'}",
             f"violations {viol:.1f} s", f"collisions {coll}"]
    if failed:
        lines.append("<span class=bad>" + html.escape(
            ", ".join(dict.fromkeys(str(r.get("status")) for r in failed))) + "</span>")
    links = " ".join(
        f"<a href='{html.escape(prefix + _report(r), quote=True)}'>seed {r.get('seed')}</a>"
        for r in runs if r.get("run"))
    sort = "" if cov is None else f"{cov:.6f}"
    return (f"<td class=cell data-sort='{sort}'>{'<br>'.join(lines)}<br>{links}</td>", sort)


def world_name(label: str) -> str:
    """A world's short name: a world file's name without its folder and suffix."""
    path = Path(label)
    return path.stem if path.suffix in (".yaml", ".yml", ".world", ".sdf") else label


def leaderboard_html(result: GradeResult) -> str:
    """The class's table: a row per team, a cell per world, sortable by any column."""
    worlds = result.worlds
    heads = ["rank", "team", "kind", "score", "mean coverage", "mean T95 (s)",
             "violations (s)", "collisions", "map accuracy", "status",
             *[world_name(w) for w in worlds]]
    rows = []
    for rank, t in enumerate(result.standings, 1):
        s = summary(t)
        by_world = {w: [r for r in t.runs if r.get("world") == w] for w in worlds}
        status_class = "ok" if t.status == "ok" else "bad"
        cells = [
            f"<td class=num>{rank}</td>",
            f"<td><a href='{TEAMS_FOLDER}/{html.escape(t.slug, quote=True)}.html'>"
            f"{html.escape(t.team)}</a></td>",
            f"<td>{html.escape(t.kind)}</td>",
            f"<td class=num data-sort='{t.score:.6f}'>{t.score:.2f}</td>",
            _num(s["coverage"], 100, "{:.1f}%"),
            _num(s["t95_s"], 1, "{:.0f}"),
            _num(s["speed_violation_s"], 1, "{:.1f}"),
            _num(s["visible_collisions"], 1, "{:.0f}"),
            _num(s["map_accuracy"], 1, "{:.3f}"),
            f"<td class={status_class} title='{html.escape(t.reason, quote=True)}'>"
            f"{html.escape(t.status)}</td>",
            *[_cell(by_world[w], "")[0] for w in worlds],
        ]
        rows.append("<tr>" + "".join(cells) + "</tr>")
    state = "" if result.complete else (
        "<p class=bad>The grading was stopped before every run finished: run the same "
        "command again to resume.</p>")
    body = (f"<h1>Leaderboard</h1><p class=rule>Scoring rule: "
            f"{html.escape(result.rubric.describe())}</p>{state}"
            "<table class=sortable id=leaderboard><thead><tr>"
            + "".join(f"<th>{html.escape(h)}</th>" for h in heads)
            + "</tr></thead><tbody>" + "".join(rows) + "</tbody></table>")
    return _page("Leaderboard", body)


def _num(value: float | None, scale: float, fmt: str) -> str:
    if value is None:
        return "<td class=num data-sort=''></td>"
    return f"<td class=num data-sort='{value:.6f}'>{fmt.format(value * scale)}</td>"


def _tail_of(path: Path, lines: int = LOG_LINES) -> str:
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return ""
    return "\n".join(text.rstrip().splitlines()[-lines:])


def team_page(result: GradeResult, team: TeamScore, rank: int) -> str:
    """A team's page: its standing, its build and every run, failures with their logs."""
    esc = html.escape
    parts = [f"<p><a href='../{LEADERBOARD_HTML}'>&larr; leaderboard</a></p>",
             f"<h1>{esc(team.team)}</h1>",
             f"<p>Rank {rank} of {len(result.standings)}, score {team.score:.2f} "
             f"({esc(team.kind)} submission). Status: "
             f"<b class={'ok' if team.status == 'ok' else 'bad'}>{esc(team.status)}</b></p>"]
    build = team.build
    parts.append(f"<h2>Build</h2><p>{esc(str(build.get('status')))}"
                 f"{' in ' + str(build.get('seconds')) + ' s' if build.get('seconds') else ''}"
                 "</p>")
    if build.get("error"):
        parts.append(f"<p class=bad>{esc(str(build['error']))}</p>")
    log = Path(str(build.get("log") or ""))
    if build.get("status") != "ok" and build.get("log"):
        parts.append(f"<p>Last {LOG_LINES} lines of the build log:</p>"
                     f"<pre>{esc(_tail_of(log))}</pre>")
    if team.runs:
        parts.append("<h2>Runs</h2><table class=sortable><thead><tr>" + "".join(
            f"<th>{h}</th>" for h in ("world", "seed", "status", "coverage", "T95 (s)",
                                      "violations (s)", "collisions", "map accuracy",
                                      "report")) + "</tr></thead><tbody>")
        for r in team.runs:
            report = _report(r)
            parts.append(
                "<tr>" + f"<td>{esc(world_name(str(r.get('world'))))}</td>"
                f"<td class=num>{r.get('seed')}</td>"
                f"<td class={'ok' if r.get('status') == 'ok' else 'bad'}>"
                f"{esc(str(r.get('status')))}</td>"
                + _num(r.get("coverage"), 100, "{:.1f}%") + _num(r.get("t95_s"), 1, "{:.0f}")
                + _num(r.get("speed_violation_s"), 1, "{:.1f}")
                + _num(r.get("visible_collisions"), 1, "{:.0f}")
                + _num(r.get("map_accuracy"), 1, "{:.3f}")
                + (f"<td><a href='../{esc(report, quote=True)}'>report</a></td>" if report
                   else "<td></td>") + "</tr>")
        parts.append("</tbody></table>")
        failed = [r for r in team.runs if r.get("status") != "ok"]
        for r in failed:
            reason = str(r.get("reason") or r.get("error") or "")
            tail = str(r.get("stderr_tail") or "") or "(the run printed nothing on stderr)"
            traceback = _tail_of(result.out_dir / str(r.get("run", "")) / "traceback.txt")
            parts.append(f"<h3>{esc(world_name(str(r.get('world'))))}, seed {r.get('seed')}: "
                         f"<span class=bad>{esc(str(r.get('status')))}</span></h3>"
                         f"<p>First error: {esc(reason)}</p>"
                         f"<p>Last {LOG_LINES} lines of stderr"
                         + (f" (<a href='../{esc(str(r['log']), quote=True)}'>whole log</a>)"
                            if r.get("log") else "") + f":</p><pre>{esc(tail)}</pre>"
                         + (f"<p>Its traceback:</p><pre>{esc(traceback)}</pre>" if traceback
                            and r.get("run") else ""))
    return _page(f"{team.team}: grading", "".join(parts))

"""A run's folder: metrics.json, map.pgm/.yaml, trajectory.csv, report.png and report.html."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import numpy as np

from turtlescout.contest.records import RunRecord, TrajectoryRow
from turtlescout.errors import InputError
from turtlescout.outputs.html_report import save_html_report
from turtlescout.outputs.mapfiles import write_ros_map
from turtlescout.outputs.replay_data import ReplayData
from turtlescout.outputs.report import save_report

# All poses in the world frame; odometry and the estimate placed there by the start pose.
TRAJECTORY_COLUMNS = TrajectoryRow._fields


def check_out_dir(out_dir: Path) -> None:
    """Check, before a contest, that ``out_dir`` can be made and written; leave no trace.

    Raises
    ------
    InputError
        ``DIR: exists and is not a folder``, ``DIR: cannot create it: ...`` or
        ``DIR: cannot write in it: ...`` (a read-only folder, a pseudo-filesystem).
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{out_dir}: exists and is not a folder")
    created = [p for p in (out_dir, *out_dir.parents) if not p.exists()]
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{out_dir}: cannot create it: {exc.strerror or exc}") from None
    probe = out_dir / ".turtlescout-write-check"
    try:
        probe.write_text("ok\n")
        if probe.read_text() != "ok\n":
            raise OSError("what was written does not read back")
        probe.unlink()
    except OSError as exc:
        raise InputError(f"{out_dir}: cannot write in it: {exc.strerror or exc}") from None
    finally:
        for folder in created:  # innermost first: the run makes them again when it writes
            with contextlib.suppress(OSError):
                folder.rmdir()


def trajectory_table(rec: RunRecord) -> tuple[np.ndarray, tuple[str, ...]]:
    """The rows of ``trajectory.csv`` and their column names.

    With a SLAM mapper, ``best_x, best_y, best_yaw`` follow the final winning
    particle's trajectory (held from each of its scans to the next; NaN before the first).
    """
    traj = np.asarray(rec.trajectory, dtype=float).reshape(-1, len(TRAJECTORY_COLUMNS))
    best = rec.best_trajectory
    if best is None:
        return traj, TRAJECTORY_COLUMNS
    if len(best) == 0:  # the mapper never took a scan (an open floor, say)
        held = np.full((len(traj), 3), np.nan)
    else:
        k = np.searchsorted(best[:, 0], traj[:, 0], side="right") - 1
        held = np.where((k >= 0)[:, None], best[np.maximum(k, 0), 1:4], np.nan)
    return np.hstack([traj, held]), (*TRAJECTORY_COLUMNS, "best_x", "best_y", "best_yaw")


def write_outputs(rec: RunRecord, out_dir: Path, replay: ReplayData | None = None
                  ) -> dict[str, Path]:
    """Write every output of ``rec`` into ``out_dir`` and return them by name.

    ``replay`` (from a :class:`~turtlescout.outputs.replay_data.ReplayRecorder`
    that watched the run) animates ``report.html``; without it the page has no replay.
    A ``traceback.txt`` is written when the run ended in an error.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = {"metrics": out_dir / "metrics.json"}
    files["metrics"].write_text(json.dumps(rec.metrics, indent=1) + "\n")
    if rec.traceback:
        files["traceback"] = out_dir / "traceback.txt"
        files["traceback"].write_text(rec.traceback)
    if rec.final_map is not None:
        write_ros_map(rec.final_map, out_dir / "map")
        files["map_pgm"], files["map_yaml"] = out_dir / "map.pgm", out_dir / "map.yaml"
    table, columns = trajectory_table(rec)
    files["trajectory"] = out_dir / "trajectory.csv"
    np.savetxt(files["trajectory"], table, delimiter=",", fmt="%.5f", header=",".join(columns),
               comments="")
    files["report_png"] = out_dir / "report.png"
    save_report(rec, files["report_png"])
    files["report_html"] = out_dir / "report.html"
    save_html_report(rec, files["report_html"], replay)
    return files

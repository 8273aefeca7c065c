"""Record the exact mapper inputs of one contest: the recording half of a replay benchmark.

    PYTHONPATH=/work/wt-22ebc3f python3 benchmarks/gmapping_replay_record.py \\
        --seed 200 --noise gazebo [--time-limit 900] --out DIR

It runs against the code of commit 22ebc3f (a worktree of it put first on
``PYTHONPATH``; the script refuses any other commit), not against the current
tree. It plays that commit's default run on the arena of the OLD generator::

    play(RunConfig(generate_arena(seed), "frontier", "gmapping",
                   odometry_noise=noise, seed=0, time_limit_s=900))

with the default ``GMappingMapper`` (default params, seed 0) wrapped in a subclass
whose ``update(scan, odom, bumpers)`` records every call before delegating, so the
run is exactly the default one. A later replay feeds these inputs to a new mapper
offline and scores its map against the same arena.

``DIR/<seed>-<noise>.npz`` (compressed) holds:

* per ``update`` call (n): ``odom`` (n, 7) float64 with columns ``odom_columns``
  (``stamp, x, y, yaw, linear_x, angular_z, yaw_variance``; a field the commit's
  ``Odometry`` lacks is NaN, any extra numeric field is appended), ``bumpers`` (n, 3)
  bool (left, center, right), ``scan_index`` (n,) int (-1: no scan), and
  ``bumper_events`` (e, 4) rows ``call, stamp, bumper, state`` (0/1/2, 0 released 1
  pressed);
* per scan (m): ``scan_stamp`` (m,), ``ranges`` (m, beams) float32 with NaN kept, the
  scalars ``angle_min``, ``angle_max``, ``angle_increment``, ``range_min``,
  ``range_max`` and ``angles`` (beams,);
* ``true_pose`` (k, 4) ``t, x, y, yaw`` at every control step (world frame), and the
  whole ``trajectory`` table (k, 12) with ``trajectory_columns`` (true pose, odometry
  and the online estimate in the world, the command);
* ``metrics_json`` (the run's own metrics), ``config_json`` and
  ``mapper_params_json`` (the ``GMappingParams`` used), ``scorer_map_accuracy`` and
  ``scorer_coverage`` (the old Scorer's unrounded values on the final map);
* ``map_data`` int8 (h, w), ``map_origin`` (x, y), ``map_resolution``: the final
  published map (frame ``map`` = the start pose);
* ``world_yaml``: the arena as ``turtlescout-world/1``, written by the commit's own
  ``save_world``.

Afterwards a separate process with the CURRENT code (``PYTHONPATH`` unset, cwd the
repository root) loads ``world_yaml``, checks that it gives the old World's
obstacles and start, and re-scores the recorded map with the current ``Scorer``;
it prints both metric pairs (``--verify FILE`` runs only that check).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

COMMIT = "22ebc3f"
REPO = Path(__file__).resolve().parents[1]
ODOM_COLUMNS = ("stamp", "x", "y", "yaw", "linear_x", "angular_z", "yaw_variance")
TOLERANCE = 1e-3  # current vs old Scorer on the same map


# --- recording (the old commit's code) --------------------------------------------------


def _check_commit() -> None:
    """Fail unless ``turtlescout`` is imported from a checkout of :data:`COMMIT`."""
    import turtlescout

    tree = Path(turtlescout.__file__).resolve().parents[1]
    head = subprocess.run(
        ["git", "-C", str(tree), "rev-parse", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    if not head.startswith(COMMIT):
        sys.exit(f"turtlescout comes from {tree} at {head or 'no git commit'}, not {COMMIT}: "
                 f"run with PYTHONPATH=<a worktree of {COMMIT}>")


def _numeric_fields(msg) -> list[str]:
    return [f.name for f in dataclasses.fields(msg)
            if isinstance(getattr(msg, f.name), int | float)
            and not isinstance(getattr(msg, f.name), bool)]


def record(seed: int, noise: str, time_limit: float, out_dir: Path) -> Path:
    """Play the default run of arena ``seed`` with ``noise`` odometry and save its inputs."""
    _check_commit()
    from turtlescout.contest.runner import TRAJECTORY_COLUMNS, RunConfig, play
    from turtlescout.msgs import OccupancyGrid
    from turtlescout.robot.mapping import base as mapping_base
    from turtlescout.robot.mapping.gmapping import GMappingMapper
    from turtlescout.world.files import save_world
    from turtlescout.world.generator import generate_arena

    class RecordingGMapping(GMappingMapper):
        """The default GMapping mapper, remembering every ``update`` call's inputs."""

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.calls: list[tuple] = []  # (odom, bumpers, scan index)
            self.scans: list = []
            self._last_scan = None

        def update(self, scan, odom, bumpers) -> None:
            index = -1
            if scan is not None:
                if scan is not self._last_scan:
                    self.scans.append(scan)
                    self._last_scan = scan
                index = len(self.scans) - 1
            self.calls.append((odom, bumpers, index))
            super().update(scan, odom, bumpers)

    made: list[RecordingGMapping] = []
    default_factory = mapping_base.MAPPERS["gmapping"]

    def factory(mapper_seed: int) -> RecordingGMapping:
        mapper = RecordingGMapping(seed=mapper_seed)
        made.append(mapper)
        return mapper

    world = generate_arena(seed)
    config = RunConfig(world=world, controller="frontier", mapper="gmapping",
                       odometry_noise=noise, seed=0, time_limit_s=time_limit)
    mapping_base.MAPPERS["gmapping"] = factory
    try:
        t0 = time.perf_counter()
        rec = play(config)
        wall = time.perf_counter() - t0
    finally:
        mapping_base.MAPPERS["gmapping"] = default_factory
    if len(made) != 1:
        raise RuntimeError(f"expected one gmapping mapper, the run made {len(made)}")
    mapper = made[0]
    if rec.status != "completed":
        print(f"warning: run status {rec.status}: {rec.error}", file=sys.stderr)

    arrays = _call_arrays(mapper.calls)
    arrays |= _scan_arrays(mapper.scans)
    traj = np.asarray(rec.trajectory, dtype=float).reshape(-1, len(TRAJECTORY_COLUMNS))
    grid = rec.final_map
    with tempfile.TemporaryDirectory() as tmp:
        save_world(world, Path(tmp) / "world.yaml")
        world_yaml = (Path(tmp) / "world.yaml").read_text(encoding="utf-8")
    config_json = {
        "commit": COMMIT, "arena_seed": seed, "controller": config.controller,
        "mapper": config.mapper, "odometry_noise": noise, "seed": config.seed,
        "time_limit_s": time_limit, "scan_noise_std": config.scan_noise_std,
        "governor": config.governor, "world_meta": world.meta, "wall_time_s": wall,
    }
    arrays |= {
        "true_pose": traj[:, 0:4].copy(),
        "trajectory": traj,
        "trajectory_columns": np.array(TRAJECTORY_COLUMNS),
        "metrics_json": np.array(json.dumps(rec.metrics)),
        "config_json": np.array(json.dumps(config_json, default=float)),
        "mapper_params_json": np.array(json.dumps(dataclasses.asdict(mapper.params))),
        "scorer_map_accuracy": np.float64(rec.scorer.map_accuracy(grid)),
        "scorer_coverage": np.float64(rec.scorer.coverage(grid)),
        "map_data": np.asarray(grid.data, dtype=np.int8),
        "map_origin": np.array([grid.origin_x, grid.origin_y]),
        "map_resolution": np.float64(grid.resolution),
        "map_frame_id": np.array(grid.frame_id),
        "world_yaml": np.array(world_yaml),
    }
    _check_map_round_trip(rec, arrays, OccupancyGrid)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{seed}-{noise}.npz"
    np.savez_compressed(path, **arrays)

    m = rec.metrics
    print(f"{path}: {rec.status}, {wall:.1f} s wall, {len(mapper.calls)} update calls, "
          f"{len(mapper.scans)} scans, map_accuracy {m['map_accuracy']}, "
          f"coverage {m['coverage']}, pose_rmse {m['pose_rmse_m']} m")
    old = {
        "obstacles": [dataclasses.asdict(ob) for ob in world.obstacles],
        "start": dataclasses.asdict(world.start),
        "map_accuracy": float(arrays["scorer_map_accuracy"]),
        "coverage": float(arrays["scorer_coverage"]),
    }
    _verify_in_current_code(path, old)
    return path


def _check_map_round_trip(rec, arrays: dict, grid_type) -> None:
    """The stored map, rebuilt as a grid, must score exactly as the run's own map."""
    ox, oy = arrays["map_origin"]
    grid = grid_type(0.0, float(arrays["map_resolution"]), float(ox), float(oy),
                     arrays["map_data"], str(arrays["map_frame_id"]))
    again = (rec.scorer.map_accuracy(grid), rec.scorer.coverage(grid))
    then = (float(arrays["scorer_map_accuracy"]), float(arrays["scorer_coverage"]))
    if again != then:
        raise RuntimeError(f"the stored map scores {again}, the run's map {then}")


def _call_arrays(calls: list[tuple]) -> dict[str, np.ndarray]:
    first = calls[0][0]
    present = _numeric_fields(first)
    columns = [*ODOM_COLUMNS, *(f for f in present if f not in ODOM_COLUMNS)]
    odom = np.array([[float(getattr(o, c)) if c in present else math.nan for c in columns]
                     for o, _, _ in calls])
    bumpers = np.array([(b.left, b.center, b.right) for _, b, _ in calls], dtype=bool)
    events = [(i, e.stamp, int(e.bumper), int(e.state))
              for i, (_, b, _) in enumerate(calls) for e in b.events]
    return {
        "odom": odom,
        "odom_columns": np.array(columns),
        "bumpers": bumpers,
        "bumper_columns": np.array(["left", "center", "right"]),
        "bumper_events": np.array(events, dtype=float).reshape(-1, 4),
        "scan_index": np.array([k for _, _, k in calls], dtype=np.int64),
    }


def _scan_arrays(scans: list) -> dict[str, np.ndarray]:
    head = scans[0]
    scalars = ("angle_min", "angle_max", "angle_increment", "range_min", "range_max")
    for s in scans:
        if any(getattr(s, k) != getattr(head, k) for k in scalars) or len(s.ranges) != len(
            head.ranges
        ):
            raise RuntimeError(f"scan geometry changes at stamp {s.stamp}")
    out = {k: np.float64(getattr(head, k)) for k in scalars}
    out |= {
        "scan_stamp": np.array([s.stamp for s in scans]),
        "ranges": np.stack([np.asarray(s.ranges, dtype=np.float32) for s in scans]),
        "angles": np.asarray(head.angles, dtype=np.float64),
        "scan_frame_id": np.array(head.frame_id),
    }
    return out


def _verify_in_current_code(path: Path, old: dict) -> None:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    result = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--verify", str(path.resolve())],
        input=json.dumps(old), text=True, cwd=REPO, env=env,
    )
    if result.returncode != 0:
        sys.exit(f"{path}: the check with the current code failed")


# --- the check (the current code) ------------------------------------------------------


def verify(path: Path, old: dict | None) -> bool:
    """Load ``world_yaml`` and re-score the map with the current code; print the pairs."""
    import turtlescout
    from turtlescout.contest.scoring import Scorer
    from turtlescout.msgs import OccupancyGrid
    from turtlescout.world.files import load_world

    where = Path(turtlescout.__file__).resolve()
    if not where.is_relative_to(REPO):
        sys.exit(f"--verify: turtlescout comes from {where}, not the current tree {REPO}")
    z = np.load(path)
    metrics = json.loads(str(z["metrics_json"]))
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        yaml_path = Path(tmp) / "world.yaml"
        yaml_path.write_text(str(z["world_yaml"]), encoding="utf-8")
        world = load_world(yaml_path)
    if old is not None:
        same = len(world.obstacles) == len(old["obstacles"])
        worst = 0.0
        for ob, ref in zip(world.obstacles, old["obstacles"], strict=False):
            for key, value in ref.items():
                mine = getattr(ob, key)
                if isinstance(value, str):
                    same &= mine == value
                else:
                    worst = max(worst, abs(float(mine) - value))
        for key in ("x", "y", "yaw"):
            worst = max(worst, abs(getattr(world.start, key) - old["start"][key]))
        same &= worst == 0.0
        ok &= same
        print(f"  world: {len(world.obstacles)} obstacles (old {len(old['obstacles'])}), "
              f"start ({world.start.x}, {world.start.y}, {world.start.yaw:.6f}); "
              f"max |diff| {worst:.3g}: {'same' if same else 'DIFFERENT'}")
    ox, oy = (float(v) for v in z["map_origin"])
    grid = OccupancyGrid(0.0, float(z["map_resolution"]), ox, oy, z["map_data"],
                         str(z["map_frame_id"]))
    scorer = Scorer(world)
    print(f"  explorable: old {metrics['explorable_m2']} m², current Scorer "
          f"{scorer.explorable_m2:.3f} m²")
    pairs = {"map_accuracy": scorer.map_accuracy(grid), "coverage": scorer.coverage(grid)}
    for key, now in pairs.items():
        then = float(old[key]) if old is not None else float(metrics[key])
        good = abs(now - then) <= TOLERANCE
        ok &= good
        print(f"  {key}: old {then:.6f} (metrics {metrics[key]}), current Scorer {now:.6f}, "
              f"diff {now - then:+.2e}: {'ok' if good else 'OFF by more than 1e-3'}")
    return ok


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, help="arena seed (the old generator)")
    parser.add_argument("--noise", default="gazebo", help="odometry noise (default gazebo)")
    parser.add_argument("--time-limit", type=float, default=900.0, help="s (default 900)")
    parser.add_argument("--out", type=Path, help="folder for <seed>-<noise>.npz")
    parser.add_argument("--verify", type=Path, metavar="FILE",
                        help="only check FILE with the current code (old World as JSON on "
                             "stdin, if any)")
    args = parser.parse_args()
    if args.verify is not None:
        text = "" if sys.stdin.isatty() else sys.stdin.read()
        sys.exit(0 if verify(args.verify, json.loads(text) if text.strip() else None) else 1)
    if args.seed is None or args.out is None:
        parser.error("--seed and --out are required")
    record(args.seed, args.noise, args.time_limit, args.out)


if __name__ == "__main__":
    main()

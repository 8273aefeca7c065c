"""SLAM benchmark: the odometry mapper against gmapping, under drifting odometry.

    python3 benchmarks/slam.py [--seeds 200-209] [--time-limit 900] [--controller wander]
                               [--odometry-noise realistic] [--workers 2] [--no-matcher]
                               [--worlds arenas|corridors] [--mappers odometry,gmapping]
                               [--no-speed]

    # the corridor worlds, as the contest runs them, with and without the heading prior:
    python3 benchmarks/slam.py --worlds corridors --controller frontier \\
        --odometry-noise gazebo --mappers gmapping-no-yaw-prior,gmapping --no-speed \\
        --no-matcher

``--mappers`` takes the registered mappers and ``gmapping-no-yaw-prior``: gmapping
without the heading prior from the odometry's covariance (``odometry_yaw_prior``).

1. Full contests on each arena (generated arenas ``--seeds``, or the hand-built
   corridor worlds of :func:`corridor_worlds`) with each mapper: ``map_accuracy``,
   ``pose_rmse_m`` (estimated against true pose, every control step),
   ``final_pose_error_m``, coverage and the real-time factor; then the medians.
2. Milliseconds per filter update at 30 and at 80 particles: one contest's sensor
   stream is recorded, then replayed into gmapping mappers alone (parts 2 and 3 are
   skipped with ``--no-speed``).
3. Memory: the copy-on-write tiles against copying whole grids on every resample.
4. The scan matcher against a reference of GMapping's own (kernel search over the
   cells' mean hit points) on a synthetic map: poses recovered from 0.10 m / 5° and
   from 0.03 m / 1.5° off, with GMapping's settings and with the filter's (whose
   odometry prior deliberately holds large corrections back).

Targets (2-core machine): gmapping median map_accuracy >= 0.98, median pose_rmse_m
<= 0.05 m and clearly below odometry's.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from turtlescout import play
from turtlescout import turtlebot2 as tb
from turtlescout.bench.jobs import parse_seed_range
from turtlescout.robot.mapping.gmapping import (
    TURTLEBOT_PARTICLES,
    GMappingMapper,
    GMappingParams,
)
from turtlescout.robot.mapping.scan_matcher import MOVES, MatchSettings, ScanMatcher
from turtlescout.sim.segment_scan import segment_scan as cast
from turtlescout.world.generator import generate_arena
from turtlescout.world.model import Obstacle, Pose2D, World

MAPPERS = ("odometry", "gmapping")
# gmapping as before the odometry's covariance reached it: no heading prior
NO_YAW_PRIOR = "gmapping-no-yaw-prior"


class NoYawPriorGMapping(GMappingMapper):
    """gmapping without the odometry's heading prior."""

    def __init__(self, seed: int = 0):
        super().__init__(GMappingParams(odometry_yaw_prior=False), seed=seed)


MAPPER_SPECS = {NO_YAW_PRIOR: NoYawPriorGMapping}  # other names are built-in mappers


def seed_range(text: str) -> list[int]:
    return parse_seed_range(text, "--seeds")


# -- corridor worlds ------------------------------------------------------------------
WALL = 0.15  # m, wall thickness
HALF = 3.0  # m, half the side of the 6 x 6 m room's interior


def _box(x0: float, y0: float, x1: float, y1: float) -> Obstacle:
    return Obstacle("box", 0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.6,
                    size_x=abs(x1 - x0), size_y=abs(y1 - y0))


def _room() -> list[Obstacle]:
    h, t = HALF, WALL
    return [_box(-h - t, h, h + t, h + t), _box(-h - t, -h - t, h + t, -h),
            _box(h, -h, h + t, h), _box(-h - t, -h, -h, h)]


def serpentine(n: int, width: float, wall: float = WALL, gap: float = 0.85,
               along_y: bool = False, name: str = "") -> World:
    """``n`` corridors of ``width`` along x from the room's south wall, joined at
    alternating ends by ``gap``-long openings, between walls ``wall`` thick; the room
    beyond them is a solid block. ``along_y`` swaps x and y."""
    h = HALF
    obs = _room()
    y = -h
    for k in range(n - 1):
        y += width
        obs.append(_box(-h, y, h - gap, y + wall) if k % 2 == 0
                   else _box(-h + gap, y, h, y + wall))
        y += wall
    y += width
    if y < h - 0.05:
        obs.append(_box(-h, y, h, h))
    start = Pose2D(-h + 0.5, -h + width / 2, 0.0)
    if along_y:
        obs = [Obstacle("box", o.y, o.x, o.height, size_x=o.size_y, size_y=o.size_x)
               for o in obs]
        start = Pose2D(start.y, start.x, 0.5 * math.pi - start.yaw)
    return World(tuple(obs), start, name=name, source="benchmarks/slam.py")


def comb(teeth: int, main: float, tooth: float, length: float, both: bool = False,
         name: str = "") -> World:
    """A ``main``-wide corridor along x with ``teeth`` dead ends ``tooth`` wide and
    ``length`` long off its north side (and its south side too when ``both``); the
    rest of the room is solid."""
    h, t = HALF, WALL
    obs = _room()
    y0, y1 = (-0.5 * main, 0.5 * main) if both else (-h, -h + main)
    x = -h
    for _ in range(teeth - 1):
        x += tooth
        obs.append(_box(x, y1, x + t, y1 + length))
        if both:
            obs.append(_box(x, y0 - length, x + t, y0))
        x += t
    x += tooth
    obs.append(_box(-h, y1 + length, h, h))
    if x < h - 0.05:
        obs.append(_box(x, y1, h, y1 + length))
    if both:
        obs.append(_box(-h, -h, h, y0 - length))
        if x < h - 0.05:
            obs.append(_box(x, y0 - length, h, y0))
    return World(tuple(obs), Pose2D(-h + 0.5, 0.5 * (y0 + y1), 0.0), name=name,
                 source="benchmarks/slam.py")


def corridor_worlds() -> list[World]:
    """Serpentines of 3, 4 and 6 corridors 0.65-0.9 m wide and two combs of dead
    ends, each in a 6 x 6 m room with 0.15 m walls."""
    return [
        serpentine(4, 0.80, name="serp4-0.80"),
        serpentine(3, 0.75, name="serp3-0.75"),
        serpentine(4, 0.90, wall=0.8, name="serp4-0.90-thick"),
        serpentine(4, 0.65, gap=0.8, name="serp4-0.65"),
        serpentine(3, 0.85, along_y=True, name="serp3-0.85-y"),
        serpentine(6, 0.85, name="serp6-0.85"),
        comb(5, 0.80, 0.75, 2.6, name="comb5"),
        comb(4, 0.85, 0.70, 1.8, both=True, name="comb4x2"),
    ]


def one(job: tuple[str, World, str, str, str, float]) -> dict:
    label, world, mapper, controller, noise, limit = job
    m = play(world, controller, MAPPER_SPECS.get(mapper, mapper), odometry_noise=noise,
             time_limit_s=limit).metrics
    return {
        "arena": label, "mapper": mapper, "status": m["status"],
        "map_accuracy": m["map_accuracy"], "coverage": m["coverage"],
        "pose_rmse_m": m["pose_rmse_m"],
        "final_pose_error_m": m["final_pose_error_m"],
        "realtime_factor": m["realtime_factor"],
    }


# -- 1. contests ---------------------------------------------------------------------
def contests(args) -> list[dict]:
    if args.worlds == "corridors":
        worlds = [(w.name, w) for w in corridor_worlds()]
        what = "corridor worlds"
    else:
        worlds = [(str(s), generate_arena(s)) for s in args.seeds]
        contiguous = args.seeds == list(range(args.seeds[0], args.seeds[-1] + 1))
        what = (f"arenas {args.seeds[0]}-{args.seeds[-1]}" if contiguous
                else "arenas " + ", ".join(map(str, args.seeds)))
    jobs = [(label, w, mp, args.controller, args.odometry_noise, args.time_limit)
            for label, w in worlds for mp in args.mappers]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one, jobs))
    order = {label: i for i, (label, _) in enumerate(worlds)}
    print(f"\n## contests: {args.controller}, {args.time_limit:.0f} s, "
          f"{args.odometry_noise} odometry, {what}")
    print("| arena | mapper | map_accuracy | pose_rmse_m | final_pose_error_m | coverage | RTF |")
    print("|---:|---|---:|---:|---:|---:|---:|")
    for r in sorted(rows, key=lambda r: (order[r["arena"]], r["mapper"])):
        print(f"| {r['arena']} | {r['mapper']} | {r['map_accuracy']:.4f} | "
              f"{r['pose_rmse_m']:.3f} | {r['final_pose_error_m']:.3f} | {r['coverage']:.3f} | "
              f"{r['realtime_factor']:.0f}x |")
    print("\n| mapper | median map_accuracy | median pose_rmse_m | median final_pose_error_m "
          "| median coverage | median RTF (2 jobs at once) |")
    print("|---|---:|---:|---:|---:|---:|")
    for mp in args.mappers:
        rs = [r for r in rows if r["mapper"] == mp]

        def med(key, rs=rs):
            return statistics.median(r[key] for r in rs)

        print(f"| {mp} | {med('map_accuracy'):.4f} | {med('pose_rmse_m'):.3f} | "
              f"{med('final_pose_error_m'):.3f} | {med('coverage'):.3f} | "
              f"{med('realtime_factor'):.0f}x |")
    return rows


# -- 2. and 3. filter speed and memory -----------------------------------------------------
class _Recorder(GMappingMapper):
    stream: list  # (scan, odom, bumpers) of every call

    def update(self, scan, odom, bumpers):
        _Recorder.stream.append((scan, odom, bumpers))
        super().update(scan, odom, bumpers)


def record_stream(args) -> list:
    _Recorder.stream = []
    play(generate_arena(args.seeds[0]), args.controller, _Recorder(seed=0),
         odometry_noise=args.odometry_noise, time_limit_s=args.time_limit)
    return _Recorder.stream


def replay(stream: list, particles: int) -> dict:
    m = GMappingMapper(GMappingParams(particles=particles))
    store = m.store
    cow_time = [0.0]
    make_private = store.make_private

    def timed(keys):
        t0 = time.perf_counter()
        make_private(keys)
        cow_time[0] += time.perf_counter() - t0

    store.make_private = timed
    peak = 0
    t0 = time.perf_counter()
    for scan, odom, bumpers in stream:
        m.update(scan, odom, bumpers)
        m.grid()
        m.pose()
        peak = max(peak, store.slots_in_use())
    wall = time.perf_counter() - t0
    n = m.stats.updates
    cells = store.tiles_y * store.tiles_x * store.tile**2
    grid_bytes = cells * store.tile_bytes // store.tile**2
    # what plain copies would cost: every resampling copies all grids
    full = {name: np.zeros((particles, cells, *a.shape[3:]), a.dtype)
            for name, a in store.pool.items()}
    t1 = time.perf_counter()
    for _ in range(3):
        for a in full.values():
            a[np.arange(particles)[::-1]]
    plain_copy_s = (time.perf_counter() - t1) / 3
    return {
        "particles": particles, "updates": n, "resamples": m.stats.resamples,
        "ms_per_update": 1e3 * m.stats.update_time_s / max(n, 1),
        "replay_s": wall, "cow_ms_per_update": 1e3 * cow_time[0] / max(n, 1),
        "tiles_peak": peak, "tile_kb": store.tile_bytes / 1024,
        "tiles_mb": peak * store.tile_bytes / 2**20,
        "plain_mb": particles * grid_bytes / 2**20,
        "copied_mb": store.stats.bytes_copied / 2**20,
        "copied_tiles": store.stats.copied, "kept_tiles": store.stats.kept,
        "plain_resample_ms": 1e3 * plain_copy_s,
    }


def speed_and_memory(args) -> None:
    stream = record_stream(args)
    rows = [replay(stream, p) for p in (GMappingParams().particles, TURTLEBOT_PARTICLES)]
    print(f"\n## filter updates (arena {args.seeds[0]}'s sensor stream replayed, "
          f"{len(stream)} scans)")
    print("| particles | processed scans | resamplings | ms per update | "
          "of it copy-on-write | whole replay |")
    print("|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['particles']} | {r['updates']} | {r['resamples']} | "
              f"{r['ms_per_update']:.2f} | {r['cow_ms_per_update']:.2f} | {r['replay_s']:.1f} s |")
    print("\n## memory: copy-on-write tiles against whole grids")
    print("| particles | tiles in use (peak) | MB | whole grids MB | tiles copied | "
          "MB copied in the run | kept without copy | one plain resample |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['particles']} | {r['tiles_peak']} ({r['tile_kb']:.0f} KB each) | "
              f"{r['tiles_mb']:.1f} | {r['plain_mb']:.1f} | {r['copied_tiles']} | "
              f"{r['copied_mb']:.1f} | {r['kept_tiles']} | {r['plain_resample_ms']:.1f} ms |")


# -- 4. the scan matcher against GMapping's ------------------------------------------------
class ReferenceMatcher:
    """GMapping's ``ScanMatcher::score`` and ``optimize``, one pose at a time, on the
    hit/visit counts of particle 0 of ``m`` and the mean of the hit points ``x, y``
    of every cell (``PointAccumulator``)."""

    def __init__(self, m: GMappingMapper, st: MatchSettings, x, y, fullness: float = 0.1):
        self.m, self.st, self.fullness = m, st, fullness
        self.hits = m.store.grid("hits", 0)
        self.visits = m.store.grid("visits", 0)
        n = self.hits.shape[0]
        i = np.floor((y - m.origin) / m.params.delta).astype(int)
        j = np.floor((x - m.origin) / m.params.delta).astype(int)
        count = np.zeros((n, n))
        self.mx, self.my = np.zeros((n, n)), np.zeros((n, n))
        np.add.at(count, (i, j), 1)
        np.add.at(self.mx, (i, j), x)
        np.add.at(self.my, (i, j), y)
        self.mx /= np.maximum(count, 1)
        self.my /= np.maximum(count, 1)

    def score(self, pose, ex, ey) -> float:
        m, res = self.m, self.m.params.delta
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        px, py = x + c * ex - s * ey, y + s * ex + c * ey
        lx, ly = x + c * tb.SCAN_OFFSET_X, y + s * tb.SCAN_OFFSET_X
        r = np.hypot(px - lx, py - ly)
        back = res * math.sqrt(2)  # GMapping's freeCellRatio
        fx, fy = px - (px - lx) / r * back, py - (py - ly) / r * back
        ci = np.floor((py - m.origin) / res).astype(int)
        cj = np.floor((px - m.origin) / res).astype(int)
        fi = np.floor((fy - m.origin) / res).astype(int) - ci
        fj = np.floor((fx - m.origin) / res).astype(int) - cj
        occ = self.hits > self.fullness * np.maximum(self.visits, 1e-9)
        mx, my = self.mx, self.my
        best = np.full(px.shape, np.inf)
        k = self.m.params.kernel_size
        for a in range(-k, k + 1):
            for b in range(-k, k + 1):
                i, j = ci + a, cj + b
                ok = occ[i, j] & ~occ[i + fi, j + fj]
                d2 = (px - mx[i, j]) ** 2 + (py - my[i, j]) ** 2
                best = np.where(ok & (d2 < best), d2, best)
        found = np.isfinite(best)
        return float(np.where(found, np.exp(-best / self.st.sigma), 0.0).sum())

    def optimize(self, pose, ex, ey):
        st = self.st
        cur = np.array(pose, float)
        cur_score = self.score(cur, ex, ey)
        best_score, ld, ad, refinement = -1.0, st.lstep, st.astep, 0
        while True:
            if best_score >= cur_score:
                refinement += 1
                ld, ad = ld * 0.5, ad * 0.5
            best_score = cur_score
            best_local = cur
            for move in MOVES:
                cand = cur + move * (ld, ld, ad)
                sc = self.score(cand, ex, ey)
                if sc > cur_score:
                    cur_score, best_local = sc, cand
            cur = best_local
            if not (cur_score > best_score or refinement < st.iterations):
                return cur


def matcher_comparison() -> None:
    m = GMappingMapper(GMappingParams(particles=1))
    gmapping_like = MatchSettings(linear_odometry_reliability=0.0, skip_unknown=False)
    settings = {  # ours with GMapping's settings, ours as in the filter, ours without prior
        "ours, as GMapping": gmapping_like,
        "ours, filter settings": m.matcher_settings,
        "ours, filter settings without the odometry prior":
            MatchSettings(linear_odometry_reliability=0.0),
    }
    hx, hy = [], []
    for k in range(24):
        for x, y in ((0.0, 0.0), (0.3, 0.2), (-0.3, -0.2)):
            pose = (x, y, k * math.pi / 12)
            m.poses[:] = pose
            beams = m._prepare(cast(pose))
            m._integrate(np.array([0]), beams)
            c, s = math.cos(pose[2]), math.sin(pose[2])
            ox, oy = x + c * tb.SCAN_OFFSET_X, y + s * tb.SCAN_OFFSET_X
            hx.append(ox + c * beams.hit_x - s * beams.hit_y)
            hy.append(oy + s * beams.hit_x + c * beams.hit_y)
    ref = ReferenceMatcher(m, gmapping_like, np.concatenate(hx), np.concatenate(hy))
    print("\n## scan matcher on a synthetic room (24 views x 16 start offsets each)")
    print("| start offset | matcher | recovered (1 cell, 1°) | median error | ms per match |")
    print("|---|---|---:|---:|---:|")
    for dist, turn in ((0.10, 5.0), (0.03, 1.5)):
        names = [*settings, "GMapping reference"]
        results = {name: [] for name in names}
        times = dict.fromkeys(names, 0.0)
        for yaw_deg in range(0, 360, 15):
            true = np.array([0.1, -0.1, math.radians(yaw_deg)])
            b = m._prepare(cast(true))
            ours = {name: ScanMatcher(m.field, b.match_x, b.match_y, 8.0, st)
                    for name, st in settings.items()}
            for k in range(16):
                a = (k // 2) * math.pi / 4
                offset = [dist * math.cos(a), dist * math.sin(a), math.radians(turn) * (-1) ** k]
                guess = true + np.array(offset)
                for name in results:
                    t0 = time.perf_counter()
                    if name in ours:
                        pose = ours[name].optimize(guess[None].copy())[0][0]
                    else:
                        pose = ref.optimize(guess, b.match_x, b.match_y)
                    times[name] += time.perf_counter() - t0
                    e = pose - true
                    results[name].append((math.hypot(e[0], e[1]), abs(math.degrees(e[2]))))
        for name, errs in results.items():
            errs = np.array(errs)
            ok = (errs[:, 0] <= m.params.delta) & (errs[:, 1] <= 1.0)
            print(f"| {dist:.2f} m, {turn}° | {name} | {ok.sum()} of {len(ok)} | "
                  f"{100 * np.median(errs[:, 0]):.1f} cm, {np.median(errs[:, 1]):.2f}° | "
                  f"{1e3 * times[name] / len(errs):.1f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=seed_range, default=seed_range("200-209"))
    parser.add_argument("--time-limit", type=float, default=900.0)
    parser.add_argument("--controller", default="wander")
    parser.add_argument("--odometry-noise", default="realistic")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--worlds", choices=("arenas", "corridors"), default="arenas",
                        help="generated arenas (--seeds) or the corridor worlds")
    parser.add_argument("--mappers", type=lambda s: s.split(","), default=list(MAPPERS))
    parser.add_argument("--no-speed", action="store_true", help="skip parts 2 and 3")
    parser.add_argument("--no-matcher", action="store_true", help="skip part 4")
    args = parser.parse_args()
    t0 = time.perf_counter()
    contests(args)
    if not args.no_speed:
        speed_and_memory(args)
    if not args.no_matcher:
        matcher_comparison()
    print(f"\n(benchmark wall time {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()

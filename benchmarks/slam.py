"""SLAM benchmark: the odometry mapper against gmapping, under drifting odometry.

    python3 benchmarks/slam.py [--seeds 200-209] [--time-limit 900] [--controller wander]
                               [--odometry-noise realistic] [--workers 2] [--no-matcher]

1. Full contests on each arena with each mapper: ``map_accuracy``, ``pose_rmse_m``
   (estimated against true pose, every control step), ``final_pose_error_m``,
   coverage and the real-time factor; then the medians.
2. Milliseconds per filter update at 30 and at 80 particles: one contest's sensor
   stream is recorded, then replayed into gmapping mappers alone.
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

from turtlescout import turtlebot2 as tb
from turtlescout.bench.jobs import parse_seed_range
from turtlescout.contest.runner import RunConfig, play
from turtlescout.robot.mapping import base as mapping_base
from turtlescout.robot.mapping.gmapping import (
    TURTLEBOT_PARTICLES,
    GMappingMapper,
    GMappingParams,
)
from turtlescout.robot.mapping.scan_matcher import MOVES, MatchSettings, ScanMatcher
from turtlescout.sim.segment_scan import segment_scan as cast
from turtlescout.world.generator import generate_arena

MAPPERS = ("odometry", "gmapping")


def seed_range(text: str) -> list[int]:
    return parse_seed_range(text, "--seeds")


def one(job: tuple[int, str, str, str, float]) -> dict:
    seed, mapper, controller, noise, limit = job
    rec = play(RunConfig(world=generate_arena(seed), controller=controller, mapper=mapper,
                         odometry_noise=noise, time_limit_s=limit))
    m = rec.metrics
    return {
        "arena": seed, "mapper": mapper, "status": m["status"],
        "map_accuracy": m["map_accuracy"], "coverage": m["coverage"],
        "pose_rmse_m": m["pose_rmse_m"],
        "final_pose_error_m": m["final_pose_error_m"],
        "realtime_factor": m["realtime_factor"],
    }


# -- 1. contests ---------------------------------------------------------------------
def contests(args) -> list[dict]:
    jobs = [(s, mp, args.controller, args.odometry_noise, args.time_limit)
            for s in args.seeds for mp in MAPPERS]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one, jobs))
    print(f"\n## contests: {args.controller}, {args.time_limit:.0f} s, "
          f"{args.odometry_noise} odometry, arenas {args.seeds[0]}-{args.seeds[-1]}")
    print("| arena | mapper | map_accuracy | pose_rmse_m | final_pose_error_m | coverage | RTF |")
    print("|---:|---|---:|---:|---:|---:|---:|")
    for r in sorted(rows, key=lambda r: (r["arena"], r["mapper"])):
        print(f"| {r['arena']} | {r['mapper']} | {r['map_accuracy']:.4f} | "
              f"{r['pose_rmse_m']:.3f} | {r['final_pose_error_m']:.3f} | {r['coverage']:.3f} | "
              f"{r['realtime_factor']:.0f}x |")
    print("\n| mapper | median map_accuracy | median pose_rmse_m | median final_pose_error_m "
          "| median coverage | median RTF (2 jobs at once) |")
    print("|---|---:|---:|---:|---:|---:|")
    for mp in MAPPERS:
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
    mapping_base.MAPPERS["_record"] = lambda seed: _Recorder(seed=seed)
    _Recorder.stream = []
    play(RunConfig(world=generate_arena(args.seeds[0]), controller=args.controller,
                   mapper="_record", odometry_noise=args.odometry_noise,
                   time_limit_s=args.time_limit))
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
    parser.add_argument("--no-matcher", action="store_true", help="skip part 4")
    args = parser.parse_args()
    t0 = time.perf_counter()
    contests(args)
    speed_and_memory(args)
    if not args.no_matcher:
        matcher_comparison()
    print(f"\n(benchmark wall time {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()

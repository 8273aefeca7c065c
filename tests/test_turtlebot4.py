"""The TurtleBot 4 (issue #25): its lidar mounted at a yaw of pi/2, its Create 3
bumper's hazard frames, and the 2026 contest profile."""

import contextlib
import json
import math

import numpy as np
import pytest
from factories import box, room

from turtlescout import play
from turtlescout.descriptions import ROBOTS, TURTLEBOT2, TURTLEBOT4, TURTLEBOT4_A1
from turtlescout.geometry import Pose2D
from turtlescout.msgs import HazardDetection, Twist
from turtlescout.robot.body import bumper_bearings, scan_bearings
from turtlescout.rulebook import contest_profile
from turtlescout.sim import Simulator

LIDAR = TURTLEBOT4.scan
HALF = 2.0  # m, the room's inner half-width
FRONT = 160  # the beam at -pi/2 in the sensor frame: the robot's front


def test_the_front_beam_is_index_160_and_looks_straight_ahead():
    assert LIDAR.beams == 640 and LIDAR.angle_min == -math.pi and LIDAR.angle_max == math.pi
    angles = LIDAR.angle_min + LIDAR.angle_increment * np.arange(LIDAR.beams)
    assert angles[FRONT] == pytest.approx(-math.pi / 2, abs=LIDAR.angle_increment / 2)
    for yaw_deg in (0.0, 90.0, -135.0):
        yaw = math.radians(yaw_deg)
        sim = Simulator(room(half=HALF, start=Pose2D(0.0, 0.0, yaw)), TURTLEBOT4)
        sim.advance(0.2)
        scan = sim.scan()
        t = sim.truth()
        assert scan.frame_id == "rplidar_link" and scan.ranges.size == 640
        # From the lidar (0.04 m behind the centre) straight ahead to the wall faces.
        sx = t.x + LIDAR.offset_x * math.cos(t.yaw)
        sy = t.y + LIDAR.offset_x * math.sin(t.yaw)
        c, s = math.cos(t.yaw), math.sin(t.yaw)
        ahead = min(((HALF if c > 0 else -HALF) - sx) / c if abs(c) > 1e-9 else math.inf,
                    ((HALF if s > 0 else -HALF) - sy) / s if abs(s) > 1e-9 else math.inf)
        assert scan.ranges[FRONT] == pytest.approx(ahead, abs=0.03)
        bearings = scan_bearings(scan, LIDAR)
        assert bearings[FRONT] == pytest.approx(0.0, abs=LIDAR.angle_increment)
        assert abs(bearings[480]) == pytest.approx(math.pi, abs=LIDAR.angle_increment)  # behind
        assert bearings[320] == pytest.approx(math.pi / 2, abs=LIDAR.angle_increment)  # left


def test_a_low_obstacle_is_felt_as_a_bump_with_its_hazard_frame():
    """A 0.1 m brick, under the lidar's 0.193 m plane: only the bumper finds it."""
    brick = box(0.6, -HALF, 0.8, HALF, height=0.1)
    for yaw_deg, frame, side in ((0.0, "bump_front_center", "center"),
                                 (-36.0, "bump_front_left", "left"),
                                 (72.0, "bump_right", "right")):
        world = room(brick, half=HALF, start=Pose2D(0.0, 0.0, math.radians(yaw_deg)))
        sim = Simulator(world, TURTLEBOT4)
        sim.advance(0.2)
        assert np.nanmin(sim.scan().ranges) > 1.0  # the lidar sees over it
        felt = None
        for _ in range(200):
            sim.command(Twist(0.2, 0.0))
            sim.advance(0.1)
            states = sim.bumpers()
            if states.hazards:
                felt = states
                break
        assert felt is not None, f"heading {yaw_deg}: the brick was never felt"
        assert [h.frame_id for h in felt.hazards] == [frame]
        assert all(h.type == HazardDetection.BUMP for h in felt.hazards)
        assert (felt.left, felt.center, felt.right) == (side == "left", side == "center",
                                                        side == "right")


def test_the_turtlebot_2_reports_no_hazards():
    sim = Simulator(room(box(0.6, -1.0, 0.8, 1.0, height=0.1), half=HALF), TURTLEBOT2)
    for _ in range(60):
        sim.command(Twist(0.2, 0.0))
        sim.advance(0.1)
        states = sim.bumpers()
        assert states.hazards == ()
    assert states.center


def test_the_create_3_bumper_spans_its_five_zones():
    zones = TURTLEBOT4.bumpers.zones
    assert [z.name for z in zones] == ["bump_left", "bump_front_left", "bump_front_center",
                                       "bump_front_right", "bump_right"]
    assert TURTLEBOT4.bumpers.zone_at(0.0).name == "bump_front_center"
    assert TURTLEBOT4.bumpers.zone_at(math.radians(20.0)).name == "bump_front_left"
    assert TURTLEBOT4.bumpers.zone_at(math.radians(-60.0)).name == "bump_right"
    assert TURTLEBOT4.bumpers.zone_at(math.radians(120.0)) is None  # behind
    bearings = bumper_bearings(TURTLEBOT4.bumpers)
    assert math.degrees(max(bearings.values())) == pytest.approx(54.0)


def test_the_2026_profile_is_the_turtlebot_4_for_480_s():
    profile = contest_profile("mie443-2026")
    assert profile.robot is TURTLEBOT4 and profile.mapper == "graph"  # slam_toolbox's kind
    assert profile.rules.time_limit_s == 480.0 and profile.rules.control_rate_hz == 10.0
    assert set(ROBOTS) >= {"turtlebot2", "turtlebot4", "turtlebot4-a1"}
    assert TURTLEBOT4_A1.scan.rate_hz == 10.0 and LIDAR.rate_hz == 62.0


def test_a_2026_contest_plays_the_turtlebot_4():
    result = play(0, "frontier", contest="mie443-2026", time_limit_s=30)
    m = result.metrics
    assert result.status.value == "completed", result.error
    assert m["robot"] == "turtlebot4" and m["contest"] == "mie443-2026"
    assert (m["mapper"], m["mapper_profile"]) == ("graph", "slam-toolbox")
    assert m["coverage"] > 0.3  # 30 s of a 360-degree lidar
    assert m["speed_violation_s"] == 0.0


def test_the_command_line_plays_the_2026_contest(tmp_path, capsys):
    from turtlescout.cli import main

    out = tmp_path / "run"
    code = main(["run", "--contest", "mie443-2026", "--time-limit", "15", "--out", str(out),
                 "--json", "--quiet"])
    assert code == 0
    lines = capsys.readouterr().out.strip().splitlines()
    metrics = json.loads(lines[-1])
    assert (metrics["robot"], metrics["contest"]) == ("turtlebot4", "mie443-2026")
    assert metrics["time_limit_s"] == 15.0
    assert "(turtlebot4, mie443-2026; " in lines[0]


@pytest.mark.parametrize(("argv", "message"), [
    (["run", "--contest", "mie443-1999"], "invalid choice: 'mie443-1999'"),
    (["run", "--robot", "turtlebot3"], "invalid choice: 'turtlebot3'"),
    (["ros", "sim", "--robot", "turtlebot4", "--ros", "1"],
     "--robot turtlebot4: the TurtleBot 4 is ROS 2 only"),
])
def test_unknown_contests_and_robots_are_one_line(argv, message, capsys):
    from turtlescout.cli import main

    with contextlib.suppress(SystemExit):
        assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) <= 3 and message in err[-1]


def test_bench_plays_the_2026_contest(tmp_path):
    """``bench --contest mie443-2026``: every job is the TurtleBot 4's, the keys say so,
    and the time limit is the contest's unless given."""
    from turtlescout.bench.results import read_results
    from turtlescout.cli import main

    out = tmp_path / "sweep"
    code = main(["bench", "--contest", "mie443-2026", "--arena-seeds", "0", "--time-limit", "10",
                 "--workers", "1", "--out", str(out), "--quiet"])
    assert code == 0
    rows = read_results(out / "results.jsonl").rows
    assert len(rows) == 1 and rows[0]["status"] == "completed"
    assert rows[0]["robot"] == "turtlebot4" and rows[0]["contest"] == "mie443-2026"
    assert "contest=mie443-2026" in rows[0]["key"]


def test_a_turtlebot_2_controller_refuses_the_turtlebot_4_in_one_line():
    """team7 reads the Kinect's 60-degree scan and the Kobuki's bumpers (ForRobots)."""
    from turtlescout.errors import InputError

    with pytest.raises(InputError, match=r"^controller team7: written for turtlebot2 \(it "
                                         r"depends on its sensors\), not for turtlebot4$"):
        play(0, "team7", contest="mie443-2026", time_limit_s=5)
    assert play(0, "team7", time_limit_s=5).status.value == "completed"


# -- what the mapper and the explorer take from a 360-degree scan --------------------------
def test_the_mappers_thinning_follows_the_scans_field_of_view():
    from dataclasses import replace

    from turtlescout.robot.mapping.gmapping import PROFILES, TUNED_FOV, for_scan, make_gmapping

    plus_fast = PROFILES["gmapping-plus-fast"][0]
    # the TurtleBot 2's Kinect: exactly today's parameters
    tb2 = make_gmapping("gmapping-plus-fast", 0, TURTLEBOT2).params
    assert tb2 == plus_fast
    assert (tb2.free_spacing, tb2.hit_spacing, tb2.match_stride) == (1.0, 0.5, 8)
    assert (tb2.max_urange, tb2.linear_update, tb2.angular_update) == (6.0, 0.1, 0.2)
    # the TurtleBot 4's lidar: free space thinned by its 360 / 60 degree view, the rest as is
    tb4 = make_gmapping("gmapping-plus-fast", 0, TURTLEBOT4).params
    assert tb4.free_spacing == pytest.approx(2 * math.pi / TUNED_FOV) == pytest.approx(6.0)
    assert replace(tb4, free_spacing=plus_fast.free_spacing) == plus_fast
    # derived from the description, not the robot's name: a 180-degree lidar on a TB2
    half = replace(TURTLEBOT2, scan=replace(TURTLEBOT4.scan, angle_min=-math.pi / 2,
                                            angle_max=math.pi / 2))
    assert for_scan(plus_fast, half.scan).free_spacing == pytest.approx(3.0)
    # GMapping's own profile integrates every beam: nothing to thin
    assert for_scan(PROFILES["gmapping"][0], TURTLEBOT4.scan) == PROFILES["gmapping"][0]


def test_a_360_degree_scan_ranks_views_without_turns_or_spins():
    from turtlescout.msgs import OccupancyGrid
    from turtlescout.robot.planning.costmap import CostmapParams, build_costmap
    from turtlescout.robot.planning.travel_time import TravelTimes
    from turtlescout.robot.planning.viewpoints import ViewpointParams, rank_viewpoints

    data = np.zeros((120, 120), dtype=np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    data[20:60, 70:110] = -1  # an unseen room to the north-east
    grid = OccupancyGrid(0.0, 0.05, -3.0, -3.0, data)
    rules = contest_profile("mie443-2026").rules
    views = ViewpointParams.for_robot(TURTLEBOT4)
    assert views.scan_all_around and not ViewpointParams.for_robot(TURTLEBOT2).scan_all_around
    cm = build_costmap(grid, None, (-2.0, -2.0), params=CostmapParams.for_robot(TURTLEBOT4, rules))
    times = TravelTimes(cm, cm.cell(-2.0, -2.0))
    ranked = rank_viewpoints(grid, cm, times, 0.0, views)
    assert ranked and not any(v.spin for v in ranked)
    for v in ranked[:10]:  # the gain is the whole circle's, the cost only the travel
        assert v.utility == pytest.approx(v.gain - views.area_per_second * v.travel_s)


def test_the_turtlebot_4_explores_without_spinning_on_the_spot():
    """A 360-degree scan is a look around: no scouting spin at the start, and the first
    plan comes at once."""
    from conftest import Recorder

    from turtlescout.robot.controllers.frontier import Frontier, State

    controller, rec = Frontier(), Recorder()
    play(room(box(0.8, 0.8, 1.2, 1.2)), controller, "odometry", contest="mie443-2026",
         time_limit_s=6.0, observers=[rec])
    assert rec.frames and controller.spins  # the first scan counted as the look around
    assert controller.state is not State.SCOUT
    turning = [f for f in rec.frames
               if f.command.linear_x == 0.0 and abs(f.command.angular_z) > 0.5]
    assert len(turning) < 20  # a scouting spin at 0.8 rad/s: 80 frames

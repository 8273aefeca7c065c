"""The contest's rules, as data: :class:`ContestRules`, and the contest profiles that
pick a robot, its rules and the default mapper (``--contest``).

The run carries its rules (``RunConfig.rules``): the speed governor, the referee, the
controllers (through ``ControllerInfo``) and the runner all read them there, so no
rule is written twice.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from turtlescout.descriptions import TURTLEBOT2, TURTLEBOT4, RobotDescription
from turtlescout.errors import InputError, check_number


@dataclass(frozen=True)
class ContestRules:
    """Speeds in m/s, the near-obstacle clearance from the body edge in m, the time
    limit in simulated s and the control rate in Hz."""

    max_speed: float
    near_speed: float  # the speed limit within near_clearance of an obstacle
    near_clearance: float
    time_limit_s: float
    control_rate_hz: float

    @property
    def control_period_s(self) -> float:
        return 1.0 / self.control_rate_hz

    def check(self, name: str = "rules") -> None:
        """Raise :class:`InputError` unless every rule is a finite number > 0 (the
        clearance may be 0)."""
        for f in fields(self):
            check_number(getattr(self, f.name), f"{name}.{f.name}",
                         positive=f.name != "near_clearance")


@dataclass(frozen=True)
class ContestProfile:
    """One contest as a course ran it: its robot, rules and default mapper."""

    name: str
    robot: RobotDescription
    rules: ContestRules
    mapper: str


MIE443_2021 = ContestProfile(
    name="mie443-2021",
    robot=TURTLEBOT2,
    # 0.25 m/s at most, 0.1 m/s within 0.3 m of an obstacle, 15 minutes.
    rules=ContestRules(max_speed=0.25, near_speed=0.1, near_clearance=0.3,
                       time_limit_s=900.0, control_rate_hz=10.0),
    mapper="gmapping-plus-fast",
)
MIE443_2026 = ContestProfile(
    name="mie443-2026",
    robot=TURTLEBOT4,
    # 480 s and a 10 Hz loop, as the course's 2026 template node runs. The speed rules
    # could not be confirmed from a course source: the 2021 rules are assumed.
    rules=ContestRules(max_speed=0.25, near_speed=0.1, near_clearance=0.3,
                       time_limit_s=480.0, control_rate_hz=10.0),
    # The course's slam_toolbox, as a pose graph: on the 360° scan it maps as well as
    # gmapping-plus-fast, with a third of its pose error, in less time
    # (benchmarks/graph_slam.py; docs/mapping.md).
    mapper="graph",
)
CONTESTS = {profile.name: profile for profile in (MIE443_2021, MIE443_2026)}
DEFAULT_CONTEST = MIE443_2021


def contest_profile(contest: str | ContestProfile) -> ContestProfile:
    """The profile named ``contest`` (``--contest``), or ``contest`` itself.

    Raises
    ------
    InputError
        An unknown name.
    """
    if isinstance(contest, ContestProfile):
        return contest
    if isinstance(contest, str) and contest in CONTESTS:
        return CONTESTS[contest]
    raise InputError(f"contest: unknown {contest!r} (known: {', '.join(CONTESTS)})")

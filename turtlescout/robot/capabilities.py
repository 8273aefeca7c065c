"""The optional capabilities of a controller or a mapper, declared.

A controller needs only ``reset`` and ``step``
(:class:`~turtlescout.robot.controllers.base.Controller`), a mapper only ``update``,
``grid`` and ``pose`` (:class:`~turtlescout.robot.mapping.base.Mapper`). Each of these
protocols is one more thing it may offer; the contest asks with ``isinstance``:

=====================  =============================  =================================
protocol               member                         used for
=====================  =============================  =================================
:class:`Labelled`      ``label: str``                 its name in metrics, recordings
:class:`ReportsStatus` ``status``: a str or an enum   the live view, the logs
:class:`StateMachine`  ``state``: an enum             the same, when there is no status
:class:`ReportsExploration` ``explored_at_s``         ``metrics.json``'s ``explored_at_s``
:class:`Closeable`     ``close()``                    called once when the run ends
:class:`StartsAhead`   ``wait_started()``             a controller loading elsewhere
:class:`Profiled`      ``profile: str``               a mapper's parameter profile
:class:`KeepsTrajectory` ``trajectory()``             a mapper's best-pose history
:class:`ForRobots`     ``robots: tuple[str, ...]``    the robots it is written for
=====================  =============================  =================================
"""

from __future__ import annotations

from collections.abc import Callable
from enum import Enum
from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class Labelled(Protocol):
    """Has a name for the metrics and recordings, e.g. ``ros1 node (./contest1)``."""

    label: str


@runtime_checkable
class ForRobots(Protocol):
    """Written for these robots only (their description's ``name``, e.g.
    ``turtlebot2``): it depends on their sensors, so a run of another robot refuses it."""

    robots: tuple[str, ...]


@runtime_checkable
class ReportsStatus(Protocol):
    """Says what it is doing now: a str, or an enum whose value is one."""

    status: Any


@runtime_checkable
class StateMachine(Protocol):
    """An explicit state machine: ``state`` is one of its named states (an enum)."""

    state: Any


@runtime_checkable
class ReportsExploration(Protocol):
    """Says when it had explored the arena (simulated s), or None while it has not."""

    explored_at_s: float | None


@runtime_checkable
class Closeable(Protocol):
    """Holds a resource (a child process, a socket) that ``close()`` gives back."""

    def close(self) -> None: ...


@runtime_checkable
class StartsAhead(Protocol):
    """Loads in another process while the contest sets up; ``wait_started()`` waits."""

    def wait_started(self) -> None: ...


@runtime_checkable
class Profiled(Protocol):
    """A mapper with a named parameter profile, e.g. ``fast, 30 particles``."""

    profile: str | None


@runtime_checkable
class ClosesLoops(Protocol):
    """A mapper with a pose graph: how many loop-closure edges it accepted, and where
    they are: rows ``t, x0, y0, x1, y1`` (the time the edge was added, and its two
    nodes at their optimised poses, map frame)."""

    loop_closures: int

    def loop_segments(self) -> list[tuple[float, float, float, float, float]]: ...


@runtime_checkable
class KeepsTrajectory(Protocol):
    """A mapper that keeps its best pose history: ``(n, 4)`` rows ``t, x, y, yaw`` (None
    when it keeps none after all: a user's mapper in its own process)."""

    def trajectory(self) -> Any: ...


def label_of(part: object) -> str | None:
    """``part``'s label, if it has one that is a str."""
    if isinstance(part, Labelled) and isinstance(part.label, str):
        return part.label
    return None


def status_of(part: object) -> str | None:
    """What ``part`` says it is doing: its ``status``, else its ``state`` (an enum's
    value), else None."""
    return status_reader(part)()


def status_reader(part: object) -> Callable[[], str | None]:
    """A function giving :func:`status_of` ``part``, its capabilities asked once (the
    contest reads the status every control step)."""
    reports = part if isinstance(part, ReportsStatus) else None
    machine = part if isinstance(part, StateMachine) else None
    if reports is None and machine is None:
        return _no_status

    def read() -> str | None:
        value = reports.status if reports is not None else None
        if value is None and machine is not None:
            value = machine.state
        if value is None:
            return None
        return str(value.value if isinstance(value, Enum) else value)

    return read


def _no_status() -> None:
    return None

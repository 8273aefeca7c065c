"""What a part says it is doing: its status, else its state, asked once per run."""

import enum

from turtlescout.robot.capabilities import status_of, status_reader


class Mode(enum.Enum):
    IDLE = "idle"
    MOVING = "moving"


class WithStatus:
    def __init__(self):
        self.status = "looking"
        self.state = Mode.IDLE


class WithState:
    def __init__(self):
        self.state = Mode.IDLE


def test_the_status_comes_first_then_the_state_s_value_then_none():
    part = WithStatus()
    assert status_of(part) == "looking"
    part.status = None
    assert status_of(part) == "idle"
    assert status_of(WithState()) == "idle"
    assert status_of(object()) is None


def test_a_reader_follows_the_part_as_it_changes():
    part, machine = WithStatus(), WithState()
    read, read_state = status_reader(part), status_reader(machine)
    part.status = Mode.MOVING
    machine.state = Mode.MOVING
    assert read() == "moving" and read_state() == "moving"
    part.status = None
    assert read() == "idle"
    assert status_reader(object())() is None

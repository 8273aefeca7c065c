"""Small hand-built arenas, a frame recorder and an explore helper for controller tests."""

from turtlescout.world.model import Obstacle


def box(x, y, sx, sy, h=0.6, name=""):
    """A box obstacle, 0.6 m high (visible) unless ``h`` says otherwise."""
    return Obstacle("box", x, y, h, size_x=sx, size_y=sy, name=name)


def walls(w=6.0, h=6.0):
    """The four 0.15 m boundary walls of a w-by-h interior centred on the origin."""
    return (box(0, h / 2 + 0.075, w + 0.3, 0.15), box(0, -h / 2 - 0.075, w + 0.3, 0.15),
            box(w / 2 + 0.075, 0, 0.15, h + 0.3), box(-w / 2 - 0.075, 0, 0.15, h + 0.3))


class Recorder:
    """A run observer keeping every StepFrame."""

    def __init__(self):
        self.frames = []

    def on_start(self, config):
        pass

    def on_step(self, frame):
        self.frames.append(frame)

    def on_end(self, record):
        pass


def explore(world, seconds, monkeypatch):
    """Play ``world`` with a fresh frontier explorer; the record, the frames and it."""
    import turtlescout.contest.runner as runner
    from turtlescout.contest.runner import RunConfig, play
    from turtlescout.robot.controllers.frontier import Frontier

    controller = Frontier()
    monkeypatch.setattr(runner, "load_controller", lambda spec: controller)
    rec = Recorder()
    record = play(RunConfig(world=world, controller="frontier", time_limit_s=seconds),
                  observers=[rec])
    return record, rec.frames, controller

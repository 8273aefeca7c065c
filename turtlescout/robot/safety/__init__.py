"""Safety: the speed governor every command passes through."""

from turtlescout.robot.safety.governor import GovernorConfig, SpeedGovernor

__all__ = ["GovernorConfig", "SpeedGovernor"]

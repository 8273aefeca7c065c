"""turtlescout: a TurtleBot 2 exploration contest in one pip install.

Data flows one way::

    world -> sim -> msgs -> robot -> contest -> outputs

The robot stack (:mod:`turtlescout.robot`) sees only :mod:`turtlescout.msgs`.
"""

__version__ = "0.1.0"

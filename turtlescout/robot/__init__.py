"""The robot stack: mapping, controllers and the safety governor.

It sees only :mod:`turtlescout.msgs`, never the simulator or ground truth, so the
same code can drive a real TurtleBot.
"""

"""Planning on the robot's own map: costmap, travel times, frontiers, information gain,
path following. Used by the frontier explorer; sees only messages."""

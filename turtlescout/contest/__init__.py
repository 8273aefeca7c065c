"""The contest: runner, referee and scoring (ground truth; never steers the robot)."""

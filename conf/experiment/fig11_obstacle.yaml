# @package _global_
# Paper Fig. 11: two robots around an obstacle.
# Run: python -m activeslam experiment=fig11_obstacle
defaults:
  - override /scenario: two_robot_obstacle
  - override /cost: terminal_trace
  - override /optimizer: cem

cost:
  w_trace: 1.0e5

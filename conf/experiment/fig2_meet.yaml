# @package _global_
# Paper Figs. 2-3: two robots meet at [5, 14].
# Run: python -m activeslam experiment=fig2_meet
defaults:
  - override /scenario: two_robot_meet
  - override /cost: terminal_trace
  - override /optimizer: cem

cost:
  w_trace: 1.0e5

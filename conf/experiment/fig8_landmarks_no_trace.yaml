# @package _global_
# Paper Fig. 8: through landmarks, trace not in the cost.
# Run: python -m activeslam experiment=fig8_landmarks_no_trace
defaults:
  - override /scenario: two_robot_landmarks
  - override /cost: terminal_trace
  - override /optimizer: cem

cost:
  w_trace: 0

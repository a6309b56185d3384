# @package _global_
# two_robot_no_landmarks at reduced scale: the paper's horizon (T = 50 s) and path length in 5x coarser steps.
# Used by the reduced studies as +study/reduced=two_robot_no_landmarks (sets the scenario too).
defaults:
  - override /scenario: two_robot_no_landmarks

scenario:
  dt: 0.25            # 5x the paper's 0.05 s
  horizon_steps: 200  # T = 200 x 0.25 = 50 s, the paper's horizon

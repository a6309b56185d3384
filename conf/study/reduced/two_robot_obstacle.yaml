# @package _global_
# two_robot_obstacle at reduced scale: the paper's horizon (T = 75 s) and path length in 5x coarser steps.
# Used by the reduced studies as +study/reduced=two_robot_obstacle (sets the scenario too).
defaults:
  - override /scenario: two_robot_obstacle

scenario:
  dt: 0.25            # 5x the paper's 0.05 s
  horizon_steps: 300  # T = 300 x 0.25 = 75 s, the paper's horizon

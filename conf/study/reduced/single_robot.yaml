# @package _global_
# single_robot at reduced scale: the paper's horizon (T = 50 s) and path length in 5x coarser steps.
# Used by the reduced studies as +study/reduced=single_robot (sets the scenario too).
defaults:
  - override /scenario: single_robot

scenario:
  dt: 0.25            # 5x the paper's 0.05 s
  horizon_steps: 200  # T = 200 x 0.25 = 50 s, the paper's horizon

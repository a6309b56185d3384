# @package _global_
# Optimizers at equal compute (was studies/compare_optimizers.py): every optimizer on the single
# robot and the two robots with landmarks at profile=reduced, the same budget of 1000 rollouts,
# seeds 0-4, the default estimator and cost, 10-run Monte Carlo evaluation: 40 jobs.
#   python -m activeslam -m +study=compare_optimizers
#   python -m activeslam -m +study=compare_optimizers optimizer.max_rollouts=2000   # other budget
defaults:
  - override /profile: reduced
  - override /hydra/launcher: parallel

optimizer:
  max_rollouts: 1000
  max_iterations: null
evaluation:
  runs: 10
output:
  figures: false

hydra:
  sweep:
    dir: multirun/compare_optimizers/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      scenario: single_robot,two_robot_landmarks
      optimizer: cem,pi2,scp,casadi
      seed: range(5)

# @package _global_
# Optimizers at equal compute: every optimizer (and the random floor) on the single robot and
# the two robots with landmarks at reduced scale, the same budget of 1000 rollouts,
# seeds 0-4, the default estimator and cost, 10-run Monte Carlo evaluation: 50 jobs.
#   python -m activeslam -m +study=compare_optimizers
#   python -m activeslam -m +study=compare_optimizers budget.max_rollouts=2000   # other budget
defaults:
  - override /hydra/launcher: parallel
  - override /profile: reduced   # dt = 0.25: the paper's horizons in 5x coarser steps

budget:
  max_rollouts: 1000   # the shared budget every optimizer honours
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
      optimizer: random,cem,pi2,scp,casadi
      seed: range(5)

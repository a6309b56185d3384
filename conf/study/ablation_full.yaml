# @package _global_
# Ablation of estimator x cost x optimizer, full profile for a cluster: every scenario of the
# paper at the paper's scale (dt = 0.05 s), seeds 0-9, 3000 rollouts per run (CE's default
# compute, 30 x 100), 50-run Monte Carlo evaluation: 3 x 2 x 4 x 5 x 10 = 1200 jobs.
#   python -m activeslam -m +study=ablation_full hydra.launcher.partition=<partition>
# Runs on Slurm through submitit (conf/hydra/launcher/slurm.yaml: 1 cpu, 4 GB, 120 min per job);
# locally: add hydra/launcher=parallel hydra.launcher.n_jobs=<cores>.
defaults:
  - override /profile: paper
  - override /hydra/launcher: slurm

budget:
  max_rollouts: 3000       # the shared budget (rollout equivalents for the gradient methods)
evaluation:
  runs: 50
output:
  figures: false

hydra:
  sweep:
    dir: multirun/ablation_full/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      scenario: single_robot,two_robot_meet,two_robot_no_landmarks,two_robot_landmarks,two_robot_obstacle
      estimator: ekf,joseph_ekf,ukf
      cost: terminal_trace,information_gain
      optimizer: cem,pi2,scp,casadi
      seed: range(10)

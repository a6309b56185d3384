# @package _global_
# Ablation of estimator x cost x optimizer, reduced profile: 3 x 2 x 4 = 24 combinations on two of
# the paper's scenarios (single robot, Fig. 1; two robots with landmarks, Figs. 8-10) at
# profile=reduced (the paper's horizons in seconds, dt = 0.25 s), seeds 0 and 1: 96 jobs, every
# optimizer at the same budget of 300 rollouts, scored by the same 10-run Monte Carlo evaluation.
# Sized to finish on 2 cores in under 30 minutes with joblib (n_jobs=2).
#   python -m activeslam -m +study=ablation
#   python -m activeslam -m +study=ablation resume=true hydra.sweep.dir=<its folder>   # finish it
# The full profile for a cluster: +study=ablation_full. Reading the table: docs/results.md.
defaults:
  - override /hydra/launcher: parallel    # joblib, n_jobs=2 (conf/hydra/launcher/parallel.yaml)
  - override /profile: reduced            # dt = 0.25: the paper's horizons in 5x coarser steps

budget:
  max_rollouts: 300        # the shared budget every optimizer honours (rollout equivalents for
                           # the gradient methods); iteration caps are far above it
evaluation:
  runs: 10                 # Monte Carlo executions of each best plan (the reduced profile's 20
                           # would not fit 30 minutes on 2 cores; 50 at full scale)
output:
  figures: false           # the report draws from trajectory.npz / history.parquet instead

hydra:
  sweep:
    dir: multirun/ablation/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      scenario: single_robot,two_robot_landmarks
      estimator: ekf,joseph_ekf,ukf
      cost: terminal_trace,information_gain
      optimizer: cem,pi2,scp,casadi
      seed: 0,1

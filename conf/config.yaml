# activeslam: one planning run. Choose an option per group, e.g.
#   python -m activeslam scenario=two_robot_meet estimator=ukf optimizer=cem cost.w_trace=0
defaults:
  - scenario: single_robot
  - estimator: joseph_ekf
  - cost: terminal_trace
  - optimizer: cem
  - _self_
  - experiment: null    # a preset from conf/experiment/, e.g. experiment=fig1_trace
  - profile: paper      # paper scale, or profile=reduced (dt = 0.25, fewer evaluation runs);
                        # last, so that it overrides the scenario and the experiment

seed: 0                  # seeds the optimizer (and the planning rollouts' noise if enabled)

planning:
  rollout_noise: false   # plan on the deterministic belief rollout (maximum-likelihood
                         # measurements); true: each sampled plan gets its own noise draw

evaluation:
  runs: 50               # M noisy executions of the best plan
  seed: 20261213         # fixed evaluation seed: identical noise for every optimizer

output:
  figures: true
  sampled_trajectories: 30   # sampled plans drawn faintly in plan.png

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${hydra:runtime.choices.scenario}_${hydra:runtime.choices.optimizer}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra:job.num}
  job:
    chdir: false

# activeslam: one planning run. Choose an option per group, e.g.
#   python -m activeslam scenario=two_robot_meet estimator=ukf optimizer=cem cost.w_trace=0
defaults:
  - scenario: single_robot
  - estimator: joseph_ekf
  - cost: terminal_trace
  - optimizer: cem
  - execution: open_loop   # or execution=closed_loop: replan from the belief while executing
  - _self_
  - experiment: null    # a preset from conf/experiment/, e.g. experiment=fig1_trace
  - profile: paper      # paper scale, or profile=reduced (dt = 0.25, fewer evaluation runs);
                        # last, so that it overrides the scenario and the experiment
  - override hydra/job_logging: stdout   # log lines to the screen only: no empty app.log

seed: 0                  # seeds the optimizer (and the planning rollouts' noise if enabled)

budget:                  # shared by every optimizer, built-in or plug-in (optimizers/base.py);
  max_rollouts: null     #   null: the optimizer's own YAML value. Set e.g. budget.max_rollouts=1000
  max_iterations: null   #   for an equal-compute sweep over optimizers (gradient methods are
  max_wall_time_s: null  #   charged 5 rollouts per gradient)

planning:
  rollout_noise: false   # plan on the deterministic belief rollout (maximum-likelihood
                         # measurements); true: each sampled plan gets its own noise draw
  obstacles: true        # false: plan as if the scenario had no obstacle; the executions still
                         # meet them (a control run: does the planner avoid them? open loop only)

backend: auto            # rollouts: auto (the compiled kernel where one applies, else numpy),
                         # numpy (the reference), numba (require the kernel), or torch (the
                         # reference code on torch tensors; EKF / Joseph EKF)
device: cpu              # where backend=torch computes: cpu, or cuda (an error without CUDA)

evaluation:
  runs: 50               # M noisy executions of the best plan
  seed: 20261213         # with the run seed, seeds the evaluation noise: identical noise for
                         # every optimizer at one seed, independent noise across seeds
  wheel_noise_scale: 1.0 # the true wheel noise as a multiple of the scenario's, which the filter
                         # assumes: 1, the paper's; 2, a filter that underestimates its noise

output:
  figures: true
  sampled_trajectories: 30   # sampled plans drawn faintly in plan.png

resume: false            # multirun into an existing sweep folder: skip the jobs whose row is ok,
                         # run the missing and failed ones (docs/results.md, "Resume")
threads: null            # BLAS / OpenMP / numba threads per job; null: 1 in a multirun (parallel
                         # jobs must not oversubscribe the cores), the libraries' default otherwise

hydra:
  run:
    # microseconds in the name: two single runs started in the same second never share a folder
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}_${hydra:runtime.choices.scenario}_${hydra:runtime.choices.optimizer}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    # a job's folder is named by its overrides, so a rerun (resume=true) finds it again
    subdir: ${activeslam_job_dir:${hydra:job.override_dirname}}
  help:                  # --help: Hydra's header, then the options marked experimental
    header: "${hydra.help.app_name} is powered by Hydra.\n\n${activeslam_experimental:}"
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [resume, threads]   # neither changes a result
  callbacks:
    sweep:               # pins threads; writes results.parquet / .csv when the sweep ends
      _target_: activeslam.experiments.sweep.SweepCallback

# Gradient baseline: IPOPT (L-BFGS) on the problem's smoothed CasADi form, multi-start; each
# start's plans are scored by the same numpy evaluation as every other optimizer's
# (optimizers/casadi_opt.py; the smoothed model: activeslam/rollout/smoothed.py, its CasADi graph
# activeslam/planning/symbolic.py).
_target_: activeslam.optimizers.casadi_opt.CasadiGradient
restarts: 2            # starts after the first (the init mean), drawn from N(init_mean, init_std^2)
                       # by optimizers/runner.py once the previous start ends
sharpness: null        # sensing-range smoothing, 1/m (null: the problem's default, 10); a list
                       # such as [5.0, 20.0, 80.0] solves each start coarse to fine (continuation)
max_iter: 100          # IPOPT iterations per start (per stage with a sharpness list)
max_iterations: 300    # budget: IPOPT iterations summed over all starts (null: no limit)
max_rollouts: null     # budget in rollout-equivalents, 5 per gradient (casadi_tools.GRADIENT_COST)
                       # (null: no limit); budget.max_rollouts overrides it for every optimizer
max_wall_time_s: null  # budget: wall-clock seconds (null: no limit)
tol: 1.0e-6            # IPOPT's tol (acceptable_tol is 100x)
stall_tol: 1.0e-4      # a start stops when its smoothed objective stayed within this relative
stall_patience: 10     #   band for this many feasible iterations (stall_tol 0: IPOPT's tests only)
score_iterates: 10     # plans per start scored by problem.evaluate (one batch): the plan it ends
                       # with and iterates spread along its path; the best numpy score wins
constraint_margin: 1.0e-3  # tighten each finite constraint bound by this x max(1, |bound|)
constraint_stride: 10  # constrain obstacle clearance every this many steps (and the last)
lbfgs_memory: 10       # L-BFGS history (IPOPT's limited_memory_max_history)
ipopt_options: {}      # further IPOPT options by name, overriding ours ({mu_strategy: adaptive})

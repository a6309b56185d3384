# Gradient baseline: IPOPT (L-BFGS) on the problem's smoothed CasADi form, multi-start; every
# start's plan is scored by the same numpy evaluation as the other optimizers
# (optimizers/casadi_opt.py; the smoothed model: activeslam/symbolic.py).
_target_: optimizers.casadi_opt.CasadiGradient
restarts: 2            # starts after the first (the init mean), drawn from N(init_mean, init_std^2)
sharpness: null        # sensing-range smoothing, 1/m (null: the problem's default, 10); a list
                       # such as [3.0, 10.0, 30.0] solves each start coarse-to-fine (continuation)
max_iter: 100          # IPOPT iterations per start (per stage with a sharpness list)
max_iterations: 300    # budget: IPOPT iterations summed over all starts (null: no limit)
max_rollouts: null     # budget in rollout-equivalents (null: no limit); set it for equal-compute
                       # comparisons with the sampling methods
max_wall_time_s: null  # budget: wall-clock seconds (null: no limit)
tol: 1.0e-6            # IPOPT's tol (acceptable_tol is 100x)
gradient_rollout_equivalents: 4   # rollouts charged per gradient (measured gradient/cost time
                                  # ratio, 3.5-4.2 on the paper scenarios; a cost is 1)
constraint_margin: 1.0e-3  # tighten each finite constraint bound by this x max(1, |bound|)
lbfgs_memory: 10       # L-BFGS history (IPOPT's limited_memory_max_history)

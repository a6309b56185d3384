# Cross-entropy / relative-entropy optimisation (paper section III).
_target_: optimizers.cem.CrossEntropy
population: 100        # K samples per iteration
rho: 0.1               # elite fraction (never fewer than 2 elites)
max_iterations: 30
max_rollouts: null     # budget in rollouts (null: no limit); set it for equal-compute comparisons
max_wall_time_s: null
mean_smoothing: 0.9
std_smoothing: 0.5
std_floor: 1.0e-3      # fraction of the initial std
tol: 1.0e-3            # relative gamma improvement that counts as progress
patience: 3            # stop after this many iterations without progress (the paper's rule)
covariance: diagonal   # or full (refits a full covariance: follows curved valleys)

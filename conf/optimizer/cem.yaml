# Cross-entropy with elite memory and a stopping rule that cannot fire early (the default CE;
# optimizers/cem.py). The paper's plain cross-entropy is optimizer=cem_paper.
_target_: optimizers.cem.CrossEntropy
population: 30         # K samples per iteration: more, smaller iterations at a fixed budget (with
                       # the elite memory a batch need not cover the space alone)
rho: 0.3               # elite fraction: 9 elites of 30 (never fewer than 2); fewer elites of a
                       # small batch collapse the spread onto a slope (conformance quadratic)
max_iterations: 100    # 3000 rollouts at K = 30
max_rollouts: null     # budget in rollouts (null: no limit); budget.max_rollouts overrides it
max_wall_time_s: null
mean_smoothing: 0.9
std_smoothing: 0.3     # C <- b C_fit + (1 - b) C: slower than the paper's CE, as the elite
                       # memory makes the fit greedier
std_floor: 1.0e-3      # fraction of the initial std
tol: 1.0e-3            # relative improvement of the best-so-far that counts as progress
patience: 3            # stop after this many iterations without progress ...
converge_std_ratio: 0.2  # ... and only once sqrt(trace C) is below 0.2 of its initial value
stall_on: best         # the best-so-far, not the noisy elite threshold gamma
keep_elites: 9         # the best plans seen so far join each iteration's elite selection (= the
                       # elite count, so the elite set is the best of everything seen and new)
population_decay: 1.0  # iCEM's schedule K_i = max(K/4, K d^-i); 1: fixed population
covariance: diagonal   # or full (refits a full covariance: follows curved valleys)
